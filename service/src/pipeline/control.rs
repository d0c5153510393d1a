//! `ssgc/control` requests: each gets one response, accepted or a reason.
//!
//! | command | effect | refused when |
//! |---|---|---|
//! | set mode calibration/correction | `Estimator::set_mode`: the core switches at the next sample (reason `commanded`); in INIT it sets the mode the run will start in | — |
//! | save calibration | the current estimates with their σ go to the sink, which writes them (the service: atomically, to `--calibration FILE`, or `./calibration.toml` without it) | INIT (no estimate); the write fails |
//! | reset filter | `Estimator::reset_filter`: at the next sample the covariance goes back to its a-priori values, the estimates are kept (the mode too) | — |
//! | anything else | — | unknown command, bad argument (`ControlRequest::validate`) |
//!
//! Saving writes a file from the working loop (a few ms with the fsyncs): the step after it
//! may count a deadline miss. It is an operator's command, not a periodic one.
//!
//! ```
//! use bus_schema::{ControlCommand, ControlReason, ControlRequest};
//! use ssgc_service::core::estimator::{Estimator, Prior};
//! use ssgc_service::pipeline::control::{decide, Decision};
//! use ssgc_service::pipeline::modes::ModeTracker;
//!
//! let mut est = Estimator::new(Prior::default());
//! let mut modes = ModeTracker::new(None);
//! let request = ControlRequest::new(ControlCommand::ResetFilter);
//! assert!(matches!(decide(&request, &mut est, &mut modes), Decision::Done(r) if r.is_accepted()));
//! let request = ControlRequest { command: 77, ..ControlRequest::default() };
//! match decide(&request, &mut est, &mut modes) {
//!     Decision::Done(r) => assert_eq!(r.reason(), Some(ControlReason::UnknownCommand)),
//!     Decision::SaveCalibration => unreachable!(),
//! }
//! ```

use bus_schema::{
    ControlCommand, ControlReason, ControlRequest, ControlResponse, Mode as BusMode, ModeReason,
};

use crate::core::estimator::{Estimator, Mode};
use crate::pipeline::modes::{self, ModeTracker};
use esg_model::drift_model::DriftModel;

/// What a request comes to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Decision {
    /// Carried out (or refused): the response.
    Done(ControlResponse),
    /// Save the calibration: the caller writes it and answers.
    SaveCalibration,
}

/// Carries out `request` on the core, except a save, which it leaves to the caller.
pub fn decide<M: DriftModel>(
    request: &ControlRequest,
    est: &mut Estimator<M>,
    modes: &mut ModeTracker,
) -> Decision {
    Decision::Done(match request.validate() {
        Err(e) => ControlResponse::reject(e.reason(), &e.to_string()),
        Ok(ControlCommand::SetMode(mode)) => set_mode(est, modes, mode),
        Ok(ControlCommand::SaveCalibration) => return Decision::SaveCalibration,
        Ok(ControlCommand::ResetFilter) => {
            est.reset_filter();
            ControlResponse::accept("covariance reset at the next sample, estimates kept")
        }
    })
}

/// Logs a request with its response.
pub fn log(request: &ControlRequest, response: &ControlResponse) {
    let verdict = response.reason().map_or("?", |r| r.name());
    tracing::info!(
        "control request (command {}, arg {}): {verdict}: {}",
        request.command,
        request.arg,
        response.message()
    );
}

fn set_mode<M: DriftModel>(
    est: &mut Estimator<M>,
    modes: &mut ModeTracker,
    mode: BusMode,
) -> ControlResponse {
    let target = match mode {
        BusMode::Calibration => Mode::Calibration,
        BusMode::Correction => Mode::Correction,
        BusMode::Init => unreachable!("ControlRequest::validate refuses INIT"),
    };
    let before = est.mode();
    if let Err(e) = est.set_mode(target) {
        return ControlResponse::reject(ControlReason::InvalidArgument, &e.to_string());
    }
    let name = modes::name(target);
    if before == Mode::Init {
        return ControlResponse::accept(&format!("in INIT: the run will start in {name}"));
    }
    if before == target {
        return ControlResponse::accept(&format!("already in {name}"));
    }
    modes.request(ModeReason::Commanded);
    ControlResponse::accept(&format!("switching to {name} at the next sample"))
}
