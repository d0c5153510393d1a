//! In-process driver shared by the core's scenario tests: the simulator library feeds the
//! estimator directly, no bus, through the payloads a producer publishes and the pipeline's
//! conversions (`ssgc_service::pipeline::convert`), so the core sees what the service gives it.

#![allow(dead_code)]

use esg_model::earth::ARCSEC;
use sensors_sim::payloads::{aiding_sample, esg_sample};
use sensors_sim::scenario::Scenario;
use sensors_sim::simulator::{SimStep, Simulator};
use ssgc_service::core::estimator::{Estimator, FilterTuning, Prior, StartMode, StepOutput};
use ssgc_service::core::inputs::EsgInput;
use ssgc_service::pipeline::convert;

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
    if let Some(a) = &step.aiding {
        est.aiding(&convert::aiding_input(&aiding_sample(a)));
    }
}

/// The step's ESG sample as the core's input.
pub fn esg_input(step: &SimStep) -> EsgInput {
    convert::esg_input(&esg_sample(&step.esg))
}

pub fn simulator(sc: &Scenario) -> Simulator {
    Simulator::new(sc)
}
