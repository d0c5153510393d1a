//! Publish-subscribe payloads: fixed-size `#[repr(C)]` structs that travel by zero copy.
//!
//! Every payload starts with the same three fields:
//!
//! | field | meaning |
//! |---|---|
//! | `seq` | +1 per sample per publisher, starting anywhere (see [`crate::SequenceTracker`]) |
//! | `t_ns` | time of validity, UTC nanoseconds since the Unix epoch, from the simulator's clock |
//! | `publish_mono_ns` | `CLOCK_MONOTONIC` at publication ([`crate::monotonic_ns`]), for latency |
//!
//! Validity travels in flag bits, never in `Option`: a field whose validity bit is clear may hold
//! NaN and is not checked by `validate()`. Angles are radians, distances metres, drift
//! coefficients deg/h (as in the scenario file and the CSV contract).
//!
//! Each `#[type_name]` is versioned (`ssgc.EsgSample.v1`): changing a layout means bumping the
//! version, so that an old peer fails at open with `IncompatibleTypes` instead of reading garbage.
//!
//! ```
//! use bus_schema::{AidingSample, EsgSample};
//!
//! let esg = EsgSample { seq: 1, h1_pickoff: [0.0, 0.0, 1.0], ..EsgSample::default() };
//! assert!(esg.validate().is_ok());
//!
//! let aiding = AidingSample {
//!     lat_rad: 1.046,
//!     flags: AidingSample::POSITION_VALID,
//!     ..AidingSample::default()
//! };
//! assert!(aiding.has(AidingSample::POSITION_VALID));
//! ```

use iceoryx2::prelude::ZeroCopySend;

use crate::validate::RejectReason;

/// One ESG read-out at the working rate: the rotor spin axis seen by the pickoffs, the case and
/// mount angles, and the IMU vertical.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("ssgc.EsgSample.v2")]
pub struct EsgSample {
    /// Sequence number, +1 per sample.
    pub seq: u64,
    /// Time of validity, UTC ns since the Unix epoch.
    pub t_ns: u64,
    /// `CLOCK_MONOTONIC` at publication, ns.
    pub publish_mono_ns: u64,
    /// Spin axis h1 in pickoff axes (unit vector).
    pub h1_pickoff: [f64; 3],
    /// Case modulation angle, [0, 2π).
    pub case_angle_rad: f64,
    /// Mount azimuth, [0, 2π).
    pub mount_azimuth_rad: f64,
    /// Mount tilt, [−π/2, π/2].
    pub mount_tilt_rad: f64,
    /// Roll from the IMU vertical, [−π, π].
    pub roll_rad: f64,
    /// Pitch from the IMU vertical, [−π/2, π/2].
    pub pitch_rad: f64,
    /// Specific force in body axes, m/s².
    pub specific_force_mps2: [f64; 3],
    /// Flag bits: [`EsgSample::SIMULATED`].
    pub flags: u32,
    /// Explicit padding to the 8-byte alignment; write 0.
    pub reserved: u32,
}

impl EsgSample {
    /// The sample comes from a simulator, not an instrument (carried to the attitude's
    /// [`AttitudeSolution::SIMULATED`]).
    pub const SIMULATED: u32 = 1 << 0;
    /// Flag bits defined by this schema version.
    pub const KNOWN_FLAGS: u32 = Self::SIMULATED;

    /// True if every bit of `flag` is set.
    pub fn has(&self, flag: u32) -> bool {
        self.flags & flag == flag
    }
}

/// Aiding at the measurement rate: position, velocity over ground, and a reference or coarse
/// heading.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("ssgc.AidingSample.v2")]
pub struct AidingSample {
    /// Sequence number, +1 per sample.
    pub seq: u64,
    /// Time of validity, UTC ns since the Unix epoch.
    pub t_ns: u64,
    /// `CLOCK_MONOTONIC` at publication, ns.
    pub publish_mono_ns: u64,
    /// Geodetic latitude, [−π/2, π/2]; valid with [`AidingSample::POSITION_VALID`].
    pub lat_rad: f64,
    /// Longitude, [−π, π]; valid with [`AidingSample::POSITION_VALID`].
    pub lon_rad: f64,
    /// Height above the ellipsoid, m; valid with [`AidingSample::POSITION_VALID`].
    pub height_m: f64,
    /// Horizontal position σ, m (≥ 0); valid with [`AidingSample::POSITION_VALID`].
    pub position_sigma_m: f64,
    /// Reference heading (REF_HEADING_VALID) or coarse heading (COARSE_HEADING_VALID), [0, 2π).
    pub ref_heading_rad: f64,
    /// σ of `ref_heading_rad` (≥ 0).
    pub ref_heading_sigma_rad: f64,
    /// Velocity over ground, north component, m/s; valid with [`AidingSample::VELOCITY_VALID`].
    pub velocity_north_mps: f64,
    /// Velocity over ground, east component, m/s; valid with [`AidingSample::VELOCITY_VALID`].
    pub velocity_east_mps: f64,
    /// [`AidingSample::POSITION_VALID`] | [`AidingSample::REF_HEADING_VALID`] |
    /// [`AidingSample::COARSE_HEADING_VALID`] | [`AidingSample::VELOCITY_VALID`].
    pub flags: u32,
    /// Explicit padding to the 8-byte alignment; write 0.
    pub reserved: u32,
}

impl AidingSample {
    /// `lat_rad`, `lon_rad`, `height_m`, `position_sigma_m` are valid.
    pub const POSITION_VALID: u32 = 1 << 0;
    /// `ref_heading_rad` is a reference heading (e.g. a GPS compass) for calibration.
    pub const REF_HEADING_VALID: u32 = 1 << 1;
    /// `ref_heading_rad` is only a coarse heading (e.g. a magnetic compass) for forming ĥ1 at a
    /// correction-mode start. Never together with `REF_HEADING_VALID`.
    pub const COARSE_HEADING_VALID: u32 = 1 << 2;
    /// `velocity_north_mps`, `velocity_east_mps` are valid (e.g. from SOG/COG).
    pub const VELOCITY_VALID: u32 = 1 << 3;
    /// Flag bits defined by this schema version.
    pub const KNOWN_FLAGS: u32 = Self::POSITION_VALID
        | Self::REF_HEADING_VALID
        | Self::COARSE_HEADING_VALID
        | Self::VELOCITY_VALID;

    /// True if every bit of `flag` is set.
    pub fn has(&self, flag: u32) -> bool {
        self.flags & flag == flag
    }
}

/// IMU increments at the working rate: the integrals of the sensed angular rate and specific
/// force over (t_ns − interval_ns, t_ns], in the IMU's sensor axes (docs/vertical.md §3).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("ssgc.ImuSample.v1")]
pub struct ImuSample {
    /// Sequence number, +1 per sample.
    pub seq: u64,
    /// Time of validity: the end of the interval, UTC ns since the Unix epoch.
    pub t_ns: u64,
    /// `CLOCK_MONOTONIC` at publication, ns.
    pub publish_mono_ns: u64,
    /// Length of the interval, ns (> 0).
    pub interval_ns: u64,
    /// Angle increment Δθ, sensor axes, rad.
    pub delta_theta_rad: [f64; 3],
    /// Velocity increment Δv (integral of the specific force), sensor axes, m/s.
    pub delta_v_mps: [f64; 3],
    /// Flag bits: [`ImuSample::SIMULATED`].
    pub flags: u32,
    /// Explicit padding to the 8-byte alignment; write 0.
    pub reserved: u32,
}

impl ImuSample {
    /// The sample comes from a simulator, not an instrument.
    pub const SIMULATED: u32 = 1 << 0;
    /// Flag bits defined by this schema version.
    pub const KNOWN_FLAGS: u32 = Self::SIMULATED;

    /// True if every bit of `flag` is set.
    pub fn has(&self, flag: u32) -> bool {
        self.flags & flag == flag
    }

    /// The interval, s.
    pub fn interval_s(&self) -> f64 {
        self.interval_ns as f64 * 1e-9
    }
}

/// The simulator's truth, for evaluation only (the service never opens `ssgc/truth`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("ssgc.TruthSample.v1")]
pub struct TruthSample {
    /// Sequence number, +1 per sample.
    pub seq: u64,
    /// Time of validity, UTC ns since the Unix epoch.
    pub t_ns: u64,
    /// `CLOCK_MONOTONIC` at publication, ns.
    pub publish_mono_ns: u64,
    /// True heading, [0, 2π).
    pub heading_rad: f64,
    /// True pitch, [−π/2, π/2].
    pub pitch_rad: f64,
    /// True roll, [−π, π].
    pub roll_rad: f64,
    /// True latitude, [−π/2, π/2].
    pub lat_rad: f64,
    /// True longitude, [−π, π].
    pub lon_rad: f64,
    /// True spin axis in inertial axes (unit vector).
    pub h1_inertial: [f64; 3],
    /// True drift coefficients, deg/h, in the order of [`COEFFICIENT_NAMES`].
    pub coefficients_deg_h: [f64; 12],
    /// True misalignment δ1, δ2, δ3, rad.
    pub misalignment_rad: [f64; 3],
    /// True geographic drift C_ENH = [E, N, H], deg/h.
    pub c_enh_deg_h: [f64; 3],
}

/// Names of the 12 drift coefficients, in their array order (also the CSV column names).
pub const COEFFICIENT_NAMES: [&str; 12] = [
    "k0", "k1N", "k2", "k3N", "k4", "k5N", "mu12", "mu23", "mu31", "nu12", "nu23", "nu31",
];

/// The service's attitude at the working rate.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("ssgc.AttitudeSolution.v3")]
pub struct AttitudeSolution {
    /// Sequence number, +1 per solution.
    pub seq: u64,
    /// Time of validity (that of the ESG sample it was computed from), UTC ns.
    pub t_ns: u64,
    /// `CLOCK_MONOTONIC` at publication, ns.
    pub publish_mono_ns: u64,
    /// Heading, [0, 2π); NaN allowed with [`AttitudeSolution::HEADING_UNAVAILABLE`].
    pub heading_rad: f64,
    /// σ of the heading (≥ 0); NaN allowed with [`AttitudeSolution::HEADING_UNAVAILABLE`].
    pub heading_sigma_rad: f64,
    /// Pitch, [−π/2, π/2].
    pub pitch_rad: f64,
    /// Roll, [−π, π].
    pub roll_rad: f64,
    /// [`Mode`] code.
    pub mode: u32,
    /// `VALID`, `ESG_STALE`, `AIDING_STALE`, `DEADLINE_MISSED`, `HEADING_UNAVAILABLE`,
    /// `HEADING_DEGRADED`, `HEADING_RATE_VALID`, `SIMULATED`, `IMU_STALE`, `HEADING_FROM_IMU`.
    pub flags: u32,
    /// `seq` of the ESG sample this solution was computed from.
    pub source_seq: u64,
    /// `publish_mono_ns` of that ESG sample (end-to-end latency = `publish_mono_ns` − this).
    pub source_publish_mono_ns: u64,
    /// Rate of turn dψ/dt, rad/s, positive = bow to starboard (heading increasing); valid with
    /// [`AttitudeSolution::HEADING_RATE_VALID`] (low-pass filtered, see the service's
    /// `heading_rate` module).
    pub heading_rate_rad_s: f64,
    /// σ of `roll_rad` (≥ 0), from the vertical the step used; NaN before the first sample.
    pub roll_sigma_rad: f64,
    /// σ of `pitch_rad` (≥ 0); NaN before the first sample.
    pub pitch_sigma_rad: f64,
}

impl AttitudeSolution {
    /// Heading, pitch and roll are valid estimates. Never together with `HEADING_UNAVAILABLE`.
    pub const VALID: u32 = 1 << 0;
    /// No ESG sample arrived within its deadline: the solution is propagated or held.
    pub const ESG_STALE: u32 = 1 << 1;
    /// No aiding message arrived within its deadline.
    pub const AIDING_STALE: u32 = 1 << 2;
    /// The service missed its own processing deadline for this cycle.
    pub const DEADLINE_MISSED: u32 = 1 << 3;
    /// No heading estimate exists yet (e.g. INIT): `heading_rad`/`heading_sigma_rad` are NaN.
    pub const HEADING_UNAVAILABLE: u32 = 1 << 4;
    /// The heading is the instrument's best effort but not VALID: the spin axis is near the
    /// local vertical (the triad carries little azimuth, σ is large) or the fixed point failed.
    pub const HEADING_DEGRADED: u32 = 1 << 5;
    /// `heading_rate_rad_s` is valid (settled over consecutive headings).
    pub const HEADING_RATE_VALID: u32 = 1 << 6;
    /// Computed from simulated ESG samples ([`EsgSample::SIMULATED`]).
    pub const SIMULATED: u32 = 1 << 7;
    /// An IMU is on the bus and this step had no IMU sample of its time: `ssgc/imu` is in an
    /// outage (no sample within its deadline) or the sample of this `t_ns` is missing. The
    /// step used the last vertical.
    pub const IMU_STALE: u32 = 1 << 8;
    /// With `VALID`: the triad carries no azimuth here (the spin axis near the local vertical)
    /// and the heading is the IMU's gyros' strapdown heading, calibrated by the triad before,
    /// with its growing σ (docs/vertical.md §11). A valid heading: clients use it as any other.
    pub const HEADING_FROM_IMU: u32 = 1 << 9;
    /// Flag bits defined by this schema version.
    pub const KNOWN_FLAGS: u32 = Self::VALID
        | Self::ESG_STALE
        | Self::AIDING_STALE
        | Self::DEADLINE_MISSED
        | Self::HEADING_UNAVAILABLE
        | Self::HEADING_DEGRADED
        | Self::HEADING_RATE_VALID
        | Self::SIMULATED
        | Self::IMU_STALE
        | Self::HEADING_FROM_IMU;

    /// True if every bit of `flag` is set.
    pub fn has(&self, flag: u32) -> bool {
        self.flags & flag == flag
    }

    /// VALID, and neither stale ESG nor missing heading: what `ssgc heading` reports as usable
    /// (a degraded heading is never VALID).
    pub fn is_usable(&self) -> bool {
        self.has(Self::VALID) && self.flags & (Self::ESG_STALE | Self::HEADING_UNAVAILABLE) == 0
    }
}

/// The service's health and estimates at 1 Hz.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("ssgc.StatusSample.v3")]
pub struct StatusSample {
    /// Sequence number, +1 per sample.
    pub seq: u64,
    /// Time of validity (the last processed ESG sample), UTC ns.
    pub t_ns: u64,
    /// `CLOCK_MONOTONIC` at publication, ns.
    pub publish_mono_ns: u64,
    /// [`Mode`] code.
    pub mode: u32,
    /// [`ModeReason`] code of the last mode switch.
    pub mode_reason: u32,
    /// Time since the service started, s.
    pub uptime_s: f64,
    /// ESG samples accepted and processed.
    pub esg_processed: u64,
    /// Aiding messages accepted and processed.
    pub aiding_processed: u64,
    /// ESG samples missed (gaps in `seq`, from [`crate::SequenceTracker`]).
    pub esg_missed: u64,
    /// Aiding messages missed (gaps in `seq`).
    pub aiding_missed: u64,
    /// Rejected inputs, indexed by [`RejectReason::index`].
    pub rejected: [u64; RejectReason::COUNT],
    /// Times the ESG deadline was missed.
    pub esg_stale_events: u64,
    /// Times the aiding deadline was missed.
    pub aiding_stale_events: u64,
    /// Cycles in which the service missed its own processing deadline.
    pub deadline_misses: u64,
    /// Innovations rejected by the χ² gate.
    pub gated_innovations: u64,
    /// Prediction step (working rate) cycle time, median, ns.
    pub step_p50_ns: u64,
    /// Prediction step cycle time, 99th percentile, ns.
    pub step_p99_ns: u64,
    /// Prediction step cycle time, maximum, ns.
    pub step_max_ns: u64,
    /// EKF update (measurement rate) cycle time, median, ns.
    pub update_p50_ns: u64,
    /// EKF update cycle time, 99th percentile, ns.
    pub update_p99_ns: u64,
    /// EKF update cycle time, maximum, ns.
    pub update_max_ns: u64,
    /// Estimated drift coefficients, deg/h, in the order of [`COEFFICIENT_NAMES`].
    pub coefficients_deg_h: [f64; 12],
    /// σ of the coefficient estimates, deg/h.
    pub coefficients_sigma_deg_h: [f64; 12],
    /// Estimated misalignment δ̂, rad.
    pub misalignment_rad: [f64; 3],
    /// σ of δ̂, rad.
    pub misalignment_sigma_rad: [f64; 3],
    /// Estimated geographic drift Ĉ_ENH = [E, N, H], deg/h.
    pub c_enh_deg_h: [f64; 3],
    /// σ of Ĉ_ENH, deg/h.
    pub c_enh_sigma_deg_h: [f64; 3],
    /// Heading, [0, 2π); NaN while no heading exists.
    pub heading_rad: f64,
    /// σ of the heading; NaN while no heading exists.
    pub heading_sigma_rad: f64,
    /// Last innovations z1, z2 (dimensionless: differences of unit-vector components); in
    /// correction mode `innovation_z[0]` is the vertical channel z_v and `innovation_z[1]` is NaN.
    pub innovation_z: [f64; 2],
    /// Normalized innovation squared of the last update.
    pub nis: f64,
    /// The process the ESG samples are taken from (empty before the first sample).
    pub esg_source: StreamSource,
    /// The process the aiding messages are taken from.
    pub aiding_source: StreamSource,
    /// Jumps of the ESG producer's clock taken (restarted producer, stepped clock).
    pub clock_jumps: u64,
    /// IMU samples accepted.
    pub imu_processed: u64,
    /// IMU samples missed (gaps in `seq`).
    pub imu_missed: u64,
    /// Times the IMU deadline was missed (outages).
    pub imu_stale_events: u64,
    /// Accepted IMU samples that met no ESG step of their `t_ns` (given to the vertical all
    /// the same).
    pub imu_unpaired: u64,
    /// ESG steps, once an IMU was seen, without an IMU sample of their `t_ns` (`IMU_STALE`).
    pub esg_without_imu: u64,
    /// The process the IMU samples are taken from.
    pub imu_source: StreamSource,
    /// Roll of the last step's vertical, rad.
    pub roll_rad: f64,
    /// Pitch of the last step's vertical, rad.
    pub pitch_rad: f64,
    /// σ of the roll, rad (NaN before the first sample).
    pub roll_sigma_rad: f64,
    /// σ of the pitch, rad.
    pub pitch_sigma_rad: f64,
    /// [`VerticalSource`] code: where roll and pitch come from.
    pub vertical_source: u32,
    /// Explicit padding to the 8-byte alignment; write 0.
    pub reserved: u32,
}

/// Where the service's roll and pitch come from (`StatusSample::vertical_source` carries its
/// code).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VerticalSource {
    /// Given with the ESG sample (`EsgSample::roll_rad`, `pitch_rad`) with a configured white σ.
    Given = 0,
    /// The service's own vertical filter on `ssgc/imu`.
    Imu = 1,
}

impl VerticalSource {
    /// The source with this code, if any.
    pub fn from_u32(code: u32) -> Option<VerticalSource> {
        [VerticalSource::Given, VerticalSource::Imu]
            .into_iter()
            .find(|v| *v as u32 == code)
    }

    /// Lower-case name, for logs, JSON and `ssgc status`.
    pub fn name(self) -> &'static str {
        match self {
            VerticalSource::Given => "given",
            VerticalSource::Imu => "imu",
        }
    }
}

/// The producer a stream is taken from: its node name (truncated to [`StreamSource::NAME_CAP`]
/// bytes) and pid; all zero while unknown.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
pub struct StreamSource {
    /// The pid of the producer's process (0: unknown).
    pub pid: u32,
    /// Bytes of `name` in use.
    pub name_len: u32,
    /// The node name, UTF-8.
    pub name: [u8; StreamSource::NAME_CAP],
}

impl StreamSource {
    /// Room for the node name, bytes.
    pub const NAME_CAP: usize = 32;

    /// The source `name` (cut at a character boundary to fit) of process `pid`.
    pub fn new(name: &str, pid: u32) -> Self {
        let mut len = name.len().min(Self::NAME_CAP);
        while !name.is_char_boundary(len) {
            len -= 1;
        }
        let mut bytes = [0; Self::NAME_CAP];
        bytes[..len].copy_from_slice(&name.as_bytes()[..len]);
        Self {
            pid,
            name_len: len as u32,
            name: bytes,
        }
    }

    /// The node name ("" when unknown or not UTF-8).
    pub fn name(&self) -> &str {
        let len = (self.name_len as usize).min(Self::NAME_CAP);
        core::str::from_utf8(&self.name[..len]).unwrap_or("")
    }

    /// True once a source was recorded.
    pub fn is_known(&self) -> bool {
        self.pid != 0 || self.name_len != 0
    }
}

impl StatusSample {
    /// Number of inputs rejected for `reason`.
    pub fn rejected_by(&self, reason: RejectReason) -> u64 {
        self.rejected[reason.index()]
    }

    /// Total number of rejected inputs.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }
}

/// Operating mode of the service (`mode` fields carry its `u32` code).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// Waiting for the first ESG sample and aiding message to form ĥ1.
    Init = 0,
    /// Estimating ĥ1, coefficients, δ and C_ENH against a reference heading.
    Calibration = 1,
    /// Operating on the instrument's own heading.
    Correction = 2,
}

/// Code of [`Mode::Init`].
pub const MODE_INIT: u32 = Mode::Init as u32;
/// Code of [`Mode::Calibration`].
pub const MODE_CALIBRATION: u32 = Mode::Calibration as u32;
/// Code of [`Mode::Correction`].
pub const MODE_CORRECTION: u32 = Mode::Correction as u32;

impl Mode {
    /// The mode with this code, if any.
    pub fn from_u32(code: u32) -> Option<Mode> {
        match code {
            MODE_INIT => Some(Mode::Init),
            MODE_CALIBRATION => Some(Mode::Calibration),
            MODE_CORRECTION => Some(Mode::Correction),
            _ => None,
        }
    }

    /// Lower-case name, as in the scenario file and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Init => "init",
            Mode::Calibration => "calibration",
            Mode::Correction => "correction",
        }
    }

    /// The mode with this lower-case name, if any.
    pub fn from_name(name: &str) -> Option<Mode> {
        [Mode::Init, Mode::Calibration, Mode::Correction]
            .into_iter()
            .find(|m| m.name() == name)
    }
}

/// Why the service is in its current mode (`StatusSample::mode_reason` carries its code).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ModeReason {
    /// The mode the service was started in (its configuration).
    Startup = 0,
    /// INIT ended: the first ESG sample and aiding message formed ĥ1.
    Initialized = 1,
    /// A `SetMode` control request.
    Commanded = 2,
    /// The configured calibration time elapsed.
    CalibrationTimeElapsed = 3,
    /// A `ResetFilter` control request sent the filter back to INIT.
    FilterReset = 4,
}

impl ModeReason {
    /// The reason with this code, if any.
    pub fn from_u32(code: u32) -> Option<ModeReason> {
        [
            ModeReason::Startup,
            ModeReason::Initialized,
            ModeReason::Commanded,
            ModeReason::CalibrationTimeElapsed,
            ModeReason::FilterReset,
        ]
        .into_iter()
        .find(|r| *r as u32 == code)
    }

    /// Snake-case name for logs and JSON.
    pub fn name(self) -> &'static str {
        match self {
            ModeReason::Startup => "startup",
            ModeReason::Initialized => "initialized",
            ModeReason::Commanded => "commanded",
            ModeReason::CalibrationTimeElapsed => "calibration_time_elapsed",
            ModeReason::FilterReset => "filter_reset",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_have_no_implicit_padding() {
        assert_eq!(core::mem::size_of::<EsgSample>(), 120);
        assert_eq!(core::mem::size_of::<AidingSample>(), 96);
        assert_eq!(core::mem::size_of::<TruthSample>(), 232);
        assert_eq!(core::mem::size_of::<AttitudeSolution>(), 104);
        assert_eq!(core::mem::size_of::<StatusSample>() % 8, 0);
    }

    #[test]
    fn type_names_are_versioned() {
        fn name<T: ZeroCopySend>() -> &'static str {
            // SAFETY: the derived type_name() only returns the literal given to #[type_name].
            unsafe { <T as ZeroCopySend>::type_name() }
        }
        assert_eq!(name::<EsgSample>(), "ssgc.EsgSample.v2");
        assert_eq!(name::<AidingSample>(), "ssgc.AidingSample.v2");
        assert_eq!(name::<TruthSample>(), "ssgc.TruthSample.v1");
        assert_eq!(name::<AttitudeSolution>(), "ssgc.AttitudeSolution.v3");
        assert_eq!(name::<StatusSample>(), "ssgc.StatusSample.v3");
    }

    #[test]
    fn stream_sources_keep_whole_characters() {
        let s = StreamSource::new("ssgc-sim", 42);
        assert_eq!((s.name(), s.pid, s.is_known()), ("ssgc-sim", 42, true));
        assert!(!StreamSource::default().is_known());
        let long = "é".repeat(20); // 40 bytes: cut to 32, a boundary
        assert_eq!(StreamSource::new(&long, 1).name(), "é".repeat(16));
        let bad = StreamSource {
            name_len: 99,
            name: [0xff; StreamSource::NAME_CAP],
            ..StreamSource::default()
        };
        assert_eq!(bad.name(), "");
    }

    #[test]
    fn mode_codes_round_trip() {
        for m in [Mode::Init, Mode::Calibration, Mode::Correction] {
            assert_eq!(Mode::from_u32(m as u32), Some(m));
            assert_eq!(Mode::from_name(m.name()), Some(m));
        }
        assert_eq!(Mode::from_u32(3), None);
        assert_eq!(ModeReason::from_u32(4), Some(ModeReason::FilterReset));
        assert_eq!(ModeReason::from_u32(5), None);
        for v in [VerticalSource::Given, VerticalSource::Imu] {
            assert_eq!(VerticalSource::from_u32(v as u32), Some(v));
        }
        assert_eq!(VerticalSource::from_u32(2), None);
    }
}
