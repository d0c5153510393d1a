//! `ssgc watch [--json]`: one line per attitude received (text, or with `--json` one JSON object
//! a line, the object of `ssgc heading --json`), at most [`MAX_LINES_PER_S`] a second (the
//! 100 Hz stream is decimated to the latest sample), until Ctrl-C (exit 0) or until nothing has
//! arrived for [`GONE_AFTER`] (one line, exit 2). A service whose process died (SIGKILL) is
//! noticed sooner: after 200 ms of silence the watch cleans dead nodes and exits 2 when
//! `ssgc/attitude` is left without a publisher.

use std::io::Write as _;
use std::time::{Duration, Instant};

use bus_schema::AttitudeSolution;

use crate::bus::{client_node, remove_dead_nodes, BusError, Feed, POLL_PAUSE};
use crate::exit;
use crate::format::{attitude_json, attitude_line, utc_centis};
use crate::signals::{self, SignalError};

/// Printed lines per second at most.
pub const MAX_LINES_PER_S: u32 = 5;
/// Silence after which the service counts as gone.
pub const GONE_AFTER: Duration = Duration::from_secs(2);
/// Silence after which the watch looks whether the service's process is still alive (it
/// publishes at 100 Hz, and every 2 working periods during an outage of its input).
const CHECK_ALIVE_AFTER: Duration = Duration::from_millis(200);

/// Why `ssgc watch` stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum WatchError {
    /// The bus failed, or there is no service.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The Ctrl-C handler could not be installed.
    #[error(transparent)]
    Signal(#[from] SignalError),
    /// The service stopped publishing.
    #[error("no attitude for {seconds} s: the gyrocompass service is gone")]
    Gone {
        /// The silence, s.
        seconds: u64,
    },
}

impl crate::exit::Failure for WatchError {
    fn exit_code(&self) -> u8 {
        match self {
            WatchError::Bus(e) => e.exit_code(),
            WatchError::Signal(_) => exit::FAILURE,
            WatchError::Gone { .. } => exit::NO_SERVICE,
        }
    }
}

/// Runs `ssgc watch`; returns the exit code.
pub fn run(json: bool) -> Result<u8, WatchError> {
    signals::install()?;
    let node = client_node().map_err(BusError::from)?;
    let feed = Feed::<AttitudeSolution>::open(&node)?;
    let period = Duration::from_secs(1) / MAX_LINES_PER_S;
    let mut last_sample = Instant::now();
    let mut last_alive_check = Instant::now();
    let mut last_line: Option<Instant> = None;
    let mut pending: Option<AttitudeSolution> = None;
    let mut stdout = std::io::stdout();
    while !signals::requested() {
        if let Some(sample) = feed.drain()? {
            pending = Some(sample);
            last_sample = Instant::now();
        }
        if last_sample.elapsed() >= GONE_AFTER {
            return Err(WatchError::Gone {
                seconds: GONE_AFTER.as_secs(),
            });
        }
        if last_sample.elapsed() >= CHECK_ALIVE_AFTER
            && last_alive_check.elapsed() >= CHECK_ALIVE_AFTER
        {
            // A killed service: its node is dead; cleaned, its publisher is gone.
            remove_dead_nodes(&node);
            last_alive_check = Instant::now();
            if feed.publishers() == 0 {
                return Err(WatchError::Bus(BusError::NoPublisher {
                    service: bus_schema::qos::ATTITUDE_SERVICE,
                }));
            }
        }
        if last_line.is_none_or(|t| t.elapsed() >= period) {
            if let Some(s) = pending.take() {
                // A closed stdout (`ssgc watch | head`) ends the watch like Ctrl-C.
                let written = if json {
                    writeln!(stdout, "{}", attitude_json(&s))
                } else {
                    writeln!(stdout, "{}  {}", utc_centis(s.t_ns), attitude_line(&s))
                };
                if written.is_err() {
                    break;
                }
                let _ = stdout.flush();
                last_line = Some(Instant::now());
            }
        }
        std::thread::sleep(POLL_PAUSE);
    }
    Ok(exit::OK)
}
