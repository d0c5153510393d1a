//! The middleware's own tools on our services (issue 15): `iox2 service record` of `ssgc/esg`
//! and `ssgc/aiding` while the simulator runs, then `iox2 service replay` of both files into a
//! fresh `ssgc-service`, which takes every recorded sample, rejects none and reaches VALID.
//! The iceoryx2 CLI (`cargo install iceoryx2-cli --version 0.10.0`, which `.ci/run` does) finds
//! the bus prefix in `config/iceoryx2.toml` under its working directory.
//! Without `iox2` on PATH the test says so and passes, except with `SSGC_REQUIRE_IOX2` set
//! (`.ci/run` sets it after installing the CLI), where the CLI must be there.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use bus_schema::{ports, AidingSample, AttitudeSolution, EsgSample};
use iceoryx2::prelude::*;
use ssgc_tests::client_helpers::{send_signal, unique_prefix, wait_limited};
use ssgc_tests::processes::{node_on, start_ready_service, wait_until, Process, Recorder, TestDir};

fn iox2_available() -> bool {
    Command::new("iox2")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// `iox2 service ARGS…` in `dir` (whose config/iceoryx2.toml holds the bus prefix).
fn iox2(dir: &Path, args: &[&str], log: &Path) -> Child {
    Command::new("iox2")
        .arg("service")
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(log).unwrap())
        .stderr(Stdio::null())
        .spawn()
        .expect("iox2")
}

/// Samples in a HUMANREADABLE recording: one `time:` line each.
fn recorded_samples(file: &Path) -> u64 {
    std::fs::read_to_string(file)
        .unwrap_or_default()
        .lines()
        .filter(|l| l.starts_with("time:"))
        .count() as u64
}

fn subscribers<T: bus_schema::Topic>(prefix: &str) -> usize {
    let node = node_on(prefix, "iox2-test");
    ports::open_existing::<_, T>(&node)
        .map(|s| s.dynamic_config().number_of_subscribers())
        .unwrap_or(0)
}

#[test]
fn iox2_service_record_and_replay_drive_the_service_to_valid() {
    if !iox2_available() {
        assert!(
            std::env::var_os("SSGC_REQUIRE_IOX2").is_none(),
            "iox2 is not on PATH but SSGC_REQUIRE_IOX2 is set: install iceoryx2-cli 0.10.0"
        );
        println!("iox2 not on PATH: install iceoryx2-cli 0.10.0 to run this test");
        return;
    }
    let dir = TestDir::new("iox2cli");
    let prefix = unique_prefix("iox2cli");
    let work = dir.join("work");
    std::fs::create_dir_all(work.join("config")).unwrap();
    std::fs::write(
        work.join("config/iceoryx2.toml"),
        format!("[global]\nprefix = \"{prefix}\"\n"),
    )
    .unwrap();
    let scenario =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../sensors-sim/tests/data/short.toml");
    let (esg_rec, aiding_rec) = (work.join("esg.rec"), work.join("aiding.rec"));

    // Live: the service, the two iox2 recorders, the simulator in real time for ~5 s.
    let mut service = start_ready_service(&prefix, &[] as &[&str], &dir.join("service-a.log"));
    let mut rec_esg = iox2(
        &work,
        &["record", "-o", "esg.rec", "ssgc/esg"],
        &dir.join("rec-esg.log"),
    );
    let mut rec_aiding = iox2(
        &work,
        &["record", "-o", "aiding.rec", "ssgc/aiding"],
        &dir.join("rec-aiding.log"),
    );
    assert!(
        wait_until(Duration::from_secs(10), || {
            subscribers::<EsgSample>(&prefix) >= 2 && subscribers::<AidingSample>(&prefix) >= 2
        }),
        "the iox2 recorders did not subscribe"
    );
    let sim = Process::spawn(
        "ssgc-sim",
        &prefix,
        &["--scenario", scenario.to_str().unwrap(), "--speed", "1"],
        &dir.join("sim.log"),
    );
    std::thread::sleep(Duration::from_secs(5));
    sim.signal(libc::SIGINT);
    std::thread::sleep(Duration::from_millis(500));
    // `-t` is looked at only when a sample arrives: SIGINT ends a recorder cleanly.
    for (name, child) in [("esg", &mut rec_esg), ("aiding", &mut rec_aiding)] {
        send_signal(child.id(), libc::SIGINT);
        let status = wait_limited(child, Duration::from_secs(20));
        assert!(
            status.is_some_and(|s| s.success()),
            "iox2 record {name}: {status:?}"
        );
    }
    service.signal(libc::SIGINT);
    assert!(service.wait(Duration::from_secs(10)).is_some());
    let (n_esg, n_aiding) = (recorded_samples(&esg_rec), recorded_samples(&aiding_rec));
    assert!(
        n_esg >= 300 && n_aiding >= 3,
        "recorded {n_esg} ESG, {n_aiding} aiding"
    );

    // Replay: a fresh service, both files replayed at their recorded pace.
    let service = start_ready_service(&prefix, &[] as &[&str], &dir.join("service-b.log"));
    let watcher = Recorder::start(&prefix, None);
    let mut replays = [
        iox2(
            &work,
            &["replay", "-i", "aiding.rec"],
            &dir.join("rep-aiding.log"),
        ),
        iox2(
            &work,
            &["replay", "-i", "esg.rec"],
            &dir.join("rep-esg.log"),
        ),
    ];
    for child in &mut replays {
        let status = wait_limited(child, Duration::from_secs(30));
        assert!(
            status.is_some_and(|s| s.success()),
            "iox2 replay: {status:?}"
        );
    }
    let taken = watcher.wait_for(Duration::from_secs(10), |p| {
        p.status
            .is_some_and(|s| s.esg_processed == n_esg && s.aiding_processed == n_aiding)
    });
    let recorded = watcher.finish();
    let status = recorded.statuses.last().copied();
    assert!(
        taken,
        "the service took {status:?} of {n_esg} ESG and {n_aiding} aiding samples\n{}",
        service.log()
    );
    let status = status.unwrap();
    assert_eq!(status.rejected_total(), 0, "{status:?}");
    let valid = recorded
        .attitudes
        .iter()
        .filter(|a| a.has(AttitudeSolution::VALID))
        .count();
    assert!(valid > 0, "no VALID attitude from the replayed samples");
    println!(
        "iox2 record/replay: {n_esg} ESG and {n_aiding} aiding samples, {valid} VALID attitudes"
    );
    send_signal(service.pid(), libc::SIGINT);
}
