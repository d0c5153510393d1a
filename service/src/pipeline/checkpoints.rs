//! When checkpoints are due (`--checkpoint FILE`): every `runtime.checkpoint_interval_s` of
//! *sample* time and at clean shutdown; and whether a resumed checkpoint holds at the first
//! sample. Writing the file is the caller's (the pipeline hands the checkpoint to its sink).
//!
//! - Resume: the core is rebuilt from the checkpoint's state; its next step propagates from
//!   the checkpoint's time of validity to the sample's time, so the prediction bridges the gap.
//!   The checkpoint's filter tuning and the run's time origin are kept.
//! - A checkpoint whose time of validity is not before the first ESG sample received is
//!   refused at that sample and the run continues from the core built from the calibration
//!   file (kept here until then).
//!
//! ```
//! use ssgc_service::pipeline::checkpoints::CheckpointSchedule;
//!
//! let mut schedule = CheckpointSchedule::new(10);
//! assert!(!schedule.due(100)); // the first sample starts the interval
//! assert!(!schedule.due(109));
//! assert!(schedule.due(110));
//! schedule.written(110);
//! assert!(!schedule.due(115));
//! ```

use crate::core::estimator::Estimator;
use esg_model::drift_model::HarmonicDriftModel;

/// The interval and what was last written.
#[derive(Debug)]
pub struct CheckpointSchedule {
    interval_ns: u64,
    last_written_t_ns: Option<u64>,
    /// The time of validity of the checkpoint resumed from, until the first sample checks it.
    resumed_t_ns: Option<u64>,
    /// The core from the calibration file, kept until the first sample accepts the resume.
    fallback: Option<Box<Estimator<HarmonicDriftModel>>>,
}

/// A resumed checkpoint refused at the first sample (future-dated).
#[derive(Debug)]
pub struct Refused {
    /// Its time of validity, UTC ns.
    pub t_ns: u64,
    /// The core to continue with (from the calibration file).
    pub fallback: Option<Box<Estimator<HarmonicDriftModel>>>,
}

impl CheckpointSchedule {
    /// A checkpoint every `interval_ns` (≥ 1) of sample time.
    pub fn new(interval_ns: u64) -> Self {
        Self {
            interval_ns: interval_ns.max(1),
            last_written_t_ns: None,
            resumed_t_ns: None,
            fallback: None,
        }
    }

    /// The run resumed from a checkpoint valid at `t_ns`; `fallback` is the core it replaced.
    pub fn resumed(&mut self, t_ns: Option<u64>, fallback: Estimator<HarmonicDriftModel>) {
        self.resumed_t_ns = t_ns;
        self.last_written_t_ns = t_ns;
        self.fallback = Some(Box::new(fallback));
    }

    /// At an accepted ESG sample of `t_ns` before its step: the refusal if a resumed checkpoint
    /// is not older than it (once: the first sample decides).
    pub fn check_resumed(&mut self, t_ns: u64) -> Option<Refused> {
        let (Some(t_cp), fallback) = (self.resumed_t_ns.take(), self.fallback.take()) else {
            return None;
        };
        if t_ns > t_cp {
            return None;
        }
        self.last_written_t_ns = None;
        Some(Refused {
            t_ns: t_cp,
            fallback,
        })
    }

    /// After the step of the sample of `t_ns`: whether the interval has elapsed.
    pub fn due(&mut self, t_ns: u64) -> bool {
        let last = *self.last_written_t_ns.get_or_insert(t_ns);
        t_ns.saturating_sub(last) >= self.interval_ns
    }

    /// A checkpoint valid at `t_ns` was handed out (written or not: a failed write is retried
    /// an interval later).
    pub fn written(&mut self, t_ns: u64) {
        self.last_written_t_ns = Some(t_ns);
    }

    /// The clock stepped back to `t_ns`: the interval counts from there.
    pub fn rebase_time(&mut self, t_ns: u64) {
        if self.last_written_t_ns.is_some() {
            self.last_written_t_ns = Some(t_ns);
        }
    }
}
