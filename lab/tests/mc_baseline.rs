//! The accuracy baseline: a short Monte Carlo of a 6 h correction and a 6 h calibration run, and
//! of the correction with the FOG IMU vertical (`scenarios/mc-6h-*.toml`, seeds 1–10, a-priori
//! errors drawn from the prior), whose heading
//! RMS, NEES and ±3σ containment are compared with `lab/tests/baselines/mc.json`:
//!
//! - a figure **worse** by more than 10 % fails (the filter got worse);
//! - a figure **better** by more than 25 % fails too: an improvement that large must be
//!   recorded, by regenerating the baseline in the same commit:
//!
//!   `SSGC_UPDATE_BASELINE=1 cargo test --release -p ssgc-lab --test mc_baseline`
//!
//! "Worse" is larger for the RMS, smaller for a share inside bounds, and farther from 1 for a
//! NEES per dof (|x − 1| grown by more than 10 % of the baseline value). The runs depend on the
//! seeds only (the second test checks the thread-count independence bit for bit), so the
//! figures are the same on every machine with the same floating-point results.

use std::path::PathBuf;

use sensors_sim::scenario::Scenario;
use ssgc_lab::montecarlo::{simulate, InitialErrors, MonteCarlo, Options};

const RUNS: u64 = 10;
const WORSE: f64 = 0.10;
const BETTER: f64 = 0.25;

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(path)
}

fn baseline_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/baselines/mc.json")
}

fn options(runs: u64, threads: usize) -> Options {
    Options {
        runs,
        first_seed: 1,
        threads,
        grid_s: 60.0,
        skip_h: 1.0,
        duration_h: None,
        initial_errors: InitialErrors::Drawn,
        progress: false,
    }
}

fn run(scenario: &str, options: &Options) -> MonteCarlo {
    let scenario = Scenario::load(repo(scenario)).expect("scenario");
    simulate(&scenario, options).expect("monte carlo")
}

/// Which way a figure is better.
#[derive(Debug, Clone, Copy)]
enum Sense {
    /// Lower is better (RMS).
    Lower,
    /// Higher is better (shares inside bounds).
    Higher,
    /// Nearer 1 is better (NEES per dof).
    NearOne,
}

/// The figures of one scenario, with their sense.
fn figures(mc: &MonteCarlo) -> Vec<(&'static str, Sense, f64)> {
    let s = mc.summary();
    let dh1 = s.state_inside_3sigma["dh1"].as_f64().unwrap_or(f64::NAN);
    vec![
        ("heading_rms_arcmin", Sense::Lower, s.heading_rms_arcmin),
        (
            "heading_inside_3sigma",
            Sense::Higher,
            s.heading_inside_3sigma,
        ),
        ("dh1_inside_3sigma", Sense::Higher, dh1),
        (
            "heading_nees_per_dof",
            Sense::NearOne,
            s.heading_nees.mean_per_dof,
        ),
        (
            "heading_nees_inside_share",
            Sense::Higher,
            s.heading_nees.inside_share,
        ),
        (
            "informed_nees_per_dof",
            Sense::NearOne,
            s.informed_nees.mean_per_dof,
        ),
        (
            "full_nees_per_dof",
            Sense::NearOne,
            s.full_nees.mean_per_dof,
        ),
    ]
}

/// `Some(message)` when `now` differs from `was` beyond the tolerances.
fn judge(name: &str, sense: Sense, was: f64, now: f64) -> Option<String> {
    if !now.is_finite() || !was.is_finite() {
        return Some(format!("{name}: {now} (baseline {was}): not comparable"));
    }
    // Positive: worse, as a fraction of the baseline value.
    let worse = match sense {
        Sense::Lower => (now - was) / was,
        Sense::Higher => (was - now) / was,
        Sense::NearOne => ((now - 1.0).abs() - (was - 1.0).abs()) / was,
    };
    if worse > WORSE {
        Some(format!(
            "{name}: {now:.4} is worse than the baseline {was:.4} by {:.1} % (> {:.0} %)",
            100.0 * worse,
            100.0 * WORSE
        ))
    } else if -worse > BETTER {
        Some(format!(
            "{name}: {now:.4} is better than the baseline {was:.4} by {:.1} % (> {:.0} %): \
             regenerate the baseline in this commit (SSGC_UPDATE_BASELINE=1)",
            -100.0 * worse,
            100.0 * BETTER
        ))
    } else {
        None
    }
}

#[test]
fn accuracy_stays_at_the_baseline() {
    // The IMU vertical's case has the state figures too since the consider state of the
    // vertical's tilt (docs/vertical.md §6): full-state NEES/dof 1.4, informed 2.5 (from 146
    // and 499), not yet in their bands (docs/filter-tuning.md); they guard against a return.
    let scenarios = [
        ("correction_6h", "scenarios/mc-6h-correction.toml", false),
        ("calibration_6h", "scenarios/mc-6h-calibration.toml", false),
        (
            "correction_6h_fog",
            "scenarios/mc-6h-correction-fog.toml",
            false,
        ),
    ];
    let mut measured = serde_json::Map::new();
    let mut judged = Vec::new();
    for (key, file, heading_only) in scenarios {
        let mut figs = figures(&run(file, &options(RUNS, 2)));
        if heading_only {
            figs.retain(|(name, _, _)| name.starts_with("heading_"));
        }
        eprintln!("{key}: {figs:?}");
        let values: serde_json::Map<String, serde_json::Value> = figs
            .iter()
            .map(|(name, _, v)| ((*name).to_owned(), serde_json::json!(v)))
            .collect();
        measured.insert(
            key.to_owned(),
            serde_json::json!({ "scenario": file, "runs": RUNS, "figures": values }),
        );
        judged.push((key, file, figs));
    }
    let path = baseline_path();
    let doc = serde_json::json!({
        "regenerate": "SSGC_UPDATE_BASELINE=1 cargo test --release -p ssgc-lab --test mc_baseline",
        "options": "seeds 1-10, a-priori errors drawn from the prior, 60 s grid, evaluated from 1 h",
        "scenarios": measured,
    });
    let text = serde_json::to_string_pretty(&doc).unwrap() + "\n";
    // The figures of this run, also when they fail the comparison (for the review).
    let last = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("mc-baseline-measured.json");
    let _ = std::fs::write(&last, &text);
    if std::env::var_os("SSGC_UPDATE_BASELINE").is_some() {
        std::fs::write(&path, text).unwrap();
        eprintln!("baseline written to {}", path.display());
        return;
    }
    let text = std::fs::read_to_string(&path).expect("lab/tests/baselines/mc.json");
    let baseline: serde_json::Value = serde_json::from_str(&text).expect("baseline JSON");
    let mut failures = Vec::new();
    for (key, file, figs) in judged {
        for (name, sense, now) in figs {
            let was = baseline["scenarios"][key]["figures"][name]
                .as_f64()
                .unwrap_or(f64::NAN);
            if let Some(m) = judge(name, sense, was, now) {
                failures.push(format!("{file}: {m}"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let mut short = options(3, 1);
    short.duration_h = Some(1.5);
    short.skip_h = 0.5;
    let one = run("scenarios/mc-6h-correction.toml", &short);
    short.threads = 3;
    let three = run("scenarios/mc-6h-correction.toml", &short);
    let json = |mc: &MonteCarlo| {
        serde_json::to_string(&(mc.ensemble.rows(), mc.ensemble.runs(), mc.summary())).unwrap()
    };
    assert_eq!(json(&one), json(&three));
    assert_eq!(one.ensemble.runs().len(), 3);
}

#[test]
fn the_judge_fails_both_ways() {
    assert!(judge("rms", Sense::Lower, 1.0, 1.05).is_none());
    assert!(judge("rms", Sense::Lower, 1.0, 1.11).is_some());
    assert!(judge("rms", Sense::Lower, 1.0, 0.8).is_none());
    assert!(judge("rms", Sense::Lower, 1.0, 0.7).is_some());
    assert!(judge("share", Sense::Higher, 0.99, 0.95).is_none());
    assert!(judge("share", Sense::Higher, 0.99, 0.85).is_some());
    assert!(judge("nees", Sense::NearOne, 1.2, 1.3).is_none());
    assert!(judge("nees", Sense::NearOne, 1.2, 1.4).is_some());
    assert!(judge("nees", Sense::NearOne, 2.0, 1.0).is_some());
    assert!(judge("nees", Sense::NearOne, 1.0, f64::NAN).is_some());
}
