//! The estimation core's inputs: validated samples in the core's own types, with frames.
//! The process shell converts bus payloads into these after validation.

use esg_model::frames::{Body, Pickoff, Vec3};
use serde::{Deserialize, Serialize};

/// One working-rate sample of the ESG, the case drive and the IMU vertical.
#[derive(Debug, Clone, Copy)]
pub struct EsgInput {
    /// Time of validity, UTC ns since the Unix epoch.
    pub t_ns: u64,
    /// Pickoff reading h1^kn,S (2), unit.
    pub h1_pickoff: Vec3<Pickoff>,
    /// Case modulation angle ψ, rad.
    pub case_angle: f64,
    /// Mount azimuth A, rad.
    pub mount_azimuth: f64,
    /// Mount tilt φ0, rad.
    pub mount_tilt: f64,
    /// IMU roll γ, rad.
    pub roll: f64,
    /// IMU pitch θ, rad.
    pub pitch: f64,
    /// Specific force in body axes, m/s².
    pub specific_force: Vec3<Body>,
}

/// Which heading, if any, an aiding message carries.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum HeadingAid {
    /// None.
    None,
    /// A reference heading for calibration (GPS compass): value and σ, rad.
    Reference {
        /// Heading, rad in [0, 2π).
        heading: f64,
        /// 1σ, rad.
        sigma: f64,
    },
    /// A coarse heading (magnetic compass) for forming ĥ1 at a correction-mode start.
    Coarse {
        /// Heading, rad in [0, 2π).
        heading: f64,
        /// 1σ, rad.
        sigma: f64,
    },
}

/// One measurement-rate aiding message.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AidingInput {
    /// Time of validity, UTC ns since the Unix epoch.
    pub t_ns: u64,
    /// Position, when valid: geodetic latitude, longitude (rad), height (m).
    pub position: Option<Position>,
    /// Heading aid.
    pub heading: HeadingAid,
    /// Velocity over ground of the centre of the motion, when valid (the vertical filter's
    /// measurement, docs/vertical.md §4).
    #[serde(default)]
    pub velocity: Option<GroundVelocity>,
}

/// Velocity over ground, m/s, geographic axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GroundVelocity {
    /// North component, m/s.
    pub north: f64,
    /// East component, m/s.
    pub east: f64,
}

/// One working-rate IMU sample: the increments over (t_ns − interval_ns, t_ns] in the IMU's
/// sensor axes, taken as body axes (the misalignment is not known to the service;
/// docs/vertical.md §1, §3).
#[derive(Debug, Clone, Copy)]
pub struct ImuInput {
    /// Time of validity: the end of the interval, UTC ns since the Unix epoch.
    pub t_ns: u64,
    /// Length of the interval, ns (> 0).
    pub interval_ns: u64,
    /// Angle increment Δθ, rad.
    pub delta_theta: Vec3<Body>,
    /// Velocity increment Δv, m/s.
    pub delta_v: Vec3<Body>,
}

/// The place vertical used by a working step: roll and pitch with their 1σ, rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VerticalSolution {
    /// Roll γ, rad.
    pub roll: f64,
    /// Pitch θ, rad.
    pub pitch: f64,
    /// 1σ of roll, rad.
    pub sigma_roll: f64,
    /// 1σ of pitch, rad.
    pub sigma_pitch: f64,
}

/// A geodetic position with its 1σ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Position {
    /// Geodetic latitude, rad.
    pub lat: f64,
    /// Longitude, rad.
    pub lon: f64,
    /// Height, m.
    pub height: f64,
    /// Horizontal 1σ, m.
    pub sigma_m: f64,
}
