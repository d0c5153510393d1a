//! The mode in force and why (ALGORITHMS.md §5.1): every change is logged with its reason and
//! reported in the status. The timed switch to correction (`filter.switch_to_correction_at_s`)
//! is a commanded switch at the first ESG sample whose time, counted from the first ESG
//! sample of the run, reaches the configured value.
//!
//! The core applies a requested mode at its next working step, so the reason of a request
//! is kept until the step that makes the change: leaving INIT is `initialized`, any other
//! change carries the reason of the request (`commanded`, `calibration_time_elapsed`).
//!
//! ```
//! use bus_schema::ModeReason;
//! use ssgc_service::core::estimator::Mode;
//! use ssgc_service::pipeline::modes::ModeTracker;
//!
//! let mut modes = ModeTracker::new(Some(3600.0));
//! assert_eq!((modes.mode(), modes.reason()), (Mode::Init, ModeReason::Startup));
//! modes.observe(Mode::Calibration, 0.0);
//! assert_eq!(modes.reason(), ModeReason::Initialized);
//! modes.request(ModeReason::Commanded);
//! modes.observe(Mode::Correction, 12.0);
//! assert_eq!((modes.mode(), modes.reason()), (Mode::Correction, ModeReason::Commanded));
//! ```

use bus_schema::ModeReason;

use crate::core::estimator::{Estimator, Mode};
use esg_model::drift_model::DriftModel;

/// Mode, reason, and the pending timed switch.
#[derive(Debug, Clone)]
pub struct ModeTracker {
    mode: Mode,
    reason: ModeReason,
    requested: Option<ModeReason>,
    switch_at_ns: Option<u64>,
}

impl ModeTracker {
    /// Starts in INIT (reason `Startup`); `switch_at_s`: the timed switch, if any.
    pub fn new(switch_at_s: Option<f64>) -> Self {
        Self {
            mode: Mode::Init,
            reason: ModeReason::Startup,
            requested: None,
            switch_at_ns: switch_at_s.map(|s| (s * 1e9).round() as u64),
        }
    }

    /// The mode in force.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Why.
    pub fn reason(&self) -> ModeReason {
        self.reason
    }

    /// A mode was requested from the core for `reason`; the change comes with a later step.
    pub fn request(&mut self, reason: ModeReason) {
        self.requested = Some(reason);
    }

    /// Records that the core is in `mode` at sample time `t_s`; a change is logged with its
    /// reason.
    pub fn observe(&mut self, mode: Mode, t_s: f64) {
        if mode == self.mode {
            return;
        }
        let reason = match (self.mode, mode) {
            (Mode::Init, _) => ModeReason::Initialized,
            (_, Mode::Init) => ModeReason::FilterReset,
            _ => self.requested.take().unwrap_or(ModeReason::Commanded),
        };
        tracing::info!(
            "mode {} -> {} ({}) at t = {t_s:.2} s",
            name(self.mode),
            name(mode),
            reason.name()
        );
        self.mode = mode;
        self.reason = reason;
    }

    /// Before the step of a sample `elapsed_ns` after the first one: carries out the timed
    /// switch once it is due (once per run).
    pub fn timed_switch<M: DriftModel>(&mut self, est: &mut Estimator<M>, elapsed_ns: u64) {
        match self.switch_at_ns {
            Some(at) if elapsed_ns >= at => self.switch_at_ns = None,
            _ => return,
        }
        let t_s = elapsed_ns as f64 * 1e-9;
        let before = est.mode();
        if let Err(e) = est.set_mode(Mode::Correction) {
            tracing::error!("timed switch to correction refused: {e}");
            return;
        }
        let what = match before {
            Mode::Init => "while in INIT: the run will start in correction",
            Mode::Correction => "already in correction",
            Mode::Calibration => {
                self.request(ModeReason::CalibrationTimeElapsed);
                "switching to correction"
            }
        };
        tracing::info!("calibration time elapsed at t = {t_s:.2} s: {what}");
    }
}

/// The bus name of a core mode.
pub fn name(mode: Mode) -> &'static str {
    bus_mode(mode).name()
}

/// The bus `Mode` of a core mode.
pub fn bus_mode(mode: Mode) -> bus_schema::Mode {
    mode.into()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::estimator::{Prior, StartMode};
    use esg_model::drift_model::HarmonicDriftModel;

    #[test]
    fn the_timed_switch_fires_once_when_due() {
        let mut est = Estimator::with_model(HarmonicDriftModel, Prior::default(), StartMode::Auto);
        let mut modes = ModeTracker::new(Some(10.0));
        modes.timed_switch(&mut est, 9_999_999_999);
        assert!(modes.switch_at_ns.is_some());
        modes.timed_switch(&mut est, 10_000_000_000);
        assert!(modes.switch_at_ns.is_none());
        // In INIT the core only changes its start mode.
        assert_eq!(est.mode(), Mode::Init);
        assert_eq!(modes.mode(), Mode::Init);
        for m in [Mode::Init, Mode::Calibration, Mode::Correction] {
            assert_eq!(bus_mode(m) as u32, m.code());
        }
    }
}
