//! Validation of received payloads: what a sample must satisfy before it may touch a filter.
//!
//! Rules (one place, so that the simulator can publish exactly what the service accepts):
//!
//! - every `f64` that is used must be finite; a field whose validity bit is clear is not checked
//!   (it may be NaN);
//! - unit vectors within [`UNIT_NORM_TOLERANCE`] of norm 1;
//! - `case_angle_rad`, `mount_azimuth_rad`, headings in [0, 2π) (use [`wrap_two_pi`]);
//!   roll and longitude in [−π, π]; pitch, mount tilt and latitude in [−π/2, π/2];
//! - σ ≥ 0; |specific force| ≤ [`MAX_SPECIFIC_FORCE_MPS2`]; |height| ≤ [`MAX_ABS_HEIGHT_M`];
//! - no flag bits outside the payload's `KNOWN_FLAGS`, no contradictory bits.
//!
//! Sequence and time order need state: see [`crate::SequenceTracker`]. Count rejections with
//! [`ValidationError::reason`] into `StatusSample::rejected`.
//!
//! ```
//! use bus_schema::{EsgSample, RejectReason, ValidationError};
//!
//! let bad = EsgSample { h1_pickoff: [0.0, 0.0, 1.1], ..EsgSample::default() };
//! let err = bad.validate().unwrap_err();
//! assert!(matches!(err, ValidationError::NonUnitVector { field: "h1_pickoff", .. }));
//! assert_eq!(err.reason(), RejectReason::NonUnitVector);
//! ```

use core::f64::consts::{FRAC_PI_2, PI, TAU};

use crate::payloads::{
    AidingSample, AttitudeSolution, EsgSample, ImuSample, Mode, StatusSample, TruthSample,
};

/// Largest accepted | |v| − 1 | of a unit vector.
pub const UNIT_NORM_TOLERANCE: f64 = 1e-6;
/// Largest accepted specific-force magnitude, m/s² (about 100 g).
pub const MAX_SPECIFIC_FORCE_MPS2: f64 = 1000.0;
/// Largest accepted |height|, m.
pub const MAX_ABS_HEIGHT_M: f64 = 100_000.0;
/// Largest accepted velocity component over ground, m/s.
pub const MAX_ABS_VELOCITY_MPS: f64 = 1000.0;
/// Largest accepted mean angular rate of an IMU increment, rad/s.
pub const MAX_ABS_IMU_RATE_RAD_S: f64 = 100.0;
/// Largest accepted |heading rate|, rad/s (far beyond any vessel's turn).
pub const MAX_ABS_HEADING_RATE_RAD_S: f64 = 10.0;

/// Why a payload was rejected.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ValidationError {
    /// A floating-point field that is in use is NaN or infinite.
    #[error("{field} is not finite")]
    NonFinite {
        /// Name of the field.
        field: &'static str,
    },
    /// A unit-vector field has | |v| − 1 | > [`UNIT_NORM_TOLERANCE`].
    #[error("{field} is not a unit vector (norm {norm})")]
    NonUnitVector {
        /// Name of the field.
        field: &'static str,
        /// Its norm.
        norm: f64,
    },
    /// A latitude lies outside [−π/2, π/2].
    #[error("latitude {lat_rad} rad is outside [-pi/2, pi/2]")]
    LatitudeOutOfRange {
        /// The latitude, rad.
        lat_rad: f64,
    },
    /// An angle lies outside its range (see the module documentation).
    #[error("{field} = {value} rad is outside its range")]
    AngleOutOfRange {
        /// Name of the field.
        field: &'static str,
        /// Its value, rad.
        value: f64,
    },
    /// A magnitude exceeds its physical limit (specific force, height).
    #[error("{field} = {value} exceeds the limit {limit}")]
    HugeValue {
        /// Name of the field.
        field: &'static str,
        /// Its value (or magnitude).
        value: f64,
        /// The limit.
        limit: f64,
    },
    /// A standard deviation is negative.
    #[error("{field} = {value} is a negative standard deviation")]
    NegativeSigma {
        /// Name of the field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// Flag bits are set that this schema version does not define.
    #[error("unknown flag bits {bits:#x}")]
    UnknownFlags {
        /// The unknown bits.
        bits: u32,
    },
    /// Flag bits contradict each other (e.g. REF_HEADING_VALID with COARSE_HEADING_VALID).
    #[error("contradictory flag bits {bits:#x}")]
    ConflictingFlags {
        /// The contradictory bits.
        bits: u32,
    },
    /// An interval field (`ImuSample::interval_ns`) is zero.
    #[error("interval_ns is zero")]
    NonPositiveInterval,
    /// A `mode` field holds no [`Mode`] code.
    #[error("unknown mode code {code}")]
    UnknownMode {
        /// The code.
        code: u32,
    },
    /// `seq` is not larger than the last accepted one (a duplicate or out of order).
    #[error("seq {seq} is not after the last accepted seq {last_seq}")]
    DuplicateSeq {
        /// The received seq.
        seq: u64,
        /// The last accepted seq.
        last_seq: u64,
    },
    /// `t_ns` is not later than the last accepted one.
    #[error("t_ns {t_ns} is not after the last accepted t_ns {last_t_ns}")]
    TimeBackwards {
        /// The received time of validity.
        t_ns: u64,
        /// The last accepted time of validity.
        last_t_ns: u64,
    },
}

/// Counting category of a rejection: the index into `StatusSample::rejected`.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RejectReason {
    /// NaN or infinite value.
    NonFinite = 0,
    /// A unit vector is not of norm 1.
    NonUnitVector = 1,
    /// Latitude outside ±π/2.
    LatitudeOutOfRange = 2,
    /// An angle outside its range.
    AngleOutOfRange = 3,
    /// A magnitude beyond its physical limit.
    HugeValue = 4,
    /// A negative standard deviation.
    NegativeSigma = 5,
    /// `t_ns` not after the previous sample's.
    TimeBackwards = 6,
    /// `seq` duplicated or out of order.
    DuplicateSeq = 7,
    /// Unknown or contradictory flag bits.
    UnknownFlags = 8,
    /// Anything else (unknown mode code, a state the service refuses, …).
    Other = 9,
    /// From a publisher other than the one the service takes the stream from, while that one
    /// lives: never used.
    ForeignPublisher = 10,
}

impl RejectReason {
    /// Number of reasons: the length of `StatusSample::rejected`.
    pub const COUNT: usize = 11;
    /// All reasons in index order.
    pub const ALL: [RejectReason; Self::COUNT] = [
        RejectReason::NonFinite,
        RejectReason::NonUnitVector,
        RejectReason::LatitudeOutOfRange,
        RejectReason::AngleOutOfRange,
        RejectReason::HugeValue,
        RejectReason::NegativeSigma,
        RejectReason::TimeBackwards,
        RejectReason::DuplicateSeq,
        RejectReason::UnknownFlags,
        RejectReason::Other,
        RejectReason::ForeignPublisher,
    ];

    /// Index into `StatusSample::rejected`.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The reason at this index, if any.
    pub fn from_index(index: usize) -> Option<RejectReason> {
        Self::ALL.get(index).copied()
    }

    /// Snake-case name for logs and JSON.
    pub fn name(self) -> &'static str {
        match self {
            RejectReason::NonFinite => "non_finite",
            RejectReason::NonUnitVector => "non_unit_vector",
            RejectReason::LatitudeOutOfRange => "latitude_out_of_range",
            RejectReason::AngleOutOfRange => "angle_out_of_range",
            RejectReason::HugeValue => "huge_value",
            RejectReason::NegativeSigma => "negative_sigma",
            RejectReason::TimeBackwards => "time_backwards",
            RejectReason::DuplicateSeq => "duplicate_seq",
            RejectReason::UnknownFlags => "unknown_flags",
            RejectReason::Other => "other",
            RejectReason::ForeignPublisher => "foreign_publisher",
        }
    }
}

impl ValidationError {
    /// The counting category of this error.
    pub fn reason(&self) -> RejectReason {
        match self {
            ValidationError::NonFinite { .. } => RejectReason::NonFinite,
            ValidationError::NonUnitVector { .. } => RejectReason::NonUnitVector,
            ValidationError::LatitudeOutOfRange { .. } => RejectReason::LatitudeOutOfRange,
            ValidationError::AngleOutOfRange { .. } => RejectReason::AngleOutOfRange,
            ValidationError::HugeValue { .. } => RejectReason::HugeValue,
            ValidationError::NegativeSigma { .. } => RejectReason::NegativeSigma,
            ValidationError::UnknownFlags { .. } | ValidationError::ConflictingFlags { .. } => {
                RejectReason::UnknownFlags
            }
            ValidationError::UnknownMode { .. } | ValidationError::NonPositiveInterval => {
                RejectReason::Other
            }
            ValidationError::DuplicateSeq { .. } => RejectReason::DuplicateSeq,
            ValidationError::TimeBackwards { .. } => RejectReason::TimeBackwards,
        }
    }
}

/// `angle` wrapped into [0, 2π), exactly (plain `rem_euclid` can return 2π for tiny negatives).
pub fn wrap_two_pi(angle: f64) -> f64 {
    let wrapped = angle.rem_euclid(TAU);
    if wrapped >= TAU {
        0.0
    } else {
        wrapped
    }
}

type Check = Result<(), ValidationError>;

fn finite(field: &'static str, value: f64) -> Check {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ValidationError::NonFinite { field })
    }
}

fn finite_all(field: &'static str, values: &[f64]) -> Check {
    values.iter().try_for_each(|v| finite(field, *v))
}

fn unit_vector(field: &'static str, v: &[f64; 3]) -> Check {
    finite_all(field, v)?;
    let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if (norm - 1.0).abs() <= UNIT_NORM_TOLERANCE {
        Ok(())
    } else {
        Err(ValidationError::NonUnitVector { field, norm })
    }
}

/// Azimuth-like angle in [0, 2π).
fn azimuth(field: &'static str, value: f64) -> Check {
    finite(field, value)?;
    if (0.0..TAU).contains(&value) {
        Ok(())
    } else {
        Err(ValidationError::AngleOutOfRange { field, value })
    }
}

/// Angle in [−limit, limit].
fn symmetric(field: &'static str, value: f64, limit: f64) -> Check {
    finite(field, value)?;
    if value.abs() <= limit {
        Ok(())
    } else {
        Err(ValidationError::AngleOutOfRange { field, value })
    }
}

fn latitude(value: f64) -> Check {
    finite("lat_rad", value)?;
    if value.abs() <= FRAC_PI_2 {
        Ok(())
    } else {
        Err(ValidationError::LatitudeOutOfRange { lat_rad: value })
    }
}

fn sigma(field: &'static str, value: f64) -> Check {
    finite(field, value)?;
    if value >= 0.0 {
        Ok(())
    } else {
        Err(ValidationError::NegativeSigma { field, value })
    }
}

fn bounded(field: &'static str, value: f64, limit: f64) -> Check {
    finite(field, value)?;
    if value.abs() <= limit {
        Ok(())
    } else {
        Err(ValidationError::HugeValue {
            field,
            value,
            limit,
        })
    }
}

fn known_flags(flags: u32, known: u32) -> Check {
    match flags & !known {
        0 => Ok(()),
        bits => Err(ValidationError::UnknownFlags { bits }),
    }
}

fn known_mode(code: u32) -> Check {
    match Mode::from_u32(code) {
        Some(_) => Ok(()),
        None => Err(ValidationError::UnknownMode { code }),
    }
}

impl EsgSample {
    /// Checks the sample against the rules of [`crate::validate`].
    pub fn validate(&self) -> Result<(), ValidationError> {
        known_flags(self.flags, Self::KNOWN_FLAGS)?;
        unit_vector("h1_pickoff", &self.h1_pickoff)?;
        azimuth("case_angle_rad", self.case_angle_rad)?;
        azimuth("mount_azimuth_rad", self.mount_azimuth_rad)?;
        symmetric("mount_tilt_rad", self.mount_tilt_rad, FRAC_PI_2)?;
        symmetric("roll_rad", self.roll_rad, PI)?;
        symmetric("pitch_rad", self.pitch_rad, FRAC_PI_2)?;
        finite_all("specific_force_mps2", &self.specific_force_mps2)?;
        let f = self.specific_force_mps2;
        let magnitude = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        bounded("specific_force_mps2", magnitude, MAX_SPECIFIC_FORCE_MPS2)
    }
}

impl ImuSample {
    /// Checks the sample against the rules of [`crate::validate`]: a positive interval, finite
    /// increments, |Δθ| ≤ [`MAX_ABS_IMU_RATE_RAD_S`] and |Δv| ≤ [`MAX_SPECIFIC_FORCE_MPS2`] times
    /// the interval.
    pub fn validate(&self) -> Result<(), ValidationError> {
        known_flags(self.flags, Self::KNOWN_FLAGS)?;
        if self.interval_ns == 0 {
            return Err(ValidationError::NonPositiveInterval);
        }
        let dt = self.interval_s();
        finite_all("delta_theta_rad", &self.delta_theta_rad)?;
        finite_all("delta_v_mps", &self.delta_v_mps)?;
        let norm = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        bounded(
            "delta_theta_rad",
            norm(&self.delta_theta_rad),
            MAX_ABS_IMU_RATE_RAD_S * dt,
        )?;
        bounded(
            "delta_v_mps",
            norm(&self.delta_v_mps),
            MAX_SPECIFIC_FORCE_MPS2 * dt,
        )
    }
}

impl AidingSample {
    /// Checks the sample against the rules of [`crate::validate`]; only the fields whose
    /// validity bit is set are checked.
    pub fn validate(&self) -> Result<(), ValidationError> {
        known_flags(self.flags, Self::KNOWN_FLAGS)?;
        let both = Self::REF_HEADING_VALID | Self::COARSE_HEADING_VALID;
        if self.flags & both == both {
            return Err(ValidationError::ConflictingFlags { bits: both });
        }
        if self.has(Self::POSITION_VALID) {
            latitude(self.lat_rad)?;
            symmetric("lon_rad", self.lon_rad, PI)?;
            bounded("height_m", self.height_m, MAX_ABS_HEIGHT_M)?;
            sigma("position_sigma_m", self.position_sigma_m)?;
        }
        if self.flags & both != 0 {
            azimuth("ref_heading_rad", self.ref_heading_rad)?;
            sigma("ref_heading_sigma_rad", self.ref_heading_sigma_rad)?;
        }
        if self.has(Self::VELOCITY_VALID) {
            bounded(
                "velocity_north_mps",
                self.velocity_north_mps,
                MAX_ABS_VELOCITY_MPS,
            )?;
            bounded(
                "velocity_east_mps",
                self.velocity_east_mps,
                MAX_ABS_VELOCITY_MPS,
            )?;
        }
        Ok(())
    }
}

impl TruthSample {
    /// Checks the sample against the rules of [`crate::validate`].
    pub fn validate(&self) -> Result<(), ValidationError> {
        azimuth("heading_rad", self.heading_rad)?;
        symmetric("pitch_rad", self.pitch_rad, FRAC_PI_2)?;
        symmetric("roll_rad", self.roll_rad, PI)?;
        latitude(self.lat_rad)?;
        symmetric("lon_rad", self.lon_rad, PI)?;
        unit_vector("h1_inertial", &self.h1_inertial)?;
        finite_all("coefficients_deg_h", &self.coefficients_deg_h)?;
        finite_all("misalignment_rad", &self.misalignment_rad)?;
        finite_all("c_enh_deg_h", &self.c_enh_deg_h)
    }
}

impl AttitudeSolution {
    /// Checks the solution against the rules of [`crate::validate`]; heading and its σ are not
    /// checked when `HEADING_UNAVAILABLE` is set.
    pub fn validate(&self) -> Result<(), ValidationError> {
        known_flags(self.flags, Self::KNOWN_FLAGS)?;
        if self.has(Self::VALID | Self::HEADING_UNAVAILABLE) {
            return Err(ValidationError::ConflictingFlags {
                bits: Self::VALID | Self::HEADING_UNAVAILABLE,
            });
        }
        known_mode(self.mode)?;
        if !self.has(Self::HEADING_UNAVAILABLE) {
            azimuth("heading_rad", self.heading_rad)?;
            sigma("heading_sigma_rad", self.heading_sigma_rad)?;
        }
        if self.has(Self::HEADING_RATE_VALID) {
            bounded(
                "heading_rate_rad_s",
                self.heading_rate_rad_s,
                MAX_ABS_HEADING_RATE_RAD_S,
            )?;
        }
        symmetric("pitch_rad", self.pitch_rad, FRAC_PI_2)?;
        symmetric("roll_rad", self.roll_rad, PI)?;
        for (field, s) in [
            ("roll_sigma_rad", self.roll_sigma_rad),
            ("pitch_sigma_rad", self.pitch_sigma_rad),
        ] {
            if !s.is_nan() {
                sigma(field, s)?;
            }
        }
        Ok(())
    }
}

impl StatusSample {
    /// Checks the codes of the sample (its estimates may be NaN while they do not exist).
    pub fn validate(&self) -> Result<(), ValidationError> {
        known_mode(self.mode)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good_esg() -> EsgSample {
        EsgSample {
            seq: 7,
            t_ns: 1_774_000_000_000_000_000,
            publish_mono_ns: 1,
            h1_pickoff: [0.6, 0.0, 0.8],
            case_angle_rad: 6.0,
            mount_azimuth_rad: 0.5,
            mount_tilt_rad: -0.1,
            roll_rad: -3.0,
            pitch_rad: 0.2,
            specific_force_mps2: [0.1, -0.2, -9.81],
            ..EsgSample::default()
        }
    }

    fn good_aiding() -> AidingSample {
        AidingSample {
            lat_rad: 1.046,
            lon_rad: 0.529,
            height_m: 10.0,
            position_sigma_m: 5.0,
            ref_heading_rad: 0.52,
            ref_heading_sigma_rad: 1e-4,
            flags: AidingSample::POSITION_VALID | AidingSample::REF_HEADING_VALID,
            ..AidingSample::default()
        }
    }

    fn good_attitude() -> AttitudeSolution {
        AttitudeSolution {
            heading_rad: 0.52,
            heading_sigma_rad: 1e-4,
            mode: Mode::Calibration as u32,
            flags: AttitudeSolution::VALID,
            ..AttitudeSolution::default()
        }
    }

    fn good_truth() -> TruthSample {
        TruthSample {
            heading_rad: 0.52,
            lat_rad: 1.046,
            lon_rad: 0.529,
            h1_inertial: [0.0, 1.0, 0.0],
            ..TruthSample::default()
        }
    }

    fn esg_with(edit: impl FnOnce(&mut EsgSample)) -> Result<(), ValidationError> {
        let mut s = good_esg();
        edit(&mut s);
        s.validate()
    }

    fn aiding_with(edit: impl FnOnce(&mut AidingSample)) -> Result<(), ValidationError> {
        let mut s = good_aiding();
        edit(&mut s);
        s.validate()
    }

    #[test]
    fn good_samples_pass() {
        assert_eq!(good_esg().validate(), Ok(()));
        assert_eq!(good_aiding().validate(), Ok(()));
        assert_eq!(good_attitude().validate(), Ok(()));
        assert_eq!(good_truth().validate(), Ok(()));
        assert_eq!(StatusSample::default().validate(), Ok(()));
    }

    #[test]
    fn esg_rejects_each_bad_case() {
        use ValidationError as E;
        let nan = f64::NAN;
        assert_eq!(
            esg_with(|s| s.roll_rad = nan),
            Err(E::NonFinite { field: "roll_rad" })
        );
        assert_eq!(
            esg_with(|s| s.specific_force_mps2[1] = f64::INFINITY),
            Err(E::NonFinite {
                field: "specific_force_mps2"
            })
        );
        assert!(matches!(
            esg_with(|s| s.h1_pickoff = [0.6, 0.0, 0.8 + 2e-6]),
            Err(E::NonUnitVector {
                field: "h1_pickoff",
                ..
            })
        ));
        assert_eq!(esg_with(|s| s.h1_pickoff = [0.6, 0.0, 0.8 + 5e-7]), Ok(()));
        let out = |field, value| Err(E::AngleOutOfRange { field, value });
        assert_eq!(
            esg_with(|s| s.case_angle_rad = TAU),
            out("case_angle_rad", TAU)
        );
        assert_eq!(
            esg_with(|s| s.case_angle_rad = -0.1),
            out("case_angle_rad", -0.1)
        );
        assert_eq!(
            esg_with(|s| s.mount_azimuth_rad = 7.0),
            out("mount_azimuth_rad", 7.0)
        );
        assert_eq!(
            esg_with(|s| s.mount_tilt_rad = 1.6),
            out("mount_tilt_rad", 1.6)
        );
        assert_eq!(esg_with(|s| s.roll_rad = 3.2), out("roll_rad", 3.2));
        assert_eq!(esg_with(|s| s.pitch_rad = -1.6), out("pitch_rad", -1.6));
        assert!(matches!(
            esg_with(|s| s.specific_force_mps2 = [0.0, 0.0, -1001.0]),
            Err(E::HugeValue {
                field: "specific_force_mps2",
                ..
            })
        ));
        assert_eq!(
            esg_with(|s| s.flags = 1 << 1),
            Err(E::UnknownFlags { bits: 2 })
        );
    }

    #[test]
    fn aiding_rejects_each_bad_case() {
        use ValidationError as E;
        assert_eq!(
            aiding_with(|s| s.lat_rad = 1.6),
            Err(E::LatitudeOutOfRange { lat_rad: 1.6 })
        );
        assert_eq!(
            aiding_with(|s| s.lon_rad = -3.2),
            Err(E::AngleOutOfRange {
                field: "lon_rad",
                value: -3.2
            })
        );
        assert!(matches!(
            aiding_with(|s| s.height_m = 2e5),
            Err(E::HugeValue {
                field: "height_m",
                ..
            })
        ));
        assert!(matches!(
            aiding_with(|s| s.position_sigma_m = -1.0),
            Err(E::NegativeSigma {
                field: "position_sigma_m",
                ..
            })
        ));
        assert!(matches!(
            aiding_with(|s| s.ref_heading_rad = TAU),
            Err(E::AngleOutOfRange {
                field: "ref_heading_rad",
                ..
            })
        ));
        assert_eq!(
            aiding_with(|s| s.flags |= AidingSample::COARSE_HEADING_VALID),
            Err(E::ConflictingFlags { bits: 0b110 })
        );
        assert_eq!(
            aiding_with(|s| s.flags |= 1 << 7),
            Err(E::UnknownFlags { bits: 1 << 7 })
        );
    }

    #[test]
    fn fields_without_validity_bit_are_not_checked() {
        let no_position = aiding_with(|s| {
            s.flags = AidingSample::COARSE_HEADING_VALID;
            s.lat_rad = f64::NAN;
            s.height_m = f64::NAN;
        });
        assert_eq!(no_position, Ok(()));
        assert_eq!(
            aiding_with(|s| {
                s.flags = AidingSample::POSITION_VALID;
                s.ref_heading_rad = f64::NAN;
            }),
            Ok(())
        );
        let init = AttitudeSolution {
            heading_rad: f64::NAN,
            heading_sigma_rad: f64::NAN,
            flags: AttitudeSolution::HEADING_UNAVAILABLE,
            ..AttitudeSolution::default()
        };
        assert_eq!(init.validate(), Ok(()));
    }

    #[test]
    fn attitude_and_truth_reject_bad_cases() {
        use ValidationError as E;
        let mut a = good_attitude();
        a.flags |= AttitudeSolution::HEADING_UNAVAILABLE;
        assert!(matches!(a.validate(), Err(E::ConflictingFlags { .. })));
        let mut a = good_attitude();
        a.flags |= AttitudeSolution::HEADING_RATE_VALID;
        a.heading_rate_rad_s = f64::NAN;
        assert!(matches!(a.validate(), Err(E::NonFinite { .. })));
        a.heading_rate_rad_s = 11.0;
        assert!(matches!(a.validate(), Err(E::HugeValue { .. })));
        let mut a = good_attitude();
        a.mode = 9;
        assert_eq!(a.validate(), Err(E::UnknownMode { code: 9 }));
        let mut a = good_attitude();
        a.heading_sigma_rad = -1e-3;
        assert!(matches!(a.validate(), Err(E::NegativeSigma { .. })));
        let mut t = good_truth();
        t.h1_inertial = [0.0, 0.0, 0.0];
        assert!(matches!(t.validate(), Err(E::NonUnitVector { .. })));
        let mut t = good_truth();
        t.coefficients_deg_h[11] = f64::NAN;
        assert_eq!(
            t.validate(),
            Err(E::NonFinite {
                field: "coefficients_deg_h"
            })
        );
    }

    #[test]
    fn imu_rejects_each_bad_case() {
        let good = ImuSample {
            interval_ns: 10_000_000,
            delta_theta_rad: [7e-7, 3e-7, 6e-7],
            delta_v_mps: [0.001, -0.002, 0.098],
            flags: ImuSample::SIMULATED,
            ..ImuSample::default()
        };
        good.validate().unwrap();
        let with = |edit: fn(&mut ImuSample)| {
            let mut s = good;
            edit(&mut s);
            s.validate().map_err(|e| e.reason())
        };
        assert_eq!(with(|s| s.interval_ns = 0), Err(RejectReason::Other));
        assert_eq!(
            with(|s| s.delta_theta_rad[1] = f64::NAN),
            Err(RejectReason::NonFinite)
        );
        assert_eq!(
            with(|s| s.delta_v_mps[2] = f64::INFINITY),
            Err(RejectReason::NonFinite)
        );
        // 100 rad/s and 1000 m/s² over the 10 ms interval are the limits.
        assert_eq!(with(|s| s.delta_theta_rad[0] = 0.99), Ok(()));
        assert_eq!(
            with(|s| s.delta_theta_rad[0] = 1.01),
            Err(RejectReason::HugeValue)
        );
        assert_eq!(
            with(|s| s.delta_v_mps[0] = 10.1),
            Err(RejectReason::HugeValue)
        );
        assert_eq!(with(|s| s.flags = 1 << 5), Err(RejectReason::UnknownFlags));
    }

    #[test]
    fn every_error_has_a_reason_and_reasons_index_the_array() {
        for (i, r) in RejectReason::ALL.iter().enumerate() {
            assert_eq!(r.index(), i);
            assert_eq!(RejectReason::from_index(i), Some(*r));
        }
        assert_eq!(RejectReason::from_index(RejectReason::COUNT), None);
        let e = ValidationError::ConflictingFlags { bits: 3 };
        assert_eq!(e.reason(), RejectReason::UnknownFlags);
        assert_eq!(e.to_string(), "contradictory flag bits 0x3");
    }

    #[test]
    fn wrap_two_pi_stays_in_range() {
        for x in [
            -1e-17,
            -TAU,
            0.0,
            TAU,
            3.0 * TAU + 0.5,
            -0.5,
            f64::MIN_POSITIVE,
        ] {
            let w = wrap_two_pi(x);
            assert!((0.0..TAU).contains(&w), "{x} -> {w}");
        }
        assert!((wrap_two_pi(-0.5) - (TAU - 0.5)).abs() < 1e-15);
    }
}
