//! Sensor outputs from the truth, with seeded white noise: the ESG pickoff, the IMU vertical
//! and accelerometers (working rate), and the aiding (measurement rate).
//!
//! Plain structs: the process shell turns them into bus payloads. Every noise source draws
//! from its own stream ([`crate::streams`]), so the same seed gives the same numbers and one
//! noise level never changes another source's numbers. A source whose σ is 0 draws nothing and
//! passes the truth through unchanged.
//!
//! ```
//! use sensors_sim::scenario::Scenario;
//! use sensors_sim::sensors::{HeadingKind, SensorModel};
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
//! pickoff_noise_arcsec = 15
//! "#;
//! let scenario = Scenario::from_toml_str(text).unwrap();
//! let truth = TruthModel::new(&scenario);
//! let mut sensors = SensorModel::new(&scenario);
//! let esg = sensors.esg(truth.epoch());
//! assert!((esg.h1_pickoff.norm() - 1.0).abs() < 1e-15);
//! let aiding = sensors.aiding(truth.epoch());
//! assert_eq!(aiding.heading_kind, HeadingKind::Reference);
//! ```

use esg_model::earth::{radii_of_curvature, wrap_pi, wrap_two_pi, ARCMIN, ARCSEC};
use esg_model::{Body, Pickoff, Vec3};
use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::scenario::{FilterMode, Scenario};
use crate::streams::{noise_stream, Stream};
use crate::truth::{rotate_unit, TruthEpoch};

/// One working-rate sample of the instrument: what travels in `EsgSample`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EsgReading {
    /// Time of validity, UTC ns since the Unix epoch.
    pub t_ns: u64,
    /// Pickoff reading h1^kn,S (2): unit vector in pickoff axes.
    pub h1_pickoff: Vec3<Pickoff>,
    /// Case modulation angle ψ from the drive, rad (exact).
    pub case_angle: f64,
    /// Mount azimuth A, rad (exact, fixed at installation).
    pub mount_azimuth: f64,
    /// Mount tilt φ0, rad (exact, fixed at installation).
    pub mount_tilt: f64,
    /// IMU roll, rad.
    pub roll: f64,
    /// IMU pitch, rad.
    pub pitch: f64,
    /// Accelerometer specific force in body axes, m/s².
    pub specific_force: Vec3<Body>,
}

/// Which heading an aiding message carries (bus flags `REF_HEADING_VALID`,
/// `COARSE_HEADING_VALID`, or neither).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeadingKind {
    /// No heading: `heading` and `heading_sigma` are 0.
    Unavailable,
    /// Reference heading (GPS compass) for calibration.
    Reference,
    /// Coarse heading (e.g. magnetic compass) for forming ĥ1 at a correction-mode start.
    Coarse,
}

/// One measurement-rate aiding message: what travels in `AidingSample`. The position is always
/// valid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AidingReading {
    /// Time of validity, UTC ns since the Unix epoch.
    pub t_ns: u64,
    /// Geodetic latitude, rad.
    pub lat: f64,
    /// Longitude, rad in [−π, π).
    pub lon: f64,
    /// Height above the ellipsoid, m (exact).
    pub height: f64,
    /// 1σ horizontal position error per axis, m.
    pub position_sigma_m: f64,
    /// Heading, rad in [0, 2π), of the kind `heading_kind`.
    pub heading: f64,
    /// 1σ of `heading`, rad.
    pub heading_sigma: f64,
    /// What `heading` is.
    pub heading_kind: HeadingKind,
    /// Velocity over ground, north and east, m/s (exact).
    pub velocity_ne: [f64; 2],
}

/// The sensors' error model and random streams.
#[derive(Debug, Clone)]
pub struct SensorModel {
    pickoff_sigma: f64,
    roll_pitch_sigma: f64,
    accel_sigma: f64,
    position_sigma_m: f64,
    ref_heading_sigma: f64,
    /// The reference heading is published while t_s < this.
    ref_heading_until_s: f64,
    /// Correction-mode start: (offset, σ) of the coarse heading, rad.
    coarse_heading: Option<(f64, f64)>,
    pickoff_rng: ChaCha8Rng,
    roll_pitch_rng: ChaCha8Rng,
    accel_rng: ChaCha8Rng,
    position_rng: ChaCha8Rng,
    heading_rng: ChaCha8Rng,
}

impl SensorModel {
    /// The error model of the scenario's `[esg]`, `[imu]`, `[aiding]` and `[filter]` tables,
    /// seeded from its `seed`.
    pub fn new(scenario: &Scenario) -> Self {
        let seed = scenario.seed;
        let coarse_heading = (scenario.filter.mode == FilterMode::Correction).then(|| {
            (
                scenario.filter.initial_heading_error_arcmin * ARCMIN,
                scenario.initial_heading_sigma_arcmin() * ARCMIN,
            )
        });
        Self {
            pickoff_sigma: scenario.esg.pickoff_noise_arcsec * ARCSEC,
            roll_pitch_sigma: scenario.imu.roll_pitch_noise_arcsec * ARCSEC,
            accel_sigma: scenario.imu.accel_noise_mps2,
            position_sigma_m: scenario.aiding.position_noise_m,
            ref_heading_sigma: scenario.aiding.ref_heading_noise_arcmin * ARCMIN,
            ref_heading_until_s: scenario
                .aiding
                .ref_heading_until_h
                .map_or(f64::INFINITY, |h| h * 3600.0),
            coarse_heading,
            pickoff_rng: noise_stream(seed, Stream::Pickoff),
            roll_pitch_rng: noise_stream(seed, Stream::RollPitch),
            accel_rng: noise_stream(seed, Stream::Accel),
            position_rng: noise_stream(seed, Stream::Position),
            heading_rng: noise_stream(seed, Stream::RefHeading),
        }
    }

    /// The instrument's working-rate sample: the pickoff reading `C^kn_kp(δ) C^kp_i h1^i`
    /// turned by a small white random rotation (σ per axis, pickoff axes) and renormalised,
    /// IMU roll and pitch and the specific force with white noise; case angle and mount exact.
    pub fn esg(&mut self, truth: &TruthEpoch) -> EsgReading {
        let clean = truth.h1_pickoff();
        let h1_pickoff = if self.pickoff_sigma > 0.0 {
            let noise = gaussian3(&mut self.pickoff_rng) * self.pickoff_sigma;
            Vec3::from_vector(rotate_unit(&noise, &clean.v))
        } else {
            clean.normalize()
        };
        let (roll, pitch) = if self.roll_pitch_sigma > 0.0 {
            let n_roll: f64 = self.roll_pitch_rng.sample(StandardNormal);
            let n_pitch: f64 = self.roll_pitch_rng.sample(StandardNormal);
            (
                truth.roll + self.roll_pitch_sigma * n_roll,
                truth.pitch + self.roll_pitch_sigma * n_pitch,
            )
        } else {
            (truth.roll, truth.pitch)
        };
        let specific_force = if self.accel_sigma > 0.0 {
            truth.specific_force_body
                + Vec3::from_vector(gaussian3(&mut self.accel_rng) * self.accel_sigma)
        } else {
            truth.specific_force_body
        };
        EsgReading {
            t_ns: truth.t_ns,
            h1_pickoff,
            case_angle: truth.case_angle,
            mount_azimuth: truth.mount_azimuth,
            mount_tilt: truth.mount_tilt,
            roll,
            pitch,
            specific_force,
        }
    }

    /// The measurement-rate aiding message: position with white noise (metres converted to
    /// radians with the radii of curvature) and, in a calibration scenario, the reference
    /// heading with white noise while `t < ref_heading_until_h`; in a correction-mode scenario
    /// the coarse heading, true heading + `initial_heading_error_arcmin`, instead.
    pub fn aiding(&mut self, truth: &TruthEpoch) -> AidingReading {
        let (mut lat, mut lon) = (truth.lat, truth.lon);
        if self.position_sigma_m > 0.0 {
            let n_north: f64 = self.position_rng.sample(StandardNormal);
            let n_east: f64 = self.position_rng.sample(StandardNormal);
            let (m, nr) = radii_of_curvature(truth.lat);
            let h = truth.height;
            lat += self.position_sigma_m * n_north / (m + h);
            lon = wrap_pi(lon + self.position_sigma_m * n_east / ((nr + h) * truth.lat.cos()));
        }
        let (heading, heading_sigma, heading_kind) = match self.coarse_heading {
            Some((offset, sigma)) => (
                wrap_two_pi(truth.heading + offset),
                sigma,
                HeadingKind::Coarse,
            ),
            None if truth.t_s < self.ref_heading_until_s => {
                let heading = if self.ref_heading_sigma > 0.0 {
                    let n: f64 = self.heading_rng.sample(StandardNormal);
                    wrap_two_pi(truth.heading + self.ref_heading_sigma * n)
                } else {
                    truth.heading
                };
                (heading, self.ref_heading_sigma, HeadingKind::Reference)
            }
            None => (0.0, 0.0, HeadingKind::Unavailable),
        };
        AidingReading {
            t_ns: truth.t_ns,
            lat,
            lon,
            height: truth.height,
            position_sigma_m: self.position_sigma_m,
            heading,
            heading_sigma,
            heading_kind,
            velocity_ne: [truth.velocity.y(), truth.velocity.x()],
        }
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
