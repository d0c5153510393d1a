//! The vertical filter's equations (docs/vertical.md §4): the strapdown mechanization's rates,
//! the error-state Jacobians F of (V5) and H of (V6), the Euler and heading extraction and
//! their Jacobians with respect to ψ. Pure functions, fixed-size, shared by the filter and
//! the finite-difference tests.

use esg_model::earth::{radii_of_curvature, OMEGA_EARTH};
use nalgebra::{Matrix3, SMatrix, Vector3};

/// Error-state dimension.
pub const N: usize = 18;
/// Attitude error ψ, h axes.
pub const PSI: usize = 0;
/// Velocity error δv, h axes.
pub const DV: usize = 3;
/// Gyro turn-on bias error.
pub const BG0: usize = 6;
/// Gyro Gauss–Markov bias error.
pub const BG1: usize = 9;
/// Accelerometer turn-on bias error.
pub const BA0: usize = 12;
/// Accelerometer Gauss–Markov bias error.
pub const BA1: usize = 15;

/// 18 × 18.
pub type Mat18 = SMatrix<f64, N, N>;
/// 18-vector.
pub type Vec18 = SMatrix<f64, N, 1>;
/// The velocity measurement's H, 3 × 18.
pub type Mat3x18 = SMatrix<f64, 3, N>;
/// A scalar measurement's H, 1 × 18.
pub type Row18 = SMatrix<f64, 1, N>;

/// `[v×]`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The rotation matrix of the rotation vector `phi` (Rodrigues), exact at any angle.
pub fn rot(phi: &Vector3<f64>) -> Matrix3<f64> {
    let a2 = phi.norm_squared();
    let k = skew(phi);
    let (s, c) = if a2 < 1e-12 {
        // Taylor to the order that keeps 1e-18 at the bound.
        (1.0 - a2 / 6.0, 0.5 - a2 / 24.0)
    } else {
        let a = a2.sqrt();
        (a.sin() / a, (1.0 - a.cos()) / a2)
    };
    Matrix3::identity() + k * s + k * k * c
}

/// The simulator's gravity model, shared through `esg_model`.
pub use esg_model::earth::normal_gravity;

/// Where the IMU is: latitude, height and the radii that the rates need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Place {
    /// Geodetic latitude, rad.
    pub lat: f64,
    /// Height, m.
    pub height: f64,
    /// Meridian radius + height, m.
    pub rm: f64,
    /// Prime-vertical radius + height, m.
    pub rn: f64,
    /// Normal gravity, m/s².
    pub g: f64,
}

impl Place {
    /// The place at a latitude and height.
    pub fn new(lat: f64, height: f64) -> Self {
        let (m, n) = radii_of_curvature(lat);
        Self {
            lat,
            height,
            rm: m + height,
            rn: n + height,
            g: normal_gravity(lat, height),
        }
    }

    /// ω^h_ie.
    pub fn earth_rate(&self) -> Vector3<f64> {
        let (s, c) = self.lat.sin_cos();
        Vector3::new(0.0, OMEGA_EARTH * c, OMEGA_EARTH * s)
    }

    /// ω^h_he of a velocity (V1).
    pub fn transport_rate(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.transport_matrix() * v
    }

    /// D = ∂ω^h_he/∂v^h (ω_he is linear in v).
    pub fn transport_matrix(&self) -> Matrix3<f64> {
        let t = self.lat.tan();
        Matrix3::new(
            0.0,
            -1.0 / self.rm,
            0.0,
            1.0 / self.rn,
            0.0,
            0.0,
            t / self.rn,
            0.0,
            0.0,
        )
    }

    /// g^h, gravity in h axes (down).
    pub fn gravity(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, -self.g)
    }
}

/// The continuous mechanization (docs/vertical.md §4) that the discrete strapdown step
/// integrates: `Ċ = C [ω×] − [ω_in×] C`, `v̇ = C f − (2ω_ie + ω_he) × v + g^h`, with ω and f
/// the bias-corrected sensor rate and specific force.
pub fn mechanization_rates(
    place: &Place,
    c: &Matrix3<f64>,
    v: &Vector3<f64>,
    omega: &Vector3<f64>,
    f: &Vector3<f64>,
) -> (Matrix3<f64>, Vector3<f64>) {
    let w_ie = place.earth_rate();
    let w_he = place.transport_rate(v);
    let c_dot = c * skew(omega) - skew(&(w_ie + w_he)) * c;
    let v_dot = c * f - (w_ie * 2.0 + w_he).cross(v) + place.gravity();
    (c_dot, v_dot)
}

/// F of (V5) at the estimate: attitude C^h_s, velocity v^h, specific force f^h = C f̂^s.
pub fn error_jacobian(
    place: &Place,
    c: &Matrix3<f64>,
    v: &Vector3<f64>,
    f_h: &Vector3<f64>,
    gyro_tau_s: f64,
    accel_tau_s: f64,
) -> Mat18 {
    let w_ie = place.earth_rate();
    let w_he = place.transport_rate(v);
    let d = place.transport_matrix();
    let mut f = Mat18::zeros();
    f.fixed_view_mut::<3, 3>(PSI, PSI)
        .copy_from(&(-skew(&(w_ie + w_he))));
    f.fixed_view_mut::<3, 3>(PSI, DV).copy_from(&d);
    f.fixed_view_mut::<3, 3>(PSI, BG0).copy_from(c);
    f.fixed_view_mut::<3, 3>(PSI, BG1).copy_from(c);
    f.fixed_view_mut::<3, 3>(DV, PSI).copy_from(&skew(f_h));
    f.fixed_view_mut::<3, 3>(DV, DV)
        .copy_from(&(-skew(&(w_ie * 2.0 + w_he)) + skew(v) * d));
    f.fixed_view_mut::<3, 3>(DV, BA0).copy_from(&(-c));
    f.fixed_view_mut::<3, 3>(DV, BA1).copy_from(&(-c));
    for i in 0..3 {
        f[(BG1 + i, BG1 + i)] = -1.0 / gyro_tau_s;
        f[(BA1 + i, BA1 + i)] = -1.0 / accel_tau_s;
    }
    f
}

/// The predicted measurement of (V6): the IMU's velocity minus the aiding velocity of the
/// centre carried to the IMU by the lever arm, `v_imu − (v_aid + C ((ω̃ − b̂_g) × l))`.
pub fn velocity_innovation(
    c: &Matrix3<f64>,
    v_imu: &Vector3<f64>,
    v_aid: &Vector3<f64>,
    omega: &Vector3<f64>,
    lever_arm: &Vector3<f64>,
) -> Vector3<f64> {
    v_imu - (v_aid + c * omega.cross(lever_arm))
}

/// H of (V6): `[−[(C (ω × l))×], I, −C [l×], −C [l×], 0, 0]`.
pub fn velocity_jacobian(
    c: &Matrix3<f64>,
    omega: &Vector3<f64>,
    lever_arm: &Vector3<f64>,
) -> Mat3x18 {
    let u = c * omega.cross(lever_arm);
    let cl = -(c * skew(lever_arm));
    let mut h = Mat3x18::zeros();
    h.fixed_view_mut::<3, 3>(0, PSI).copy_from(&(-skew(&u)));
    h.fixed_view_mut::<3, 3>(0, DV)
        .copy_from(&Matrix3::identity());
    h.fixed_view_mut::<3, 3>(0, BG0).copy_from(&cl);
    h.fixed_view_mut::<3, 3>(0, BG1).copy_from(&cl);
    h
}

/// Roll γ and pitch θ of C^h_c (ALGORITHMS.md §1, extraction (11)).
pub fn roll_pitch(c: &Matrix3<f64>) -> (f64, f64) {
    let pitch = c[(2, 1)].clamp(-1.0, 1.0).asin();
    let roll = (-c[(2, 0)]).atan2(c[(2, 2)]);
    (roll, pitch)
}

/// Heading K of C^h_c in [0, 2π) (extraction (11)).
pub fn heading(c: &Matrix3<f64>) -> f64 {
    esg_model::earth::wrap_two_pi(c[(0, 1)].atan2(c[(1, 1)]))
}

/// ∂C/∂ψ_i of `C_est = (I − [ψ×]) C` at ψ = 0: `−[e_i×] C`.
fn d_c(c: &Matrix3<f64>, i: usize) -> Matrix3<f64> {
    let mut e = Vector3::zeros();
    e[i] = 1.0;
    -(skew(&e) * c)
}

/// ∂(roll, pitch)/∂ψ at C (rows roll, pitch), for the σ of the outputs.
pub fn roll_pitch_jacobian(c: &Matrix3<f64>) -> SMatrix<f64, 2, 3> {
    let mut j = SMatrix::<f64, 2, 3>::zeros();
    let (a, b) = (-c[(2, 0)], c[(2, 2)]);
    let den = a * a + b * b;
    let cp = (1.0 - c[(2, 1)].powi(2)).max(1e-30).sqrt();
    for i in 0..3 {
        let dc = d_c(c, i);
        let (da, db) = (-dc[(2, 0)], dc[(2, 2)]);
        j[(0, i)] = (b * da - a * db) / den;
        j[(1, i)] = dc[(2, 1)] / cp;
    }
    j
}

/// ∂K/∂ψ at C.
pub fn heading_jacobian(c: &Matrix3<f64>) -> Row18 {
    let (a, b) = (c[(0, 1)], c[(1, 1)]);
    let den = a * a + b * b;
    let mut h = Row18::zeros();
    for i in 0..3 {
        let dc = d_c(c, i);
        h[(0, PSI + i)] = (b * dc[(0, 1)] - a * dc[(1, 1)]) / den;
    }
    h
}
