//! `ssgc-bench throughput`: simulated hours per wall second of a scenario (the paper's 50 h
//! calibration by default).
//!
//! 1. **Lockstep over the bus**: `ssgc experiment --scenario … --out …` (simulator and service
//!    as two processes, `--speed max`), once per wait strategy; the figure is the run's wall
//!    time from its `summary.json` (`wall_time_s`: start of both processes to the service's
//!    last step; the analysis and plots afterwards are reported separately).
//! 2. **In-process** (no bus): the simulator library feeds the estimator directly with the
//!    service's own conversions and tuning; then the same steps split in chunks of
//!    [`CHUNK`] so that the simulator alone and the core alone are timed apart.
//! 3. **`ssgc experiment --in-process`'s drive** (payload mapping, validation, timed mode
//!    switch; no observer, no files): on one thread (`inprocess::drive`) and with the
//!    simulator on a second thread (`inprocess::drive_pipelined`, the same results).

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use bus_schema::ports::PREFIX_ENV;
use esg_model::drift_model::HarmonicDriftModel;
use sensors_sim::scenario::Scenario;
use sensors_sim::simulator::{SimStep, Simulator};
use serde::Serialize;
use ssgc_lab::inprocess;
use ssgc_lab::service_inputs::{a_priori_calibration, service_config};
use ssgc_service::core::estimator::Estimator;
use ssgc_service::pipeline::convert::{aiding_input, esg_input};
use ssgc_service::pipeline::settings::{filter_tuning, prior_from_calibration};

use crate::cli::{Strategy, ThroughputArgs};
use crate::error::BenchError;
use crate::report::Machine;
use crate::samples::{aiding_sample, esg_sample};

/// The label of the a-priori calibration files.
const LABEL: &str = "the bench's scenario";

/// Steps per chunk of the split in-process run (100 000 steps ≈ 17 simulated minutes).
pub const CHUNK: usize = 100_000;

/// One throughput figure.
#[derive(Debug, Clone, Serialize)]
pub struct Figure {
    pub what: String,
    pub simulated_h: f64,
    pub wall_s: f64,
    pub sim_h_per_wall_s: f64,
    pub times_real_time: f64,
    pub ns_per_step: f64,
    /// Total wall time including what the figure excludes (e.g. the experiment's analysis).
    pub total_wall_s: Option<f64>,
}

impl Figure {
    fn new(what: &str, simulated_h: f64, steps: u64, wall_s: f64) -> Figure {
        Figure {
            what: what.to_string(),
            simulated_h,
            wall_s,
            sim_h_per_wall_s: simulated_h / wall_s,
            times_real_time: simulated_h * 3600.0 / wall_s,
            ns_per_step: wall_s * 1e9 / steps.max(1) as f64,
            total_wall_s: None,
        }
    }
}

/// The core of a run as the service builds it from the scenario's config and calibration.
pub fn estimator(scenario: &Scenario) -> Result<Estimator<HarmonicDriftModel>, BenchError> {
    let config = service_config(scenario)?;
    let prior = prior_from_calibration(&a_priori_calibration(scenario, LABEL));
    let start = config.filter.start_mode;
    let mut est = Estimator::with_model(HarmonicDriftModel, prior, start);
    est.set_tuning(filter_tuning(&config));
    est.set_measurement_period_ns(config.measurement_period_ns());
    Ok(est)
}

/// One working step through the service's conversions, as the service does it.
pub fn feed(est: &mut Estimator<HarmonicDriftModel>, step: &SimStep) -> bool {
    if let Some(a) = &step.aiding {
        est.aiding(&aiding_input(&aiding_sample(a)));
    }
    est.step(&esg_input(&esg_sample(&step.esg))).is_ok()
}

/// In-process figures: combined, simulator alone, core alone.
pub fn in_process(scenario: &Scenario, hours: f64) -> Result<Vec<Figure>, BenchError> {
    let rate = scenario.time.working_rate_hz;
    let steps = (hours * 3600.0 * rate).round() as u64;
    let mut scenario = scenario.clone();
    scenario.time.duration_h = scenario.time.duration_h.max(hours);

    tracing::info!("in-process: simulator + core, {hours} h ({steps} steps)");
    let mut est = estimator(&scenario)?;
    let mut sim = Simulator::new(&scenario);
    let start = Instant::now();
    let mut solved = 0u64;
    for step in sim.by_ref().take(steps as usize) {
        solved += u64::from(feed(&mut est, black_box(&step)));
    }
    let combined = start.elapsed().as_secs_f64();
    tracing::info!("in-process: {solved} of {steps} steps solved in {combined:.1} s");

    tracing::info!("in-process: simulator and core timed apart, chunks of {CHUNK}");
    let mut est = estimator(&scenario)?;
    let mut sim = Simulator::new(&scenario);
    let mut chunk: Vec<SimStep> = Vec::with_capacity(CHUNK);
    let (mut sim_s, mut core_s, mut left) = (0.0, 0.0, steps);
    while left > 0 {
        let n = (left as usize).min(CHUNK);
        chunk.clear();
        let t = Instant::now();
        chunk.extend(sim.by_ref().take(n));
        sim_s += t.elapsed().as_secs_f64();
        let t = Instant::now();
        for step in &chunk {
            black_box(feed(&mut est, black_box(step)));
        }
        core_s += t.elapsed().as_secs_f64();
        left -= n as u64;
    }
    let drive_config = service_config(&scenario)?;
    let drive_calibration = a_priori_calibration(&scenario, LABEL);
    let mut drive_scenario = scenario.clone();
    drive_scenario.time.duration_h = hours;
    let mut drives = Vec::new();
    for (what, pipelined) in [
        ("in-process drive, 1 thread (simulator + core)", false),
        ("in-process drive, 2 threads (simulator ‖ core)", true),
    ] {
        tracing::info!("{what}");
        let start = Instant::now();
        let args = (&drive_scenario, &drive_config, &drive_calibration);
        let observe = |v: &inprocess::StepView| {
            black_box(v.result);
            Ok(())
        };
        let driven = if pipelined {
            inprocess::drive_pipelined(args.0, args.1, args.2, observe, |_| {})
        } else {
            inprocess::drive(args.0, args.1, args.2, observe, |_| {})
        }
        .map_err(|e| BenchError::Peer(format!("{what}: {e}")))?;
        let wall = start.elapsed().as_secs_f64();
        drives.push(Figure::new(what, hours, driven.processed, wall));
    }
    let mut figures = vec![
        Figure::new("in-process: simulator + core", hours, steps, combined),
        Figure::new("in-process: simulator alone", hours, steps, sim_s),
        Figure::new(
            "in-process: core alone (pre-generated chunks)",
            hours,
            steps,
            core_s,
        ),
    ];
    figures.extend(drives);
    Ok(figures)
}

/// A copy of the scenario file with `[service] wait_strategy`, in `dir`.
fn scenario_with_strategy(
    path: &Path,
    strategy: Strategy,
    dir: &Path,
) -> Result<PathBuf, BenchError> {
    let text = std::fs::read_to_string(path)
        .map_err(BenchError::io(format!("cannot read {}", path.display())))?;
    if text.lines().any(|l| l.trim() == "[service]") {
        return Err(BenchError::Peer(format!(
            "{} has a [service] section: give its wait strategy there and use --strategies with one value",
            path.display()
        )));
    }
    let copy = dir.join(format!("scenario-{}.toml", strategy.name()));
    let text = format!(
        "{text}\n[service]\nwait_strategy = \"{}\"\n",
        strategy.name()
    );
    std::fs::write(&copy, text)
        .map_err(BenchError::io(format!("cannot write {}", copy.display())))?;
    Ok(copy)
}

/// `ssgc experiment` in lockstep with `strategy`; the figure of its run.
pub fn lockstep(
    ssgc: &Path,
    scenario_path: &Path,
    scenario: &Scenario,
    strategy: Strategy,
    dir: &Path,
) -> Result<Figure, BenchError> {
    let copy = scenario_with_strategy(scenario_path, strategy, dir)?;
    let out = dir.join(format!("experiment-{}", strategy.name()));
    let prefix = format!("ssgcbt{}s{}_", std::process::id(), strategy.name());
    tracing::info!(
        "lockstep: ssgc experiment --scenario {} --out {} ({})",
        scenario_path.display(),
        out.display(),
        strategy.name()
    );
    let start = Instant::now();
    let status = Command::new(ssgc)
        .args(["experiment", "--scenario"])
        .arg(&copy)
        .arg("--out")
        .arg(&out)
        .env(PREFIX_ENV, prefix)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .status()
        .map_err(BenchError::io(format!("cannot run {}", ssgc.display())))?;
    let total = start.elapsed().as_secs_f64();
    if !status.success() {
        return Err(BenchError::Peer(format!(
            "ssgc experiment failed ({status}); see {}",
            out.display()
        )));
    }
    let summary_path = out.join("summary.json");
    let summary: serde_json::Value = std::fs::read_to_string(&summary_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    let run = summary["wall_time_s"].as_f64().unwrap_or(total);
    let processed = summary["esg_processed"].as_u64().unwrap_or(0);
    if processed < scenario.working_steps() {
        tracing::warn!(
            "lockstep ({}): the service processed {processed} of {} steps",
            strategy.name(),
            scenario.working_steps()
        );
    }
    let mut figure = Figure::new(
        &format!(
            "lockstep over the bus (ssgc experiment, {})",
            strategy.name()
        ),
        scenario.time.duration_h,
        scenario.working_steps(),
        run,
    );
    figure.total_wall_s = Some(total);
    Ok(figure)
}

fn table(figures: &[Figure]) -> String {
    let mut out = format!(
        "{:<52} {:>8} {:>9} {:>11} {:>11} {:>9} {:>9}\n",
        "run", "sim h", "wall s", "sim-h/s", "× real", "ns/step", "total s"
    );
    for f in figures {
        out += &format!(
            "{:<52} {:>8.2} {:>9.2} {:>11.2} {:>11.0} {:>9.0} {:>9}\n",
            f.what,
            f.simulated_h,
            f.wall_s,
            f.sim_h_per_wall_s,
            f.times_real_time,
            f.ns_per_step,
            f.total_wall_s
                .map_or("-".to_string(), |t| format!("{t:.1}"))
        );
    }
    out
}

/// Runs the benchmark; prints the table and writes `--json`.
pub fn run(args: &ThroughputArgs) -> Result<(), BenchError> {
    let scenario = Scenario::load(&args.scenario)?;
    let machine = Machine::here();
    let dir = std::env::temp_dir().join(format!("ssgc-bench-throughput-{}", std::process::id()));
    std::fs::create_dir_all(&dir)
        .map_err(BenchError::io(format!("cannot create {}", dir.display())))?;
    let mut figures = Vec::new();
    if !args.no_lockstep {
        let exe = std::env::current_exe().map_err(BenchError::io("cannot find ssgc-bench"))?;
        let ssgc = exe.with_file_name("ssgc");
        if !ssgc.is_file() {
            return Err(BenchError::MissingBinary { path: ssgc });
        }
        for &strategy in &args.strategies {
            let f = lockstep(&ssgc, &args.scenario, &scenario, strategy, &dir)?;
            tracing::info!(
                "{}: {:.1} s, {:.0}× real time",
                f.what,
                f.wall_s,
                f.times_real_time
            );
            figures.push(f);
        }
    }
    let hours = args.hours.unwrap_or(scenario.time.duration_h);
    figures.extend(in_process(&scenario, hours)?);
    println!(
        "ssgc-bench throughput: {} · {} CPUs · {} · {}",
        machine.date_utc,
        machine.nproc,
        machine.cpu_model,
        args.scenario.display()
    );
    println!("{}", table(&figures));
    if let Some(path) = &args.json {
        let json = serde_json::json!({
            "benchmark": "throughput",
            "machine": machine,
            "scenario": args.scenario,
            "figures": figures,
        });
        std::fs::write(path, serde_json::to_string_pretty(&json)?)
            .map_err(BenchError::io(format!("cannot write {}", path.display())))?;
    }
    let _ = std::fs::remove_dir_all(&dir);
    crate::latency::remove_shm(&format!("ssgcbt{}s", std::process::id()));
    Ok(())
}
