//! The command line of `ssgc-bench` (clap): `latency`, `throughput`, and the hidden relay
//! subcommands that the latency baselines start as their second process.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use clap::{Args, Parser, Subcommand};

/// Benchmarks of the SSGC pipeline against bare iceoryx2 and Unix-socket baselines.
#[derive(Debug, Parser)]
#[command(name = "ssgc-bench", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// End-to-end latency `esg publish → attitude receive` through ssgc-service (each wait
    /// strategy) and the baselines, per publication pattern.
    Latency(LatencyArgs),
    /// Simulated hours per wall second: lockstep over the bus and in-process.
    Throughput(ThroughputArgs),
    /// The machine's own noise: how long a spinning thread on each CPU loses the CPU, how
    /// late a 100 Hz `clock_nanosleep` wakes up (what bounds every latency tail here), and the
    /// core's working step back to back against after a 100 Hz sleep.
    Stalls {
        /// How long each probe runs, ≤ 3600 (the step probes: that many 100 Hz steps, at most
        /// 60 000).
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        /// The scenario of the cold-step probe.
        #[arg(long, default_value = "scenarios/paper-fig3-calibration.toml")]
        scenario: PathBuf,
        /// Write the figures as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// The end-to-end latency of a running pipeline, seen by an event-driven client of
    /// ssgc/attitude (used by run-load.sh).
    Listen {
        /// How long to listen.
        #[arg(long, default_value_t = 600.0)]
        seconds: f64,
        /// Write the figures as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// (internal) The second process of the bare-iceoryx2 baselines.
    #[command(hide = true, name = "relay-iox2")]
    RelayIox2 {
        /// Busy-poll the subscriber instead of waiting on the event.
        #[arg(long)]
        busy: bool,
    },
    /// (internal) The second process of the Unix-domain-socket baseline.
    #[command(hide = true, name = "relay-uds")]
    RelayUds {
        /// The socket to connect to.
        #[arg(long)]
        socket: PathBuf,
    },
}

#[derive(Debug, Args)]
pub struct LatencyArgs {
    /// Measured samples per pattern and pipeline (after the warm-up).
    #[arg(long, default_value_t = 20_000)]
    pub samples: u64,
    /// Samples sent before measuring, in every round (connection set-up, INIT of the filter).
    #[arg(long, default_value_t = 100)]
    pub warmup: u64,
    /// Publication patterns: rates in Hz, or `max` (the next sample right after the reply).
    #[arg(long, value_delimiter = ',', default_value = "100,1000,max")]
    pub patterns: Vec<Pattern>,
    /// Wait strategies of ssgc-service to measure.
    #[arg(long, value_delimiter = ',', default_value = "event,hybrid,busy")]
    pub strategies: Vec<Strategy>,
    /// Measure the baselines (floor, bare event, Unix socket) too.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub baselines: bool,
    /// The scenario the samples come from (a correction-mode start from a coarse heading).
    #[arg(long, default_value = "scenarios/paper-fig3-correction.toml")]
    pub scenario: PathBuf,
    /// Write every figure as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Rounds per pattern: each round measures every pipeline on samples/rounds samples, so
    /// that noise from other processes on the shared machine hits all pipelines alike.
    #[arg(long, default_value_t = 10)]
    pub rounds: u64,
    /// Pin the bench to CPU 0 and the second process (service or relay) to CPU 1.
    #[arg(long)]
    pub pin: bool,
    /// Longest wait for a quiet machine before each pipeline of a round, s (0: do not wait).
    #[arg(long, default_value_t = 0)]
    pub quiet_wait_s: u64,
    /// How the bench's publisher keeps a periodic pattern's deadlines: `spin` between them (a
    /// sensor with a hardware clock), or `sleep` until shortly before each (the VM's wake-up
    /// jitter then makes the samples late; see `ssgc-bench stalls`).
    #[arg(long, value_enum, default_value = "spin")]
    pub producer: Producer,
}

/// How the bench's publisher waits between the deadlines of a periodic pattern.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Producer {
    /// Spin (poll the replies) all the time: every sample on its deadline unless the machine
    /// takes the CPU away.
    Spin,
    /// `clock_nanosleep` to [`crate::driver::SPIN_NS`] before each deadline, then spin.
    Sleep,
}

#[derive(Debug, Args)]
pub struct ThroughputArgs {
    /// The scenario (the paper's 50 h calibration by default).
    #[arg(long, default_value = "scenarios/paper-fig3-calibration.toml")]
    pub scenario: PathBuf,
    /// Wait strategies for the lockstep runs over the bus (`ssgc experiment`).
    #[arg(long, value_delimiter = ',', default_value = "event")]
    pub strategies: Vec<Strategy>,
    /// Skip the lockstep runs over the bus.
    #[arg(long)]
    pub no_lockstep: bool,
    /// Simulated hours of the in-process runs (default: the scenario's duration).
    #[arg(long)]
    pub hours: Option<f64>,
    /// Write every figure as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// How the bench publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pattern {
    /// Periodic at this rate, on absolute deadlines.
    Hz(u32),
    /// Closed loop: the next sample as soon as the reply to the previous one arrived.
    Max,
}

impl Pattern {
    /// The period, ns (`None` for [`Pattern::Max`]).
    pub fn period_ns(self) -> Option<u64> {
        match self {
            Pattern::Hz(hz) => Some(1_000_000_000 / u64::from(hz)),
            Pattern::Max => None,
        }
    }

    /// The working rate the samples and the service are configured for.
    pub fn working_rate_hz(self) -> f64 {
        match self {
            Pattern::Hz(hz) => f64::from(hz),
            Pattern::Max => 100.0,
        }
    }
}

impl fmt::Display for Pattern {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Pattern::Hz(hz) if hz % 1000 == 0 => write!(f, "{} kHz", hz / 1000),
            Pattern::Hz(hz) => write!(f, "{hz} Hz"),
            Pattern::Max => f.write_str("max"),
        }
    }
}

impl FromStr for Pattern {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "max" {
            return Ok(Pattern::Max);
        }
        match s.parse::<u32>() {
            // Whole-ns periods only, like the service config.
            Ok(hz) if hz > 0 && 1_000_000_000 % hz == 0 && hz <= 10_000 => Ok(Pattern::Hz(hz)),
            _ => Err(format!(
                "`{s}` is not a pattern (a rate in Hz dividing 1e9, ≤ 10000, or `max`)"
            )),
        }
    }
}

/// A wait strategy of ssgc-service (`runtime.wait_strategy`).
pub use ssgc_service::files::WaitStrategy as Strategy;
