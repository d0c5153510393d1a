//! `ssgc/control`: each request gets one response, accepted or a reason.
//!
//! | command | effect | refused when |
//! |---|---|---|
//! | set mode calibration/correction | `Estimator::set_mode`: the core switches at the next sample (reason `commanded`); in INIT it sets the mode the run will start in | — |
//! | save calibration | writes the current estimates with their σ, atomically, to `--calibration FILE`, or `./calibration.toml` without it | INIT (no estimate); the write fails |
//! | reset filter | `Estimator::reset_filter`: at the next sample the covariance goes back to its a-priori values, the estimates are kept (the mode too) | — |
//! | anything else | — | unknown command, bad argument (`ControlRequest::validate`) |
//!
//! Saving writes a file from the working loop (a few ms with the fsyncs): the step after it
//! may count a deadline miss. It is an operator's command, not a periodic one.

use bus_schema::{
    ControlCommand, ControlReason, ControlRequest, ControlResponse, Mode as BusMode, ModeReason,
};

use crate::core::estimator::Mode;
use crate::shell::bus::{Bus, BusError};
use crate::shell::modes;
use crate::shell::processor::Processor;
use crate::shell::startup::calibration_from_snapshot;

impl Processor {
    /// Answers every pending control request.
    pub(super) fn serve_control(&mut self, bus: &Bus) -> Result<(), BusError> {
        loop {
            let received = bus.control.receive().map_err(|source| BusError::Receive {
                service: bus_schema::qos::CONTROL_SERVICE,
                source,
            })?;
            let Some(request) = received else {
                return Ok(());
            };
            let response = self.respond(request.payload());
            if let Err(e) = request.send_copy(response) {
                // The client may have gone away: its loss, not the service's.
                tracing::warn!("cannot answer a control request: {e}");
            }
        }
    }

    /// The response to one request, after carrying it out.
    pub fn respond(&mut self, request: &ControlRequest) -> ControlResponse {
        let response = match request.validate() {
            Err(e) => ControlResponse::reject(e.reason(), &e.to_string()),
            Ok(ControlCommand::SetMode(mode)) => self.set_mode(mode),
            Ok(ControlCommand::SaveCalibration) => self.save_calibration(),
            Ok(ControlCommand::ResetFilter) => {
                self.est.reset_filter();
                ControlResponse::accept("covariance reset at the next sample, estimates kept")
            }
        };
        let verdict = response.reason().map_or("?", |r| r.name());
        tracing::info!(
            "control request (command {}, arg {}): {verdict}: {}",
            request.command,
            request.arg,
            response.message()
        );
        response
    }

    fn set_mode(&mut self, mode: BusMode) -> ControlResponse {
        let target = match mode {
            BusMode::Calibration => Mode::Calibration,
            BusMode::Correction => Mode::Correction,
            BusMode::Init => unreachable!("ControlRequest::validate refuses INIT"),
        };
        let before = self.est.mode();
        if let Err(e) = self.est.set_mode(target) {
            return ControlResponse::reject(ControlReason::InvalidArgument, &e.to_string());
        }
        let name = modes::name(target);
        if before == Mode::Init {
            return ControlResponse::accept(&format!("in INIT: the run will start in {name}"));
        }
        if before == target {
            return ControlResponse::accept(&format!("already in {name}"));
        }
        self.modes.request(ModeReason::Commanded);
        ControlResponse::accept(&format!("switching to {name} at the next sample"))
    }

    pub(super) fn save_calibration(&mut self) -> ControlResponse {
        if self.est.mode() == Mode::Init {
            return ControlResponse::reject(
                ControlReason::NotAllowedInMode,
                "no estimate yet (INIT): nothing to save",
            );
        }
        let calibration = calibration_from_snapshot(
            &self.est.snapshot(),
            self.held.t_ns,
            "ssgc-service, save calibration command",
        );
        match calibration.save(&self.calibration_out) {
            Ok(()) => ControlResponse::accept(&format!("saved {}", self.calibration_out.display())),
            Err(e) => {
                tracing::error!("save calibration: {e}");
                ControlResponse::reject(ControlReason::Failed, &e.to_string())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::estimator::{Prior, StartMode};
    use crate::core::inputs::{AidingInput, EsgInput, HeadingAid, Position};
    use crate::files::{Calibration, ServiceConfig};
    use esg_model::frames::Vec3;
    use sensors_sim::scenario::Scenario;
    use sensors_sim::simulator::Simulator;

    fn processor(out: std::path::PathBuf) -> Processor {
        Processor::new(
            ServiceConfig::default(),
            Prior::default(),
            StartMode::Correction,
            out,
            None,
        )
    }

    /// Steps the core with the noise-free scenario (steps 0, 1, …), as the shell would.
    struct Feed(Simulator);

    impl Feed {
        fn new() -> Feed {
            let path = concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../scenarios/noise-free-correction.toml"
            );
            Feed(Simulator::new(&Scenario::load(path).unwrap()))
        }

        fn step(&mut self, p: &mut Processor) {
            let step = self.0.next().unwrap();
            if let Some(a) = step.aiding {
                p.est.aiding(&AidingInput {
                    t_ns: a.t_ns,
                    position: Some(Position {
                        lat: a.lat,
                        lon: a.lon,
                        height: a.height,
                        sigma_m: 1.0,
                    }),
                    heading: HeadingAid::Coarse {
                        heading: a.heading,
                        sigma: 1e-3,
                    },
                });
            }
            let e = step.esg;
            p.est
                .step(&EsgInput {
                    t_ns: e.t_ns,
                    h1_pickoff: e.h1_pickoff,
                    case_angle: e.case_angle,
                    mount_azimuth: e.mount_azimuth,
                    mount_tilt: e.mount_tilt,
                    roll: e.roll,
                    pitch: e.pitch,
                    specific_force: Vec3::from_vector(e.specific_force.v),
                })
                .unwrap();
            p.modes.observe(p.est.mode(), 0.0);
        }
    }

    #[test]
    fn commands_are_answered_with_reasons() {
        let dir = std::env::temp_dir().join(format!("ssgc-control-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("cal.toml");
        let mut p = processor(out.clone());

        let r = p.respond(&ControlRequest::new(ControlCommand::SaveCalibration));
        assert_eq!(r.reason(), Some(ControlReason::NotAllowedInMode));
        let r = p.respond(&ControlRequest::new(ControlCommand::SetMode(
            BusMode::Calibration,
        )));
        assert!(r.message().contains("will start in calibration"), "{r:?}");
        let r = p.respond(&ControlRequest {
            command: 77,
            ..ControlRequest::default()
        });
        assert_eq!(r.reason(), Some(ControlReason::UnknownCommand));

        let mut p = processor(out.clone());
        let mut feed = Feed::new();
        feed.step(&mut p);
        assert_eq!(
            (p.modes.mode(), p.modes.reason()),
            (Mode::Correction, ModeReason::Initialized)
        );
        let r = p.respond(&ControlRequest::new(ControlCommand::SetMode(
            BusMode::Calibration,
        )));
        assert!(r.is_accepted(), "{r:?}");
        feed.step(&mut p);
        assert_eq!(
            (p.modes.mode(), p.modes.reason()),
            (Mode::Calibration, ModeReason::Commanded)
        );
        let r = p.respond(&ControlRequest::new(ControlCommand::SaveCalibration));
        assert!(r.is_accepted(), "{r:?}");
        let saved = Calibration::load(&out).unwrap();
        assert_eq!(saved.coefficients(), p.est.snapshot().coefficients);
        let r = p.respond(&ControlRequest::new(ControlCommand::ResetFilter));
        assert!(r.is_accepted());
        feed.step(&mut p);
        assert_eq!(p.est.counters().resets, 1);

        let mut unwritable = processor(dir.join("missing/cal.toml"));
        Feed::new().step(&mut unwritable);
        let r = unwritable.respond(&ControlRequest::new(ControlCommand::SaveCalibration));
        assert_eq!(r.reason(), Some(ControlReason::Failed));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
