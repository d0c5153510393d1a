//! What a scenario's `[filter]`, `[service]` and noise keys become for `ssgc-service`, which
//! never reads a scenario (ARCHITECTURE.md, "Scenario file"): an a-priori calibration file and a
//! service config, written into the run directory and passed as `--calibration` and `--config`,
//! as any user would.
//!
//! | file | contents |
//! |---|---|
//! | `calibration-in.toml` | true values + the scenario's a-priori errors, σ from its keys (or a copy of `filter.calibration_in`) |
//! | `calibration.toml` | a copy of `calibration-in.toml`: the file the service reads and rewrites at the switch / on `save-calibration` |
//! | `service.toml` | `service.config` (or the defaults) with the scenario's rates, noise model, start mode, switch time and wait strategy |
//!
//! ```
//! use sensors_sim::scenario::Scenario;
//! use ssgc_lab::service_inputs::service_config;
//! use ssgc_service::files::StartMode;
//!
//! let text = include_str!("../../scenarios/default.toml");
//! let scenario = Scenario::from_toml_str(text).unwrap();
//! let config = service_config(&scenario).unwrap();
//! assert_eq!(config.filter.start_mode, StartMode::Calibration);
//! assert_eq!(config.filter.switch_to_correction_at_s, Some(3600.0));
//! assert_eq!(config.noise.pickoff_noise_arcsec, 15.0);
//! ```

use std::path::{Path, PathBuf};

use sensors_sim::scenario::{FilterMode, Scenario};
use ssgc_service::core::vertical::config::ImuGrade;
use ssgc_service::files::{
    format_utc, Calibration, CalibrationError, ConfigError, Estimate, ServiceConfig, StartMode,
};

/// The a-priori calibration the scenario describes.
pub const CALIBRATION_IN: &str = "calibration-in.toml";
/// The calibration file the service reads and updates.
pub const CALIBRATION: &str = "calibration.toml";
/// The service config.
pub const SERVICE_CONFIG: &str = "service.toml";

/// Paths of the files written for the service.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceInputs {
    /// `--config`.
    pub config: PathBuf,
    /// `--calibration`.
    pub calibration: PathBuf,
    /// The untouched a-priori calibration, for the record.
    pub calibration_in: PathBuf,
}

/// Why the service's inputs could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ServiceInputsError {
    /// `service.config` could not be read, or the derived config is invalid or not written.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// `filter.calibration_in` could not be read, or a calibration file not written.
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
}

impl crate::exit::Failure for ServiceInputsError {}

/// The service config for this scenario: `service.config` (or the defaults), overridden with
/// the scenario's rates, sensor noise, mode and wait strategy.
pub fn service_config(scenario: &Scenario) -> Result<ServiceConfig, ConfigError> {
    let mut config = match &scenario.service.config {
        Some(path) => ServiceConfig::load(path)?,
        None => ServiceConfig::default(),
    };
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
    // The instrument's IMU, unless a service config file is given (it then decides): its grade
    // (the filter's error model) and mounting are the service's knowledge of its own hardware.
    if scenario.service.config.is_none() {
        config.imu.grade = match scenario.imu.grade {
            sensors_sim::scenario::ImuGrade::Given => ImuGrade::Given,
            sensors_sim::scenario::ImuGrade::Mems => ImuGrade::Mems,
            sensors_sim::scenario::ImuGrade::Fog => ImuGrade::Fog,
        };
        config.imu.lever_arm_m = scenario.imu.lever_arm_m.unwrap_or([0.0; 3]);
    }
    if let Some(wait) = scenario.service.wait_strategy {
        config.runtime.wait_strategy = wait;
    }
    Ok(config)
}

/// The a-priori calibration: true values plus the scenario's errors, with their σ.
pub fn a_priori_calibration(scenario: &Scenario, label: &str) -> Calibration {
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
        format!("ssgc experiment: a-priori values of {label}"),
    )
}

/// Writes `calibration-in.toml`, `calibration.toml` and `service.toml` into `dir`.
pub fn write_service_inputs(
    scenario: &Scenario,
    label: &str,
    dir: &Path,
) -> Result<ServiceInputs, ServiceInputsError> {
    let inputs = ServiceInputs {
        config: dir.join(SERVICE_CONFIG),
        calibration: dir.join(CALIBRATION),
        calibration_in: dir.join(CALIBRATION_IN),
    };
    let calibration = match &scenario.filter.calibration_in {
        // Loaded and saved again rather than copied: checked now, and the user's file is never
        // the one the service rewrites.
        Some(path) => Calibration::load(path)?,
        None => a_priori_calibration(scenario, label),
    };
    calibration.save(&inputs.calibration_in)?;
    calibration.save(&inputs.calibration)?;
    service_config(scenario)?.save(&inputs.config)?;
    Ok(inputs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ssgc_service::files::WaitStrategy;

    const DEFAULT: &str = include_str!("../../scenarios/default.toml");

    #[test]
    fn a_priori_is_truth_plus_the_given_errors() {
        let scenario = Scenario::from_toml_str(DEFAULT).unwrap();
        let c = a_priori_calibration(&scenario, "default.toml");
        assert!((c.coefficients()[0] - (3.7 + 0.005)).abs() < 1e-12);
        let delta_arcmin = c.misalignment_rad[0].to_degrees() * 60.0;
        assert!((delta_arcmin - 12.0).abs() < 1e-9, "{delta_arcmin}");
        assert!((c.coefficient_sigmas()[0] - 0.006).abs() < 1e-12);
        assert!((c.c_enh_deg_h[1] - (-0.012)).abs() < 1e-12);
        assert_eq!(c.created_utc, "2026-03-20T00:00:00Z");
    }

    #[test]
    fn files_are_written_and_read_back() {
        let dir = std::env::temp_dir().join(format!("ssgc-inputs-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut scenario = Scenario::from_toml_str(DEFAULT).unwrap();
        scenario.service.wait_strategy = Some(WaitStrategy::Hybrid);
        let inputs = write_service_inputs(&scenario, "default.toml", &dir).unwrap();
        let config = ServiceConfig::load(&inputs.config).unwrap();
        assert_eq!(config.runtime.wait_strategy, WaitStrategy::Hybrid);
        assert_eq!(config.noise.ref_heading_noise_arcmin, Some(10.0));
        let calibration = Calibration::load(&inputs.calibration).unwrap();
        assert_eq!(
            calibration,
            Calibration::load(&inputs.calibration_in).unwrap()
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
