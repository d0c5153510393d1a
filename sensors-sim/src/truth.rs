//! The truth model: Earth rotation, vehicle motion, the instrument chain and the spin axis of
//! the real gyro ESG1 driven by the TRUE drift (ALGORITHMS.md §1–§3).
//!
//! ```
//! use sensors_sim::scenario::Scenario;
//! use sensors_sim::truth::TruthModel;
//!
//! let text = r#"
//! [time]
//! epoch_utc = "2026-03-20T00:00:00Z"
//! duration_h = 1
//! [site]
//! lat_deg = 59.93
//! lon_deg = 30.3
//! [esg]
//! k0 = 3.7
//! k1N = 0.1
//! k2 = -1
//! k3N = 0.2
//! k4 = 3.72
//! k5N = 0.3
//! mu12 = 0.2
//! mu23 = 0.2
//! mu31 = 0.2
//! nu12 = 0.1
//! nu23 = 0.1
//! nu31 = 0.1
//! "#;
//! let scenario = Scenario::from_toml_str(text).unwrap();
//! let mut truth = TruthModel::new(&scenario);
//! assert_eq!(truth.epoch().t_s, 0.0);
//! // At installation the case axis is on the south celestial pole, and so is the spin axis.
//! assert!((truth.epoch().h1_case().z() - 1.0).abs() < 1e-12);
//! let next = truth.step();
//! assert_eq!(next.t_ns, scenario.epoch_ns() + scenario.working_period_ns());
//! assert!((next.h1_inertial.norm() - 1.0).abs() < 1e-15);
//! ```
//!
//! The spin axis obeys dh1^i/dt = ω^i × h1^i (8) with
//! `ω^i = C^i_kp ω⊥^kp(h^kp, n^kp; k) + C^i_h C_ENH` (9), integrated over each working period
//! by Heun's rule on the rotation rate: `h(t+dt) = R(½(ω(t) + ω(t+dt; h_pred)) dt) h(t)`,
//! where `h_pred = R(ω(t) dt) h(t)`, renormalised. The rotation is exact (Rodrigues), so |h1|
//! stays 1 and a zero drift leaves h1 bit-for-bit where it is.

use core::f64::consts::TAU;

use esg_model::chain::{
    body_from_mount, geographic_from_body, ideal_mount, inertial_from_geographic_at,
    mount_from_case_zero, pickoff_from_case,
};
use esg_model::earth::{sidereal_angle, wrap_two_pi, G0};
use esg_model::frames::rz;
use esg_model::gyro::{drift_inertial, H1_NOMINAL_INERTIAL};
use esg_model::{
    Body, Case, Dcm, Geographic, HarmonicDriftModel, Inertial, Pickoff, Vec3, N_COEFFS,
};
use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::motion::{
    advance_position, normal_gravity, specific_force_body_with_gravity, Attitude, MotionProfile,
    Position,
};
use crate::scenario::Scenario;
use crate::streams::{noise_stream, Stream};

/// Everything true at one working instant: what the sensors measure and what evaluation
/// compares against. `Copy`, fixed size: one per working step, no allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthEpoch {
    /// Working-step index, 0 at the scenario epoch.
    pub step: u64,
    /// Time of validity, UTC ns since the Unix epoch.
    pub t_ns: u64,
    /// Seconds since the scenario epoch.
    pub t_s: f64,
    /// True heading K, rad in [0, 2π).
    pub heading: f64,
    /// True pitch θ, rad (bow up).
    pub pitch: f64,
    /// True roll γ, rad (starboard down).
    pub roll: f64,
    /// Course over ground, rad in [0, 2π).
    pub course: f64,
    /// dCourse/dt, rad/s.
    pub course_rate: f64,
    /// Geodetic latitude φ, rad.
    pub lat: f64,
    /// Longitude λ, rad in [−π, π).
    pub lon: f64,
    /// Height above the ellipsoid, m.
    pub height: f64,
    /// Velocity over ground (E, N, H), m/s.
    pub velocity: Vec3<Geographic>,
    /// Greenwich mean sidereal angle S, rad in [0, 2π).
    pub sidereal: f64,
    /// Case modulation angle ψ, rad in [0, 2π).
    pub case_angle: f64,
    /// Mount azimuth A, rad (fixed at installation).
    pub mount_azimuth: f64,
    /// Mount tilt φ0, rad (fixed at installation).
    pub mount_tilt: f64,
    /// True spin axis of ESG1 in inertial axes, unit.
    pub h1_inertial: Vec3<Inertial>,
    /// The true drift rate ω^i (9) at this instant, rad/s.
    pub drift_inertial: Vec3<Inertial>,
    /// `C^i_h` from (φ, λ, S).
    pub inertial_from_geographic: Dcm<Inertial, Geographic>,
    /// `C^h_c` from (K, θ, γ).
    pub geographic_from_body: Dcm<Geographic, Body>,
    /// `C^c_kp(t) = C^c_b C^b_kp0 Rz(ψ)` (1).
    pub body_from_case: Dcm<Body, Case>,
    /// `C^i_kp = C^i_h C^h_c C^c_kp`.
    pub inertial_from_case: Dcm<Inertial, Case>,
    /// `C^kn_kp(δ)` of the true misalignment (constant).
    pub pickoff_from_case: Dcm<Pickoff, Case>,
    /// Specific force in body axes, m/s².
    pub specific_force_body: Vec3<Body>,
    /// True drift coefficients, deg/h, in the order of `esg_model::COEFF_NAMES`.
    pub coefficients_deg_h: [f64; N_COEFFS],
    /// True pickoff misalignment δ, rad.
    pub misalignment_rad: [f64; 3],
    /// True geographic drifts `[C_E, C_N, C_H]`, deg/h.
    pub c_enh_deg_h: [f64; 3],
}

impl TruthEpoch {
    /// The true spin axis in case axes, `h^kp = C^kp_i h1^i`.
    pub fn h1_case(&self) -> Vec3<Case> {
        self.inertial_from_case.transpose() * self.h1_inertial
    }

    /// The noise-free pickoff reading (2), `h1^kn = C^kn_kp(δ) C^kp_i h1^i`.
    pub fn h1_pickoff(&self) -> Vec3<Pickoff> {
        self.pickoff_from_case * self.h1_case()
    }

    /// The specific force in case axes in units of g0, `n^kp = C^kp_c f^c / g0` (§3).
    pub fn specific_force_case_g(&self) -> Vec3<Case> {
        (self.body_from_case.transpose() * self.specific_force_body).scale(1.0 / G0)
    }

    /// The position.
    pub fn position(&self) -> Position {
        Position {
            lat: self.lat,
            lon: self.lon,
            height: self.height,
        }
    }
}

/// Advances the truth by one working period per [`TruthModel::step`].
#[derive(Debug, Clone)]
pub struct TruthModel {
    motion: MotionProfile,
    model: HarmonicDriftModel,
    epoch_ns: u64,
    period_ns: u64,
    dt: f64,
    /// 1 / T_mod, Hz.
    modulation_freq: f64,
    /// `C^c_b C^b_kp0`, constant after installation.
    body_from_case_zero: Matrix3<f64>,
    /// Coefficient random-walk increment σ per working step, deg/h (0: constant).
    walk_sigma: f64,
    walk_rng: ChaCha8Rng,
    /// Normal gravity at the last (latitude, height), by their bits.
    gravity: ((u64, u64), f64),
    /// (sin φ, cos φ) of the last latitude, by its bits.
    lat_sin_cos: (u64, (f64, f64)),
    /// The velocity over ground at the last course, by its bits.
    course_velocity: (u64, Vec3<Geographic>),
    current: TruthEpoch,
}

impl TruthModel {
    /// The truth at the scenario epoch (step 0): vehicle at the site, mount installed by
    /// `ideal_mount(K(0), φ(0))`, h1^i on the nominal south pole (0, 0, −1).
    pub fn new(scenario: &Scenario) -> Self {
        let motion = MotionProfile::new(scenario);
        let period_ns = scenario.working_period_ns();
        let dt = period_ns as f64 * 1e-9;
        let position = Position {
            lat: scenario.site.lat_deg.to_radians(),
            lon: scenario.site.lon_deg.to_radians(),
            height: scenario.site.height_m,
        };
        let attitude = motion.attitude(0.0);
        let (mount_azimuth, mount_tilt) = ideal_mount(attitude.heading, position.lat);
        let misalignment_rad = scenario.misalignment_rad();
        let walk = scenario.esg.drift_random_walk_deg_h_per_sqrt_h;
        let velocity = motion.velocity_geographic(attitude.course);
        let mut model = Self {
            motion,
            model: HarmonicDriftModel,
            epoch_ns: scenario.epoch_ns(),
            period_ns,
            dt,
            modulation_freq: 1.0 / scenario.esg.modulation_period_s,
            body_from_case_zero: body_from_mount(mount_azimuth, mount_tilt).m
                * mount_from_case_zero(),
            walk_sigma: walk * (dt / 3600.0).sqrt(),
            walk_rng: noise_stream(scenario.seed, Stream::DriftRandomWalk),
            gravity: (
                (position.lat.to_bits(), position.height.to_bits()),
                normal_gravity(position.lat, position.height),
            ),
            lat_sin_cos: (position.lat.to_bits(), position.lat.sin_cos()),
            course_velocity: (attitude.course.to_bits(), velocity),
            current: TruthEpoch {
                step: 0,
                t_ns: 0,
                t_s: 0.0,
                heading: 0.0,
                pitch: 0.0,
                roll: 0.0,
                course: 0.0,
                course_rate: 0.0,
                lat: 0.0,
                lon: 0.0,
                height: 0.0,
                velocity: Vec3::zeros(),
                sidereal: 0.0,
                case_angle: 0.0,
                mount_azimuth,
                mount_tilt,
                h1_inertial: H1_NOMINAL_INERTIAL,
                drift_inertial: Vec3::zeros(),
                inertial_from_geographic: Dcm::identity(),
                geographic_from_body: Dcm::identity(),
                body_from_case: Dcm::identity(),
                inertial_from_case: Dcm::identity(),
                pickoff_from_case: pickoff_from_case(&misalignment_rad),
                specific_force_body: Vec3::zeros(),
                coefficients_deg_h: scenario.coefficients_deg_h(),
                misalignment_rad,
                c_enh_deg_h: scenario.c_enh_deg_h(),
            },
        };
        model.set_kinematics(0, &position, &attitude, &velocity);
        let first = &model.current;
        let drift = model.drift(
            first,
            &first.h1_inertial,
            &first.coefficients_deg_h,
            &first.specific_force_case_g(),
        );
        model.current.drift_inertial = drift;
        model
    }

    /// The current truth.
    pub fn epoch(&self) -> &TruthEpoch {
        &self.current
    }

    /// The motion profile.
    pub fn motion(&self) -> &MotionProfile {
        &self.motion
    }

    /// Working period, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Advances by one working period and returns the new truth.
    pub fn step(&mut self) -> &TruthEpoch {
        let current = &self.current;
        let step = current.step + 1;
        let t_s = self.time_s(step);
        let attitude = self.motion.attitude(t_s);
        let velocity = self.velocity_at(attitude.course);
        let current = &self.current;
        let position = advance_position(&current.position(), &current.velocity, &velocity, self.dt);
        let h0 = current.h1_inertial;
        let w0 = current.drift_inertial;
        let coefficients = current.coefficients_deg_h;

        // The new epoch is built in place (no copy of it): the previous one is not needed.
        self.set_kinematics(step, &position, &attitude, &velocity);
        let n_case = self.current.specific_force_case_g();

        // Heun on the rotation rate, coefficients held over the step.
        let predicted = rotate(&h0, &w0.v, self.dt);
        let w1 = self.drift(&self.current, &predicted, &coefficients, &n_case);
        self.current.h1_inertial = rotate(&h0, &(w0.v + w1.v), 0.5 * self.dt);

        if self.walk_sigma > 0.0 {
            for k in self.current.coefficients_deg_h.iter_mut() {
                let n: f64 = self.walk_rng.sample(StandardNormal);
                *k += self.walk_sigma * n;
            }
        }
        let next = &self.current;
        let drift = self.drift(next, &next.h1_inertial, &next.coefficients_deg_h, &n_case);
        self.current.drift_inertial = drift;
        &self.current
    }

    /// The velocity over ground at `course` (the last one kept: constant on a straight leg).
    fn velocity_at(&mut self, course: f64) -> Vec3<Geographic> {
        if self.course_velocity.0 != course.to_bits() {
            self.course_velocity = (course.to_bits(), self.motion.velocity_geographic(course));
        }
        self.course_velocity.1
    }

    /// Seconds since the epoch of working step `step`.
    fn time_s(&self, step: u64) -> f64 {
        (step * self.period_ns) as f64 * 1e-9
    }

    /// Fills time, attitude, position, the frame chain and the specific force of the current
    /// epoch.
    fn set_kinematics(
        &mut self,
        step: u64,
        position: &Position,
        attitude: &Attitude,
        velocity: &Vec3<Geographic>,
    ) {
        let offset_ns = step * self.period_ns;
        let t_s = offset_ns as f64 * 1e-9;
        let t_ns = self.epoch_ns + offset_ns;
        let sidereal = sidereal_angle(t_ns);
        let case_angle = wrap_two_pi(TAU * (t_s * self.modulation_freq).fract());

        // sin/cos of the latitude change only with the position (not at all when moored).
        if self.lat_sin_cos.0 != position.lat.to_bits() {
            self.lat_sin_cos = (position.lat.to_bits(), position.lat.sin_cos());
        }
        let inertial_from_geographic =
            inertial_from_geographic_at(self.lat_sin_cos.1, position.lon, sidereal);
        let geographic_from_body =
            geographic_from_body(attitude.heading, attitude.pitch, attitude.roll);
        let body_from_case: Dcm<Body, Case> =
            Dcm::from_matrix(self.body_from_case_zero * rz(case_angle));
        let velocity = *velocity;

        let epoch = &mut self.current;
        epoch.step = step;
        epoch.t_ns = t_ns;
        epoch.t_s = t_s;
        epoch.heading = attitude.heading;
        epoch.pitch = attitude.pitch;
        epoch.roll = attitude.roll;
        epoch.course = attitude.course;
        epoch.course_rate = attitude.course_rate;
        epoch.lat = position.lat;
        epoch.lon = position.lon;
        epoch.height = position.height;
        epoch.velocity = velocity;
        epoch.sidereal = sidereal;
        epoch.case_angle = case_angle;
        epoch.inertial_from_geographic = inertial_from_geographic;
        epoch.geographic_from_body = geographic_from_body;
        epoch.body_from_case = body_from_case;
        epoch.inertial_from_case = inertial_from_geographic * geographic_from_body * body_from_case;
        // Normal gravity changes only with the position (not at all when moored).
        let key = (position.lat.to_bits(), position.height.to_bits());
        if self.gravity.0 != key {
            self.gravity = (key, normal_gravity(position.lat, position.height));
        }
        epoch.specific_force_body = specific_force_body_with_gravity(
            &geographic_from_body.transpose(),
            self.gravity.1,
            position,
            attitude,
            &velocity,
        );
    }

    /// The true drift ω^i (9) at the chain of `epoch` for spin axis `h1` and coefficients
    /// `coefficients` (deg/h).
    /// `n_case` is `epoch.specific_force_case_g()`.
    fn drift(
        &self,
        epoch: &TruthEpoch,
        h1: &Vec3<Inertial>,
        coefficients: &[f64; N_COEFFS],
        n_case: &Vec3<Case>,
    ) -> Vec3<Inertial> {
        let h_case = epoch.inertial_from_case.transpose() * *h1;
        drift_inertial(
            &self.model,
            coefficients,
            &epoch.c_enh_deg_h,
            &h_case,
            n_case,
            &epoch.inertial_from_case,
            &epoch.inertial_from_geographic,
        )
    }
}

/// `R(phi) v / |R(phi) v|`: Rodrigues on the vector, with the series of sin a / a and
/// (1 − cos a) / a² for the tiny angles of one working step (exact in f64 below 1e-3 rad).
/// A zero `phi` returns `v` unchanged, bit for bit.
pub fn rotate_unit(phi: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    let a2 = phi.norm_squared();
    if a2 == 0.0 {
        return *v;
    }
    let (s, c) = if a2 < 1e-6 {
        (
            1.0 - a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0)),
            0.5 * (1.0 - a2 / 12.0 * (1.0 - a2 / 30.0 * (1.0 - a2 / 56.0))),
        )
    } else {
        let a = a2.sqrt();
        (a.sin() / a, (1.0 - a.cos()) / a2)
    };
    let cross = phi.cross(v);
    let rotated = v + cross * s + phi.cross(&cross) * c;
    rotated / rotated.norm()
}

/// `R(rate · dt) h`, renormalised ([`rotate_unit`]).
fn rotate(h: &Vec3<Inertial>, rate: &Vector3<f64>, dt: f64) -> Vec3<Inertial> {
    Vec3::from_vector(rotate_unit(&(rate * dt), &h.v))
}
