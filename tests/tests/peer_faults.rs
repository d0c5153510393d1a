//! Peer faults (issue 5, item 2) on the real binaries, each test on a bus of its own
//! (`SSGC_IOX2_PREFIX`); `cargo build --release` first. See docs/reliability.md.
//!
//! - the simulator SIGKILLed and restarted three times under one service: ESG_STALE within
//!   the deadline, the held heading coasts with its σ growing, and a VALID heading returns
//!   within 1 s of the new simulator's first sample (its clock starts again at the scenario
//!   epoch: a backward jump), the service never restarts, nothing is rejected or lost;
//! - the simulator's clock jumping (`--time-jump-at`): +3 s bridged by prediction, −2 s taken
//!   after `runtime.time_resync_samples` (10) samples, +120 s beyond `runtime.max_bridge_s`
//!   restarting the filter from its estimates;
//! - the service SIGKILLed ten times in a row: `ssgc heading`, `ssgc status` and `ssgc watch`
//!   exit 2 within 1 s, and every new service starts cleanly on the same bus.
//!
//! The measured figures are printed (`-- --nocapture`).

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use bus_schema::{monotonic_ns, AttitudeSolution, RejectReason, StatusSample};
use esg_model::earth::wrap_pi;
use ssgc_tests::client_helpers::{
    bus_leftovers, remove_prefix_segment, run_limited, ssgc, unique_prefix, wait_limited,
};
use ssgc_tests::processes::{node_on, start_ready_service, Process, Recorder, TestDir};

/// The tests run one after the other: they are timed in real time on a small machine.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

fn scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper-fig3-calibration.toml")
}

fn start_sim(prefix: &str, log: &Path, extra: &[&str]) -> Process {
    let scenario = scenario();
    let mut args = vec!["--scenario", scenario.to_str().unwrap()];
    args.extend_from_slice(extra);
    Process::spawn("ssgc-sim", prefix, &args, log)
}

/// The scenario's heading is 30° with a 1° yaw: a solution far from it is garbage.
fn plausible(a: &AttitudeSolution) -> bool {
    wrap_pi(a.heading_rad - 30f64.to_radians()).abs() < 2f64.to_radians()
}

fn ms(ns: u64) -> f64 {
    ns as f64 * 1e-6
}

fn arcsec(rad: f64) -> f64 {
    rad.to_degrees() * 3600.0
}

fn final_status(recorder: &Recorder) -> StatusSample {
    recorder.progress().status.expect("a status sample")
}

#[test]
fn a_restarted_simulator_is_flagged_coasted_and_recovered_without_restarting_the_service() {
    let _serial = serial();
    let dir = TestDir::new("faults-sim-restart");
    let prefix = unique_prefix("fsimrestart");
    let config = dir.join("service.toml");
    std::fs::write(&config, "[runtime]\nstatus_rate_hz = 10\n").unwrap();
    let mut service = start_ready_service(
        &prefix,
        &[Path::new("--config"), &config],
        &dir.join("service.log"),
    );
    let recorder = Recorder::start(&prefix, None);
    const RESTARTS: usize = 3;
    let mut spawned = Vec::new();
    let mut killed = Vec::new();
    let mut processed = 0;
    for cycle in 0..=RESTARTS {
        spawned.push(monotonic_ns());
        let mut sim = start_sim(
            &prefix,
            &dir.join(&format!("sim-{cycle}.log")),
            &["--speed", "1"],
        );
        // 1.5 s of samples from this simulator.
        let flowing = recorder.wait_for(Duration::from_secs(15), |p| {
            p.status.is_some_and(|s| s.esg_processed >= processed + 150)
        });
        assert!(flowing, "cycle {cycle}: no samples:\n{}", service.log());
        assert!(service.is_running(), "{}", service.log());
        if cycle == RESTARTS {
            sim.signal(libc::SIGTERM);
            sim.expect_success(Duration::from_secs(2));
            break;
        }
        killed.push(monotonic_ns());
        sim.signal(libc::SIGKILL);
        assert!(sim.wait(Duration::from_secs(2)).is_some());
        // An outage: the service coasts.
        std::thread::sleep(Duration::from_millis(400));
        processed = final_status(&recorder).esg_processed;
    }
    std::thread::sleep(Duration::from_millis(300));
    let status = final_status(&recorder);
    assert!(service.is_running(), "{}", service.log());
    service.signal(libc::SIGTERM);
    service.expect_success(Duration::from_secs(2));
    let recorded = recorder.finish();
    let log = service.log();

    let a = &recorded.attitudes;
    for (i, &kill_ns) in killed.iter().enumerate() {
        let restart_ns = spawned[i + 1];
        let coasting: Vec<&AttitudeSolution> = a
            .iter()
            .filter(|x| {
                x.publish_mono_ns > kill_ns
                    && x.publish_mono_ns < restart_ns
                    && x.has(AttitudeSolution::ESG_STALE)
            })
            .collect();
        let first_stale = coasting.first().expect("ESG_STALE after the kill");
        // The solution the service holds: its last VALID one before coasting. A sample the
        // simulator published just before the kill may be answered after `kill_ns`.
        let before = a
            .iter()
            .rev()
            .find(|x| {
                x.publish_mono_ns < first_stale.publish_mono_ns && x.has(AttitudeSolution::VALID)
            })
            .expect("a VALID attitude before the coasting");
        assert!(before.source_publish_mono_ns < kill_ns);
        let stale_after_kill = first_stale.publish_mono_ns - kill_ns;
        let stale_after_sample = first_stale.publish_mono_ns - first_stale.source_publish_mono_ns;
        assert!(
            ms(stale_after_kill) <= 100.0,
            "ESG_STALE {:.1} ms after the kill",
            ms(stale_after_kill)
        );
        // Coasting: the held heading, never VALID, σ growing by prediction.
        assert!(coasting.len() >= 5, "{}", coasting.len());
        for w in coasting.windows(2) {
            assert!(!w[1].has(AttitudeSolution::VALID));
            assert_eq!(w[1].heading_rad, before.heading_rad);
            assert!(w[1].heading_sigma_rad >= w[0].heading_sigma_rad, "{w:?}");
        }
        let last = coasting.last().unwrap();
        assert!(
            last.heading_sigma_rad > before.heading_sigma_rad,
            "σ did not grow: {} → {}",
            before.heading_sigma_rad,
            last.heading_sigma_rad
        );
        // Recovery: the new simulator's first sample, then the first VALID heading.
        let first_new = a
            .iter()
            .find(|x| x.source_publish_mono_ns > restart_ns)
            .expect("an attitude for the new simulator");
        let valid = a
            .iter()
            .find(|x| x.source_publish_mono_ns > restart_ns && x.has(AttitudeSolution::VALID))
            .expect("a VALID attitude after the restart");
        let recovery = valid.publish_mono_ns - first_new.source_publish_mono_ns;
        assert!(
            ms(recovery) <= 1000.0,
            "VALID {:.0} ms after the first new sample",
            ms(recovery)
        );
        assert!(plausible(valid), "{valid:?}");
        eprintln!(
            "restart {}: ESG_STALE {:.1} ms after SIGKILL ({:.1} ms after the last sample); \
             coasting {} attitudes, σ {:.3}″ → {:.3}″ (+{:.2e}″); VALID {:.1} ms after the \
             first new sample ({} samples later), heading {:.3}°",
            i + 1,
            ms(stale_after_kill),
            ms(stale_after_sample),
            coasting.len(),
            arcsec(before.heading_sigma_rad),
            arcsec(last.heading_sigma_rad),
            arcsec(last.heading_sigma_rad - before.heading_sigma_rad),
            ms(recovery),
            valid.source_seq - first_new.source_seq,
            valid.heading_rad.to_degrees()
        );
    }
    let jumps = log.matches("ESG clock jump #").count();
    assert_eq!(jumps, RESTARTS, "{log}");
    assert_eq!(log.matches("from a new publisher").count(), RESTARTS);
    assert!(!log.contains("restarts from its estimates"), "{log}");
    assert_eq!(status.rejected.iter().sum::<u64>(), 0, "{status:?}");
    assert_eq!((status.esg_missed, status.aiding_missed), (0, 0));
    assert!(status.esg_stale_events as usize >= RESTARTS, "{status:?}");
    eprintln!(
        "{RESTARTS} simulator restarts survived by one service: {} ESG samples processed, 0 \
         rejected, 0 missed, {} outages, {} clock jumps (backward, new publisher)",
        status.esg_processed, status.esg_stale_events, jumps
    );
    drop(node_on(&prefix, "faults-cleanup"));
    remove_prefix_segment(&prefix);
}

/// The first attitude answering a sample at or after `t_s` of the scenario (by `t_ns`), and
/// the first VALID one from there.
fn first_from(a: &[AttitudeSolution], epoch_ns: u64, t_s: f64, after: usize) -> (usize, usize) {
    let t_ns = epoch_ns + (t_s * 1e9).round() as u64;
    let first = after
        + a[after..]
            .iter()
            .position(|x| x.t_ns >= t_ns && !x.has(AttitudeSolution::ESG_STALE))
            .expect("an attitude at the new time");
    let valid = first
        + a[first..]
            .iter()
            .position(|x| x.has(AttitudeSolution::VALID))
            .expect("a VALID attitude");
    (first, valid)
}

#[test]
fn clock_jumps_are_bridged_resynced_or_restart_the_filter_as_documented() {
    let _serial = serial();
    let dir = TestDir::new("faults-clock-jumps");
    let prefix = unique_prefix("fclockjump");
    let config = dir.join("service.toml");
    std::fs::write(&config, "[runtime]\nstatus_rate_hz = 10\n").unwrap();
    let mut service = start_ready_service(
        &prefix,
        &[Path::new("--config"), &config],
        &dir.join("service.log"),
    );
    let recorder = Recorder::start(&prefix, None);
    // Simulated time 0–2 s, then 5–6 s (+3), 4–8 s (−2), 128–131 s (+120): 1000 samples.
    let mut sim = start_sim(
        &prefix,
        &dir.join("sim.log"),
        &[
            "--speed",
            "4",
            "--max-steps",
            "1000",
            "--time-jump-at",
            "2:+3",
            "--time-jump-at",
            "6:-2",
            "--time-jump-at",
            "8:+120",
        ],
    );
    sim.expect_success(Duration::from_secs(30));
    let settled = recorder.wait_for(Duration::from_secs(5), |p| {
        p.status
            .is_some_and(|s| s.esg_processed + s.rejected_by(RejectReason::TimeBackwards) >= 1000)
    });
    assert!(
        settled,
        "{:?}\n{}",
        recorder.progress().status,
        service.log()
    );
    std::thread::sleep(Duration::from_millis(200));
    let status = final_status(&recorder);
    assert!(service.is_running(), "{}", service.log());
    service.signal(libc::SIGTERM);
    service.expect_success(Duration::from_secs(2));
    let log = service.log();
    let recorded = recorder.finish();
    let a = &recorded.attitudes;
    let epoch_ns = a
        .iter()
        .map(|x| x.t_ns)
        .filter(|t| *t > 0)
        .min()
        .expect("attitudes");

    // +3 s: bridged, the first sample at the new time is solved.
    let (f1, v1) = first_from(a, epoch_ns, 5.0, 0);
    assert_eq!(v1, f1, "{:?}", &a[f1]);
    // −2 s: the first 9 samples behind the time base are rejected, the 10th is solved.
    let back_from = f1
        + a[f1..]
            .iter()
            .position(|x| x.t_ns < a[f1].t_ns)
            .expect("attitudes after the backward jump");
    let (f2, v2) = first_from(a, epoch_ns, 4.0, back_from);
    assert_eq!(a[v2].source_seq - a[f2].source_seq, 9, "{:?}", &a[f2..=v2]);
    // +120 s: the filter restarts from its estimates, initialised by the aiding of that step.
    let (f3, v3) = first_from(a, epoch_ns, 128.0, v2);
    let recoveries = [(f1, v1), (f2, v2), (f3, v3)].map(|(f, v)| {
        (
            a[v].source_seq - a[f].source_seq,
            ms(a[v].publish_mono_ns - a[f].source_publish_mono_ns),
        )
    });
    for (i, (samples, wall_ms)) in recoveries.iter().enumerate() {
        assert!(*wall_ms <= 1000.0, "jump {}: {wall_ms:.0} ms", i + 1);
        let _ = samples;
    }
    for v in [v1, v2, v3] {
        assert!(plausible(&a[v]), "{:?}", a[v]);
    }
    let last = a
        .iter()
        .rev()
        .find(|x| x.source_seq == 999 && !x.has(AttitudeSolution::ESG_STALE))
        .expect("the answer to the last sample");
    assert!(
        last.has(AttitudeSolution::VALID) && plausible(last),
        "{last:?}"
    );

    let jump_lines: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("ESG clock jump #"))
        .collect();
    assert_eq!(jump_lines.len(), 3, "{log}");
    assert!(jump_lines[0].contains("(+3.010 s since the last sample), bridged by prediction"));
    assert!(
        jump_lines[1].contains("from the same publisher")
            && jump_lines[1].contains("(-1.900 s since the last sample), bridged by prediction"),
        "{}",
        jump_lines[1]
    );
    assert!(
        jump_lines[2].contains("(+120.010 s since the last sample)")
            && jump_lines[2].contains("restarts from its estimates (restart #1)"),
        "{}",
        jump_lines[2]
    );
    assert!(log.contains("3 clock jumps, 1 filter restarts"), "{log}");
    // Counted rejections: the 9 ESG samples of the backward step and the aiding message
    // published before them (taken after all once the ESG stream stepped back); nothing lost.
    assert_eq!(
        status.rejected_by(RejectReason::TimeBackwards),
        10,
        "{status:?}"
    );
    assert_eq!(status.rejected.iter().sum::<u64>(), 10, "{status:?}");
    assert_eq!((status.esg_missed, status.aiding_missed), (0, 0));
    assert_eq!((status.esg_processed, status.aiding_processed), (991, 10));
    eprintln!(
        "clock jumps: +3 s bridged, VALID after {} samples ({:.1} ms); −2 s resynced after {} \
         samples ({:.1} ms, 9 ESG + 1 aiding counted time_backwards rejections); +120 s filter \
         restart, VALID after {} samples ({:.1} ms); 991 ESG and 10 aiding processed, 0 missed",
        recoveries[0].0,
        recoveries[0].1,
        recoveries[1].0,
        recoveries[1].1,
        recoveries[2].0,
        recoveries[2].1
    );
    drop(node_on(&prefix, "faults-cleanup"));
    remove_prefix_segment(&prefix);
}

/// Runs `ssgc args` to its end (at most 5 s): exit code and time taken.
fn client(prefix: &str, args: &[&str]) -> (Option<i32>, Duration) {
    let (out, took) = run_limited(&mut ssgc(prefix, args), Duration::from_secs(5));
    (out.status.code(), took)
}

#[test]
fn a_sigkilled_service_makes_clients_exit_2_and_ten_new_services_start_cleanly() {
    let _serial = serial();
    let dir = TestDir::new("faults-service-kill");
    let prefix = unique_prefix("fsvckill");
    let mut sim = start_sim(&prefix, &dir.join("sim.log"), &["--speed", "1"]);
    const CYCLES: usize = 10;
    let mut worst = [Duration::ZERO; 4]; // heading, status, watch, VALID after start
    for cycle in 0..=CYCLES {
        let started = Instant::now();
        let log = dir.join(&format!("service-{cycle}.log"));
        let mut service = start_ready_service::<&str>(&prefix, &[], &log);
        // A usable heading from the new service.
        let mut ok = false;
        while !ok && started.elapsed() < Duration::from_secs(15) {
            ok = client(&prefix, &["heading"]).0 == Some(0);
            if !ok {
                std::thread::sleep(Duration::from_millis(50));
            }
        }
        assert!(ok, "cycle {cycle}: no usable heading:\n{}", service.log());
        worst[3] = worst[3].max(started.elapsed());
        for bad in ["ERROR", "panicked"] {
            assert!(!service.log().contains(bad), "{}", service.log());
        }
        if cycle == CYCLES {
            service.signal(libc::SIGTERM);
            service.expect_success(Duration::from_secs(2));
            break;
        }
        let mut watch = ssgc(&prefix, &["watch"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("ssgc watch");
        std::thread::sleep(Duration::from_millis(300));
        assert!(
            matches!(watch.try_wait(), Ok(None)),
            "ssgc watch ended early"
        );

        service.signal(libc::SIGKILL);
        let killed = Instant::now();
        assert!(service.wait(Duration::from_secs(2)).is_some());
        let (heading, _) = client(&prefix, &["heading"]);
        let heading_after = killed.elapsed();
        let (status, _) = client(&prefix, &["status"]);
        let status_after = killed.elapsed();
        let watch_status = wait_limited(&mut watch, Duration::from_secs(5));
        let watch_after = killed.elapsed();
        if watch_status.is_none() {
            let _ = watch.kill();
        }
        assert_eq!(heading, Some(2), "cycle {cycle}: ssgc heading");
        assert_eq!(status, Some(2), "cycle {cycle}: ssgc status");
        assert_eq!(
            watch_status.and_then(|s| s.code()),
            Some(2),
            "cycle {cycle}: ssgc watch"
        );
        for (i, took) in [heading_after, status_after, watch_after]
            .into_iter()
            .enumerate()
        {
            assert!(took <= Duration::from_secs(1), "cycle {cycle}: {took:?}");
            worst[i] = worst[i].max(took);
        }
    }
    assert!(sim.is_running(), "the simulator died:\n{}", sim.log());
    sim.signal(libc::SIGTERM);
    sim.expect_success(Duration::from_secs(2));
    drop(node_on(&prefix, "faults-cleanup"));
    let leftovers = bus_leftovers(&prefix);
    assert!(leftovers.is_empty(), "left on the bus: {leftovers:?}");
    eprintln!(
        "{CYCLES} service SIGKILLs: after the kill `ssgc heading` exit 2 within {:.0} ms, \
         `ssgc status` within {:.0} ms, `ssgc watch` within {:.0} ms (worst, from the kill); \
         each new service gave a usable heading within {:.2} s of its start",
        worst[0].as_secs_f64() * 1e3,
        worst[1].as_secs_f64() * 1e3,
        worst[2].as_secs_f64() * 1e3,
        worst[3].as_secs_f64()
    );
    remove_prefix_segment(&prefix);
}
