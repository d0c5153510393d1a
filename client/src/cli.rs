//! The command line of `ssgc` (ARCHITECTURE.md, "Command line", *contract*).
//!
//! ```text
//! ssgc heading [--json]                 exit 0 ok · 2 no service · 3 not valid or stale
//! ssgc watch [--json]
//! ssgc status [--json]
//! ssgc mode calibration|correction      exit 0 accepted · 1 rejected · 2 no service
//! ssgc save-calibration | reset
//! ssgc up | experiment | analyze | montecarlo …   run by ssgc-lab
//! ssgc <name> …                                   run by an executable ssgc-<name>
//! ```
//!
//! The commands of the bus are parsed here; any other subcommand is run by another executable
//! ([`crate::dispatch`]), as cargo and git do: the lab commands ([`DELEGATED`]) by `ssgc-lab`,
//! any other `name` by `ssgc-name`.
//!
//! ```
//! use ssgc_client::cli::{parse_from, Parsed};
//!
//! let Parsed::Delegate { program, args, .. } = parse_from(["ssgc", "up", "--speed", "20"]).unwrap()
//! else { panic!() };
//! assert_eq!((program.as_str(), args.len()), ("ssgc-lab", 3));
//! let Parsed::Delegate { program, args, .. } = parse_from(["ssgc", "record", "-o", "x"]).unwrap()
//! else { panic!() };
//! assert_eq!((program.as_str(), args.len()), ("ssgc-record", 2));
//! ```

use std::ffi::OsString;
use std::io::IsTerminal as _;
use std::process::ExitCode;

use clap::{
    Arg, ArgAction, CommandFactory as _, FromArgMatches as _, Parser, Subcommand, ValueEnum,
};

use crate::exit;

/// Client of the SSGC strapdown stabilized gyrocompass on the iceoryx2 bus.
#[derive(Debug, Parser)]
#[command(name = "ssgc", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// One subcommand of the bus.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the latest heading (exit 2: no service, 3: solution not valid or stale).
    Heading {
        /// One JSON object instead of a line of text.
        #[arg(long)]
        json: bool,
    },
    /// Print the attitude as it arrives (at most about 5 lines/s) until Ctrl-C.
    Watch {
        /// One JSON object a line instead of text.
        #[arg(long)]
        json: bool,
    },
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
}

/// A commandable mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    Calibration,
    Correction,
}

/// A subcommand that another executable runs, listed in `ssgc --help`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Delegated {
    /// The subcommand.
    pub name: &'static str,
    /// The executable that runs it.
    pub program: &'static str,
    /// Whether the executable gets the subcommand's name as its first argument (`ssgc-lab up`)
    /// or only the arguments after it (an executable of its own, `ssgc-<name>`).
    pub pass_name: bool,
    /// Its line in `ssgc --help`.
    pub about: &'static str,
}

const fn lab(name: &'static str, about: &'static str) -> Delegated {
    Delegated {
        name,
        program: "ssgc-lab",
        pass_name: true,
        about,
    }
}

/// The subcommands run by other executables (their options: `ssgc <name> --help`).
pub const DELEGATED: [Delegated; 4] = [
    lab(
        "up",
        "Start ssgc-sim and ssgc-service and show the live heading until Ctrl-C (ssgc-lab)",
    ),
    lab(
        "experiment",
        "Run a scenario in lockstep: truth.csv, estimate.csv, summary.json, plots (ssgc-lab)",
    ),
    lab(
        "analyze",
        "Redo summary.json and the figures of an experiment from its CSVs (ssgc-lab)",
    ),
    lab(
        "montecarlo",
        "N seeded in-process runs: error statistics, NEES, ±3σ containment (ssgc-lab)",
    ),
];

/// The id of a delegated subcommand's arguments.
const ARGS: &str = "args";

/// The parsed command line.
#[derive(Debug)]
pub enum Parsed {
    /// A command of the bus, run here.
    Own(Command),
    /// Run `program args…` instead ([`crate::dispatch::run`]).
    Delegate {
        /// The subcommand.
        command: String,
        /// Whether it is one of [`DELEGATED`] (else any name, for an `ssgc-<name>`).
        listed: bool,
        /// The executable's name (`ssgc-lab`, `ssgc-<name>`).
        program: String,
        /// Its arguments.
        args: Vec<OsString>,
    },
}

/// The clap command: [`Cli`], the [`DELEGATED`] subcommands (their arguments passed through
/// untouched, `--help` included) and any other name as an external subcommand.
pub fn command() -> clap::Command {
    DELEGATED.iter().fold(
        Cli::command().allow_external_subcommands(true),
        |command, d| {
            command.subcommand(
                clap::Command::new(d.name)
                    .about(d.about)
                    .disable_help_flag(true)
                    .arg(
                        Arg::new(ARGS)
                            .action(ArgAction::Append)
                            .num_args(0..)
                            .trailing_var_arg(true)
                            .allow_hyphen_values(true)
                            .value_parser(clap::value_parser!(OsString)),
                    ),
            )
        },
    )
}

/// Parses `args` (the program name first).
pub fn parse_from<I, T>(args: I) -> Result<Parsed, clap::Error>
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let args: Vec<OsString> = args.into_iter().map(Into::into).collect();
    // `ssgc help experiment`: the delegated executable's help, not the stub's.
    if let [_, help, name, ..] = args.as_slice() {
        if let Some(d) = (help == "help")
            .then(|| DELEGATED.iter().find(|d| name == d.name))
            .flatten()
        {
            return Ok(delegate(d, vec!["--help".into()]));
        }
    }
    let matches = command().try_get_matches_from(&args)?;
    if let Some((name, sub)) = matches.subcommand() {
        if let Some(d) = DELEGATED.iter().find(|d| d.name == name) {
            let rest = sub
                .get_many::<OsString>(ARGS)
                .into_iter()
                .flatten()
                .cloned()
                .collect();
            return Ok(delegate(d, rest));
        }
        if Cli::command().find_subcommand(name).is_none() {
            let rest = sub
                .get_many::<OsString>("")
                .into_iter()
                .flatten()
                .cloned()
                .collect();
            return Ok(Parsed::Delegate {
                command: name.to_owned(),
                listed: false,
                program: format!("ssgc-{name}"),
                args: rest,
            });
        }
    }
    Ok(Parsed::Own(Cli::from_arg_matches(&matches)?.command))
}

fn delegate(d: &Delegated, rest: Vec<OsString>) -> Parsed {
    let mut args = Vec::with_capacity(rest.len() + 1);
    if d.pass_name {
        args.push(OsString::from(d.name));
    }
    args.extend(rest);
    Parsed::Delegate {
        command: d.name.to_owned(),
        listed: true,
        program: d.program.to_owned(),
        args,
    }
}

/// A clap error as `ssgc` reports it: help and version printed as clap does (exit 0), a usage
/// error as one line `ssgc: … (see HINT)` (exit 1).
pub fn report_usage_error(e: &clap::Error, hint: &str) -> ExitCode {
    use clap::error::ErrorKind;
    if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
        let _ = e.print();
        return ExitCode::SUCCESS;
    }
    if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
        eprintln!("ssgc: a command is required (see {hint})");
        return ExitCode::from(exit::FAILURE);
    }
    let rendered = e.render().to_string();
    let first = rendered
        .lines()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("invalid command line");
    let first = first.strip_prefix("error: ").unwrap_or(first);
    eprintln!("ssgc: {first} (see {hint})");
    ExitCode::from(exit::FAILURE)
}

/// Logs to stderr, filtered by `RUST_LOG` (default `info`), in colour on a terminal only.
pub fn init_tracing() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .init();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn own(args: &[&str]) -> Command {
        match parse_from(args.iter().copied()).unwrap() {
            Parsed::Own(c) => c,
            other => panic!("{other:?}"),
        }
    }

    fn delegated(args: &[&str]) -> (String, Vec<String>) {
        match parse_from(args.iter().copied()).unwrap() {
            Parsed::Delegate { program, args, .. } => (
                program,
                args.iter()
                    .map(|a| a.to_string_lossy().into_owned())
                    .collect(),
            ),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_commands_of_the_bus_parse_here() {
        assert!(matches!(
            own(&["ssgc", "mode", "correction"]),
            Command::Mode {
                mode: ModeArg::Correction
            }
        ));
        assert!(matches!(
            own(&["ssgc", "watch", "--json"]),
            Command::Watch { json: true }
        ));
        assert!(parse_from(["ssgc", "heading", "--bogus"]).is_err());
        assert!(parse_from(["ssgc", "mode", "sideways"]).is_err());
        command().debug_assert();
    }

    #[test]
    fn lab_commands_go_to_ssgc_lab_with_their_arguments_untouched() {
        let (program, args) = delegated(&["ssgc", "experiment", "--out", "x", "--help"]);
        assert_eq!(program, "ssgc-lab");
        assert_eq!(args, ["experiment", "--out", "x", "--help"]);
        assert_eq!(delegated(&["ssgc", "up"]).1, ["up"]);
        assert_eq!(
            delegated(&["ssgc", "help", "montecarlo"]).1,
            ["montecarlo", "--help"]
        );
    }

    #[test]
    fn any_other_name_goes_to_its_own_executable() {
        let (program, args) = delegated(&["ssgc", "replay", "--speed", "2", "f.rec"]);
        assert_eq!(program, "ssgc-replay");
        assert_eq!(args, ["--speed", "2", "f.rec"]);
    }

    #[test]
    fn the_help_lists_the_lab_commands_one_line_each() {
        let help = command().render_help().to_string();
        for d in DELEGATED {
            let lines: Vec<&str> = help
                .lines()
                .filter(|l| l.trim_start().starts_with(&format!("{} ", d.name)))
                .collect();
            assert_eq!(lines.len(), 1, "{}: {help}", d.name);
            assert!(lines[0].contains(d.about), "{help}");
        }
    }
}
