//! What the service starts from: the config file, the calibration file as the core's a-priori
//! values, and the start mode. Everything here runs before the first log line, so that a bad
//! file gives exactly one line on stderr.
//!
//! ```
//! use ssgc_service::core::estimator::Prior;
//! use ssgc_service::files::{Calibration, Estimate};
//! use ssgc_service::shell::startup::{calibration_from_prior, prior_from_calibration};
//!
//! let prior = Prior { coefficients: [0.5; 12], ..Prior::default() };
//! let calibration = calibration_from_prior(&prior, 0, "test");
//! assert_eq!(prior_from_calibration(&calibration), prior);
//! ```

use std::path::PathBuf;

use crate::core::ekf::ProcessNoise;
use crate::core::estimator::{EstimateSnapshot, FilterTuning, Prior, StartMode};
use crate::files::checkpoint::{Checkpoint, CheckpointError};
use crate::files::{
    format_utc, Calibration, CalibrationError, ConfigError, Estimate, ServiceConfig,
};
use crate::shell::cli::Cli;
use esg_model::earth::{ARCMIN, ARCSEC};

/// Why the service cannot start from its command line and files.
#[derive(Debug, thiserror::Error)]
pub enum StartupError {
    /// The config file is missing, not TOML, or holds an invalid value.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The calibration file is missing, corrupt, or of another format version.
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
}

/// The settings a run starts from.
#[derive(Debug, Clone)]
pub struct Startup {
    /// The service config (defaults without `--config`).
    pub config: ServiceConfig,
    /// The a-priori values (from `--calibration`, else [`Prior::default`]).
    pub prior: Prior,
    /// Where "save calibration" writes.
    pub calibration_out: PathBuf,
    /// `--checkpoint`: where checkpoints are written.
    pub checkpoint: Option<PathBuf>,
    /// The checkpoint to resume from (the file existed and was accepted).
    pub resume: Option<Checkpoint>,
}

impl Startup {
    /// Reads the files the command line names. A checkpoint that cannot be used is not an
    /// error: it is refused with one warning line and the run starts from the calibration file.
    pub fn load(cli: &Cli) -> Result<Startup, StartupError> {
        let config = match &cli.config {
            Some(path) => ServiceConfig::load(path)?,
            None => ServiceConfig::default(),
        };
        let prior = match &cli.calibration {
            Some(path) => prior_from_calibration(&Calibration::load(path)?),
            None => Prior::default(),
        };
        Ok(Startup {
            config,
            prior,
            calibration_out: cli.calibration_out().to_path_buf(),
            checkpoint: cli.checkpoint.clone(),
            resume: cli.checkpoint.as_deref().and_then(read_checkpoint),
        })
    }

    /// The core's start mode of `filter.start_mode`.
    pub fn start_mode(&self) -> StartMode {
        core_start_mode(self.config.filter.start_mode)
    }
}

/// The checkpoint at `path` if it exists and is accepted; logs what happened.
fn read_checkpoint(path: &std::path::Path) -> Option<Checkpoint> {
    match Checkpoint::load(path, bus_schema::utc_now_ns()) {
        Ok(cp) => {
            let e = &cp.estimator;
            tracing::info!(
                "resuming from checkpoint {}: t_ns {:?}, mode {:?}, {} updates",
                path.display(),
                e.last_t_ns,
                e.mode,
                e.counters.updates
            );
            Some(cp)
        }
        Err(CheckpointError::NotFound { .. }) => {
            tracing::info!(
                "no checkpoint at {}: starting from the calibration file; it will be created",
                path.display()
            );
            None
        }
        Err(e) => {
            tracing::warn!("{e}: refused, starting from the calibration file");
            None
        }
    }
}

/// `filter.start_mode`, which is the core's [`StartMode`].
pub fn core_start_mode(mode: StartMode) -> StartMode {
    mode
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

    fn cli(args: &[&str]) -> Cli {
        let all = std::iter::once("ssgc-service").chain(args.iter().copied());
        Cli::parse_from_args(all).unwrap()
    }

    #[test]
    fn no_files_is_the_default_service() {
        let s = Startup::load(&cli(&[])).unwrap();
        assert_eq!(s.config, ServiceConfig::default());
        assert_eq!(s.prior, Prior::default());
        assert_eq!(s.start_mode(), StartMode::Auto);
    }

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

    #[test]
    fn bad_files_and_checkpoints_are_one_line_errors() {
        let dir = std::env::temp_dir().join(format!("ssgc-startup-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let corrupt = dir.join("corrupt.toml");
        std::fs::write(&corrupt, "format_version = 1\nk0 = [").unwrap();
        let corrupt = corrupt.to_str().unwrap();
        for args in [
            &["--calibration", corrupt][..],
            &["--calibration", "/nonexistent/cal.toml"],
            &["--config", corrupt],
        ] {
            let error = Startup::load(&cli(args)).unwrap_err().to_string();
            assert!(!error.contains('\n'), "{args:?}: {error}");
        }
        // A missing or corrupt checkpoint is no error: the run starts from the calibration.
        let garbage = dir.join("garbage.bin");
        std::fs::write(&garbage, b"not a checkpoint at all").unwrap();
        for path in [dir.join("absent.bin"), garbage] {
            let s = Startup::load(&cli(&["--checkpoint", path.to_str().unwrap()])).unwrap();
            assert!(s.resume.is_none());
            assert_eq!(s.checkpoint.as_deref(), Some(path.as_path()));
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
