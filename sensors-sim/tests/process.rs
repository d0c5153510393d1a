//! `ssgc-sim` as a process: bad inputs are one line on stderr naming the problem and exit 2;
//! SIGINT/SIGTERM stop a real-time run within a second, flush the truth file, exit 0 and leave
//! no shared memory behind.

mod common;

use std::time::{Duration, Instant};

use common::Sim;

/// The short scenario with `from` replaced by `to`, written to a scratch file.
fn variant(name: &str, from: &str, to: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string(common::data("short.toml")).unwrap();
    assert!(text.contains(from), "{from}");
    let path = common::scratch(name);
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    path
}

fn assert_one_line_error(args: &[&str], expected: &str) {
    let prefix = common::prefix("inputs");
    let (code, stderr) = common::run_to_end(&prefix, args);
    assert_eq!(code, Some(2), "{args:?}: {stderr}");
    assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
    assert!(stderr.starts_with("ssgc-sim: "), "{stderr}");
    assert!(
        stderr.contains(expected),
        "{args:?}: {stderr:?} lacks {expected:?}"
    );
}

#[test]
fn a_malformed_scenario_is_one_line_naming_the_key_and_exit_2() {
    let missing = variant("missing.toml", "lat_deg = 59.93\n", "");
    let wrong_type = variant("type.toml", "duration_h = 0.05", "duration_h = \"3 min\"");
    let lat_95 = variant("lat95.toml", "lat_deg = 59.93", "lat_deg = 95");
    let unknown = variant("unknown.toml", "roll_amp_deg", "rol_amp_deg");
    for (path, key) in [
        (&missing, "site.lat_deg"),
        (&wrong_type, "time.duration_h"),
        (&lat_95, "site.lat_deg"),
        (&unknown, "motion.rol_amp_deg"),
    ] {
        assert_one_line_error(&["--scenario", path.to_str().unwrap()], key);
    }
    assert_one_line_error(
        &["--scenario", "/nonexistent/s.toml"],
        "/nonexistent/s.toml",
    );
}

#[test]
fn bad_options_are_one_line_and_exit_2() {
    let scenario = common::data("short.toml");
    let scenario = scenario.to_str().unwrap();
    assert_one_line_error(&[], "--scenario");
    assert_one_line_error(&["--scenario", scenario, "--bogus"], "--bogus");
    assert_one_line_error(&["--scenario", scenario, "--speed", "0"], "--speed");
    assert_one_line_error(&["--scenario", scenario, "--speed", "fast"], "--speed");
    assert_one_line_error(&["--scenario", scenario, "--seed", "x"], "--seed");
    assert_one_line_error(
        &["--scenario", scenario, "--truth-csv", "/nonexistent/t.csv"],
        "/nonexistent/t.csv",
    );
}

fn stop_a_real_time_run_with(signal: libc::c_int, tag: &str) {
    let prefix = common::prefix(tag);
    let truth_csv = common::scratch(&format!("{tag}-truth.csv"));
    let scenario = common::data("short.toml");
    let mut sim = Sim::spawn(
        &prefix,
        &[
            "--scenario",
            scenario.to_str().unwrap(),
            "--truth-csv",
            truth_csv.to_str().unwrap(),
        ],
    );
    std::thread::sleep(Duration::from_millis(2_500));
    assert!(sim.exited().is_none(), "still running");
    sim.signal(signal);
    let signalled = Instant::now();
    let status = sim.wait(Duration::from_secs(5)).expect("stopped");
    let took = signalled.elapsed();
    let stderr = sim.stderr();
    assert!(status.success(), "{status}: {stderr}");
    assert!(took < Duration::from_secs(1), "stopped after {took:?}");
    assert!(stderr.contains("stopped: published"), "{stderr}");
    let text = std::fs::read_to_string(&truth_csv).unwrap();
    assert!(text.ends_with('\n'), "flushed");
    let rows = text.lines().count() - 1;
    assert!((2..=4).contains(&rows), "{rows} rows after 2.5 s at 1 Hz");
    println!("{tag}: exit 0 after {took:.1?}, {rows} truth rows");
    assert_eq!(common::leftovers(&prefix), Vec::<std::path::PathBuf>::new());
    common::remove_global_mgmt(&prefix);
}

#[test]
fn sigint_stops_a_real_time_run_cleanly() {
    stop_a_real_time_run_with(libc::SIGINT, "sigint");
}

#[test]
fn sigterm_stops_a_real_time_run_cleanly() {
    stop_a_real_time_run_with(libc::SIGTERM, "sigterm");
}
