//! The `ssgc` client as a user runs it: the binaries of this build (`cargo build --release
//! --workspace` first), each test on a bus of its own (`SSGC_IOX2_PREFIX`).
//!
//! - no service: `heading`, `status`, `mode` exit 2 at once with one line; a topic without a
//!   publisher (a dead service's leftover) also exits 2, after at most ~1 s;
//! - a fake service in a thread: the heading line and JSON, exit 3 on a stale solution, the
//!   status, control accepted (0) and rejected (1);
//! - `ssgc up` on a short scenario: the heading shows, `ssgc heading` answers, SIGINT stops
//!   everything (exit 0, no child left, nothing left on the bus);
//! - `ssgc experiment` on a 0.1 h scenario: truth.csv, estimate.csv, summary.json, the PNGs;
//! - `watch --json`: one JSON object a line; subcommands run by other executables (`ssgc-lab`,
//!   `ssgc-<name>`), a missing one a one-line usage error.

use std::io::BufRead as _;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bus_schema::{AttitudeSolution, Mode};
use ssgc_tests::client_helpers::{
    bus_leftovers, children_of, process_exists, remove_prefix_segment, run_limited, send_signal,
    ssgc, unique_prefix, wait_limited, FakeAttitude, FakeService,
};

fn short_scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/client-short.toml")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn without_a_service_the_bus_commands_exit_2_at_once_with_one_line() {
    let prefix = unique_prefix("noservice");
    for (args, topic) in [
        (&["heading"][..], "ssgc/attitude"),
        (&["heading", "--json"][..], "ssgc/attitude"),
        (&["status"][..], "ssgc/status"),
        (&["watch"][..], "ssgc/attitude"),
        (&["mode", "correction"][..], "ssgc/control"),
        (&["reset"][..], "ssgc/control"),
    ] {
        let (out, elapsed) = run_limited(&mut ssgc(&prefix, args), Duration::from_secs(5));
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(
            elapsed < Duration::from_secs(1),
            "{args:?} took {elapsed:?}"
        );
        assert_eq!(
            text(&out.stderr),
            format!("ssgc: no gyrocompass service on the bus ({topic} not found)\n")
        );
        assert!(out.stdout.is_empty());
    }
    remove_prefix_segment(&prefix);
}

#[test]
fn a_topic_without_publisher_counts_as_no_service() {
    let prefix = unique_prefix("stale");
    let _leftover = FakeService::start(&prefix, None);
    let (out, elapsed) = run_limited(&mut ssgc(&prefix, &["heading"]), Duration::from_secs(5));
    assert_eq!(out.status.code(), Some(2));
    assert!(elapsed < Duration::from_millis(1_500), "{elapsed:?}");
    assert_eq!(
        text(&out.stderr),
        "ssgc: no gyrocompass service on the bus (ssgc/attitude has no publisher)\n"
    );
    drop(_leftover);
    remove_prefix_segment(&prefix);
}

#[test]
fn unknown_options_are_one_line() {
    let (out, _) = run_limited(
        &mut ssgc("unused_", &["heading", "--bogus"]),
        Duration::from_secs(5),
    );
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        text(&out.stderr),
        "ssgc: unexpected argument '--bogus' found (see ssgc --help)\n"
    );
}

#[test]
fn heading_status_and_control_against_a_fake_service() {
    let prefix = unique_prefix("fake");
    let fake = FakeService::start(
        &prefix,
        Some(FakeAttitude {
            heading_deg: 30.0123,
            mode: Mode::Correction,
            flags: AttitudeSolution::VALID,
        }),
    );
    let limit = Duration::from_secs(5);
    let (out, elapsed) = run_limited(&mut ssgc(&prefix, &["heading"]), limit);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert_eq!(
        text(&out.stdout),
        "heading 30.0123° (30°00.7′) σ 1.2′  pitch -1.23°  roll 4.56°  mode CORRECTION  flags VALID\n"
    );
    assert!(elapsed < Duration::from_millis(500), "{elapsed:?}");

    let (out, _) = run_limited(&mut ssgc(&prefix, &["heading", "--json"]), limit);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert!((v["heading_deg"].as_f64().unwrap() - 30.0123).abs() < 1e-9);
    assert_eq!(v["mode"], "correction");
    assert_eq!(v["flags"], serde_json::json!(["VALID"]));
    for key in [
        "heading_rad",
        "sigma_arcmin",
        "pitch_rad",
        "roll_rad",
        "source_seq",
        "t_ns",
    ] {
        assert!(!v[key].is_null(), "{key}");
    }

    let (out, _) = run_limited(&mut ssgc(&prefix, &["status"]), limit);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let status = text(&out.stdout);
    assert!(status.starts_with("mode CORRECTION (startup)"), "{status}");
    assert!(status.contains("step p50 12.3"), "{status}");
    let (out, _) = run_limited(&mut ssgc(&prefix, &["status", "--json"]), limit);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["counters"]["rejected"]["non_finite"], 0);

    let (out, _) = run_limited(&mut ssgc(&prefix, &["mode", "calibration"]), limit);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert_eq!(text(&out.stdout), "accepted: mode calibration\n");
    let (out, _) = run_limited(&mut ssgc(&prefix, &["save-calibration"]), limit);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        text(&out.stdout),
        "rejected (not_allowed_in_mode): not in the fake\n"
    );
    drop(fake);
    remove_prefix_segment(&prefix);
}

#[test]
fn a_stale_solution_is_printed_and_exits_3() {
    let prefix = unique_prefix("stalesol");
    let _fake = FakeService::start(
        &prefix,
        Some(FakeAttitude {
            heading_deg: 359.99,
            mode: Mode::Calibration,
            flags: AttitudeSolution::VALID | AttitudeSolution::ESG_STALE,
        }),
    );
    let (out, _) = run_limited(&mut ssgc(&prefix, &["heading"]), Duration::from_secs(5));
    assert_eq!(out.status.code(), Some(3));
    let line = text(&out.stdout);
    assert!(line.contains("(359°59.4′)"), "{line}");
    assert!(
        line.ends_with("mode CALIBRATION  flags VALID|ESG_STALE\n"),
        "{line}"
    );
    drop(_fake);
    remove_prefix_segment(&prefix);
}

#[test]
fn up_shows_the_heading_and_stops_everything_on_sigint() {
    let prefix = unique_prefix("up");
    let scenario = short_scenario();
    let mut command = ssgc(
        &prefix,
        &[
            "up",
            "--scenario",
            scenario.to_str().unwrap(),
            "--speed",
            "20",
        ],
    );
    command.stderr(Stdio::inherit());
    let mut up = command.spawn().expect("ssgc up");
    let lines = Arc::new(Mutex::new(Vec::<String>::new()));
    let reader = {
        let lines = Arc::clone(&lines);
        let stdout = up.stdout.take().expect("stdout");
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stdout)
                .lines()
                .map_while(Result::ok)
            {
                lines.lock().unwrap().push(line);
            }
        })
    };
    let has_heading = || {
        lines
            .lock()
            .unwrap()
            .iter()
            .any(|l| l.contains("heading ") && l.contains("flags"))
    };
    let start = Instant::now();
    while !has_heading() && start.elapsed() < Duration::from_secs(30) {
        assert!(up.try_wait().unwrap().is_none(), "ssgc up exited early");
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(
        has_heading(),
        "no heading within 30 s: {:?}",
        lines.lock().unwrap()
    );

    // What a user sees from another terminal while `ssgc up` runs.
    let (heading, _) = run_limited(&mut ssgc(&prefix, &["heading"]), Duration::from_secs(5));
    println!(
        "`ssgc heading` during `ssgc up` (exit {:?}):\n{}{}",
        heading.status.code(),
        text(&heading.stdout),
        text(&heading.stderr)
    );
    assert!(matches!(heading.status.code(), Some(0 | 3)));
    assert!(text(&heading.stdout).starts_with("heading "));
    let (json, _) = run_limited(
        &mut ssgc(&prefix, &["heading", "--json"]),
        Duration::from_secs(5),
    );
    println!("`ssgc heading --json`: {}", text(&json.stdout));
    let (status, _) = run_limited(&mut ssgc(&prefix, &["status"]), Duration::from_secs(5));
    println!(
        "`ssgc status` (exit {:?}):\n{}",
        status.status.code(),
        text(&status.stdout)
    );

    let children = children_of(up.id());
    assert_eq!(children.len(), 2, "ssgc-sim and ssgc-service: {children:?}");
    send_signal(up.id(), libc::SIGINT);
    let status = wait_limited(&mut up, Duration::from_secs(8)).expect("ssgc up stops within 8 s");
    reader.join().unwrap();
    println!("`ssgc up` output:\n{}", lines.lock().unwrap().join("\n"));
    assert_eq!(status.code(), Some(0));
    for pid in children {
        assert!(!process_exists(pid), "child {pid} still exists");
    }
    let leftovers = bus_leftovers(&prefix);
    assert!(leftovers.is_empty(), "left on the bus: {leftovers:?}");
    remove_prefix_segment(&prefix);
}

#[test]
fn experiment_writes_the_csvs_the_summary_and_the_figures() {
    let prefix = unique_prefix("experiment");
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("client-experiment-{prefix}"));
    let _ = std::fs::remove_dir_all(&out);
    let scenario = short_scenario();
    let (run, elapsed) = run_limited(
        &mut ssgc(
            &prefix,
            &[
                "experiment",
                "--scenario",
                scenario.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
        ),
        Duration::from_secs(600),
    );
    println!(
        "`ssgc experiment` in {elapsed:?}:\n{}{}",
        text(&run.stdout),
        text(&run.stderr)
    );
    assert_eq!(run.status.code(), Some(0));
    for file in [
        "truth.csv",
        "estimate.csv",
        "summary.json",
        "calibration-in.toml",
        "service.toml",
        "fig3a.png",
        "fig3b.png",
        "fig3c.png",
        "fig3d.png",
    ] {
        let size = std::fs::metadata(out.join(file))
            .map(|m| m.len())
            .unwrap_or(0);
        assert!(size > 100, "{file}: {size} bytes");
    }
    assert!(
        !out.join("fig3e.png").exists(),
        "the run is shorter than 40 h"
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let heading = &summary["analysis"]["heading"];
    assert_eq!(heading["segment"], "correction", "{summary}");
    assert!(
        heading["rms_last_40pct_arcmin"].as_f64().is_some(),
        "{summary}"
    );
    let k0 = &summary["analysis"]["estimates"]["k0"];
    assert_eq!(k0["unit"], "deg/h");
    assert!(k0["final_sigma"].as_f64().unwrap() > 0.0);
    assert_eq!(summary["esg_processed"], summary["working_steps"]);
    let rows = summary["analysis"]["rows"].as_u64().unwrap();
    assert!((350..=362).contains(&rows), "{rows} rows for 360 s at 1 Hz");
    let leftovers = bus_leftovers(&prefix);
    assert!(leftovers.is_empty(), "left on the bus: {leftovers:?}");
    remove_prefix_segment(&prefix);
}

#[test]
fn watch_json_prints_one_object_a_line() {
    let prefix = unique_prefix("watchjson");
    let fake = FakeService::start(
        &prefix,
        Some(FakeAttitude {
            heading_deg: 30.0123,
            mode: Mode::Correction,
            flags: AttitudeSolution::VALID,
        }),
    );
    let mut watch = ssgc(&prefix, &["watch", "--json"])
        .spawn()
        .expect("ssgc watch --json");
    let stdout = watch.stdout.take().expect("stdout");
    let lines: Vec<String> = std::io::BufReader::new(stdout)
        .lines()
        .map_while(Result::ok)
        .take(3)
        .collect();
    send_signal(watch.id(), libc::SIGINT);
    let status = wait_limited(&mut watch, Duration::from_secs(5)).expect("watch stops");
    assert_eq!(status.code(), Some(0));
    assert_eq!(lines.len(), 3, "{lines:?}");
    let mut last_seq = 0;
    for line in &lines {
        let v: serde_json::Value = serde_json::from_str(line).expect("one JSON object a line");
        assert!((v["heading_deg"].as_f64().unwrap() - 30.0123).abs() < 1e-9);
        assert_eq!(v["mode"], "correction");
        assert_eq!(v["usable"], true);
        let seq = v["source_seq"].as_u64().unwrap();
        assert!(seq > last_seq, "{lines:?}");
        last_seq = seq;
    }
    drop(fake);
    remove_prefix_segment(&prefix);
}

#[test]
fn other_commands_go_to_their_executables_and_a_missing_one_is_a_usage_error() {
    let (help, _) = run_limited(&mut ssgc("unused_", &["--help"]), Duration::from_secs(5));
    assert_eq!(help.status.code(), Some(0));
    let help = text(&help.stdout);
    for command in ["up", "experiment", "analyze", "montecarlo"] {
        let lines = help
            .lines()
            .filter(|l| l.trim_start().starts_with(&format!("{command} ")))
            .count();
        assert_eq!(lines, 1, "{command}: {help}");
    }
    // A lab command's own help comes from ssgc-lab.
    let (lab, _) = run_limited(
        &mut ssgc("unused_", &["montecarlo", "--help"]),
        Duration::from_secs(5),
    );
    assert_eq!(lab.status.code(), Some(0), "{}", text(&lab.stderr));
    assert!(
        text(&lab.stdout).contains("--first-seed"),
        "{}",
        text(&lab.stdout)
    );

    let (out, _) = run_limited(
        &mut ssgc("unused_", &["no-such-thing", "x"]),
        Duration::from_secs(5),
    );
    assert_eq!(out.status.code(), Some(1));
    let line = text(&out.stderr);
    assert!(
        line.starts_with("ssgc: no command `no-such-thing`: no ssgc-no-such-thing next to "),
        "{line}"
    );
    assert_eq!(line.lines().count(), 1, "{line}");

    // `ssgc` alone, with no ssgc-lab beside it nor on PATH.
    let alone =
        Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("ssgc-alone-{}", std::process::id()));
    std::fs::create_dir_all(&alone).unwrap();
    std::fs::copy(
        ssgc_tests::client_helpers::release_binary("ssgc"),
        alone.join("ssgc"),
    )
    .unwrap();
    let mut command = std::process::Command::new(alone.join("ssgc"));
    command
        .args(["up"])
        .env("PATH", "/nonexistent")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let (out, _) = run_limited(&mut command, Duration::from_secs(5));
    let _ = std::fs::remove_dir_all(&alone);
    assert_eq!(out.status.code(), Some(1));
    let line = text(&out.stderr);
    assert!(
        line.starts_with("ssgc: `up` is run by ssgc-lab, not found next to "),
        "{line}"
    );
    assert_eq!(line.lines().count(), 1, "{line}");
}
