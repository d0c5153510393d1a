//! The filter tuning and its defaults.

use crate::core::ekf::ProcessNoise;
use esg_model::earth::{ARCMIN, ARCSEC};
use serde::{Deserialize, Serialize};

/// Filter settings: process noise, measurement noise, gating, iterated update.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FilterTuning {
    /// Continuous process noise.
    pub process: ProcessNoise,
    /// Pickoff noise 1σ per axis, rad.
    pub pickoff_sigma: f64,
    /// IMU roll/pitch noise 1σ, rad.
    pub roll_pitch_sigma: f64,
    /// Position 1σ, m, overriding the aiding's own σ when set.
    pub position_sigma_m: Option<f64>,
    /// Reference heading 1σ, rad, overriding the aiding's own σ when set.
    pub ref_heading_sigma: Option<f64>,
    /// χ² gate probability.
    pub gate_probability: f64,
    /// Iterate the update (Gauss–Newton) while the spin-axis σ exceeds this, rad.
    pub iterate_above_sigma: f64,
    /// Iterations of the iterated update (1: the plain EKF update).
    pub max_iterations: u32,
    /// After a correction-mode start (or a re-opened P in correction), updates correct ĥ1
    /// only and *consider* the parameters (Schmidt: zero gain rows, covariance and
    /// correlations still updated, the Joseph form holds for any gain) until the spin-axis σ
    /// first falls below this, rad. A coarse start would otherwise let the first hour's
    /// spin-axis errors drag δ, C_ENH and k1N by several σ (docs/filter-tuning.md). Not in
    /// calibration: there the spin-axis σ is held up by the drift σ the update must learn.
    pub consider_parameters_above_sigma: f64,
    /// The heading is degraded when 1 − G_K (≈ cos² of the spin axis's elevation in the
    /// level frame) is below this: cos² 85° by default, the §4 latitude limit.
    pub min_triad_conditioning: f64,
    /// Below this 1 − G_K the drift is mapped (9) with the held mean heading instead of the
    /// fixed point: there the heading error from ĥ1's error, amplified by 1/cos of the spin
    /// axis's elevation, would feed back into the drift (cos² 80° by default).
    pub map_min_conditioning: f64,
    /// Consecutive gated innovations after which the covariance is re-opened (lockout
    /// recovery); 0 never.
    pub recover_after_gated: u32,
}

impl Default for FilterTuning {
    fn default() -> Self {
        Self {
            process: ProcessNoise {
                spin_axis: (0.1 * ARCSEC).powi(2) / 3600.0,
                coefficients: 1e-8 / 3600.0,
                misalignment: 0.0,
                c_enh: 0.0,
            },
            pickoff_sigma: 15.0 * ARCSEC,
            roll_pitch_sigma: 30.0 * ARCSEC,
            position_sigma_m: None,
            ref_heading_sigma: None,
            gate_probability: 0.9999,
            iterate_above_sigma: 10.0 * ARCMIN,
            // The plain update: with the azimuth fed back about the vertical a coarse start is
            // consistent, iterating it is not (docs/filter-tuning.md).
            max_iterations: 1,
            // Off: not needed once the azimuth is fed back about the vertical.
            consider_parameters_above_sigma: f64::INFINITY,
            min_triad_conditioning: DEFAULT_MIN_TRIAD_CONDITIONING,
            map_min_conditioning: DEFAULT_MAP_MIN_CONDITIONING,
            recover_after_gated: 60,
        }
    }
}

/// cos² 85°: the triad conditioning at the §4 latitude limit for a polar spin axis.
pub const DEFAULT_MIN_TRIAD_CONDITIONING: f64 = 0.007_596_123_493_895_97;

/// cos² 80°.
pub const DEFAULT_MAP_MIN_CONDITIONING: f64 = 0.030_153_689_607_045_8;
