//! `ssgc-sim` and `ssgc-service` as two processes on a bus of their own (`SSGC_IOX2_PREFIX`),
//! the release binaries (`cargo build --release` first):
//!
//! - (a) the noise-free correction scenario at `--speed max` (1 simulated hour): the service's
//!   heading equals the truth at every epoch of truth.csv, one attitude per ESG sample, no
//!   sample lost or rejected, nothing left on the bus; the wall time is printed;
//! - (c) the simulator SIGKILLed under a running service: an `ESG_STALE` attitude follows
//!   within the deadline (the latency is printed), the service lives on and keeps publishing
//!   its status;
//! - (d) a corrupt calibration file, a missing one and an unknown option: exit
//!   2 with one line on stderr.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use bus_schema::{lockstep, monotonic_ns, ports, AttitudeSolution, EsgSample, StatusSample};
use esg_model::earth::wrap_pi;
use sensors_sim::scenario::Scenario;
use ssgc_service::files::{format_utc, Calibration, Estimate, ServiceConfig, StartMode};
use ssgc_tests::client_helpers::{
    bus_leftovers, release_binary, remove_prefix_segment, run_limited, unique_prefix,
};
use ssgc_tests::processes::{
    node_on, recorder_cpu, Process, Progress, Recorded, Recorder, TestDir,
};

/// The two timed tests run one after the other: a run at `--speed max` saturates a small
/// machine and would starve the paced simulator of the other.
static TIMED: Mutex<()> = Mutex::new(());

fn timed_test() -> MutexGuard<'static, ()> {
    TIMED
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

fn workspace_file(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path)
}

/// Starts the service (on `cpu` if given) and waits until it subscribed to `ssgc/esg`.
fn start_service(prefix: &str, args: &[&Path], dir: &TestDir, cpu: Option<usize>) -> Process {
    let log = dir.join("service.log");
    let service = Process::spawn_on("ssgc-service", prefix, args, &log, cpu);
    let node = node_on(prefix, "pipeline-test");
    let esg = ports::open::<_, EsgSample>(&node).expect("ssgc/esg");
    assert!(
        lockstep::wait_for_subscribers(&esg, 1, Duration::from_secs(10)),
        "ssgc-service did not subscribe to ssgc/esg:\n{}",
        service.log()
    );
    service
}

/// `(t_ns, heading_rad)` of every row of truth.csv or estimate.csv (columns by name).
fn headings(path: &Path) -> Vec<(u64, f64)> {
    let mut reader = csv::Reader::from_path(path).expect("CSV file");
    let headers = reader.headers().expect("header").clone();
    let column = |name: &str| headers.iter().position(|h| h == name).expect(name);
    let (t_ns, heading) = (column("t_ns"), column("heading_rad"));
    reader
        .records()
        .map(|r| {
            let r = r.expect("CSV row");
            (r[t_ns].parse().unwrap(), r[heading].parse().unwrap())
        })
        .collect()
}

fn last_status(recorded: &Recorded) -> StatusSample {
    *recorded.statuses.last().expect("a status sample")
}

#[test]
fn a_noise_free_correction_run_at_max_speed_tracks_the_truth() {
    let _serial = timed_test();
    let wall = Instant::now();
    let dir = TestDir::new("pipeline-noise-free");
    let prefix = unique_prefix("pipenoisefree");
    let scenario_path = workspace_file("scenarios/noise-free-correction.toml");
    let scenario = Scenario::load(&scenario_path).expect("scenario");
    let steps = scenario.working_steps();
    let measurements = steps / scenario.steps_per_measurement();
    assert_eq!(steps, 360_000);

    // The service starts from the truth: coefficients, misalignment, C_ENH (tiny σ).
    let calibration = dir.join("calibration.toml");
    Calibration::from_arrays(
        Estimate {
            value: scenario.coefficients_deg_h(),
            sigma: [1e-4; 12],
        },
        Estimate {
            value: scenario.misalignment_rad(),
            sigma: [1e-6; 3],
        },
        Estimate {
            value: scenario.c_enh_deg_h(),
            sigma: [1e-4; 3],
        },
        format_utc(scenario.epoch_ns()),
        "pipeline test: the scenario's true values",
    )
    .save(&calibration)
    .expect("calibration file");
    let mut config = ServiceConfig::default();
    config.filter.start_mode = StartMode::Correction;
    config.noise.pickoff_noise_arcsec = 0.0;
    config.noise.roll_pitch_noise_arcsec = 0.0;
    let config_path = dir.join("service.toml");
    config.save(&config_path).expect("config file");
    let (estimate_csv, truth_csv) = (dir.join("estimate.csv"), dir.join("truth.csv"));

    let mut service = start_service(
        &prefix,
        &[
            Path::new("--config"),
            &config_path,
            Path::new("--calibration"),
            &calibration,
            Path::new("--estimate-csv"),
            &estimate_csv,
        ],
        &dir,
        Some(recorder_cpu()),
    );
    let recorder = Recorder::start(&prefix, Some(recorder_cpu()));
    let sim_start = Instant::now();
    let mut sim = Process::spawn(
        "ssgc-sim",
        &prefix,
        &[
            Path::new("--scenario"),
            &scenario_path,
            Path::new("--speed"),
            Path::new("max"),
            Path::new("--truth-csv"),
            &truth_csv,
        ],
        &dir.join("sim.log"),
    );
    sim.expect_success(Duration::from_secs(600));
    let sim_wall = sim_start.elapsed();

    // Every sample processed, and a status published after the last one.
    let done = recorder.wait_for(Duration::from_secs(10), |p| {
        p.status.is_some_and(|s| s.esg_processed == steps)
    });
    assert!(
        done,
        "the service did not process {steps} samples:\n{}",
        service.log()
    );
    service.signal(libc::SIGTERM);
    service.expect_success(Duration::from_secs(2));
    let recorded = recorder.finish();

    // The service's own account: every sample processed, none rejected or missed.
    let status = last_status(&recorded);
    assert_eq!(status.esg_processed, steps);
    assert_eq!(status.aiding_processed, measurements);
    assert_eq!(status.rejected_total(), 0, "{status:?}");
    assert_eq!((status.esg_missed, status.aiding_missed), (0, 0));
    assert_eq!(status.mode, bus_schema::MODE_CORRECTION);

    // The attitudes: one per ESG sample (source_seq = step index), valid, and equal to the
    // truth at every truth epoch. ESG_STALE ones are the service's heartbeat whenever the
    // simulator paused longer than the ESG deadline (and after its end).
    let epoch = scenario.epoch_ns();
    let period = scenario.working_period_ns();
    let truth = headings(&truth_csv);
    assert_eq!(truth.len() as u64, measurements);
    let solved: Vec<&AttitudeSolution> = recorded
        .attitudes
        .iter()
        .filter(|a| !a.has(AttitudeSolution::ESG_STALE))
        .collect();
    let lost = recorded.attitudes_lost();
    for (k, a) in solved.iter().enumerate() {
        assert!(a.is_usable(), "attitude {k}: {a:?}");
        assert_eq!(a.t_ns, epoch + a.source_seq * period, "{a:?}");
        if lost == 0 {
            assert_eq!(a.source_seq, k as u64, "one attitude per sample, in order");
        }
    }
    let mut max_error: f64 = 0.0;
    let mut compared = 0;
    let by_t_ns: std::collections::HashMap<u64, f64> =
        solved.iter().map(|a| (a.t_ns, a.heading_rad)).collect();
    for (t_ns, heading) in &truth {
        if let Some(h) = by_t_ns.get(t_ns) {
            let error = wrap_pi(h - heading).abs();
            assert!(error <= 1e-5, "t_ns {t_ns}: heading error {error:e} rad");
            max_error = max_error.max(error);
            compared += 1;
        }
    }
    // The estimate file has every truth epoch (it is written by the service, lossless).
    let estimate = headings(&estimate_csv);
    assert_eq!(estimate.len(), truth.len());
    let mut max_csv_error: f64 = 0.0;
    for ((te, he), (tt, ht)) in estimate.iter().zip(&truth) {
        assert_eq!(te, tt, "estimate.csv and truth.csv rows at the same epochs");
        let error = wrap_pi(he - ht).abs();
        assert!(
            error <= 1e-5,
            "estimate.csv t_ns {te}: heading error {error:e} rad"
        );
        max_csv_error = max_csv_error.max(error);
    }
    if recorded.realtime {
        let gaps: Vec<(u64, u64)> = recorded
            .attitudes
            .windows(2)
            .filter(|w| w[1].seq > w[0].seq + 1)
            .map(|w| (w[0].seq, w[1].seq - w[0].seq - 1))
            .collect();
        assert_eq!(
            lost, 0,
            "the real-time recorder fell behind: (after seq, lost) {gaps:?}"
        );
    }
    if lost == 0 {
        assert_eq!(solved.len() as u64, steps, "one attitude per ESG sample");
        assert_eq!(compared, truth.len(), "every truth epoch has its attitude");
    } else {
        eprintln!(
            "note: without real-time priority the recorder fell behind and lost {lost} \
             attitudes (latest-value topic); {} received, the count rests on the service's \
             status and estimate.csv",
            recorded.attitudes.len()
        );
    }

    let leftovers = bus_leftovers(&prefix);
    assert!(leftovers.is_empty(), "left on the bus: {leftovers:?}");
    remove_prefix_segment(&prefix);
    eprintln!(
        "noise-free correction, 1 h at --speed max: {} attitudes received ({lost} lost), \
         max heading error {max_error:.2e} rad over {compared} truth epochs \
         (estimate.csv {max_csv_error:.2e} rad over {}); step p50 {} ns, p99 {} ns, max {} ns; \
         simulator {:.2} s, test wall time {:.2} s",
        recorded.attitudes.len(),
        estimate.len(),
        status.step_p50_ns,
        status.step_p99_ns,
        status.step_max_ns,
        sim_wall.as_secs_f64(),
        wall.elapsed().as_secs_f64()
    );
}

#[test]
fn a_killed_simulator_makes_the_solution_stale_and_the_service_lives_on() {
    let _serial = timed_test();
    let dir = TestDir::new("pipeline-sim-killed");
    let prefix = unique_prefix("pipekilled");
    let scenario_path = workspace_file("scenarios/noise-free-correction.toml");
    let mut service = start_service(&prefix, &[], &dir, None);
    let recorder = Recorder::start(&prefix, None);
    let mut sim = Process::spawn(
        "ssgc-sim",
        &prefix,
        &[
            Path::new("--scenario"),
            &scenario_path,
            Path::new("--speed"),
            Path::new("1"),
        ],
        &dir.join("sim.log"),
    );
    // A few seconds of data at the working rate.
    let flowing = recorder.wait_for(Duration::from_secs(10), |p| p.attitudes >= 300);
    assert!(flowing, "no attitudes:\n{}", service.log());

    let killed_ns = monotonic_ns();
    sim.signal(libc::SIGKILL);
    assert!(
        sim.wait(Duration::from_secs(2)).is_some(),
        "the simulator survived SIGKILL"
    );
    // The first ESG_STALE attitude published after the kill (on a loaded machine the paced
    // simulator may have paused past the deadline before, too).
    let stale_after_kill = |p: &Progress| {
        p.stale
            .iter()
            .find(|a| a.publish_mono_ns > killed_ns)
            .copied()
    };
    assert!(
        recorder.wait_for(Duration::from_secs(2), |p| stale_after_kill(p).is_some()),
        "no ESG_STALE attitude after the simulator died:\n{}",
        service.log()
    );
    let first_stale = stale_after_kill(&recorder.progress()).expect("stale attitude");
    let since_kill_ms = first_stale.publish_mono_ns.saturating_sub(killed_ns) as f64 * 1e-6;
    let since_last_sample_ms =
        (first_stale.publish_mono_ns - first_stale.source_publish_mono_ns) as f64 * 1e-6;
    assert!(!first_stale.has(AttitudeSolution::VALID));
    assert!(
        since_kill_ms <= 100.0,
        "ESG_STALE {since_kill_ms:.1} ms after the kill"
    );

    // Alive, and still publishing its status, which counts the outage.
    let statuses_before = recorder.progress().statuses;
    assert!(
        recorder.wait_for(Duration::from_millis(2500), |p| p.statuses
            > statuses_before),
        "no status after the outage"
    );
    assert!(service.is_running(), "the service died:\n{}", service.log());
    let status = recorder.progress().status.expect("status");
    assert!(status.esg_stale_events >= 1, "{status:?}");
    assert!(service.log().contains("ESG data stale"));

    service.signal(libc::SIGTERM);
    service.expect_success(Duration::from_secs(2));
    drop(recorder);
    // A new node removes what the killed simulator left behind.
    drop(node_on(&prefix, "pipeline-cleanup"));
    remove_prefix_segment(&prefix);
    eprintln!(
        "ESG_STALE published {since_kill_ms:.1} ms after SIGKILL, \
         {since_last_sample_ms:.1} ms after the last ESG sample (deadline 20 ms)"
    );
}

#[test]
fn bad_files_and_options_exit_2_with_one_line() {
    let dir = TestDir::new("pipeline-bad-input");
    let corrupt = dir.join("corrupt.toml");
    std::fs::write(
        &corrupt,
        "format_version = 1\n[coefficients_deg_h]\nk0 = \"x\"\n",
    )
    .unwrap();
    let missing = dir.join("missing.toml");
    let prefix = unique_prefix("pipebadinput");
    let path = |p: &Path| p.to_str().unwrap().to_owned();
    // (A bad checkpoint is no startup error: tests/reliability.rs.)
    let cases: [(Vec<String>, &str); 3] = [
        (vec!["--calibration".into(), path(&corrupt)], "corrupt.toml"),
        (vec!["--calibration".into(), path(&missing)], "missing.toml"),
        (vec!["--frobnicate".into()], "--frobnicate"),
    ];
    for (args, needle) in cases {
        let mut command = std::process::Command::new(release_binary("ssgc-service"));
        command
            .args(&args)
            .env("SSGC_IOX2_PREFIX", &prefix)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped());
        let (out, _) = run_limited(&mut command, Duration::from_secs(5));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.starts_with("ssgc-service: "), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
    remove_prefix_segment(&prefix);
}
