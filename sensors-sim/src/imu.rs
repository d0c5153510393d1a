//! The strapdown IMU of `[imu] grade = "mems" | "fog"` (docs/vertical.md §1–§2): angle and
//! velocity increments over each working period from the true motion at the lever arm, with the
//! Earth's rate and WGS-84 gravity, and per-axis turn-on bias, Gauss–Markov instability, random
//! walk, scale factor and misalignment, all drawn from the scenario seed.
//!
//! ```
//! use sensors_sim::imu::ImuErrors;
//! use sensors_sim::scenario::ImuGrade;
//!
//! assert!(ImuErrors::preset(ImuGrade::Given).is_none());
//! let fog = ImuErrors::preset(ImuGrade::Fog).unwrap();
//! assert_eq!(fog.accel_bias_ug, 100.0);
//! ```
//!
//! Every error term draws its numbers whatever its σ (a σ of 0 scales them to nothing), so
//! changing one key never changes the numbers of another; the IMU has streams of its own, so
//! `given` and the other sensors keep theirs.

use esg_model::earth::{radii_of_curvature, wrap_pi, G0, OMEGA_EARTH, RAD_S_PER_DEG_H};
use esg_model::frames::ry;
use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::motion::{
    body_from_geographic, normal_gravity, specific_force_body_with_gravity, Attitude,
    MotionProfile, Position,
};
use crate::scenario::{ImuGrade, ImuSpec, Scenario};
use crate::streams::{noise_stream, Stream};
use crate::truth::TruthEpoch;

/// The error model's σ values (1σ per axis), in the units of the scenario keys.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuErrors {
    /// Gyro turn-on bias, deg/h.
    pub gyro_bias_deg_h: f64,
    /// Gyro in-run instability (Gauss–Markov σ), deg/h.
    pub gyro_instability_deg_h: f64,
    /// Its correlation time, s.
    pub gyro_instability_time_s: f64,
    /// Angle random walk, deg/√h.
    pub arw_deg_per_sqrt_h: f64,
    /// Accelerometer turn-on bias, µg.
    pub accel_bias_ug: f64,
    /// Accelerometer instability (Gauss–Markov σ), µg.
    pub accel_instability_ug: f64,
    /// Its correlation time, s.
    pub accel_instability_time_s: f64,
    /// Velocity random walk, m/s/√h.
    pub vrw_mps_per_sqrt_h: f64,
    /// Gyro scale-factor error, ppm.
    pub gyro_scale_factor_ppm: f64,
    /// Accelerometer scale-factor error, ppm.
    pub accel_scale_factor_ppm: f64,
    /// Gyro axis misalignment (each off-diagonal element), µrad.
    pub gyro_misalignment_urad: f64,
    /// Accelerometer axis misalignment, µrad.
    pub accel_misalignment_urad: f64,
}

impl ImuErrors {
    /// The preset of a grade (docs/vertical.md §2); `None` for `given`.
    pub fn preset(grade: ImuGrade) -> Option<Self> {
        match grade {
            ImuGrade::Given => None,
            ImuGrade::Mems => Some(Self {
                gyro_bias_deg_h: 20.0,
                gyro_instability_deg_h: 3.0,
                gyro_instability_time_s: 3600.0,
                arw_deg_per_sqrt_h: 0.2,
                accel_bias_ug: 2000.0,
                accel_instability_ug: 50.0,
                accel_instability_time_s: 3600.0,
                vrw_mps_per_sqrt_h: 0.06,
                gyro_scale_factor_ppm: 500.0,
                accel_scale_factor_ppm: 1000.0,
                gyro_misalignment_urad: 1000.0,
                accel_misalignment_urad: 1000.0,
            }),
            ImuGrade::Fog => Some(Self {
                gyro_bias_deg_h: 0.05,
                gyro_instability_deg_h: 0.01,
                gyro_instability_time_s: 3600.0,
                arw_deg_per_sqrt_h: 0.005,
                accel_bias_ug: 100.0,
                accel_instability_ug: 10.0,
                accel_instability_time_s: 3600.0,
                vrw_mps_per_sqrt_h: 0.01,
                gyro_scale_factor_ppm: 50.0,
                accel_scale_factor_ppm: 100.0,
                gyro_misalignment_urad: 50.0,
                accel_misalignment_urad: 50.0,
            }),
        }
    }

    /// The preset of `spec.grade` with the keys `spec` sets; `None` for `given`.
    pub fn of(spec: &ImuSpec) -> Option<Self> {
        let mut e = Self::preset(spec.grade)?;
        for (value, field) in spec.overrides().into_iter().zip(e.fields_mut()) {
            if let Some(v) = value.1 {
                *field = v;
            }
        }
        Some(e)
    }

    /// The fields in the order of [`ImuSpec::overrides`].
    fn fields_mut(&mut self) -> [&mut f64; 12] {
        [
            &mut self.gyro_bias_deg_h,
            &mut self.gyro_instability_deg_h,
            &mut self.gyro_instability_time_s,
            &mut self.arw_deg_per_sqrt_h,
            &mut self.accel_bias_ug,
            &mut self.accel_instability_ug,
            &mut self.accel_instability_time_s,
            &mut self.vrw_mps_per_sqrt_h,
            &mut self.gyro_scale_factor_ppm,
            &mut self.accel_scale_factor_ppm,
            &mut self.gyro_misalignment_urad,
            &mut self.accel_misalignment_urad,
        ]
    }
}

impl ImuSpec {
    /// The error keys with their values, in the order of [`ImuErrors`]'s fields.
    pub fn overrides(&self) -> [(&'static str, Option<f64>); 12] {
        [
            ("imu.gyro_bias_deg_h", self.gyro_bias_deg_h),
            ("imu.gyro_instability_deg_h", self.gyro_instability_deg_h),
            ("imu.gyro_instability_time_s", self.gyro_instability_time_s),
            ("imu.arw_deg_per_sqrt_h", self.arw_deg_per_sqrt_h),
            ("imu.accel_bias_ug", self.accel_bias_ug),
            ("imu.accel_instability_ug", self.accel_instability_ug),
            (
                "imu.accel_instability_time_s",
                self.accel_instability_time_s,
            ),
            ("imu.vrw_mps_per_sqrt_h", self.vrw_mps_per_sqrt_h),
            ("imu.gyro_scale_factor_ppm", self.gyro_scale_factor_ppm),
            ("imu.accel_scale_factor_ppm", self.accel_scale_factor_ppm),
            ("imu.gyro_misalignment_urad", self.gyro_misalignment_urad),
            ("imu.accel_misalignment_urad", self.accel_misalignment_urad),
        ]
    }
}

/// One working period's increments (what travels in `ImuSample`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuReading {
    /// End of the interval, UTC ns since the Unix epoch.
    pub t_ns: u64,
    /// Length of the interval, ns.
    pub interval_ns: u64,
    /// Measured angle increment, sensor axes, rad.
    pub delta_theta: Vector3<f64>,
    /// Measured velocity increment, sensor axes, m/s.
    pub delta_v: Vector3<f64>,
    /// The true increments at the lever arm, body axes (for tests and evaluation).
    pub true_delta_theta: Vector3<f64>,
    /// The true velocity increment at the lever arm, body axes.
    pub true_delta_v: Vector3<f64>,
}

/// The true angular rate ω^c_ic and the specific force of the centre f^c at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Seconds since the scenario epoch.
    pub t_s: f64,
    /// ω^c_ic (V1), rad/s.
    pub rate: Vector3<f64>,
    /// f^c of the centre (V2 without the lever arm), m/s².
    pub specific_force: Vector3<f64>,
    /// The course, rad: its rate is a step at each turn's start and end.
    pub course: f64,
    /// The body-axis direction the course rate turns about, `−Ry(γ)^T Rx(θ)^T e_z`.
    pub course_axis: Vector3<f64>,
    /// The course rate, rad/s.
    pub course_rate: f64,
}

/// ω^c_hc of the attitude and its rates (V1): `γ̇ e_y + Ry(γ)^T [θ̇ e_x + Rx(θ)^T (−K̇ e_z)]`.
pub fn body_rate_wrt_geographic(attitude: &Attitude, rates: &AttitudeRates) -> Vector3<f64> {
    let (st, ct) = attitude.pitch.sin_cos();
    // Rx(θ)^T (−K̇ e_z) = −K̇ (0, sin θ, cos θ).
    let inner = Vector3::new(rates.pitch, -rates.heading * st, -rates.heading * ct);
    ry(attitude.roll).transpose() * inner + Vector3::new(0.0, rates.roll, 0.0)
}

/// dK/dt, dθ/dt, dγ/dt, rad/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeRates {
    /// Heading rate (course rate + yaw oscillation).
    pub heading: f64,
    /// Pitch rate.
    pub pitch: f64,
    /// Roll rate.
    pub roll: f64,
}

/// ω^h_ie + ω^h_he at a position and velocity (E, N, H), rad/s.
pub fn navigation_rate(position: &Position, velocity: &Vector3<f64>) -> Vector3<f64> {
    let (sp, cp) = position.lat.sin_cos();
    let earth = Vector3::new(0.0, OMEGA_EARTH * cp, OMEGA_EARTH * sp);
    if velocity.x == 0.0 && velocity.y == 0.0 {
        return earth;
    }
    let (m, n) = radii_of_curvature(position.lat);
    let h = position.height;
    earth
        + Vector3::new(
            -velocity.y / (m + h),
            velocity.x / (n + h),
            velocity.x * sp / (cp * (n + h)),
        )
}

/// The true kinematics of the centre at `t_s`, at `position` (held over the working period).
pub fn kinematics(motion: &MotionProfile, t_s: f64, position: &Position) -> Kinematics {
    let attitude = motion.attitude(t_s);
    let rates = motion.attitude_rates(t_s);
    let velocity = motion.velocity_geographic(attitude.course);
    let c_c_h = body_from_geographic(&attitude);
    let rate = body_rate_wrt_geographic(&attitude, &rates)
        + c_c_h.m * navigation_rate(position, &velocity.v);
    let g = normal_gravity(position.lat, position.height);
    let specific_force =
        specific_force_body_with_gravity(&c_c_h, g, position, &attitude, &velocity).v;
    let (st, ct) = attitude.pitch.sin_cos();
    let course_axis = ry(attitude.roll).transpose() * Vector3::new(0.0, -st, -ct);
    Kinematics {
        t_s,
        rate,
        specific_force,
        course: attitude.course,
        course_axis,
        course_rate: attitude.course_rate,
    }
}

/// The true increments (V3) over (start, end] of length `dt` (the exact working period, not a
/// difference of the rounded instants) at the lever arm `l` (body axes): Simpson's rule on ω
/// without its course-rate part and on f^c + ω × (ω × l); the course-rate part, a step at each
/// turn's start and end, as the course change about the mid-period axis; the tangential term
/// exactly, `(ω(end) − ω(start)) × l`.
pub fn true_increments(
    start: &Kinematics,
    mid: &Kinematics,
    end: &Kinematics,
    lever_arm: &Vector3<f64>,
    dt: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let simpson =
        |a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>| (a + b * 4.0 + c) * (dt / 6.0);
    let centripetal = |k: &Kinematics| k.rate.cross(&k.rate.cross(lever_arm));
    let smooth = |k: &Kinematics| k.rate - k.course_axis * k.course_rate;
    let course_change = wrap_pi(end.course - start.course);
    let delta_theta =
        simpson(smooth(start), smooth(mid), smooth(end)) + mid.course_axis * course_change;
    let delta_v = simpson(
        start.specific_force + centripetal(start),
        mid.specific_force + centripetal(mid),
        end.specific_force + centripetal(end),
    ) + (end.rate - start.rate).cross(lever_arm);
    (delta_theta, delta_v)
}

/// One sensor triad's drawn errors and its in-run state, in SI units.
#[derive(Debug, Clone)]
struct TriadErrors {
    /// I + S + N.
    matrix: Matrix3<f64>,
    turn_on: Vector3<f64>,
    instability: Vector3<f64>,
    /// e^{−dT/τ}.
    decay: f64,
    /// σ √(1 − e^{−2dT/τ}).
    drive: f64,
    /// Random-walk σ per working period (ARW √dT or VRW √dT).
    white: f64,
    rng: ChaCha8Rng,
}

/// The triad's draws at start: turn-on bias, scale factor, six misalignments, the instability's
/// stationary start.
struct TriadSigmas {
    turn_on: f64,
    instability: f64,
    time_s: f64,
    random_walk_per_sqrt_s: f64,
    scale_factor: f64,
    misalignment: f64,
}

impl TriadErrors {
    fn new(s: &TriadSigmas, dt: f64, calibration: &mut ChaCha8Rng, rng: ChaCha8Rng) -> Self {
        let turn_on = gaussian3(calibration) * s.turn_on;
        let scale = gaussian3(calibration) * s.scale_factor;
        let mut n = [0.0; 6];
        for v in &mut n {
            *v = s.misalignment * calibration.sample::<f64, _>(StandardNormal);
        }
        let instability = gaussian3(calibration) * s.instability;
        let decay = (-dt / s.time_s).exp();
        Self {
            matrix: Matrix3::new(
                1.0 + scale.x,
                n[0],
                n[1],
                n[2],
                1.0 + scale.y,
                n[3],
                n[4],
                n[5],
                1.0 + scale.z,
            ),
            turn_on,
            instability,
            decay,
            drive: s.instability * (1.0 - decay * decay).sqrt(),
            white: s.random_walk_per_sqrt_s * dt.sqrt(),
            rng,
        }
    }

    /// The measured increment of the true one over `dt` (the instability stepped first).
    fn measure(&mut self, truth: &Vector3<f64>, dt: f64) -> Vector3<f64> {
        let drive = gaussian3(&mut self.rng);
        let white = gaussian3(&mut self.rng);
        self.instability = self.instability * self.decay + drive * self.drive;
        self.matrix * truth + (self.turn_on + self.instability) * dt + white * self.white
    }
}

/// The IMU: its errors, lever arm and the kinematics of the last instant.
#[derive(Debug, Clone)]
pub struct ImuModel {
    lever_arm: Vector3<f64>,
    gyro: TriadErrors,
    accel: TriadErrors,
    period_ns: u64,
    dt: f64,
    /// The kinematics at the last instant and the position there.
    last: Option<(Kinematics, Position)>,
}

impl ImuModel {
    /// The IMU of the scenario's `[imu]`, or `None` with `grade = "given"`.
    pub fn new(scenario: &Scenario) -> Option<Self> {
        let e = ImuErrors::of(&scenario.imu)?;
        let period_ns = scenario.working_period_ns();
        let dt = period_ns as f64 * 1e-9;
        let ug = 1e-6 * G0;
        let mut calibration = noise_stream(scenario.seed, Stream::ImuCalibration);
        let gyro = TriadErrors::new(
            &TriadSigmas {
                turn_on: e.gyro_bias_deg_h * RAD_S_PER_DEG_H,
                instability: e.gyro_instability_deg_h * RAD_S_PER_DEG_H,
                time_s: e.gyro_instability_time_s,
                random_walk_per_sqrt_s: e.arw_deg_per_sqrt_h.to_radians() / 60.0,
                scale_factor: e.gyro_scale_factor_ppm * 1e-6,
                misalignment: e.gyro_misalignment_urad * 1e-6,
            },
            dt,
            &mut calibration,
            noise_stream(scenario.seed, Stream::ImuGyro),
        );
        let accel = TriadErrors::new(
            &TriadSigmas {
                turn_on: e.accel_bias_ug * ug,
                instability: e.accel_instability_ug * ug,
                time_s: e.accel_instability_time_s,
                random_walk_per_sqrt_s: e.vrw_mps_per_sqrt_h / 60.0,
                scale_factor: e.accel_scale_factor_ppm * 1e-6,
                misalignment: e.accel_misalignment_urad * 1e-6,
            },
            dt,
            &mut calibration,
            noise_stream(scenario.seed, Stream::ImuAccel),
        );
        Some(Self {
            lever_arm: Vector3::from(scenario.imu.lever_arm_m.unwrap_or([0.0; 3])),
            gyro,
            accel,
            period_ns,
            dt,
            last: None,
        })
    }

    /// The turn-on biases drawn: gyro (rad/s), accelerometer (m/s²), sensor axes.
    pub fn turn_on_biases(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.gyro.turn_on, self.accel.turn_on)
    }

    /// `I + S + N` of the gyros and of the accelerometers.
    pub fn error_matrices(&self) -> (Matrix3<f64>, Matrix3<f64>) {
        (self.gyro.matrix, self.accel.matrix)
    }

    /// The lever arm, body axes, m.
    pub fn lever_arm(&self) -> Vector3<f64> {
        self.lever_arm
    }

    /// Takes the truth at a working instant; from the second instant on, returns the increments
    /// over the period that ends there. Allocation-free.
    pub fn advance(&mut self, motion: &MotionProfile, truth: &TruthEpoch) -> Option<ImuReading> {
        let position = truth.position();
        let end = kinematics(motion, truth.t_s, &position);
        let (start, start_position) = self.last.replace((end, position))?;
        let mid = kinematics(motion, 0.5 * (start.t_s + end.t_s), &start_position);
        let (true_delta_theta, true_delta_v) =
            true_increments(&start, &mid, &end, &self.lever_arm, self.dt);
        Some(ImuReading {
            t_ns: truth.t_ns,
            interval_ns: self.period_ns,
            delta_theta: self.gyro.measure(&true_delta_theta, self.dt),
            delta_v: self.accel.measure(&true_delta_v, self.dt),
            true_delta_theta,
            true_delta_v,
        })
    }
}

/// Three independent standard normal numbers.
fn gaussian3(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    Vector3::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use esg_model::chain::geographic_from_body;
    use esg_model::frames::{rotation_from_vector, rx};

    /// (V1)'s ω^c_hc is the rate of `C^h_c`: `C(t)^T C(t + h) ≈ R(ω h)`, by central differences.
    #[test]
    fn body_rate_is_the_rate_of_the_attitude() {
        let at = |k: f64, p: f64, r: f64| geographic_from_body(k, p, r).m;
        let (k, p, r) = (0.7, 0.05, -0.08);
        let rates = AttitudeRates {
            heading: 0.02,
            pitch: -0.03,
            roll: 0.05,
        };
        let attitude = Attitude {
            heading: k,
            pitch: p,
            roll: r,
            course: k,
            course_rate: 0.0,
        };
        let w = body_rate_wrt_geographic(&attitude, &rates);
        let h = 1e-5;
        let before = at(
            k - rates.heading * h,
            p - rates.pitch * h,
            r - rates.roll * h,
        );
        let after = at(
            k + rates.heading * h,
            p + rates.pitch * h,
            r + rates.roll * h,
        );
        let step = before.transpose() * after;
        let expected = rotation_from_vector(&(w * 2.0 * h));
        assert!(
            (step - expected).abs().max() < 1e-12,
            "{step} vs {expected}"
        );
    }

    #[test]
    fn rx_is_what_the_rate_formula_assumes() {
        // Rx(θ)^T e_z = (0, sin θ, cos θ).
        let v = rx(0.3).transpose() * Vector3::z();
        assert!((v - Vector3::new(0.0, 0.3f64.sin(), 0.3f64.cos())).norm() < 1e-15);
    }
}
