//! The scenario file: everything that makes a simulator run reproducible (ARCHITECTURE.md,
//! "Scenario file"). The simulator reads all of it; `ssgc experiment` also turns `[filter]` and
//! `[service]` into the a-priori calibration file and the options it passes to `ssgc-service`
//! (the service itself never reads a scenario).
//!
//! A misspelt key, a wrong type or an out-of-range value is an error whose one-line message
//! names the file and the key, so a typo can never silently fall back to a default.
//!
//! ```
//! use sensors_sim::scenario::{FilterMode, Scenario};
//!
//! let scenario = Scenario::from_toml_str(
//!     r#"
//!     [time]
//!     epoch_utc = "2026-03-20T00:00:00Z"
//!     duration_h = 1
//!     [site]
//!     lat_deg = 59.93
//!     lon_deg = 30.3
//!     [esg]
//!     k0 = 3.7
//!     k1N = 0.1
//!     k2 = -1
//!     k3N = 0.2
//!     k4 = 3.72
//!     k5N = 0.3
//!     mu12 = 0.2
//!     mu23 = 0.2
//!     mu31 = 0.2
//!     nu12 = 0.1
//!     nu23 = 0.1
//!     nu31 = 0.1
//!     "#,
//! )?;
//! assert_eq!(scenario.working_period_ns(), 10_000_000);
//! assert_eq!(scenario.steps_per_measurement(), 100);
//! assert_eq!(scenario.working_steps(), 360_000);
//! assert_eq!(scenario.filter.mode, FilterMode::Calibration);
//!
//! let typo = Scenario::from_toml_str("[time]\nepoch_utc = \"2026-03-20T00:00:00Z\"\nduraton_h = 1\n");
//! assert!(typo.unwrap_err().to_string().contains("`time.duraton_h`"));
//! # Ok::<(), sensors_sim::scenario::ScenarioError>(())
//! ```
//!
//! # Keys and defaults
//!
//! Required: `time.epoch_utc`, `time.duration_h`, `site.lat_deg`, `site.lon_deg` and the twelve
//! `[esg]` coefficients. Every noise defaults to 0, so a scenario is noise-free unless it says
//! otherwise.
//!
//! | key | default | check |
//! |---|---|---|
//! | `seed` | 1 | |
//! | `time.epoch_utc` (RFC 3339 string) | required | at or after 1970 |
//! | `time.duration_h` | required | > 0 |
//! | `time.working_rate_hz` | 100 | > 0, period a whole number of ns |
//! | `time.measurement_rate_hz` | 1 | > 0, period a whole multiple of the working period |
//! | `site.lat_deg`, `site.lon_deg` | required | within ±90°, ±180° |
//! | `site.height_m` | 0 | finite |
//! | `motion.heading_deg` | 0 | in [0, 360) |
//! | `motion.speed_kn` (course = heading) | 0 | ≥ 0 |
//! | `motion.{roll,pitch,yaw}_amp_deg` | 0 | ≥ 0 |
//! | `motion.{roll,pitch,yaw}_period_s` | 10, 7, 15 (the paper's rolling) | > 0 |
//! | `[[motion.turns]]` `at_h`, `to_heading_deg`, `rate_deg_s` | none | in the run and increasing, [0, 360), > 0 |
//! | `esg.k0` … `esg.nu31` (deg/h) | required | finite |
//! | `esg.c_enh_deg_h` `[E, N, H]` | 0 | finite |
//! | `esg.misalignment_arcmin` | 0 | finite |
//! | `esg.modulation_period_s` | 600 | > 0 |
//! | `esg.pickoff_noise_arcsec`, `esg.drift_random_walk_deg_h_per_sqrt_h` | 0 | ≥ 0 |
//! | `imu.roll_pitch_noise_arcsec`, `imu.accel_noise_mps2` | 0 | ≥ 0 |
//! | `imu.grade` | `"given"` | `"given"`, `"mems"` or `"fog"` (docs/vertical.md §2) |
//! | `imu.lever_arm_m` `[x, y, z]` | 0 | finite; `mems`/`fog` only |
//! | `imu.gyro_bias_deg_h`, `…_instability_deg_h`, `arw_deg_per_sqrt_h`, `accel_bias_ug`, `…_instability_ug`, `vrw_mps_per_sqrt_h`, `…_scale_factor_ppm`, `…_misalignment_urad` | the grade's preset | ≥ 0; `mems`/`fog` only |
//! | `imu.gyro_instability_time_s`, `imu.accel_instability_time_s` | 3600 | > 0; `mems`/`fog` only |
//! | `aiding.position_noise_m`, `aiding.ref_heading_noise_arcmin` | 0 | ≥ 0 |
//! | `aiding.ref_heading_until_h` | whole run | in [0, duration] |
//! | `filter.mode` | `"calibration"` | `"calibration"` or `"correction"` |
//! | `filter.switch_to_correction_at_h` | none | in (0, duration), calibration mode only |
//! | `filter.a_priori_error_deg_h` (12) | 0 | finite |
//! | `filter.a_priori_misalignment_error_arcmin` | −misalignment (δ̂ = 0) | finite |
//! | `filter.a_priori_c_enh_error_deg_h` | −C_ENH (Ĉ = 0) | finite |
//! | `filter.initial_heading_error_arcmin` | 0 | finite |
//! | `filter.initial_heading_sigma_arcmin` | 1.2 × \|error\|, at least 0.1′ | > 0 |
//! | `filter.a_priori_sigma_deg_h` (12), `…_c_enh_sigma_deg_h` (3) | 1.2 × \|error\|, at least 1e-4 deg/h | > 0 |
//! | `filter.a_priori_misalignment_sigma_arcmin` (3) | 1.2 × \|error\|, at least 0.1′ | > 0 |
//! | `filter.calibration_in` | none | path, relative to the scenario file |
//! | `service.config` | none | path of a service config, relative to the scenario file |
//! | `service.wait_strategy` | the config's | `"event"`, `"hybrid"` or `"busy"` |
//!
//! Errors are "a-priori value − true value", the sign convention of the filter's error state.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use ssgc_config::check::Invalid;
use ssgc_config::one_line_toml_error;

mod a_priori;
mod spec;
mod validate;

/// The coefficient keys in the fixed order of every `[f64; 12]` (ALGORITHMS.md §5.2).
pub use esg_model::drift_model::COEFF_NAMES as COEFFICIENT_NAMES;
pub use spec::{
    AidingSpec, EpochUtc, EsgSpec, FilterMode, FilterSpec, ImuGrade, ImuSpec, MotionSpec,
    ServiceSpec, SiteSpec, TimeSpec, Turn,
};
/// How the service waits for samples (the service config's `runtime.wait_strategy`).
pub use ssgc_config::WaitStrategy;

const NS_PER_S: f64 = 1e9;
const S_PER_H: f64 = 3600.0;
const ARCMIN_TO_RAD: f64 = std::f64::consts::PI / (180.0 * 60.0);
/// Label of a scenario that did not come from a file.
const UNNAMED: &str = "scenario";

/// A scenario file, parsed and checked.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Seed of every random source of the simulator.
    #[serde(default = "default_seed")]
    pub seed: u64,
    pub time: TimeSpec,
    pub site: SiteSpec,
    #[serde(default)]
    pub motion: MotionSpec,
    pub esg: EsgSpec,
    #[serde(default)]
    pub imu: ImuSpec,
    #[serde(default)]
    pub aiding: AidingSpec,
    #[serde(default)]
    pub filter: FilterSpec,
    /// Settings the experiment passes on to `ssgc-service`.
    #[serde(default)]
    pub service: ServiceSpec,
}

/// Why a scenario could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// Not valid TOML, a missing or unknown key, or a value of the wrong type.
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

impl Scenario {
    /// Parses and checks a scenario from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        Self::parse(text, UNNAMED)
    }

    /// Reads a scenario file. Relative paths inside it are taken relative to its directory.
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut scenario = Self::parse(&text, &path.display().to_string())?;
        let dir = path.parent().unwrap_or(Path::new(""));
        for file in [
            &mut scenario.filter.calibration_in,
            &mut scenario.service.config,
        ]
        .into_iter()
        .flatten()
        {
            if file.is_relative() {
                *file = dir.join(&*file);
            }
        }
        Ok(scenario)
    }

    fn parse(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
        let scenario: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            file: file.to_string(),
            message: one_line_toml_error(text, &e),
        })?;
        scenario
            .validate()
            .map_err(|Invalid { key, reason }| ScenarioError::Invalid {
                file: file.to_string(),
                key,
                reason,
            })?;
        Ok(scenario)
    }

    /// The scenario's t = 0 in UTC ns since the Unix epoch.
    pub fn epoch_ns(&self) -> u64 {
        self.time.epoch_utc.unix_ns()
    }

    /// Run length, ns.
    pub fn duration_ns(&self) -> u64 {
        (self.time.duration_h * S_PER_H * NS_PER_S).round() as u64
    }

    pub fn working_period_ns(&self) -> u64 {
        ssgc_config::check::period_ns(self.time.working_rate_hz)
    }

    pub fn measurement_period_ns(&self) -> u64 {
        ssgc_config::check::period_ns(self.time.measurement_rate_hz)
    }

    /// Working steps in the run (the last partial step, if any, is not run).
    pub fn working_steps(&self) -> u64 {
        self.duration_ns() / self.working_period_ns()
    }

    /// Working steps per measurement (aiding message).
    pub fn steps_per_measurement(&self) -> u64 {
        self.measurement_period_ns() / self.working_period_ns()
    }
}

fn default_seed() -> u64 {
    1
}

#[cfg(test)]
mod tests;
