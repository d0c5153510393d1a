//! `ssgc-lab`: the lab commands of `ssgc` (which runs this executable for them). Parses the
//! command line, runs the command, and turns its error into one line `ssgc: …` on stderr and
//! the exit code of [`ssgc_lab::exit`].

use std::io::IsTerminal as _;
use std::process::ExitCode;

use clap::{CommandFactory as _, Parser as _};
use ssgc_client::cli::{init_tracing, report_usage_error};
use ssgc_lab::cli::{Cli, Command};
use ssgc_lab::exit::finish;
use ssgc_lab::{experiment, montecarlo, up};

/// `ssgc experiment --help` after a usage error of `experiment`, else `ssgc --help`.
fn help_hint() -> String {
    let command = Cli::command();
    std::env::args()
        .nth(1)
        .filter(|name| command.find_subcommand(name).is_some())
        .map_or_else(
            || "ssgc --help".to_owned(),
            |name| format!("ssgc {name} --help"),
        )
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return report_usage_error(&e, &help_hint()),
    };
    init_tracing();
    match cli.command {
        Command::Up { scenario, speed } => finish(up::run(scenario.as_deref(), &speed)),
        Command::Experiment {
            scenario,
            out,
            speed,
            in_process,
            seed,
            record,
            replay,
            aiding_via,
        } => {
            let variant = experiment::Variant {
                in_process,
                seed,
                record,
                replay: replay.as_deref(),
                aiding_via,
            };
            finish(experiment::run(scenario.as_deref(), &out, &speed, variant))
        }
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
        Command::Analyze {
            scenario,
            recording,
            out,
        } => match (scenario, recording) {
            (_, Some(file)) => finish(experiment::run_recording_analysis(&file, &out)),
            (Some(scenario), None) => finish(experiment::run_analysis_only(&scenario, &out)),
            (None, None) => finish(Err(experiment::ExperimentError::NoScenario)),
        },
    }
}
