//! In-process driver shared by the core's scenario tests: the simulator library feeds the
//! estimator directly, no bus.

#![allow(dead_code)]

use esg_model::earth::ARCSEC;
use sensors_sim::scenario::Scenario;
use sensors_sim::sensors::HeadingKind;
use sensors_sim::simulator::{SimStep, Simulator};
use ssgc_service::core::estimator::{Estimator, FilterTuning, Prior, StartMode, StepOutput};
use ssgc_service::core::inputs::{AidingInput, EsgInput, HeadingAid, Position};

pub fn load(name: &str) -> Scenario {
    let path = format!("{}/../scenarios/{name}", env!("CARGO_MANIFEST_DIR"));
    Scenario::load(path).expect("scenario")
}

pub fn prior(sc: &Scenario) -> Prior {
    Prior {
        coefficients: sc.a_priori_coefficients_deg_h(),
        coefficient_sigmas: sc.a_priori_coefficient_sigmas_deg_h(),
        misalignment: sc.a_priori_misalignment_rad(),
        misalignment_sigmas: sc.a_priori_misalignment_sigma_rad(),
        c_enh: sc.a_priori_c_enh_deg_h(),
        c_enh_sigmas: sc.a_priori_c_enh_sigma_deg_h(),
    }
}

pub fn estimator(sc: &Scenario) -> Estimator {
    let start = match sc.filter.mode {
        sensors_sim::scenario::FilterMode::Correction => StartMode::Correction,
        _ => StartMode::Calibration,
    };
    let mut est = Estimator::with_model(Default::default(), prior(sc), start);
    est.set_tuning(FilterTuning {
        pickoff_sigma: sc.esg.pickoff_noise_arcsec * ARCSEC,
        roll_pitch_sigma: sc.imu.roll_pitch_noise_arcsec * ARCSEC,
        ..FilterTuning::default()
    });
    est.set_measurement_period_ns(sc.measurement_period_ns());
    est
}

pub fn feed(
    est: &mut Estimator,
    step: &SimStep,
) -> Result<StepOutput, ssgc_service::core::estimator::StepError> {
    give_aiding(est, step);
    est.step(&esg_input(step))
}

/// The step's aiding message, if any, to the core.
pub fn give_aiding(est: &mut Estimator, step: &SimStep) {
    if let Some(a) = step.aiding {
        let heading = match a.heading_kind {
            HeadingKind::Reference => HeadingAid::Reference {
                heading: a.heading,
                sigma: a.heading_sigma,
            },
            HeadingKind::Coarse => HeadingAid::Coarse {
                heading: a.heading,
                sigma: a.heading_sigma,
            },
            HeadingKind::Unavailable => HeadingAid::None,
        };
        est.aiding(&AidingInput {
            t_ns: a.t_ns,
            position: Some(Position {
                lat: a.lat,
                lon: a.lon,
                height: a.height,
                sigma_m: a.position_sigma_m,
            }),
            heading,
        });
    }
}

/// The step's ESG sample as the core's input.
pub fn esg_input(step: &SimStep) -> EsgInput {
    let e = step.esg;
    EsgInput {
        t_ns: e.t_ns,
        h1_pickoff: e.h1_pickoff,
        case_angle: e.case_angle,
        mount_azimuth: e.mount_azimuth,
        mount_tilt: e.mount_tilt,
        roll: e.roll,
        pitch: e.pitch,
        specific_force: e.specific_force,
    }
}

pub fn simulator(sc: &Scenario) -> Simulator {
    Simulator::new(sc)
}
