//! The estimation core: forms ĥ1 at start (8), predicts it at the working rate with the drift
//! model (8)–(9), and computes the heading with the triad (10)–(11) in the mode's attitude
//! source. Pure: no I/O and no clock; time comes in with the samples.
//!
//! ```
//! use ssgc_service::core::estimator::{Estimator, Mode, Prior};
//! let est = Estimator::new(Prior::default());
//! assert_eq!(est.mode(), Mode::Init);
//! ```

use super::ekf::{chi2_threshold, Covariance, ProcessNoise, UpdateError};
use super::inputs::{AidingInput, EsgInput, HeadingAid, Position};
use super::model::{
    calibration_jacobian, calibration_measurement, calibration_noise_jacobian,
    drift_and_jacobian_in, dynamics_rows, heading_gradient, heading_sensitivity_in,
    position_sigmas_rad, quasi_inertial_frame, vertical_jacobian, vertical_measurement,
    vertical_noise_jacobian, Epoch, EpochFrames, Estimate, HeadingSensitivity, NoiseSigmas,
    SlowFrames,
};
use super::state::{StateRow, StateVector, C_ENH, DELTA, H1, H3, K0, N};
use esg_model::chain::geographic_from_body;
use esg_model::drift_model::{DriftModel, HarmonicDriftModel, N_COEFFS};
use esg_model::earth::{wrap_pi, wrap_two_pi, ARCMIN, ARCSEC};
use esg_model::frames::{Dcm, Inertial, QuasiInertial, Vec3};
use esg_model::gyro::propagate_spin_axis;
use esg_model::triad::{TriadError, Turn, MAX_LATITUDE};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

mod export;
pub use export::{EstimatorState, StateError};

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
    /// The bus code of `bus_schema` (`MODE_INIT`…).
    pub fn code(self) -> u32 {
        match self {
            Mode::Init => 0,
            Mode::Calibration => 1,
            Mode::Correction => 2,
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

/// The per-sample noise of the last heading through the triad and the fixed point, kept for
/// its σ (the state's part is taken from P when asked).
#[derive(Debug, Clone, Copy, Default)]
struct HeadingNoise {
    pickoff_var: f64,
    roll_pitch_var: f64,
    /// 1 − G_K ≈ 0: no azimuth in the triad at all.
    no_azimuth: bool,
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
    /// ∂K/∂x of the output heading.
    pub heading_gradient: StateRow,
}

/// Filter settings: process noise, measurement noise, gating, iterated update.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FilterTuning {
    /// Continuous process noise.
    pub process: ProcessNoise,
    /// Pickoff noise 1σ per axis, rad.
    pub pickoff_sigma: f64,
    /// IMU roll/pitch noise 1σ, rad.
    pub roll_pitch_sigma: f64,
    /// Position 1σ, m, overriding the aiding's own σ when set.
    pub position_sigma_m: Option<f64>,
    /// Reference heading 1σ, rad, overriding the aiding's own σ when set.
    pub ref_heading_sigma: Option<f64>,
    /// χ² gate probability.
    pub gate_probability: f64,
    /// Iterate the update (Gauss–Newton) while the spin-axis σ exceeds this, rad.
    pub iterate_above_sigma: f64,
    /// Iterations of the iterated update (1: the plain EKF update).
    pub max_iterations: u32,
    /// After a correction-mode start (or a re-opened P in correction), updates correct ĥ1
    /// only and *consider* the parameters (Schmidt: zero gain rows, covariance and
    /// correlations still updated, the Joseph form holds for any gain) until the spin-axis σ
    /// first falls below this, rad. A coarse start would otherwise let the first hour's
    /// spin-axis errors drag δ, C_ENH and k1N by several σ (docs/filter-tuning.md). Not in
    /// calibration: there the spin-axis σ is held up by the drift σ the update must learn.
    pub consider_parameters_above_sigma: f64,
    /// The heading is degraded when 1 − G_K (≈ cos² of the spin axis's elevation in the
    /// level frame) is below this: cos² 85° by default, the §4 latitude limit.
    pub min_triad_conditioning: f64,
    /// Below this 1 − G_K the drift is mapped (9) with the held mean heading instead of the
    /// fixed point: there the heading error from ĥ1's error, amplified by 1/cos of the spin
    /// axis's elevation, would feed back into the drift (cos² 80° by default).
    pub map_min_conditioning: f64,
    /// Consecutive gated innovations after which the covariance is re-opened (lockout
    /// recovery); 0 never.
    pub recover_after_gated: u32,
}

impl Default for FilterTuning {
    fn default() -> Self {
        Self {
            process: ProcessNoise {
                spin_axis: (0.1 * ARCSEC).powi(2) / 3600.0,
                coefficients: 1e-8 / 3600.0,
                misalignment: 0.0,
                c_enh: 0.0,
            },
            pickoff_sigma: 15.0 * ARCSEC,
            roll_pitch_sigma: 30.0 * ARCSEC,
            position_sigma_m: None,
            ref_heading_sigma: None,
            gate_probability: 0.9999,
            iterate_above_sigma: 10.0 * ARCMIN,
            // The plain update: with the azimuth fed back about the vertical a coarse start is
            // consistent, iterating it is not (docs/filter-tuning.md).
            max_iterations: 1,
            // Off: not needed once the azimuth is fed back about the vertical.
            consider_parameters_above_sigma: f64::INFINITY,
            min_triad_conditioning: DEFAULT_MIN_TRIAD_CONDITIONING,
            map_min_conditioning: DEFAULT_MAP_MIN_CONDITIONING,
            recover_after_gated: 60,
        }
    }
}

/// cos² 85°: the triad conditioning at the §4 latitude limit for a polar spin axis.
pub const DEFAULT_MIN_TRIAD_CONDITIONING: f64 = 0.007_596_123_493_895_97;

/// cos² 80°.
pub const DEFAULT_MAP_MIN_CONDITIONING: f64 = 0.030_153_689_607_045_8;

/// Time constant of the mean heading that maps the drift in an ill-conditioned stretch, s:
/// long against the yaw of the sea, short against a turn.
const MEAN_HEADING_TAU_S: f64 = 60.0;

/// Heading σ of the covariance re-opened after a lockout, rad: the coarse start's 2°.
const RECOVERY_HEADING_SIGMA: f64 = 2.0 * core::f64::consts::PI / 180.0;

/// A new fixed point farther than this plus `MAX_TURN_RATE` × the age of the last good one
/// from it is another branch of K = G(K), not the vehicle turning, rad.
const MAX_HEADING_JUMP: f64 = 10.0 * core::f64::consts::PI / 180.0;
/// rad/s.
const MAX_TURN_RATE: f64 = 3.0 * core::f64::consts::PI / 180.0;

/// Largest heading 1σ taken from an aiding message, rad (a heading known to ±π is unknown).
const MAX_HEADING_SIGMA: f64 = core::f64::consts::PI;
/// Largest position 1σ taken from an aiding message, m (an Earth radius).
const MAX_POSITION_SIGMA_M: f64 = 6.4e6;

/// Floor of every measurement-noise variance, rad² (0.01″): keeps S invertible on
/// noise-free data.
const R_FLOOR: f64 = (0.01 * ARCSEC) * (0.01 * ARCSEC);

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

/// A held reference heading: carried between aiding messages by the increments of the
/// instrument's own heading (the reference arrives at 1 Hz, the vehicle yaws in between).
#[derive(Debug, Clone, Copy)]
struct HeldReference {
    heading: f64,
    sigma: f64,
    own_at_fix: f64,
    t_ns: u64,
}

/// A mode change made by a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModeChange {
    /// Mode before.
    pub from: Mode,
    /// Mode after.
    pub to: Mode,
}

/// The gyrocompass estimation core.
#[derive(Debug, Clone)]
pub struct Estimator<M: DriftModel = HarmonicDriftModel> {
    model: M,
    mode: Mode,
    start_mode: StartMode,
    prior: Prior,
    tuning: FilterTuning,
    /// χ² gates for 1 and 2 degrees of freedom at the tuning's probability.
    gates: [f64; 2],
    est: Estimate,
    cov: Covariance,
    int: Dcm<QuasiInertial, Inertial>,
    f_rows: SMatrix<f64, 2, N>,
    last_t_ns: Option<u64>,
    omega: Vec3<Inertial>,
    position: Option<Position>,
    reference: Option<HeldReference>,
    fresh_reference: Option<(f64, f64)>,
    coarse: Option<(f64, f64)>,
    pending_aiding: Option<AidingInput>,
    pending_mode: Option<Mode>,
    pending_reset: bool,
    own_heading: Option<f64>,
    /// t_ns of the step that set `own_heading`.
    own_heading_t_ns: Option<u64>,
    /// Exponential mean of the well-conditioned own headings (τ = MEAN_HEADING_TAU_S).
    mean_heading: Option<f64>,
    /// Time step of the current step, s.
    step_dt: f64,
    /// Innovations gated in a row.
    consecutive_gated: u32,
    recovered_now: bool,
    /// In the Schmidt phase of a correction start (see `consider_parameters_above_sigma`).
    considering: bool,
    geometry: Option<StepGeometry>,
    heading_noise: HeadingNoise,
    last_update: UpdateRecord,
    counters: FilterCounters,
    measurement_period_ns: u64,
    /// Frames of the seldom-changing inputs, kept across steps (not state).
    slow: SlowFrames,
}

impl Estimator<HarmonicDriftModel> {
    /// A core with the harmonic drift model, starting in `StartMode::Auto`.
    pub fn new(prior: Prior) -> Self {
        Self::with_model(HarmonicDriftModel, prior, StartMode::Auto)
    }
}

impl<M: DriftModel + Clone> Estimator<M> {
    /// Starts the filter again from what it has learned, for a jump of the producer's clock
    /// too large to bridge: the estimates (coefficients, δ̂, Ĉ_ENH with their σ) become the
    /// prior, the mode goes back to INIT and ĥ1 is formed again from the next aiding message
    /// with a heading, in the mode that was running. Tuning, measurement period and the filter
    /// counters are kept.
    pub fn restart_from_estimate(&mut self) {
        let prior = self.snapshot().as_prior();
        let start_mode = match self.mode {
            Mode::Init => self.start_mode,
            Mode::Calibration => StartMode::Calibration,
            Mode::Correction => StartMode::Correction,
        };
        let model = self.model.clone();
        let mut fresh = Self::with_model(model, prior, start_mode);
        fresh.set_tuning(self.tuning);
        fresh.measurement_period_ns = self.measurement_period_ns;
        fresh.counters = self.counters;
        *self = fresh;
    }
}

impl<M: DriftModel> Estimator<M> {
    /// A core with another drift model and start mode.
    pub fn with_model(model: M, prior: Prior, start_mode: StartMode) -> Self {
        let tuning = FilterTuning::default();
        Self {
            model,
            mode: Mode::Init,
            start_mode,
            prior,
            tuning,
            gates: [
                chi2_threshold(1, tuning.gate_probability),
                chi2_threshold(2, tuning.gate_probability),
            ],
            est: Estimate {
                h1: esg_model::gyro::H1_NOMINAL_INERTIAL,
                coefficients: prior.coefficients,
                misalignment: prior.misalignment,
                c_enh: prior.c_enh,
            },
            cov: Covariance::from_sigmas(&[0.0; N], &tuning.process),
            int: Dcm::identity(),
            f_rows: SMatrix::zeros(),
            last_t_ns: None,
            omega: Vec3::zeros(),
            position: None,
            reference: None,
            fresh_reference: None,
            coarse: None,
            pending_aiding: None,
            pending_mode: None,
            pending_reset: false,
            own_heading: None,
            own_heading_t_ns: None,
            mean_heading: None,
            step_dt: 0.0,
            consecutive_gated: 0,
            recovered_now: false,
            considering: false,
            geometry: None,
            heading_noise: HeadingNoise::default(),
            last_update: UpdateRecord {
                innovations: [f64::NAN; 2],
                nis: f64::NAN,
                dof: 0,
                iterations: 0,
            },
            counters: FilterCounters::default(),
            measurement_period_ns: 1_000_000_000,
            slow: SlowFrames::default(),
        }
    }

    /// Sets the filter tuning (before the first sample).
    pub fn set_tuning(&mut self, tuning: FilterTuning) {
        self.tuning = tuning;
        self.gates = [
            chi2_threshold(1, tuning.gate_probability),
            chi2_threshold(2, tuning.gate_probability),
        ];
    }

    /// The tuning in force.
    pub fn tuning(&self) -> &FilterTuning {
        &self.tuning
    }

    /// Sets the measurement period used to judge a held reference heading stale.
    pub fn set_measurement_period_ns(&mut self, ns: u64) {
        self.measurement_period_ns = ns.max(1);
    }

    /// The mode in force.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The a-priori values the core started from.
    pub fn prior(&self) -> &Prior {
        &self.prior
    }

    /// ĥ1^i.
    pub fn spin_axis(&self) -> Vec3<Inertial> {
        self.est.h1
    }

    /// The estimated model values.
    pub fn estimate(&self) -> &Estimate {
        &self.est
    }

    /// Coefficient estimates, deg/h.
    pub fn coefficients(&self) -> &[f64; N_COEFFS] {
        &self.est.coefficients
    }

    /// δ̂, rad.
    pub fn misalignment(&self) -> &[f64; 3] {
        &self.est.misalignment
    }

    /// Ĉ_ENH, deg/h.
    pub fn c_enh(&self) -> &[f64; 3] {
        &self.est.c_enh
    }

    /// The filter covariance (as of the last update).
    pub fn covariance(&self) -> &Covariance {
        &self.cov
    }

    /// The frozen int frame.
    pub fn quasi_inertial(&self) -> &Dcm<QuasiInertial, Inertial> {
        &self.int
    }

    /// Filter counters.
    pub fn counters(&self) -> &FilterCounters {
        &self.counters
    }

    /// The last update.
    pub fn last_update(&self) -> &UpdateRecord {
        &self.last_update
    }

    /// The geometry of the last working step.
    pub fn geometry(&self) -> Option<&StepGeometry> {
        self.geometry.as_ref()
    }

    /// The last position received.
    pub fn position(&self) -> Option<&Position> {
        self.position.as_ref()
    }

    /// The estimate with its σ.
    pub fn snapshot(&self) -> EstimateSnapshot {
        let (mut cs, mut ds, mut es) = (
            self.prior.coefficient_sigmas,
            self.prior.misalignment_sigmas,
            self.prior.c_enh_sigmas,
        );
        if self.mode != Mode::Init {
            let sig = self.cov.sigmas();
            cs.iter_mut()
                .enumerate()
                .for_each(|(j, v)| *v = sig[K0 + j]);
            ds.iter_mut()
                .enumerate()
                .for_each(|(j, v)| *v = sig[DELTA + j]);
            es.iter_mut()
                .enumerate()
                .for_each(|(j, v)| *v = sig[C_ENH + j]);
        }
        EstimateSnapshot {
            mode: self.mode,
            spin_axis: self.est.h1.to_array(),
            coefficients: self.est.coefficients,
            coefficient_sigmas: cs,
            misalignment: self.est.misalignment,
            misalignment_sigmas: ds,
            c_enh: self.est.c_enh,
            c_enh_sigmas: es,
            innovations: self.last_update.innovations,
            nis: self.last_update.nis,
            gated: self.counters.gated,
            updates: self.counters.updates,
        }
    }

    /// Requests a mode (commanded); applied at the next working step that makes no filter
    /// reset. INIT cannot be commanded.
    pub fn set_mode(&mut self, mode: Mode) -> Result<(), ModeError> {
        match (self.mode, mode) {
            (_, Mode::Init) => Err(ModeError::InitNotCommandable),
            (Mode::Init, _) => {
                self.start_mode = match mode {
                    Mode::Correction => StartMode::Correction,
                    _ => StartMode::Calibration,
                };
                Ok(())
            }
            (a, b) if a == b => Ok(()),
            (_, b) => {
                self.pending_mode = Some(b);
                Ok(())
            }
        }
    }

    /// Requests a filter reset: P back to its a-priori values, estimates kept; applied at the
    /// next working step.
    pub fn reset_filter(&mut self) {
        self.pending_reset = true;
    }

    /// Takes an aiding message; it is applied at the working step whose time reaches its time
    /// of validity, so that ĥ1 and the measured spin axis refer to the same instant.
    pub fn aiding(&mut self, aid: &AidingInput) -> AidingOutcome {
        let outcome = if self.pending_aiding.is_some() {
            AidingOutcome::ReplacedPending
        } else {
            AidingOutcome::Queued
        };
        self.pending_aiding = Some(*aid);
        outcome
    }

    /// One working step: propagate ĥ1 and Φ to the sample's time, apply a due aiding message
    /// (measurement update), and solve the heading.
    pub fn step(&mut self, esg: &EsgInput) -> Result<StepOutput, StepError> {
        let out = self.step_from_last(esg, false)?;
        Ok(self.with_sigma(out))
    }

    /// [`step`](Self::step) without the heading σ, a quadratic form in the 20 × 20 P (≈ 13 %
    /// of a working step): for a consumer that wants it at some steps only, from
    /// [`heading_sigma`](Self::heading_sigma) before the next step. The same state after.
    pub fn step_deferred(
        &mut self,
        esg: &EsgInput,
    ) -> Result<StepOutput<SigmaDeferred>, StepError> {
        self.step_from_last(esg, false)
    }

    /// 1σ of the heading of the last successful step, rad: ∂K/∂x P ∂K/∂xᵀ with the P now,
    /// plus the per-sample noise of the attitude source (pickoff and roll/pitch noise through
    /// the triad and the fixed point, gain 1/(1 − G_K)); π where the triad has no azimuth.
    /// `None` before the first heading.
    pub fn heading_sigma(&self) -> Option<f64> {
        let grad = &self.geometry.as_ref()?.heading_gradient;
        let noise = &self.heading_noise;
        if noise.no_azimuth {
            return Some(core::f64::consts::PI);
        }
        let mut v = self.cov.output_variance(grad);
        v += noise.pickoff_var;
        v += noise.roll_pitch_var;
        Some(v.max(0.0).sqrt())
    }

    fn with_sigma(&self, out: StepOutput<SigmaDeferred>) -> StepOutput {
        // The step that returned `out` stored the geometry.
        out.with_sigma(self.heading_sigma().unwrap_or(f64::NAN))
    }

    /// The step of the first sample after a backward jump of the producer's clock (a restarted
    /// producer, a clock stepped back; the shell decides): the interval from the last step is
    /// negative and is bridged like a gap, ĥ1 rotated back by the last rate over it (the world
    /// the samples describe is earlier), the covariance propagated over its magnitude
    /// (uncertainty never shrinks). A pending aiding message of the old time base that is not
    /// due at the new time is dropped, and the held reference keeps its age.
    pub fn step_across_time_jump(&mut self, esg: &EsgInput) -> Result<StepOutput, StepError> {
        if let Some(last) = self.last_t_ns {
            let shift = |t: u64| (t as i128 + esg.t_ns as i128 - last as i128).max(0) as u64;
            if let Some(r) = self.reference.as_mut() {
                r.t_ns = shift(r.t_ns);
            }
            if self.pending_aiding.is_some_and(|a| a.t_ns > esg.t_ns) {
                self.pending_aiding = None;
            }
        }
        let out = self.step_from_last(esg, true)?;
        Ok(self.with_sigma(out))
    }

    /// σ of the last heading `dt_s` after the last step with no sample in between (an ESG
    /// outage): the heading's variance grows by the prediction of P over `dt_s`. Nothing is
    /// changed; `None` before the first heading.
    pub fn coasting_heading_sigma(&self, heading_sigma: f64, dt_s: f64) -> Option<f64> {
        let grad = self.geometry.as_ref()?.heading_gradient;
        if !(heading_sigma.is_finite() && dt_s.is_finite() && dt_s > 0.0) {
            return heading_sigma.is_finite().then_some(heading_sigma);
        }
        let mut predicted = self.cov.clone();
        predicted.accumulate(&self.f_rows, dt_s);
        let growth = predicted.output_variance(&grad) - self.cov.output_variance(&grad);
        Some((heading_sigma * heading_sigma + growth.max(0.0)).sqrt())
    }

    fn step_from_last(
        &mut self,
        esg: &EsgInput,
        across_jump: bool,
    ) -> Result<StepOutput<SigmaDeferred>, StepError> {
        if let Some(last) = self.last_t_ns {
            if esg.t_ns <= last && !across_jump {
                return Err(StepError::TimeNotIncreasing {
                    t_ns: esg.t_ns,
                    last_ns: last,
                });
            }
            if self.mode != Mode::Init {
                let dt = (esg.t_ns as i128 - last as i128) as f64 * 1e-9;
                self.step_dt = dt;
                // (8): rotation by the rate of the previous step over dt.
                self.est.h1 = propagate_spin_axis(&self.est.h1, &self.omega, dt);
                self.cov.accumulate(&self.f_rows, dt.abs());
            }
        }
        self.last_t_ns = Some(esg.t_ns);

        let mut measurement_due = false;
        if let Some(aid) = self.pending_aiding {
            if aid.t_ns <= esg.t_ns {
                self.pending_aiding = None;
                self.take_aiding(&aid);
                measurement_due = true;
            }
        }

        let position = self.position.ok_or(StepError::Initialising)?;
        if position.lat.abs() > MAX_LATITUDE {
            return Err(TriadError::PolarLatitude {
                lat_deg: position.lat.to_degrees(),
            }
            .into());
        }
        let epoch = Epoch::with_slow_frames(
            &mut self.slow,
            esg.t_ns,
            esg.h1_pickoff,
            esg.mount_azimuth,
            esg.mount_tilt,
            esg.case_angle,
            esg.pitch,
            esg.roll,
            esg.specific_force,
            position.lat,
            position.lon,
        );

        let mut mode_change = None;
        let mut reset_now = false;
        if self.mode == Mode::Init {
            let from = self.mode;
            if !self.try_initialise(&epoch, &position)? {
                return Err(StepError::Initialising);
            }
            mode_change = Some(ModeChange {
                from,
                to: self.mode,
            });
        } else {
            if self.pending_reset {
                self.pending_reset = false;
                self.reset_covariance(&position);
                reset_now = true;
            }
            if measurement_due {
                self.cov.propagate();
                self.measurement_update(&epoch, &position);
            }
            // A switch never happens in the step of a reset (§5.1): it waits one step.
            if let (Some(m), false) = (self.pending_mode, reset_now) {
                self.pending_mode = None;
                mode_change = Some(ModeChange {
                    from: self.mode,
                    to: m,
                });
                self.mode = m;
            }
        }
        self.fresh_reference = None;

        let frames = EpochFrames::with_slow_frames(&epoch, &self.est, &mut self.slow)?;
        let triad = &frames.triad;
        // Own heading: the fixed point of §4, started from the last good solution. A solution
        // farther from it than a turn could take the vehicle is another branch: refused.
        let guess = self
            .own_heading
            .or(self.reference.map(|r| r.heading))
            .or(self.coarse.map(|c| c.0))
            .unwrap_or(0.0);
        let max_jump = self.own_heading_t_ns.map_or(f64::INFINITY, |t| {
            MAX_HEADING_JUMP + MAX_TURN_RATE * esg.t_ns.saturating_sub(t) as f64 * 1e-9
        });
        // Not carried over from the last step: a core restored from its state must go on
        // bit for bit.
        let guess_turn = Turn::new(guess);
        let solved = triad
            .heading_fixed_point_from(&guess_turn)
            .ok()
            .map(|f| f.turn)
            .filter(|k| wrap_pi(k.angle() - guess).abs() <= max_jump);
        let own_turn = solved.unwrap_or(guess_turn);
        let own = own_turn.angle();
        let sens = heading_sensitivity_in(&frames, &self.est, &epoch, &self.int, &own_turn)?;
        // Near the vertical the spin axis carries no azimuth: G_K → 1 and the fixed point
        // amplifies every error by 1/(1 − G_K). Such a heading is put out, flagged, but
        // neither kept as the next guess nor used to map the drift.
        let conditioning = 1.0 - sens.by_h2_heading;
        let degraded = solved.is_none() || conditioning < self.tuning.min_triad_conditioning;
        let mappable = !degraded && conditioning >= self.tuning.map_min_conditioning;
        if degraded {
            self.counters.degraded_steps += 1;
        } else {
            self.own_heading = Some(own);
            self.own_heading_t_ns = Some(esg.t_ns);
        }
        if mappable {
            let a = (self.step_dt / MEAN_HEADING_TAU_S).clamp(0.0, 1.0);
            self.mean_heading = Some(match self.mean_heading {
                Some(m) if a < 1.0 => wrap_two_pi(m + a * wrap_pi(own - m)),
                _ => own,
            });
        }
        let held = self.mean_heading.or(self.own_heading).unwrap_or(own);

        let mut reference_stale = false;
        let correction = self.mode == Mode::Correction;
        // The drift is mapped (9) with the mode's attitude source: in calibration the reference
        // heading, held between aiding messages. The heading put out is the instrument's own
        // in both modes: in calibration G(K_ref) would pass sin²φ of the reference noise
        // through (7.5′ RMS at 59.93° with a 10′ reference, against 1.1′ for the fixed point).
        let mapping_heading = match (self.mode, self.reference) {
            (Mode::Calibration, Some(r)) => {
                reference_stale = esg.t_ns.saturating_sub(r.t_ns) > 2 * self.measurement_period_ns;
                if mappable {
                    wrap_two_pi(r.heading + wrap_pi(own - r.own_at_fix))
                } else {
                    r.heading
                }
            }
            _ if mappable => own,
            _ => held,
        };
        let heading = own;

        let grad = heading_gradient(&sens, true);
        let mapping_turn = if mapping_heading.to_bits() == own.to_bits() {
            own_turn
        } else {
            Turn::new(mapping_heading)
        };
        // A held mapping heading does not depend on the state.
        let (omega, drift_jac) = drift_and_jacobian_in(
            &self.model,
            &frames,
            &self.est,
            &epoch,
            &mapping_turn,
            (correction && mappable).then_some(&grad),
        );
        self.omega = omega;
        self.f_rows = dynamics_rows(&drift_jac, &self.omega, &self.est.h1, &self.int);
        self.heading_noise = self.heading_noise(&sens);
        self.geometry = Some(StepGeometry {
            epoch,
            mapping_heading,
            omega: self.omega,
            heading_gradient: grad,
        });

        Ok(StepOutput {
            heading,
            heading_sigma: SigmaDeferred,
            pitch: esg.pitch,
            roll: esg.roll,
            mode: self.mode,
            reference_stale,
            mode_change,
            reset: reset_now,
            degraded,
            recovered: core::mem::take(&mut self.recovered_now),
        })
    }

    /// The per-sample noise part of σ_K²: pickoff and roll/pitch noise through the triad and
    /// the fixed point (gain 1/(1 − G_K)).
    fn heading_noise(&self, s: &HeadingSensitivity) -> HeadingNoise {
        let conditioning = 1.0 - s.by_h2_heading;
        if conditioning < 1e-9 {
            return HeadingNoise {
                no_azimuth: true,
                ..HeadingNoise::default()
            };
        }
        let gain = 1.0 / conditioning;
        let sp = self.tuning.pickoff_sigma * gain;
        let sr = self.tuning.roll_pitch_sigma * gain;
        HeadingNoise {
            pickoff_var: s.by_pickoff.iter().map(|g| (g * sp).powi(2)).sum::<f64>(),
            roll_pitch_var: s
                .by_roll_pitch
                .iter()
                .map(|g| (g * sr).powi(2))
                .sum::<f64>(),
            no_azimuth: false,
        }
    }

    fn noise_sigmas(&self, position: &Position, ref_sigma: f64) -> NoiseSigmas {
        let sigma_m = self.tuning.position_sigma_m.unwrap_or(position.sigma_m);
        let (s_lat, s_lon) = position_sigmas_rad(position.lat, position.height, sigma_m);
        let p = self.tuning.pickoff_sigma;
        let r = self.tuning.roll_pitch_sigma;
        [
            p,
            p,
            p,
            r,
            r,
            s_lat,
            s_lon,
            self.tuning.ref_heading_sigma.unwrap_or(ref_sigma),
        ]
    }

    /// The mode's measurement update: z1, z2 with the reference heading in calibration, the
    /// vertical channel z_v in correction; iterated (Gauss–Newton) while the spin axis is
    /// uncertain; χ²-gated; Joseph form; full-state feedback and a new int frame.
    fn measurement_update(&mut self, epoch: &Epoch, position: &Position) {
        let spin_axis_sigma = self.cov.spin_axis_sigma();
        let iterations = if spin_axis_sigma > self.tuning.iterate_above_sigma {
            self.tuning.max_iterations.max(1)
        } else {
            1
        };
        if spin_axis_sigma <= self.tuning.consider_parameters_above_sigma {
            self.considering = false;
        }
        let consider = self.considering;
        let int = self.int;
        // In correction the azimuth is the poorly known direction: fed back about the vertical.
        let up = (self.mode == Mode::Correction)
            .then(|| epoch.inertial_from_geographic().m.column(2).into_owned());
        let result = match self.mode {
            Mode::Calibration => {
                let Some((k_ref, ref_sigma)) = self.fresh_reference else {
                    self.counters.skipped_no_reference += 1;
                    return;
                };
                let sig = self.noise_sigmas(position, ref_sigma);
                let g = calibration_noise_jacobian(&self.est, epoch, k_ref, &int);
                let r = noise_covariance(&g, &sig);
                self.iterated_update::<2>(
                    iterations,
                    consider,
                    up,
                    &r,
                    |est| SVector::<f64, 2>::from(calibration_measurement(est, epoch, k_ref, &int)),
                    |est| calibration_jacobian(est, epoch, k_ref, &int),
                )
            }
            Mode::Correction => {
                let sig = self.noise_sigmas(position, 0.0);
                let g = vertical_noise_jacobian(&self.est, epoch);
                let r = noise_covariance(&g, &sig);
                self.iterated_update::<1>(
                    iterations,
                    consider,
                    up,
                    &r,
                    |est| SVector::<f64, 1>::new(vertical_measurement(est, epoch)),
                    |est| vertical_jacobian(est, epoch, &int),
                )
            }
            Mode::Init => return,
        };
        match result {
            Ok(x) => {
                let mut xs = [0.0; N];
                xs.copy_from_slice(x.as_slice());
                let (est, rot) = corrected(&self.est, &xs, &self.int, up.as_ref());
                self.est = est;
                if let Ok(int) = quasi_inertial_frame(&self.est.h1) {
                    // Δh is measured along the int axes, which move with ĥ1, and an azimuthal
                    // correction turns about the vertical: P must follow (rebased, turned by
                    // `rot`), or a degree-sized correction turns the azimuth variance into the
                    // elevation the next update measures, a false azimuth fix.
                    self.cov
                        .rebase_spin_axis(&int_rebase(&self.int, &int, &rot));
                    self.int = int;
                }
                self.counters.updates += 1;
            }
            Err(UpdateError::Gated { .. }) => {
                self.counters.gated += 1;
                self.consecutive_gated += 1;
                let limit = self.tuning.recover_after_gated;
                if limit > 0 && self.consecutive_gated >= limit {
                    // No chance run at a 99.99 % gate: the estimate has lost the data. Re-open
                    // P (the coarse start's heading σ, the prior's coefficient σ), keep x̂.
                    self.reset_covariance_with(position, RECOVERY_HEADING_SIGMA);
                    self.counters.recoveries += 1;
                    self.consecutive_gated = 0;
                    self.recovered_now = true;
                }
                return;
            }
            Err(_) => self.counters.covariance_refusals += 1,
        }
        self.consecutive_gated = 0;
    }

    /// Gauss–Newton iterated update on c (the estimated error): y_i = z(est − c_i) + H_i c_i,
    /// c_{i+1} = K_i y_i; the first iteration is the plain EKF update and sets the gate.
    fn iterated_update<const D: usize>(
        &mut self,
        iterations: u32,
        consider: bool,
        up: Option<Vector3<f64>>,
        r: &SMatrix<f64, D, D>,
        z: impl Fn(&Estimate) -> SVector<f64, D>,
        h: impl Fn(&Estimate) -> SMatrix<f64, D, N>,
    ) -> Result<StateVector, UpdateError> {
        let schmidt = |k: &mut SMatrix<f64, N, D>| {
            if consider {
                k.rows_mut(K0, N - K0).fill(0.0);
            }
        };
        let z0 = z(&self.est);
        let h0 = h(&self.est);
        let (mut k, s) = self.cov.gain(&h0, r)?;
        schmidt(&mut k);
        let nis = Covariance::nis(&z0, &s)?;
        self.last_update = UpdateRecord {
            innovations: [z0[0], if D > 1 { z0[D - 1] } else { f64::NAN }],
            nis,
            dof: D as u32,
            iterations: 1,
        };
        let threshold = self.gates[D.clamp(1, 2) - 1];
        if !nis.is_finite() || nis > threshold {
            return Err(UpdateError::Gated { nis, threshold });
        }
        let mut c = k * z0;
        let mut h_last = h0;
        for i in 1..iterations {
            let mut cs = [0.0; N];
            cs.copy_from_slice(c.as_slice());
            let est_i = corrected(&self.est, &cs, &self.int, up.as_ref()).0;
            let hi = h(&est_i);
            let yi = z(&est_i) + hi * c;
            let (mut ki, _) = self.cov.gain(&hi, r)?;
            schmidt(&mut ki);
            let next = ki * yi;
            let change = (next - c).norm();
            c = next;
            k = ki;
            h_last = hi;
            self.last_update.iterations = i + 1;
            if change < 1e-12 {
                break;
            }
        }
        self.cov.joseph(&k, &h_last, r)?;
        Ok(c)
    }

    fn take_aiding(&mut self, aid: &AidingInput) {
        if let Some(p) = aid.position {
            // A σ beyond any physical meaning (validation only asks σ ≥ 0) would make P
            // infinite: bounded here.
            self.position = Some(Position {
                sigma_m: p.sigma_m.min(MAX_POSITION_SIGMA_M),
                ..p
            });
        }
        let aid_heading = match aid.heading {
            HeadingAid::Reference { heading, sigma } => HeadingAid::Reference {
                heading,
                sigma: sigma.min(MAX_HEADING_SIGMA),
            },
            HeadingAid::Coarse { heading, sigma } => HeadingAid::Coarse {
                heading,
                sigma: sigma.min(MAX_HEADING_SIGMA),
            },
            HeadingAid::None => HeadingAid::None,
        };
        match aid_heading {
            HeadingAid::Reference { heading, sigma } => {
                self.fresh_reference = Some((heading, sigma));
                self.reference = Some(HeldReference {
                    heading,
                    sigma,
                    own_at_fix: self.own_heading.unwrap_or(heading),
                    t_ns: aid.t_ns,
                });
            }
            HeadingAid::Coarse { heading, sigma } => self.coarse = Some((heading, sigma)),
            HeadingAid::None => {}
        }
    }

    /// The a-priori covariance: spin axis from the start-up heading σ, the rest from the prior.
    fn initial_sigmas(&self, heading_sigma: f64, lat: f64) -> [f64; N] {
        let mut s = [0.0; N];
        // A heading error δK tilts ĥ1 horizontally by δK cos φ (22); pickoff and roll/pitch
        // errors of the forming sample add.
        let h = ((heading_sigma * lat.cos()).powi(2)
            + self.tuning.pickoff_sigma.powi(2)
            + self.tuning.roll_pitch_sigma.powi(2))
        .sqrt()
        .max(ARCSEC);
        s[H1] = h;
        s[H3] = h;
        s[K0..K0 + N_COEFFS].copy_from_slice(&self.prior.coefficient_sigmas);
        s[DELTA..DELTA + 3].copy_from_slice(&self.prior.misalignment_sigmas);
        s[C_ENH..C_ENH + 3].copy_from_slice(&self.prior.c_enh_sigmas);
        for v in &mut s {
            *v = v.max(1e-9);
        }
        s
    }

    fn reset_covariance(&mut self, position: &Position) {
        self.reset_covariance_with(position, 10.0 * ARCMIN);
        self.counters.resets += 1;
    }

    /// P from the prior, with a heading σ of at least `min_heading_sigma`.
    fn reset_covariance_with(&mut self, position: &Position, min_heading_sigma: f64) {
        let heading_sigma =
            (self.cov.spin_axis_sigma() / position.lat.cos().max(1e-3)).max(min_heading_sigma);
        self.cov = Covariance::from_sigmas(
            &self.initial_sigmas(heading_sigma, position.lat),
            &self.tuning.process,
        );
        self.considering = self.mode == Mode::Correction;
    }

    /// INIT → a working mode once position and a usable heading are known: ĥ1^i(t0) =
    /// C^i_c C^c_kn h1^kn,S (8).
    fn try_initialise(&mut self, epoch: &Epoch, position: &Position) -> Result<bool, StepError> {
        let want_correction = match self.start_mode {
            StartMode::Correction => true,
            StartMode::Calibration => false,
            StartMode::Auto => self.reference.is_none() && self.coarse.is_some(),
        };
        let (heading, sigma, mode) = match (want_correction, self.reference, self.coarse) {
            (false, Some(r), _) => (r.heading, r.sigma, Mode::Calibration),
            (true, _, Some((h, s))) => (h, s, Mode::Correction),
            (true, Some(r), None) => (r.heading, r.sigma, Mode::Correction),
            _ => return Ok(false),
        };
        let c_i_c = epoch.inertial_from_geographic()
            * geographic_from_body(heading, epoch.pitch, epoch.roll);
        let h1_body = epoch.body_from_case * epoch.spin_axis_case(&self.est.misalignment);
        self.est.h1 = (c_i_c * h1_body).normalize();
        self.int = quasi_inertial_frame(&self.est.h1)?;
        self.cov = Covariance::from_sigmas(
            &self.initial_sigmas(sigma, position.lat),
            &self.tuning.process,
        );
        self.own_heading = Some(heading);
        self.own_heading_t_ns = Some(epoch.t_ns);
        if let Some(r) = self.reference.as_mut() {
            r.own_at_fix = heading;
        }
        self.mode = mode;
        self.considering = mode == Mode::Correction;
        Ok(true)
    }
}

/// T with Δh_new = T Δh_old: the old int axes 1, 3 in the new ones.
fn int_rebase(
    old: &Dcm<QuasiInertial, Inertial>,
    new: &Dcm<QuasiInertial, Inertial>,
    rot: &Matrix3<f64>,
) -> nalgebra::Matrix2<f64> {
    let (o, n) = (old.m, new.m);
    let dot = |a: usize, b: usize| n.row(a).dot(&(rot * o.row(b).transpose()).transpose());
    nalgebra::Matrix2::new(dot(0, 0), dot(0, 2), dot(2, 0), dot(2, 2))
}

/// Full-state feedback, the azimuth about `up` when given; with the rotation that carries the
/// Δh covariance to the new ĥ1 (identity without `up`).
fn corrected(
    est: &Estimate,
    x: &[f64; N],
    int: &Dcm<QuasiInertial, Inertial>,
    up: Option<&Vector3<f64>>,
) -> (Estimate, Matrix3<f64>) {
    match up {
        Some(up) => est.corrected_about_vertical(x, int, up),
        _ => (est.corrected(x, int), Matrix3::identity()),
    }
}

/// R = G Σ Gᵀ with a floor on the diagonal.
fn noise_covariance<const D: usize>(
    g: &SMatrix<f64, D, 8>,
    sigmas: &NoiseSigmas,
) -> SMatrix<f64, D, D> {
    let mut gs = *g;
    for (j, s) in sigmas.iter().enumerate() {
        for r in 0..D {
            gs[(r, j)] *= s;
        }
    }
    let mut r = gs * gs.transpose();
    for i in 0..D {
        r[(i, i)] = r[(i, i)].max(R_FLOOR);
    }
    r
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
