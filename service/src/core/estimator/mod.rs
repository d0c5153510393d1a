//! The estimation core: forms ĥ1 at start (8), predicts it at the working rate with the drift
//! model (8)–(9), and computes the heading with the triad (10)–(11) in the mode's attitude
//! source. Pure: no I/O and no clock; time comes in with the samples.
//!
//! A working step ([`Estimator::step`]) in the order it runs: `prediction` (ĥ1 and Φ to the
//! sample's time), `update` (a due aiding message, commanded resets and switches; `init` in
//! INIT), `heading` (the own heading, the mapping heading), `prediction` again (the drift mapped
//! for the next step). `types` and `tuning` hold the public values, `export` the checkpoint
//! state.
//!
//! ```
//! use ssgc_service::core::estimator::{Estimator, Mode, Prior};
//! let est = Estimator::new(Prior::default());
//! assert_eq!(est.mode(), Mode::Init);
//! ```

use crate::core::ekf::{chi2_threshold, Covariance};
use crate::core::inputs::{AidingInput, EsgInput, Position};
use crate::core::model::{Epoch, EpochFrames, Estimate, SlowFrames};
use crate::core::state::{C_ENH, DELTA, K0, N};
use esg_model::drift_model::{DriftModel, HarmonicDriftModel, N_COEFFS};
use esg_model::frames::{Dcm, Inertial, QuasiInertial, Vec3};
use esg_model::triad::{TriadError, MAX_LATITUDE};
use nalgebra::Matrix2;

mod export;
mod heading;
mod init;
mod prediction;
mod tuning;
mod types;
mod update;

pub use export::{EstimatorState, StateError};
pub use tuning::{FilterTuning, DEFAULT_MAP_MIN_CONDITIONING, DEFAULT_MIN_TRIAD_CONDITIONING};
pub use types::{
    AidingOutcome, EstimateSnapshot, FilterCounters, Mode, ModeChange, ModeError, Prior,
    SigmaDeferred, StartMode, StepError, StepGeometry, StepOutput, UpdateRecord,
};

/// The per-sample noise of the last heading through the triad and the fixed point, kept for
/// its σ (the state's part is taken from P when asked).
#[derive(Debug, Clone, Copy, Default)]
struct HeadingNoise {
    pickoff_var: f64,
    roll_pitch_var: f64,
    /// ∂K/∂γ and ∂K/∂θ of the heading (through the fixed point); with a consider block, ∂K/∂ε
    /// (ε_E, ε_N) for its terms of (V10).
    roll_pitch_gradient: [f64; 2],
    /// 1 − G_K ≈ 0: no azimuth in the triad at all.
    no_azimuth: bool,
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

/// The filter proper: the estimate, its covariance and what the next prediction needs.
#[derive(Debug, Clone)]
struct FilterState {
    est: Estimate,
    cov: Covariance,
    /// The frozen int frame.
    int: Dcm<QuasiInertial, Inertial>,
    /// ω^i of the last step, rad/s.
    omega: Vec3<Inertial>,
    /// The vertical's roll/pitch error covariance handed in, rad², taken into the consider
    /// block at the next propagation (`None`: a white vertical, no consider block).
    vertical_tilt: Option<Matrix2<f64>>,
    /// The vertical's heading when that covariance was handed in, rad: the tilt error is fixed
    /// in body axes and turns with the ship in geographic axes.
    vertical_heading: f64,
    /// The wander part of that error: variance per axis, rad², and time constant, s.
    vertical_wander: (f64, f64),
}

/// The time base of the steps.
#[derive(Debug, Clone, Copy)]
struct StepClock {
    last_t_ns: Option<u64>,
    /// Time step of the current step, s.
    step_dt: f64,
    measurement_period_ns: u64,
}

/// The aiding in hand: the last position and headings, and a message not yet due.
#[derive(Debug, Clone, Copy)]
struct AidingInHand {
    position: Option<Position>,
    reference: Option<HeldReference>,
    /// A reference heading not yet used by an update: (heading, σ).
    fresh_reference: Option<(f64, f64)>,
    /// The coarse heading: (heading, σ).
    coarse: Option<(f64, f64)>,
    pending_aiding: Option<AidingInput>,
}

/// Commands applied at the next working step.
#[derive(Debug, Clone, Copy)]
struct PendingCommands {
    pending_mode: Option<Mode>,
    pending_reset: bool,
}

/// The heading track: the last good own heading, its mean, and the last step's heading and
/// geometry.
#[derive(Debug, Clone)]
struct HeadingTrack {
    own_heading: Option<f64>,
    /// t_ns of the step that set `own_heading`.
    own_heading_t_ns: Option<u64>,
    /// Exponential mean of the well-conditioned own headings (τ = MEAN_HEADING_TAU_S).
    mean_heading: Option<f64>,
    last_heading: Option<heading::LastHeading>,
    geometry: Option<StepGeometry>,
    /// A heading from outside the triad for the next step's drift mapping where the triad is
    /// ill-conditioned (see [`Estimator::set_external_heading`]), rad.
    external_heading: Option<f64>,
    /// The last step's triad was well enough conditioned to map the drift with its heading.
    mappable: bool,
}

/// The bookkeeping of the updates: gating, lockout recovery, the Schmidt phase, counters.
#[derive(Debug, Clone, Copy)]
struct UpdateBook {
    /// Innovations gated in a row.
    consecutive_gated: u32,
    recovered_now: bool,
    /// In the Schmidt phase of a correction start (see `consider_parameters_above_sigma`).
    considering: bool,
    last_update: UpdateRecord,
    counters: FilterCounters,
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
    filter: FilterState,
    clock: StepClock,
    aiding: AidingInHand,
    commands: PendingCommands,
    track: HeadingTrack,
    book: UpdateBook,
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
        fresh.clock.measurement_period_ns = self.clock.measurement_period_ns;
        fresh.book.counters = self.book.counters;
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
            filter: FilterState {
                est: Estimate {
                    h1: esg_model::gyro::H1_NOMINAL_INERTIAL,
                    coefficients: prior.coefficients,
                    misalignment: prior.misalignment,
                    c_enh: prior.c_enh,
                },
                cov: Covariance::from_sigmas(&[0.0; N], &tuning.process),
                int: Dcm::identity(),
                omega: Vec3::zeros(),
                vertical_tilt: None,
                vertical_heading: f64::NAN,
                vertical_wander: (0.0, f64::INFINITY),
            },
            clock: StepClock {
                last_t_ns: None,
                step_dt: 0.0,
                measurement_period_ns: 1_000_000_000,
            },
            aiding: AidingInHand {
                position: None,
                reference: None,
                fresh_reference: None,
                coarse: None,
                pending_aiding: None,
            },
            commands: PendingCommands {
                pending_mode: None,
                pending_reset: false,
            },
            track: HeadingTrack {
                own_heading: None,
                own_heading_t_ns: None,
                mean_heading: None,
                last_heading: None,
                geometry: None,
                external_heading: None,
                mappable: false,
            },
            book: UpdateBook {
                consecutive_gated: 0,
                recovered_now: false,
                considering: false,
                last_update: UpdateRecord {
                    innovations: [f64::NAN; 2],
                    nis: f64::NAN,
                    dof: 0,
                    iterations: 0,
                },
                counters: FilterCounters::default(),
            },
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

    /// The covariance of the tilt error ε = (ε_E, ε_N) of the vertical that the next steps
    /// use (geographic axes, the believed attitude `R(ε) C^h_c`), rad², when that error is
    /// correlated in time (an IMU vertical): the consider state of docs/vertical.md §6, taken
    /// at the next measurement's propagation.
    /// The tuning's `roll_pitch_sigma` is then the white part only. `None` (the default, the
    /// given vertical): white errors, no consider state, the filter exactly as without it.
    /// `heading`: the vertical's heading, rad, at which `p` holds (the error is fixed in body
    /// axes: a turn rotates it in geographic axes).
    pub fn set_vertical_tilt_covariance(&mut self, p: Option<Matrix2<f64>>, heading: f64) {
        self.filter.vertical_tilt = p.filter(|m| m.iter().all(|v| v.is_finite()));
        self.filter.vertical_heading = heading;
    }

    /// The part of that tilt error that wanders (a first-order Gauss–Markov process: the
    /// vertical's accelerometer instability), variance per axis rad² and time constant s;
    /// the rest is a random constant. Default none (0, ∞).
    pub fn set_vertical_tilt_wander(&mut self, variance: f64, tau_s: f64) {
        if variance.is_finite() && variance >= 0.0 && tau_s > 0.0 {
            self.filter.vertical_wander = (variance, tau_s);
        }
    }

    /// The tuning in force.
    pub fn tuning(&self) -> &FilterTuning {
        &self.tuning
    }

    /// Sets the measurement period used to judge a held reference heading stale.
    pub fn set_measurement_period_ns(&mut self, ns: u64) {
        self.clock.measurement_period_ns = ns.max(1);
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
        self.filter.est.h1
    }

    /// The estimated model values.
    pub fn estimate(&self) -> &Estimate {
        &self.filter.est
    }

    /// Coefficient estimates, deg/h.
    pub fn coefficients(&self) -> &[f64; N_COEFFS] {
        &self.filter.est.coefficients
    }

    /// δ̂, rad.
    pub fn misalignment(&self) -> &[f64; 3] {
        &self.filter.est.misalignment
    }

    /// Ĉ_ENH, deg/h.
    pub fn c_enh(&self) -> &[f64; 3] {
        &self.filter.est.c_enh
    }

    /// The filter covariance (as of the last update).
    pub fn covariance(&self) -> &Covariance {
        &self.filter.cov
    }

    /// The frozen int frame.
    pub fn quasi_inertial(&self) -> &Dcm<QuasiInertial, Inertial> {
        &self.filter.int
    }

    /// Filter counters.
    pub fn counters(&self) -> &FilterCounters {
        &self.book.counters
    }

    /// The last update.
    pub fn last_update(&self) -> &UpdateRecord {
        &self.book.last_update
    }

    /// The geometry of the last working step.
    pub fn geometry(&self) -> Option<&StepGeometry> {
        self.track.geometry.as_ref()
    }

    /// The last position received.
    pub fn position(&self) -> Option<&Position> {
        self.aiding.position.as_ref()
    }

    /// The estimate with its σ.
    pub fn snapshot(&self) -> EstimateSnapshot {
        let (mut cs, mut ds, mut es) = (
            self.prior.coefficient_sigmas,
            self.prior.misalignment_sigmas,
            self.prior.c_enh_sigmas,
        );
        if self.mode != Mode::Init {
            let sig = self.filter.cov.sigmas();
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
            spin_axis: self.filter.est.h1.to_array(),
            coefficients: self.filter.est.coefficients,
            coefficient_sigmas: cs,
            misalignment: self.filter.est.misalignment,
            misalignment_sigmas: ds,
            c_enh: self.filter.est.c_enh,
            c_enh_sigmas: es,
            innovations: self.book.last_update.innovations,
            nis: self.book.last_update.nis,
            gated: self.book.counters.gated,
            updates: self.book.counters.updates,
        }
    }

    /// A heading from outside the triad (rad, e.g. the IMU's gyros, docs/vertical.md §11),
    /// used to map the drift (9) at the next steps where the triad is too ill-conditioned to
    /// map it with its own (in place of the mean of the last well-conditioned minute); it is
    /// an input, not a measurement: F drops the heading gradient there as before. `None`
    /// (the default) keeps the mean.
    pub fn set_external_heading(&mut self, heading: Option<f64>) {
        self.track.external_heading = heading.filter(|k| k.is_finite());
    }

    /// Whether the last step's triad was well conditioned (its heading maps the drift): a
    /// heading good enough to calibrate another sensor with (docs/vertical.md §11).
    pub fn heading_mappable(&self) -> bool {
        self.track.mappable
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
                self.commands.pending_mode = Some(b);
                Ok(())
            }
        }
    }

    /// Requests a filter reset: P back to its a-priori values, estimates kept; applied at the
    /// next working step.
    pub fn reset_filter(&mut self) {
        self.commands.pending_reset = true;
    }

    /// Takes an aiding message; it is applied at the working step whose time reaches its time
    /// of validity, so that ĥ1 and the measured spin axis refer to the same instant.
    pub fn aiding(&mut self, aid: &AidingInput) -> AidingOutcome {
        let outcome = if self.aiding.pending_aiding.is_some() {
            AidingOutcome::ReplacedPending
        } else {
            AidingOutcome::Queued
        };
        self.aiding.pending_aiding = Some(*aid);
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

    /// The step of the first sample after a backward jump of the producer's clock (a restarted
    /// producer, a clock stepped back; the shell decides): the interval from the last step is
    /// negative and is bridged like a gap, ĥ1 rotated back by the last rate over it (the world
    /// the samples describe is earlier), the covariance propagated over its magnitude
    /// (uncertainty never shrinks). A pending aiding message of the old time base that is not
    /// due at the new time is dropped, and the held reference keeps its age.
    pub fn step_across_time_jump(&mut self, esg: &EsgInput) -> Result<StepOutput, StepError> {
        if let Some(last) = self.clock.last_t_ns {
            let shift = |t: u64| (t as i128 + esg.t_ns as i128 - last as i128).max(0) as u64;
            if let Some(r) = self.aiding.reference.as_mut() {
                r.t_ns = shift(r.t_ns);
            }
            if self
                .aiding
                .pending_aiding
                .is_some_and(|a| a.t_ns > esg.t_ns)
            {
                self.aiding.pending_aiding = None;
            }
        }
        let out = self.step_from_last(esg, true)?;
        Ok(self.with_sigma(out))
    }

    fn step_from_last(
        &mut self,
        esg: &EsgInput,
        across_jump: bool,
    ) -> Result<StepOutput<SigmaDeferred>, StepError> {
        self.predict_to(esg.t_ns, across_jump)?;
        let measurement_due = self.take_due_aiding(esg.t_ns);

        let position = self.aiding.position.ok_or(StepError::Initialising)?;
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

        let (mode_change, reset_now) = if self.mode == Mode::Init {
            (Some(self.initialise_mode(&epoch, &position)?), false)
        } else {
            self.working_mode_step(&epoch, &position, measurement_due)
        };
        self.aiding.fresh_reference = None;

        let frames = EpochFrames::with_slow_frames(&epoch, &self.filter.est, &mut self.slow)?;
        let heading = self.solve_heading(&frames, &epoch, esg.t_ns)?;
        let (own, degraded, reference_stale) =
            (heading.own, heading.degraded, heading.reference_stale);
        self.map_drift(&frames, epoch, heading, mode_change.is_some());

        Ok(StepOutput {
            heading: own,
            heading_sigma: SigmaDeferred,
            pitch: esg.pitch,
            roll: esg.roll,
            mode: self.mode,
            reference_stale,
            mode_change,
            reset: reset_now,
            degraded,
            recovered: core::mem::take(&mut self.book.recovered_now),
        })
    }
}
