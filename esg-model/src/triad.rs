//! The heading algorithm (6), (7), (10), (11): two spin axes form a triad in body axes and in
//! inertial axes, and the triad gives `C^h_c` and the heading. In correction mode the body
//! image of the virtual gyro depends on the heading itself: the fixed point of §4.

use crate::chain::heading_of;
use crate::earth::wrap_pi;
use crate::frames::{rx, ry, Body, Dcm, Frame, Geographic, Inertial, Triad, Vec3};
use nalgebra::Matrix3;

/// Heading is not available: the two axes are (nearly) parallel, or the site is too close to
/// a pole for the polar axis to carry azimuth.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum TriadError {
    /// The two spin axes are within 1e-6 rad of parallel: no triad.
    #[error("spin axes are parallel (sin β = {sin_beta:e})")]
    Degenerate {
        /// |a × b|.
        sin_beta: f64,
    },
    /// |latitude| above the 85° limit of §4.
    #[error("latitude {lat_deg:.2}° is beyond ±85°: heading unavailable")]
    PolarLatitude {
        /// The latitude, degrees.
        lat_deg: f64,
    },
    /// The fixed point did not converge.
    #[error("heading fixed point did not converge in {iterations} iterations")]
    NoConvergence {
        /// Iterations spent.
        iterations: u32,
    },
}

/// The triad `C^F_q` (6): columns q1 = (a × b)/sin β, q2 = a, q3 = q1 × q2, with a = h1, b = h2.
pub fn triad<F: Frame>(h1: &Vec3<F>, h2: &Vec3<F>) -> Result<Dcm<F, Triad>, TriadError> {
    let c = h1.v.cross(&h2.v);
    let sin_beta = c.norm();
    if sin_beta < 1e-6 {
        return Err(TriadError::Degenerate { sin_beta });
    }
    let q1 = c / sin_beta;
    let q2 = h1.v;
    let q3 = q1.cross(&q2);
    Ok(Dcm::from_matrix(Matrix3::from_columns(&[q1, q2, q3])))
}

/// `C^h_c = C^h_i · C^i_q · (C^c_q)^T` (10).
pub fn geographic_from_body_by_triad(
    geographic_from_inertial: &Dcm<Geographic, Inertial>,
    inertial_from_triad: &Dcm<Inertial, Triad>,
    body_from_triad: &Dcm<Body, Triad>,
) -> Dcm<Geographic, Body> {
    *geographic_from_inertial * *inertial_from_triad * body_from_triad.transpose()
}

/// Largest |latitude| at which the instrument reports heading (§4).
pub const MAX_LATITUDE: f64 = 85.0 * core::f64::consts::PI / 180.0;

/// Convergence tolerance of the fixed point, rad.
pub const FIXED_POINT_TOL: f64 = 1e-10;

/// The inputs of one heading solution that do not depend on the heading.
#[derive(Debug, Clone, Copy)]
pub struct TriadInputs {
    /// Measured spin axis of the real gyro in body axes, `h1^c = C^c_kn h1^kn,S`.
    pub h1_body: Vec3<Body>,
    /// `C^i_q` from the predicted ĥ1^i and the virtual gyro's h2^i.
    pub inertial_from_triad: Dcm<Inertial, Triad>,
    /// `C^h_i` from the position and the sidereal angle.
    pub geographic_from_inertial: Dcm<Geographic, Inertial>,
    /// h2 in geographic axes, `C^h_i h2^i`.
    pub h2_geographic: Vec3<Geographic>,
    /// IMU pitch, rad.
    pub pitch: f64,
    /// IMU roll, rad.
    pub roll: f64,
    /// `(Rx(θ) Ry(γ))^T`: body from the level frame, fixed for the epoch.
    body_from_level: Matrix3<f64>,
}

/// The result of the correction-mode fixed point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedPoint {
    /// Heading K = G(K), in [0, 2π).
    pub heading: f64,
    /// Evaluations of G spent.
    pub evaluations: u32,
}

impl TriadInputs {
    /// Builds the heading-independent part: `h1_inertial` is the predicted ĥ1^i, `h2_inertial`
    /// the virtual gyro's axis.
    pub fn new(
        h1_body: Vec3<Body>,
        h1_inertial: &Vec3<Inertial>,
        h2_inertial: &Vec3<Inertial>,
        inertial_from_geographic: &Dcm<Inertial, Geographic>,
        pitch: f64,
        roll: f64,
    ) -> Result<Self, TriadError> {
        let geographic_from_inertial = inertial_from_geographic.transpose();
        Ok(Self {
            h1_body,
            inertial_from_triad: triad(h1_inertial, h2_inertial)?,
            geographic_from_inertial,
            h2_geographic: geographic_from_inertial * *h2_inertial,
            pitch,
            roll,
            body_from_level: (rx(pitch) * ry(roll)).transpose(),
        })
    }

    /// `h2^c = C^c_i h2^i` (4) with `C^c_i` from `heading` and the IMU's pitch and roll.
    pub fn h2_body(&self, heading: f64) -> Vec3<Body> {
        // C^c_h = (Rx(θ) Ry(γ))^T Rz(K): one sincos per heading.
        let (s, c) = heading.sin_cos();
        let h = &self.h2_geographic.v;
        let level = nalgebra::Vector3::new(c * h.x - s * h.y, s * h.x + c * h.y, h.z);
        Vec3::from_vector(self.body_from_level * level)
    }

    /// `C^h_c` of (10) with h2^c built from `heading_for_h2`.
    pub fn attitude(&self, heading_for_h2: f64) -> Result<Dcm<Geographic, Body>, TriadError> {
        let body_from_triad = triad(&self.h1_body, &self.h2_body(heading_for_h2))?;
        Ok(geographic_from_body_by_triad(
            &self.geographic_from_inertial,
            &self.inertial_from_triad,
            &body_from_triad,
        ))
    }

    /// The heading G(K) of (10)–(11) with h2^c built from `heading_for_h2`; in calibration
    /// `heading_for_h2` is the reference heading.
    pub fn heading(&self, heading_for_h2: f64) -> Result<f64, TriadError> {
        Ok(heading_of(&self.attitude(heading_for_h2)?))
    }

    /// Correction mode: the fixed point K = G(K), started from `guess`, by Steffensen's
    /// (Aitken-accelerated) iteration; the plain map contracts only with ≈ sin²φ.
    pub fn heading_fixed_point(&self, guess: f64) -> Result<FixedPoint, TriadError> {
        let mut k = guess;
        let mut evaluations = 0;
        for _ in 0..20 {
            let g1 = self.heading(k)?;
            let d1 = wrap_pi(g1 - k);
            evaluations += 1;
            if d1.abs() < FIXED_POINT_TOL {
                return Ok(FixedPoint {
                    heading: g1,
                    evaluations,
                });
            }
            let g2 = self.heading(g1)?;
            let d2 = wrap_pi(g2 - g1);
            evaluations += 1;
            let denom = d2 - d1;
            k = if d2.abs() < FIXED_POINT_TOL || denom.abs() < 1e-300 {
                g2
            } else {
                crate::earth::wrap_two_pi(k - d1 * d1 / denom)
            };
        }
        Err(TriadError::NoConvergence {
            iterations: evaluations,
        })
    }
    /// ∂G/∂K at `heading` by central difference (≈ sin²φ): the implicit-function rule of
    /// §5.3 needs 1/(1 − G_K).
    pub fn slope(&self, heading: f64) -> Result<f64, TriadError> {
        const EPS: f64 = 1e-6;
        Ok(wrap_pi(self.heading(heading + EPS)? - self.heading(heading - EPS)?) / (2.0 * EPS))
    }
}
