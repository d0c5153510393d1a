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

use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use time::format_description::well_known::Rfc3339;
use time::OffsetDateTime;

const NS_PER_S: f64 = 1e9;
const S_PER_H: f64 = 3600.0;
const ARCMIN_TO_RAD: f64 = std::f64::consts::PI / (180.0 * 60.0);
/// Floors of the default a-priori σ (ARCHITECTURE.md): a zero error must not give a zero σ.
const SIGMA_FLOOR_DEG_H: f64 = 1e-4;
const SIGMA_FLOOR_ARCMIN: f64 = 0.1;
/// Default σ = this × |a-priori error| (ARCHITECTURE.md).
const SIGMA_PER_ERROR: f64 = 1.2;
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

/// `[time]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    pub epoch_utc: EpochUtc,
    pub duration_h: f64,
    #[serde(default = "default_working_rate_hz")]
    pub working_rate_hz: f64,
    #[serde(default = "default_measurement_rate_hz")]
    pub measurement_rate_hz: f64,
}

/// The scenario's t = 0, parsed from RFC 3339 when the file is read, so a bad date is reported
/// with its key like any other parse error. Both `"2026-03-20T00:00:00Z"` and the bare TOML
/// datetime `2026-03-20T00:00:00Z` are accepted; a time without an offset is not (it is not UTC).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpochUtc {
    unix_ns: u64,
}

impl EpochUtc {
    /// Parses an RFC 3339 time into UTC ns since the Unix epoch.
    pub fn parse(text: &str) -> Result<EpochUtc, String> {
        let parsed = OffsetDateTime::parse(text, &Rfc3339)
            .map_err(|e| format!("`{text}` is not an RFC 3339 UTC time ({e})"))?;
        u64::try_from(parsed.unix_timestamp_nanos())
            .map(|unix_ns| EpochUtc { unix_ns })
            .map_err(|_| format!("`{text}` is before 1970 or after 2554"))
    }

    /// UTC nanoseconds since the Unix epoch (the bus's `t_ns` scale).
    pub fn unix_ns(self) -> u64 {
        self.unix_ns
    }
}

impl<'de> Deserialize<'de> for EpochUtc {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::{self, value::MapAccessDeserializer, MapAccess, Visitor};

        struct EpochVisitor;
        impl<'de> Visitor<'de> for EpochVisitor {
            type Value = EpochUtc;

            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an RFC 3339 UTC time such as \"2026-03-20T00:00:00Z\"")
            }

            fn visit_str<E: de::Error>(self, text: &str) -> Result<EpochUtc, E> {
                EpochUtc::parse(text).map_err(E::custom)
            }

            /// A bare TOML datetime reaches serde as a map: let `toml` decode it.
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<EpochUtc, A::Error> {
                let datetime = toml::value::Datetime::deserialize(MapAccessDeserializer::new(map))?;
                EpochUtc::parse(&datetime.to_string()).map_err(de::Error::custom)
            }
        }
        deserializer.deserialize_any(EpochVisitor)
    }
}

/// `[site]`: the (fixed) position of the moored or starting vehicle.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteSpec {
    pub lat_deg: f64,
    pub lon_deg: f64,
    #[serde(default)]
    pub height_m: f64,
}

/// `[motion]`: straight course plus harmonic rolling, and optional turns.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionSpec {
    pub heading_deg: f64,
    pub speed_kn: f64,
    pub roll_amp_deg: f64,
    pub roll_period_s: f64,
    pub pitch_amp_deg: f64,
    pub pitch_period_s: f64,
    pub yaw_amp_deg: f64,
    pub yaw_period_s: f64,
    pub turns: Vec<Turn>,
}

impl Default for MotionSpec {
    fn default() -> Self {
        MotionSpec {
            heading_deg: 0.0,
            speed_kn: 0.0,
            roll_amp_deg: 0.0,
            roll_period_s: 10.0,
            pitch_amp_deg: 0.0,
            pitch_period_s: 7.0,
            yaw_amp_deg: 0.0,
            yaw_period_s: 15.0,
            turns: Vec::new(),
        }
    }
}

/// `[[motion.turns]]`: from `at_h`, turn at `rate_deg_s` until the heading is `to_heading_deg`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Turn {
    pub at_h: f64,
    pub to_heading_deg: f64,
    pub rate_deg_s: f64,
}

/// `[esg]`: the true gyro (drift model of ALGORITHMS.md §3, C_ENH, pickoff).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EsgSpec {
    pub k0: f64,
    #[serde(rename = "k1N")]
    pub k1n: f64,
    pub k2: f64,
    #[serde(rename = "k3N")]
    pub k3n: f64,
    pub k4: f64,
    #[serde(rename = "k5N")]
    pub k5n: f64,
    pub mu12: f64,
    pub mu23: f64,
    pub mu31: f64,
    pub nu12: f64,
    pub nu23: f64,
    pub nu31: f64,
    /// `[E, N, H]`, deg/h.
    #[serde(default)]
    pub c_enh_deg_h: [f64; 3],
    #[serde(default)]
    pub misalignment_arcmin: [f64; 3],
    #[serde(default = "default_modulation_period_s")]
    pub modulation_period_s: f64,
    #[serde(default)]
    pub pickoff_noise_arcsec: f64,
    #[serde(default)]
    pub drift_random_walk_deg_h_per_sqrt_h: f64,
}

/// `[imu]`: the vertical source and the accelerometers.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuSpec {
    pub roll_pitch_noise_arcsec: f64,
    pub accel_noise_mps2: f64,
}

/// `[aiding]`: position and reference heading (GPS compass).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AidingSpec {
    pub position_noise_m: f64,
    pub ref_heading_noise_arcmin: f64,
    /// The reference heading is published until then; `None`: for the whole run.
    pub ref_heading_until_h: Option<f64>,
}

/// The service's start-up mode in an experiment.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FilterMode {
    #[default]
    Calibration,
    Correction,
}

/// `[filter]`: the experiment's a-priori knowledge, given to the service as any user would.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterSpec {
    pub mode: FilterMode,
    pub switch_to_correction_at_h: Option<f64>,
    pub a_priori_error_deg_h: [f64; 12],
    /// `None`: the whole misalignment is unknown (δ̂ = 0).
    pub a_priori_misalignment_error_arcmin: Option<[f64; 3]>,
    /// `None`: the whole C_ENH is unknown (Ĉ = 0).
    pub a_priori_c_enh_error_deg_h: Option<[f64; 3]>,
    /// Error of the coarse heading sent with `COARSE_HEADING_VALID` at a correction-mode start.
    pub initial_heading_error_arcmin: f64,
    pub initial_heading_sigma_arcmin: Option<f64>,
    /// A calibration file to start from instead of the a-priori values above.
    pub calibration_in: Option<PathBuf>,
    pub a_priori_sigma_deg_h: Option<[f64; 12]>,
    pub a_priori_misalignment_sigma_arcmin: Option<[f64; 3]>,
    pub a_priori_c_enh_sigma_deg_h: Option<[f64; 3]>,
}

/// `[service]`: kept small on purpose; anything else belongs in the service config file.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ServiceSpec {
    /// Passed as `ssgc-service --config`.
    pub config: Option<PathBuf>,
    /// Overrides the config's `runtime.wait_strategy`.
    pub wait_strategy: Option<WaitStrategy>,
}

/// How the service waits for samples (the service config's `runtime.wait_strategy`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WaitStrategy {
    Event,
    Hybrid,
    Busy,
}

impl WaitStrategy {
    /// The spelling in TOML files.
    pub fn as_str(self) -> &'static str {
        match self {
            WaitStrategy::Event => "event",
            WaitStrategy::Hybrid => "hybrid",
            WaitStrategy::Busy => "busy",
        }
    }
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
            .map_err(|(key, reason)| ScenarioError::Invalid {
                file: file.to_string(),
                key,
                reason,
            })?;
        Ok(scenario)
    }

    /// The range and consistency checks of the module table; `Err((key, reason))`.
    fn validate(&self) -> Result<(), (String, String)> {
        let t = &self.time;
        positive("time.duration_h", t.duration_h)?;
        positive("time.working_rate_hz", t.working_rate_hz)?;
        positive("time.measurement_rate_hz", t.measurement_rate_hz)?;
        whole_ns("time.working_rate_hz", t.working_rate_hz)?;
        whole_ns("time.measurement_rate_hz", t.measurement_rate_hz)?;
        if !self
            .measurement_period_ns()
            .is_multiple_of(self.working_period_ns())
        {
            return Err(invalid(
                "time.measurement_rate_hz",
                format!(
                    "must divide the working rate {} Hz into a whole number of steps (got {})",
                    t.working_rate_hz, t.measurement_rate_hz
                ),
            ));
        }
        if self.working_steps() == 0 {
            return Err(invalid(
                "time.duration_h",
                "shorter than one working step".to_string(),
            ));
        }

        within("site.lat_deg", self.site.lat_deg, -90.0, 90.0, "±90°")?;
        within("site.lon_deg", self.site.lon_deg, -180.0, 180.0, "±180°")?;
        finite("site.height_m", self.site.height_m)?;

        let m = &self.motion;
        heading("motion.heading_deg", m.heading_deg)?;
        for (key, value) in [
            ("motion.speed_kn", m.speed_kn),
            ("motion.roll_amp_deg", m.roll_amp_deg),
            ("motion.pitch_amp_deg", m.pitch_amp_deg),
            ("motion.yaw_amp_deg", m.yaw_amp_deg),
        ] {
            non_negative(key, value)?;
        }
        for (key, value) in [
            ("motion.roll_period_s", m.roll_period_s),
            ("motion.pitch_period_s", m.pitch_period_s),
            ("motion.yaw_period_s", m.yaw_period_s),
        ] {
            positive(key, value)?;
        }
        let mut previous_at_h = None;
        for (i, turn) in m.turns.iter().enumerate() {
            let key = |name: &str| format!("motion.turns[{i}].{name}");
            in_run(&key("at_h"), turn.at_h, t.duration_h, false)?;
            if previous_at_h.is_some_and(|previous| turn.at_h <= previous) {
                return Err(invalid(
                    &key("at_h"),
                    format!("turns must be in increasing time (got {})", turn.at_h),
                ));
            }
            previous_at_h = Some(turn.at_h);
            heading(&key("to_heading_deg"), turn.to_heading_deg)?;
            positive(&key("rate_deg_s"), turn.rate_deg_s)?;
        }

        let e = &self.esg;
        for (name, value) in COEFFICIENT_NAMES.iter().zip(self.coefficients_deg_h()) {
            finite(&format!("esg.{name}"), value)?;
        }
        all_finite("esg.c_enh_deg_h", &e.c_enh_deg_h)?;
        all_finite("esg.misalignment_arcmin", &e.misalignment_arcmin)?;
        positive("esg.modulation_period_s", e.modulation_period_s)?;
        non_negative("esg.pickoff_noise_arcsec", e.pickoff_noise_arcsec)?;
        non_negative(
            "esg.drift_random_walk_deg_h_per_sqrt_h",
            e.drift_random_walk_deg_h_per_sqrt_h,
        )?;
        non_negative(
            "imu.roll_pitch_noise_arcsec",
            self.imu.roll_pitch_noise_arcsec,
        )?;
        non_negative("imu.accel_noise_mps2", self.imu.accel_noise_mps2)?;

        let a = &self.aiding;
        non_negative("aiding.position_noise_m", a.position_noise_m)?;
        non_negative(
            "aiding.ref_heading_noise_arcmin",
            a.ref_heading_noise_arcmin,
        )?;
        if let Some(until_h) = a.ref_heading_until_h {
            in_run("aiding.ref_heading_until_h", until_h, t.duration_h, true)?;
        }

        let f = &self.filter;
        if let Some(at_h) = f.switch_to_correction_at_h {
            if f.mode != FilterMode::Calibration {
                return Err(invalid(
                    "filter.switch_to_correction_at_h",
                    "needs filter.mode = \"calibration\"".to_string(),
                ));
            }
            if !(at_h > 0.0 && at_h < t.duration_h) {
                return Err(invalid(
                    "filter.switch_to_correction_at_h",
                    format!(
                        "must be within the run (0, {}) h (got {at_h})",
                        t.duration_h
                    ),
                ));
            }
        }
        all_finite("filter.a_priori_error_deg_h", &f.a_priori_error_deg_h)?;
        if let Some(errors) = &f.a_priori_misalignment_error_arcmin {
            all_finite("filter.a_priori_misalignment_error_arcmin", errors)?;
        }
        if let Some(errors) = &f.a_priori_c_enh_error_deg_h {
            all_finite("filter.a_priori_c_enh_error_deg_h", errors)?;
        }
        finite(
            "filter.initial_heading_error_arcmin",
            f.initial_heading_error_arcmin,
        )?;
        if let Some(sigma) = f.initial_heading_sigma_arcmin {
            positive("filter.initial_heading_sigma_arcmin", sigma)?;
        }
        if let Some(sigmas) = &f.a_priori_sigma_deg_h {
            all_positive("filter.a_priori_sigma_deg_h", sigmas)?;
        }
        if let Some(sigmas) = &f.a_priori_misalignment_sigma_arcmin {
            all_positive("filter.a_priori_misalignment_sigma_arcmin", sigmas)?;
        }
        if let Some(sigmas) = &f.a_priori_c_enh_sigma_deg_h {
            all_positive("filter.a_priori_c_enh_sigma_deg_h", sigmas)?;
        }
        for (key, path) in [
            ("filter.calibration_in", &f.calibration_in),
            ("service.config", &self.service.config),
        ] {
            if path.as_ref().is_some_and(|p| p.as_os_str().is_empty()) {
                return Err(invalid(key, "must not be empty".to_string()));
            }
        }
        Ok(())
    }

    /// True drift coefficients, deg/h, in the order of [`COEFFICIENT_NAMES`].
    pub fn coefficients_deg_h(&self) -> [f64; 12] {
        let e = &self.esg;
        [
            e.k0, e.k1n, e.k2, e.k3n, e.k4, e.k5n, e.mu12, e.mu23, e.mu31, e.nu12, e.nu23, e.nu31,
        ]
    }

    /// True pickoff misalignment δ, rad.
    pub fn misalignment_rad(&self) -> [f64; 3] {
        self.esg.misalignment_arcmin.map(|a| a * ARCMIN_TO_RAD)
    }

    /// True geographic drifts `[C_E, C_N, C_H]`, deg/h.
    pub fn c_enh_deg_h(&self) -> [f64; 3] {
        self.esg.c_enh_deg_h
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
        period_ns(self.time.working_rate_hz)
    }

    pub fn measurement_period_ns(&self) -> u64 {
        period_ns(self.time.measurement_rate_hz)
    }

    /// Working steps in the run (the last partial step, if any, is not run).
    pub fn working_steps(&self) -> u64 {
        self.duration_ns() / self.working_period_ns()
    }

    /// Working steps per measurement (aiding message).
    pub fn steps_per_measurement(&self) -> u64 {
        self.measurement_period_ns() / self.working_period_ns()
    }

    /// The coefficients the filter starts from: true + a-priori error, deg/h.
    pub fn a_priori_coefficients_deg_h(&self) -> [f64; 12] {
        add(self.coefficients_deg_h(), self.filter.a_priori_error_deg_h)
    }

    pub fn a_priori_coefficient_sigmas_deg_h(&self) -> [f64; 12] {
        self.filter
            .a_priori_sigma_deg_h
            .unwrap_or_else(|| default_sigmas(self.filter.a_priori_error_deg_h, SIGMA_FLOOR_DEG_H))
    }

    /// A-priori − true misalignment, arcmin (default: −δ, so that δ̂ = 0).
    pub fn a_priori_misalignment_error_arcmin(&self) -> [f64; 3] {
        self.filter
            .a_priori_misalignment_error_arcmin
            .unwrap_or(self.esg.misalignment_arcmin.map(|a| -a))
    }

    /// The misalignment δ̂ the filter starts from, rad.
    pub fn a_priori_misalignment_rad(&self) -> [f64; 3] {
        add(
            self.esg.misalignment_arcmin,
            self.a_priori_misalignment_error_arcmin(),
        )
        .map(|a| a * ARCMIN_TO_RAD)
    }

    pub fn a_priori_misalignment_sigma_rad(&self) -> [f64; 3] {
        self.filter
            .a_priori_misalignment_sigma_arcmin
            .unwrap_or_else(|| {
                default_sigmas(
                    self.a_priori_misalignment_error_arcmin(),
                    SIGMA_FLOOR_ARCMIN,
                )
            })
            .map(|a| a * ARCMIN_TO_RAD)
    }

    /// A-priori − true C_ENH, deg/h (default: −C_ENH, so that Ĉ = 0).
    pub fn a_priori_c_enh_error_deg_h(&self) -> [f64; 3] {
        self.filter
            .a_priori_c_enh_error_deg_h
            .unwrap_or(self.esg.c_enh_deg_h.map(|c| -c))
    }

    /// The C_ENH the filter starts from, deg/h.
    pub fn a_priori_c_enh_deg_h(&self) -> [f64; 3] {
        add(self.esg.c_enh_deg_h, self.a_priori_c_enh_error_deg_h())
    }

    pub fn a_priori_c_enh_sigma_deg_h(&self) -> [f64; 3] {
        self.filter
            .a_priori_c_enh_sigma_deg_h
            .unwrap_or_else(|| default_sigmas(self.a_priori_c_enh_error_deg_h(), SIGMA_FLOOR_DEG_H))
    }

    /// σ of the coarse initial heading, arcmin.
    pub fn initial_heading_sigma_arcmin(&self) -> f64 {
        let f = &self.filter;
        f.initial_heading_sigma_arcmin.unwrap_or_else(|| {
            (SIGMA_PER_ERROR * f.initial_heading_error_arcmin.abs()).max(SIGMA_FLOOR_ARCMIN)
        })
    }
}

/// The coefficient keys in the fixed order of every `[f64; 12]` (ALGORITHMS.md §5.2).
pub const COEFFICIENT_NAMES: [&str; 12] = [
    "k0", "k1N", "k2", "k3N", "k4", "k5N", "mu12", "mu23", "mu31", "nu12", "nu23", "nu31",
];

fn default_seed() -> u64 {
    1
}

fn default_working_rate_hz() -> f64 {
    100.0
}

fn default_measurement_rate_hz() -> f64 {
    1.0
}

fn default_modulation_period_s() -> f64 {
    600.0
}

fn period_ns(rate_hz: f64) -> u64 {
    (NS_PER_S / rate_hz).round() as u64
}

fn add<const N: usize>(a: [f64; N], b: [f64; N]) -> [f64; N] {
    std::array::from_fn(|i| a[i] + b[i])
}

fn default_sigmas<const N: usize>(errors: [f64; N], floor: f64) -> [f64; N] {
    errors.map(|e| (SIGMA_PER_ERROR * e.abs()).max(floor))
}

fn invalid(key: &str, reason: String) -> (String, String) {
    (key.to_string(), reason)
}

fn finite(key: &str, value: f64) -> Result<(), (String, String)> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be a finite number (got {value})"),
        ))
    }
}

fn all_finite(key: &str, values: &[f64]) -> Result<(), (String, String)> {
    values.iter().try_for_each(|&v| finite(key, v))
}

fn positive(key: &str, value: f64) -> Result<(), (String, String)> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(invalid(key, format!("must be > 0 (got {value})")))
    }
}

fn all_positive(key: &str, values: &[f64]) -> Result<(), (String, String)> {
    values.iter().try_for_each(|&v| positive(key, v))
}

fn non_negative(key: &str, value: f64) -> Result<(), (String, String)> {
    if value >= 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be ≥ 0 and finite (got {value})"),
        ))
    }
}

fn within(key: &str, value: f64, lo: f64, hi: f64, range: &str) -> Result<(), (String, String)> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be within {range} (got {value})"),
        ))
    }
}

fn heading(key: &str, value: f64) -> Result<(), (String, String)> {
    if (0.0..360.0).contains(&value) {
        Ok(())
    } else {
        Err(invalid(key, format!("must be in [0, 360) (got {value})")))
    }
}

/// A time in hours within [0, duration) (or [0, duration] when `end_ok`).
fn in_run(key: &str, at_h: f64, duration_h: f64, end_ok: bool) -> Result<(), (String, String)> {
    let (inside, close) = if end_ok {
        ((0.0..=duration_h).contains(&at_h), ']')
    } else {
        ((0.0..duration_h).contains(&at_h), ')')
    };
    if inside {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be within the run [0, {duration_h}{close} h (got {at_h})"),
        ))
    }
}

/// Timestamps are integer ns, so a period must be one too (100 Hz is, 3 Hz is not).
fn whole_ns(key: &str, rate_hz: f64) -> Result<(), (String, String)> {
    let period = NS_PER_S / rate_hz;
    if period >= 1.0 && (period - period.round()).abs() <= 1e-9 * period {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("period 1/{rate_hz} s is not a whole number of nanoseconds"),
        ))
    }
}

/// Condenses a `toml` error (a multi-line snippet without the key) into one line naming the
/// key path, e.g. "missing key `site.lat_deg`". The path is found by matching the error's span
/// against the spans of the parsed document. (`service/src/files/toml_error.rs` holds a copy of
/// this and the helpers below: the two crates share no utility crate. Keep them equal.)
fn one_line_toml_error(text: &str, error: &toml::de::Error) -> String {
    let message = error
        .message()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    let Some(span) = error.span() else {
        return message;
    };
    let message = plain_expected(&message);
    let (line, column) = line_column(text, span.start);
    let root = match toml::de::DeTable::parse(text) {
        Ok(root) => root,
        // Not valid TOML: the position is what helps.
        Err(_) if message == "duplicate key" => {
            return match duplicate_key_path(text, &span) {
                Some(path) => format!("line {line}, column {column}: duplicate key `{path}`"),
                None => format!("line {line}, column {column}: {message}"),
            };
        }
        Err(_) => return format!("line {line}, column {column}: {message}"),
    };
    let mut nodes = Vec::new();
    collect_nodes(root.get_ref(), "", 0, &mut nodes);

    if let Some(field) = between(&message, "missing field `", "`") {
        let table = nodes
            .iter()
            .filter(|n| n.is_table && n.value_span == span)
            .max_by_key(|n| n.depth);
        let key = match table {
            Some(table) => format!("{}.{field}", table.path),
            None => field.to_string(),
        };
        return format!("missing key `{key}`");
    }
    let Some(path) = path_at(&nodes, &span) else {
        return format!("line {line}, column {column}: {message}");
    };
    if let Some(rest) = message.strip_prefix("unknown field ") {
        let expected = rest.split_once(", ").map(|(_, e)| e).unwrap_or("");
        return format!("unknown key `{path}` ({expected})");
    }
    if let Some(rest) = message.strip_prefix("invalid type: ") {
        if let Some((found, expected)) = rest.split_once(", expected ") {
            return format!("invalid type for `{path}`: expected {expected}, found {found}");
        }
    }
    if let Some(rest) = message.strip_prefix("invalid value: ") {
        return format!("invalid value for `{path}`: {rest}");
    }
    if message.starts_with("unknown variant ") {
        return format!("invalid value for `{path}`: {message}");
    }
    format!("`{path}`: {message}")
}

/// A key or value of the parsed document with its dotted path (`motion.turns[1].at_h`).
struct Node {
    path: String,
    depth: usize,
    key_span: Option<Range<usize>>,
    value_span: Range<usize>,
    is_table: bool,
}

fn collect_nodes(table: &toml::de::DeTable<'_>, prefix: &str, depth: usize, out: &mut Vec<Node>) {
    for (key, value) in table {
        let path = if prefix.is_empty() {
            key.get_ref().to_string()
        } else {
            format!("{prefix}.{}", key.get_ref())
        };
        collect_value(value, path, depth + 1, Some(key.span()), out);
    }
}

fn collect_value(
    value: &toml::Spanned<toml::de::DeValue<'_>>,
    path: String,
    depth: usize,
    key_span: Option<Range<usize>>,
    out: &mut Vec<Node>,
) {
    match value.get_ref() {
        toml::de::DeValue::Table(table) => collect_nodes(table, &path, depth, out),
        toml::de::DeValue::Array(array) => {
            for (i, element) in array.iter().enumerate() {
                collect_value(element, format!("{path}[{i}]"), depth + 1, None, out);
            }
        }
        _ => {}
    }
    out.push(Node {
        path,
        depth,
        key_span,
        value_span: value.span(),
        is_table: value.get_ref().is_table(),
    });
}

/// The key at `span`: its key span, else its value span, else the smallest value enclosing it.
fn path_at(nodes: &[Node], span: &Range<usize>) -> Option<String> {
    let by_key = nodes.iter().find(|n| n.key_span.as_ref() == Some(span));
    let by_value = || {
        nodes
            .iter()
            .filter(|n| n.value_span == *span)
            .max_by_key(|n| n.depth)
    };
    let enclosing = || {
        nodes
            .iter()
            .filter(|n| n.value_span.start <= span.start && span.end <= n.value_span.end)
            .min_by_key(|n| (n.value_span.len(), usize::MAX - n.depth))
    };
    by_key
        .or_else(by_value)
        .or_else(enclosing)
        .map(|n| n.path.clone())
}

/// The full path of the duplicate key at `span`: the key under the last `[table]` header before
/// it (the recoverable parser keeps the first occurrence only, so the span names no node).
fn duplicate_key_path(text: &str, span: &Range<usize>) -> Option<String> {
    let key = text.get(span.clone())?.trim();
    let (root, _) = toml::de::DeTable::parse_recoverable(text);
    let mut nodes = Vec::new();
    collect_nodes(root.get_ref(), "", 0, &mut nodes);
    let header = nodes
        .iter()
        .filter(|n| n.is_table && n.value_span.end <= span.start)
        .filter(|n| text[n.value_span.clone()].starts_with('['))
        .max_by_key(|n| (n.value_span.start, n.depth));
    Some(match header {
        Some(header) => format!("{}.{key}", header.path),
        None => key.to_string(),
    })
}

fn between<'a>(text: &'a str, start: &str, end: &str) -> Option<&'a str> {
    let rest = text.strip_prefix(start)?;
    rest.split_once(end).map(|(inside, _)| inside)
}

/// serde's Rust type name after "expected ", as a TOML user would say it.
fn plain_expected(message: &str) -> String {
    match message.rsplit_once(", expected ") {
        Some((head, expected)) => format!("{head}, expected {}", plain_type(expected)),
        None => message.to_string(),
    }
}

fn plain_type(expected: &str) -> &str {
    match expected {
        "f64" | "f32" => "a number",
        "u8" | "u16" | "u32" | "u64" | "usize" => "a non-negative integer",
        "i8" | "i16" | "i32" | "i64" | "isize" => "an integer",
        "a sequence" => "an array",
        "a map" => "a table",
        other => other,
    }
}

fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.chars().rev().take_while(|&c| c != '\n').count() + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
[time]
epoch_utc = "2026-03-20T00:00:00Z"
duration_h = 2

[site]
lat_deg = 59.93
lon_deg = 30.3

[esg]
k0 = 3.7
k1N = 0.1
k2 = -1
k3N = 0.2
k4 = 3.72
k5N = 0.3
mu12 = 0.2
mu23 = 0.2
mu31 = 0.2
nu12 = 0.1
nu23 = 0.1
nu31 = 0.1
"#;

    fn error_of(text: &str) -> String {
        let error = Scenario::from_toml_str(text).expect_err("must be rejected");
        let message = error.to_string();
        assert!(!message.contains('\n'), "not one line: {message}");
        message
    }

    fn scenario_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
    }

    #[test]
    fn every_shipped_scenario_parses() {
        let mut count = 0;
        for entry in std::fs::read_dir(scenario_dir()).expect("scenarios directory") {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
                count += 1;
            }
        }
        assert!(count >= 4, "only {count} scenario files found");
    }

    #[test]
    fn paper_scenarios_hold_the_paper_values() {
        let calibration =
            Scenario::load(scenario_dir().join("paper-fig3-calibration.toml")).unwrap();
        assert_eq!(
            calibration.coefficients_deg_h(),
            [3.7, 0.1, -1.0, 0.2, 3.72, 0.3, 0.2, 0.2, 0.2, 0.1, 0.1, 0.1]
        );
        assert_eq!(calibration.filter.mode, FilterMode::Calibration);
        assert_eq!(calibration.working_steps(), 50 * 3600 * 100);
        let errors = calibration.filter.a_priori_error_deg_h.map(f64::abs);
        assert!(
            errors.iter().all(|e| (0.05..=0.06).contains(e)),
            "{errors:?}"
        );
        for e in calibration.a_priori_misalignment_error_arcmin() {
            assert!((e.abs() - 10.0).abs() < 1e-12);
        }

        let correction = Scenario::load(scenario_dir().join("paper-fig3-correction.toml")).unwrap();
        assert_eq!(correction.filter.mode, FilterMode::Correction);
        assert_eq!(correction.filter.initial_heading_error_arcmin, 100.0);
        assert_eq!(correction.time.duration_h, 90.0);
        assert_eq!(correction.aiding.ref_heading_until_h, Some(0.0));
    }

    #[test]
    fn defaults_and_helpers() {
        let s = Scenario::from_toml_str(MINIMAL).unwrap();
        assert_eq!(s.seed, 1);
        assert_eq!(s.epoch_ns(), 1_773_964_800_000_000_000);
        assert_eq!(s.working_period_ns(), 10_000_000);
        assert_eq!(s.measurement_period_ns(), 1_000_000_000);
        assert_eq!(s.steps_per_measurement(), 100);
        assert_eq!(s.working_steps(), 720_000);
        assert_eq!(s.esg.modulation_period_s, 600.0);
        assert_eq!(s.esg.pickoff_noise_arcsec, 0.0);
        assert_eq!(s.filter.mode, FilterMode::Calibration);
        assert_eq!(s.aiding.ref_heading_until_h, None);
        assert_eq!(s.a_priori_coefficients_deg_h(), s.coefficients_deg_h());
        assert_eq!(s.a_priori_coefficient_sigmas_deg_h(), [1e-4; 12]);
    }

    #[test]
    fn epoch_may_be_a_bare_toml_datetime_but_must_be_utc() {
        let bare = MINIMAL.replace("\"2026-03-20T00:00:00Z\"", "2026-03-20T03:00:00+03:00");
        assert_eq!(
            Scenario::from_toml_str(&bare).unwrap().epoch_ns(),
            1_773_964_800_000_000_000
        );
        let local = MINIMAL.replace("\"2026-03-20T00:00:00Z\"", "2026-03-20T00:00:00");
        assert!(error_of(&local).contains("`time.epoch_utc`"));
    }

    #[test]
    fn a_priori_defaults_leave_misalignment_and_c_enh_unknown() {
        let text = MINIMAL.replace(
            "nu31 = 0.1",
            "nu31 = 0.1\nmisalignment_arcmin = [10, -8, 6]\nc_enh_deg_h = [0.01, -0.01, 0.02]",
        );
        let s = Scenario::from_toml_str(&text).unwrap();
        assert_eq!(s.a_priori_misalignment_rad(), [0.0; 3]);
        assert_eq!(s.a_priori_c_enh_deg_h(), [0.0; 3]);
        let sigma = s.a_priori_misalignment_sigma_rad();
        assert!((sigma[0] - 12.0 * ARCMIN_TO_RAD).abs() < 1e-15);
        assert!((s.misalignment_rad()[1] + 8.0 * ARCMIN_TO_RAD).abs() < 1e-15);
        let c_sigma = s.a_priori_c_enh_sigma_deg_h();
        assert!((c_sigma[2] - 0.024).abs() < 1e-15);
    }

    #[test]
    fn relative_paths_are_taken_from_the_scenario_directory() {
        let dir = std::env::temp_dir().join(format!("ssgc-scenario-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.toml");
        let text = format!("{MINIMAL}\n[filter]\ncalibration_in = \"cal.toml\"\n");
        std::fs::write(&path, text).unwrap();
        let s = Scenario::load(&path).unwrap();
        assert_eq!(s.filter.calibration_in, Some(dir.join("cal.toml")));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn missing_key_is_named() {
        let message = error_of(&MINIMAL.replace("lat_deg = 59.93\n", ""));
        assert_eq!(message, "scenario: missing key `site.lat_deg`");
        let message = error_of(&MINIMAL.replace("k4 = 3.72\n", ""));
        assert!(message.contains("missing key `esg.k4`"), "{message}");
        let message = error_of("[time]\nepoch_utc = \"2026-03-20T00:00:00Z\"\nduration_h = 1\n");
        assert!(message.contains("missing key `site`"), "{message}");
    }

    #[test]
    fn wrong_type_is_named() {
        let message = error_of(&MINIMAL.replace("duration_h = 2", "duration_h = \"2\""));
        assert!(
            message.contains("invalid type for `time.duration_h`: expected a number"),
            "{message}"
        );
        let message = error_of(&MINIMAL.replace("nu31 = 0.1", "nu31 = 0.1\nc_enh_deg_h = [1, 2]"));
        assert!(message.contains("`esg.c_enh_deg_h`"), "{message}");
        let message = error_of(&format!("{MINIMAL}\n[filter]\nmode = \"calibrate\"\n"));
        assert!(
            message.contains("invalid value for `filter.mode`"),
            "{message}"
        );
        let message = error_of(&MINIMAL.replace("2026-03-20T00:00:00Z", "2026-03-20 noon"));
        assert!(message.contains("`time.epoch_utc`"), "{message}");
    }

    #[test]
    fn unknown_key_is_named() {
        let message = error_of(&MINIMAL.replace("lon_deg", "long_deg"));
        assert!(message.contains("unknown key `site.long_deg`"), "{message}");
        let text = format!("{MINIMAL}\n[[motion.turns]]\nat_h = 1\nto_heading_deg = 90\nrate_deg_s = 1\nrate = 2\n");
        let message = error_of(&text);
        assert!(
            message.contains("unknown key `motion.turns[0].rate`"),
            "{message}"
        );
        let message = error_of(&format!("{MINIMAL}\n[sevice]\n"));
        assert!(message.contains("unknown key `sevice`"), "{message}");
        let message = error_of(&MINIMAL.replace("k2 = -1", "k2 = -1\nk0 = 1"));
        assert!(message.contains("duplicate key `esg.k0`"), "{message}");
    }

    #[test]
    fn syntax_error_gives_line_and_column() {
        let message = error_of(&MINIMAL.replace("[site]", "[site"));
        assert!(message.starts_with("scenario: line 6, column"), "{message}");
    }

    #[test]
    fn latitude_95_is_rejected_with_its_key() {
        let error = Scenario::from_toml_str(&MINIMAL.replace("59.93", "95")).unwrap_err();
        assert!(
            matches!(&error, ScenarioError::Invalid { key, .. } if key == "site.lat_deg"),
            "{error}"
        );
        assert!(!error.to_string().contains('\n'));
    }

    #[test]
    fn range_checks_name_their_key() {
        let with_filter = |filter: &str| format!("{MINIMAL}\n[filter]\n{filter}\n");
        let cases = [
            (
                MINIMAL.replace("duration_h = 2", "duration_h = 0"),
                "time.duration_h",
            ),
            (
                MINIMAL.replace("duration_h = 2", "duration_h = 2\nmeasurement_rate_hz = 3"),
                "time.measurement_rate_hz",
            ),
            (
                MINIMAL.replace("duration_h = 2", "duration_h = 2\nworking_rate_hz = 0"),
                "time.working_rate_hz",
            ),
            (
                MINIMAL.replace("nu31 = 0.1", "nu31 = 0.1\npickoff_noise_arcsec = -1"),
                "esg.pickoff_noise_arcsec",
            ),
            (
                MINIMAL.replace("nu31 = 0.1", "nu31 = 0.1\nmodulation_period_s = 0"),
                "esg.modulation_period_s",
            ),
            (
                format!("{MINIMAL}\n[motion]\nroll_period_s = -10\n"),
                "motion.roll_period_s",
            ),
            (
                format!(
                    "{MINIMAL}\n[[motion.turns]]\nat_h = 1\nto_heading_deg = 90\nrate_deg_s = 0\n"
                ),
                "motion.turns[0].rate_deg_s",
            ),
            (
                format!(
                    "{MINIMAL}\n[[motion.turns]]\nat_h = 3\nto_heading_deg = 90\nrate_deg_s = 1\n"
                ),
                "motion.turns[0].at_h",
            ),
            (
                format!(
                    "{MINIMAL}\n[[motion.turns]]\nat_h = 1\nto_heading_deg = 90\nrate_deg_s = 1\n\
                     [[motion.turns]]\nat_h = 0.5\nto_heading_deg = 0\nrate_deg_s = 1\n"
                ),
                "motion.turns[1].at_h",
            ),
            (
                with_filter("switch_to_correction_at_h = 2"),
                "filter.switch_to_correction_at_h",
            ),
            (
                with_filter("mode = \"correction\"\nswitch_to_correction_at_h = 1"),
                "filter.switch_to_correction_at_h",
            ),
            (
                with_filter("a_priori_misalignment_sigma_arcmin = [1, 0, 1]"),
                "filter.a_priori_misalignment_sigma_arcmin",
            ),
            (
                format!("{MINIMAL}\n[aiding]\nref_heading_until_h = 5\n"),
                "aiding.ref_heading_until_h",
            ),
            (
                format!("{MINIMAL}\n[imu]\naccel_noise_mps2 = nan\n"),
                "imu.accel_noise_mps2",
            ),
        ];
        for (text, expected_key) in cases {
            match Scenario::from_toml_str(&text) {
                Err(ScenarioError::Invalid { key, reason, .. }) => {
                    assert_eq!(key, expected_key, "{reason}")
                }
                other => panic!("{expected_key}: expected Invalid, got {other:?}"),
            }
        }
    }
}
