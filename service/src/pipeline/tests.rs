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

/// An IMU sample of time `t_ns` (resting: gravity only).
fn imu_at(seq: u64, t_ns: u64) -> ImuSample {
    ImuSample {
        seq,
        t_ns,
        interval_ns: 10_000_000,
        delta_v_mps: [0.0, 0.0, -0.098],
        ..ImuSample::default()
    }
}

#[test]
fn imu_samples_pair_by_time_and_a_missing_one_is_flagged() {
    let mut p = pipeline();
    let mut sink = Files {
        calibration_out: PathBuf::new(),
        attitudes: vec![],
        rows: 0,
    };
    let mut sim = Feed::new().0;
    let mut imu_seq = 0;
    for k in 0..300u64 {
        let step = sim.next().unwrap();
        let now = k * 10_000_000;
        let e = EsgSample {
            seq: k,
            ..esg_sample(&step.esg)
        };
        if let Some(a) = &step.aiding {
            let a = AidingSample {
                seq: k,
                ..aiding_sample(a)
            };
            p.aiding(&a, 1, now).unwrap();
        }
        // As the simulator: no increment before the second instant. Step 100's is missing;
        // step 150 brings the sample of 151 early too; step 200's ESG sample is lost.
        let imus: &[u64] = match k {
            0 | 100 | 151 => &[],
            150 => &[150, 151],
            _ => &[k],
        };
        for &i in imus {
            let t = e.t_ns + (i - k) * 10_000_000;
            assert!(p.wants_imu(e.t_ns) || i != k);
            p.imu(&imu_at(imu_seq, t), 1, now).unwrap();
            imu_seq += 1;
        }
        assert!(!p.wants_imu(e.t_ns) || imus.is_empty());
        if k == 200 {
            continue;
        }
        p.esg(&e, 1, now, &mut sink).unwrap().unwrap();
    }
    let stale: Vec<u64> = sink
        .attitudes
        .iter()
        .filter(|a| a.has(AttitudeSolution::IMU_STALE))
        .map(|a| a.source_seq)
        .collect();
    assert_eq!(stale, [100]);
    let c = p.counters();
    assert_eq!(
        (
            c.imu_processed,
            c.imu_missed,
            c.imu_unpaired,
            c.esg_without_imu
        ),
        (298, 0, 1, 1)
    );
    assert_eq!(c.esg_missed, 1);
    // The given vertical: the sample's roll and pitch, σ = noise.roll_pitch_noise_arcsec.
    let sigma = (30.0f64 / 3600.0).to_radians();
    let a = &sink.attitudes[120];
    assert_eq!(a.roll_sigma_rad, sigma);
    assert_eq!(a.pitch_sigma_rad, sigma);
    let status = p.status(3_000_000_000);
    assert_eq!(
        status.vertical_source,
        bus_schema::VerticalSource::Given as u32
    );
    assert_eq!((status.imu_processed, status.imu_unpaired), (298, 1));
    assert_eq!(status.roll_sigma_rad, sigma);
}

#[test]
fn a_silent_imu_is_stale_until_it_resumes_and_never_before_the_first() {
    let mut p = pipeline();
    let mut sink = Files {
        calibration_out: PathBuf::new(),
        attitudes: vec![],
        rows: 0,
    };
    let mut sim = Feed::new().0;
    let mut imu_seq = 0;
    for k in 0..120u64 {
        let step = sim.next().unwrap();
        let now = k * 10_000_000;
        let e = EsgSample {
            seq: k,
            ..esg_sample(&step.esg)
        };
        if let Some(a) = &step.aiding {
            let a = AidingSample {
                seq: k,
                ..aiding_sample(a)
            };
            p.aiding(&a, 1, now).unwrap();
        }
        // Silent before step 10 (a given run until then), from 50 to 79.
        if k >= 10 && !(50..80).contains(&k) {
            p.imu(&imu_at(imu_seq, e.t_ns), 1, now).unwrap();
            imu_seq += 1;
        }
        p.esg(&e, 1, now, &mut sink).unwrap().unwrap();
    }
    let flagged = |k: usize| sink.attitudes[k].has(AttitudeSolution::IMU_STALE);
    assert!(
        (0..50).all(|k| !flagged(k)),
        "no flag before or while the IMU comes"
    );
    assert!((50..80).all(flagged) && (80..120).all(|k| !flagged(k)));
    let status = p.status(1_200_000_000);
    assert_eq!(status.imu_stale_events, 1);
    assert_eq!(status.esg_without_imu, 30);
    assert_eq!(status.imu_missed, 0); // seq has no gap: the samples were never published
}

#[test]
fn the_given_vertical_ignores_the_imu() {
    let run = |with_imu: bool| {
        let mut p = pipeline();
        let mut sink = Files {
            calibration_out: PathBuf::new(),
            attitudes: vec![],
            rows: 0,
        };
        let mut sim = Feed::new().0;
        for k in 0..300u64 {
            let step = sim.next().unwrap();
            let e = EsgSample {
                seq: k,
                ..esg_sample(&step.esg)
            };
            if let Some(a) = &step.aiding {
                let a = AidingSample {
                    seq: k,
                    ..aiding_sample(a)
                };
                p.aiding(&a, 1, 0).unwrap();
            }
            if with_imu && k > 0 {
                p.imu(&imu_at(k, e.t_ns), 1, 0).unwrap();
            }
            p.esg(&e, 1, 0, &mut sink).unwrap().unwrap();
        }
        (
            format!("{:?}", sink.attitudes),
            format!("{:?}", p.estimator()),
        )
    };
    assert_eq!(run(false), run(true));
}
