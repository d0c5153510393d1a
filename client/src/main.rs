//! `ssgc`: parses the command line, runs the command, and turns its error into one line
//! `ssgc: …` on stderr and the exit code of [`ssgc_client::exit`].

use std::io::IsTerminal as _;
use std::process::ExitCode;

use bus_schema::{ControlCommand, Mode};
use clap::Parser as _;
use ssgc_client::cli::{Cli, Command, ModeArg};
use ssgc_client::exit::{self, Failure};
use ssgc_client::{control, experiment, heading, montecarlo, status, up, watch};

fn finish<E: Failure>(result: Result<u8, E>) -> ExitCode {
    match result {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("ssgc: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// clap's multi-line usage errors as one line; help and version as clap prints them.
fn parse() -> Result<Cli, ExitCode> {
    Cli::try_parse().map_err(|e| {
        use clap::error::ErrorKind;
        if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
            eprintln!("ssgc: a command is required (see ssgc --help)");
            return ExitCode::from(exit::FAILURE);
        }
        let rendered = e.render().to_string();
        let first = rendered
            .lines()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("invalid command line");
        let first = first.strip_prefix("error: ").unwrap_or(first);
        eprintln!("ssgc: {first} (see ssgc --help)");
        ExitCode::from(exit::FAILURE)
    })
}

fn main() -> ExitCode {
    let cli = match parse() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .init();
    match cli.command {
        Command::Heading { json } => finish(heading::run(json)),
        Command::Watch => finish(watch::run()),
        Command::Status { json } => finish(status::run(json)),
        Command::Mode { mode } => finish(control::run(ControlCommand::SetMode(match mode {
            ModeArg::Calibration => Mode::Calibration,
            ModeArg::Correction => Mode::Correction,
        }))),
        Command::SaveCalibration => finish(control::run(ControlCommand::SaveCalibration)),
        Command::Reset => finish(control::run(ControlCommand::ResetFilter)),
        Command::Up { scenario, speed } => finish(up::run(scenario.as_deref(), &speed)),
        Command::Experiment {
            scenario,
            out,
            speed,
            in_process,
            seed,
        } => finish(experiment::run(&scenario, &out, &speed, in_process, seed)),
        Command::Montecarlo {
            scenario,
            runs,
            out,
            threads,
            first_seed,
            epoch_s,
            skip_h,
            duration_h,
            initial_errors,
        } => {
            let defaults = montecarlo::Options::default();
            let options = montecarlo::Options {
                runs,
                first_seed,
                threads: threads.unwrap_or(defaults.threads),
                grid_s: epoch_s,
                skip_h,
                duration_h,
                initial_errors,
                progress: std::io::stderr().is_terminal(),
            };
            finish(montecarlo::run(&scenario, &out, &options))
        }
        Command::Analyze { scenario, out } => {
            finish(experiment::run_analysis_only(&scenario, &out))
        }
    }
}
