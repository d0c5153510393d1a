//! The vertical filter's configuration: the IMU grade's error model (the simulator's presets,
//! docs/vertical.md §2), the lever arm, the aiding velocity σ.

use esg_model::earth::{G0, RAD_S_PER_DEG_H};
use serde::{Deserialize, Serialize};

/// Which place vertical the service uses.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ImuGrade {
    /// Roll and pitch as the ESG sample gives them (white σ from the config).
    #[default]
    Given,
    /// The strapdown vertical of a MEMS IMU.
    Mems,
    /// The strapdown vertical of a fibre-optic-gyro IMU.
    Fog,
}

/// The IMU error model in SI units, 1σ per axis (docs/vertical.md §2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuErrorModel {
    /// Gyro turn-on bias, rad/s.
    pub gyro_bias: f64,
    /// Gyro Gauss–Markov instability, rad/s.
    pub gyro_instability: f64,
    /// Its correlation time, s.
    pub gyro_tau_s: f64,
    /// Angle random walk, rad/√s.
    pub arw: f64,
    /// Accelerometer turn-on bias, m/s².
    pub accel_bias: f64,
    /// Accelerometer Gauss–Markov instability, m/s².
    pub accel_instability: f64,
    /// Its correlation time, s.
    pub accel_tau_s: f64,
    /// Velocity random walk, m/s/√s.
    pub vrw: f64,
    /// Gyro and accelerometer scale factor, dimensionless.
    pub gyro_scale_factor: f64,
    /// Accelerometer scale factor.
    pub accel_scale_factor: f64,
    /// Gyro axis misalignment, rad.
    pub gyro_misalignment: f64,
    /// Accelerometer axis misalignment, rad.
    pub accel_misalignment: f64,
}

impl ImuErrorModel {
    /// The preset of a grade (`None` for `given`), the simulator's numbers.
    pub fn preset(grade: ImuGrade) -> Option<Self> {
        let ug = G0 * 1e-6;
        let per_sqrt_h = 1.0 / 60.0;
        match grade {
            ImuGrade::Given => None,
            ImuGrade::Mems => Some(Self {
                gyro_bias: 20.0 * RAD_S_PER_DEG_H,
                gyro_instability: 3.0 * RAD_S_PER_DEG_H,
                gyro_tau_s: 3600.0,
                arw: 0.2f64.to_radians() * per_sqrt_h,
                accel_bias: 2000.0 * ug,
                accel_instability: 50.0 * ug,
                accel_tau_s: 3600.0,
                vrw: 0.06 * per_sqrt_h,
                gyro_scale_factor: 500e-6,
                accel_scale_factor: 1000e-6,
                gyro_misalignment: 1000e-6,
                accel_misalignment: 1000e-6,
            }),
            ImuGrade::Fog => Some(Self {
                gyro_bias: 0.05 * RAD_S_PER_DEG_H,
                gyro_instability: 0.01 * RAD_S_PER_DEG_H,
                gyro_tau_s: 3600.0,
                arw: 0.005f64.to_radians() * per_sqrt_h,
                accel_bias: 100.0 * ug,
                accel_instability: 10.0 * ug,
                accel_tau_s: 3600.0,
                vrw: 0.01 * per_sqrt_h,
                gyro_scale_factor: 50e-6,
                accel_scale_factor: 100e-6,
                gyro_misalignment: 50e-6,
                accel_misalignment: 50e-6,
            }),
        }
    }
}

/// The vertical filter's configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerticalConfig {
    /// The IMU's error model (sizes P0 and Q).
    pub errors: ImuErrorModel,
    /// The IMU's lever arm from the centre of the motion, body axes, m.
    pub lever_arm_m: [f64; 3],
    /// 1σ of the aiding's velocity over ground per axis, m/s (also of the zero vertical
    /// velocity and of the zero velocity of a moored base).
    pub velocity_sigma_mps: f64,
    /// Coarse leveling time from the first increments, s.
    pub leveling_s: f64,
    /// The least interval between two heading-aid updates, s (the low-gain slaving, §6).
    pub heading_aid_interval_s: f64,
    /// The least σ of a heading aid, rad.
    pub heading_aid_sigma_floor: f64,
    /// Amplitude of the vehicle's angular motion that sizes the unmodelled periodic tilt
    /// (scale factor and misalignment × roll, §7), rad.
    pub motion_amplitude_rad: f64,
    /// χ² gate of the velocity update (3 dof), NIS.
    pub velocity_gate: f64,
    /// The accelerometers' horizontal (x, y) turn-on and Gauss–Markov biases are Schmidt
    /// consider states: carried in P, never estimated. Without turns they are observable only
    /// through the yaw and roll modulation of C^h_s, at the level of the unmodelled scale
    /// factor and misalignment, and estimating them makes the tilt σ overconfident (§7).
    pub consider_horizontal_accel_bias: bool,
}

impl VerticalConfig {
    /// The configuration of a grade with the defaults (`None` for `given`).
    pub fn for_grade(grade: ImuGrade, lever_arm_m: [f64; 3]) -> Option<Self> {
        Some(Self {
            errors: ImuErrorModel::preset(grade)?,
            lever_arm_m,
            velocity_sigma_mps: 0.05,
            leveling_s: 10.0,
            heading_aid_interval_s: 10.0,
            heading_aid_sigma_floor: esg_model::earth::ARCMIN,
            motion_amplitude_rad: 0.1,
            velocity_gate: 30.0,
            consider_horizontal_accel_bias: true,
        })
    }

    /// The unmodelled periodic tilt's 1σ (gyro and accelerometer scale factor and misalignment
    /// × the motion amplitude), rad; added to the output σ.
    pub fn periodic_tilt_sigma(&self) -> f64 {
        let e = &self.errors;
        let s = e.gyro_scale_factor + e.gyro_misalignment + e.accel_scale_factor;
        s * self.motion_amplitude_rad
    }

    /// The accelerometer turn-on σ the filter assumes: the bias and the misalignment, which
    /// on a near-level base acts as a bias m·g of the horizontal axes (§7).
    pub fn accel_bias_sigma(&self) -> f64 {
        let e = &self.errors;
        (e.accel_bias.powi(2) + (e.accel_misalignment * G0).powi(2)).sqrt()
    }
}
