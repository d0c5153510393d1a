//! What the files give the core: the config's filter tuning and start mode, and the
//! calibration file as the core's a-priori values (and back, to save the estimate).
//!
//! ```
//! use ssgc_service::core::estimator::Prior;
//! use ssgc_service::pipeline::settings::{calibration_from_prior, prior_from_calibration};
//!
//! let prior = Prior { coefficients: [0.5; 12], ..Prior::default() };
//! let calibration = calibration_from_prior(&prior, 0, "test");
//! assert_eq!(prior_from_calibration(&calibration), prior);
//! ```

use crate::core::ekf::ProcessNoise;
use crate::core::estimator::{EstimateSnapshot, Estimator, FilterTuning, Prior, StartMode};
use crate::files::{format_utc, Calibration, Estimate, ServiceConfig};
use esg_model::drift_model::HarmonicDriftModel;
use esg_model::earth::{ARCMIN, ARCSEC};

/// The core of a run: the config's filter tuning and measurement period, from `prior` in
/// `start_mode`.
pub fn new_estimator(
    config: &ServiceConfig,
    prior: Prior,
    start_mode: StartMode,
) -> Estimator<HarmonicDriftModel> {
    let mut est = Estimator::with_model(HarmonicDriftModel, prior, start_mode);
    est.set_tuning(filter_tuning(config));
    est.set_measurement_period_ns(config.measurement_period_ns());
    est
}

/// The core's filter tuning of the config's `[noise]` and `[filter]` (units of the key names
/// → rad, rad²/s, (deg/h)²/s).
pub fn filter_tuning(config: &ServiceConfig) -> FilterTuning {
    let (f, n) = (&config.filter, &config.noise);
    let per_hour = |sigma_per_sqrt_h: f64| sigma_per_sqrt_h * sigma_per_sqrt_h / 3600.0;
    FilterTuning {
        process: ProcessNoise {
            spin_axis: per_hour(f.spin_axis_noise_arcsec_per_sqrt_h * ARCSEC),
            coefficients: per_hour(f.coefficient_random_walk_deg_h_per_sqrt_h),
            misalignment: per_hour(f.misalignment_random_walk_arcsec_per_sqrt_h * ARCSEC),
            c_enh: per_hour(f.c_enh_random_walk_deg_h_per_sqrt_h),
        },
        pickoff_sigma: n.pickoff_noise_arcsec * ARCSEC,
        roll_pitch_sigma: n.roll_pitch_noise_arcsec * ARCSEC,
        position_sigma_m: n.position_noise_m,
        ref_heading_sigma: n.ref_heading_noise_arcmin.map(|arcmin| arcmin * ARCMIN),
        gate_probability: f.gate_probability,
        iterate_above_sigma: f.iterated_update_sigma_arcmin * ARCMIN,
        max_iterations: f.iterated_update_max_iterations,
        // 0 (off): every σ is below an infinite threshold, so the phase ends at once.
        consider_parameters_above_sigma: match f.consider_parameters_above_sigma_arcmin {
            s if s > 0.0 => s * ARCMIN,
            _ => f64::INFINITY,
        },
        min_triad_conditioning: f
            .heading_degraded_above_elevation_deg
            .to_radians()
            .cos()
            .powi(2),
        map_min_conditioning: f
            .drift_mapped_with_mean_heading_above_elevation_deg
            .to_radians()
            .cos()
            .powi(2),
        recover_after_gated: f.recover_after_gated,
    }
}

/// The a-priori values of a calibration file.
pub fn prior_from_calibration(calibration: &Calibration) -> Prior {
    let misalignment = calibration.misalignment();
    let c_enh = calibration.c_enh();
    Prior {
        coefficients: calibration.coefficients(),
        coefficient_sigmas: calibration.coefficient_sigmas(),
        misalignment: misalignment.value,
        misalignment_sigmas: misalignment.sigma,
        c_enh: c_enh.value,
        c_enh_sigmas: c_enh.sigma,
    }
}

/// A calibration file holding `prior`, stamped with the sample time `t_ns`.
pub fn calibration_from_prior(prior: &Prior, t_ns: u64, source: &str) -> Calibration {
    Calibration::from_arrays(
        Estimate {
            value: prior.coefficients,
            sigma: prior.coefficient_sigmas,
        },
        Estimate {
            value: prior.misalignment,
            sigma: prior.misalignment_sigmas,
        },
        Estimate {
            value: prior.c_enh,
            sigma: prior.c_enh_sigmas,
        },
        format_utc(t_ns),
        source,
    )
}

/// The estimate of a snapshot as a calibration file (the a-priori values of the next start).
pub fn calibration_from_snapshot(snap: &EstimateSnapshot, t_ns: u64, source: &str) -> Calibration {
    calibration_from_prior(&snap.as_prior(), t_ns, source)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_config_is_the_default_tuning() {
        let t = filter_tuning(&ServiceConfig::default());
        let d = FilterTuning::default();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
        assert!(close(t.process.spin_axis, d.process.spin_axis));
        assert!(close(t.process.coefficients, d.process.coefficients));
        assert_eq!((t.process.misalignment, t.process.c_enh), (0.0, 0.0));
        assert!(close(t.pickoff_sigma, d.pickoff_sigma));
        assert!(close(t.roll_pitch_sigma, d.roll_pitch_sigma));
        assert!(close(t.iterate_above_sigma, d.iterate_above_sigma));
        assert_eq!(
            (
                t.position_sigma_m,
                t.ref_heading_sigma,
                t.gate_probability,
                t.max_iterations
            ),
            (
                d.position_sigma_m,
                d.ref_heading_sigma,
                d.gate_probability,
                d.max_iterations
            )
        );
    }
}
