//! The command line of `ssgc-sim` (ARCHITECTURE.md, *contract*):
//! `ssgc-sim --scenario FILE.toml [--speed 1|N|max] [--seed N] [--truth-csv PATH]`, plus
//! `--max-steps N` to cut a run short (tests, benchmarks) and `--time-jump-at S:OFFSET` to
//! inject a jump of its clock (reliability tests).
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

/// `--time-jump-at S:OFFSET`: the simulator's clock jumps by `offset_s` at the first step at
/// or after `at_s` seconds of its clock (since the scenario epoch).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeJump {
    /// When, s of the simulator's clock.
    pub at_s: f64,
    /// By how much, s (negative: backwards).
    pub offset_s: f64,
}

impl TimeJump {
    /// Parses `S:OFFSET`, e.g. `3:+2`, `3:-2.5`.
    pub fn parse(text: &str) -> Result<TimeJump, String> {
        let bad = || format!("expected S:OFFSET in seconds (e.g. 3:+2 or 3:-2), got {text:?}");
        let (at, offset) = text.split_once(':').ok_or_else(bad)?;
        let at_s: f64 = at.trim().parse().map_err(|_| bad())?;
        let offset_s: f64 = offset.trim().parse().map_err(|_| bad())?;
        if !(at_s.is_finite() && at_s >= 0.0 && offset_s.is_finite() && offset_s != 0.0) {
            return Err(format!(
                "S must be ≥ 0 and OFFSET finite and not 0, got {text:?}"
            ));
        }
        Ok(TimeJump { at_s, offset_s })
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
    /// Fault injection: at the first step at or after S seconds of the simulator's clock, the
    /// clock and the simulated world with it jump by OFFSET seconds (forward: OFFSET of the
    /// world passes unpublished; backward: the world is recomputed at the earlier time, as a
    /// restarted producer would start again). `seq` goes on without a gap; the pacing (wall
    /// clock) is not affected. Repeatable; each jump fires once.
    #[arg(long, value_name = "S:OFFSET", value_parser = TimeJump::parse, action = clap::ArgAction::Append, allow_hyphen_values = true)]
    pub time_jump_at: Vec<TimeJump>,
    /// Sends the aiding as NMEA 0183 datagrams (ZDA, RMC, GGA, VTG, GST, and HDT or HDG) to
    /// udp:HOST:PORT instead of publishing ssgc/aiding (not with --speed max).
    #[arg(long, value_name = "udp:HOST:PORT", value_parser = parse_udp)]
    pub aiding_to: Option<std::net::SocketAddr>,
}

/// `udp:HOST:PORT` → its address.
fn parse_udp(text: &str) -> Result<std::net::SocketAddr, String> {
    use std::net::ToSocketAddrs;
    let rest = text
        .strip_prefix("udp:")
        .ok_or_else(|| format!("expected udp:HOST:PORT, got {text:?}"))?;
    rest.to_socket_addrs()
        .map_err(|e| format!("{text:?}: {e}"))?
        .next()
        .ok_or_else(|| format!("{text:?}: no address"))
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
    fn time_jumps_parse() {
        assert_eq!(
            TimeJump::parse("3:+2"),
            Ok(TimeJump {
                at_s: 3.0,
                offset_s: 2.0
            })
        );
        assert_eq!(TimeJump::parse("0.5:-1.5").map(|j| j.offset_s), Ok(-1.5));
        for bad in ["3", "3:0", "-1:2", "a:2", "3:inf", "3:", ":2"] {
            assert!(TimeJump::parse(bad).is_err(), "{bad}");
        }
        let cli = Cli::try_parse_from([
            "ssgc-sim",
            "--scenario",
            "s.toml",
            "--time-jump-at",
            "3:-2",
            "--time-jump-at",
            "6:+2",
        ])
        .unwrap();
        assert_eq!(cli.time_jump_at.len(), 2);
        assert_eq!(cli.time_jump_at[0].offset_s, -2.0);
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
