//! The command line (ARCHITECTURE.md, *contract*):
//! `ssgc-service [--config FILE.toml] [--calibration FILE] [--estimate-csv PATH] [--checkpoint PATH]`.
//!
//! ```text
//! ssgc-service                                     # defaults, a-priori values of Prior::default()
//! ssgc-service --config service.toml --calibration bench.toml --estimate-csv estimate.csv
//! ```
//!
//! ```
//! use ssgc_service::shell::cli::{Cli, CliError};
//!
//! let cli = Cli::parse_from_args(["ssgc-service", "--calibration", "cal.toml"]).unwrap();
//! assert_eq!(cli.calibration_out().to_str(), Some("cal.toml"));
//! match Cli::parse_from_args(["ssgc-service", "--help"]) {
//!     Err(CliError::Print(text)) => assert!(text.contains("--estimate-csv")),
//!     other => panic!("{other:?}"),
//! }
//! ```

use std::path::{Path, PathBuf};

use clap::Parser;

/// Where "save calibration" writes when no `--calibration` was given (working directory).
pub const DEFAULT_CALIBRATION_OUT: &str = "calibration.toml";

/// `ssgc-service`: the gyrocompass estimation service on the SSGC bus.
///
/// Subscribes ssgc/esg and ssgc/aiding, publishes ssgc/attitude and ssgc/status, serves
/// ssgc/control. Stops cleanly on SIGINT/SIGTERM.
#[derive(Debug, Clone, PartialEq, Parser)]
#[command(name = "ssgc-service", version, about)]
pub struct Cli {
    /// Service config (TOML); default: every key at its default.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Calibration file with the a-priori values and their σ; "save calibration" writes it
    /// back. Without it: the built-in a-priori values, saved to ./calibration.toml.
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<PathBuf>,
    /// Writes the estimate at each applied aiding message to this CSV file.
    #[arg(long, value_name = "PATH")]
    pub estimate_csv: Option<PathBuf>,
    /// Checkpoint file: resumed from when it exists and is valid (else the run starts from the
    /// calibration file and creates it); written every runtime.checkpoint_interval_s of sample
    /// time and at clean shutdown.
    #[arg(long, value_name = "PATH")]
    pub checkpoint: Option<PathBuf>,
}

/// Why the command line gives no run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CliError {
    /// `--help` or `--version`: print the text to stdout and exit 0.
    #[error("{0}")]
    Print(String),
    /// An unknown option, a missing value…: one line (clap's first line, without its usage
    /// block and tips) for stderr, exit 2.
    #[error("{0} (see --help)")]
    Usage(String),
}

impl Cli {
    /// Parses the process arguments.
    pub fn from_env() -> Result<Cli, CliError> {
        Self::parse_from_args(std::env::args_os())
    }

    /// Parses `args` (the first one is the program name).
    pub fn parse_from_args<I, T>(args: I) -> Result<Cli, CliError>
    where
        I: IntoIterator<Item = T>,
        T: Into<std::ffi::OsString> + Clone,
    {
        Cli::try_parse_from(args).map_err(|e| {
            use clap::error::ErrorKind;
            let text = e.render().to_string();
            match e.kind() {
                ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => CliError::Print(text),
                _ => {
                    let first = text.lines().next().unwrap_or("invalid arguments");
                    CliError::Usage(first.trim_start_matches("error: ").to_owned())
                }
            }
        })
    }

    /// The file "save calibration" writes: `--calibration`, else [`DEFAULT_CALIBRATION_OUT`].
    pub fn calibration_out(&self) -> &Path {
        self.calibration
            .as_deref()
            .unwrap_or(Path::new(DEFAULT_CALIBRATION_OUT))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clap_definition_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }

    #[test]
    fn usage_errors_are_one_line() {
        for args in [
            &["ssgc-service", "--unknown"][..],
            &["ssgc-service", "--config"],
            &["ssgc-service", "positional"],
        ] {
            match Cli::parse_from_args(args) {
                Err(e @ CliError::Usage(_)) => {
                    let line = e.to_string();
                    assert!(!line.contains('\n'), "{line}");
                    assert!(!line.starts_with("error:"), "{line}");
                }
                other => panic!("{args:?}: {other:?}"),
            }
        }
        let cli = Cli::parse_from_args(["ssgc-service"]).unwrap();
        assert_eq!(cli.calibration_out(), Path::new("calibration.toml"));
    }
}
