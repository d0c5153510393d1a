//! `ssgc experiment --scenario FILE.toml --out DIR [--speed max]` (ARCHITECTURE.md,
//! *contract*): the simulator and the service as two processes in lockstep over the bus, then
//! the evaluation. Writes into DIR:
//!
//! | file | by |
//! |---|---|
//! | `calibration-in.toml`, `calibration.toml`, `service.toml` | [`crate::service_inputs`] |
//! | `estimate.csv`, `service.log` | `ssgc-service --config --calibration --estimate-csv` |
//! | `truth.csv`, `sim.log` | `ssgc-sim --scenario --speed max --truth-csv --seed` |
//! | `summary.json` | [`crate::analysis`] |
//! | `aiding.json`, `nmea-in.log` (`--aiding-via nmea`) | [`crate::nmea_aiding`] |
//! | `fig3a.png` … `fig3e.png` | [`crate::plots`] |
//!
//! Sequence: service first; the simulator once the service listens on `ssgc/esg`; a progress
//! bar of simulated time (from the attitude stream); the simulator's exit; the service's status
//! until it has processed every working step (or [`DRAIN_TIMEOUT`]); a `save-calibration`
//! request (so `calibration.toml` holds the final estimates); SIGINT to the service and its exit;
//! the analysis. `ssgc analyze --scenario FILE.toml --out DIR` redoes only the analysis and the
//! figures from the CSV files (e.g. after a change of the plots, without a 90 h rerun).

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bus_schema::{AttitudeSolution, ControlCommand, StatusSample};
use iceoryx2::prelude::*;
use indicatif::{ProgressBar, ProgressStyle};
use sensors_sim::scenario::{Scenario, ScenarioError};

use crate::analysis::{Joined, Summary};
use crate::bus::{client_node, BusError, LazyFeed};
use crate::children::{stop_all, Child, Stopped};
use crate::columns::{Table, TableError};
use crate::control;
use crate::exit;
use crate::inprocess::InProcessError;
use crate::launch::{self, LaunchError};
use crate::nmea_aiding::{self, AidingVia, NmeaAidingError};
use crate::plots::{self, PlotError};
use crate::service_inputs::{write_service_inputs, ServiceInputsError};
use crate::signals::{self, SignalError};
use ssgc_service::files::{Calibration, CalibrationError, ConfigError, ServiceConfig};

/// Longest wait, after the simulator's exit, for the service to process the last samples.
pub const DRAIN_TIMEOUT: Duration = Duration::from_secs(60);
/// How long the service may take to write its files and exit after SIGINT.
pub const SERVICE_EXIT_GRACE: Duration = Duration::from_secs(10);
const TICK: Duration = Duration::from_millis(50);

/// Why an experiment failed.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The scenario could not be read or is invalid.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The output directory could not be created or a file not written.
    #[error("cannot write {}: {source}", path.display())]
    Output {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The service's inputs could not be derived.
    #[error(transparent)]
    Inputs(#[from] ServiceInputsError),
    /// The Ctrl-C handlers could not be installed.
    #[error(transparent)]
    Signal(#[from] SignalError),
    /// A child did not start, exited early, or failed.
    #[error(transparent)]
    Launch(#[from] LaunchError),
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// A child exited with a failure status at the end.
    #[error("{name} failed ({status}){}", launch::log_hint(log))]
    ChildFailed {
        /// The child's name.
        name: &'static str,
        /// How it ended.
        status: String,
        /// Its log.
        log: Option<PathBuf>,
    },
    /// A CSV output could not be read.
    #[error(transparent)]
    Table(#[from] TableError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// The in-process run failed.
    #[error(transparent)]
    InProcess(#[from] InProcessError),
    /// The service config written for the run could not be read back.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The calibration written for the run could not be read back.
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    /// The NMEA aiding chain failed.
    #[error(transparent)]
    NmeaAiding(#[from] NmeaAidingError),
}

impl crate::exit::Failure for ExperimentError {}

/// Runs `ssgc experiment`; returns the exit code.
pub fn run(
    scenario_path: &Path,
    out: &Path,
    speed: &str,
    in_process: bool,
    seed: Option<u64>,
    aiding_via: AidingVia,
) -> Result<u8, ExperimentError> {
    nmea_aiding::check(aiding_via, speed, in_process)?;
    signals::install()?;
    let mut scenario = Scenario::load(scenario_path)?;
    if let Some(seed) = seed {
        scenario.seed = seed;
    }
    let output = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ExperimentError::Output { path, source }
    };
    std::fs::create_dir_all(out).map_err(output(out))?;
    let inputs = write_service_inputs(&scenario, &scenario_path.display().to_string(), out)?;
    if in_process {
        // The files the service would read, read back: the same settings as over the bus.
        let config = ServiceConfig::load(&inputs.config)?;
        let calibration = Calibration::load(&inputs.calibration)?;
        let facts = crate::inprocess::run(&scenario, &config, &calibration, out, true)?;
        analyze(
            scenario_path,
            &scenario,
            out,
            Some(RunFacts {
                processed: facts.processed,
                wall: facts.wall,
            }),
        )?;
        return Ok(exit::OK);
    }
    let (truth_csv, estimate_csv) = (out.join("truth.csv"), out.join("estimate.csv"));
    let node = client_node().map_err(BusError::from)?;

    let service_args: Vec<OsString> = vec![
        "--config".into(),
        inputs.config.into(),
        "--calibration".into(),
        inputs.calibration.into(),
        "--estimate-csv".into(),
        estimate_csv.clone().into(),
    ];
    let sim_args: Vec<OsString> = vec![
        "--scenario".into(),
        scenario_path.into(),
        "--speed".into(),
        speed.into(),
        "--truth-csv".into(),
        truth_csv.clone().into(),
        "--seed".into(),
        scenario.seed.to_string().into(),
    ];
    let (mut service, mut sim, mut bridge) = nmea_aiding::start(
        &node,
        aiding_via,
        &service_args,
        &out.join("service.log"),
        sim_args,
        &out.join("sim.log"),
        out,
    )?;
    let started = Instant::now();

    let processed = follow_the_run(
        &node,
        &scenario,
        &mut sim,
        &mut service,
        bridge.as_mut().map(|b| b.child()),
    );
    let processed = match processed {
        Ok(n) => n,
        Err(e) => {
            let mut children = vec![&mut sim, &mut service];
            children.extend(bridge.as_mut().map(|b| b.child()));
            stop_all(&mut children, launch::STOP_GRACE);
            return Err(e);
        }
    };
    let wall = started.elapsed();
    if processed < scenario.working_steps() {
        tracing::warn!(
            "the service reported {processed} of {} working steps processed",
            scenario.working_steps()
        );
    }
    nmea_aiding::finish(&node, bridge, out)?;
    save_calibration(&node);
    stop_service(&mut service)?;

    analyze(
        scenario_path,
        &scenario,
        out,
        Some(RunFacts { processed, wall }),
    )?;
    Ok(exit::OK)
}

/// What the run itself measured (absent when only the analysis is run again).
#[derive(Debug, Clone, Copy)]
pub struct RunFacts {
    /// The service's last `esg_processed`.
    pub processed: u64,
    /// Wall time from the simulator's start to the end of the run.
    pub wall: Duration,
}

/// `ssgc analyze`: the analysis and the figures again, from the CSV files of an experiment.
pub fn run_analysis_only(scenario_path: &Path, out: &Path) -> Result<u8, ExperimentError> {
    let scenario = Scenario::load(scenario_path)?;
    analyze(scenario_path, &scenario, out, None)?;
    Ok(exit::OK)
}

/// Joins `truth.csv` and `estimate.csv` of `out`, writes `summary.json` and the figures.
fn analyze(
    scenario_path: &Path,
    scenario: &Scenario,
    out: &Path,
    facts: Option<RunFacts>,
) -> Result<(), ExperimentError> {
    let truth = Table::load(&out.join("truth.csv"))?;
    let estimate = Table::load(&out.join("estimate.csv"))?;
    let joined = Joined::new(&truth, &estimate)?;
    let summary = joined.summary();
    let record = summary_json(&summary, scenario_path, scenario, facts);
    let summary_path = out.join("summary.json");
    let text = serde_json::to_string_pretty(&record).unwrap_or_default() + "\n";
    std::fs::write(&summary_path, text).map_err(|source| ExperimentError::Output {
        path: summary_path.clone(),
        source,
    })?;
    let figures = plots::draw_figures(&joined, out)?;
    print_result(&summary, out, facts.map(|f| f.wall), figures.len());
    Ok(())
}

/// Shows the progress until the simulator exits, then waits for the service to catch up;
/// returns the service's last `esg_processed`.
fn follow_the_run(
    node: &Node<ipc::Service>,
    scenario: &Scenario,
    sim: &mut Child,
    service: &mut Child,
    mut bridge: Option<&mut Child>,
) -> Result<u64, ExperimentError> {
    let mut attitude = LazyFeed::<AttitudeSolution>::default();
    let mut status = LazyFeed::<StatusSample>::default();
    let duration_s = scenario.duration_ns() / 1_000_000_000;
    let bar = ProgressBar::new(duration_s);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} s simulated, eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let epoch_ns = scenario.epoch_ns();
    let mut processed = 0;
    loop {
        launch::check_signal()?;
        launch::check_running(service)?;
        nmea_aiding::check_running(bridge.as_deref_mut())?;
        if let Some(s) = attitude.drain(node)? {
            bar.set_position(s.t_ns.saturating_sub(epoch_ns) / 1_000_000_000);
        }
        if let Some(s) = status.drain(node)? {
            processed = s.esg_processed;
        }
        if let Some(exit_status) = sim.try_exited().map_err(LaunchError::from)? {
            if !exit_status.success() {
                bar.abandon();
                return Err(ExperimentError::ChildFailed {
                    name: sim.name(),
                    status: exit_status.to_string(),
                    log: sim.log().map(Path::to_path_buf),
                });
            }
            break;
        }
        std::thread::sleep(TICK);
    }
    // The simulator is done; the service may still be working through its buffer.
    let steps = scenario.working_steps();
    let start = Instant::now();
    while processed < steps && start.elapsed() < DRAIN_TIMEOUT {
        launch::check_signal()?;
        launch::check_running(service)?;
        if let Some(s) = status.drain(node)? {
            processed = s.esg_processed;
        }
        if let Some(s) = attitude.drain(node)? {
            bar.set_position(s.t_ns.saturating_sub(epoch_ns) / 1_000_000_000);
        }
        std::thread::sleep(TICK);
    }
    bar.finish_and_clear();
    Ok(processed)
}

/// Asks the service to write its estimates to `calibration.toml`; a refusal is only logged.
fn save_calibration(node: &Node<ipc::Service>) {
    let command = ControlCommand::SaveCalibration;
    match control::request(node, command, control::RESPONSE_TIMEOUT) {
        Ok(r) if r.is_accepted() => tracing::info!("calibration saved: {}", r.message()),
        Ok(r) => tracing::warn!("save-calibration rejected: {}", r.message()),
        Err(e) => tracing::warn!("save-calibration: {e}"),
    }
}

/// SIGINT to the service, and its exit within [`SERVICE_EXIT_GRACE`] (it writes its files).
fn stop_service(service: &mut Child) -> Result<(), ExperimentError> {
    let log = service.log().map(Path::to_path_buf);
    let (name, outcome) = stop_all(&mut [service], SERVICE_EXIT_GRACE)[0];
    let status = match outcome {
        Stopped::AlreadyExited(s) | Stopped::Interrupted(s) if s.success() => return Ok(()),
        Stopped::AlreadyExited(s) | Stopped::Interrupted(s) => s.to_string(),
        Stopped::Killed => format!("killed after ignoring SIGINT for {SERVICE_EXIT_GRACE:?}"),
    };
    Err(ExperimentError::ChildFailed { name, status, log })
}

/// `summary.json`: the run's identity and the analysis.
fn summary_json(
    summary: &Summary,
    scenario_path: &Path,
    scenario: &Scenario,
    facts: Option<RunFacts>,
) -> serde_json::Value {
    serde_json::json!({
        "scenario": scenario_path.display().to_string(),
        "seed": scenario.seed,
        "duration_h": scenario.time.duration_h,
        "working_steps": scenario.working_steps(),
        "esg_processed": facts.map(|f| f.processed),
        "wall_time_s": facts.map(|f| f.wall.as_secs_f64()),
        "criteria": {
            "heading_mean_window_s": crate::analysis::MEAN_WINDOW_S,
            "steady_state": "last 40 % of the heading segment",
            "settled": "|error| < 3σ and |error − final error| ≤ 10 % of max(|final error|, final σ) from then on",
        },
        "analysis": summary,
    })
}

fn print_result(summary: &Summary, out: &Path, wall: Option<Duration>, figures: usize) {
    if let Some(h) = &summary.heading {
        let hours = |t: Option<f64>| t.map_or("never".to_owned(), |t| format!("{t:.2} h"));
        println!(
            "heading ({}): final error {:.2}′, RMS {:.2}′ and max {:.2}′ over the last 40 %, \
             10-min mean within 5′ after {}, within 2′ after {}",
            h.segment,
            h.final_error_arcmin,
            h.rms_last_40pct_arcmin,
            h.max_abs_last_40pct_arcmin,
            hours(h.within_5arcmin_after_h),
            hours(h.within_2arcmin_after_h)
        );
    }
    let wall = wall.map_or(String::new(), |w| format!(" in {:.1} s", w.as_secs_f64()));
    println!(
        "{} rows{wall}; summary.json and {figures} figures in {}",
        summary.rows,
        out.display()
    );
}
