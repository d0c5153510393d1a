//! The command line of `ssgc-lab`, the lab commands of `ssgc` (ARCHITECTURE.md, "Command
//! line", *contract*); `ssgc` runs `ssgc-lab <command> …` for them.
//!
//! ```text
//! ssgc up [--scenario FILE.toml] [--speed N]
//! ssgc experiment --scenario FILE.toml --out DIR [--speed max] [--in-process] [--record]
//!     [--aiding-via bus|nmea]
//! ssgc experiment --replay FILE.mcap --out DIR [--in-process] [--scenario FILE.toml]
//! ssgc analyze --scenario FILE.toml --out DIR  (summary.json and figures again)
//! ssgc analyze --recording FILE.mcap --out DIR
//! ssgc montecarlo --scenario FILE.toml --runs N --out DIR [--threads T]
//! ```

use std::path::PathBuf;

use clap::{Parser, Subcommand};

/// The lab commands of ssgc: demonstration, experiments and their evaluation.
#[derive(Debug, Parser)]
#[command(name = "ssgc-lab", bin_name = "ssgc", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// One subcommand.
#[derive(Debug, Subcommand)]
pub enum Command {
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
        /// Scenario file (with --replay: derive the service's inputs from it instead of
        /// taking those the recording holds).
        #[arg(long, value_name = "FILE.toml", required_unless_present = "replay")]
        scenario: Option<PathBuf>,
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
        #[arg(long, conflicts_with = "replay")]
        seed: Option<u64>,
        /// Also record the run into DIR/run.mcap (inputs, truth, attitude; the service's
        /// inputs and the scenario attached), for `--replay` and `ssgc analyze --recording`.
        #[arg(long)]
        record: bool,
        /// Run the service on a recording (of `--record`, `ssgc record` or `ssgc import`)
        /// instead of the simulator; truth.csv from the recorded truth.
        #[arg(long, value_name = "FILE.mcap", conflicts_with = "record")]
        replay: Option<PathBuf>,
        /// The aiding's path: the simulator on ssgc/aiding, or NMEA over UDP through
        /// ssgc-nmea in (needs a finite --speed).
        #[arg(
            long,
            value_enum,
            default_value_t = crate::nmea_aiding::AidingVia::Bus,
            conflicts_with = "replay"
        )]
        aiding_via: crate::nmea_aiding::AidingVia,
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
    /// Redo summary.json and the figures from an experiment's truth.csv and estimate.csv,
    /// or evaluate a recording's attitude (against its truth where it holds one).
    Analyze {
        /// The scenario file of the experiment.
        #[arg(
            long,
            value_name = "FILE.toml",
            required_unless_present = "recording",
            conflicts_with = "recording"
        )]
        scenario: Option<PathBuf>,
        /// A recording to evaluate instead (writes truth.csv, attitude.csv, summary.json and
        /// the heading figure into DIR).
        #[arg(long, value_name = "FILE.mcap")]
        recording: Option<PathBuf>,
        /// The experiment's output directory.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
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
        let cli = Cli::try_parse_from(["ssgc-lab", "up", "--speed", "20"]).unwrap();
        assert!(matches!(cli.command, Command::Up { scenario: None, .. }));
        assert!(Cli::try_parse_from(["ssgc-lab", "experiment", "--out", "x"]).is_err());
        assert!(Cli::try_parse_from(["ssgc-lab", "heading"]).is_err());
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}
