//! The pipeline fed by the simulator's payloads, as the shell feeds it from the bus.

use std::path::PathBuf;

use bus_schema::{
    AttitudeSolution, ControlCommand, ControlReason, ControlRequest, Mode as BusMode, ModeReason,
};
use sensors_sim::payloads::{aiding_sample, esg_sample};
use sensors_sim::scenario::Scenario;
use sensors_sim::simulator::Simulator;

use super::*;
use crate::core::estimator::{Prior, StartMode};
use crate::files::{Calibration, CalibrationError, ServiceConfig};

/// Saves calibrations to a file, keeps the attitudes and counts the rows.
struct Files {
    calibration_out: PathBuf,
    attitudes: Vec<AttitudeSolution>,
    rows: u64,
}

impl Sink for Files {
    type Error = std::convert::Infallible;

    fn attitude(&mut self, a: &AttitudeSolution) -> Result<(), Self::Error> {
        self.attitudes.push(*a);
        Ok(())
    }

    fn estimate(&mut self, _: &EstimateRow<'_>) -> Result<(), Self::Error> {
        self.rows += 1;
        Ok(())
    }

    fn save_calibration(&mut self, c: &Calibration) -> Result<String, CalibrationError> {
        c.save(&self.calibration_out)?;
        Ok(format!("saved {}", self.calibration_out.display()))
    }
}

fn pipeline() -> Pipeline {
    Pipeline::new(
        ServiceConfig::default(),
        Prior::default(),
        StartMode::Correction,
        0,
    )
}

/// The noise-free scenario's steps (0, 1, …) as the payloads a producer would publish.
struct Feed(Simulator, u64);

impl Feed {
    fn new() -> Feed {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/noise-free-correction.toml"
        );
        Feed(Simulator::new(&Scenario::load(path).unwrap()), 0)
    }

    fn step(&mut self, p: &mut Pipeline, sink: &mut Files) {
        let step = self.0.next().unwrap();
        let k = self.1;
        self.1 += 1;
        let now = k * 10_000_000;
        if let Some(a) = &step.aiding {
            let a = AidingSample {
                seq: k,
                ..aiding_sample(a)
            };
            p.aiding(&a, 1, now).unwrap();
        }
        let e = EsgSample {
            seq: k,
            ..esg_sample(&step.esg)
        };
        p.esg(&e, 1, now, sink).unwrap().unwrap();
    }
}

#[test]
fn commands_are_answered_with_reasons() {
    let dir = std::env::temp_dir().join(format!("ssgc-control-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("cal.toml");
    let files = |calibration_out: PathBuf| Files {
        calibration_out,
        attitudes: vec![],
        rows: 0,
    };
    let mut sink = files(out.clone());
    let mut p = pipeline();

    let r = p.control(
        &ControlRequest::new(ControlCommand::SaveCalibration),
        &mut sink,
    );
    assert_eq!(r.reason(), Some(ControlReason::NotAllowedInMode));
    let r = p.control(
        &ControlRequest::new(ControlCommand::SetMode(BusMode::Calibration)),
        &mut sink,
    );
    assert!(r.message().contains("will start in calibration"), "{r:?}");
    let r = p.control(
        &ControlRequest {
            command: 77,
            ..ControlRequest::default()
        },
        &mut sink,
    );
    assert_eq!(r.reason(), Some(ControlReason::UnknownCommand));

    let mut p = pipeline();
    let mut feed = Feed::new();
    feed.step(&mut p, &mut sink);
    assert_eq!(
        (p.modes().mode(), p.modes().reason()),
        (Mode::Correction, ModeReason::Initialized)
    );
    let r = p.control(
        &ControlRequest::new(ControlCommand::SetMode(BusMode::Calibration)),
        &mut sink,
    );
    assert!(r.is_accepted(), "{r:?}");
    feed.step(&mut p, &mut sink);
    assert_eq!(
        (p.modes().mode(), p.modes().reason()),
        (Mode::Calibration, ModeReason::Commanded)
    );
    let r = p.control(
        &ControlRequest::new(ControlCommand::SaveCalibration),
        &mut sink,
    );
    assert!(r.is_accepted(), "{r:?}");
    let saved = Calibration::load(&out).unwrap();
    assert_eq!(saved.coefficients(), p.estimator().snapshot().coefficients);
    let r = p.control(&ControlRequest::new(ControlCommand::ResetFilter), &mut sink);
    assert!(r.is_accepted());
    feed.step(&mut p, &mut sink);
    assert_eq!(p.estimator().counters().resets, 1);
    // One attitude per sample, one row per applied aiding message (the first step's).
    assert_eq!(sink.attitudes.len(), 3);
    assert_eq!(sink.rows, 1);

    let mut unwritable = pipeline();
    let mut sink = files(dir.join("missing/cal.toml"));
    Feed::new().step(&mut unwritable, &mut sink);
    let r = unwritable.control(
        &ControlRequest::new(ControlCommand::SaveCalibration),
        &mut sink,
    );
    assert_eq!(r.reason(), Some(ControlReason::Failed));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn deferring_the_sigma_changes_no_row_and_no_state() {
    /// The rows' heading and σ, and the attitudes' σ.
    #[derive(Default)]
    struct Rows(Vec<(f64, f64)>, Vec<f64>);
    impl Sink for Rows {
        type Error = std::convert::Infallible;
        fn attitude(&mut self, a: &AttitudeSolution) -> Result<(), Self::Error> {
            self.1.push(a.heading_sigma_rad);
            Ok(())
        }
        fn estimate(&mut self, row: &EstimateRow<'_>) -> Result<(), Self::Error> {
            self.0.push((row.heading, row.heading_sigma));
            Ok(())
        }
    }
    let run = |defer: bool| {
        let mut p = pipeline();
        p.defer_sigma(defer);
        let mut sink = Rows::default();
        let mut sim = Feed::new().0;
        for k in 0..500u64 {
            let step = sim.next().unwrap();
            if let Some(a) = &step.aiding {
                let a = AidingSample {
                    seq: k,
                    ..aiding_sample(a)
                };
                p.aiding(&a, 1, 0).unwrap();
            }
            let e = EsgSample {
                seq: k,
                ..esg_sample(&step.esg)
            };
            p.esg(&e, 1, 0, &mut sink).unwrap().unwrap();
        }
        (sink, format!("{:?}", p.estimator()))
    };
    let (full, state) = run(false);
    let (lean, lean_state) = run(true);
    assert_eq!(full.0.len(), 5);
    assert_eq!(
        format!("{:?}", full.0),
        format!("{:?}", lean.0),
        "the rows are the same"
    );
    assert_eq!(state, lean_state);
    assert!(full.1.iter().skip(1).all(|s| s.is_finite()));
    // Deferred: the attitudes between the rows carry no σ.
    assert!(lean.1[50].is_nan() && full.1[50].is_finite());
}
