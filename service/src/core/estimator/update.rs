//! The measurement update at the measurement rate (§5.2, §5.3): the aiding message taken in, the
//! mode's measurement (z1, z2 with the reference heading in calibration, the vertical channel z_v
//! in correction), iterated and χ²-gated, the Joseph form, full-state feedback; commanded resets
//! and mode switches.

use super::{DriftModel, Estimator, HeldReference, Mode, ModeChange, UpdateRecord};
use crate::core::ekf::{Covariance, UpdateError};
use crate::core::inputs::{AidingInput, HeadingAid, Position};
use crate::core::model::{
    calibration_jacobian, calibration_measurement, calibration_noise_jacobian, position_sigmas_rad,
    quasi_inertial_frame, vertical_error_jacobian, vertical_jacobian, vertical_measurement,
    vertical_noise_jacobian, Epoch, Estimate, NoiseSigmas,
};
use crate::core::state::{StateVector, K0, N};
use esg_model::earth::ARCSEC;
use esg_model::frames::{Dcm, Inertial, QuasiInertial};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Heading σ of the covariance re-opened after a lockout, rad: the coarse start's 2°.
const RECOVERY_HEADING_SIGMA: f64 = 2.0 * core::f64::consts::PI / 180.0;

/// Largest heading 1σ taken from an aiding message, rad (a heading known to ±π is unknown).
const MAX_HEADING_SIGMA: f64 = core::f64::consts::PI;
/// Largest position 1σ taken from an aiding message, m (an Earth radius).
const MAX_POSITION_SIGMA_M: f64 = 6.4e6;

/// Floor of every measurement-noise variance, rad² (0.01″): keeps S invertible on
/// noise-free data.
const R_FLOOR: f64 = (0.01 * ARCSEC) * (0.01 * ARCSEC);

impl<M: DriftModel> Estimator<M> {
    /// Takes the pending aiding message if it is due at `t_ns`; true when it is (a measurement
    /// update is due in this step).
    pub(super) fn take_due_aiding(&mut self, t_ns: u64) -> bool {
        if let Some(aid) = self.aiding.pending_aiding {
            if aid.t_ns <= t_ns {
                self.aiding.pending_aiding = None;
                self.take_aiding(&aid);
                return true;
            }
        }
        false
    }

    /// A working mode's filter step: a commanded reset, the measurement update when due, a
    /// commanded mode switch; returns the switch made and whether P was reset.
    pub(super) fn working_mode_step(
        &mut self,
        epoch: &Epoch,
        position: &Position,
        measurement_due: bool,
    ) -> (Option<ModeChange>, bool) {
        let mut mode_change = None;
        let mut reset_now = false;
        if self.commands.pending_reset {
            self.commands.pending_reset = false;
            self.reset_covariance(position);
            reset_now = true;
        }
        if measurement_due {
            let dt = self.filter.cov.since_propagation_s();
            self.filter.cov.propagate();
            if self.filter.vertical_tilt.is_some() || self.filter.cov.consider().is_some() {
                let (wander, tau) = self.filter.vertical_wander;
                self.filter.cov.feed_consider(
                    self.filter.vertical_tilt.as_ref(),
                    self.filter.vertical_heading,
                    wander,
                    (-dt / tau).exp(),
                );
            }
            self.measurement_update(epoch, position);
        }
        // A switch never happens in the step of a reset (§5.1): it waits one step.
        if let (Some(m), false) = (self.commands.pending_mode, reset_now) {
            self.commands.pending_mode = None;
            mode_change = Some(ModeChange {
                from: self.mode,
                to: m,
            });
            self.mode = m;
        }
        (mode_change, reset_now)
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
    pub(super) fn measurement_update(&mut self, epoch: &Epoch, position: &Position) {
        let spin_axis_sigma = self.filter.cov.spin_axis_sigma();
        let iterations = if spin_axis_sigma > self.tuning.iterate_above_sigma {
            self.tuning.max_iterations.max(1)
        } else {
            1
        };
        if spin_axis_sigma <= self.tuning.consider_parameters_above_sigma {
            self.book.considering = false;
        }
        let consider = self.book.considering;
        let int = self.filter.int;
        // In correction the azimuth is the poorly known direction: fed back about the vertical.
        let up = (self.mode == Mode::Correction)
            .then(|| epoch.inertial_from_geographic().m.column(2).into_owned());
        let result = match self.mode {
            Mode::Calibration => {
                let Some((k_ref, ref_sigma)) = self.aiding.fresh_reference else {
                    self.book.counters.skipped_no_reference += 1;
                    return;
                };
                let sig = self.noise_sigmas(position, ref_sigma);
                let g = calibration_noise_jacobian(&self.filter.est, epoch, k_ref, &int);
                let r = noise_covariance(&g, &sig);
                let h_e = self.consider_jacobian(&g, k_ref, epoch);
                self.iterated_update::<2>(
                    iterations,
                    consider,
                    up,
                    (&r, &h_e),
                    |est| SVector::<f64, 2>::from(calibration_measurement(est, epoch, k_ref, &int)),
                    |est| calibration_jacobian(est, epoch, k_ref, &int),
                )
            }
            Mode::Correction => {
                let sig = self.noise_sigmas(position, 0.0);
                let g = vertical_noise_jacobian(&self.filter.est, epoch);
                let r = noise_covariance(&g, &sig);
                // The attitude z_v is built with, for ε's geographic axes: the last own heading.
                let k = self.track.own_heading.or(self.aiding.coarse.map(|c| c.0));
                let h_e = self.consider_jacobian(&g, k.unwrap_or(0.0), epoch);
                self.iterated_update::<1>(
                    iterations,
                    consider,
                    up,
                    (&r, &h_e),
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
                let (est, rot) = corrected(&self.filter.est, &xs, &self.filter.int, up.as_ref());
                self.filter.est = est;
                if let Ok(int) = quasi_inertial_frame(&self.filter.est.h1) {
                    // Δh is measured along the int axes, which move with ĥ1, and an azimuthal
                    // correction turns about the vertical: P must follow (rebased, turned by
                    // `rot`), or a degree-sized correction turns the azimuth variance into the
                    // elevation the next update measures, a false azimuth fix.
                    self.filter
                        .cov
                        .rebase_spin_axis(&int_rebase(&self.filter.int, &int, &rot));
                    self.filter.int = int;
                }
                self.book.counters.updates += 1;
            }
            Err(UpdateError::Gated { .. }) => {
                self.book.counters.gated += 1;
                self.book.consecutive_gated += 1;
                let limit = self.tuning.recover_after_gated;
                if limit > 0 && self.book.consecutive_gated >= limit {
                    // No chance run at a 99.99 % gate: the estimate has lost the data. Re-open
                    // P (the coarse start's heading σ, the prior's coefficient σ), keep x̂.
                    self.reset_covariance_with(position, RECOVERY_HEADING_SIGMA);
                    self.book.counters.recoveries += 1;
                    self.book.consecutive_gated = 0;
                    self.book.recovered_now = true;
                }
                return;
            }
            Err(_) => self.book.counters.covariance_refusals += 1,
        }
        self.book.consecutive_gated = 0;
    }

    /// Gauss–Newton iterated update on c (the estimated error): y_i = z(est − c_i) + H_i c_i,
    /// c_{i+1} = K_i y_i; the first iteration is the plain EKF update and sets the gate. With
    /// a consider block (docs/vertical.md §6) the gain and the Joseph form are the augmented
    /// ones (`h_e`: ∂z/∂ε), and only x is updated.
    fn iterated_update<const D: usize>(
        &mut self,
        iterations: u32,
        consider: bool,
        up: Option<Vector3<f64>>,
        (r, h_e): (&SMatrix<f64, D, D>, &SMatrix<f64, D, 2>),
        z: impl Fn(&Estimate) -> SVector<f64, D>,
        h: impl Fn(&Estimate) -> SMatrix<f64, D, N>,
    ) -> Result<StateVector, UpdateError> {
        let schmidt = |k: &mut SMatrix<f64, N, D>| {
            if consider {
                k.rows_mut(K0, N - K0).fill(0.0);
            }
        };
        let z0 = z(&self.filter.est);
        let h0 = h(&self.filter.est);
        let (mut k, s) = self.filter.cov.gain_considering(&h0, h_e, r)?;
        schmidt(&mut k);
        let nis = Covariance::nis(&z0, &s)?;
        self.book.last_update = UpdateRecord {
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
            let est_i = corrected(&self.filter.est, &cs, &self.filter.int, up.as_ref()).0;
            let hi = h(&est_i);
            let yi = z(&est_i) + hi * c;
            let (mut ki, _) = self.filter.cov.gain_considering(&hi, h_e, r)?;
            schmidt(&mut ki);
            let next = ki * yi;
            let change = (next - c).norm();
            c = next;
            k = ki;
            h_last = hi;
            self.book.last_update.iterations = i + 1;
            if change < 1e-12 {
                break;
            }
        }
        self.filter.cov.joseph_considering(&k, &h_last, h_e, r)?;
        Ok(c)
    }

    /// ∂z/∂ε of the consider state (zero, and not computed, without one).
    fn consider_jacobian<const D: usize>(
        &self,
        g: &SMatrix<f64, D, 8>,
        heading: f64,
        epoch: &Epoch,
    ) -> SMatrix<f64, D, 2> {
        if self.filter.cov.consider().is_none() {
            return SMatrix::zeros();
        }
        vertical_error_jacobian(g, heading, epoch.pitch, epoch.roll)
    }

    fn take_aiding(&mut self, aid: &AidingInput) {
        if let Some(p) = aid.position {
            // A σ beyond any physical meaning (validation only asks σ ≥ 0) would make P
            // infinite: bounded here.
            self.aiding.position = Some(Position {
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
                self.aiding.fresh_reference = Some((heading, sigma));
                self.aiding.reference = Some(HeldReference {
                    heading,
                    sigma,
                    own_at_fix: self.track.own_heading.unwrap_or(heading),
                    t_ns: aid.t_ns,
                });
            }
            HeadingAid::Coarse { heading, sigma } => self.aiding.coarse = Some((heading, sigma)),
            HeadingAid::None => {}
        }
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
