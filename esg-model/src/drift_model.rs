//! The harmonic drift model of the solid-rotor ESG (ALGORITHMS.md §3), behind a trait so that
//! another model can replace it. Linear in the 12 coefficients: the filter's Jacobian with
//! respect to a coefficient is its basis vector.

use crate::earth::RAD_S_PER_DEG_H;
use nalgebra::{Matrix3, Vector3};

/// Number of drift-model coefficients.
pub const N_COEFFS: usize = 12;

/// Coefficient names, in the order of the state vector (18) and of every array here.
pub const COEFF_NAMES: [&str; N_COEFFS] = crate::names::part(&crate::names::PARAMETER_NAMES, 0);

/// The paper's true coefficients of its simulation, deg/h.
pub const PAPER_COEFFS_DEG_H: [f64; N_COEFFS] =
    [3.7, 0.1, -1.0, 0.2, 3.72, 0.3, 0.2, 0.2, 0.2, 0.1, 0.1, 0.1];

/// A drift model linear in its coefficients: ω^kp = (π/180/3600) Σ k_j f_j(h, n).
pub trait DriftModel {
    /// Basis vectors f_j in case axes for spin axis `h` (unit, case axes) and specific force `n`
    /// (case axes, units of g0); ω per deg/h of coefficient j is `RAD_S_PER_DEG_H · f_j`.
    fn basis(&self, h: &Vector3<f64>, n: &Vector3<f64>) -> [Vector3<f64>; N_COEFFS];

    /// `J = Σ_j k_j ∂f_j/∂h` (coefficients in deg/h; J in the same units as Σ k_j f_j).
    fn jacobian_h(&self, k: &[f64; N_COEFFS], h: &Vector3<f64>, n: &Vector3<f64>) -> Matrix3<f64>;

    /// The drift ω^kp in case axes, rad/s.
    fn drift(&self, k: &[f64; N_COEFFS], h: &Vector3<f64>, n: &Vector3<f64>) -> Vector3<f64> {
        let f = self.basis(h, n);
        let mut w = Vector3::zeros();
        for j in 0..N_COEFFS {
            w += f[j] * k[j];
        }
        w * RAD_S_PER_DEG_H
    }
}

/// The part of `w` perpendicular to the unit vector `h` (9): only it moves the spin axis.
pub fn perpendicular(w: &Vector3<f64>, h: &Vector3<f64>) -> Vector3<f64> {
    w - h * w.dot(h)
}

/// The project's harmonic model (ALGORITHMS.md §3 table).
#[derive(Clone, Copy, Debug, Default)]
pub struct HarmonicDriftModel;

impl DriftModel for HarmonicDriftModel {
    fn basis(&self, h: &Vector3<f64>, n: &Vector3<f64>) -> [Vector3<f64>; N_COEFFS] {
        let (hx, hy, hz) = (h.x, h.y, h.z);
        let (nx, ny, nz) = (n.x, n.y, n.z);
        let s = n.norm_squared();
        let (hx2, hy2, hz2) = (hx * hx, hy * hy, hz * hz);
        [
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(nx, ny, nz),
            Vector3::new(0.0, 0.0, hz),
            Vector3::new(nx * hx2, ny * hy2, nz * hz2),
            Vector3::new(hx2 * hx, hy2 * hy, hz2 * hz),
            Vector3::new(nx * hx2 * hx2, ny * hy2 * hy2, nz * hz2 * hz2),
            Vector3::new(hy, hx, 0.0) * s,
            Vector3::new(0.0, hz, hy) * s,
            Vector3::new(hz, 0.0, hx) * s,
            Vector3::new(0.0, 0.0, hx * hy) * s,
            Vector3::new(hy * hz, 0.0, 0.0) * s,
            Vector3::new(0.0, hz * hx, 0.0) * s,
        ]
    }

    fn jacobian_h(&self, k: &[f64; N_COEFFS], h: &Vector3<f64>, n: &Vector3<f64>) -> Matrix3<f64> {
        let (hx, hy, hz) = (h.x, h.y, h.z);
        let (nx, ny, nz) = (n.x, n.y, n.z);
        let s = n.norm_squared();
        let [_, _, k2, k3, k4, k5, m12, m23, m31, v12, v23, v31] = *k;
        // Diagonal: k2 (z only), k3N, k4, k5N act component-wise.
        let dx = k3 * 2.0 * nx * hx + k4 * 3.0 * hx * hx + k5 * 4.0 * nx * hx.powi(3);
        let dy = k3 * 2.0 * ny * hy + k4 * 3.0 * hy * hy + k5 * 4.0 * ny * hy.powi(3);
        let dz = k2 + k3 * 2.0 * nz * hz + k4 * 3.0 * hz * hz + k5 * 4.0 * nz * hz.powi(3);
        // μ: symmetric (gradient field); ν: one entry per component.
        Matrix3::new(
            dx,
            s * m12,
            s * m31,
            s * m12,
            dy,
            s * m23,
            s * m31,
            s * m23,
            dz,
        ) + Matrix3::new(
            0.0,
            s * v23 * hz,
            s * v23 * hy,
            s * v31 * hz,
            0.0,
            s * v31 * hx,
            s * v12 * hy,
            s * v12 * hx,
            0.0,
        )
    }
}
