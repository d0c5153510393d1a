//! `ssgc experiment --replay FILE --in-process`: the recorded inputs through the service's
//! pipeline in file order, as `ssgc-replay` publishes them and the service takes them: the
//! aiding before an ESG sample enters with that sample's time as its arrival time, as in a
//! drive; a sample the pipeline rejects is counted and skipped, as the service does.

use std::path::Path;
use std::time::Instant;

use ssgc_recorder::{Kind, Recorded, Recording};
use ssgc_service::files::estimate_csv::EstimateCsv;
use ssgc_service::files::{Calibration, ServiceConfig};
use ssgc_service::pipeline::settings::calibration_from_snapshot;

use super::{Consumer, DriveSink, InProcessError, InProcessFacts, Outputs, StepView, ORIGIN};
use crate::recording::{for_each_entry, RecordingRunError};

/// What an in-process replay did besides the files.
#[derive(Debug, Clone, Copy)]
pub struct Replayed {
    /// Working steps processed, wall time.
    pub facts: InProcessFacts,
    /// Samples the pipeline rejected (ESG, aiding and IMU).
    pub rejected: u64,
}

/// Runs the service's pipeline on the ESG, aiding and IMU samples of `recording` with `config`
/// and `calibration`; writes `estimate.csv`, `calibration.toml` and `final_covariance.json`
/// into `out`.
pub fn run(
    recording: &Recording,
    config: &ServiceConfig,
    calibration: &Calibration,
    out: &Path,
) -> Result<Replayed, RecordingRunError> {
    let started = Instant::now();
    let mut estimate = EstimateCsv::create(&out.join("estimate.csv"), 0).map_err(in_process)?;
    let mut consumer = Consumer::new(config, calibration);
    let mut pending = Vec::with_capacity(4);
    let mut rejected = 0u64;
    let mut index = 0u64;
    let mut observe = |_: &StepView| Ok(());
    let result = for_each_entry(recording, &[Kind::Esg, Kind::Aiding, Kind::Imu], |sample| {
        match sample {
            Recorded::Aiding(a) => pending.push(*a),
            // Taken at once, as the service takes the IMU sample of a step before its ESG
            // sample (the pairing holds it until that step).
            Recorded::Imu(m) => {
                if consumer.pipeline.imu(m, ORIGIN, m.t_ns).is_err() {
                    rejected += 1;
                }
            }
            Recorded::Esg(s) => {
                let now_ns = s.t_ns;
                for a in pending.drain(..) {
                    if consumer.pipeline.aiding(&a, ORIGIN, now_ns).is_err() {
                        rejected += 1;
                    }
                }
                let mut sink = DriveSink {
                    index,
                    truth: None,
                    aiding: false,
                    observe: &mut observe,
                    outputs: Outputs {
                        estimate: Some(&mut estimate),
                        record: None,
                    },
                };
                match consumer.pipeline.esg(s, ORIGIN, now_ns, &mut sink) {
                    Ok(Ok(_)) => {
                        consumer.processed += 1;
                        consumer.last_t_ns = s.t_ns;
                    }
                    Ok(Err(_)) => rejected += 1,
                    Err(e) => return Err(in_process(e)),
                }
                index += 1;
                if index.is_multiple_of(1000) && crate::signals::requested() {
                    return Err(in_process(InProcessError::Stopped {
                        signal: crate::signals::received_name().unwrap_or("a signal"),
                        steps: consumer.processed,
                    }));
                }
            }
            Recorded::Truth(_) | Recorded::Attitude(_) | Recorded::Status(_) => {}
        }
        Ok(())
    });
    estimate.flush().map_err(in_process)?;
    result?;
    let driven = consumer.finish();
    let final_calibration = calibration_from_snapshot(
        &driven.estimator.snapshot(),
        driven.last_t_ns,
        "ssgc experiment --replay --in-process",
    );
    final_calibration
        .save(out.join("calibration.toml"))
        .map_err(in_process)?;
    super::write_covariance(&driven.estimator, &out.join("final_covariance.json"))
        .map_err(in_process)?;
    Ok(Replayed {
        facts: InProcessFacts {
            processed: driven.processed,
            wall: started.elapsed(),
        },
        rejected,
    })
}

fn in_process(e: impl Into<InProcessError>) -> RecordingRunError {
    RecordingRunError::InProcess(Box::new(e.into()))
}
