//! `ssgc-bench`: benchmark programs of issue 4 (results in BENCHMARKS.md).
//!
//! | module | holds |
//! |---|---|
//! | [`cli`] | the command line |
//! | [`latency`] | `latency`: the patterns × pipelines loop |
//! | [`driver`] | publish in a pattern, busy-poll replies, HDR histogram, lost samples |
//! | [`transport`] | what a pipeline offers the driver |
//! | [`ours`] | ssgc-service with a wait strategy (the real pipeline) |
//! | [`iox2_pair`] | baselines (a) floor and (b) event over bare iceoryx2, and their relay |
//! | [`uds_pair`] | baseline (c) Unix socket + bincode, and its relay |
//! | [`samples`] | the recorded simulator steps as bus payloads |
//! | [`peer`], [`cpu`], [`pace`] | second processes, their CPU use, absolute sleeps |
//! | [`quiet`] | waiting for (and noticing) compilers on the shared machine |
//! | [`report`] | tables, ratios against the targets, machine facts |
//! | [`listen`] | `listen`: latency seen by an event-driven client of a running pipeline |
//! | [`throughput`] | `throughput`: lockstep over the bus and in-process |
//! | [`stalls`] | `stalls`: the machine's own CPU stalls and timer lateness |
//!
//! ```text
//! ssgc-bench latency [--samples 20000] [--patterns 100,1000,max] [--json FILE]
//! ssgc-bench throughput [--scenario scenarios/paper-fig3-calibration.toml] [--json FILE]
//! ssgc-bench stalls [--seconds 10] [--json FILE]
//! ```

mod cli;
mod cpu;
mod driver;
mod error;
mod iox2_pair;
mod latency;
mod listen;
mod ours;
mod pace;
mod peer;
mod quiet;
mod report;
mod samples;
mod stalls;
mod throughput;
mod transport;
mod uds_pair;

use std::io::IsTerminal as _;
use std::process::ExitCode;

use clap::Parser as _;

use crate::cli::{Cli, Command};

/// clap's multi-line usage errors as one line; help and version as clap prints them.
fn parse() -> Result<Cli, ExitCode> {
    Cli::try_parse().map_err(|e| {
        use clap::error::ErrorKind;
        if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
            eprintln!("ssgc-bench: a command is required (see ssgc-bench --help)");
            return ExitCode::from(2);
        }
        let rendered = e.render().to_string();
        let first = rendered
            .lines()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("invalid command line");
        let first = first.strip_prefix("error: ").unwrap_or(first);
        eprintln!("ssgc-bench: {first} (see ssgc-bench --help)");
        ExitCode::from(2)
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
    let result = match &cli.command {
        Command::Latency(args) => latency::run(args),
        Command::Throughput(args) => throughput::run(args),
        Command::Stalls {
            seconds,
            scenario,
            json,
        } => stalls::run(*seconds, scenario, json.as_deref()),
        Command::Listen { seconds, json } => listen::run(*seconds, json.as_deref()),
        Command::RelayIox2 { busy } => iox2_pair::relay(*busy),
        Command::RelayUds { socket } => uds_pair::relay(socket),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ssgc-bench: {e}");
            ExitCode::FAILURE
        }
    }
}
