//! Covariance bookkeeping of the 20-state extended Kalman filter (§5.2–§5.4): the transition
//! matrix Φ = E + F dT + F² dT²/2 accumulated using that only two rows of F are non-zero, F
//! held (zero-order) between its evaluations at a sub-rate of the working rate, P = Φ P Φᵀ + Q
//! at the measurement instant, the Joseph-form update with χ² gating, a symmetric
//! positive-definite P, and variances of outputs between updates (Φ through the held F to now).

use super::state::{StateMatrix, StateRow, StateVector, H1, H3, N};
use nalgebra::{Matrix2, SMatrix, SVector};

/// Dimension of the parameter part of the state (everything but Δh1, Δh3).
const NP: usize = N - 2;

/// Continuous process-noise intensities, per second, in state units.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProcessNoise {
    /// Spin-axis noise on Δh1 and Δh3, rad²/s.
    pub spin_axis: f64,
    /// Coefficient random walk, (deg/h)²/s.
    pub coefficients: f64,
    /// Misalignment random walk, rad²/s.
    pub misalignment: f64,
    /// C_ENH random walk, (deg/h)²/s.
    pub c_enh: f64,
}

impl ProcessNoise {
    fn diagonal(&self) -> [f64; N] {
        let mut q = [0.0; N];
        q[H1] = self.spin_axis;
        q[H3] = self.spin_axis;
        for v in &mut q[super::state::K0..super::state::DELTA] {
            *v = self.coefficients;
        }
        for v in &mut q[super::state::DELTA..super::state::C_ENH] {
            *v = self.misalignment;
        }
        for v in &mut q[super::state::C_ENH..] {
            *v = self.c_enh;
        }
        q
    }
}

/// χ² threshold for `dof` degrees of freedom at probability `p` (dof 1 or 2).
pub fn chi2_threshold(dof: usize, p: f64) -> f64 {
    match dof {
        2 => -2.0 * (1.0 - p).ln(),
        _ => {
            // P(χ²₁ ≤ x) = erf(√(x/2)): bisection, monotone.
            let (mut lo, mut hi) = (0.0_f64, 200.0_f64);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if libm::erf((mid / 2.0).sqrt()) < p {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        }
    }
}

/// Why a measurement update was not applied.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum UpdateError {
    /// The innovation failed the χ² gate.
    #[error("innovation gated: NIS {nis:.2} > {threshold:.2}")]
    Gated {
        /// Normalized innovation squared.
        nis: f64,
        /// Gate threshold.
        threshold: f64,
    },
    /// S was not invertible.
    #[error("innovation covariance singular")]
    SingularInnovation,
    /// The updated P was not positive definite: the update was discarded.
    #[error("updated covariance not positive definite")]
    NotPositiveDefinite,
}

/// The filter's covariance and the transition accumulated since the last update.
#[derive(Debug, Clone)]
pub struct Covariance {
    p: StateMatrix,
    /// Φ_k = [[a, b], [0, I]] accumulated since the last propagation.
    phi_a: Matrix2<f64>,
    phi_b: SMatrix<f64, 2, NP>,
    /// Time in Φ_k, s.
    elapsed_s: f64,
    q: [f64; N],
    /// The two non-zero rows of F in force (the last evaluation), held until the next.
    f: SMatrix<f64, 2, N>,
    /// Time the held F has run since Φ_k last took it in, s.
    held_s: f64,
    /// The Schmidt consider block, when the vertical's error is correlated (docs/vertical.md §6).
    consider: Option<Consider>,
    /// The vertical's heading at the last feed of the block, rad (NaN: none yet).
    consider_heading: f64,
}

/// Dimension of the consider state: the constant tilt (E, N) and its wander (E, N).
pub const NC: usize = 4;

/// The Schmidt–Kalman consider block (docs/vertical.md §6; Brown & Hwang ch. 9, Groves
/// §3.4.4): the vertical's tilt error (ε_E, ε_N), geographic axes, = a random constant ε_c
/// plus a first-order Gauss–Markov wander ε_w (the accelerometer instability's), both carried
/// in the covariance but never estimated (no gain rows); ε = ε_c + ε_w enters the
/// measurements. P_εε follows the vertical filter's tilt covariance; P_xε is carried through
/// prediction and update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Consider {
    /// P_εε over (ε_c E, N, ε_w E, N), rad².
    pub p_ee: SMatrix<f64, NC, NC>,
    /// P_xε, as of the last propagation or update (state units × rad).
    pub p_xe: SMatrix<f64, N, NC>,
}

impl Consider {
    /// The covariance of the tilt error ε = ε_c + ε_w, rad².
    pub fn tilt_covariance(&self) -> Matrix2<f64> {
        let e = expand(&Matrix2::identity());
        e * self.p_ee * e.transpose()
    }
}

/// Rows over ε (E, N) as rows over the consider state: ε = ε_c + ε_w.
fn expand<const M: usize>(h_e: &SMatrix<f64, M, 2>) -> SMatrix<f64, M, NC> {
    let mut out = SMatrix::<f64, M, NC>::zeros();
    out.fixed_columns_mut::<2>(0).copy_from(h_e);
    out.fixed_columns_mut::<2>(2).copy_from(h_e);
    out
}

/// One transition of `f` held over `dt` applied to Φ's first rows (a, b): Φ_j = E + F dT +
/// F² dT²/2 (§5.2), a ← A_j a, b ← A_j b + B_j.
fn advance(
    a_in: &Matrix2<f64>,
    b_in: &SMatrix<f64, 2, NP>,
    f: &SMatrix<f64, 2, N>,
    dt: f64,
    b_out: &mut SMatrix<f64, 2, NP>,
) -> Matrix2<f64> {
    let a = f.fixed_view::<2, 2>(0, 0).into_owned();
    // F² = [[A², A B], [0, 0]].
    let aj = Matrix2::identity() + a * dt + a * a * (dt * dt * 0.5);
    // B_j = (E + A dT/2) B dT, column by column (2 × 2 blocks).
    let m = Matrix2::identity() + a * (dt * 0.5);
    for j in 0..NP {
        let (b0, b1) = (f[(0, 2 + j)], f[(1, 2 + j)]);
        let (p0, p1) = (b_in[(0, j)], b_in[(1, j)]);
        let bj0 = (m[(0, 0)] * b0 + m[(0, 1)] * b1) * dt;
        let bj1 = (m[(1, 0)] * b0 + m[(1, 1)] * b1) * dt;
        b_out[(0, j)] = aj[(0, 0)] * p0 + aj[(0, 1)] * p1 + bj0;
        b_out[(1, j)] = aj[(1, 0)] * p0 + aj[(1, 1)] * p1 + bj1;
    }
    aj * a_in
}

impl Covariance {
    /// A diagonal P from 1σ values.
    pub fn from_sigmas(sigmas: &[f64; N], noise: &ProcessNoise) -> Self {
        let mut p = StateMatrix::zeros();
        for i in 0..N {
            p[(i, i)] = sigmas[i] * sigmas[i];
        }
        Self {
            p,
            phi_a: Matrix2::identity(),
            phi_b: SMatrix::zeros(),
            elapsed_s: 0.0,
            q: noise.diagonal(),
            f: SMatrix::zeros(),
            held_s: 0.0,
            consider: None,
            consider_heading: f64::NAN,
        }
    }

    /// The consider block, if any.
    pub fn consider(&self) -> Option<&Consider> {
        self.consider.as_ref()
    }

    /// Replaces the consider block (checkpoint restore, tests).
    pub fn set_consider(&mut self, consider: Option<Consider>) {
        self.consider = consider;
    }

    /// Takes the vertical's current tilt covariance `p` (E, N) and heading `heading` (rad),
    /// right after a propagation. Both parts of ε are fixed in body axes (the accelerometers'
    /// bias, misalignment and instability): a turn by ΔK since the last feed rotates them in
    /// geographic axes, ε ← T(ΔK) ε (docs/vertical.md §6). The wander ε_w keeps the variance
    /// `wander_var` per axis (at most half the smaller variance of `p`), its correlation with x
    /// decays by `rho` = exp(−Δt/τ) over the propagation; the constant ε_c has the rest,
    /// p − wander, its new value the old one turned and then mapped by A = L_new L_T⁻¹
    /// (Cholesky factors of p − wander and of the turned old covariance T P_old Tᵀ): a fully
    /// correlated random constant whose covariance follows the vertical's,
    /// P_xε_c ← P_xε_c (A T)ᵀ. The first ε (or one after a non-positive-definite P) is
    /// uncorrelated with x; `None` removes the block.
    pub fn feed_consider(
        &mut self,
        p: Option<&Matrix2<f64>>,
        heading: f64,
        wander_var: f64,
        rho: f64,
    ) {
        let Some(pn) = p else {
            self.consider = None;
            self.consider_heading = f64::NAN;
            return;
        };
        let turn = if (heading - self.consider_heading).is_finite() {
            let (s, c) = (heading - self.consider_heading).sin_cos();
            // Body-fixed (E, N) components at a heading turned clockwise by ΔK.
            Matrix2::new(c, s, -s, c)
        } else {
            Matrix2::identity()
        };
        if heading.is_finite() {
            self.consider_heading = heading;
        }
        let pn = (pn + pn.transpose()) * 0.5;
        let w = wander_var
            .max(0.0)
            .min(0.5 * pn[(0, 0)].min(pn[(1, 1)]).max(0.0));
        let pc = pn - Matrix2::identity() * w;
        let mut p_xe = SMatrix::<f64, N, NC>::zeros();
        if let (Some(c), Some(ln)) = (&self.consider, pc.cholesky()) {
            let pc_old = c.p_ee.fixed_view::<2, 2>(0, 0).into_owned();
            let pc_turned = turn * pc_old * turn.transpose();
            if let Some(lo) = ((pc_turned + pc_turned.transpose()) * 0.5).cholesky() {
                let a = ln.l() * lo.l().try_inverse().unwrap_or_else(Matrix2::zeros) * turn;
                let xc = c.p_xe.fixed_columns::<2>(0) * a.transpose();
                p_xe.fixed_columns_mut::<2>(0).copy_from(&xc);
            }
            let w_old = c.p_ee[(2, 2)];
            if w_old > 0.0 && w > 0.0 {
                // Isotropic: the turn keeps its covariance, and turns its correlation with x.
                let xw =
                    c.p_xe.fixed_columns::<2>(2) * turn.transpose() * (rho * (w / w_old).sqrt());
                p_xe.fixed_columns_mut::<2>(2).copy_from(&xw);
            }
        }
        let mut p_ee = SMatrix::<f64, NC, NC>::zeros();
        p_ee.fixed_view_mut::<2, 2>(0, 0).copy_from(&pc);
        p_ee[(2, 2)] = w;
        p_ee[(3, 3)] = w;
        self.consider = Some(Consider { p_ee, p_xe });
    }

    /// P as of the last propagation or update.
    pub fn matrix(&self) -> &StateMatrix {
        &self.p
    }

    /// Replaces P (checkpoint restore, tests).
    pub fn set_matrix(&mut self, p: StateMatrix) {
        self.p = p;
    }

    /// Accumulates one working step: Φ_j = E + F dT + F² dT²/2, Φ_k ← Φ_j Φ_k. `f` holds the
    /// two non-zero rows of F.
    pub fn accumulate(&mut self, f: &SMatrix<f64, 2, N>, dt: f64) {
        let b_in = self.phi_b;
        self.phi_a = advance(&self.phi_a, &b_in, f, dt, &mut self.phi_b);
        self.elapsed_s += dt;
    }

    /// A working step of `dt` under the held F: taken into Φ_k at the next evaluation of F
    /// ([`set_dynamics`](Self::set_dynamics)), at a propagation, or on the fly for an output.
    pub fn hold(&mut self, dt: f64) {
        self.held_s += dt;
    }

    /// Takes the held interval into Φ_k (one transition over it with the held F).
    pub fn flush(&mut self) {
        if self.held_s != 0.0 {
            let (f, dt) = (self.f, self.held_s);
            self.accumulate(&f, dt);
            self.held_s = 0.0;
        }
    }

    /// A new evaluation of F's two non-zero rows: the old one's held interval is taken into
    /// Φ_k first.
    pub fn set_dynamics(&mut self, f: &SMatrix<f64, 2, N>) {
        self.flush();
        self.f = *f;
    }

    /// The F rows in force.
    pub fn dynamics(&self) -> &SMatrix<f64, 2, N> {
        &self.f
    }

    /// Sets the F rows in force as they were (checkpoint restore): nothing is flushed.
    pub fn restore_dynamics(&mut self, f: &SMatrix<f64, 2, N>) {
        self.f = *f;
    }

    /// Time the held F has run since it was last taken into Φ_k, s.
    pub fn held_s(&self) -> f64 {
        self.held_s
    }

    /// Time since the last propagation (in Φ_k and held), s.
    pub fn since_propagation_s(&self) -> f64 {
        self.elapsed_s + self.held_s
    }

    #[cfg(test)]
    fn phi(&self) -> StateMatrix {
        let mut c = self.clone();
        c.flush();
        let mut phi = StateMatrix::identity();
        phi.fixed_view_mut::<2, 2>(0, 0).copy_from(&c.phi_a);
        phi.fixed_view_mut::<2, NP>(0, 2).copy_from(&c.phi_b);
        phi
    }

    /// The first two rows of Φ_k, [a, b].
    fn phi_rows(&self) -> SMatrix<f64, 2, N> {
        let mut r = SMatrix::<f64, 2, N>::zeros();
        r.fixed_view_mut::<2, 2>(0, 0).copy_from(&self.phi_a);
        r.fixed_view_mut::<2, NP>(0, 2).copy_from(&self.phi_b);
        r
    }

    /// Φ M Φᵀ for Φ = identity but its first two rows `r`: only those rows and columns change.
    fn congruence(r: &SMatrix<f64, 2, N>, m: &StateMatrix) -> StateMatrix {
        let t = r * m; // rows 0..2 of Φ M
        let corner = t * r.transpose();
        let mut out = *m;
        for i in 0..2 {
            for j in 0..N {
                out[(i, j)] = t[(i, j)];
                out[(j, i)] = t[(i, j)];
            }
        }
        out.fixed_view_mut::<2, 2>(0, 0).copy_from(&corner);
        out
    }

    /// Re-expresses Δh (the first two states) in new axes, Δh' = T Δh: P ← J P Jᵀ with
    /// J = diag(T, I). Only right after an update, when Φ_k is the identity.
    pub fn rebase_spin_axis(&mut self, t: &Matrix2<f64>) {
        let mut r = SMatrix::<f64, 2, N>::zeros();
        r.fixed_view_mut::<2, 2>(0, 0).copy_from(t);
        self.p = Self::congruence(&r, &self.p);
        self.symmetrize();
        if let Some(c) = self.consider.as_mut() {
            let top = t * c.p_xe.fixed_rows::<2>(0);
            c.p_xe.fixed_rows_mut::<2>(0).copy_from(&top);
        }
    }

    /// P ← Φ P Φᵀ + Q_k, Q_k = ½ (Φ Q Φᵀ + Q) T (trapezoid); restarts the accumulation.
    pub fn propagate(&mut self) {
        self.flush();
        let r = self.phi_rows();
        let t = self.elapsed_s;
        let mut qd = StateMatrix::zeros();
        for i in 0..N {
            qd[(i, i)] = self.q[i];
        }
        let qk = (Self::congruence(&r, &qd) + qd) * (0.5 * t);
        self.p = Self::congruence(&r, &self.p) + qk;
        self.symmetrize();
        if let Some(c) = self.consider.as_mut() {
            // Φ P_xε: Φ differs from E in its first two rows only (ε adds nothing to F:
            // docs/vertical.md §6).
            let top = r * c.p_xe;
            c.p_xe.fixed_rows_mut::<2>(0).copy_from(&top);
        }
        self.phi_a = Matrix2::identity();
        self.phi_b = SMatrix::zeros();
        self.elapsed_s = 0.0;
    }

    /// Variance of the output `g · x` now, between updates: (g Φ) P (g Φ)ᵀ + g Q gᵀ T, Φ the
    /// transition since the last propagation (Φ_k and the held interval).
    pub fn output_variance(&self, g: &StateRow) -> f64 {
        let gp = self.row_through_transition(g);
        // gp P gpᵀ of the symmetric P: the diagonal plus twice the strict upper triangle,
        // the triangle as column sums (independent lanes: no long chain of dependent adds).
        let mut upper = [0.0; N];
        for j in 1..N {
            let column = &self.p.as_slice()[j * N..j * N + j];
            for (u, p) in upper[..j].iter_mut().zip(column) {
                *u += p * gp[j];
            }
        }
        let mut v = 0.0;
        for i in 0..N {
            v += gp[i] * (self.p[(i, i)] * gp[i] + 2.0 * upper[i]);
        }
        for i in 0..N {
            v += g[i] * g[i] * self.q[i] * self.since_propagation_s();
        }
        v
    }

    /// g Φ, Φ the transition since the last propagation (Φ_k and the held interval).
    fn row_through_transition(&self, g: &StateRow) -> [f64; N] {
        let mut b_now = SMatrix::<f64, 2, NP>::zeros();
        let a_now;
        let (a, b) = if self.held_s != 0.0 {
            a_now = advance(&self.phi_a, &self.phi_b, &self.f, self.held_s, &mut b_now);
            (&a_now, &b_now)
        } else {
            (&self.phi_a, &self.phi_b)
        };
        // g Φ: Φ differs from E in its first two rows only.
        let (g0, g1) = (g[0], g[1]);
        let mut gp = [0.0; N];
        gp[0] = g0 * a[(0, 0)] + g1 * a[(1, 0)];
        gp[1] = g0 * a[(0, 1)] + g1 * a[(1, 1)];
        for j in 0..NP {
            gp[2 + j] = g[2 + j] + (g0 * b[(0, j)] + g1 * b[(1, j)]);
        }
        gp
    }

    /// The consider terms of the variance of the output `g · x + g_ε · ε` now (V10):
    /// g_ε P_εε g_εᵀ + 2 (g Φ) P_xε g_εᵀ; zero without a consider block.
    pub fn consider_variance(&self, g: &StateRow, g_e: &[f64; 2]) -> f64 {
        let Some(c) = &self.consider else {
            return 0.0;
        };
        let ge = expand(&SMatrix::<f64, 1, 2>::new(g_e[0], g_e[1])).transpose();
        let gp = self.row_through_transition(g);
        let xe = c.p_xe * ge;
        let cross: f64 = gp.iter().zip(xe.iter()).map(|(a, b)| a * b).sum();
        ge.dot(&(c.p_ee * ge)) + 2.0 * cross
    }

    /// The Kalman gain of x and the augmented S for rows `h` over x and `h_e` over ε (the
    /// consider block; without one, [`gain`](Self::gain)): C = P Hᵀ + P_xε H_εᵀ,
    /// S = H C + H_ε (H P_xε + H_ε P_εε)ᵀ + R, K = C S⁻¹ (no gain for ε).
    pub fn gain_considering<const M: usize>(
        &self,
        h: &SMatrix<f64, M, N>,
        h_e: &SMatrix<f64, M, 2>,
        r: &SMatrix<f64, M, M>,
    ) -> Result<(SMatrix<f64, N, M>, SMatrix<f64, M, M>), UpdateError> {
        let Some(c) = &self.consider else {
            return self.gain(h, r);
        };
        let h_e = &expand(h_e);
        let ch = self.p * h.transpose() + c.p_xe * h_e.transpose();
        let d = h * c.p_xe + h_e * c.p_ee;
        let s = h * ch + h_e * d.transpose() + r;
        let s = (s + s.transpose()) * 0.5;
        let s_inv = s.try_inverse().ok_or(UpdateError::SingularInnovation)?;
        Ok((ch * s_inv, s))
    }

    /// The Joseph form of the augmented covariance for any gain K of x (ε's gain is zero):
    /// M = [[I − K H, −K H_ε], [0, I]], P_a ← M P_a Mᵀ + K R Kᵀ, i.e.
    /// P ← P − K Cᵀ − C Kᵀ + K S Kᵀ, P_xε ← P_xε − K (H P_xε + H_ε P_εε), P_εε unchanged;
    /// symmetrized, refused when P is not positive definite. Without a consider block,
    /// [`joseph`](Self::joseph).
    pub fn joseph_considering<const M: usize>(
        &mut self,
        k: &SMatrix<f64, N, M>,
        h: &SMatrix<f64, M, N>,
        h_e: &SMatrix<f64, M, 2>,
        r: &SMatrix<f64, M, M>,
    ) -> Result<(), UpdateError> {
        let Some(c) = self.consider else {
            return self.joseph(k, h, r);
        };
        let h_e = &expand(h_e);
        let ch = self.p * h.transpose() + c.p_xe * h_e.transpose();
        let d = h * c.p_xe + h_e * c.p_ee;
        let s = h * ch + h_e * d.transpose() + r;
        let kc = k * ch.transpose();
        let mut p = self.p - kc - kc.transpose() + k * s * k.transpose();
        p = (p + p.transpose()) * 0.5;
        if !is_positive_definite(&p) {
            return Err(UpdateError::NotPositiveDefinite);
        }
        self.p = p;
        self.consider = Some(Consider {
            p_ee: c.p_ee,
            p_xe: c.p_xe - k * d,
        });
        Ok(())
    }

    /// The augmented covariance [[P, P_xε], [P_εx, P_εε]] (tests, evaluation); P alone
    /// bordered by zeros without a consider block.
    pub fn augmented(&self) -> SMatrix<f64, { N + NC }, { N + NC }> {
        let mut a = SMatrix::<f64, { N + NC }, { N + NC }>::zeros();
        a.fixed_view_mut::<N, N>(0, 0).copy_from(&self.p);
        if let Some(c) = &self.consider {
            a.fixed_view_mut::<N, NC>(0, N).copy_from(&c.p_xe);
            a.fixed_view_mut::<NC, N>(N, 0)
                .copy_from(&c.p_xe.transpose());
            a.fixed_view_mut::<NC, NC>(N, N).copy_from(&c.p_ee);
        }
        a
    }

    /// The Kalman gain and S for measurement rows `h` with noise covariance `r`.
    pub fn gain<const M: usize>(
        &self,
        h: &SMatrix<f64, M, N>,
        r: &SMatrix<f64, M, M>,
    ) -> Result<(SMatrix<f64, N, M>, SMatrix<f64, M, M>), UpdateError> {
        let ph = self.p * h.transpose();
        let s = h * ph + r;
        let s_inv = s.try_inverse().ok_or(UpdateError::SingularInnovation)?;
        Ok((ph * s_inv, s))
    }

    /// νᵀ S⁻¹ ν.
    pub fn nis<const M: usize>(
        nu: &SVector<f64, M>,
        s: &SMatrix<f64, M, M>,
    ) -> Result<f64, UpdateError> {
        let s_inv = s.try_inverse().ok_or(UpdateError::SingularInnovation)?;
        Ok((nu.transpose() * s_inv * nu)[0])
    }

    /// Joseph form P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ, expanded as
    /// P − K (H P) − (H P)ᵀ Kᵀ + K (H P Hᵀ + R) Kᵀ (O(N² M) for M ≤ 2 rows), symmetrized;
    /// refused (P unchanged) when the result is not positive definite.
    pub fn joseph<const M: usize>(
        &mut self,
        k: &SMatrix<f64, N, M>,
        h: &SMatrix<f64, M, N>,
        r: &SMatrix<f64, M, M>,
    ) -> Result<(), UpdateError> {
        let hp = h * self.p;
        let s = hp * h.transpose() + r;
        let khp = k * hp;
        let mut p = self.p - khp - khp.transpose() + k * s * k.transpose();
        p = (p + p.transpose()) * 0.5;
        if !is_positive_definite(&p) {
            return Err(UpdateError::NotPositiveDefinite);
        }
        self.p = p;
        Ok(())
    }

    fn symmetrize(&mut self) {
        self.p = (self.p + self.p.transpose()) * 0.5;
    }

    /// 1σ of every state.
    pub fn sigmas(&self) -> StateVector {
        StateVector::from_fn(|i, _| self.p[(i, i)].max(0.0).sqrt())
    }

    /// Whether P is symmetric positive definite (Cholesky succeeds).
    pub fn is_positive_definite(&self) -> bool {
        is_positive_definite(&self.p)
    }

    /// Largest 1σ of the spin-axis block, rad.
    pub fn spin_axis_sigma(&self) -> f64 {
        self.p[(H1, H1)].max(self.p[(H3, H3)]).max(0.0).sqrt()
    }
}

/// Everything a [`Covariance`] holds, as plain values (checkpoints): P and Φ_k column-major.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CovarianceState {
    /// P, N×N, column-major.
    pub p: Vec<f64>,
    /// The Δh block of Φ_k, 2×2, column-major.
    pub phi_a: [f64; 4],
    /// The Δh rows of Φ_k over the parameters, 2×(N−2), column-major.
    pub phi_b: Vec<f64>,
    /// Time accumulated in Φ_k, s.
    pub elapsed_s: f64,
    /// Process-noise diagonal.
    pub q: [f64; N],
    /// Time the held F has run since Φ_k took it in, s (its rows are the estimator's).
    pub held_s: f64,
    /// The consider block: P_εε (NC×NC) then P_xε (N×NC), column-major; absent without one.
    #[serde(default)]
    pub consider: Option<Vec<f64>>,
    /// The vertical's heading at the consider block's last feed, rad; `None` without one.
    #[serde(default)]
    pub consider_heading: Option<f64>,
}

impl Covariance {
    /// The full state.
    pub fn export_state(&self) -> CovarianceState {
        let mut phi_a = [0.0; 4];
        phi_a.copy_from_slice(self.phi_a.as_slice());
        CovarianceState {
            p: self.p.as_slice().to_vec(),
            phi_a,
            phi_b: self.phi_b.as_slice().to_vec(),
            elapsed_s: self.elapsed_s,
            q: self.q,
            held_s: self.held_s,
            consider: self.consider.map(|c| {
                let mut v = c.p_ee.as_slice().to_vec();
                v.extend_from_slice(c.p_xe.as_slice());
                v
            }),
            consider_heading: Some(self.consider_heading).filter(|h| h.is_finite()),
        }
    }

    /// The covariance of `state`; `None` when a size is wrong, a value is not finite, P is not
    /// symmetric, or (with `positive_definite`) P is not positive definite.
    pub fn from_state(state: &CovarianceState, positive_definite: bool) -> Option<Self> {
        if state.p.len() != N * N || state.phi_b.len() != 2 * NP {
            return None;
        }
        let p = StateMatrix::from_column_slice(&state.p);
        let finite = state.phi_a.iter().chain(&state.phi_b).chain(&state.q);
        if !finite.chain(p.iter()).all(|v| v.is_finite())
            || !state.elapsed_s.is_finite()
            || !state.held_s.is_finite()
            || (p - p.transpose()).abs().max() > 1e-12 * p.abs().max()
            || (positive_definite && !is_positive_definite(&p))
        {
            return None;
        }
        let consider = match &state.consider {
            None => None,
            Some(v) if v.len() == NC * NC + NC * N && v.iter().all(|x| x.is_finite()) => {
                Some(Consider {
                    p_ee: SMatrix::from_column_slice(&v[..NC * NC]),
                    p_xe: SMatrix::from_column_slice(&v[NC * NC..]),
                })
            }
            Some(_) => return None,
        };
        Some(Self {
            p,
            phi_a: Matrix2::from_column_slice(&state.phi_a),
            phi_b: SMatrix::from_column_slice(&state.phi_b),
            elapsed_s: state.elapsed_s,
            q: state.q,
            f: SMatrix::zeros(),
            held_s: state.held_s,
            consider,
            consider_heading: state.consider_heading.unwrap_or(f64::NAN),
        })
    }
}

fn is_positive_definite(p: &StateMatrix) -> bool {
    p.iter().all(|v| v.is_finite()) && p.cholesky().is_some()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rebase_carries_the_variance_of_every_direction_over() {
        let mut sigmas = [0.0; N];
        for (i, v) in sigmas.iter_mut().enumerate() {
            *v = 1e-3 * (1.0 + i as f64);
        }
        let noise = ProcessNoise {
            spin_axis: 0.0,
            coefficients: 0.0,
            misalignment: 0.0,
            c_enh: 0.0,
        };
        let mut c = Covariance::from_sigmas(&sigmas, &noise);
        // Correlate Δh with a parameter and with each other first.
        let mut p = *c.matrix();
        p[(0, 1)] = 0.5 * sigmas[0] * sigmas[1];
        p[(1, 0)] = p[(0, 1)];
        p[(0, 5)] = 0.3 * sigmas[0] * sigmas[5];
        p[(5, 0)] = p[(0, 5)];
        c.set_matrix(p);
        let (s, co) = 0.3_f64.sin_cos();
        let t = Matrix2::new(co, -s, s, co);
        c.rebase_spin_axis(&t);
        assert!(c.is_positive_definite());
        let q = c.matrix();
        for u in [[1.0, 0.0], [0.0, 1.0], [0.6, 0.8]] {
            let old =
                u[0] * u[0] * p[(0, 0)] + 2.0 * u[0] * u[1] * p[(0, 1)] + u[1] * u[1] * p[(1, 1)];
            let w = t * nalgebra::Vector2::new(u[0], u[1]);
            let new =
                w[0] * w[0] * q[(0, 0)] + 2.0 * w[0] * w[1] * q[(0, 1)] + w[1] * w[1] * q[(1, 1)];
            assert!((old - new).abs() < 1e-15 * old, "{old} {new}");
        }
        // The parameters and their own block are untouched; their correlation follows Δh.
        assert_eq!(q.fixed_view::<18, 18>(2, 2), p.fixed_view::<18, 18>(2, 2));
        assert!((q[(0, 5)] - co * p[(0, 5)]).abs() < 1e-18);
        assert!((q[(1, 5)] - s * p[(0, 5)]).abs() < 1e-18);
    }

    #[test]
    fn chi2_thresholds_match_tables() {
        assert!((chi2_threshold(1, 0.9999) - 15.1367).abs() < 1e-3);
        assert!((chi2_threshold(2, 0.9999) - 18.4207).abs() < 1e-3);
        assert!((chi2_threshold(1, 0.95) - 3.8415).abs() < 1e-3);
    }

    #[test]
    fn accumulated_transition_equals_the_product_of_full_matrices() {
        let mut f = SMatrix::<f64, 2, N>::zeros();
        for c in 0..N {
            f[(0, c)] = 1e-4 * (c as f64 + 1.0).sin();
            f[(1, c)] = 2e-4 * (c as f64 * 0.7).cos();
        }
        let noise = ProcessNoise {
            spin_axis: 0.0,
            coefficients: 0.0,
            misalignment: 0.0,
            c_enh: 0.0,
        };
        let mut cov = Covariance::from_sigmas(&[1.0; N], &noise);
        let mut full = StateMatrix::identity();
        let dt = 0.01;
        for _ in 0..100 {
            cov.accumulate(&f, dt);
            let mut fm = StateMatrix::zeros();
            fm.fixed_view_mut::<2, N>(0, 0).copy_from(&f);
            let phij = StateMatrix::identity() + fm * dt + fm * fm * (dt * dt * 0.5);
            full = phij * full;
        }
        assert!((cov.phi() - full).abs().max() < 1e-15);
        let g = StateRow::from_fn(|_, c| (c as f64).cos());
        let want = (g * full * full.transpose() * g.transpose())[0];
        assert!((cov.output_variance(&g) - want).abs() < 1e-12 * want);
        let p0 = *cov.matrix();
        cov.propagate();
        assert!(((g * cov.matrix() * g.transpose())[0] - want).abs() < 1e-12 * want);
        assert!((cov.matrix() - full * p0 * full.transpose()).abs().max() < 1e-12);
    }

    #[test]
    fn a_held_f_is_one_transition_over_its_interval_seen_by_outputs_and_propagation() {
        let mut f = SMatrix::<f64, 2, N>::zeros();
        for c in 0..N {
            f[(0, c)] = 1e-4 * (c as f64 + 1.0).sin();
            f[(1, c)] = 2e-4 * (c as f64 * 0.7).cos();
        }
        let noise = ProcessNoise {
            spin_axis: 1e-12,
            coefficients: 1e-9,
            misalignment: 1e-14,
            c_enh: 1e-10,
        };
        let mut sigmas = [0.0; N];
        for (i, v) in sigmas.iter_mut().enumerate() {
            *v = 1e-3 * (1.0 + i as f64);
        }
        let (mut held, mut stepped) = (
            Covariance::from_sigmas(&sigmas, &noise),
            Covariance::from_sigmas(&sigmas, &noise),
        );
        held.set_dynamics(&f);
        let dt = 0.01;
        for _ in 0..10 {
            held.hold(dt);
            stepped.accumulate(&f, dt);
        }
        // The same F over 0.1 s: E + F T + F² T²/2 against the product of ten steps, O((F T)³)
        // apart (|F T| ≈ 1e-4 here).
        let apart = (held.phi() - stepped.phi()).abs().max();
        assert!(apart < 1e-12, "{apart}");
        let g = StateRow::from_fn(|_, c| (c as f64).cos());
        let (v_held, v_stepped) = (held.output_variance(&g), stepped.output_variance(&g));
        assert!((v_held - v_stepped).abs() < 1e-12 * v_stepped);
        // Seen on the fly or taken into Φ_k first: the same numbers.
        let mut flushed = held.clone();
        flushed.flush();
        assert_eq!(flushed.held_s(), 0.0);
        assert_eq!(v_held.to_bits(), flushed.output_variance(&g).to_bits());
        // A new evaluation takes the held interval in first; a propagation too.
        let mut renewed = held.clone();
        renewed.set_dynamics(&(f * 2.0));
        assert_eq!(renewed.phi(), flushed.phi());
        assert_eq!(renewed.since_propagation_s(), held.since_propagation_s());
        held.propagate();
        flushed.propagate();
        assert_eq!(held.matrix(), flushed.matrix());
        assert!(held.is_positive_definite());
        assert_eq!(held.since_propagation_s(), 0.0);
        // Q: g Q gᵀ T between propagations, the trapezoid of Φ Q Φᵀ at one (O(F T) apart).
        assert!(((g * held.matrix() * g.transpose())[0] - v_held).abs() < 1e-8 * v_held);
    }

    #[test]
    fn expanded_joseph_equals_the_textbook_form() {
        let noise = ProcessNoise {
            spin_axis: 0.0,
            coefficients: 0.0,
            misalignment: 0.0,
            c_enh: 0.0,
        };
        let mut cov = Covariance::from_sigmas(&[0.5; N], &noise);
        let mut p = *cov.matrix();
        for i in 0..N {
            for j in 0..N {
                p[(i, j)] += 0.01 * ((i * j) as f64).cos() * if i == j { 1.0 } else { 0.1 };
            }
        }
        p = (p + p.transpose()) * 0.5;
        cov.set_matrix(p);
        let h = SMatrix::<f64, 2, N>::from_fn(|r, c| ((r + 1) as f64 * c as f64 * 0.3).sin());
        let r = SMatrix::<f64, 2, 2>::new(0.1, 0.01, 0.01, 0.2);
        let (k, _) = cov.gain(&h, &r).unwrap();
        let i_kh = StateMatrix::identity() - k * h;
        let want = i_kh * p * i_kh.transpose() + k * r * k.transpose();
        cov.joseph(&k, &h, &r).unwrap();
        assert!((cov.matrix() - want).abs().max() < 1e-12);
        assert!(cov.is_positive_definite());
    }

    type Aug = SMatrix<f64, { N + NC }, { N + NC }>;

    /// A covariance with a correlated consider block: a dense SPD P_a.
    fn considered() -> Covariance {
        let noise = ProcessNoise {
            spin_axis: 1e-12,
            coefficients: 1e-9,
            misalignment: 0.0,
            c_enh: 1e-10,
        };
        let mut cov = Covariance::from_sigmas(&[0.0; N], &noise);
        let l = Aug::from_fn(|i, j| {
            if j > i {
                0.0
            } else if i == j {
                0.5 + 0.01 * i as f64
            } else {
                0.05 * ((i * 7 + j * 3) as f64).sin()
            }
        });
        let a = l * l.transpose();
        cov.set_matrix(a.fixed_view::<N, N>(0, 0).into_owned());
        cov.set_consider(Some(Consider {
            p_ee: a.fixed_view::<NC, NC>(N, N).into_owned(),
            p_xe: a.fixed_view::<N, NC>(0, N).into_owned(),
        }));
        cov
    }

    #[test]
    fn the_schmidt_update_is_the_augmented_joseph_form_with_zero_gain_rows_for_eps() {
        let mut cov = considered();
        let pa = cov.augmented();
        let h = SMatrix::<f64, 2, N>::from_fn(|r, c| ((r + 1) as f64 * c as f64 * 0.3).sin());
        let he = SMatrix::<f64, 2, 2>::new(0.7, -0.2, 0.1, 0.9);
        let r = SMatrix::<f64, 2, 2>::new(0.1, 0.01, 0.01, 0.2);
        let mut ha = SMatrix::<f64, 2, { N + NC }>::zeros();
        ha.fixed_view_mut::<2, N>(0, 0).copy_from(&h);
        // ε = ε_c + ε_w: both enter with ∂z/∂ε.
        ha.fixed_view_mut::<2, 2>(0, N).copy_from(&he);
        ha.fixed_view_mut::<2, 2>(0, N + 2).copy_from(&he);
        // Textbook: K_a = P_a H_aᵀ S⁻¹ with ε's rows zeroed; P_a ← M P_a Mᵀ + K_a R K_aᵀ.
        let s = ha * pa * ha.transpose() + r;
        let mut ka = pa * ha.transpose() * s.try_inverse().unwrap();
        ka.fixed_rows_mut::<NC>(N).fill(0.0);
        let m = Aug::identity() - ka * ha;
        let want = m * pa * m.transpose() + ka * r * ka.transpose();
        let (k, s_got) = cov.gain_considering(&h, &he, &r).unwrap();
        assert!((s_got - s).abs().max() < 1e-12 * s.abs().max());
        assert!((k - ka.fixed_rows::<N>(0)).abs().max() < 1e-12);
        cov.joseph_considering(&k, &h, &he, &r).unwrap();
        let got = cov.augmented();
        assert!(
            (got - want).abs().max() < 1e-12,
            "{}",
            (got - want).abs().max()
        );
        assert_eq!(
            got.fixed_view::<NC, NC>(N, N),
            pa.fixed_view::<NC, NC>(N, N)
        );
        assert!(got.cholesky().is_some());
        // The estimating filter would update ε: the considered one is not.
        let full = pa * ha.transpose() * s.try_inverse().unwrap();
        assert!(full.fixed_rows::<NC>(N).abs().max() > 1e-3);
    }

    #[test]
    fn propagation_and_feeding_carry_the_cross_covariance_and_keep_p_a_positive_definite() {
        let mut f = SMatrix::<f64, 2, N>::zeros();
        for c in 0..N {
            f[(0, c)] = 1e-2 * (c as f64 + 1.0).sin();
            f[(1, c)] = 2e-2 * (c as f64 * 0.7).cos();
        }
        let mut cov = considered();
        let pa = cov.augmented();
        cov.set_dynamics(&f);
        for _ in 0..10 {
            cov.hold(0.1);
        }
        let mut phi = Aug::identity();
        phi.fixed_view_mut::<N, N>(0, 0).copy_from(&cov.phi());
        let pxe_want = (phi * pa * phi.transpose())
            .fixed_view::<N, NC>(0, N)
            .into_owned();
        cov.propagate();
        let c = *cov.consider().unwrap();
        assert!((c.p_xe - pxe_want).abs().max() < 1e-12);
        // A new tilt covariance: ε_c mapped by L_new L_old⁻¹, ε_w's correlation decayed by ρ;
        // P_a stays SPD and the tilt covariance is the one handed in.
        cov.set_consider(Some(Consider {
            p_ee: {
                let mut m = c.p_ee;
                m.fixed_view_mut::<2, 2>(0, 2).fill(0.0);
                m.fixed_view_mut::<2, 2>(2, 0).fill(0.0);
                m[(2, 3)] = 0.0;
                m[(3, 2)] = 0.0;
                m[(3, 3)] = m[(2, 2)];
                m
            },
            p_xe: c.p_xe * 0.1,
        }));
        let c = *cov.consider().unwrap();
        let pn = Matrix2::new(0.09, 0.01, 0.01, 0.04);
        let w = 0.01;
        cov.feed_consider(Some(&pn), 0.3, w, 0.5);
        let a = cov.augmented();
        let got = cov.consider().unwrap();
        assert!((got.tilt_covariance() - pn).abs().max() < 1e-15);
        assert!(a.cholesky().is_some());
        let lo = c
            .p_ee
            .fixed_view::<2, 2>(0, 0)
            .into_owned()
            .cholesky()
            .unwrap()
            .l();
        let ln = (pn - Matrix2::identity() * w).cholesky().unwrap().l();
        let am = ln * lo.try_inverse().unwrap();
        let xc = c.p_xe.fixed_columns::<2>(0) * am.transpose();
        assert!((got.p_xe.fixed_columns::<2>(0) - xc).abs().max() < 1e-15);
        let xw = c.p_xe.fixed_columns::<2>(2) * (0.5 * (w / c.p_ee[(2, 2)]).sqrt());
        assert!((got.p_xe.fixed_columns::<2>(2) - xw).abs().max() < 1e-15);
        // Zero (not positive definite): ε no longer correlated with x; None: no block.
        cov.feed_consider(Some(&Matrix2::zeros()), 0.3, w, 0.5);
        assert_eq!(cov.consider().unwrap().p_xe, SMatrix::<f64, N, NC>::zeros());
        cov.feed_consider(None, 0.3, w, 0.5);
        assert!(cov.consider().is_none());
    }

    #[test]
    fn a_turn_turns_the_body_fixed_tilt_constant_and_its_correlation_with_x() {
        // Isotropic tilt covariance: its Cholesky factor cannot see a turn, the heading must.
        let pn = Matrix2::identity() * 1e-8;
        let w = 1e-10;
        let mut cov = considered();
        cov.feed_consider(Some(&pn), 0.0, w, 1.0);
        let mut c = *cov.consider().unwrap();
        // x correlated with ε_E only, ε_w likewise.
        c.p_xe.fill(0.0);
        c.p_xe[(0, 0)] = 1e-5;
        c.p_xe[(0, 2)] = 1e-6;
        cov.set_consider(Some(c));
        // Bow from north to east (+90°): a body-fixed error along E at K = 0 (starboard
        // down) is along −N at K = 90° (starboard points south).
        cov.feed_consider(Some(&pn), std::f64::consts::FRAC_PI_2, w, 1.0);
        let got = cov.consider().unwrap().p_xe;
        assert!(got[(0, 0)].abs() < 1e-18, "{got}");
        assert!((got[(0, 1)] + 1e-5).abs() < 1e-17, "{got}");
        assert!(got[(0, 2)].abs() < 1e-18 && (got[(0, 3)] + 1e-6).abs() < 1e-17);
        // No turn: as before the turn (the scaling map only).
        cov.feed_consider(Some(&pn), std::f64::consts::FRAC_PI_2, w, 1.0);
        assert!((cov.consider().unwrap().p_xe - got).abs().max() < 1e-18);
        // A checkpoint keeps the heading the next feed turns from.
        let back = Covariance::from_state(&cov.export_state(), false).unwrap();
        assert_eq!(back.consider_heading, std::f64::consts::FRAC_PI_2);
    }

    #[test]
    fn the_heading_variance_has_the_consider_terms_of_v10() {
        let cov = considered();
        let g = StateRow::from_fn(|_, c| (c as f64 * 0.4).cos());
        let ge = [0.3, -1.2];
        let mut ga = SMatrix::<f64, 1, { N + NC }>::zeros();
        ga.fixed_view_mut::<1, N>(0, 0).copy_from(&g);
        for k in [0, 2] {
            ga[N + k] = ge[0];
            ga[N + k + 1] = ge[1];
        }
        let want = (ga * cov.augmented() * ga.transpose())[0];
        let got = cov.output_variance(&g) + cov.consider_variance(&g, &ge);
        assert!((got - want).abs() < 1e-12 * want);
    }
}
