//! The service's config and a-priori calibration of a scenario, as `ssgc experiment` derives
//! them (client/src/service_inputs.rs; repeated here so that the bench does not depend on the
//! client crate): the scenario's rates, noise model and start mode; true values plus the
//! scenario's a-priori errors.

use std::path::Path;

use sensors_sim::scenario::{FilterMode, Scenario};
use ssgc_service::files::{format_utc, Calibration, Estimate, ServiceConfig, StartMode};

use crate::error::BenchError;

/// The service config of `scenario` (defaults for everything the scenario does not say).
pub fn service_config(scenario: &Scenario) -> ServiceConfig {
    let mut config = ServiceConfig::default();
    config.rates.working_rate_hz = scenario.time.working_rate_hz;
    config.rates.measurement_rate_hz = scenario.time.measurement_rate_hz;
    config.noise.pickoff_noise_arcsec = scenario.esg.pickoff_noise_arcsec;
    config.noise.roll_pitch_noise_arcsec = scenario.imu.roll_pitch_noise_arcsec;
    config.noise.position_noise_m = Some(scenario.aiding.position_noise_m);
    config.noise.ref_heading_noise_arcmin = Some(scenario.aiding.ref_heading_noise_arcmin);
    config.filter.start_mode = match scenario.filter.mode {
        FilterMode::Calibration => StartMode::Calibration,
        FilterMode::Correction => StartMode::Correction,
    };
    config.filter.switch_to_correction_at_s = scenario
        .filter
        .switch_to_correction_at_h
        .map(|h| h * 3600.0);
    config
}

/// The a-priori calibration of `scenario`.
pub fn a_priori_calibration(scenario: &Scenario) -> Calibration {
    Calibration::from_arrays(
        Estimate {
            value: scenario.a_priori_coefficients_deg_h(),
            sigma: scenario.a_priori_coefficient_sigmas_deg_h(),
        },
        Estimate {
            value: scenario.a_priori_misalignment_rad(),
            sigma: scenario.a_priori_misalignment_sigma_rad(),
        },
        Estimate {
            value: scenario.a_priori_c_enh_deg_h(),
            sigma: scenario.a_priori_c_enh_sigma_deg_h(),
        },
        format_utc(scenario.epoch_ns()),
        "ssgc-bench: a-priori values of the scenario",
    )
}

/// Writes `service.toml` (with `edit` applied) and `calibration.toml` into `dir`.
pub fn write(
    scenario: &Scenario,
    dir: &Path,
    edit: impl FnOnce(&mut ServiceConfig),
) -> Result<(String, String), BenchError> {
    let (config_path, calibration_path) = (dir.join("service.toml"), dir.join("calibration.toml"));
    let mut config = service_config(scenario);
    edit(&mut config);
    config.save(&config_path)?;
    a_priori_calibration(scenario)
        .save(&calibration_path)
        .map_err(|e| BenchError::Peer(e.to_string()))?;
    let text = |p: &Path| p.display().to_string();
    Ok((text(&config_path), text(&calibration_path)))
}
