//! The command line of `ssgc` (ARCHITECTURE.md, "Command line", *contract*).
//!
//! ```text
//! ssgc heading [--json]                 exit 0 ok · 2 no service · 3 not valid or stale
//! ssgc watch
//! ssgc status [--json]
//! ssgc mode calibration|correction      exit 0 accepted · 1 rejected · 2 no service
//! ssgc save-calibration | reset
//! ssgc up [--scenario FILE.toml] [--speed N]
//! ssgc experiment --scenario FILE.toml --out DIR [--speed max]
//! ssgc analyze --scenario FILE.toml --out DIR  (summary.json and figures again)
//! ssgc montecarlo --scenario FILE.toml --runs N --out DIR [--threads T]
//! ```

use std::path::PathBuf;

use clap::{Parser, Subcommand, ValueEnum};

/// Client of the SSGC strapdown stabilized gyrocompass on the iceoryx2 bus.
#[derive(Debug, Parser)]
#[command(name = "ssgc", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// One subcommand.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the latest heading (exit 2: no service, 3: solution not valid or stale).
    Heading {
        /// One JSON object instead of a line of text.
        #[arg(long)]
        json: bool,
    },
    /// Print the attitude as it arrives (at most about 5 lines/s) until Ctrl-C.
    Watch,
    /// Print the service's latest status: mode, counters, cycle times, estimates.
    Status {
        /// One JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Command the service into calibration or correction mode.
    Mode {
        /// The mode to switch to.
        mode: ModeArg,
    },
    /// Make the service write its current estimates to its calibration file.
    SaveCalibration,
    /// Reset the service's filter covariance to its a-priori values (estimates and mode kept).
    Reset,
    /// Start ssgc-sim and ssgc-service and show the live heading until Ctrl-C.
    Up {
        /// Scenario file (default: the embedded scenarios/default.toml).
        #[arg(long, value_name = "FILE.toml")]
        scenario: Option<PathBuf>,
        /// Simulation speed: 1 (real time), N times faster, or max (lockstep).
        #[arg(long, default_value = "1", value_parser = parse_speed)]
        speed: String,
    },
    /// Run a scenario in lockstep and write truth.csv, estimate.csv, summary.json and plots.
    Experiment {
        /// Scenario file.
        #[arg(long, value_name = "FILE.toml")]
        scenario: PathBuf,
        /// Output directory (created if needed).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Simulation speed: max (lockstep, the default) or N times real time.
        #[arg(long, default_value = "max", value_parser = parse_speed)]
        speed: String,
        /// Run the simulator library and the estimation core in this process (no bus): the
        /// same files, faster; for long multi-seed experiments.
        #[arg(long)]
        in_process: bool,
        /// Overrides the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// N in-process runs (seeds first-seed …): error statistics, NEES and ±3σ containment.
    Montecarlo {
        /// Scenario file.
        #[arg(long, value_name = "FILE.toml")]
        scenario: PathBuf,
        /// Number of runs.
        #[arg(long, default_value_t = 50)]
        runs: u64,
        /// Output directory (created if needed).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Worker threads (default: the available cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Seed of the first run.
        #[arg(long, default_value_t = 1)]
        first_seed: u64,
        /// Epoch grid of the statistics, s.
        #[arg(long, default_value_t = 60.0)]
        epoch_s: f64,
        /// Hours at the start left out of the NEES shares, containment and RMS.
        #[arg(long, default_value_t = 1.0)]
        skip_h: f64,
        /// Overrides the scenario's duration, h.
        #[arg(long)]
        duration_h: Option<f64>,
        /// A-priori errors drawn per run from the filter's prior, or the scenario's own.
        #[arg(long, value_enum, default_value_t = crate::montecarlo::InitialErrors::Drawn)]
        initial_errors: crate::montecarlo::InitialErrors,
    },
    /// Redo summary.json and the figures from an experiment's truth.csv and estimate.csv.
    Analyze {
        /// The scenario file of the experiment.
        #[arg(long, value_name = "FILE.toml")]
        scenario: PathBuf,
        /// The experiment's output directory.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
}

/// A commandable mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    Calibration,
    Correction,
}

/// `max`, or a finite speed factor > 0, passed on to `ssgc-sim --speed` as written.
fn parse_speed(text: &str) -> Result<String, String> {
    if text == "max" {
        return Ok(text.to_owned());
    }
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(text.to_owned()),
        _ => Err(format!("expected `max` or a number > 0, got `{text}`")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_are_max_or_positive_numbers() {
        assert_eq!(parse_speed("max").as_deref(), Ok("max"));
        assert_eq!(parse_speed("20").as_deref(), Ok("20"));
        assert!(parse_speed("0").is_err());
        assert!(parse_speed("fast").is_err());
        assert!(parse_speed("inf").is_err());
    }

    #[test]
    fn the_command_line_parses() {
        let cli = Cli::try_parse_from(["ssgc", "mode", "correction"]).unwrap();
        assert!(matches!(
            cli.command,
            Command::Mode {
                mode: ModeArg::Correction
            }
        ));
        assert!(Cli::try_parse_from(["ssgc", "heading", "--bogus"]).is_err());
        assert!(Cli::try_parse_from(["ssgc", "experiment", "--out", "x"]).is_err());
        Cli::command_factory_check();
    }

    impl Cli {
        fn command_factory_check() {
            use clap::CommandFactory;
            Cli::command().debug_assert();
        }
    }
}
