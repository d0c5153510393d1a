//! The core's public value types: modes, the prior, what a step returns, counters, errors.

use super::Vec3;
use crate::core::model::Epoch;
use esg_model::drift_model::N_COEFFS;
use esg_model::frames::Inertial;
use esg_model::triad::TriadError;
use serde::{Deserialize, Serialize};

/// Operating mode (ALGORITHMS.md §5.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    /// Waiting for the first ESG sample and aiding message.
    Init,
    /// Reference heading and position: estimate ĥ1, coefficients, δ, C_ENH.
    Calibration,
    /// Position only: own heading by the fixed point; the compass effect.
    Correction,
}

impl Mode {
    /// The bus code of `bus_schema` (`MODE_INIT`…), which defines the codes.
    pub fn code(self) -> u32 {
        bus_schema::Mode::from(self) as u32
    }
}

impl From<Mode> for bus_schema::Mode {
    /// The bus's mode of a core mode.
    fn from(mode: Mode) -> Self {
        match mode {
            Mode::Init => bus_schema::Mode::Init,
            Mode::Calibration => bus_schema::Mode::Calibration,
            Mode::Correction => bus_schema::Mode::Correction,
        }
    }
}

/// The a-priori model values and their σ, from the calibration file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Prior {
    /// Drift coefficients, deg/h.
    pub coefficients: [f64; N_COEFFS],
    /// Their 1σ, deg/h.
    pub coefficient_sigmas: [f64; N_COEFFS],
    /// Pickoff misalignment δ̂, rad.
    pub misalignment: [f64; 3],
    /// Its 1σ, rad.
    pub misalignment_sigmas: [f64; 3],
    /// Geographic drifts Ĉ_ENH, deg/h.
    pub c_enh: [f64; 3],
    /// Their 1σ, deg/h.
    pub c_enh_sigmas: [f64; 3],
}

impl Default for Prior {
    /// Nothing known: zero model, σ of the paper's a-priori errors.
    fn default() -> Self {
        Self {
            coefficients: [0.0; N_COEFFS],
            coefficient_sigmas: [0.06; N_COEFFS],
            misalignment: [0.0; 3],
            misalignment_sigmas: [10.0 * esg_model::earth::ARCMIN; 3],
            c_enh: [0.0; 3],
            c_enh_sigmas: [0.01; 3],
        }
    }
}

/// How the run starts (also the config file's `filter.start_mode`, spelt in lower case).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StartMode {
    /// Calibration when the first aiding carries a reference heading, correction when it
    /// carries a coarse heading.
    #[default]
    Auto,
    /// Calibration only (waits for a reference heading).
    Calibration,
    /// Correction only (waits for a coarse or reference heading to form ĥ1).
    Correction,
}

/// Why a working step produced no heading.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum StepError {
    /// `t_ns` did not increase.
    #[error("time went backwards or repeated: {t_ns} after {last_ns}")]
    TimeNotIncreasing {
        /// The sample's time.
        t_ns: u64,
        /// The previous sample's time.
        last_ns: u64,
    },
    /// Still in INIT: no position or no heading to form ĥ1 from.
    #[error("waiting for aiding to initialise")]
    Initialising,
    /// No triad (degenerate geometry or polar latitude).
    #[error(transparent)]
    Triad(#[from] TriadError),
}

/// The attitude of one working step; `S` is the heading σ's type: `f64`, or [`SigmaDeferred`]
/// from [`Estimator::step_deferred`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput<S = f64> {
    /// Heading, rad in [0, 2π).
    pub heading: f64,
    /// Heading 1σ, rad.
    pub heading_sigma: S,
    /// IMU pitch, rad.
    pub pitch: f64,
    /// IMU roll, rad.
    pub roll: f64,
    /// Mode in force.
    pub mode: Mode,
    /// The reference heading used is older than two measurement periods (calibration).
    pub reference_stale: bool,
    /// The mode change this step made, if any.
    pub mode_change: Option<ModeChange>,
    /// This step reset the filter covariance.
    pub reset: bool,
    /// The triad is ill-conditioned (the spin axis near the local vertical, 1 − G_K below
    /// the tuning's limit) or the fixed point failed: the heading is the instrument's best
    /// effort, not a valid solution, and the filter maps the drift with the last good one.
    pub degraded: bool,
    /// This step re-opened the covariance after a run of gated innovations (lockout).
    pub recovered: bool,
}

/// The heading σ of a [`StepOutput`] not computed by the step: ask
/// [`Estimator::heading_sigma`] before the next step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SigmaDeferred;

impl StepOutput<SigmaDeferred> {
    /// This output with its heading σ.
    pub fn with_sigma(self, heading_sigma: f64) -> StepOutput {
        StepOutput {
            heading: self.heading,
            heading_sigma,
            pitch: self.pitch,
            roll: self.roll,
            mode: self.mode,
            reference_stale: self.reference_stale,
            mode_change: self.mode_change,
            reset: self.reset,
            degraded: self.degraded,
            recovered: self.recovered,
        }
    }
}

/// The geometry of the last working step, which the filter linearizes about.
#[derive(Debug, Clone, Copy)]
pub struct StepGeometry {
    /// The measured data of the step.
    pub epoch: Epoch,
    /// Heading used to map the drift (reference or own), rad.
    pub mapping_heading: f64,
    /// The mapped drift ω^i (9), rad/s.
    pub omega: Vec3<Inertial>,
}

/// What the last measurement update did.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct UpdateRecord {
    /// Innovations (z1, z2), or (z_v, NaN) in correction.
    pub innovations: [f64; 2],
    /// Normalized innovation squared.
    pub nis: f64,
    /// Degrees of freedom of the update.
    pub dof: u32,
    /// Gauss–Newton iterations used.
    pub iterations: u32,
}

/// Counters of the filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct FilterCounters {
    /// Updates applied.
    pub updates: u64,
    /// Innovations rejected by the χ² gate.
    pub gated: u64,
    /// Updates refused because P would lose positive definiteness.
    pub covariance_refusals: u64,
    /// Calibration updates skipped: no fresh reference heading.
    pub skipped_no_reference: u64,
    /// Filter resets.
    pub resets: u64,
    /// Working steps whose heading was degraded (ill-conditioned triad or no fixed point).
    pub degraded_steps: u64,
    /// Covariance re-opened after a lockout of gated innovations.
    pub recoveries: u64,
}

/// A mode change made by a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModeChange {
    /// Mode before.
    pub from: Mode,
    /// Mode after.
    pub to: Mode,
}

/// Everything the shell reports about the estimate: status, estimate CSV, calibration file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateSnapshot {
    /// Mode in force.
    pub mode: Mode,
    /// ĥ1^i.
    pub spin_axis: [f64; 3],
    /// Coefficient estimates and 1σ, deg/h.
    pub coefficients: [f64; N_COEFFS],
    /// 1σ of the coefficients, deg/h.
    pub coefficient_sigmas: [f64; N_COEFFS],
    /// δ̂, rad.
    pub misalignment: [f64; 3],
    /// 1σ of δ̂, rad.
    pub misalignment_sigmas: [f64; 3],
    /// Ĉ_ENH, deg/h.
    pub c_enh: [f64; 3],
    /// 1σ of Ĉ_ENH, deg/h.
    pub c_enh_sigmas: [f64; 3],
    /// The last innovations (z1, z2; z_v in the first slot in correction), NaN before any.
    pub innovations: [f64; 2],
    /// Normalized innovation squared of the last update, NaN before any.
    pub nis: f64,
    /// Innovations rejected by the χ² gate so far.
    pub gated: u64,
    /// Measurement updates applied so far.
    pub updates: u64,
}

impl EstimateSnapshot {
    /// The estimates and their σ as a-priori values (a restart, a calibration file).
    pub fn as_prior(&self) -> Prior {
        Prior {
            coefficients: self.coefficients,
            coefficient_sigmas: self.coefficient_sigmas,
            misalignment: self.misalignment,
            misalignment_sigmas: self.misalignment_sigmas,
            c_enh: self.c_enh,
            c_enh_sigmas: self.c_enh_sigmas,
        }
    }
}

/// What happened to an aiding message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AidingOutcome {
    /// Queued for the working step at its time of validity.
    Queued,
    /// Queued; an older message not yet applied was replaced.
    ReplacedPending,
}

/// A mode command that cannot be carried out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ModeError {
    /// INIT is entered only at start.
    #[error("INIT cannot be commanded")]
    InitNotCommandable,
}
