//! The heading algorithm (6), (7), (10), (11): two spin axes form a triad in body axes and in
//! inertial axes, and the triad gives `C^h_c` and the heading. In correction mode the body
//! image of the virtual gyro depends on the heading itself: the fixed point of §4.

use crate::earth::wrap_pi;
use crate::frames::{rx, ry, Body, Dcm, Frame, Geographic, Inertial, Triad, Vec3};
use nalgebra::{Matrix3, Vector3};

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
    /// G(K) with everything that does not depend on K folded in.
    map: HeadingMap,
}

/// G(K) of (10)–(11) reduced to what the heading needs: of `C^h_c` only the column
/// `C^h_c e_y = R · (q1_y, q2_y, q3_y)` enters (11), with `R` the first two rows of
/// `C^h_i C^i_q` (fixed for the epoch) and q1, q2 = h1^c, q3 the body triad (6); and
/// `h2^c(K) = cos K · p + sin K · q + r` (4) with p, q, r fixed for the epoch. One sincos, one
/// square root and one atan2 per evaluation instead of two 3 × 3 products.
#[derive(Debug, Clone, Copy)]
struct HeadingMap {
    /// `C^h_q = C^h_i C^i_q`.
    geographic_from_triad: Matrix3<f64>,
    /// Its rows 0 and 1.
    geographic_from_triad_rows: [Vector3<f64>; 2],
    /// h2^c = cos K · `h2_cos` + sin K · `h2_sin` + `h2_fixed`.
    h2_cos: Vector3<f64>,
    h2_sin: Vector3<f64>,
    h2_fixed: Vector3<f64>,
}

impl HeadingMap {
    #[inline]
    fn new(
        geographic_from_inertial: &Dcm<Geographic, Inertial>,
        inertial_from_triad: &Dcm<Inertial, Triad>,
        h2_geographic: &Vec3<Geographic>,
        body_from_level: &Matrix3<f64>,
    ) -> Self {
        let c_h_q = geographic_from_inertial.m * inertial_from_triad.m;
        let h = &h2_geographic.v;
        Self {
            geographic_from_triad: c_h_q,
            geographic_from_triad_rows: [c_h_q.row(0).transpose(), c_h_q.row(1).transpose()],
            h2_cos: body_from_level * Vector3::new(h.x, h.y, 0.0),
            h2_sin: body_from_level * Vector3::new(-h.y, h.x, 0.0),
            h2_fixed: body_from_level * Vector3::new(0.0, 0.0, h.z),
        }
    }

    /// h2^c for sin K, cos K.
    fn h2_body(&self, s: f64, c: f64) -> Vector3<f64> {
        self.h2_cos * c + self.h2_sin * s + self.h2_fixed
    }

    /// G(K) − K in [−π, π) for the measured axis `a` = h1^c at the turn K: the angle of
    /// `C^h_c e_y` turned back by K, `atan2(x cos K − y sin K, y cos K + x sin K)` with
    /// (x, y) its East and North components; near the fixed point by the series of atan.
    fn offset(&self, a: &Vector3<f64>, k: &Turn) -> Result<f64, TriadError> {
        let b = self.h2_body(k.sin, k.cos);
        let n = a.cross(&b);
        let sin_beta = n.norm();
        if sin_beta < 1e-6 {
            return Err(TriadError::Degenerate { sin_beta });
        }
        let q1 = n / sin_beta;
        let column = Vector3::new(q1.y, a.y, q1.z * a.x - q1.x * a.z);
        let [r0, r1] = &self.geographic_from_triad_rows;
        let (x, y) = (r0.dot(&column), r1.dot(&column));
        Ok(small_atan2(x * k.cos - y * k.sin, y * k.cos + x * k.sin))
    }

    /// G(K) for the measured axis `a` = h1^c.
    fn heading(&self, a: &Vector3<f64>, heading_for_h2: f64) -> Result<f64, TriadError> {
        let (s, c) = heading_for_h2.sin_cos();
        let b = self.h2_body(s, c);
        // The triad (6) of (a, b): q1 = (a × b)/sin β, q2 = a, q3 = q1 × a; their y components.
        let n = a.cross(&b);
        let sin_beta = n.norm();
        if sin_beta < 1e-6 {
            return Err(TriadError::Degenerate { sin_beta });
        }
        let q1 = n / sin_beta;
        let column = Vector3::new(q1.y, a.y, q1.z * a.x - q1.x * a.z);
        let [r0, r1] = &self.geographic_from_triad_rows;
        Ok(crate::earth::wrap_two_pi(
            r0.dot(&column).atan2(r1.dot(&column)),
        ))
    }
}

/// An angle with its sine and cosine, carried along as the angle moves by small steps (a
/// heading from one working step to the next, through the fixed point's iterates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Turn {
    angle: f64,
    sin: f64,
    cos: f64,
}

impl Turn {
    /// `angle` with its sine and cosine (one sincos).
    pub fn new(angle: f64) -> Self {
        let (sin, cos) = angle.sin_cos();
        Self { angle, sin, cos }
    }

    /// The angle, rad.
    pub fn angle(&self) -> f64 {
        self.angle
    }

    /// Its sine.
    pub fn sin(&self) -> f64 {
        self.sin
    }

    /// Its cosine.
    pub fn cos(&self) -> f64 {
        self.cos
    }

    /// The turn to `angle`: by the addition theorem with the series of sin and cos of the
    /// change when it is below 1e-3 rad (exact in f64 there: the first term left out is
    /// below 3e-29; the sum rounds within a few ulp of the sincos of `angle`), directly
    /// otherwise.
    pub fn to(&self, angle: f64) -> Self {
        let d = wrap_pi(angle - self.angle);
        if d.abs() >= 1e-3 {
            return Self::new(angle);
        }
        let d2 = d * d;
        let sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)));
        let cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0));
        Self {
            angle,
            sin: self.sin * cd + self.cos * sd,
            cos: self.cos * cd - self.sin * sd,
        }
    }
}

/// `atan2(u, v)`, by the series of atan(u/v) when |u/v| < 1e-3 and v > 0 (exact in f64
/// there: the first term left out is below 2e-28 relative).
fn small_atan2(u: f64, v: f64) -> f64 {
    if v > 0.0 && u.abs() < 1e-3 * v {
        let t = u / v;
        let t2 = t * t;
        t * (1.0 - t2 * (1.0 / 3.0 - t2 * (1.0 / 5.0 - t2 / 7.0)))
    } else {
        u.atan2(v)
    }
}

/// The triad solution (10) at one heading for h2^c.
#[derive(Debug, Clone, Copy)]
pub struct TriadSolution {
    /// `C^h_c`.
    pub attitude: Dcm<Geographic, Body>,
    /// h2^c.
    pub h2_body: Vec3<Body>,
    /// `Rz(K) h2^h`: h2 in the level frame turned by the heading.
    pub h2_level: Vector3<f64>,
}

/// The result of the correction-mode fixed point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedPoint {
    /// Heading K = G(K), in [0, 2π).
    pub heading: f64,
    /// Evaluations of G spent.
    pub evaluations: u32,
    /// `heading` with its sine and cosine, carried from the iterates.
    pub turn: Turn,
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
        let level_from_body = rx(pitch) * ry(roll);
        Self::with_level_from_body(
            h1_body,
            h1_inertial,
            h2_inertial,
            inertial_from_geographic,
            pitch,
            roll,
            &level_from_body,
        )
    }

    /// As [`TriadInputs::new`], with `Rx(θ) Ry(γ)` of the same pitch and roll already at hand.
    #[inline] // built in the caller's frame, not copied out of a `Result`
    pub fn with_level_from_body(
        h1_body: Vec3<Body>,
        h1_inertial: &Vec3<Inertial>,
        h2_inertial: &Vec3<Inertial>,
        inertial_from_geographic: &Dcm<Inertial, Geographic>,
        pitch: f64,
        roll: f64,
        level_from_body: &Matrix3<f64>,
    ) -> Result<Self, TriadError> {
        let geographic_from_inertial = inertial_from_geographic.transpose();
        let inertial_from_triad = triad(h1_inertial, h2_inertial)?;
        let h2_geographic = geographic_from_inertial * *h2_inertial;
        let body_from_level = level_from_body.transpose();
        Ok(Self {
            h1_body,
            inertial_from_triad,
            geographic_from_inertial,
            h2_geographic,
            pitch,
            roll,
            map: HeadingMap::new(
                &geographic_from_inertial,
                &inertial_from_triad,
                &h2_geographic,
                &body_from_level,
            ),
        })
    }

    /// `h2^c = C^c_i h2^i` (4) with `C^c_i` from `heading` and the IMU's pitch and roll.
    pub fn h2_body(&self, heading: f64) -> Vec3<Body> {
        // C^c_h = (Rx(θ) Ry(γ))^T Rz(K): one sincos per heading.
        let (s, c) = heading.sin_cos();
        Vec3::from_vector(self.map.h2_body(s, c))
    }

    /// `C^h_c` of (10) with h2^c built from `heading_for_h2`.
    pub fn attitude(&self, heading_for_h2: f64) -> Result<Dcm<Geographic, Body>, TriadError> {
        Ok(self.solve(heading_for_h2)?.attitude)
    }

    /// `C^h_c` of (10), h2^c and `Rz(K) h2^h`, all from `heading_for_h2` (one sincos).
    pub fn solve(&self, heading_for_h2: f64) -> Result<TriadSolution, TriadError> {
        self.solve_turn(&Turn::new(heading_for_h2))
    }

    /// [`TriadInputs::solve`] with the sine and cosine of the heading at hand.
    pub fn solve_turn(&self, heading_for_h2: &Turn) -> Result<TriadSolution, TriadError> {
        let (s, c) = (heading_for_h2.sin, heading_for_h2.cos);
        let h2_body = Vec3::from_vector(self.map.h2_body(s, c));
        let body_from_triad = triad(&self.h1_body, &h2_body)?;
        let h = &self.h2_geographic.v;
        Ok(TriadSolution {
            // C^h_i C^i_q (C^c_q)^T, the first product fixed for the epoch.
            attitude: Dcm::from_matrix(
                self.map.geographic_from_triad * body_from_triad.m.transpose(),
            ),
            h2_body,
            h2_level: Vector3::new(c * h.x - s * h.y, s * h.x + c * h.y, h.z),
        })
    }

    /// The heading G(K) of (10)–(11) with h2^c built from `heading_for_h2`; in calibration
    /// `heading_for_h2` is the reference heading.
    pub fn heading(&self, heading_for_h2: f64) -> Result<f64, TriadError> {
        self.map.heading(&self.h1_body.v, heading_for_h2)
    }

    /// Correction mode: the fixed point K = G(K), started from `guess`, by Steffensen's
    /// (Aitken-accelerated) iteration; the plain map contracts only with ≈ sin²φ.
    pub fn heading_fixed_point(&self, guess: f64) -> Result<FixedPoint, TriadError> {
        self.heading_fixed_point_from(&Turn::new(guess))
    }

    /// [`TriadInputs::heading_fixed_point`] from a guess with its sine and cosine at hand.
    pub fn heading_fixed_point_from(&self, guess: &Turn) -> Result<FixedPoint, TriadError> {
        // Each evaluation gives G(k) − k directly ([`HeadingMap::offset`]); the sine and
        // cosine of the next k follow from the last ones by the small change ([`Turn::to`]).
        let a = &self.h1_body.v;
        let mut k = *guess;
        let mut evaluations = 0;
        for _ in 0..20 {
            let d1 = self.map.offset(a, &k)?;
            let g1 = crate::earth::wrap_two_pi(k.angle + d1);
            evaluations += 1;
            if d1.abs() < FIXED_POINT_TOL {
                return Ok(FixedPoint {
                    heading: g1,
                    evaluations,
                    turn: k.to(g1),
                });
            }
            let at_g1 = k.to(g1);
            let d2 = self.map.offset(a, &at_g1)?;
            let g2 = crate::earth::wrap_two_pi(g1 + d2);
            evaluations += 1;
            let denom = d2 - d1;
            let next = if d2.abs() < FIXED_POINT_TOL || denom.abs() < 1e-300 {
                g2
            } else {
                crate::earth::wrap_two_pi(k.angle - d1 * d1 / denom)
            };
            k = at_g1.to(next);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chain::{heading_of, inertial_from_geographic};

    /// The folded G(K) is (11) of the full `C^h_c` of (10), to rounding.
    #[test]
    fn folded_heading_is_the_heading_of_the_full_attitude() {
        let c_i_h = inertial_from_geographic(1.046, 0.53, 2.3);
        let h1_i = Vec3::<Inertial>::new(0.01, -0.02, -1.0).normalize();
        let h1_c = Vec3::<Body>::new(0.3, -0.8, 0.5).normalize();
        let h2_i = Vec3::<Inertial>::new(1.0, 0.0, 0.0);
        let t = TriadInputs::new(h1_c, &h1_i, &h2_i, &c_i_h, 0.03, -0.08).unwrap();
        for k in [0.0, 0.4, 1.7, 3.1, 4.6, 6.2] {
            let full = heading_of(&t.attitude(k).unwrap());
            let folded = t.heading(k).unwrap();
            assert!(
                wrap_pi(full - folded).abs() < 1e-14,
                "{k}: {full} vs {folded}"
            );
        }
    }
}
