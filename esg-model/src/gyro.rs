//! The two gyros of §2: the real ESG1, whose spin axis drifts (8)–(9), and the virtual ideal
//! ESG2 fixed in inertial space (3).

use crate::drift_model::{perpendicular, DriftModel, N_COEFFS};
use crate::earth::RAD_S_PER_DEG_H;
use crate::frames::{Body, Case, Dcm, Geographic, Inertial, Pickoff, Vec3};

/// h2^i = (1, 0, 0) forever (3).
pub const H2_INERTIAL: Vec3<Inertial> = Vec3::new(1.0, 0.0, 0.0);

/// Nominal h1^i: the rotor spun up toward the south celestial pole.
pub const H1_NOMINAL_INERTIAL: Vec3<Inertial> = Vec3::new(0.0, 0.0, -1.0);

/// ĥ1^i = C^i_c C^c_kn h1^kn (8): the spin axis in inertial axes from a pickoff reading and an
/// attitude.
pub fn spin_axis_inertial(
    inertial_from_body: &Dcm<Inertial, Body>,
    body_from_pickoff: &Dcm<Body, Pickoff>,
    h1_pickoff: &Vec3<Pickoff>,
) -> Vec3<Inertial> {
    (*inertial_from_body * (*body_from_pickoff * *h1_pickoff)).normalize()
}

/// The drift of §2 (9) in inertial axes: ω^i = C^i_kp ω⊥^kp + C^i_h C_ENH.
///
/// `h_case` is the spin axis in case axes, `n_case` the specific force in case axes (g0),
/// `coeffs` and `c_enh` in deg/h. Only the part perpendicular to h moves the spin axis.
#[allow(clippy::too_many_arguments)]
pub fn drift_inertial<M: DriftModel>(
    model: &M,
    coeffs: &[f64; N_COEFFS],
    c_enh_deg_h: &[f64; 3],
    h_case: &Vec3<Case>,
    n_case: &Vec3<Case>,
    inertial_from_case: &Dcm<Inertial, Case>,
    inertial_from_geographic: &Dcm<Inertial, Geographic>,
) -> Vec3<Inertial> {
    let w = model.drift(coeffs, &h_case.v, &n_case.v);
    let w_perp = Vec3::<Case>::from_vector(perpendicular(&w, &h_case.v));
    let c = Vec3::<Geographic>::from_array(*c_enh_deg_h).scale(RAD_S_PER_DEG_H);
    *inertial_from_case * w_perp + *inertial_from_geographic * c
}

/// dh1/dt = ω × h1 (8).
pub fn spin_axis_rate(h1: &Vec3<Inertial>, omega: &Vec3<Inertial>) -> Vec3<Inertial> {
    omega.cross(h1)
}

/// Propagates h1 over `dt` under a constant rate ω by the exact rotation, renormalized.
pub fn propagate_spin_axis(h1: &Vec3<Inertial>, omega: &Vec3<Inertial>, dt: f64) -> Vec3<Inertial> {
    Vec3::from_vector(crate::frames::rotate_by_vector(&(omega.v * dt), &h1.v)).normalize()
}
