//! The frame chain of ALGORITHMS.md §1: geographic ↔ inertial, body ↔ geographic, and the
//! mount / case / pickoff chain (1), (5).

use crate::earth::wrap_two_pi;
use crate::frames::{
    rotation_from_vector, rx, ry, rz, Body, Case, Dcm, Geographic, Inertial, Mount, Pickoff,
};
use nalgebra::Matrix3;

/// `C^i_h`: columns E, N, H in inertial axes, for geodetic latitude `lat`, longitude `lon`
/// and sidereal angle `sidereal` (inertial longitude α = λ + S).
pub fn inertial_from_geographic(lat: f64, lon: f64, sidereal: f64) -> Dcm<Inertial, Geographic> {
    inertial_from_geographic_at(lat.sin_cos(), lon, sidereal)
}

/// [`inertial_from_geographic`] with `(sin φ, cos φ)` of the latitude at hand (it changes far
/// more slowly than the sidereal angle).
pub fn inertial_from_geographic_at(
    lat_sin_cos: (f64, f64),
    lon: f64,
    sidereal: f64,
) -> Dcm<Inertial, Geographic> {
    let (sa, ca) = (lon + sidereal).sin_cos();
    let (sp, cp) = lat_sin_cos;
    Dcm::from_matrix(Matrix3::new(
        -sa,
        -sp * ca,
        cp * ca,
        ca,
        -sp * sa,
        cp * sa,
        0.0,
        cp,
        sp,
    ))
}

/// `C^h_c = Rz(−K) · Rx(θ) · Ry(γ)`: heading K (clockwise from north), pitch θ (bow up),
/// roll γ (starboard down).
pub fn geographic_from_body(heading: f64, pitch: f64, roll: f64) -> Dcm<Geographic, Body> {
    Dcm::from_matrix(rz(-heading) * rx(pitch) * ry(roll))
}

/// Heading, pitch and roll extracted from `C^h_c` (11); heading in [0, 2π).
pub fn heading_pitch_roll(c_h_c: &Dcm<Geographic, Body>) -> (f64, f64, f64) {
    let d = &c_h_c.m;
    let heading = wrap_two_pi(d[(0, 1)].atan2(d[(1, 1)]));
    let pitch = d[(2, 1)].clamp(-1.0, 1.0).asin();
    let roll = (-d[(2, 0)]).atan2(d[(2, 2)]);
    (heading, pitch, roll)
}

/// Heading alone from `C^h_c` (11), in [0, 2π).
pub fn heading_of(c_h_c: &Dcm<Geographic, Body>) -> f64 {
    wrap_two_pi(c_h_c.m[(0, 1)].atan2(c_h_c.m[(1, 1)]))
}

/// `C^c_b = Rz(−A) · Rx(φ0)`: mount azimuth A and tilt φ0 fixed at installation.
pub fn body_from_mount(mount_azimuth: f64, mount_tilt: f64) -> Dcm<Body, Mount> {
    Dcm::from_matrix(rz(-mount_azimuth) * rx(mount_tilt))
}

/// `C^b_kp0`: zkp = −yb, toward the south celestial pole at installation.
pub fn mount_from_case_zero() -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0)
}

/// `C^c_kp(t) = C^c_b · C^b_kp0 · Rz(ψ)` (1): the case turned by the modulation angle ψ.
pub fn body_from_case(mount_azimuth: f64, mount_tilt: f64, case_angle: f64) -> Dcm<Body, Case> {
    body_from_case_at(&body_from_case_zero(mount_azimuth, mount_tilt), case_angle)
}

/// `C^c_b · C^b_kp0`: the case at ψ = 0, fixed at installation.
pub fn body_from_case_zero(mount_azimuth: f64, mount_tilt: f64) -> Matrix3<f64> {
    body_from_mount(mount_azimuth, mount_tilt).m * mount_from_case_zero()
}

/// [`body_from_case`] from [`body_from_case_zero`] at hand (the same numbers).
pub fn body_from_case_at(body_from_case_zero: &Matrix3<f64>, case_angle: f64) -> Dcm<Body, Case> {
    Dcm::from_matrix(body_from_case_zero * rz(case_angle))
}

/// `C^kn_kp(δ) = R(δ)^T`: pickoff axes from case axes for misalignment vector δ.
pub fn pickoff_from_case(misalignment: &[f64; 3]) -> Dcm<Pickoff, Case> {
    let d = nalgebra::Vector3::from_row_slice(misalignment);
    Dcm::from_matrix(rotation_from_vector(&d).transpose())
}

/// `C^c_kn = C^c_kp(t) · C^kp_kn(δ)` (5).
pub fn body_from_pickoff(
    mount_azimuth: f64,
    mount_tilt: f64,
    case_angle: f64,
    misalignment: &[f64; 3],
) -> Dcm<Body, Pickoff> {
    body_from_case(mount_azimuth, mount_tilt, case_angle)
        * pickoff_from_case(misalignment).transpose()
}

/// Mount azimuth and tilt that put zkp exactly on the south celestial pole for a level vehicle
/// at heading `heading` and latitude `lat` (A = −K0, φ0 = φ).
pub fn ideal_mount(heading: f64, lat: f64) -> (f64, f64) {
    (wrap_two_pi(-heading), lat)
}
