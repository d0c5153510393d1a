//! The core's full state as a plain serde value (checkpoints; no I/O here): export it, and
//! build a core from it that continues exactly where the exported one stood.
//!
//! The geometry of the last step (`Estimator::geometry`) is not part of it: it is recomputed
//! by the next step and nothing in a step reads it.
//!
//! ```
//! use ssgc_service::core::estimator::{Estimator, Prior};
//! use esg_model::drift_model::HarmonicDriftModel;
//!
//! let est = Estimator::new(Prior::default());
//! let state = est.export_state();
//! let back = Estimator::from_state(HarmonicDriftModel, state.clone()).unwrap();
//! // (NaN innovations before any update: compare the printed values, NaN == NaN there.)
//! assert_eq!(format!("{:?}", back.export_state()), format!("{state:?}"));
//! ```

use serde::{Deserialize, Serialize};

use super::{
    AidingInHand, DriftModel, Estimator, FilterCounters, FilterState, FilterTuning, HeadingTrack,
    HeldReference, Mode, PendingCommands, Prior, StartMode, StepClock, UpdateBook, UpdateRecord,
};
use crate::core::ekf::CovarianceState;
use crate::core::ekf::{chi2_threshold, Covariance};
use crate::core::inputs::{AidingInput, Position};
use crate::core::model::Estimate;
use crate::core::state::N;
use esg_model::drift_model::N_COEFFS;
use esg_model::frames::{Dcm, Vec3};
use nalgebra::{Matrix3, SMatrix};

/// A held reference heading (see the core).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeldReferenceState {
    /// Heading, rad.
    pub heading: f64,
    /// 1σ, rad.
    pub sigma: f64,
    /// The own heading when it was fixed, rad.
    pub own_at_fix: f64,
    /// Its time of validity, ns.
    pub t_ns: u64,
}

/// Everything an [`Estimator`] holds but its drift model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimatorState {
    /// Mode in force.
    pub mode: Mode,
    /// Start mode (still relevant in INIT).
    pub start_mode: StartMode,
    /// The a-priori values.
    pub prior: Prior,
    /// The filter tuning.
    pub tuning: FilterTuning,
    /// ĥ1^i.
    pub h1: [f64; 3],
    /// Coefficient estimates, deg/h.
    pub coefficients: [f64; N_COEFFS],
    /// δ̂, rad.
    pub misalignment: [f64; 3],
    /// Ĉ_ENH, deg/h.
    pub c_enh: [f64; 3],
    /// P, the accumulated Φ and Q.
    pub covariance: CovarianceState,
    /// The frozen int frame C^int_i, column-major.
    pub int: [f64; 9],
    /// The two non-zero rows of F of the last step, column-major.
    pub f_rows: Vec<f64>,
    /// ω^i of the last step, rad/s.
    pub omega: [f64; 3],
    /// Time of validity: the last sample's t_ns.
    pub last_t_ns: Option<u64>,
    /// The last position.
    pub position: Option<Position>,
    /// The held reference heading.
    pub reference: Option<HeldReferenceState>,
    /// A reference heading not yet used by an update: (heading, σ).
    pub fresh_reference: Option<(f64, f64)>,
    /// The coarse heading: (heading, σ).
    pub coarse: Option<(f64, f64)>,
    /// An aiding message queued for a later step.
    pub pending_aiding: Option<AidingInput>,
    /// A commanded mode not yet applied.
    pub pending_mode: Option<Mode>,
    /// A reset not yet applied.
    pub pending_reset: bool,
    /// The last good own heading, rad.
    pub own_heading: Option<f64>,
    /// t_ns of the step that set it.
    pub own_heading_t_ns: Option<u64>,
    /// The mean heading that maps the drift in ill-conditioned stretches, rad.
    pub mean_heading: Option<f64>,
    /// The last step's time step, s.
    pub step_dt: f64,
    /// Innovations gated in a row.
    pub consecutive_gated: u32,
    /// The last update.
    pub last_update: UpdateRecord,
    /// Filter counters.
    pub counters: FilterCounters,
    /// Measurement period, ns.
    pub measurement_period_ns: u64,
}

/// Why a state cannot become a core.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum StateError {
    /// P or Φ has a wrong size or a non-finite value, P is not symmetric, or (in a working
    /// mode) not positive definite.
    #[error("covariance of wrong size, not finite, or not positive definite")]
    Covariance,
    /// ĥ1, ω, the int frame or F is not finite, or ĥ1 is not a unit vector.
    #[error("estimate not finite or spin axis not a unit vector")]
    Estimate,
}

impl<M: DriftModel> Estimator<M> {
    /// The full state (checkpoints).
    pub fn export_state(&self) -> EstimatorState {
        let mut int = [0.0; 9];
        int.copy_from_slice(self.filter.int.m.as_slice());
        EstimatorState {
            mode: self.mode,
            start_mode: self.start_mode,
            prior: self.prior,
            tuning: self.tuning,
            h1: self.filter.est.h1.to_array(),
            coefficients: self.filter.est.coefficients,
            misalignment: self.filter.est.misalignment,
            c_enh: self.filter.est.c_enh,
            covariance: self.filter.cov.export_state(),
            int,
            f_rows: self.filter.cov.dynamics().as_slice().to_vec(),
            omega: self.filter.omega.to_array(),
            last_t_ns: self.clock.last_t_ns,
            position: self.aiding.position,
            reference: self.aiding.reference.map(|r| HeldReferenceState {
                heading: r.heading,
                sigma: r.sigma,
                own_at_fix: r.own_at_fix,
                t_ns: r.t_ns,
            }),
            fresh_reference: self.aiding.fresh_reference,
            coarse: self.aiding.coarse,
            pending_aiding: self.aiding.pending_aiding,
            pending_mode: self.commands.pending_mode,
            pending_reset: self.commands.pending_reset,
            own_heading: self.track.own_heading,
            own_heading_t_ns: self.track.own_heading_t_ns,
            mean_heading: self.track.mean_heading,
            step_dt: self.clock.step_dt,
            consecutive_gated: self.book.consecutive_gated,
            last_update: self.book.last_update,
            counters: self.book.counters,
            measurement_period_ns: self.clock.measurement_period_ns,
        }
    }

    /// A core with `model` that continues from `state`: its next step propagates from the
    /// state's `last_t_ns` to the sample's time.
    pub fn from_state(model: M, state: EstimatorState) -> Result<Self, StateError> {
        // In INIT, P is not formed yet (zero); in a working mode it must be positive definite.
        let working = state.mode != Mode::Init;
        let mut cov =
            Covariance::from_state(&state.covariance, working).ok_or(StateError::Covariance)?;
        let norm = state.h1.iter().map(|v| v * v).sum::<f64>().sqrt();
        let finite = state.h1.iter().chain(&state.omega).chain(&state.int);
        if state.f_rows.len() != 2 * N
            || !finite.chain(&state.f_rows).all(|v| v.is_finite())
            || (norm - 1.0).abs() > 1e-6
        {
            return Err(StateError::Estimate);
        }
        cov.restore_dynamics(&SMatrix::from_column_slice(&state.f_rows));
        let tuning = state.tuning;
        // Not stored: a checkpoint taken in the Schmidt phase of a correction start has its
        // spin-axis σ still above the threshold.
        let considering = state.mode == Mode::Correction
            && cov.spin_axis_sigma() > tuning.consider_parameters_above_sigma;
        Ok(Self {
            model,
            mode: state.mode,
            start_mode: state.start_mode,
            prior: state.prior,
            tuning,
            gates: [
                chi2_threshold(1, tuning.gate_probability),
                chi2_threshold(2, tuning.gate_probability),
            ],
            filter: FilterState {
                est: Estimate {
                    h1: Vec3::from_array(state.h1),
                    coefficients: state.coefficients,
                    misalignment: state.misalignment,
                    c_enh: state.c_enh,
                },
                cov,
                int: Dcm::from_matrix(Matrix3::from_column_slice(&state.int)),
                omega: Vec3::from_array(state.omega),
                // Handed in again by the shell before the next measurement.
                vertical_tilt: None,
                vertical_heading: f64::NAN,
                vertical_wander: (0.0, f64::INFINITY),
            },
            clock: StepClock {
                last_t_ns: state.last_t_ns,
                step_dt: state.step_dt,
                measurement_period_ns: state.measurement_period_ns.max(1),
            },
            aiding: AidingInHand {
                position: state.position,
                reference: state.reference.map(|r| HeldReference {
                    heading: r.heading,
                    sigma: r.sigma,
                    own_at_fix: r.own_at_fix,
                    t_ns: r.t_ns,
                }),
                fresh_reference: state.fresh_reference,
                coarse: state.coarse,
                pending_aiding: state.pending_aiding,
            },
            commands: PendingCommands {
                pending_mode: state.pending_mode,
                pending_reset: state.pending_reset,
            },
            track: HeadingTrack {
                own_heading: state.own_heading,
                own_heading_t_ns: state.own_heading_t_ns,
                mean_heading: state.mean_heading,
                last_heading: None,
                geometry: None,
                external_heading: None,
                mappable: false,
            },
            book: UpdateBook {
                consecutive_gated: state.consecutive_gated,
                recovered_now: false,
                considering,
                last_update: state.last_update,
                counters: state.counters,
            },
            slow: Default::default(),
        })
    }
}
