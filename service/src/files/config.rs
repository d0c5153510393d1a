//! The service config file (`ssgc-service --config FILE.toml`). Every key has a default, so an
//! empty file (or no `--config`) is the standard service; a misspelt key is an error.
//!
//! | key | default | check |
//! |---|---|---|
//! | `rates.working_rate_hz` | 100 | > 0, period a whole number of ns |
//! | `rates.measurement_rate_hz` | 1 | > 0, period a whole multiple of the working period |
//! | `noise.pickoff_noise_arcsec` | 15 | ≥ 0 |
//! | `noise.roll_pitch_noise_arcsec` | 30 | ≥ 0 |
//! | `noise.position_noise_m` | the aiding sample's σ | ≥ 0 |
//! | `noise.ref_heading_noise_arcmin` | the aiding sample's σ | ≥ 0 |
//! | `filter.start_mode` | `"auto"` (calibration when a reference heading is valid) | `"auto"`, `"calibration"`, `"correction"` |
//! | `filter.switch_to_correction_at_s` | none (switch on command) | > 0, not with start_mode = "correction" |
//! | `filter.gate_probability` | 0.9999 | in (0, 1) |
//! | `filter.iterated_update_sigma_arcmin` | 10 | ≥ 0 |
//! | `filter.iterated_update_max_iterations` | 1 (the plain update; > 1 iterates Gauss–Newton, which makes a coarse start inconsistent: docs/filter-tuning.md) | ≥ 1 |
//! | `filter.consider_parameters_above_sigma_arcmin` | 0 (off); e.g. 3: after a correction-mode start, updates correct ĥ1 only (Schmidt) until the spin-axis σ first falls below it (docs/filter-tuning.md) | ≥ 0 |
//! | `filter.heading_degraded_above_elevation_deg` | 85 (the spin axis's elevation, ≈ 1 − G_K = cos²) | in (0, 90) |
//! | `filter.drift_mapped_with_mean_heading_above_elevation_deg` | 80 | in (0, 90), ≤ the degraded limit |
//! | `filter.recover_after_gated` | 60 (innovations gated in a row; 0 never) | ≥ 0 |
//! | `filter.spin_axis_noise_arcsec_per_sqrt_h` | 0.1 | ≥ 0 |
//! | `filter.coefficient_random_walk_deg_h_per_sqrt_h` | 1e-4 | ≥ 0 |
//! | `filter.misalignment_random_walk_arcsec_per_sqrt_h` | 0 (random constant) | ≥ 0 |
//! | `filter.c_enh_random_walk_deg_h_per_sqrt_h` | 0 (random constant) | ≥ 0 |
//! | `runtime.step_budget_fraction` | 0.5 (of a working period) | in (0, 1] |
//! | `runtime.wait_strategy` | `"event"` | `"event"`, `"hybrid"`, `"busy"` |
//! | `runtime.esg_deadline_periods` | 2 (working periods) | ≥ 1 |
//! | `runtime.aiding_deadline_periods` | 2 (measurement periods) | ≥ 1 |
//! | `runtime.status_rate_hz` | 1 | in (0, working rate] |
//! | `runtime.checkpoint_interval_s` | 60 | > 0 |
//! | `runtime.max_bridge_s` | 60 (longest ESG gap or clock jump bridged by prediction; beyond, the filter restarts from its estimates) | > 0 |
//! | `imu.grade` | `"given"` (roll and pitch of the ESG sample with `noise.roll_pitch_noise_arcsec`: the service as before) | `"given"`, `"mems"`, `"fog"` (the strapdown vertical filter with the grade's error model, docs/vertical.md §4) |
//! | `imu.lever_arm_m` | `[0, 0, 0]` (body axes, m, from the centre of the motion) | finite, ≤ 100 m |
//! | `imu.velocity_sigma_mps` | 0.05 (the aiding velocity's σ) | > 0 |
//! | `runtime.time_resync_samples` | 10 (consecutive samples behind the time base that make a backward clock step of the same publisher accepted) | 1 … 1000 |
//!
//! The spin-axis default, 0.1″/√h (6.5e-17 rad²/s), is 100 times the drift noise that a 10′
//! reference-heading noise injects through the mapping (ALGORITHMS.md §5.2), so leaving that out
//! of Q stays harmless.
//!
//! ```
//! use ssgc_service::files::{ServiceConfig, StartMode};
//!
//! let config = ServiceConfig::from_toml_str("[filter]\nstart_mode = \"correction\"\n")?;
//! assert_eq!(config.filter.start_mode, StartMode::Correction);
//! assert_eq!(config.steps_per_measurement(), 100);
//! assert_eq!(config.esg_deadline_ns(), 20_000_000);
//! # Ok::<(), ssgc_service::files::ConfigError>(())
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use ssgc_config::check::{
    invalid, non_negative, period_ns, positive, working_and_measurement_rates, Check, Invalid,
};
use ssgc_config::one_line_toml_error;

use super::write_atomically;
/// The mode the service enters after INIT (`filter.start_mode`: `"auto"`, `"calibration"`,
/// `"correction"`).
pub use crate::core::estimator::StartMode;
pub use ssgc_config::WaitStrategy;

/// Label of a config that did not come from a file.
const UNNAMED: &str = "config";

/// The service's settings.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ServiceConfig {
    pub rates: Rates,
    pub noise: NoiseModel,
    pub filter: FilterConfig,
    pub runtime: RuntimeConfig,
    #[serde(skip_serializing_if = "ImuSection::is_default")]
    pub imu: ImuSection,
}

/// `[imu]`: where the place vertical comes from (docs/vertical.md §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuSection {
    pub grade: crate::core::vertical::config::ImuGrade,
    pub lever_arm_m: [f64; 3],
    pub velocity_sigma_mps: f64,
}

impl Default for ImuSection {
    fn default() -> Self {
        ImuSection {
            grade: crate::core::vertical::config::ImuGrade::Given,
            lever_arm_m: [0.0; 3],
            velocity_sigma_mps: 0.05,
        }
    }
}

impl ImuSection {
    fn is_default(&self) -> bool {
        *self == ImuSection::default()
    }

    /// The vertical filter's configuration (`None` with `grade = "given"`).
    pub fn vertical_config(&self) -> Option<crate::core::vertical::config::VerticalConfig> {
        let mut cfg =
            crate::core::vertical::config::VerticalConfig::for_grade(self.grade, self.lever_arm_m)?;
        cfg.velocity_sigma_mps = self.velocity_sigma_mps;
        Some(cfg)
    }
}

/// `[rates]`: the rates the service expects of the simulator or the sensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Rates {
    pub working_rate_hz: f64,
    pub measurement_rate_hz: f64,
}

impl Default for Rates {
    fn default() -> Self {
        Rates {
            working_rate_hz: 100.0,
            measurement_rate_hz: 1.0,
        }
    }
}

/// `[noise]`: the sensor noise model the filter's R is built from (1σ, white).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseModel {
    pub pickoff_noise_arcsec: f64,
    pub roll_pitch_noise_arcsec: f64,
    /// `None`: the σ the aiding sample carries.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position_noise_m: Option<f64>,
    /// `None`: the σ the aiding sample carries.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ref_heading_noise_arcmin: Option<f64>,
}

impl Default for NoiseModel {
    fn default() -> Self {
        NoiseModel {
            pickoff_noise_arcsec: 15.0,
            roll_pitch_noise_arcsec: 30.0,
            position_noise_m: None,
            ref_heading_noise_arcmin: None,
        }
    }
}

/// `[filter]`: modes, gating and process noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterConfig {
    pub start_mode: StartMode,
    /// Seconds after the start of calibration; `None`: only on command.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub switch_to_correction_at_s: Option<f64>,
    /// χ² gate: innovations less probable than this are rejected.
    pub gate_probability: f64,
    /// Iterate the update while the spin-axis σ exceeds this (ALGORITHMS.md §5.3).
    pub iterated_update_sigma_arcmin: f64,
    pub iterated_update_max_iterations: u32,
    /// After a correction-mode start, updates correct ĥ1 only (Schmidt, the parameters
    /// considered) until the spin-axis σ first falls below this; 0: off.
    pub consider_parameters_above_sigma_arcmin: f64,
    /// The heading is flagged degraded, and the drift mapped with the last good one, while the
    /// spin axis is steeper than this in the level frame (the triad carries no azimuth at 90°).
    pub heading_degraded_above_elevation_deg: f64,
    /// Above this spin-axis elevation the drift is mapped with the mean heading of the last
    /// well-conditioned minute, not the fixed point (which would feed ĥ1's error back).
    pub drift_mapped_with_mean_heading_above_elevation_deg: f64,
    /// Innovations gated in a row before the covariance is re-opened; 0 never.
    pub recover_after_gated: u32,
    pub spin_axis_noise_arcsec_per_sqrt_h: f64,
    pub coefficient_random_walk_deg_h_per_sqrt_h: f64,
    pub misalignment_random_walk_arcsec_per_sqrt_h: f64,
    pub c_enh_random_walk_deg_h_per_sqrt_h: f64,
}

impl Default for FilterConfig {
    fn default() -> Self {
        FilterConfig {
            start_mode: StartMode::Auto,
            switch_to_correction_at_s: None,
            gate_probability: 0.9999,
            iterated_update_sigma_arcmin: 10.0,
            iterated_update_max_iterations: 1,
            consider_parameters_above_sigma_arcmin: 0.0,
            heading_degraded_above_elevation_deg: 85.0,
            drift_mapped_with_mean_heading_above_elevation_deg: 80.0,
            recover_after_gated: 60,
            spin_axis_noise_arcsec_per_sqrt_h: 0.1,
            coefficient_random_walk_deg_h_per_sqrt_h: 1e-4,
            misalignment_random_walk_arcsec_per_sqrt_h: 0.0,
            c_enh_random_walk_deg_h_per_sqrt_h: 0.0,
        }
    }
}

/// `[runtime]`: the process shell (deadlines, waiting, publishing, checkpoints).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RuntimeConfig {
    /// Fraction of a working period one step may take before it counts as an overrun.
    pub step_budget_fraction: f64,
    pub wait_strategy: WaitStrategy,
    /// A missing ESG sample is reported after this many working periods.
    pub esg_deadline_periods: f64,
    /// A missing aiding message is reported after this many measurement periods.
    pub aiding_deadline_periods: f64,
    pub status_rate_hz: f64,
    pub checkpoint_interval_s: f64,
    /// Longest interval between two ESG samples (gap or clock jump, either way) that
    /// prediction bridges; beyond it the filter restarts from its estimates.
    pub max_bridge_s: f64,
    /// Consecutive samples of the same publisher behind the time base that make it step back.
    pub time_resync_samples: u32,
}

impl Default for RuntimeConfig {
    fn default() -> Self {
        RuntimeConfig {
            step_budget_fraction: 0.5,
            wait_strategy: WaitStrategy::Event,
            esg_deadline_periods: 2.0,
            aiding_deadline_periods: 2.0,
            status_rate_hz: 1.0,
            checkpoint_interval_s: 60.0,
            max_bridge_s: 60.0,
            time_resync_samples: 10,
        }
    }
}

/// Why a config file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read, or not written.
    #[error("{}: {action}: {source}", path.display())]
    Io {
        path: PathBuf,
        action: &'static str,
        source: std::io::Error,
    },
    /// Not valid TOML, an unknown key, or a value of the wrong type.
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    /// A value out of its range, or inconsistent with another.
    #[error("{file}: invalid `{key}`: {reason}")]
    Invalid {
        file: String,
        key: String,
        reason: String,
    },
}

impl ServiceConfig {
    /// Parses and checks a config from TOML text.
    pub fn from_toml_str(text: &str) -> Result<ServiceConfig, ConfigError> {
        Self::parse(text, UNNAMED)
    }

    /// Reads and checks a config file.
    pub fn load(path: impl AsRef<Path>) -> Result<ServiceConfig, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            action: "cannot read",
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Writes the config (e.g. the one `ssgc experiment` derives from a scenario), atomically.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), ConfigError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        self.validate()
            .map_err(|Invalid { key, reason }| ConfigError::Invalid {
                file: file.clone(),
                key,
                reason,
            })?;
        // Cannot fail for this struct (floats, integers, strings, tables).
        let text = toml::to_string(self).map_err(|e| ConfigError::Invalid {
            file,
            key: "config".to_string(),
            reason: e.to_string(),
        })?;
        write_atomically(path, text.as_bytes()).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            action: "cannot write",
            source,
        })
    }

    fn parse(text: &str, file: &str) -> Result<ServiceConfig, ConfigError> {
        let config: ServiceConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            file: file.to_string(),
            message: one_line_toml_error(text, &e),
        })?;
        config
            .validate()
            .map_err(|Invalid { key, reason }| ConfigError::Invalid {
                file: file.to_string(),
                key,
                reason,
            })?;
        Ok(config)
    }

    /// The checks of the module table.
    fn validate(&self) -> Check {
        let rates = &self.rates;
        working_and_measurement_rates(
            ("rates.working_rate_hz", rates.working_rate_hz),
            ("rates.measurement_rate_hz", rates.measurement_rate_hz),
        )?;

        let noise = &self.noise;
        non_negative("noise.pickoff_noise_arcsec", noise.pickoff_noise_arcsec)?;
        non_negative(
            "noise.roll_pitch_noise_arcsec",
            noise.roll_pitch_noise_arcsec,
        )?;
        if let Some(sigma) = noise.position_noise_m {
            non_negative("noise.position_noise_m", sigma)?;
        }
        if let Some(sigma) = noise.ref_heading_noise_arcmin {
            non_negative("noise.ref_heading_noise_arcmin", sigma)?;
        }

        let imu = &self.imu;
        if imu
            .lever_arm_m
            .iter()
            .any(|x| !x.is_finite() || x.abs() > 100.0)
        {
            return Err(invalid(
                "imu.lever_arm_m",
                format!(
                    "must be finite and within ±100 m (got {:?})",
                    imu.lever_arm_m
                ),
            ));
        }
        positive("imu.velocity_sigma_mps", imu.velocity_sigma_mps)?;

        let filter = &self.filter;
        if let Some(at_s) = filter.switch_to_correction_at_s {
            positive("filter.switch_to_correction_at_s", at_s)?;
            if filter.start_mode == StartMode::Correction {
                return Err(invalid(
                    "filter.switch_to_correction_at_s",
                    "the service starts in correction mode: there is nothing to switch from"
                        .to_string(),
                ));
            }
        }
        let p = filter.gate_probability;
        if !(p > 0.0 && p < 1.0) {
            return Err(invalid(
                "filter.gate_probability",
                format!("must be within (0, 1) (got {p})"),
            ));
        }
        non_negative(
            "filter.iterated_update_sigma_arcmin",
            filter.iterated_update_sigma_arcmin,
        )?;
        let e = filter.heading_degraded_above_elevation_deg;
        if !(e > 0.0 && e < 90.0) {
            return Err(invalid(
                "filter.heading_degraded_above_elevation_deg",
                format!("must be within (0, 90) degrees (got {e})"),
            ));
        }
        let m = filter.drift_mapped_with_mean_heading_above_elevation_deg;
        if !(m > 0.0 && m <= e) {
            return Err(invalid(
                "filter.drift_mapped_with_mean_heading_above_elevation_deg",
                format!("must be within (0, heading_degraded_above_elevation_deg = {e}] (got {m})"),
            ));
        }
        non_negative(
            "filter.consider_parameters_above_sigma_arcmin",
            filter.consider_parameters_above_sigma_arcmin,
        )?;
        if filter.iterated_update_max_iterations == 0 {
            return Err(invalid(
                "filter.iterated_update_max_iterations",
                "must be ≥ 1 (1 is the plain linear update)".to_string(),
            ));
        }
        for (key, value) in [
            (
                "filter.spin_axis_noise_arcsec_per_sqrt_h",
                filter.spin_axis_noise_arcsec_per_sqrt_h,
            ),
            (
                "filter.coefficient_random_walk_deg_h_per_sqrt_h",
                filter.coefficient_random_walk_deg_h_per_sqrt_h,
            ),
            (
                "filter.misalignment_random_walk_arcsec_per_sqrt_h",
                filter.misalignment_random_walk_arcsec_per_sqrt_h,
            ),
            (
                "filter.c_enh_random_walk_deg_h_per_sqrt_h",
                filter.c_enh_random_walk_deg_h_per_sqrt_h,
            ),
        ] {
            non_negative(key, value)?;
        }

        let runtime = &self.runtime;
        let budget = runtime.step_budget_fraction;
        if !(budget > 0.0 && budget <= 1.0) {
            return Err(invalid(
                "runtime.step_budget_fraction",
                format!("must be within (0, 1] (got {budget})"),
            ));
        }
        for (key, periods) in [
            ("runtime.esg_deadline_periods", runtime.esg_deadline_periods),
            (
                "runtime.aiding_deadline_periods",
                runtime.aiding_deadline_periods,
            ),
        ] {
            if !(periods >= 1.0 && periods.is_finite()) {
                return Err(invalid(
                    key,
                    format!(
                        "must be ≥ 1: a shorter deadline fires on every sample (got {periods})"
                    ),
                ));
            }
        }
        positive("runtime.status_rate_hz", runtime.status_rate_hz)?;
        if runtime.status_rate_hz > rates.working_rate_hz {
            return Err(invalid(
                "runtime.status_rate_hz",
                format!(
                    "must not exceed the working rate {} Hz (got {})",
                    rates.working_rate_hz, runtime.status_rate_hz
                ),
            ));
        }
        positive(
            "runtime.checkpoint_interval_s",
            runtime.checkpoint_interval_s,
        )?;
        positive("runtime.max_bridge_s", runtime.max_bridge_s)?;
        if !(1..=1000).contains(&runtime.time_resync_samples) {
            return Err(invalid(
                "runtime.time_resync_samples",
                format!(
                    "must be within 1 … 1000 (got {})",
                    runtime.time_resync_samples
                ),
            ));
        }
        Ok(())
    }

    pub fn working_period_ns(&self) -> u64 {
        period_ns(self.rates.working_rate_hz)
    }

    pub fn measurement_period_ns(&self) -> u64 {
        period_ns(self.rates.measurement_rate_hz)
    }

    /// Working steps per measurement (aiding message).
    pub fn steps_per_measurement(&self) -> u64 {
        self.measurement_period_ns() / self.working_period_ns()
    }

    /// How long the service waits for an ESG sample before flagging `ESG_STALE`.
    pub fn esg_deadline_ns(&self) -> u64 {
        (self.runtime.esg_deadline_periods * self.working_period_ns() as f64).round() as u64
    }

    /// How long the service waits for an aiding message before flagging `AIDING_STALE`.
    pub fn aiding_deadline_ns(&self) -> u64 {
        (self.runtime.aiding_deadline_periods * self.measurement_period_ns() as f64).round() as u64
    }

    /// `runtime.max_bridge_s` in ns.
    pub fn max_bridge_ns(&self) -> u64 {
        (self.runtime.max_bridge_s * 1e9).min(u64::MAX as f64) as u64
    }

    /// The time one working step may take.
    pub fn step_budget_ns(&self) -> u64 {
        (self.runtime.step_budget_fraction * self.working_period_ns() as f64).round() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn error_of(text: &str) -> ConfigError {
        let error = ServiceConfig::from_toml_str(text).expect_err("must be rejected");
        assert!(!error.to_string().contains('\n'), "not one line: {error}");
        error
    }

    fn invalid_key(text: &str) -> String {
        match error_of(text) {
            ConfigError::Invalid { key, .. } => key,
            other => panic!("expected Invalid, got {other}"),
        }
    }

    #[test]
    fn empty_file_is_the_default() {
        let config = ServiceConfig::from_toml_str("").unwrap();
        assert_eq!(config, ServiceConfig::default());
        assert_eq!(config.rates.working_rate_hz, 100.0);
        assert_eq!(config.noise.pickoff_noise_arcsec, 15.0);
        assert_eq!(config.noise.roll_pitch_noise_arcsec, 30.0);
        assert_eq!(config.noise.position_noise_m, None);
        assert_eq!(config.filter.start_mode, StartMode::Auto);
        assert_eq!(config.filter.gate_probability, 0.9999);
        assert_eq!(config.filter.iterated_update_sigma_arcmin, 10.0);
        assert_eq!(config.runtime.wait_strategy, WaitStrategy::Event);
        assert_eq!(config.runtime.checkpoint_interval_s, 60.0);
        assert_eq!(config.aiding_deadline_ns(), 2_000_000_000);
        assert_eq!(config.step_budget_ns(), 5_000_000);
    }

    #[test]
    fn the_imu_section_chooses_the_vertical() {
        use crate::core::vertical::config::ImuGrade;
        let given = ServiceConfig::from_toml_str("").unwrap();
        assert_eq!(given.imu.grade, ImuGrade::Given);
        assert!(given.imu.vertical_config().is_none());
        // The default writes no [imu]: saved configs stay as they were.
        assert!(!toml::to_string(&given).unwrap().contains("imu"));
        let fog = ServiceConfig::from_toml_str(
            "[imu]\ngrade = \"fog\"\nlever_arm_m = [0, 0, 5]\nvelocity_sigma_mps = 0.1\n",
        )
        .unwrap();
        let cfg = fog.imu.vertical_config().unwrap();
        assert_eq!(cfg.lever_arm_m, [0.0, 0.0, 5.0]);
        assert_eq!(cfg.velocity_sigma_mps, 0.1);
        let text = toml::to_string(&fog).unwrap();
        assert_eq!(ServiceConfig::from_toml_str(&text).unwrap(), fog);
        assert_eq!(
            invalid_key("[imu]\ngrade = \"mems\"\nlever_arm_m = [0, 0, 1e9]\n"),
            "imu.lever_arm_m"
        );
        assert_eq!(
            invalid_key("[imu]\nvelocity_sigma_mps = 0\n"),
            "imu.velocity_sigma_mps"
        );
        assert!(matches!(
            error_of("[imu]\ngrade = \"tactical\"\n"),
            ConfigError::Parse { .. }
        ));
    }

    #[test]
    fn a_partial_section_keeps_the_other_defaults() {
        let config = ServiceConfig::from_toml_str(
            "[noise]\nposition_noise_m = 3\n[rates]\nmeasurement_rate_hz = 2\n",
        )
        .unwrap();
        assert_eq!(config.noise.position_noise_m, Some(3.0));
        assert_eq!(config.noise.pickoff_noise_arcsec, 15.0);
        assert_eq!(config.steps_per_measurement(), 50);
    }

    #[test]
    fn save_and_load_round_trip() {
        let mut config = ServiceConfig::default();
        config.noise.pickoff_noise_arcsec = 0.0;
        config.noise.position_noise_m = Some(10.0);
        config.filter.start_mode = StartMode::Calibration;
        config.filter.switch_to_correction_at_s = Some(3600.0);
        config.runtime.wait_strategy = WaitStrategy::Busy;
        let dir = std::env::temp_dir().join(format!("ssgc-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("service.toml");
        config.save(&path).unwrap();
        assert_eq!(ServiceConfig::load(&path).unwrap(), config);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn parse_errors_name_the_key() {
        let message = error_of("[runtime]\nwait_strategy = \"spin\"\n").to_string();
        assert!(
            message.starts_with(
                "config: invalid value for `runtime.wait_strategy`: unknown variant `spin`"
            ),
            "{message}"
        );
        let message = error_of("[filter]\ngate_probability = \"high\"\n").to_string();
        assert!(
            message.contains("invalid type for `filter.gate_probability`: expected a number"),
            "{message}"
        );
        let message = error_of("[filter]\ngate = 0.99\n").to_string();
        assert!(message.contains("unknown key `filter.gate`"), "{message}");
        let message = error_of("[rate]\n").to_string();
        assert!(message.contains("unknown key `rate`"), "{message}");
        let message = error_of("[filter]\niterated_update_max_iterations = -1\n").to_string();
        assert!(
            message.contains("`filter.iterated_update_max_iterations`"),
            "{message}"
        );
    }

    #[test]
    fn range_checks_name_the_key() {
        let cases = [
            ("[rates]\nworking_rate_hz = 0", "rates.working_rate_hz"),
            (
                "[rates]\nmeasurement_rate_hz = 3",
                "rates.measurement_rate_hz",
            ),
            (
                "[rates]\nmeasurement_rate_hz = 0.3",
                "rates.measurement_rate_hz",
            ),
            (
                "[noise]\npickoff_noise_arcsec = -1",
                "noise.pickoff_noise_arcsec",
            ),
            ("[noise]\nposition_noise_m = nan", "noise.position_noise_m"),
            ("[filter]\ngate_probability = 1", "filter.gate_probability"),
            (
                "[filter]\nstart_mode = \"correction\"\nswitch_to_correction_at_s = 10",
                "filter.switch_to_correction_at_s",
            ),
            (
                "[filter]\nswitch_to_correction_at_s = 0",
                "filter.switch_to_correction_at_s",
            ),
            (
                "[filter]\niterated_update_max_iterations = 0",
                "filter.iterated_update_max_iterations",
            ),
            (
                "[filter]\ncoefficient_random_walk_deg_h_per_sqrt_h = -1e-4",
                "filter.coefficient_random_walk_deg_h_per_sqrt_h",
            ),
            (
                "[runtime]\nstep_budget_fraction = 1.5",
                "runtime.step_budget_fraction",
            ),
            (
                "[runtime]\nesg_deadline_periods = 0.5",
                "runtime.esg_deadline_periods",
            ),
            ("[runtime]\nstatus_rate_hz = 1000", "runtime.status_rate_hz"),
            (
                "[runtime]\ncheckpoint_interval_s = 0",
                "runtime.checkpoint_interval_s",
            ),
            ("[runtime]\nmax_bridge_s = -1", "runtime.max_bridge_s"),
            (
                "[runtime]\ntime_resync_samples = 0",
                "runtime.time_resync_samples",
            ),
        ];
        for (text, key) in cases {
            assert_eq!(invalid_key(text), key, "{text}");
        }
    }

    #[test]
    fn missing_file_is_an_io_error() {
        let error = ServiceConfig::load("/nonexistent/service.toml").unwrap_err();
        assert!(matches!(error, ConfigError::Io { .. }));
        assert!(error
            .to_string()
            .starts_with("/nonexistent/service.toml: cannot read: "));
    }
}
