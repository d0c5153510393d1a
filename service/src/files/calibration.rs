//! The calibration file: the estimated drift coefficients, pickoff misalignment and geographic
//! drifts with their σ, written at the switch to correction (or on command) and loaded as the
//! a-priori values at the next start ("computed on the test bench and refined at each new
//! start", ALGORITHMS.md §5.1).
//!
//! It is TOML for a human to read and edit; units are in the key names:
//!
//! ```toml
//! format_version = 1
//! created_utc = "2026-03-22T02:00:00Z"
//! source = "ssgc-service, switch to correction"
//! misalignment_rad = [0.0029, -0.0029, 0.0029]
//! misalignment_sigma_rad = [1e-5, 1e-5, 1e-5]
//! c_enh_deg_h = [0.01, -0.01, 0.02]
//! c_enh_sigma_deg_h = [0.0002, 0.012, 0.024]
//!
//! [coefficients_deg_h]
//! k0 = 3.7
//! # … k1N k2 k3N k4 k5N mu12 mu23 mu31 nu12 nu23 nu31
//!
//! [coefficient_sigmas_deg_h]
//! k0 = 0.06
//! # …
//! ```
//!
//! ```
//! use ssgc_service::files::{format_utc, Calibration, Estimate};
//!
//! let calibration = Calibration::from_arrays(
//!     Estimate { value: [3.7, 0.1, -1.0, 0.2, 3.72, 0.3, 0.2, 0.2, 0.2, 0.1, 0.1, 0.1], sigma: [0.06; 12] },
//!     Estimate { value: [0.0; 3], sigma: [0.003; 3] },
//!     Estimate { value: [0.0; 3], sigma: [0.01; 3] },
//!     format_utc(1_773_964_800_000_000_000),
//!     "bench",
//! );
//! let path = std::env::temp_dir().join(format!("ssgc-doc-calibration-{}.toml", std::process::id()));
//! calibration.save(&path)?;
//! assert_eq!(Calibration::load(&path)?, calibration);
//! assert_eq!(calibration.created_utc, "2026-03-20T00:00:00Z");
//! # std::fs::remove_file(&path).unwrap();
//! # Ok::<(), ssgc_service::files::CalibrationError>(())
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use esg_model::drift_model::COEFF_NAMES;
use ssgc_config::check::{finite, non_negative, Invalid};
use ssgc_config::one_line_toml_error;
use time::format_description::well_known::Rfc3339;
use time::OffsetDateTime;

use super::write_atomically;

/// The only `format_version` this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

const HEADER: &str = "# SSGC calibration file, written by ssgc-service.\n\
                      # Coefficients and C_ENH = [E, N, H] in deg/h, misalignment in rad.\n";

/// The twelve drift coefficients of ALGORITHMS.md §3, by name (deg/h).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriftCoefficients {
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
}

impl DriftCoefficients {
    /// The key names, in the order of [`to_array`](Self::to_array).
    pub const NAMES: [&'static str; 12] = COEFF_NAMES;

    /// From the fixed order k0 k1N k2 k3N k4 k5N μ12 μ23 μ31 ν12 ν23 ν31 (the filter's state).
    pub fn from_array(k: [f64; 12]) -> DriftCoefficients {
        let [k0, k1n, k2, k3n, k4, k5n, mu12, mu23, mu31, nu12, nu23, nu31] = k;
        DriftCoefficients {
            k0,
            k1n,
            k2,
            k3n,
            k4,
            k5n,
            mu12,
            mu23,
            mu31,
            nu12,
            nu23,
            nu31,
        }
    }

    pub fn to_array(&self) -> [f64; 12] {
        [
            self.k0, self.k1n, self.k2, self.k3n, self.k4, self.k5n, self.mu12, self.mu23,
            self.mu31, self.nu12, self.nu23, self.nu31,
        ]
    }
}

/// Values with their standard deviations, for [`Calibration::from_arrays`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate<const N: usize> {
    pub value: [f64; N],
    pub sigma: [f64; N],
}

/// The contents of a calibration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// Private so that a file can only be written in the version this build reads.
    format_version: u32,
    /// When the estimates were taken, RFC 3339 UTC (see [`format_utc`]).
    pub created_utc: String,
    /// Who wrote it and why, free text.
    pub source: String,
    /// Pickoff misalignment δ̂.
    pub misalignment_rad: [f64; 3],
    pub misalignment_sigma_rad: [f64; 3],
    /// Geographic drifts `[C_E, C_N, C_H]`.
    pub c_enh_deg_h: [f64; 3],
    pub c_enh_sigma_deg_h: [f64; 3],
    // Tables after the plain values: TOML requires it.
    pub coefficients_deg_h: DriftCoefficients,
    pub coefficient_sigmas_deg_h: DriftCoefficients,
}

/// Why a calibration file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// The file could not be read, or the new one not written.
    #[error("{}: {action}: {source}", path.display())]
    Io {
        path: PathBuf,
        action: &'static str,
        source: std::io::Error,
    },
    /// Not valid TOML, a missing or unknown key, or a value of the wrong type.
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    /// Written by a build with another file format.
    #[error("{file}: calibration format_version {found} is not supported (this build reads {supported})")]
    UnsupportedVersion {
        file: String,
        found: i64,
        supported: u32,
    },
    /// A non-finite value or a negative or non-finite σ.
    #[error("{file}: invalid `{key}`: {reason}")]
    Invalid {
        file: String,
        key: String,
        reason: String,
    },
}

impl Calibration {
    /// A calibration in the current format from the filter's arrays.
    pub fn from_arrays(
        coefficients_deg_h: Estimate<12>,
        misalignment_rad: Estimate<3>,
        c_enh_deg_h: Estimate<3>,
        created_utc: impl Into<String>,
        source: impl Into<String>,
    ) -> Calibration {
        Calibration {
            format_version: FORMAT_VERSION,
            created_utc: created_utc.into(),
            source: source.into(),
            misalignment_rad: misalignment_rad.value,
            misalignment_sigma_rad: misalignment_rad.sigma,
            c_enh_deg_h: c_enh_deg_h.value,
            c_enh_sigma_deg_h: c_enh_deg_h.sigma,
            coefficients_deg_h: DriftCoefficients::from_array(coefficients_deg_h.value),
            coefficient_sigmas_deg_h: DriftCoefficients::from_array(coefficients_deg_h.sigma),
        }
    }

    /// Coefficient estimates, deg/h, in the order of [`DriftCoefficients::NAMES`].
    pub fn coefficients(&self) -> [f64; 12] {
        self.coefficients_deg_h.to_array()
    }

    pub fn coefficient_sigmas(&self) -> [f64; 12] {
        self.coefficient_sigmas_deg_h.to_array()
    }

    pub fn misalignment(&self) -> Estimate<3> {
        Estimate {
            value: self.misalignment_rad,
            sigma: self.misalignment_sigma_rad,
        }
    }

    pub fn c_enh(&self) -> Estimate<3> {
        Estimate {
            value: self.c_enh_deg_h,
            sigma: self.c_enh_sigma_deg_h,
        }
    }

    pub fn format_version(&self) -> u32 {
        self.format_version
    }

    /// Reads and checks a calibration file.
    pub fn load(path: impl AsRef<Path>) -> Result<Calibration, CalibrationError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| CalibrationError::Io {
            path: path.to_path_buf(),
            action: "cannot read",
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses and checks a calibration from TOML text; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Calibration, CalibrationError> {
        let parse_error = |e: toml::de::Error| CalibrationError::Parse {
            file: file.to_string(),
            message: one_line_toml_error(text, &e),
        };
        // The version first: another version may have other keys, and saying so is the help.
        #[derive(Deserialize)]
        struct Version {
            format_version: i64,
        }
        let version: Version = toml::from_str(text).map_err(parse_error)?;
        if version.format_version != i64::from(FORMAT_VERSION) {
            return Err(CalibrationError::UnsupportedVersion {
                file: file.to_string(),
                found: version.format_version,
                supported: FORMAT_VERSION,
            });
        }
        let calibration: Calibration = toml::from_str(text).map_err(parse_error)?;
        calibration.validate(file)?;
        Ok(calibration)
    }

    /// Writes the file atomically (temporary file in the same directory, fsync, rename), so a
    /// crash during the save leaves the previous calibration intact.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), CalibrationError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        self.validate(&file)?;
        let text = self.to_toml_string(&file)?;
        write_atomically(path, text.as_bytes()).map_err(|source| CalibrationError::Io {
            path: path.to_path_buf(),
            action: "cannot write",
            source,
        })
    }

    fn to_toml_string(&self, file: &str) -> Result<String, CalibrationError> {
        // Cannot fail for this struct (strings, finite floats, arrays, tables); kept as an error
        // rather than a panic all the same.
        let body = toml::to_string(self).map_err(|e| CalibrationError::Invalid {
            file: file.to_string(),
            key: "calibration".to_string(),
            reason: e.to_string(),
        })?;
        Ok(format!("{HEADER}{body}"))
    }

    fn validate(&self, file: &str) -> Result<(), CalibrationError> {
        let named = |group: &str, values: [f64; 12]| -> Vec<(String, f64)> {
            let names = DriftCoefficients::NAMES.iter();
            names
                .zip(values)
                .map(|(n, v)| (format!("{group}.{n}"), v))
                .collect()
        };
        let indexed = |group: &str, values: [f64; 3]| -> Vec<(String, f64)> {
            let indices = 0..values.len();
            indices
                .zip(values)
                .map(|(i, v)| (format!("{group}[{i}]"), v))
                .collect()
        };
        let values = [
            named("coefficients_deg_h", self.coefficients()),
            indexed("misalignment_rad", self.misalignment_rad),
            indexed("c_enh_deg_h", self.c_enh_deg_h),
        ];
        let sigmas = [
            named("coefficient_sigmas_deg_h", self.coefficient_sigmas()),
            indexed("misalignment_sigma_rad", self.misalignment_sigma_rad),
            indexed("c_enh_sigma_deg_h", self.c_enh_sigma_deg_h),
        ];
        let checked = values
            .concat()
            .into_iter()
            .try_for_each(|(key, value)| finite(&key, value))
            .and_then(|()| {
                sigmas
                    .concat()
                    .into_iter()
                    .try_for_each(|(key, sigma)| non_negative(&key, sigma))
            });
        checked.map_err(|Invalid { key, reason }| CalibrationError::Invalid {
            file: file.to_string(),
            key,
            reason,
        })
    }
}

/// RFC 3339 UTC, whole seconds, from UTC ns since the Unix epoch (the bus's `t_ns`): the
/// service takes the time from its samples, never from a clock.
pub fn format_utc(unix_ns: u64) -> String {
    let seconds = (unix_ns / 1_000_000_000) as i64;
    // Every u64 of ns is within the years 1970…2554, which the format holds.
    OffsetDateTime::from_unix_timestamp(seconds)
        .ok()
        .and_then(|t| t.format(&Rfc3339).ok())
        .unwrap_or_else(|| format!("@{seconds}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Calibration {
        Calibration::from_arrays(
            Estimate {
                value: [
                    3.71, 0.095, -1.02, 0.21, 3.7, 0.31, 0.19, 0.2, 0.21, 0.1, 0.09, 0.11,
                ],
                sigma: [
                    0.06, 0.01, 0.05, 0.05, 0.06, 0.05, 0.05, 0.03, 0.03, 0.05, 0.04, 0.04,
                ],
            },
            Estimate {
                // Full-precision values must survive the text form bit for bit.
                value: [std::f64::consts::PI / 1080.0, -2.91e-3 / 3.0, 2.905e-3],
                sigma: [1.2e-5, 1e-17, 1.1e-5],
            },
            Estimate {
                value: [0.0101, -0.0123, 0.0199],
                sigma: [2e-4, 0.011, 0.023],
            },
            format_utc(1_774_144_800_000_000_000),
            "test",
        )
    }

    /// A file in a directory of its own, so parallel tests do not see each other's files.
    fn temp_path(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("ssgc-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    fn parse_error(text: &str) -> String {
        let message = Calibration::from_toml_str(text, "cal.toml")
            .expect_err("must be rejected")
            .to_string();
        assert!(!message.contains('\n'), "not one line: {message}");
        message
    }

    #[test]
    fn round_trip_is_exact() {
        let calibration = sample();
        let path = temp_path("round-trip.toml");
        calibration.save(&path).unwrap();
        let loaded = Calibration::load(&path).unwrap();
        assert_eq!(loaded, calibration);
        assert_eq!(loaded.coefficients()[1], 0.095);
        assert_eq!(loaded.misalignment().sigma, [1.2e-5, 1e-17, 1.1e-5]);
        assert_eq!(loaded.c_enh().value, [0.0101, -0.0123, 0.0199]);
        assert_eq!(loaded.format_version(), FORMAT_VERSION);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("k1N = 0.095"), "{text}");
        assert!(
            text.contains("created_utc = \"2026-03-22T02:00:00Z\""),
            "{text}"
        );
        // Saving again replaces the file and leaves no temporary behind.
        calibration.save(&path).unwrap();
        let entries = std::fs::read_dir(path.parent().unwrap()).unwrap().count();
        assert_eq!(entries, 1);
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }

    #[test]
    fn array_order_is_the_named_order() {
        let k: [f64; 12] = std::array::from_fn(|i| i as f64);
        let named = DriftCoefficients::from_array(k);
        assert_eq!(named.k3n, 3.0);
        assert_eq!(named.nu31, 11.0);
        assert_eq!(named.to_array(), k);
        // The TOML keys are the names of that order.
        let text = toml::to_string(&named).unwrap();
        for (i, name) in DriftCoefficients::NAMES.iter().enumerate() {
            assert!(
                text.contains(&format!("{name} = {i}.0\n")),
                "{name}: {text}"
            );
        }
    }

    #[test]
    fn corrupt_file_gives_one_line_naming_the_key() {
        let good = toml::to_string(&sample()).unwrap();
        let message = parse_error(&good.replace("k4 = 3.7\n", ""));
        assert_eq!(message, "cal.toml: missing key `coefficients_deg_h.k4`");
        let message = parse_error(&good.replace("k4 = 3.7", "k4 = \"3.7\""));
        assert!(
            message.contains("invalid type for `coefficients_deg_h.k4`: expected a number"),
            "{message}"
        );
        let message = parse_error(&good.replace("source", "sauce"));
        assert!(message.contains("unknown key `sauce`"), "{message}");
        let message = parse_error(&good[..good.len() / 2]);
        assert!(message.starts_with("cal.toml: "), "{message}");
        let message = parse_error("created_utc = \"x\"\n");
        assert!(
            message.contains("missing key `format_version`"),
            "{message}"
        );
        let message = parse_error(&good.replace("k2 = -1.02", "k2 = nan"));
        assert!(
            message.contains("invalid `coefficients_deg_h.k2`"),
            "{message}"
        );
        let message = parse_error(&good.replace("[0.0002,", "[-0.0002,"));
        assert!(
            message.contains("invalid `c_enh_sigma_deg_h[0]`"),
            "{message}"
        );
    }

    #[test]
    fn other_version_is_named_as_such() {
        let text = toml::to_string(&sample())
            .unwrap()
            .replace("format_version = 1", "format_version = 2");
        let error = Calibration::from_toml_str(&text, "cal.toml").unwrap_err();
        assert!(
            matches!(error, CalibrationError::UnsupportedVersion { found: 2, .. }),
            "{error}"
        );
        assert_eq!(
            error.to_string(),
            "cal.toml: calibration format_version 2 is not supported (this build reads 1)"
        );
    }

    #[test]
    fn invalid_calibration_is_not_saved() {
        let mut calibration = sample();
        calibration.misalignment_sigma_rad[1] = f64::NAN;
        let path = temp_path("invalid.toml");
        let error = calibration.save(&path).unwrap_err();
        assert!(
            matches!(error, CalibrationError::Invalid { ref key, .. } if key == "misalignment_sigma_rad[1]")
        );
        assert!(!path.exists());
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }

    #[test]
    fn missing_file_is_an_io_error() {
        let error = Calibration::load("/nonexistent/cal.toml").unwrap_err();
        assert!(matches!(error, CalibrationError::Io { .. }));
        assert!(error
            .to_string()
            .starts_with("/nonexistent/cal.toml: cannot read: "));
    }

    #[test]
    fn utc_formatting() {
        assert_eq!(format_utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(
            format_utc(1_773_964_800_000_000_000),
            "2026-03-20T00:00:00Z"
        );
        assert_eq!(format_utc(951_782_400_999_999_999), "2000-02-29T00:00:00Z");
        assert_eq!(
            format_utc(4_107_542_399_000_000_000),
            "2100-02-28T23:59:59Z"
        );
        assert_eq!(
            format_utc(1_704_067_199_500_000_000),
            "2023-12-31T23:59:59Z"
        );
        assert_eq!(format_utc(u64::MAX), "2554-07-21T23:34:33Z");
    }

    /// The civil-date algorithm `format_utc` used before the `time` crate (H. Hinnant's
    /// `civil_from_days`), kept as the oracle that the text is unchanged.
    fn hinnant_format_utc(unix_ns: u64) -> String {
        let seconds = unix_ns / 1_000_000_000;
        let (days, second_of_day) = (seconds / 86_400, seconds % 86_400);
        let z = days + 719_468;
        let era = z / 146_097;
        let day_of_era = z % 146_097;
        let year_of_era =
            (day_of_era - day_of_era / 1460 + day_of_era / 36_524 - day_of_era / 146_096) / 365;
        let day_of_year = day_of_era - (365 * year_of_era + year_of_era / 4 - year_of_era / 100);
        let mp = (5 * day_of_year + 2) / 153;
        let day = day_of_year - (153 * mp + 2) / 5 + 1;
        let month = if mp < 10 { mp + 3 } else { mp - 9 };
        let year = year_of_era + era * 400 + u64::from(month <= 2);
        format!(
            "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
            second_of_day / 3600,
            second_of_day / 60 % 60,
            second_of_day % 60
        )
    }

    #[test]
    fn utc_text_is_that_of_the_civil_date_algorithm() {
        // 200 000 instants through the whole u64 range of ns (about a day apart), plus every day's last second of
        // the leap-year boundaries of 2000 and 2100.
        let stride = u64::MAX / 199_999;
        let sweep = (0..200_000u64).map_while(|i| i.checked_mul(stride));
        let boundaries =
            [951_782_399u64, 951_868_799, 4_107_542_399, 4_107_628_799].map(|s| s * 1_000_000_000);
        for ns in sweep.chain(boundaries).chain([u64::MAX]) {
            assert_eq!(format_utc(ns), hinnant_format_utc(ns), "{ns}");
        }
    }
}
