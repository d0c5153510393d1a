//! The linearizations of the heading and the drift: the triad's sensitivities (10)–(11), ∂K/∂x,
//! the drift Jacobian and the two non-zero rows of F (18).

use super::*;

/// `dK/dε` for a small rotation ε (geographic axes) of `C^h_c`: (11) differentiated.
fn heading_by_rotation(c_h_c: &Dcm<Geographic, Body>) -> Vector3<f64> {
    let b = c_h_c.m.column(1);
    let rho2 = b.x * b.x + b.y * b.y;
    Vector3::new(b.z * b.x / rho2, b.z * b.y / rho2, -1.0)
}

/// Sensitivities of the triad heading G(K', x) of (10)–(11) at one epoch.
#[derive(Debug, Clone, Copy)]
pub struct HeadingSensitivity {
    /// ∂G/∂x (only Δh and Δδ columns are non-zero).
    pub by_state: StateRow,
    /// ∂G/∂K' (the heading that builds h2^c); ≈ sin²φ.
    pub by_h2_heading: f64,
    /// ∂G/∂φ for a small rotation φ of the pickoff reading (pickoff noise), per axis.
    pub by_pickoff: [f64; 3],
    /// ∂G/∂γ (roll) and ∂G/∂θ (pitch).
    pub by_roll_pitch: [f64; 2],
}

/// ∂G/∂(x, K', noise) at heading `k_h2` for h2^c: analytic, through the triad rotations.
pub fn heading_sensitivity(
    est: &Estimate,
    epoch: &Epoch,
    int: &Dcm<QuasiInertial, Inertial>,
    k_h2: f64,
) -> Result<HeadingSensitivity, TriadError> {
    heading_sensitivity_in(
        &EpochFrames::new(epoch, est)?,
        &est.h1,
        epoch,
        int,
        &Turn::new(k_h2),
    )
}

/// The rotation θ of a triad (6) for changes `da`, `db` of its two vectors a, b,
/// `θ = q1 (q3·da) + a (q1·db − cos β q1·da)/sin β − q3 (q1·da)`, seen through `u`: the two
/// linear forms of `u · θ = wa · da + wb · db`.
fn triad_rotation_forms(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    u: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let c = a.cross(b);
    let sin_b = c.norm();
    let cos_b = a.dot(b);
    let q1 = c / sin_b;
    let q3 = q1.cross(a);
    // u·θ = (u·q1)(q3·da) + (u·a)(q1·db − cos β q1·da)/sin β − (u·q3)(q1·da).
    let (uq1, ua, uq3) = (u.dot(&q1), u.dot(a), u.dot(&q3));
    let wa = q3 * uq1 - q1 * (ua * cos_b / sin_b + uq3);
    let wb = q1 * (ua / sin_b);
    (wa, wb)
}

/// The `b` form of [`triad_rotation_forms`] alone, the same numbers.
fn triad_rotation_form_b(a: &Vector3<f64>, b: &Vector3<f64>, u: &Vector3<f64>) -> Vector3<f64> {
    let c = a.cross(b);
    let sin_b = c.norm();
    let q1 = c / sin_b;
    q1 * (u.dot(a) / sin_b)
}

/// ∂G/∂K' alone at heading `k_h2` (the triad's conditioning is 1 − G_K): the same numbers as
/// [`heading_sensitivity_in`]'s `by_h2_heading`, for the steps whose σ nobody asks for.
pub fn heading_slope_in(frames: &EpochFrames, k_h2: &Turn) -> Result<f64, TriadError> {
    let t = &frames.triad;
    let solution = t.solve_turn(k_h2)?;
    let c_h_c = solution.attitude;
    let g = heading_by_rotation(&c_h_c);
    let wb_c = triad_rotation_form_b(
        &t.h1_body.v,
        &solution.h2_body.v,
        &-(c_h_c.m.transpose() * g),
    );
    let rzk_h2 = solution.h2_level;
    let (ryi, rxi) = (&frames.ry_minus_roll, &frames.rx_minus_pitch);
    Ok(wb_c.dot(&(ryi * (rxi * Vector3::new(-rzk_h2.y, rzk_h2.x, 0.0)))))
}

/// [`heading_sensitivity`] with the frames of the step; `h1` is ĥ1^i.
pub fn heading_sensitivity_in(
    frames: &EpochFrames,
    h1: &Vec3<Inertial>,
    epoch: &Epoch,
    int: &Dcm<QuasiInertial, Inertial>,
    k_h2: &Turn,
) -> Result<HeadingSensitivity, TriadError> {
    let t = &frames.triad;
    let solution = t.solve_turn(k_h2)?;
    let c_h_c = solution.attitude;
    let g = heading_by_rotation(&c_h_c);
    let c_h_i = t.geographic_from_inertial;
    let a_c = t.h1_body.v;
    let b_c = solution.h2_body.v;
    // ε = C^h_i θ_i − C^h_c θ_c, seen through g: linear forms on the changes of the triad
    // vectors in inertial axes (a only: h2^i is fixed) and in body axes (a and b).
    let (wa_i, _) = triad_rotation_forms(&h1.v, &H2_INERTIAL.v, &(c_h_i.m.transpose() * g));
    let (wa_c, wb_c) = triad_rotation_forms(&a_c, &b_c, &-(c_h_c.m.transpose() * g));

    let mut by_state = StateRow::zeros();
    let (v1, v3) = spin_axis_directions(h1, int);
    by_state[H1] = wa_i.dot(&v1);
    by_state[H3] = wa_i.dot(&v3);
    // ∂h1^c/∂δ̂ = C^c_kp ∂h^kp/∂δ̂: the form through C^c_kp first.
    let wa_case = epoch.body_from_case.m.transpose() * wa_c;
    let by_delta = frames.spin_axis_case_by_misalignment.transpose() * wa_case;
    for j in 0..3 {
        by_state[DELTA + j] = by_delta[j];
    }
    // h2^c = Ry(−γ) Rx(−θ) Rz(K') h2^h.
    let rzk_h2 = solution.h2_level;
    let (ryi, rxi) = (&frames.ry_minus_roll, &frames.rx_minus_pitch);
    let by_h2_heading = wb_c.dot(&(ryi * (rxi * Vector3::new(-rzk_h2.y, rzk_h2.x, 0.0))));
    let by_roll = wb_c.dot(&-Vector3::y().cross(&b_c));
    let by_pitch = wb_c.dot(&-(ryi * Vector3::x().cross(&(rxi * rzk_h2))));
    // Pickoff noise: h^kn → R(φ) h^kn, so h1^c changes by −C^c_kn [h^kn×] φ; the form
    // r · (−[h^kn×] φ) = φ · (h^kn × r).
    let r = frames.case_from_pickoff.transpose() * wa_case;
    let by_pickoff = epoch.h1_pickoff.v.cross(&r);
    Ok(HeadingSensitivity {
        by_state,
        by_h2_heading,
        by_pickoff: [by_pickoff.x, by_pickoff.y, by_pickoff.z],
        by_roll_pitch: [by_roll, by_pitch],
    })
}

/// ∂K/∂x of the output heading: in correction by the implicit-function rule on the fixed
/// point K = G(K, x), `G_x / (1 − G_K)`; in calibration (reference fixed) `G_x`.
pub fn heading_gradient(s: &HeadingSensitivity, own: bool) -> StateRow {
    if own {
        s.by_state / (1.0 - s.by_h2_heading)
    } else {
        s.by_state
    }
}

/// ∂ω^i/∂x (3 × 20) of the mapped drift; `dk_dx` is ∂(mapping heading)/∂x (zero in
/// calibration, where the reference heading maps the drift).
pub fn drift_jacobian<M: DriftModel>(
    model: &M,
    est: &Estimate,
    epoch: &Epoch,
    k: f64,
    dk_dx: Option<&StateRow>,
) -> SMatrix<f64, 3, N> {
    let c_i_h = epoch.inertial_from_geographic();
    let c_i_kp =
        (c_i_h * geographic_from_body(k, epoch.pitch, epoch.roll)).m * epoch.body_from_case.m;
    let h = epoch.spin_axis_case(&est.misalignment);
    let dh_dd = spin_axis_case_by_misalignment(&h, &est.misalignment);
    drift_jacobian_of(model, est, epoch, &c_i_h.m, &c_i_kp, &h.v, &dh_dd, dk_dx).1
}

/// The mapped drift ω^i (9) and ∂ω^i/∂x at mapping heading `k`, sharing the frames of the step
/// ([`mapped_drift`], [`drift_jacobian`]).
pub fn drift_and_jacobian_in<M: DriftModel>(
    model: &M,
    frames: &EpochFrames,
    est: &Estimate,
    epoch: &Epoch,
    k: &Turn,
    dk_dx: Option<&StateRow>,
) -> (Vec3<Inertial>, SMatrix<f64, 3, N>) {
    let c_i_h = frames.inertial_from_geographic.m;
    let c_i_kp = c_i_h * frames.geographic_from_body(k) * epoch.body_from_case.m;
    drift_jacobian_of(
        model,
        est,
        epoch,
        &c_i_h,
        &c_i_kp,
        &frames.spin_axis_case.v,
        &frames.spin_axis_case_by_misalignment,
        dk_dx,
    )
}

/// The mapped drift ω^i (9) alone at mapping heading `k`, with the frames of the step: the
/// same numbers as [`drift_and_jacobian_in`]'s ω^i.
pub fn mapped_drift_in<M: DriftModel>(
    model: &M,
    frames: &EpochFrames,
    est: &Estimate,
    epoch: &Epoch,
    k: &Turn,
) -> Vec3<Inertial> {
    let c_i_h = frames.inertial_from_geographic.m;
    let c_i_kp = c_i_h * frames.geographic_from_body(k) * epoch.body_from_case.m;
    let h = &frames.spin_axis_case.v;
    let basis = model.basis(h, &epoch.n_case.v);
    drift_of_basis(&basis, est, &c_i_h, &c_i_kp, h).2
}

/// ω^kp = Σ k_j f_j (case axes, rad/s), its perpendicular part in inertial axes, and ω^i (9).
#[inline]
fn drift_of_basis(
    basis: &[Vector3<f64>; N_COEFFS],
    est: &Estimate,
    c_i_h: &Matrix3<f64>,
    c_i_kp: &Matrix3<f64>,
    h: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>, Vec3<Inertial>) {
    let mut w = Vector3::zeros();
    for (f, k) in basis.iter().zip(&est.coefficients) {
        w += f * *k;
    }
    let w = w * RAD_S_PER_DEG_H;
    let w_case_i = c_i_kp * perpendicular(&w, h);
    let omega = Vec3::from_vector(
        w_case_i + c_i_h * (Vector3::from_row_slice(&est.c_enh) * RAD_S_PER_DEG_H),
    );
    (w, w_case_i, omega)
}

/// ω^i and ∂ω^i/∂x from `C^i_h`, `C^i_kp`, h^kp and ∂h^kp/∂δ̂. The model is linear in its
/// coefficients (the contract of [`DriftModel`]): ω^kp is the basis summed with them.
#[allow(clippy::too_many_arguments)]
fn drift_jacobian_of<M: DriftModel>(
    model: &M,
    est: &Estimate,
    epoch: &Epoch,
    c_i_h: &Matrix3<f64>,
    c_i_kp: &Matrix3<f64>,
    h: &Vector3<f64>,
    dh_dd: &Matrix3<f64>,
    dk_dx: Option<&StateRow>,
) -> (Vec3<Inertial>, SMatrix<f64, 3, N>) {
    let n = epoch.n_case.v;
    let basis = model.basis(h, &n);
    let (w, w_case_i, omega) = drift_of_basis(&basis, est, c_i_h, c_i_kp, h);
    let p = Matrix3::identity() - h * h.transpose();
    let c_i_kp_p = c_i_kp * p * RAD_S_PER_DEG_H;
    let mut jac = SMatrix::<f64, 3, N>::zeros();
    for (j, f) in basis.iter().enumerate() {
        jac.set_column(K0 + j, &(c_i_kp_p * f));
    }
    let jh = model.jacobian_h(&est.coefficients, h, &n) * RAD_S_PER_DEG_H;
    // ∂ω⊥/∂h = P⊥ J − (ωᵀh) I − h ωᵀ, through ∂h/∂δ̂ (§5.2 M_δ).
    let m_delta = (p * jh - Matrix3::identity() * w.dot(h) - h * w.transpose()) * dh_dd;
    let d = c_i_kp * m_delta;
    for j in 0..3 {
        jac.set_column(DELTA + j, &d.column(j).into_owned());
        jac.set_column(C_ENH + j, &(c_i_h.column(j) * RAD_S_PER_DEG_H));
    }
    if let Some(dk) = dk_dx {
        // Rotation of the case-mapped drift about the vertical: dω/dK = −H^i × ω_case^i.
        let up = c_i_h.column(2).into_owned();
        let dw_dk = -up.cross(&w_case_i);
        jac += dw_dk * dk;
    }
    (omega, jac)
}

/// The two non-zero rows of F (18): Δh' = Δω × ĥ + ω × Δh, in int axes 1 and 3.
pub fn dynamics_rows(
    drift_jac: &SMatrix<f64, 3, N>,
    omega: &Vec3<Inertial>,
    h1: &Vec3<Inertial>,
    int: &Dcm<QuasiInertial, Inertial>,
) -> SMatrix<f64, 2, N> {
    let h = int.m * h1.v;
    let w = int.m * omega.v;
    let (v1, v3) = spin_axis_directions(h1, int);
    let dh = [int.m * v1, int.m * v3];
    // (Δω × h) and (ω × Δh), components 1 and 3 of int: rows 0 and 2 of −[h×] C^int_i
    // applied to ∂ω^i/∂x.
    let sk_int = -skew(&h) * int.m;
    let rows = SMatrix::<f64, 2, 3>::from_rows(&[sk_int.row(0), sk_int.row(2)]);
    let mut f = rows * drift_jac;
    for (c, idx) in [H1, H3].into_iter().enumerate() {
        let x = w.cross(&dh[c]);
        f[(0, idx)] += x[0];
        f[(1, idx)] += x[2];
    }
    f
}
