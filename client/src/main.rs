//! `ssgc`: parses the command line, runs a command of the bus or hands a delegated one to its
//! executable, and turns an error into one line `ssgc: …` on stderr and the exit code of
//! [`ssgc_client::exit`].

use std::process::ExitCode;

use bus_schema::{ControlCommand, Mode};
use ssgc_client::cli::{self, Command, ModeArg, Parsed};
use ssgc_client::exit::finish;
use ssgc_client::{control, dispatch, heading, status, watch};

fn main() -> ExitCode {
    let command = match cli::parse_from(std::env::args_os()) {
        Ok(Parsed::Own(command)) => command,
        Ok(Parsed::Delegate {
            command,
            listed,
            program,
            args,
        }) => {
            let error = dispatch::run(&command, listed, &program, &args);
            return finish::<dispatch::DispatchError>(Err(error));
        }
        Err(e) => return cli::report_usage_error(&e, "ssgc --help"),
    };
    cli::init_tracing();
    match command {
        Command::Heading { json } => finish(heading::run(json)),
        Command::Watch { json } => finish(watch::run(json)),
        Command::Status { json } => finish(status::run(json)),
        Command::Mode { mode } => finish(control::run(ControlCommand::SetMode(match mode {
            ModeArg::Calibration => Mode::Calibration,
            ModeArg::Correction => Mode::Correction,
        }))),
        Command::SaveCalibration => finish(control::run(ControlCommand::SaveCalibration)),
        Command::Reset => finish(control::run(ControlCommand::ResetFilter)),
    }
}
