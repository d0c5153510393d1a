//! Checkpoints in the running service (`--checkpoint FILE`): resuming from one at start, writing
//! one every `runtime.checkpoint_interval_s` of *sample* time and at clean shutdown.
//!
//! - Resume: the core is rebuilt from the checkpoint's state ([`Estimator::from_state`]); its
//!   next step propagates from the checkpoint's time of validity to the sample's time, so the
//!   prediction bridges the gap. The checkpoint's filter tuning is kept (the config's tuning
//!   applies to a fresh start). The run's time origin (for the timed switch) is kept too.
//! - A checkpoint whose time of validity is not before the first ESG sample received is refused
//!   at that sample (one warning line) and the service continues from the calibration file.
//! - Writing is synchronous (a few kB, fsync): a step right after a write may be over budget.
//!   A failed write is logged (1st, 2nd, 4th…) and the service goes on.

use std::path::PathBuf;

use crate::core::estimator::{Estimator, StateError};
use crate::files::checkpoint::Checkpoint;
use crate::shell::modes::name;
use crate::shell::processor::Processor;
use esg_model::drift_model::HarmonicDriftModel;

/// The checkpoint file of a run and when it was last written.
#[derive(Debug)]
pub struct Checkpointing {
    path: PathBuf,
    interval_ns: u64,
    last_written_t_ns: Option<u64>,
    failures: u64,
    /// The time of validity of the checkpoint resumed from, until the first sample checks it.
    resumed_t_ns: Option<u64>,
    /// The core from the calibration file, kept until the first sample accepts the resume.
    fallback: Option<Box<Estimator<HarmonicDriftModel>>>,
    written: u64,
}

impl Checkpointing {
    /// The clock stepped back to `t_ns`: the interval counts from there.
    pub fn rebase_time(&mut self, t_ns: u64) {
        if self.last_written_t_ns.is_some() {
            self.last_written_t_ns = Some(t_ns);
        }
    }
}

impl Processor {
    /// Writes checkpoints to `path` (every `runtime.checkpoint_interval_s` and at shutdown).
    pub fn set_checkpoint_file(&mut self, path: PathBuf) {
        let interval_ns = (self.config.runtime.checkpoint_interval_s * 1e9).round() as u64;
        self.checkpoint = Some(Checkpointing {
            path,
            interval_ns: interval_ns.max(1),
            last_written_t_ns: None,
            failures: 0,
            resumed_t_ns: None,
            fallback: None,
            written: 0,
        });
    }

    /// Continues from `cp`; call after [`Processor::set_checkpoint_file`], before the first
    /// cycle.
    pub fn resume(&mut self, cp: Checkpoint) -> Result<(), StateError> {
        let est = Estimator::from_state(HarmonicDriftModel, cp.estimator)?;
        let t_ns = est.export_state().last_t_ns;
        let fallback = std::mem::replace(&mut self.est, est);
        self.first_t_ns = cp.first_t_ns;
        let t_s = match (t_ns, cp.first_t_ns) {
            (Some(t), Some(f)) => t.saturating_sub(f) as f64 * 1e-9,
            _ => 0.0,
        };
        self.modes.observe(self.est.mode(), t_s);
        if let Some(c) = self.checkpoint.as_mut() {
            c.resumed_t_ns = t_ns;
            c.last_written_t_ns = t_ns;
            c.fallback = Some(Box::new(fallback));
        }
        Ok(())
    }

    /// How many checkpoints this run wrote.
    pub fn checkpoints_written(&self) -> u64 {
        self.checkpoint.as_ref().map_or(0, |c| c.written)
    }

    /// At an accepted ESG sample before its step: a resumed checkpoint must be older than it.
    pub(super) fn check_resumed(&mut self, t_ns: u64) {
        let Some(c) = self.checkpoint.as_mut() else {
            return;
        };
        let (Some(t_cp), fallback) = (c.resumed_t_ns.take(), c.fallback.take()) else {
            return;
        };
        if t_ns > t_cp {
            return;
        }
        tracing::warn!(
            "{}: checkpoint refused: its time of validity {t_cp} is not before the first ESG \
             sample {t_ns} (future-dated); continuing from the calibration file",
            c.path.display()
        );
        if let Some(est) = fallback {
            self.est = *est;
        }
        self.first_t_ns = None;
        c.last_written_t_ns = None;
    }

    /// After the step of the sample of `t_ns`: a checkpoint when the interval has elapsed.
    pub(super) fn checkpoint_if_due(&mut self, t_ns: u64) {
        let Some(c) = self.checkpoint.as_mut() else {
            return;
        };
        let last = *c.last_written_t_ns.get_or_insert(t_ns);
        if t_ns.saturating_sub(last) >= c.interval_ns {
            self.write_checkpoint("periodic");
        }
    }

    /// Writes the checkpoint now (`why` for the log).
    pub(super) fn write_checkpoint(&mut self, why: &str) {
        let state = self.est.export_state();
        let Some(t_ns) = state.last_t_ns else {
            return; // no sample yet: nothing to keep
        };
        let Some(c) = self.checkpoint.as_mut() else {
            return;
        };
        let cp = Checkpoint {
            estimator: state,
            first_t_ns: self.first_t_ns,
            written_utc_ns: bus_schema::utc_now_ns(),
        };
        c.last_written_t_ns = Some(t_ns);
        match cp.save(&c.path) {
            Ok(()) => {
                c.written += 1;
                let mode = name(cp.estimator.mode);
                let updates = cp.estimator.counters.updates;
                if why != "periodic" || c.written.is_power_of_two() {
                    tracing::info!(
                        "checkpoint {} written ({why}, #{}): t_ns {t_ns}, mode {mode}, \
                         {updates} updates",
                        c.path.display(),
                        c.written
                    );
                } else {
                    tracing::debug!("checkpoint written: t_ns {t_ns}");
                }
            }
            Err(e) => {
                c.failures += 1;
                if c.failures.is_power_of_two() {
                    tracing::warn!("{e} ({} failures so far); the service goes on", c.failures);
                }
            }
        }
    }
}
