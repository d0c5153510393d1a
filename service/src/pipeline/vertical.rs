//! The place vertical a working step uses: where roll and pitch (and their σ) come from.
//!
//! [`Vertical::Given`] takes them from the ESG sample (`EsgSample::roll_rad`, `pitch_rad`)
//! with the configured white σ (`noise.roll_pitch_noise_arcsec`), and ignores the IMU and the
//! aiding. The IMU vertical filter (docs/vertical.md §4) is another variant of this enum: it
//! takes every IMU sample in time order ([`Vertical::on_imu`]), every aiding message at the
//! step that applies it ([`Vertical::on_aiding`]), and answers [`Vertical::solution`] at each
//! ESG step; `paired` says whether the IMU sample of the step's `t_ns` was among those given
//! (if not, the step goes on with the last vertical and the attitude carries `IMU_STALE`).
//!
//! ```
//! use ssgc_service::core::inputs::EsgInput;
//! use ssgc_service::pipeline::vertical::Vertical;
//! # use esg_model::frames::Vec3;
//!
//! let mut v = Vertical::Given { sigma: 30f64.to_radians() / 3600.0 };
//! let esg = EsgInput {
//!     t_ns: 1, h1_pickoff: Vec3::from_array([0.0, 0.0, 1.0]), case_angle: 0.0,
//!     mount_azimuth: 0.0, mount_tilt: 0.0, roll: 0.01, pitch: -0.02,
//!     specific_force: Vec3::from_array([0.0, 0.0, -9.8]),
//! };
//! let s = v.solution(&esg, false);
//! assert_eq!((s.roll, s.pitch), (0.01, -0.02));
//! assert_eq!(s.sigma_roll, s.sigma_pitch);
//! ```

use bus_schema::VerticalSource;
use nalgebra::Matrix2;

use crate::core::inputs::{AidingInput, EsgInput, ImuInput, VerticalSolution};
use crate::core::vertical::model::PSI;
use crate::core::vertical::ImuVertical;
use crate::files::ServiceConfig;
use esg_model::earth::G0;

/// The vertical of the working steps.
#[derive(Debug, Clone)]
pub enum Vertical {
    /// Roll and pitch of the ESG sample, with a white 1σ `sigma`, rad (the paper's set-up).
    Given {
        /// 1σ of roll and of pitch, rad.
        sigma: f64,
    },
    /// The IMU vertical filter (docs/vertical.md §4, §9), with `[imu] grade = "mems" | "fog"`.
    Imu(Box<ImuVertical>),
}

impl Vertical {
    /// The vertical `config` asks for.
    pub fn from_config(config: &ServiceConfig) -> Self {
        match config.imu.vertical_config() {
            // Latitude and height until the first aiding position, which `on_aiding` sets.
            Some(cfg) => Vertical::Imu(Box::new(ImuVertical::new(cfg, 0.0, 0.0))),
            None => Vertical::Given {
                sigma: (config.noise.roll_pitch_noise_arcsec / 3600.0).to_radians(),
            },
        }
    }

    /// Where roll and pitch come from.
    pub fn source(&self) -> VerticalSource {
        match self {
            Vertical::Given { .. } => VerticalSource::Given,
            Vertical::Imu(_) => VerticalSource::Imu,
        }
    }

    /// An accepted IMU sample, in time order, before the ESG step of its `t_ns` (or, with no
    /// such step, before the next one).
    #[inline]
    pub fn on_imu(&mut self, imu: &ImuInput) {
        match self {
            Vertical::Given { .. } => {
                let _ = imu;
            }
            Vertical::Imu(v) => v.on_imu(imu),
        }
    }

    /// An aiding message, at the step that hands it to the core.
    #[inline]
    pub fn on_aiding(&mut self, aiding: &AidingInput) {
        match self {
            Vertical::Given { .. } => {
                let _ = aiding;
            }
            Vertical::Imu(v) => v.on_aiding(aiding),
        }
    }

    /// The vertical at the ESG step `esg`; `paired`: the IMU sample of `esg.t_ns` was given.
    #[inline]
    pub fn solution(&mut self, esg: &EsgInput, paired: bool) -> VerticalSolution {
        match self {
            Vertical::Given { sigma } => {
                let _ = paired;
                VerticalSolution {
                    roll: esg.roll,
                    pitch: esg.pitch,
                    sigma_roll: *sigma,
                    sigma_pitch: *sigma,
                }
            }
            // A step without its IMU sample keeps the filter's last attitude.
            Vertical::Imu(v) => v.solution(esg),
        }
    }

    /// The covariance of the tilt error that stays correlated for hours, geographic axes
    /// (ε_E, ε_N): the tilt block of the IMU vertical's P, its accelerometer biases included,
    /// rad², for the ESG filter's consider state (docs/vertical.md §6). `None` for the given
    /// vertical (white) and while leveling.
    pub fn correlated_covariance(&self) -> Option<Matrix2<f64>> {
        match self {
            Vertical::Imu(v) if v.filter().is_leveled() => Some(
                v.filter()
                    .covariance()
                    .fixed_view::<2, 2>(PSI, PSI)
                    .into_owned(),
            ),
            _ => None,
        }
    }

    /// The strapdown heading of the IMU vertical, rad, at which [`Vertical::correlated_covariance`]
    /// holds; NaN for the given vertical.
    pub fn heading(&self) -> f64 {
        match self {
            Vertical::Imu(v) => v.filter().heading(),
            Vertical::Given { .. } => f64::NAN,
        }
    }

    /// The wander of the tilt error (the accelerometer instability, b1/g): variance per axis,
    /// rad², and time constant, s; `None` for the given vertical.
    pub fn tilt_wander(&self) -> Option<(f64, f64)> {
        match self {
            Vertical::Imu(v) => {
                let e = &v.filter().config().errors;
                Some(((e.accel_instability / G0).powi(2), e.accel_tau_s))
            }
            Vertical::Given { .. } => None,
        }
    }

    /// Whether [`Vertical::on_heading`] would use a heading now (the filter's azimuth slaving
    /// runs at a sub-rate): the caller computes a deferred heading σ only then.
    #[inline]
    pub fn wants_heading(&self) -> bool {
        match self {
            Vertical::Given { .. } => false,
            Vertical::Imu(v) => v.filter().wants_heading(),
        }
    }

    /// The triad's heading and σ after a step that solved one (not degraded); `sigma_state`:
    /// the part of σ from the ESG filter's state (the carried heading's bound, docs/vertical.md
    /// §11).
    #[inline]
    pub fn on_heading(&mut self, heading: f64, sigma: f64, sigma_state: f64) {
        match self {
            Vertical::Given { .. } => {
                let _ = (heading, sigma, sigma_state);
            }
            Vertical::Imu(v) => v.on_heading_split(heading, sigma, sigma_state),
        }
    }

    /// The heading the IMU's gyros carry and its σ, rad, where the triad carries none
    /// (docs/vertical.md §11); `None` with the given vertical, before leveling, before the
    /// IMU's azimuth was aided, or beyond `CARRIED_SIGMA_LIMIT`.
    #[inline]
    pub fn carried_heading(&mut self) -> Option<(f64, f64)> {
        match self {
            Vertical::Given { .. } => None,
            Vertical::Imu(v) => v.carried_heading(),
        }
    }

    /// [`Vertical::carried_heading`] without its σ (cheap: for every step's drift mapping).
    #[inline]
    pub fn carried_heading_angle(&self) -> Option<f64> {
        match self {
            Vertical::Given { .. } => None,
            Vertical::Imu(v) => v.carried_heading_angle(),
        }
    }
}
