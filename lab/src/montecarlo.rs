//! `ssgc montecarlo --scenario FILE.toml --runs N --out DIR [--threads T]`: N runs of the
//! simulator and the estimation core in this process ([`crate::inprocess::drive`]), seeds
//! `first_seed .. first_seed + N`, spread over T threads, and the filter's consistency over
//! them. Writes into DIR:
//!
//! | file | holds |
//! |---|---|
//! | `montecarlo.json` | options, wall time and the [`ensemble::Summary`]: heading RMS, ±3σ containment of the heading and of every state, NEES statistics |
//! | `epochs.csv` | per epoch of the grid: mean error, RMS error and mean σ of the heading and of every state, average NEES of the heading, the full state and the informed subspace with their 95 % χ² bounds |
//! | `runs.csv` | per run: heading RMS, containment, final error, updates, gated |
//! | `heading_runs.png` | the heading error of every run with the mean ±3σ envelope |
//! | `nees.png` | the average NEES against its bounds |
//!
//! **Initial errors.** With `--initial-errors drawn` (the default) every run draws its
//! a-priori errors (coefficients, misalignment, C_ENH and, for a correction-mode start, the
//! coarse heading) from the prior the filter is given, N(0, σ²) with the scenario's σ, from
//! ChaCha8 stream [`PRIOR_STREAM`] of its seed: the truth is then a sample of the filter's own
//! prior, which a NEES test needs. `scenario` keeps the scenario's fixed errors (every run has
//! the same a-priori error; only the sensor noise changes), which makes the NEES of the
//! unobservable directions deterministic, not χ².
//!
//! **Determinism.** A run depends on its seed only; runs are summed in seed order
//! ([`ensemble::Ensemble`]), so the results do not depend on the thread count (a test checks).
//!
//! ```no_run
//! use ssgc_lab::montecarlo::{simulate, InitialErrors, Options};
//! use sensors_sim::scenario::Scenario;
//!
//! let scenario = Scenario::load("scenarios/mc-6h-correction.toml").unwrap();
//! let options = Options { runs: 4, threads: 2, ..Options::default() };
//! let result = simulate(&scenario, &options).unwrap();
//! println!("heading RMS {:.2}′", result.summary().heading_rms_arcmin);
//! ```

pub mod chi2;
pub mod ensemble;
pub mod figures;
pub mod probe;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use rand::Rng as _;
use rand::SeedableRng as _;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use sensors_sim::scenario::{FilterMode, Scenario, ScenarioError};
use ssgc_service::core::state::{N, STATE_NAMES};
use ssgc_service::files::{Calibration, CalibrationError, ConfigError};

use crate::inprocess::{drive, InProcessError};
use crate::service_inputs::{a_priori_calibration, service_config};
use ensemble::{display_unit, Ensemble, EpochRow, Summary};
use probe::{Probe, RunRecord};

/// The ChaCha8 stream of a run's seed that draws its a-priori errors (the simulator's noise
/// streams are 1–6, `sensors_sim::streams`).
pub const PRIOR_STREAM: u64 = 100;

/// Where a run's a-priori errors come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum InitialErrors {
    /// Drawn per run from the prior N(0, σ²) the filter is given.
    #[default]
    Drawn,
    /// The scenario's fixed a-priori errors in every run.
    Scenario,
}

/// The options of a Monte Carlo experiment.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Options {
    /// Number of runs.
    pub runs: u64,
    /// Seed of the first run; run k has seed `first_seed + k`.
    pub first_seed: u64,
    /// Worker threads.
    pub threads: usize,
    /// Epoch grid, s.
    pub grid_s: f64,
    /// Start of the evaluation, h (NEES shares, containment, RMS).
    pub skip_h: f64,
    /// Overrides the scenario's duration, h.
    pub duration_h: Option<f64>,
    /// Where the a-priori errors come from.
    pub initial_errors: InitialErrors,
    /// Show a progress bar.
    pub progress: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            runs: 50,
            first_seed: 1,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            grid_s: 60.0,
            skip_h: 1.0,
            duration_h: None,
            initial_errors: InitialErrors::Drawn,
            progress: false,
        }
    }
}

/// Why a Monte Carlo experiment failed.
#[derive(Debug, thiserror::Error)]
pub enum MonteCarloError {
    /// The scenario could not be read or is invalid.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The scenario's service config could not be derived.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The scenario's calibration file could not be read.
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    /// Drawn initial errors need the scenario's own a-priori errors, not a calibration file.
    #[error("--initial-errors drawn needs a scenario without filter.calibration_in")]
    DrawnWithCalibrationFile,
    /// The options make no experiment.
    #[error("invalid options: {0}")]
    Options(&'static str),
    /// A run failed (or was stopped by a signal).
    #[error("run with seed {seed}: {source}")]
    Run {
        /// Its seed.
        seed: u64,
        /// The cause.
        source: InProcessError,
    },
    /// The Ctrl-C handlers could not be installed.
    #[error(transparent)]
    Signal(#[from] crate::signals::SignalError),
    /// An output could not be written.
    #[error("cannot write {}: {message}", path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// The cause.
        message: String,
    },
}

impl crate::exit::Failure for MonteCarloError {}

/// The scenario of run `seed`: its seed, the duration override and, with
/// [`InitialErrors::Drawn`], a-priori errors drawn from the prior.
pub fn run_scenario(
    base: &Scenario,
    seed: u64,
    options: &Options,
) -> Result<Scenario, MonteCarloError> {
    let mut s = base.clone();
    s.seed = seed;
    if let Some(h) = options.duration_h {
        s.time.duration_h = h;
    }
    if options.initial_errors == InitialErrors::Scenario {
        return Ok(s);
    }
    if s.filter.calibration_in.is_some() {
        return Err(MonteCarloError::DrawnWithCalibrationFile);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(PRIOR_STREAM);
    let mut z = || rng.sample::<f64, _>(StandardNormal);
    // σ first (their defaults depend on the errors), then errors = σ · z.
    let coefficient_sigmas = s.a_priori_coefficient_sigmas_deg_h();
    let misalignment_sigmas = s
        .a_priori_misalignment_sigma_rad()
        .map(|r| r.to_degrees() * 60.0);
    let c_enh_sigmas = s.a_priori_c_enh_sigma_deg_h();
    let heading_sigma = s.initial_heading_sigma_arcmin();
    let f = &mut s.filter;
    f.a_priori_sigma_deg_h = Some(coefficient_sigmas);
    f.a_priori_misalignment_sigma_arcmin = Some(misalignment_sigmas);
    f.a_priori_c_enh_sigma_deg_h = Some(c_enh_sigmas);
    f.a_priori_error_deg_h = coefficient_sigmas.map(|sig| sig * z());
    f.a_priori_misalignment_error_arcmin = Some(misalignment_sigmas.map(|sig| sig * z()));
    f.a_priori_c_enh_error_deg_h = Some(c_enh_sigmas.map(|sig| sig * z()));
    if f.mode == FilterMode::Correction {
        f.initial_heading_sigma_arcmin = Some(heading_sigma);
        f.initial_heading_error_arcmin = heading_sigma * z();
    }
    Ok(s)
}

/// One run: the scenario of `seed`, its service inputs in memory, the probe.
pub fn run_one(
    base: &Scenario,
    seed: u64,
    options: &Options,
    progress: &dyn Fn(u64),
) -> Result<RunRecord, MonteCarloError> {
    let scenario = run_scenario(base, seed, options)?;
    let config = service_config(&scenario)?;
    let calibration = match &scenario.filter.calibration_in {
        Some(path) => Calibration::load(path)?,
        None => a_priori_calibration(&scenario, "ssgc montecarlo"),
    };
    let duration_s = scenario.time.duration_h * 3600.0;
    let mut probe = Probe::new(seed, options.grid_s, options.skip_h * 3600.0, duration_s);
    let mut last = 0;
    drive(
        &scenario,
        &config,
        &calibration,
        |v| {
            probe.observe(v);
            Ok(())
        },
        |i| {
            progress(i - last);
            last = i;
        },
    )
    .map_err(|source| MonteCarloError::Run { seed, source })?;
    progress(scenario.working_steps().saturating_sub(last));
    Ok(probe.finish())
}

/// The result of [`simulate`].
#[derive(Debug, Clone)]
pub struct MonteCarlo {
    /// The options used.
    pub options: Options,
    /// The runs, summed in seed order.
    pub ensemble: Ensemble,
    /// Wall time.
    pub wall: Duration,
}

impl MonteCarlo {
    /// The figures over the evaluated part.
    pub fn summary(&self) -> Summary {
        self.ensemble.summary(self.options.skip_h)
    }
}

/// Runs the experiment (no files).
pub fn simulate(base: &Scenario, options: &Options) -> Result<MonteCarlo, MonteCarloError> {
    if options.runs == 0 || options.threads == 0 {
        return Err(MonteCarloError::Options("--runs and --threads must be ≥ 1"));
    }
    if options.grid_s.is_nan() || options.grid_s < 1.0 {
        return Err(MonteCarloError::Options("the epoch grid must be ≥ 1 s"));
    }
    let started = Instant::now();
    let steps = run_scenario(base, options.first_seed, options)?.working_steps();
    let bar = if options.progress {
        let bar = ProgressBar::new(steps * options.runs);
        bar.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {percent:>3}% of {msg} runs, eta {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar.set_message(options.runs.to_string());
        bar
    } else {
        ProgressBar::hidden()
    };
    let next = AtomicU64::new(0);
    let (tx, rx) = crossbeam::channel::unbounded::<(u64, Result<RunRecord, MonteCarloError>)>();
    let mut ensemble = Ensemble::default();
    let mut failure = None;
    crossbeam::thread::scope(|scope| {
        for _ in 0..options.threads.min(options.runs as usize) {
            let (tx, next, bar) = (tx.clone(), &next, bar.clone());
            scope.spawn(move |_| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= options.runs {
                    break;
                }
                let seed = options.first_seed + k;
                let result = run_one(base, seed, options, &|n| bar.inc(n));
                let stop = result.is_err();
                if tx.send((k, result)).is_err() || stop {
                    // A failed run stops this worker; the others finish their current run.
                    next.store(options.runs, Ordering::Relaxed);
                    break;
                }
            });
        }
        drop(tx);
        // Merge in seed order as the runs arrive (at most ~threads records wait).
        let mut waiting = BTreeMap::new();
        let mut merged = 0;
        for (k, result) in rx {
            match result {
                Ok(record) => {
                    waiting.insert(k, record);
                }
                Err(e) => {
                    failure.get_or_insert(e);
                }
            }
            while let Some(record) = waiting.remove(&merged) {
                ensemble.add(&record);
                merged += 1;
            }
        }
    })
    .map_err(|_| MonteCarloError::Options("a worker thread panicked"))?;
    bar.finish_and_clear();
    if let Some(e) = failure {
        return Err(e);
    }
    Ok(MonteCarlo {
        options: options.clone(),
        ensemble,
        wall: started.elapsed(),
    })
}

/// `ssgc montecarlo`: runs, writes the files, prints the figures; returns the exit code.
pub fn run(scenario_path: &Path, out: &Path, options: &Options) -> Result<u8, MonteCarloError> {
    crate::signals::install()?;
    let scenario = Scenario::load(scenario_path)?;
    let mc = simulate(&scenario, options)?;
    write_outputs(&mc, scenario_path, out)?;
    print_summary(&mc.summary(), mc.wall, out);
    Ok(crate::exit::OK)
}

fn output_error(path: &Path) -> impl Fn(String) -> MonteCarloError + '_ {
    move |message| MonteCarloError::Output {
        path: path.to_path_buf(),
        message,
    }
}

/// Writes `montecarlo.json`, `epochs.csv`, `runs.csv` and the figures into `out`.
pub fn write_outputs(
    mc: &MonteCarlo,
    scenario_path: &Path,
    out: &Path,
) -> Result<(), MonteCarloError> {
    std::fs::create_dir_all(out).map_err(|e| output_error(out)(e.to_string()))?;
    let rows = mc.ensemble.rows();
    write_epochs_csv(&rows, &out.join("epochs.csv"))?;
    write_runs_csv(mc, &out.join("runs.csv"))?;
    let doc = serde_json::json!({
        "scenario": scenario_path.display().to_string(),
        "options": mc.options,
        "seeds": [mc.options.first_seed, mc.options.first_seed + mc.options.runs - 1],
        "wall_time_s": mc.wall.as_secs_f64(),
        "definitions": {
            "nees_bounds": "95 % two-sided: chi2.ppf(0.025 | 0.975, total dof over the runs) / runs",
            "full_nees": "x' P+ x over the numerical rank of P (eigenvalues of the prior-scaled P above 1e-12 of the largest)",
            "informed_nees": "x' P+ x over the directions whose variance fell below 0.5 of the prior (prior-scaled eigenvectors of P)",
            "tilt_nees": "(roll, pitch) error' P_tilt^-1 (roll, pitch) error, 2 dof, P_tilt the ESG filter's consider P_ee plus its white roll/pitch variance",
            "containment": "share of the 1 Hz instants of all runs after evaluated_from_h with |error| <= 3 sigma",
            "heading_rms_arcmin": "1 Hz heading error of all runs after evaluated_from_h",
            "steady_heading_rms_arcmin": "1 Hz heading error of all runs over the last 40 % of the run",
        },
        "summary": mc.summary(),
    });
    let path = out.join("montecarlo.json");
    let text = serde_json::to_string_pretty(&doc).unwrap_or_default() + "\n";
    std::fs::write(&path, text).map_err(|e| output_error(&path)(e.to_string()))?;
    figures::heading_runs(
        &mc.ensemble,
        &rows,
        mc.options.skip_h,
        &out.join("heading_runs.png"),
    )
    .map_err(|e| output_error(&e.path.clone())(e.message))?;
    figures::nees(&rows, mc.options.skip_h, &out.join("nees.png"))
        .map_err(|e| output_error(&e.path.clone())(e.message))?;
    Ok(())
}

fn write_epochs_csv(rows: &[EpochRow], path: &Path) -> Result<(), MonteCarloError> {
    let fail = output_error(path);
    let mut w = csv::Writer::from_path(path).map_err(|e| fail(e.to_string()))?;
    let mut header: Vec<String> = [
        "t_h",
        "mode",
        "runs",
        "heading_mean_err_arcmin",
        "heading_rms_err_arcmin",
        "heading_mean_sigma_arcmin",
        "heading_in3sigma_share",
        "heading_nees",
        "heading_nees_lo",
        "heading_nees_hi",
        "full_nees",
        "full_nees_lo",
        "full_nees_hi",
        "full_dof",
        "informed_nees",
        "informed_nees_lo",
        "informed_nees_hi",
        "informed_dof",
    ]
    .map(String::from)
    .to_vec();
    for (i, name) in STATE_NAMES.iter().enumerate() {
        let unit = display_unit(i).replace('/', "_");
        for what in ["mean_err", "rms_err", "mean_sigma"] {
            header.push(format!("{name}_{what}_{unit}"));
        }
    }
    w.write_record(&header).map_err(|e| fail(e.to_string()))?;
    for r in rows {
        let mut rec = vec![
            format!("{:.6}", r.t_h),
            r.mode.to_string(),
            r.runs.to_string(),
        ];
        let num = |v: f64| format!("{v:.6e}");
        rec.extend(
            [
                r.heading_mean_error,
                r.heading_rms_error,
                r.heading_mean_sigma,
                r.heading_inside_3sigma,
                r.heading_nees.value,
                r.heading_nees.lower,
                r.heading_nees.upper,
                r.full_nees.value,
                r.full_nees.lower,
                r.full_nees.upper,
                r.full_dof,
                r.informed_nees.value,
                r.informed_nees.lower,
                r.informed_nees.upper,
                r.informed_dof,
            ]
            .map(num),
        );
        for i in 0..N {
            rec.extend(
                [
                    r.state_mean_error[i],
                    r.state_rms_error[i],
                    r.state_mean_sigma[i],
                ]
                .map(num),
            );
        }
        w.write_record(&rec).map_err(|e| fail(e.to_string()))?;
    }
    w.flush().map_err(|e| fail(e.to_string()))
}

fn write_runs_csv(mc: &MonteCarlo, path: &Path) -> Result<(), MonteCarloError> {
    let fail = output_error(path);
    let mut w = csv::Writer::from_path(path).map_err(|e| fail(e.to_string()))?;
    for r in mc.ensemble.runs() {
        w.serialize(r).map_err(|e| fail(e.to_string()))?;
    }
    w.flush().map_err(|e| fail(e.to_string()))
}

fn print_summary(s: &Summary, wall: Duration, out: &Path) {
    println!(
        "{} runs in {:.0} s; from {:.1} h: heading RMS {:.3}′ (steady {:.3}′), \
         heading inside ±3σ {:.2} %",
        s.runs,
        wall.as_secs_f64(),
        s.evaluated_from_h,
        s.heading_rms_arcmin,
        s.steady_heading_rms_arcmin,
        100.0 * s.heading_inside_3sigma
    );
    for (name, n) in [
        ("heading", &s.heading_nees),
        ("full state", &s.full_nees),
        ("informed", &s.informed_nees),
        ("tilt", &s.tilt_nees),
    ] {
        println!(
            "average NEES {name:>10} (dof {:.1}): inside its 95 % band at {:.1} % of {} epochs \
             ({:.1} % above, {:.1} % below), mean NEES/dof {:.3}",
            n.mean_dof,
            100.0 * n.inside_share,
            n.epochs,
            100.0 * n.above_share,
            100.0 * n.below_share,
            n.mean_per_dof
        );
    }
    println!(
        "roll and pitch inside ±3σ (the tilt σ the ESG filter takes) {:.2} %",
        100.0 * s.tilt_inside_3sigma
    );
    println!(
        "montecarlo.json, epochs.csv, runs.csv and 2 figures in {}",
        out.display()
    );
}
