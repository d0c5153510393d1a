//! `ssgc experiment --record` / `--replay` and `ssgc analyze --recording` (issue 15): a run
//! recorded over the bus and in-process, replayed over the bus and in-process, gives
//! `estimate.csv` byte for byte; the recorder loses nothing in lockstep (attitude included);
//! the analysis of a recording matches the experiment's; a recording without truth or without
//! the service's inputs is handled with one line.

use std::path::{Path, PathBuf};
use std::time::Duration;

use bus_schema::{AttitudeSolution, EsgSample};
use ssgc_recorder::{Compression, Recorded, RecordingWriter};
use ssgc_tests::client_helpers::{run_limited, ssgc, unique_prefix};

const LIMIT: Duration = Duration::from_secs(300);

fn scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../sensors-sim/tests/data/short.toml")
}

fn out_dir(test: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("recording-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `ssgc args…` on a bus of its own; its stdout, after asserting exit 0.
fn run_ok(test: &str, args: &[&str]) -> String {
    let prefix = unique_prefix(test);
    let (output, elapsed) = run_limited(&mut ssgc(&prefix, args), LIMIT);
    assert_eq!(
        output.status.code(),
        Some(0),
        "ssgc {args:?} failed after {elapsed:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn same_file(a: &Path, b: &Path) {
    let (x, y) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    assert!(x.len() > 1000, "{} is nearly empty", a.display());
    assert!(x == y, "{} and {} differ", a.display(), b.display());
}

#[test]
fn a_recorded_run_replays_to_the_same_estimates_over_the_bus_and_in_process() {
    let dir = out_dir("bus");
    let (a, b, c, g) = (dir.join("A"), dir.join("B"), dir.join("C"), dir.join("G"));
    let s = scenario();
    let text = run_ok(
        "recbus",
        &[
            "experiment",
            "--scenario",
            s.to_str().unwrap(),
            "--out",
            a.to_str().unwrap(),
            "--record",
        ],
    );
    // Lossless in lockstep: every topic complete, the attitude too.
    for line in [
        "ssgc/esg: received 18000 (seq 0..17999), missed 0,",
        "ssgc/aiding: received 180 (seq 0..179), missed 0,",
        "ssgc/truth: received 180 (seq 0..179), missed 0,",
    ] {
        assert!(text.contains(line), "{line} not in:\n{text}");
    }
    let attitude = text
        .lines()
        .find(|l| l.contains("ssgc/attitude: received"))
        .unwrap_or_else(|| panic!("no attitude line in:\n{text}"));
    assert!(attitude.contains(", missed 0,"), "{attitude}");
    let run = a.join("run.mcap");
    let mcap = run.to_str().unwrap();

    run_ok(
        "repbus",
        &["experiment", "--replay", mcap, "--out", b.to_str().unwrap()],
    );
    run_ok(
        "repinp",
        &[
            "experiment",
            "--replay",
            mcap,
            "--out",
            c.to_str().unwrap(),
            "--in-process",
        ],
    );
    same_file(&a.join("estimate.csv"), &b.join("estimate.csv"));
    same_file(&a.join("estimate.csv"), &c.join("estimate.csv"));
    let analysis = json(&a.join("summary.json"))["analysis"].clone();
    for d in [&b, &c] {
        assert_eq!(json(&d.join("summary.json"))["analysis"], analysis);
        assert!(d.join("fig3d.png").exists());
    }
    assert_eq!(json(&b.join("summary.json"))["seed"], 7); // short.toml's

    // The recording alone: the heading figures of the experiment from the attitude.
    run_ok(
        "anarec",
        &["analyze", "--recording", mcap, "--out", g.to_str().unwrap()],
    );
    let summary = json(&g.join("summary.json"));
    assert_eq!(summary["analysis"]["heading"], analysis["heading"]);
    assert!(g.join("fig3d.png").exists() && g.join("attitude.csv").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_in_process_recording_replays_over_the_bus_to_the_same_estimates() {
    let dir = out_dir("inproc");
    let (d, e) = (dir.join("D"), dir.join("E"));
    let s = scenario();
    run_ok(
        "recinp",
        &[
            "experiment",
            "--in-process",
            "--record",
            "--seed",
            "11",
            "--scenario",
            s.to_str().unwrap(),
            "--out",
            d.to_str().unwrap(),
        ],
    );
    let run = d.join("run.mcap");
    run_ok(
        "repbus2",
        &[
            "experiment",
            "--replay",
            run.to_str().unwrap(),
            "--out",
            e.to_str().unwrap(),
        ],
    );
    same_file(&d.join("estimate.csv"), &e.join("estimate.csv"));
    // The seed of the run, not the scenario file's, travels with the recording.
    assert_eq!(json(&e.join("summary.json"))["seed"], 11);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A recording of ESG samples and attitude only, as `ssgc record --services esg,attitude`
/// makes of a vessel's run: no truth, no attachments.
fn recording_without_truth(path: &Path) {
    let mut w = RecordingWriter::create(path, Compression::Zstd, "test").unwrap();
    let t0 = 1_773_964_800_000_000_000u64;
    for k in 0..600u64 {
        let t_ns = t0 + k * 10_000_000;
        let esg = EsgSample {
            seq: k,
            t_ns,
            h1_pickoff: [0.0, 0.0, 1.0],
            ..EsgSample::default()
        };
        w.write(&Recorded::Esg(esg), t_ns).unwrap();
        let a = AttitudeSolution {
            seq: k,
            t_ns,
            heading_rad: 0.5,
            heading_sigma_rad: 1e-3 / (1.0 + k as f64),
            mode: bus_schema::MODE_CORRECTION,
            flags: AttitudeSolution::VALID,
            ..AttitudeSolution::default()
        };
        w.write(&Recorded::Attitude(a), t_ns).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn a_recording_without_truth_or_inputs_is_analysed_or_refused_in_one_line() {
    let dir = out_dir("notruth");
    let file = dir.join("vessel.mcap");
    recording_without_truth(&file);
    let out = dir.join("H");
    let text = run_ok(
        "anano",
        &[
            "analyze",
            "--recording",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(text.contains("no truth"), "{text}");
    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["truth"], false);
    assert_eq!(summary["attitude_rows"], 600);
    assert_eq!(summary["valid_share"], 1.0);
    assert!(out.join("heading.png").exists() && out.join("heading_sigma.png").exists());

    // Replaying it needs the service's inputs: from the recording, or --scenario.
    let prefix = unique_prefix("repno");
    let out_i = dir.join("I");
    let args = [
        "experiment",
        "--replay",
        file.to_str().unwrap(),
        "--out",
        out_i.to_str().unwrap(),
    ];
    let (output, _) = run_limited(&mut ssgc(&prefix, &args), LIMIT);
    let stderr = String::from_utf8_lossy(&output.stderr);
    // ssgc's exit codes: 1 for a file it cannot use (2 means no service on the bus).
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("holds no service.toml"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
