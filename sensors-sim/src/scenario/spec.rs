//! The scenario's tables as serde types: one struct a table, the keys of the module table.

use std::path::PathBuf;

use serde::Deserialize;
use time::format_description::well_known::Rfc3339;
use time::OffsetDateTime;

use super::WaitStrategy;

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

/// `[imu]`: the vertical source and the accelerometers; with `grade` `mems` or `fog` also the
/// strapdown IMU of `ssgc/imu` (docs/vertical.md §2), each error key overriding the preset.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuSpec {
    pub roll_pitch_noise_arcsec: f64,
    pub accel_noise_mps2: f64,
    pub grade: ImuGrade,
    /// Body axes, m, from the centre of the motion.
    pub lever_arm_m: Option<[f64; 3]>,
    pub gyro_bias_deg_h: Option<f64>,
    pub gyro_instability_deg_h: Option<f64>,
    pub gyro_instability_time_s: Option<f64>,
    pub arw_deg_per_sqrt_h: Option<f64>,
    pub accel_bias_ug: Option<f64>,
    pub accel_instability_ug: Option<f64>,
    pub accel_instability_time_s: Option<f64>,
    pub vrw_mps_per_sqrt_h: Option<f64>,
    pub gyro_scale_factor_ppm: Option<f64>,
    pub accel_scale_factor_ppm: Option<f64>,
    pub gyro_misalignment_urad: Option<f64>,
    pub accel_misalignment_urad: Option<f64>,
}

/// `imu.grade`: where the vertical comes from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ImuGrade {
    /// Roll and pitch handed over with white noise (the paper's set-up); no `ssgc/imu`.
    #[default]
    Given,
    /// A MEMS IMU publishing `ssgc/imu`.
    Mems,
    /// A fibre-optic-gyro IMU publishing `ssgc/imu`.
    Fog,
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

fn default_working_rate_hz() -> f64 {
    100.0
}

fn default_measurement_rate_hz() -> f64 {
    1.0
}

fn default_modulation_period_s() -> f64 {
    600.0
}
