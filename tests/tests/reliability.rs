//! Reliability faults injected into the real binaries on a bus of their own
//! (`SSGC_IOX2_PREFIX`); `cargo build --release` first. See docs/reliability.md.
//!
//! - a checkpointing service SIGKILLed under a running simulator: restarted with the same
//!   `--checkpoint`, its first status holds exactly the checkpoint's estimates, and it goes on
//!   (prediction across the gap, new updates);
//! - a corrupt checkpoint: refused with one line, the service starts from the calibration;
//! - access: the bus files are owner-only, clients open attitude and status only as
//!   subscribers, the control server answers an unknown command code and a bad argument with
//!   a reason.

use std::os::unix::fs::PermissionsExt as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bus_schema::{ports, AttitudeSolution, ControlReason, ControlRequest, StatusSample};
use esg_model::drift_model::HarmonicDriftModel;
use iceoryx2::prelude::*;
use ssgc_service::core::estimator::Estimator;
use ssgc_service::files::checkpoint::Checkpoint;
use ssgc_tests::client_helpers::{bus_leftovers, remove_prefix_segment, ssgc, unique_prefix};
use ssgc_tests::processes::{node_on, start_ready_service, wait_until, Process, Recorder, TestDir};

fn workspace_file(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path)
}

fn start_sim(prefix: &str, dir: &TestDir, log: &str) -> Process {
    let scenario = workspace_file("scenarios/paper-fig3-calibration.toml");
    Process::spawn(
        "ssgc-sim",
        prefix,
        &[
            Path::new("--scenario"),
            &scenario,
            Path::new("--speed"),
            Path::new("1"),
        ],
        &dir.join(log),
    )
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn a_sigkilled_service_resumes_exactly_from_its_checkpoint() {
    let dir = TestDir::new("reliability-checkpoint");
    let prefix = unique_prefix("relckpt");
    let config = dir.join("service.toml");
    std::fs::write(
        &config,
        "[runtime]\ncheckpoint_interval_s = 2\nstatus_rate_hz = 10\n",
    )
    .unwrap();
    let checkpoint = dir.join("state.ckpt");
    let args = [
        Path::new("--config"),
        &config,
        Path::new("--checkpoint"),
        &checkpoint,
    ];
    let mut service = start_ready_service(&prefix, &args, &dir.join("service-1.log"));
    assert!(
        service.log().contains("it will be created"),
        "{}",
        service.log()
    );
    let sim = start_sim(&prefix, &dir, "sim.log");

    // Two periodic checkpoints (2 s and 4 s of sample time): the second has updates.
    assert!(
        wait_until(Duration::from_secs(20), || service
            .log()
            .contains("(periodic, #2)")),
        "no second checkpoint:\n{}",
        service.log()
    );
    // Freeze the simulator so that the restarted service sees the checkpoint untouched, then
    // kill the service: no shutdown checkpoint, the file holds the last periodic one.
    sim.signal(libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(100));
    service.signal(libc::SIGKILL);
    assert!(service.wait(Duration::from_secs(2)).is_some());
    let cp = Checkpoint::load(&checkpoint, bus_schema::utc_now_ns()).expect("checkpoint");
    let saved = Estimator::from_state(HarmonicDriftModel, cp.estimator.clone())
        .unwrap()
        .snapshot();
    assert!(
        cp.estimator.counters.updates > 0,
        "{:?}",
        cp.estimator.counters
    );

    let restarted_at = Instant::now();
    let mut service = start_ready_service(&prefix, &args, &dir.join("service-2.log"));
    let recorder = Recorder::start(&prefix, None);
    assert!(
        recorder.wait_for(Duration::from_secs(5), |p| p.statuses >= 1),
        "no status from the restarted service:\n{}",
        service.log()
    );
    let first: StatusSample = recorder.progress().status.expect("status");
    assert!(
        service.log().contains("resuming from checkpoint"),
        "{}",
        service.log()
    );
    assert_eq!(first.mode, cp.estimator.mode.code());
    assert_eq!(bits(&first.coefficients_deg_h), bits(&saved.coefficients));
    assert_eq!(
        bits(&first.coefficients_sigma_deg_h),
        bits(&saved.coefficient_sigmas)
    );
    assert_eq!(bits(&first.misalignment_rad), bits(&saved.misalignment));
    assert_eq!(bits(&first.c_enh_deg_h), bits(&saved.c_enh));
    assert_eq!(first.gated_innovations, saved.gated);

    // The simulator goes on: the gap is bridged by prediction, updates resume.
    sim.signal(libc::SIGCONT);
    let valid_after = recorder.wait_for(Duration::from_secs(10), |p| {
        p.attitudes >= 200
            && p.status.is_some_and(|s| {
                s.esg_processed >= 200 && s.coefficients_deg_h != first.coefficients_deg_h
            })
    });
    assert!(
        valid_after,
        "the resumed service did not go on:\n{}",
        service.log()
    );
    assert!(!service.log().contains("refused"), "{}", service.log());
    let last = recorder.progress().status.expect("status");
    assert!(last.coefficients_deg_h.iter().all(|c| c.is_finite()));
    assert_eq!(last.rejected.iter().sum::<u64>(), 0, "{last:?}");

    // A clean stop writes a newer checkpoint.
    service.signal(libc::SIGTERM);
    service.expect_success(Duration::from_secs(2));
    let end = Checkpoint::load(&checkpoint, bus_schema::utc_now_ns()).expect("checkpoint");
    assert!(end.estimator.last_t_ns > cp.estimator.last_t_ns);
    assert!(end.estimator.counters.updates > cp.estimator.counters.updates);
    eprintln!(
        "checkpoint at t_ns {:?} with {} updates resumed bit for bit; restart to first status \
         {:.0} ms; {} updates at the shutdown checkpoint",
        cp.estimator.last_t_ns,
        cp.estimator.counters.updates,
        (restarted_at.elapsed().as_secs_f64() * 1e3).min(f64::MAX),
        end.estimator.counters.updates
    );
    drop(recorder);
    drop(sim);
    drop(node_on(&prefix, "reliability-cleanup"));
    remove_prefix_segment(&prefix);
}

#[test]
fn a_corrupt_checkpoint_is_refused_and_the_service_starts_from_the_calibration() {
    let dir = TestDir::new("reliability-bad-checkpoint");
    let prefix = unique_prefix("relbadckpt");
    let checkpoint = dir.join("state.ckpt");
    std::fs::write(&checkpoint, b"SSGCCKPT\x01\x00\x00\x00garbage").unwrap();
    let mut service = start_ready_service(
        &prefix,
        &[Path::new("--checkpoint"), &checkpoint],
        &dir.join("service.log"),
    );
    let log = service.log();
    let refusal: Vec<&str> = log.lines().filter(|l| l.contains("refused")).collect();
    assert_eq!(refusal.len(), 1, "{log}");
    assert!(refusal[0].contains("truncated checkpoint"), "{log}");
    assert!(
        refusal[0].contains("starting from the calibration file"),
        "{log}"
    );
    assert!(service.is_running(), "{log}");
    service.signal(libc::SIGTERM);
    service.expect_success(Duration::from_secs(2));
    assert!(!service.log().contains("panicked"));
    drop(node_on(&prefix, "reliability-cleanup"));
    remove_prefix_segment(&prefix);
}

/// Every file of the bus `prefix` in /dev/shm and /tmp/iceoryx2, with its mode bits.
fn bus_files(prefix: &str) -> Vec<(PathBuf, u32)> {
    let mut found = Vec::new();
    for dir in ["/dev/shm", "/tmp/iceoryx2"] {
        collect(Path::new(dir), prefix, &mut found);
    }
    found
}

fn collect(dir: &Path, prefix: &str, found: &mut Vec<(PathBuf, u32)>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let Ok(meta) = std::fs::symlink_metadata(&path) else {
            continue;
        };
        if meta.is_dir() {
            collect(&path, prefix, found);
        } else if path.to_string_lossy().contains(prefix) {
            found.push((path, meta.permissions().mode() & 0o7777));
        }
    }
}

#[test]
fn bus_resources_are_owner_only_clients_only_subscribe_control_rejects_with_a_reason() {
    let dir = TestDir::new("reliability-access");
    let prefix = unique_prefix("relaccess");
    let mut service = start_ready_service::<&Path>(&prefix, &[], &dir.join("service.log"));
    let sim = start_sim(&prefix, &dir, "sim.log");
    let node = node_on(&prefix, "reliability-access");
    let attitude = ports::open::<_, AttitudeSolution>(&node).expect("ssgc/attitude");
    let status = ports::open::<_, StatusSample>(&node).expect("ssgc/status");
    let counts = || {
        let (a, s) = (attitude.dynamic_config(), status.dynamic_config());
        (
            a.number_of_publishers(),
            a.number_of_subscribers(),
            s.number_of_publishers(),
            s.number_of_subscribers(),
        )
    };
    let (_, attitude_subs_before, _, status_subs_before) = counts();

    // Clients: a watcher (attitude) and repeated one-shot status and heading queries.
    let mut watch = ssgc(&prefix, &["watch"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("ssgc watch");
    let mut max_publishers = (0, 0);
    let mut max_subscribers = (0, 0);
    let mut clients_run = 1;
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(3) {
        let mut query = ssgc(
            &prefix,
            &[if clients_run % 2 == 0 {
                "status"
            } else {
                "heading"
            }],
        );
        let mut child = query
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("ssgc");
        clients_run += 1;
        while matches!(child.try_wait(), Ok(None)) {
            let (ap, asub, sp, ssub) = counts();
            max_publishers = (max_publishers.0.max(ap), max_publishers.1.max(sp));
            max_subscribers = (max_subscribers.0.max(asub), max_subscribers.1.max(ssub));
            std::thread::sleep(Duration::from_millis(1));
        }
        let _ = child.wait();
    }
    let _ = watch.kill();
    let _ = watch.wait();
    assert_eq!(
        max_publishers,
        (1, 1),
        "only the service publishes attitude and status"
    );
    assert!(
        max_subscribers.0 > attitude_subs_before,
        "{max_subscribers:?}"
    );
    assert!(
        max_subscribers.1 > status_subs_before,
        "{max_subscribers:?}"
    );

    // Owner-only: no group or other bit on any file of the run's bus, but iceoryx2's
    // per-prefix `…global_mgmt` segment, which iceoryx2 0.10 creates world read-write on
    // purpose (`enable_global_access(true)` in `GlobalManagementSegment`): a known exception,
    // documented in docs/reliability.md.
    let files = bus_files(&prefix);
    assert!(files.len() >= 5, "{files:?}");
    let open: Vec<_> = files.iter().filter(|(_, m)| m & 0o077 != 0).collect();
    let (mgmt, others): (Vec<&(PathBuf, u32)>, Vec<_>) = open
        .into_iter()
        .partition(|(p, _)| p.to_string_lossy().ends_with("global_mgmt"));
    assert!(
        others.is_empty(),
        "bus files readable by others: {others:?}"
    );
    assert!(mgmt.len() <= 1, "{mgmt:?}");

    // Control: an unknown command code and a bad argument, raw, over the bus.
    let control = ports::open_control(&node).expect("ssgc/control");
    let client = ports::control_client(&control).expect("client");
    let cases = [
        (
            ControlRequest {
                command: 42,
                ..ControlRequest::default()
            },
            ControlReason::UnknownCommand,
            "unknown command code 42",
        ),
        (
            ControlRequest {
                command: 0,
                ..ControlRequest::default()
            },
            ControlReason::UnknownCommand,
            "unknown command code 0",
        ),
        (
            ControlRequest {
                command: bus_schema::control::COMMAND_SET_MODE,
                arg: 0,
                ..ControlRequest::default()
            },
            ControlReason::InvalidArgument,
            "cannot set mode code 0",
        ),
        (
            ControlRequest {
                command: bus_schema::control::COMMAND_RESET_FILTER,
                arg: 9,
                ..ControlRequest::default()
            },
            ControlReason::InvalidArgument,
            "takes no argument",
        ),
    ];
    for (request, reason, needle) in cases {
        let pending = client.send_copy(request).expect("send");
        let mut response = None;
        let answered = wait_until(Duration::from_secs(2), || {
            response = pending.receive().expect("receive").map(|r| *r.payload());
            response.is_some()
        });
        assert!(answered, "no response to {request:?}:\n{}", service.log());
        let response = response.unwrap();
        assert!(!response.is_accepted(), "{request:?}");
        assert_eq!(response.reason(), Some(reason), "{request:?}");
        assert!(
            response.message().contains(needle),
            "{}",
            response.message()
        );
    }
    assert!(service.is_running());
    service.signal(libc::SIGTERM);
    service.expect_success(Duration::from_secs(2));
    eprintln!(
        "{} bus files, all owner-only but {} global_mgmt (modes {:?}); {clients_run} client \
         runs, publishers {max_publishers:?}",
        files.len(),
        mgmt.len(),
        files
            .iter()
            .map(|(_, m)| format!("{m:o}"))
            .collect::<std::collections::BTreeSet<_>>()
    );
    drop((client, control, attitude, status));
    drop(sim);
    drop(node);
    let _ = bus_leftovers(&prefix);
    drop(node_on(&prefix, "reliability-cleanup"));
    remove_prefix_segment(&prefix);
}

#[test]
fn malformed_config_files_exit_2_with_one_line_naming_the_problem() {
    let dir = TestDir::new("reliability-bad-config");
    let prefix = unique_prefix("relbadconfig");
    let cases = [
        (
            "unknown.toml",
            "[runtime]\nwait = \"busy\"\n",
            "runtime.wait",
        ),
        (
            "range.toml",
            "[runtime]\ncheckpoint_interval_s = 0\n",
            "runtime.checkpoint_interval_s",
        ),
        (
            "type.toml",
            "[rates]\nworking_rate_hz = \"fast\"\n",
            "rates.working_rate_hz",
        ),
        ("syntax.toml", "[runtime\n", "syntax.toml"),
    ];
    for (name, text, needle) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let mut command =
            std::process::Command::new(ssgc_tests::client_helpers::release_binary("ssgc-service"));
        command
            .args([Path::new("--config"), &path])
            .env("SSGC_IOX2_PREFIX", &prefix)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped());
        let (out, _) =
            ssgc_tests::client_helpers::run_limited(&mut command, Duration::from_secs(5));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{name}: {stderr}");
        assert!(stderr.contains(needle), "{name}: {stderr}");
        assert!(stderr.contains(name), "{name}: {stderr}");
    }
    remove_prefix_segment(&prefix);
}
