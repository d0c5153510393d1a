//! What the service starts from: the config file, the calibration file as the core's a-priori
//! values, the start mode and the checkpoint to resume from. Everything here runs before the
//! first log line, so that a bad file gives exactly one line on stderr.
//!
//! ```
//! use ssgc_service::shell::cli::Cli;
//! use ssgc_service::shell::startup::Startup;
//!
//! let cli = Cli::parse_from_args(["ssgc-service"]).unwrap();
//! let startup = Startup::load(&cli).unwrap();
//! assert!(startup.resume.is_none());
//! ```

use std::path::PathBuf;

use crate::core::estimator::{Prior, StartMode};
use crate::files::checkpoint::{Checkpoint, CheckpointError};
use crate::files::{Calibration, CalibrationError, ConfigError, ServiceConfig};
use crate::pipeline::settings::prior_from_calibration;
use crate::shell::cli::Cli;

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
        self.config.filter.start_mode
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
