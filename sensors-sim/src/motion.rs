//! Vehicle motion of the scenario's `[motion]` table: heading with turns and yaw, harmonic
//! pitch and roll, speed along the course, the position on the WGS-84 ellipsoid and the specific
//! force in body axes.
//!
//! ```
//! use sensors_sim::motion::{MotionProfile, Position};
//! use sensors_sim::scenario::Scenario;
//!
//! let text = r#"
//! [time]
//! epoch_utc = "2026-03-20T00:00:00Z"
//! duration_h = 1
//! [site]
//! lat_deg = 59.93
//! lon_deg = 30.3
//! [motion]
//! heading_deg = 350
//! [[motion.turns]]
//! at_h = 0.1
//! to_heading_deg = 20
//! rate_deg_s = 1
//! [esg]
//! k0 = 0
//! k1N = 0
//! k2 = 0
//! k3N = 0
//! k4 = 0
//! k5N = 0
//! mu12 = 0
//! mu23 = 0
//! mu31 = 0
//! nu12 = 0
//! nu23 = 0
//! nu31 = 0
//! "#;
//! let scenario = Scenario::from_toml_str(text).unwrap();
//! let motion = MotionProfile::new(&scenario);
//! // 30° through north at 1°/s: the turn is over after 30 s, at exactly 20°.
//! let after = motion.attitude(0.1 * 3600.0 + 31.0);
//! assert!((after.heading - 20f64.to_radians()).abs() < 1e-12);
//! ```
//!
//! Conventions: ALGORITHMS.md §1 (heading clockwise from north in [0, 2π), pitch bow up, roll
//! starboard down). The course is the heading without the yaw oscillation; the vehicle moves
//! along the course at constant speed.

use core::f64::consts::TAU;

use esg_model::chain::geographic_from_body;
use esg_model::earth::{radii_of_curvature, wrap_pi, wrap_two_pi, OMEGA_EARTH};
use esg_model::{Body, Dcm, Geographic, Vec3};

use crate::scenario::Scenario;

/// One knot, m/s.
pub const KNOT_MPS: f64 = 1852.0 / 3600.0;

/// A turn of `[[motion.turns]]` resolved in time: from `start_s` to `end_s` the course changes
/// at `rate` (signed, rad/s, > 0 clockwise) from `from` to `to`, the short way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnSegment {
    /// Start of the turn, s since the epoch.
    pub start_s: f64,
    /// End of the turn, s since the epoch.
    pub end_s: f64,
    /// Course at the start, rad in [0, 2π).
    pub from: f64,
    /// Course at the end (the scenario's `to_heading_deg`), rad in [0, 2π).
    pub to: f64,
    /// Signed course rate, rad/s: positive turns clockwise (to starboard).
    pub rate: f64,
}

/// Attitude and course at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    /// True heading K, rad in [0, 2π): course + yaw oscillation.
    pub heading: f64,
    /// Pitch θ, rad, bow up positive.
    pub pitch: f64,
    /// Roll γ, rad, starboard down positive.
    pub roll: f64,
    /// Course (direction of motion), rad in [0, 2π).
    pub course: f64,
    /// dCourse/dt, rad/s (non-zero during turns only).
    pub course_rate: f64,
}

/// Geodetic position on the WGS-84 ellipsoid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Position {
    /// Geodetic latitude φ, rad.
    pub lat: f64,
    /// Longitude λ, rad in [−π, π).
    pub lon: f64,
    /// Height above the ellipsoid, m.
    pub height: f64,
}

/// Angular frequency and amplitude of one harmonic, `amp · sin(2π t / period)`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Harmonic {
    amp: f64,
    /// 1 / period, Hz (0 for no oscillation).
    freq: f64,
}

impl Harmonic {
    fn new(amp_deg: f64, period_s: f64) -> Self {
        let freq = if period_s > 0.0 { 1.0 / period_s } else { 0.0 };
        Self {
            amp: amp_deg.to_radians(),
            freq,
        }
    }

    /// `amp · sin(2π t / period)`, with the phase reduced to one period first so that the
    /// argument stays small over a 100 h run.
    fn at(&self, t: f64) -> f64 {
        if self.amp == 0.0 {
            return 0.0;
        }
        self.amp * (TAU * (t * self.freq).fract()).sin()
    }

    /// d/dt of [`Harmonic::at`].
    fn rate(&self, t: f64) -> f64 {
        if self.amp == 0.0 {
            return 0.0;
        }
        self.amp * TAU * self.freq * (TAU * (t * self.freq).fract()).cos()
    }
}

/// The scenario's motion as a function of time (no state: position is integrated by
/// [`advance_position`]).
///
/// Turns are processed in the order of the file; a turn whose `at_h` falls inside the previous
/// turn starts when that one ends.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionProfile {
    base_course: f64,
    speed: f64,
    roll: Harmonic,
    pitch: Harmonic,
    yaw: Harmonic,
    turns: Vec<TurnSegment>,
}

impl MotionProfile {
    /// From the scenario's `[motion]` table.
    pub fn new(scenario: &Scenario) -> Self {
        let m = &scenario.motion;
        let base_course = wrap_two_pi(m.heading_deg.to_radians());
        let mut turns = Vec::with_capacity(m.turns.len());
        let mut course = base_course;
        let mut free_at = 0.0_f64;
        for turn in &m.turns {
            let to = wrap_two_pi(turn.to_heading_deg.to_radians());
            let delta = wrap_pi(to - course);
            let rate_abs = turn.rate_deg_s.abs().to_radians();
            let start_s = (turn.at_h * 3600.0).max(free_at);
            let duration = if rate_abs > 0.0 {
                delta.abs() / rate_abs
            } else {
                0.0
            };
            let end_s = start_s + duration;
            turns.push(TurnSegment {
                start_s,
                end_s,
                from: course,
                to,
                rate: rate_abs.copysign(delta),
            });
            course = to;
            free_at = end_s;
        }
        Self {
            base_course,
            speed: m.speed_kn * KNOT_MPS,
            roll: Harmonic::new(m.roll_amp_deg, m.roll_period_s),
            pitch: Harmonic::new(m.pitch_amp_deg, m.pitch_period_s),
            yaw: Harmonic::new(m.yaw_amp_deg, m.yaw_period_s),
            turns,
        }
    }

    /// The turns resolved in time.
    pub fn turns(&self) -> &[TurnSegment] {
        &self.turns
    }

    /// Speed along the course, m/s.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Course and course rate at `t_s` seconds since the epoch.
    pub fn course(&self, t_s: f64) -> (f64, f64) {
        // Turns are sorted by start: the last one started at or before t decides.
        let started = self.turns.partition_point(|seg| seg.start_s <= t_s);
        match started.checked_sub(1).map(|i| &self.turns[i]) {
            None => (self.base_course, 0.0),
            Some(seg) if t_s < seg.end_s => (
                wrap_two_pi(seg.from + seg.rate * (t_s - seg.start_s)),
                seg.rate,
            ),
            Some(seg) => (seg.to, 0.0),
        }
    }

    /// Heading, pitch, roll and course at `t_s` seconds since the epoch:
    /// K = course + yaw_amp sin(2πt/T_y), θ = pitch_amp sin(2πt/T_p), γ = roll_amp sin(2πt/T_r).
    pub fn attitude(&self, t_s: f64) -> Attitude {
        let (course, course_rate) = self.course(t_s);
        Attitude {
            heading: wrap_two_pi(course + self.yaw.at(t_s)),
            pitch: self.pitch.at(t_s),
            roll: self.roll.at(t_s),
            course,
            course_rate,
        }
    }

    /// dK/dt (course rate + yaw), dθ/dt, dγ/dt at `t_s`, rad/s.
    pub fn attitude_rates(&self, t_s: f64) -> crate::imu::AttitudeRates {
        let (_, course_rate) = self.course(t_s);
        crate::imu::AttitudeRates {
            heading: course_rate + self.yaw.rate(t_s),
            pitch: self.pitch.rate(t_s),
            roll: self.roll.rate(t_s),
        }
    }

    /// Velocity over ground in geographic axes (E, N, H), m/s.
    pub fn velocity_geographic(&self, course: f64) -> Vec3<Geographic> {
        let (s, c) = course.sin_cos();
        Vec3::new(self.speed * s, self.speed * c, 0.0)
    }
}

pub use esg_model::earth::normal_gravity;

/// Advances the position over `dt` by the trapezoid of the velocities at both ends
/// (dφ/dt = v_N/(M+h), dλ/dt = v_E/((N+h) cos φ)); the height is constant.
pub fn advance_position(
    position: &Position,
    velocity_start: &Vec3<Geographic>,
    velocity_end: &Vec3<Geographic>,
    dt: f64,
) -> Position {
    let (v_e, v_n) = (
        0.5 * (velocity_start.x() + velocity_end.x()),
        0.5 * (velocity_start.y() + velocity_end.y()),
    );
    if v_e == 0.0 && v_n == 0.0 {
        return *position;
    }
    let (m, _) = radii_of_curvature(position.lat);
    let h = position.height;
    let lat = position.lat + v_n * dt / (m + h);
    // Latitude at mid-step for the east component (second-order accurate).
    let lat_mid = 0.5 * (position.lat + lat);
    let (_, n_mid) = radii_of_curvature(lat_mid);
    let lon = position.lon + v_e * dt / ((n_mid + h) * lat_mid.cos());
    Position {
        lat,
        lon: wrap_pi(lon),
        height: h,
    }
}

/// Specific force in body axes, m/s²: `f^c = C^c_h (a^h + (2Ω^h + ω_en^h) × v^h + g up)`.
///
/// `a^h` is the horizontal acceleration of the course changes, `v · dC/dt` toward the inside
/// of the turn; the Coriolis and transport-rate terms are kept (≈ 1e-4 g at 10 kn);
/// g is normal gravity at the position. The accelerations of the rocking itself (lever arm
/// of the instrument about the ship's centre of rotation) are neglected, as in the paper's
/// simulation (ALGORITHMS.md §6).
pub fn specific_force_body(
    body_from_geographic: &Dcm<Body, Geographic>,
    position: &Position,
    attitude: &Attitude,
    velocity: &Vec3<Geographic>,
) -> Vec3<Body> {
    let g = normal_gravity(position.lat, position.height);
    specific_force_body_with_gravity(body_from_geographic, g, position, attitude, velocity)
}

/// [`specific_force_body`] with the normal gravity `g` at the position already at hand.
pub fn specific_force_body_with_gravity(
    body_from_geographic: &Dcm<Body, Geographic>,
    g: f64,
    position: &Position,
    attitude: &Attitude,
    velocity: &Vec3<Geographic>,
) -> Vec3<Body> {
    let mut f = Vec3::<Geographic>::new(0.0, 0.0, g);
    if velocity.x() != 0.0 || velocity.y() != 0.0 {
        let (s, c) = attitude.course.sin_cos();
        let speed = velocity.norm();
        let turn = Vec3::<Geographic>::new(c, -s, 0.0).scale(speed * attitude.course_rate);
        let (m, n) = radii_of_curvature(position.lat);
        let h = position.height;
        let (sp, cp) = position.lat.sin_cos();
        let earth = Vec3::<Geographic>::new(0.0, OMEGA_EARTH * cp, OMEGA_EARTH * sp).scale(2.0);
        let transport = Vec3::<Geographic>::new(
            -velocity.y() / (m + h),
            velocity.x() / (n + h),
            velocity.x() * sp / (cp * (n + h)),
        );
        f = f + turn + (earth + transport).cross(velocity);
    }
    *body_from_geographic * f
}

/// `C^c_h` of an attitude.
pub fn body_from_geographic(attitude: &Attitude) -> Dcm<Body, Geographic> {
    geographic_from_body(attitude.heading, attitude.pitch, attitude.roll).transpose()
}
