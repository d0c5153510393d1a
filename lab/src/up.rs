//! `ssgc up [--scenario FILE.toml] [--speed N]`: a demonstration. Starts `ssgc-service` (with
//! the calibration file and config the scenario implies, as `ssgc experiment` does), then
//! `ssgc-sim`, and shows the live heading: one line refreshed in place once a second, plus a
//! line at each mode change. Without `--scenario` it runs the embedded
//! `scenarios/default.toml`.
//!
//! Ctrl-C or SIGTERM: SIGINT to both children, at most 2 s each, then SIGKILL; exit 0. A child
//! that dies on its own (a crash, a SIGKILL) is noticed within a tick (20 ms) and reported in
//! one line with its exit status, the other is stopped the same way, exit 1; a dead child's
//! node is then removed from the bus. The simulator ending its scenario (exit status 0) is no failure: exit 0.
//! Run files (config, calibration, logs) live in a temporary directory, removed at the end
//! unless a child failed (its log is named in the error).

use std::ffi::OsString;
use std::io::{IsTerminal as _, Write as _};
use std::os::unix::process::ExitStatusExt as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bus_schema::AttitudeSolution;
use sensors_sim::scenario::{Scenario, ScenarioError};

use crate::bus::{client_node, remove_dead_nodes, BusError, LazyFeed};
use crate::children::{stop_all, Child, Stopped};
use crate::exit;
use crate::format::{attitude_line, mode_upper, utc_centis};
use crate::launch::{self, LaunchError};
use crate::service_inputs::{write_service_inputs, ServiceInputsError};
use crate::signals::{self, SignalError};

/// The scenario of `ssgc up` without `--scenario`.
pub const DEFAULT_SCENARIO: &str = include_str!("../../scenarios/default.toml");
/// How often the live line is refreshed.
const REFRESH: Duration = Duration::from_secs(1);
/// Pause of the monitoring loop.
const TICK: Duration = Duration::from_millis(20);

/// Why `ssgc up` failed.
#[derive(Debug, thiserror::Error)]
pub enum UpError {
    /// The scenario could not be read or is invalid.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The run directory or the embedded scenario could not be written.
    #[error("cannot write {}: {source}", path.display())]
    RunDir {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The service's inputs could not be derived.
    #[error(transparent)]
    Inputs(#[from] ServiceInputsError),
    /// The handlers of Ctrl-C could not be installed.
    #[error(transparent)]
    Signal(#[from] SignalError),
    /// A child did not start, or exited.
    #[error(transparent)]
    Launch(#[from] LaunchError),
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
}

impl crate::exit::Failure for UpError {}

/// A directory removed on drop unless [`RunDir::keep`] was called.
struct RunDir {
    path: PathBuf,
    keep: bool,
}

impl RunDir {
    fn create() -> Result<RunDir, UpError> {
        let path = std::env::temp_dir().join(format!("ssgc-up-{}", std::process::id()));
        std::fs::create_dir_all(&path).map_err(|source| UpError::RunDir {
            path: path.clone(),
            source,
        })?;
        Ok(RunDir { path, keep: false })
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        if !self.keep {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

/// Runs `ssgc up`; returns the exit code.
pub fn run(scenario: Option<&Path>, speed: &str) -> Result<u8, UpError> {
    signals::install()?;
    let mut dir = RunDir::create()?;
    let scenario_path = match scenario {
        Some(path) => path.to_path_buf(),
        None => {
            let path = dir.path.join("default.toml");
            std::fs::write(&path, DEFAULT_SCENARIO).map_err(|source| UpError::RunDir {
                path: path.clone(),
                source,
            })?;
            path
        }
    };
    let loaded = Scenario::load(&scenario_path)?;
    let label = scenario_path.display().to_string();
    let inputs = write_service_inputs(&loaded, &label, &dir.path)?;
    let node = client_node().map_err(BusError::from)?;

    let service_args: Vec<OsString> = vec![
        "--config".into(),
        inputs.config.into(),
        "--calibration".into(),
        inputs.calibration.into(),
    ];
    let sim_args: Vec<OsString> = vec![
        "--scenario".into(),
        scenario_path.clone().into(),
        "--speed".into(),
        speed.into(),
    ];
    let started = launch::start_pair(
        &node,
        &service_args,
        &dir.path.join("service.log"),
        &sim_args,
        &dir.path.join("sim.log"),
    );
    let (mut service, mut sim) = match started {
        Ok(pair) => pair,
        Err(LaunchError::Interrupted { .. }) => return Ok(exit::OK),
        Err(e) => {
            dir.keep = true;
            return Err(e.into());
        }
    };
    let shown = scenario.map_or("the default scenario".to_owned(), |p| {
        p.display().to_string()
    });
    println!("ssgc up: {shown} at speed {speed}; Ctrl-C stops");

    let outcome = show_live_heading(&node, &mut sim, &mut service);
    let results = stop_all(&mut [&mut sim, &mut service], launch::STOP_GRACE);
    // A child killed (by us after the grace, or by anyone before) left its node on the bus.
    let killed = |s: &Stopped| match s {
        Stopped::Killed => true,
        Stopped::AlreadyExited(st) | Stopped::Interrupted(st) => st.signal().is_some(),
    };
    if results.iter().any(|(_, s)| killed(s)) {
        remove_dead_nodes(&node);
    }
    match outcome {
        Ok(ended) => {
            println!("{ended}; stopped {}", describe(&results));
            Ok(exit::OK)
        }
        Err(e) => {
            println!("stopped {}", describe(&results));
            dir.keep = true;
            Err(e)
        }
    }
}

/// `ssgc-sim (exit status: 0), ssgc-service (killed)`.
fn describe(results: &[(&'static str, Stopped)]) -> String {
    let parts: Vec<String> = results
        .iter()
        .map(|(name, s)| match s {
            Stopped::AlreadyExited(st) | Stopped::Interrupted(st) => format!("{name} ({st})"),
            Stopped::Killed => format!("{name} (killed after {:?})", launch::STOP_GRACE),
        })
        .collect();
    parts.join(", ")
}

/// The live display, until a signal (Ok: what ended it) or a child's death (Err).
fn show_live_heading(
    node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    sim: &mut Child,
    service: &mut Child,
) -> Result<String, UpError> {
    let terminal = std::io::stdout().is_terminal();
    let mut stdout = std::io::stdout();
    let mut feed = LazyFeed::<AttitudeSolution>::default();
    let mut latest: Option<AttitudeSolution> = None;
    let mut mode: Option<u32> = None;
    let mut last_refresh: Option<Instant> = None;
    let mut line_open = false;
    loop {
        if let Some(signal) = signals::received_name() {
            if line_open {
                let _ = writeln!(stdout);
            }
            return Ok(format!("{signal} received"));
        }
        if let Some(status) = sim.try_exited().map_err(LaunchError::from)? {
            if line_open {
                let _ = writeln!(stdout);
            }
            if status.success() {
                if let Some(s) = &latest {
                    let _ = writeln!(stdout, "{}  {}", utc_centis(s.t_ns), attitude_line(s));
                }
                return Ok("ssgc-sim finished the scenario".to_owned());
            }
            launch::check_running(sim)?;
        }
        launch::check_running(service)?;
        if let Some(sample) = feed.drain(node)? {
            if mode != Some(sample.mode) {
                let change = match mode {
                    Some(from) => format!("{} → {}", mode_upper(from), mode_upper(sample.mode)),
                    None => mode_upper(sample.mode),
                };
                let _ = writeln!(
                    stdout,
                    "{}mode {change} at {}",
                    if line_open { "\n" } else { "" },
                    utc_centis(sample.t_ns)
                );
                line_open = false;
                mode = Some(sample.mode);
            }
            latest = Some(sample);
        }
        if last_refresh.is_none_or(|t| t.elapsed() >= REFRESH) {
            let text = latest.as_ref().map_or_else(
                || "waiting for the first attitude…".to_owned(),
                |s| format!("{}  {}", utc_centis(s.t_ns), attitude_line(s)),
            );
            // On a terminal the line is redrawn in place; elsewhere (a pipe, a log) each
            // refresh is its own line.
            let _ = if terminal {
                write!(stdout, "\r{text}\x1b[K")
            } else {
                writeln!(stdout, "{text}")
            };
            let _ = stdout.flush();
            line_open = terminal;
            last_refresh = Some(Instant::now());
        }
        std::thread::sleep(TICK);
    }
}
