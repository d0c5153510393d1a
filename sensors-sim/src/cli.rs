//! The command line of `ssgc-sim` (ARCHITECTURE.md, *contract*):
//! `ssgc-sim --scenario FILE.toml [--speed 1|N|max] [--seed N] [--truth-csv PATH]`, plus
//! `--max-steps N` to cut a run short (tests, benchmarks).
//!
//! ```text
//! ssgc-sim --scenario scenarios/default.toml                 # real time
//! ssgc-sim --scenario scenarios/default.toml --speed 60      # 60 × real time
//! ssgc-sim --scenario scenarios/paper-fig3-calibration.toml --speed max --truth-csv truth.csv
//! ```

use std::path::PathBuf;

use clap::Parser;

/// How fast the simulated clock runs against CLOCK_MONOTONIC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// Paced: one working period of simulated time every `period / factor` of wall time.
    Factor(f64),
    /// Lockstep as fast as the subscribers consume, with back-pressure: no sample is lost.
    Max,
}

impl Speed {
    /// Parses `1`, `N` (a positive number, fractions allowed) or `max`.
    pub fn parse(text: &str) -> Result<Speed, String> {
        if text.eq_ignore_ascii_case("max") {
            return Ok(Speed::Max);
        }
        match text.parse::<f64>() {
            Ok(f) if f.is_finite() && f > 0.0 => Ok(Speed::Factor(f)),
            _ => Err(format!("expected a positive number or `max`, got {text:?}")),
        }
    }
}

impl std::fmt::Display for Speed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Speed::Factor(x) => write!(f, "{x}"),
            Speed::Max => f.write_str("max"),
        }
    }
}

/// `ssgc-sim`: publishes the simulated ESG, aiding and truth of a scenario on the SSGC bus.
#[derive(Debug, Parser)]
#[command(name = "ssgc-sim", version)]
pub struct Cli {
    /// Scenario file (TOML).
    #[arg(long, value_name = "FILE.toml")]
    pub scenario: PathBuf,
    /// 1 = real time, N = N times faster, max = lockstep with the subscribers.
    #[arg(long, default_value = "1", value_parser = Speed::parse, value_name = "1|N|max")]
    pub speed: Speed,
    /// Overrides the scenario's seed.
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Writes the truth at the measurement rate to this CSV file.
    #[arg(long, value_name = "PATH")]
    pub truth_csv: Option<PathBuf>,
    /// Stops after this many working steps (default: the whole scenario).
    #[arg(long, value_name = "N")]
    pub max_steps: Option<u64>,
}

/// What to do after a failed parse.
pub enum ParseOutcome {
    /// Help or version was asked for: print this text to stdout, exit 0.
    Print(String),
    /// A usage error: print this one line to stderr, exit 2.
    Usage(String),
}

impl Cli {
    /// Parses the process arguments; a usage error becomes one line (clap's first line, without
    /// its usage block and tips).
    pub fn from_args() -> Result<Cli, ParseOutcome> {
        Cli::try_parse().map_err(|e| {
            use clap::error::ErrorKind;
            match e.kind() {
                ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
                    ParseOutcome::Print(e.render().to_string())
                }
                _ => ParseOutcome::Usage(first_paragraph(&e.render().to_string())),
            }
        })
    }
}

/// clap's message up to its first blank line (before the tips and the usage block), as one
/// line: `the following required arguments were not provided: --scenario <FILE.toml>`.
fn first_paragraph(text: &str) -> String {
    let line = text
        .lines()
        .take_while(|l| !l.trim().is_empty())
        .map(str::trim)
        .collect::<Vec<_>>()
        .join(" ");
    match line.strip_prefix("error: ") {
        Some(rest) => rest.to_owned(),
        None if line.is_empty() => "invalid arguments".to_owned(),
        None => line,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_parses_factors_and_max() {
        assert_eq!(Speed::parse("1"), Ok(Speed::Factor(1.0)));
        assert_eq!(Speed::parse("2.5"), Ok(Speed::Factor(2.5)));
        assert_eq!(Speed::parse("MAX"), Ok(Speed::Max));
        for bad in ["0", "-1", "inf", "NaN", "fast", ""] {
            assert!(Speed::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn usage_errors_are_one_line() {
        let text = "error: the following required arguments were not provided:\n  \
                    --scenario <FILE.toml>\n\nUsage: ssgc-sim --scenario <FILE.toml>\n";
        assert_eq!(
            first_paragraph(text),
            "the following required arguments were not provided: --scenario <FILE.toml>"
        );
        let e = Cli::try_parse_from(["ssgc-sim", "--bogus"]).unwrap_err();
        assert_eq!(
            first_paragraph(&e.render().to_string()),
            "unexpected argument '--bogus' found"
        );
    }

    #[test]
    fn clap_definition_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}
