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
use crate::recording::{self, RecordingRunError, RunIdentity, RUN_MCAP};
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
    /// A recording could not be made, read or replayed.
    #[error(transparent)]
    Recording(#[from] RecordingRunError),
    /// Neither a scenario nor a recording to replay was given.
    #[error("give --scenario FILE.toml (or --replay FILE.mcap)")]
    NoScenario,
    /// The NMEA aiding chain failed.
    #[error(transparent)]
    NmeaAiding(#[from] NmeaAidingError),
}

impl crate::exit::Failure for ExperimentError {}

/// What `ssgc experiment` was asked for besides the scenario, the output and the speed.
#[derive(Debug, Clone, Copy, Default)]
pub struct Variant<'a> {
    /// `--in-process`.
    pub in_process: bool,
    /// `--seed`.
    pub seed: Option<u64>,
    /// `--record`: also write `DIR/run.mcap`.
    pub record: bool,
    /// `--replay FILE.mcap`: the service on a recording instead of the simulator.
    pub replay: Option<&'a Path>,
    /// `--aiding-via`: the aiding on the bus or through NMEA.
    pub aiding_via: AidingVia,
}

/// Runs `ssgc experiment`; returns the exit code.
pub fn run(
    scenario_path: Option<&Path>,
    out: &Path,
    speed: &str,
    variant: Variant<'_>,
) -> Result<u8, ExperimentError> {
    nmea_aiding::check(variant.aiding_via, speed, variant.in_process)?;
    signals::install()?;
    if let Some(file) = variant.replay {
        return replay(file, scenario_path, out, speed, variant.in_process);
    }
    let scenario_path = scenario_path.ok_or(ExperimentError::NoScenario)?;
    let (in_process, seed) = (variant.in_process, variant.seed);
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
    let identity = RunIdentity::of(scenario_path, &scenario);
    let attach = match variant.record {
        true => Some(recording::attachments(out, scenario_path, &identity)?),
        false => None,
    };
    if in_process {
        // The files the service would read, read back: the same settings as over the bus.
        let config = ServiceConfig::load(&inputs.config)?;
        let calibration = Calibration::load(&inputs.calibration)?;
        let facts = crate::inprocess::run(
            &scenario,
            &config,
            &calibration,
            out,
            true,
            attach.as_deref(),
        )?;
        if attach.is_some() {
            println!("recorded {}", out.join(RUN_MCAP).display());
        }
        analyze(
            &identity,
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
    // The recorder subscribes first, so that it misses nothing of the run.
    let mut recorder = match &attach {
        Some(files) => Some(recording::start_recorder(
            &node,
            &out.join(RUN_MCAP),
            files,
            &out.join("record.log"),
        )?),
        None => None,
    };
    let started = nmea_aiding::start(
        &node,
        variant.aiding_via,
        &service_args,
        &out.join("service.log"),
        sim_args,
        &out.join("sim.log"),
        out,
    );
    let (mut service, mut sim, mut bridge) = match started {
        Ok(children) => children,
        Err(e) => {
            stop_all(recorder.as_mut().as_mut_slice(), launch::STOP_GRACE);
            return Err(e.into());
        }
    };
    if speed == "max" && launch::yield_to_producer(&service) {
        tracing::debug!(
            "{} at nice {} in lockstep",
            launch::SERVICE,
            launch::LOCKSTEP_CONSUMER_NICE
        );
    }
    let started = Instant::now();

    let progress = Progress::of(&scenario);
    let processed = follow_the_run(
        &node,
        progress,
        &mut sim,
        &mut service,
        bridge.as_mut().map(|b| b.child()),
    );
    let processed = match processed {
        Ok(n) => n,
        Err(e) => {
            let mut children = vec![&mut sim, &mut service];
            children.extend(bridge.as_mut().map(|b| b.child()));
            children.extend(recorder.as_mut());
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
    let stopped = stop_service(&mut service);
    if let Some(recorder) = recorder.as_mut() {
        // After the service: its last attitudes are in the recording too.
        let report = recording::stop_recorder(recorder)?;
        println!("recorded {}", out.join(RUN_MCAP).display());
        for line in report {
            println!("  {line}");
        }
    }
    stopped?;

    analyze(&identity, out, Some(RunFacts { processed, wall }))?;
    Ok(exit::OK)
}

/// `ssgc experiment --replay FILE --out DIR [--in-process] [--scenario S]`: the service on a
/// recording, with the inputs the recording holds (or those of `scenario_path`); then the
/// analysis against the recorded truth.
fn replay(
    file: &Path,
    scenario_path: Option<&Path>,
    out: &Path,
    speed: &str,
    in_process: bool,
) -> Result<u8, ExperimentError> {
    let output = |source| ExperimentError::Output {
        path: out.to_path_buf(),
        source,
    };
    std::fs::create_dir_all(out).map_err(output)?;
    let recorded = ssgc_recorder::Recording::open(file).map_err(RecordingRunError::from)?;
    let inputs = recording::replay_inputs(&recorded, scenario_path, out)?;
    let census = recording::census(&recorded, Some(&out.join("truth.csv")))?;
    let facts = if in_process {
        let config = ServiceConfig::load(&inputs.config)?;
        let calibration = Calibration::load(&inputs.calibration)?;
        let replayed = crate::inprocess::replay::run(&recorded, &config, &calibration, out)?;
        if replayed.rejected > 0 {
            tracing::warn!("the pipeline rejected {} samples", replayed.rejected);
        }
        RunFacts {
            processed: replayed.facts.processed,
            wall: replayed.facts.wall,
        }
    } else {
        drop(recorded);
        replay_over_the_bus(file, &inputs, &census, out, speed)?
    };
    if census.truth == 0 {
        println!(
            "{}: no ssgc/truth recorded: estimate.csv written, no summary or figures",
            file.display()
        );
        return Ok(exit::OK);
    }
    analyze(&inputs.identity, out, Some(facts))?;
    Ok(exit::OK)
}

/// The service and `ssgc-replay FILE --speed SPEED` as two processes.
fn replay_over_the_bus(
    file: &Path,
    inputs: &recording::ReplayInputs,
    census: &recording::Census,
    out: &Path,
    speed: &str,
) -> Result<RunFacts, ExperimentError> {
    let node = client_node().map_err(BusError::from)?;
    let service_args: Vec<OsString> = vec![
        "--config".into(),
        inputs.config.clone().into(),
        "--calibration".into(),
        inputs.calibration.clone().into(),
        "--estimate-csv".into(),
        out.join("estimate.csv").into(),
    ];
    let mut service = launch::start_service(&service_args, Some(&out.join("service.log")))?;
    let replayer = launch::wait_until_listening(&node, &mut service, launch::READY_TIMEOUT)
        .map_err(ExperimentError::from)
        .and_then(|()| {
            let path = crate::children::locate(recording::REPLAYER).map_err(LaunchError::from)?;
            let args: Vec<OsString> = vec![file.into(), "--speed".into(), speed.into()];
            let log = out.join("replay.log");
            Ok(Child::spawn(recording::REPLAYER, &path, &args, Some(&log))
                .map_err(LaunchError::from)?)
        });
    let mut replayer = match replayer {
        Ok(r) => r,
        Err(e) => {
            stop_all(&mut [&mut service], launch::STOP_GRACE);
            return Err(e);
        }
    };
    // As with the simulator: the producer keeps its share in lockstep.
    if speed == "max" && launch::yield_to_producer(&service) {
        tracing::debug!(
            "{} at nice {} in lockstep",
            launch::SERVICE,
            launch::LOCKSTEP_CONSUMER_NICE
        );
    }
    let started = Instant::now();
    let progress = Progress {
        epoch_ns: census.first_esg_t_ns,
        duration_s: census.duration_s(),
        steps: census.esg,
    };
    let processed = match follow_the_run(&node, progress, &mut replayer, &mut service, None) {
        Ok(n) => n,
        Err(e) => {
            stop_all(&mut [&mut replayer, &mut service], launch::STOP_GRACE);
            return Err(e);
        }
    };
    let wall = started.elapsed();
    if processed < census.esg {
        tracing::warn!(
            "the service reported {processed} of {} recorded ESG samples processed",
            census.esg
        );
    }
    save_calibration(&node);
    stop_service(&mut service)?;
    Ok(RunFacts { processed, wall })
}

/// What the progress bar and the drain wait of [`follow_the_run`] go by.
#[derive(Debug, Clone, Copy)]
struct Progress {
    /// t_ns of the first working step.
    epoch_ns: u64,
    /// Simulated seconds of the run.
    duration_s: u64,
    /// Working steps the service must process.
    steps: u64,
}

impl Progress {
    fn of(scenario: &Scenario) -> Self {
        Self {
            epoch_ns: scenario.epoch_ns(),
            duration_s: scenario.duration_ns() / 1_000_000_000,
            steps: scenario.working_steps(),
        }
    }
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
    analyze(&RunIdentity::of(scenario_path, &scenario), out, None)?;
    Ok(exit::OK)
}

/// `ssgc analyze --recording FILE --out DIR`: `truth.csv` (if the recording holds truth) and
/// `attitude.csv` from the recording; against the truth the heading summary and figure of an
/// experiment, without it the heading and its σ ([`estimates_only`]).
pub fn run_recording_analysis(file: &Path, out: &Path) -> Result<u8, ExperimentError> {
    std::fs::create_dir_all(out).map_err(|source| ExperimentError::Output {
        path: out.to_path_buf(),
        source,
    })?;
    let recorded = ssgc_recorder::Recording::open(file).map_err(RecordingRunError::from)?;
    let truth_csv = out.join("truth.csv");
    let census = recording::census(&recorded, Some(&truth_csv))?;
    let attitude_csv = out.join("attitude.csv");
    recording::write_attitude_csv(&recorded, &attitude_csv, census.first_esg_t_ns)?;
    let identity = recording::identity_of(&recorded)?;
    let attitude = Table::load(&attitude_csv)?;
    if attitude.is_empty() {
        println!(
            "{}: no ssgc/attitude recorded: nothing to evaluate (replay it: ssgc experiment --replay)",
            file.display()
        );
        return Ok(exit::OK);
    }
    if census.truth > 0 {
        let truth = Table::load(&truth_csv)?;
        let joined = Joined::heading_only(&truth, &attitude)?;
        write_summary(&joined, &identity, out, None)?;
    } else {
        estimates_only(&attitude, &identity, file, out)?;
    }
    Ok(exit::OK)
}

/// Without truth: `summary.json` of the recorded heading σ and modes, `heading.png` and
/// `heading_sigma.png` (its 3σ, transient and steady state).
fn estimates_only(
    attitude: &Table,
    identity: &RunIdentity,
    file: &Path,
    out: &Path,
) -> Result<(), ExperimentError> {
    let t_h: Vec<f64> = attitude.column("t_s")?.iter().map(|t| t / 3600.0).collect();
    let flags = attitude.column("flags")?;
    let mode = attitude.column("mode")?;
    let heading_deg: Vec<f64> = attitude
        .column("heading_rad")?
        .iter()
        .map(|h| h.to_degrees())
        .collect();
    let sigma3_arcmin: Vec<f64> = attitude
        .column("heading_sigma_rad")?
        .iter()
        .map(|s| 3.0 * s * crate::format::ARCMIN_PER_RAD)
        .collect();
    let rows = t_h.len().max(1) as f64;
    let share = |bit: u32| flags.iter().filter(|&&f| (f as u32) & bit != 0).count() as f64 / rows;
    let hours_in = |code: u32| {
        let n = mode.iter().filter(|&&m| m == f64::from(code)).count() as f64;
        n / rows * t_h.last().copied().unwrap_or(0.0)
    };
    let last_sigma = sigma3_arcmin.iter().rev().find(|s| s.is_finite()).copied();
    let below =
        |limit: f64| crate::analysis::settled_since(&t_h, |i| sigma3_arcmin[i] / 3.0 < limit);
    let record = serde_json::json!({
        "recording": file.display().to_string(),
        "scenario": identity.scenario,
        "seed": identity.seed,
        "truth": false,
        "attitude_rows": t_h.len(),
        "duration_h": t_h.last(),
        "valid_share": share(AttitudeSolution::VALID),
        "degraded_share": share(AttitudeSolution::HEADING_DEGRADED),
        "esg_stale_share": share(AttitudeSolution::ESG_STALE),
        "hours_in_mode": {
            "init": hours_in(bus_schema::MODE_INIT),
            "calibration": hours_in(bus_schema::MODE_CALIBRATION),
            "correction": hours_in(bus_schema::MODE_CORRECTION),
        },
        "final_heading_sigma_arcmin": last_sigma.map(|s| s / 3.0),
        "heading_sigma_below_5arcmin_after_h": below(5.0),
        "heading_sigma_below_1arcmin_after_h": below(1.0),
    });
    let path = out.join("summary.json");
    let text = serde_json::to_string_pretty(&record).unwrap_or_default() + "\n";
    std::fs::write(&path, text).map_err(|source| ExperimentError::Output {
        path: path.clone(),
        source,
    })?;
    let heading = plots::Panel {
        y_label: "heading, deg".to_owned(),
        unit: "deg",
        label: "heading",
        x: &t_h,
        y: &heading_deg,
        three_sigma: None,
        smoothed: None,
    };
    let figure = out.join("heading.png");
    plots::draw_single(
        &figure,
        "Recorded heading (no truth recorded)",
        "",
        "time since the first ESG sample, h",
        &heading,
    )?;
    let sigma = plots::Panel {
        y_label: "heading 3σ, arcmin".to_owned(),
        unit: "arcmin",
        label: "3σ",
        x: &t_h,
        y: &sigma3_arcmin,
        three_sigma: None,
        smoothed: None,
    };
    plots::draw_panels(
        &out.join("heading_sigma.png"),
        "Recorded heading σ (no truth recorded)",
        "time since the first ESG sample, h",
        &[sigma],
    )?;
    println!(
        "{} attitude rows, no truth: summary.json, heading.png and heading_sigma.png in {}",
        t_h.len(),
        out.display()
    );
    Ok(())
}

/// Joins `truth.csv` and `estimate.csv` of `out`, writes `summary.json` and the figures.
fn analyze(
    identity: &RunIdentity,
    out: &Path,
    facts: Option<RunFacts>,
) -> Result<(), ExperimentError> {
    let truth = Table::load(&out.join("truth.csv"))?;
    let estimate = Table::load(&out.join("estimate.csv"))?;
    let joined = Joined::new(&truth, &estimate)?;
    write_summary(&joined, identity, out, facts)
}

/// `summary.json` and the figures of `joined` into `out`.
pub(crate) fn write_summary(
    joined: &Joined,
    identity: &RunIdentity,
    out: &Path,
    facts: Option<RunFacts>,
) -> Result<(), ExperimentError> {
    let summary = joined.summary();
    let record = summary_json(&summary, identity, facts);
    let summary_path = out.join("summary.json");
    let text = serde_json::to_string_pretty(&record).unwrap_or_default() + "\n";
    std::fs::write(&summary_path, text).map_err(|source| ExperimentError::Output {
        path: summary_path.clone(),
        source,
    })?;
    let figures = plots::draw_figures(joined, out)?;
    print_result(&summary, out, facts.map(|f| f.wall), figures.len());
    Ok(())
}

/// Shows the progress until the simulator exits, then waits for the service to catch up;
/// returns the service's last `esg_processed`.
fn follow_the_run(
    node: &Node<ipc::Service>,
    progress: Progress,
    sim: &mut Child,
    service: &mut Child,
    mut bridge: Option<&mut Child>,
) -> Result<u64, ExperimentError> {
    // The status (1 Hz) and not the attitudes: a subscriber to ssgc/attitude would make the
    // service send every attitude, which only the run's outputs need.
    let mut status = LazyFeed::<StatusSample>::default();
    let bar = ProgressBar::new(progress.duration_s);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} s simulated, eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let epoch_ns = progress.epoch_ns;
    let mut processed = 0;
    loop {
        launch::check_signal()?;
        launch::check_running(service)?;
        nmea_aiding::check_running(bridge.as_deref_mut())?;
        if let Some(s) = status.drain(node)? {
            processed = s.esg_processed;
            bar.set_position(s.t_ns.saturating_sub(epoch_ns) / 1_000_000_000);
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
    let steps = progress.steps;
    let start = Instant::now();
    while processed < steps && start.elapsed() < DRAIN_TIMEOUT {
        launch::check_signal()?;
        launch::check_running(service)?;
        if let Some(s) = status.drain(node)? {
            processed = s.esg_processed;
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
    identity: &RunIdentity,
    facts: Option<RunFacts>,
) -> serde_json::Value {
    serde_json::json!({
        "scenario": identity.scenario,
        "seed": identity.seed,
        "duration_h": identity.duration_h,
        "working_steps": identity.working_steps,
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
