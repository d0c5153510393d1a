//! `ssgc-service`: see [`ssgc_service::shell`]. Turns every error into one line on stderr and
//! an exit code (2: bad option or file, or another service holds a stream; 1: failure while
//! running; 0: stopped by a signal).

use std::process::ExitCode;

use ssgc_service::shell::cli::{Cli, CliError};
use ssgc_service::shell::run;

fn main() -> ExitCode {
    // Before anything else: a SIGINT/SIGTERM during start-up is then recorded and handled as
    // a clean stop (files read, checkpoint written, bus released) instead of killing us.
    let stop_pending = bus_schema::ports::capture_termination_signals();
    let cli = match Cli::from_env() {
        Ok(cli) => cli,
        Err(CliError::Print(text)) => {
            print!("{text}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("ssgc-service: {e}");
            return ExitCode::from(2);
        }
    };
    init_tracing();
    match run::run(&cli, stop_pending) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ssgc-service: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// `tracing` to stderr, filtered by `RUST_LOG` (default `info`).
fn init_tracing() {
    use std::io::IsTerminal;
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .init();
}
