//! What one Monte Carlo run keeps: an observer of [`crate::inprocess::drive`] that compares
//! the core's estimate with the truth at the measurement instants. At the 1 Hz measurement
//! rate it counts ±3σ containment of the heading and of every state and sums the squared
//! heading error; on a coarser epoch grid (default 60 s) it keeps the errors, the filter σ and
//! the NEES (see [`nees`]), so a run of 90 h holds 5400 epochs instead of 32 million steps.
//!
//! The error state is the filter's own (§5.2, estimate minus truth): Δh1, Δh3 are the
//! components of ĥ1^i − h1^i along int1 and int3 of the core's frozen frame, rad; coefficients
//! and C_ENH in deg/h; δ in rad.

use esg_model::earth::wrap_pi;
use nalgebra::SymmetricEigen;
use sensors_sim::truth::TruthEpoch;
use ssgc_service::core::estimator::{Estimator, Mode};
use ssgc_service::core::model::roll_pitch_by_tilt;
use ssgc_service::core::state::{StateMatrix, C_ENH, DELTA, H1, H3, K0, N};

use crate::inprocess::StepView;

/// A direction of the state space is *informed* when its variance, relative to the prior,
/// has dropped below this: the measurements then carry at least as much information about it
/// as the prior did (posterior information 1/λ = prior 1 + data ≥ 2).
pub const INFORMED_VARIANCE_RATIO: f64 = 0.5;
/// Eigenvalues of the prior-scaled P below this fraction of the largest are treated as zero
/// (numerical rank of the full-state NEES).
pub const RANK_TOLERANCE: f64 = 1e-12;

/// The NEES of one epoch of one run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Nees {
    /// x̃ᵀ P⁺ x̃ over the numerical range of P.
    pub full: f64,
    /// Its degrees of freedom (the numerical rank of P).
    pub full_dof: u32,
    /// The same over the informed directions only.
    pub informed: f64,
    /// Their number.
    pub informed_dof: u32,
}

/// The NEES of the error `x` under `p`, over the whole state and over the informed subspace.
///
/// P is scaled by the prior σ (`y = D⁻¹ x`, `M = D⁻¹ P D⁻¹`), which makes the units (rad,
/// deg/h) comparable and the eigenvalues of M the posterior-to-prior variance ratios of the
/// principal directions; `x̃ᵀ P⁻¹ x̃ = Σ (vᵢᵀ y)² / λᵢ` over the eigenpairs (λᵢ, vᵢ) of M.
pub fn nees(x: &[f64; N], p: &StateMatrix, prior_sigmas: &[f64; N]) -> Nees {
    let mut m = *p;
    let mut y = nalgebra::SVector::<f64, N>::zeros();
    for i in 0..N {
        y[i] = x[i] / prior_sigmas[i];
        for j in 0..N {
            m[(i, j)] /= prior_sigmas[i] * prior_sigmas[j];
        }
    }
    let eig = SymmetricEigen::new(m);
    let largest = eig.eigenvalues.max();
    let mut out = Nees::default();
    for (k, &lambda) in eig.eigenvalues.iter().enumerate() {
        if lambda <= RANK_TOLERANCE * largest {
            continue;
        }
        let term = eig.eigenvectors.column(k).dot(&y).powi(2) / lambda;
        out.full += term;
        out.full_dof += 1;
        if lambda < INFORMED_VARIANCE_RATIO {
            out.informed += term;
            out.informed_dof += 1;
        }
    }
    out
}

/// The filter's error state against the truth.
pub fn state_errors(est: &Estimator, truth: &TruthEpoch) -> [f64; N] {
    let mut x = [0.0; N];
    let dh = est.quasi_inertial().m * (est.spin_axis().v - truth.h1_inertial.v);
    x[H1] = dh[0];
    x[H3] = dh[2];
    for (j, (e, t)) in est
        .coefficients()
        .iter()
        .zip(&truth.coefficients_deg_h)
        .enumerate()
    {
        x[K0 + j] = e - t;
    }
    for j in 0..3 {
        x[DELTA + j] = est.misalignment()[j] - truth.misalignment_rad[j];
        x[C_ENH + j] = est.c_enh()[j] - truth.c_enh_deg_h[j];
    }
    x
}

/// The covariance of the vertical's (roll, pitch) error, rad²: with an IMU vertical its tilt
/// covariance as the ESG filter's consider block holds it (docs/vertical.md §6, geographic
/// axes) mapped to roll and pitch at the true attitude; with the given vertical the white
/// roll/pitch variance of R.
pub fn tilt_covariance(est: &Estimator, truth: &TruthEpoch) -> nalgebra::Matrix2<f64> {
    match est.covariance().consider() {
        Some(c) => {
            let j = roll_pitch_by_tilt(truth.heading, truth.pitch, truth.roll);
            j * c.tilt_covariance() * j.transpose()
        }
        None => nalgebra::Matrix2::identity() * est.tuning().roll_pitch_sigma.powi(2),
    }
}

/// One epoch of the grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochSample {
    /// s since the first sample.
    pub t_s: f64,
    /// Mode code (bus_schema::MODE_*).
    pub mode: u32,
    /// Heading error and its σ as put out, rad.
    pub heading_error: f64,
    pub heading_sigma: f64,
    /// State errors and filter σ, units of the state.
    pub errors: [f64; N],
    pub sigmas: [f64; N],
    /// NEES of the state.
    pub nees: Nees,
    /// NEES of the vertical's (roll, pitch) error (2 dof) under [`tilt_covariance`].
    pub tilt_nees: f64,
}

/// What a run keeps.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// The run's seed.
    pub seed: u64,
    /// The epoch grid, in time order.
    pub epochs: Vec<EpochSample>,
    /// Measurement instants counted for containment and RMS (after the skipped start).
    pub counted: u64,
    /// Of those, with |heading error| ≤ 3σ.
    pub heading_inside: u64,
    /// Of those, with |state error| ≤ 3σ, per state.
    pub state_inside: [u64; N],
    /// Of those, with |roll error| and |pitch error| ≤ 3σ (counted per axis).
    pub tilt_inside: u64,
    /// Σ heading error² over the counted instants, rad².
    pub heading_sq_sum: f64,
    /// Σ heading error² and count over the last 40 % of the run (steady state).
    pub steady_sq_sum: f64,
    pub steady_counted: u64,
    /// The last heading error, rad.
    pub final_heading_error: f64,
    /// Updates applied and innovations gated by the core.
    pub updates: u64,
    pub gated: u64,
}

/// The observer of one run.
pub struct Probe {
    grid_s: f64,
    skip_s: f64,
    steady_from_s: f64,
    prior_sigmas: Option<[f64; N]>,
    record: RunRecord,
}

impl Probe {
    /// A probe keeping an epoch every `grid_s` s and counting after `skip_s` s of a run lasting
    /// `duration_s` s.
    pub fn new(seed: u64, grid_s: f64, skip_s: f64, duration_s: f64) -> Self {
        Self {
            grid_s,
            skip_s,
            steady_from_s: 0.6 * duration_s,
            prior_sigmas: None,
            record: RunRecord {
                seed,
                epochs: Vec::with_capacity((duration_s / grid_s) as usize + 2),
                counted: 0,
                heading_inside: 0,
                state_inside: [0; N],
                tilt_inside: 0,
                heading_sq_sum: 0.0,
                steady_sq_sum: 0.0,
                steady_counted: 0,
                final_heading_error: f64::NAN,
                updates: 0,
                gated: 0,
            },
        }
    }

    /// Looks at one step (only measurement instants with a heading count).
    pub fn observe(&mut self, v: &StepView) {
        let est = v.estimator;
        if !v.aiding || est.mode() == Mode::Init {
            return;
        }
        let (Some(out), Some(truth)) = (v.output(), v.truth) else {
            return;
        };
        // The first working step holds the a-priori P (no update has been made yet).
        let prior = *self
            .prior_sigmas
            .get_or_insert_with(|| est.covariance().sigmas().into());
        let heading_error = wrap_pi(out.heading - truth.heading);
        let errors = state_errors(est, truth);
        let sigmas: [f64; N] = est.covariance().sigmas().into();
        let tilt_error = nalgebra::Vector2::new(
            wrap_pi(out.roll - truth.roll),
            wrap_pi(out.pitch - truth.pitch),
        );
        let tilt_cov = tilt_covariance(est, truth);
        let tilt_nees = tilt_cov
            .try_inverse()
            .map_or(f64::NAN, |inv| tilt_error.dot(&(inv * tilt_error)));
        let r = &mut self.record;
        r.final_heading_error = heading_error;
        r.updates = est.counters().updates;
        r.gated = est.counters().gated;
        if v.t_s >= self.skip_s {
            r.counted += 1;
            r.heading_inside += u64::from(heading_error.abs() <= 3.0 * out.heading_sigma);
            r.heading_sq_sum += heading_error * heading_error;
            for i in 0..N {
                r.state_inside[i] += u64::from(errors[i].abs() <= 3.0 * sigmas[i]);
            }
            for i in 0..2 {
                r.tilt_inside += u64::from(tilt_error[i].abs() <= 3.0 * tilt_cov[(i, i)].sqrt());
            }
        }
        if v.t_s >= self.steady_from_s {
            r.steady_counted += 1;
            r.steady_sq_sum += heading_error * heading_error;
        }
        let on_grid = (v.t_s / self.grid_s - (v.t_s / self.grid_s).round()).abs() < 1e-6;
        if on_grid {
            r.epochs.push(EpochSample {
                t_s: v.t_s,
                mode: est.mode().code(),
                heading_error,
                heading_sigma: out.heading_sigma,
                errors,
                sigmas,
                nees: nees(&errors, est.covariance().matrix(), &prior),
                tilt_nees,
            });
        }
    }

    /// The record of the finished run.
    pub fn finish(self) -> RunRecord {
        self.record
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn diag(v: &[f64; N]) -> StateMatrix {
        StateMatrix::from_diagonal(&nalgebra::SVector::<f64, N>::from(*v))
    }

    #[test]
    fn nees_of_a_diagonal_p_is_the_sum_of_squares() {
        let prior = [2.0; N];
        let mut var = [4.0; N];
        var[0] = 0.01; // informed: σ 0.1 against a prior σ 2
        var[1] = 1.0;
        let mut x = [0.0; N];
        x[0] = 0.2;
        x[1] = 1.0;
        x[5] = 4.0;
        let n = nees(&x, &diag(&var), &prior);
        assert!((n.full - (4.0 + 1.0 + 4.0)).abs() < 1e-9, "{n:?}");
        assert_eq!((n.full_dof, n.informed_dof), (20, 2));
        assert!((n.informed - 5.0).abs() < 1e-9, "{n:?}");
    }

    #[test]
    fn a_singular_direction_is_left_out_of_the_rank() {
        // Two perfectly correlated states (σ 1 each, ρ = 1): one direction has no variance.
        let prior = [1.0; N];
        let mut p = diag(&[1.0; N]);
        p[(2, 3)] = 1.0;
        p[(3, 2)] = 1.0;
        let mut x = [0.0; N];
        x[2] = 0.5;
        x[3] = 0.5;
        let n = nees(&x, &p, &prior);
        assert_eq!(n.full_dof, 19);
        // Along (1, 1)/√2 the variance is 2 and the error 0.5√2: NEES 0.25.
        assert!((n.full - 0.25).abs() < 1e-9, "{n:?}");
        assert!(n.full.is_finite() && n.informed_dof == 0);
    }
}
