//! One producer per stream (issue 18) on the real binaries, each test on a bus of its own
//! (`SSGC_IOX2_PREFIX`); `cargo build --release` first. See docs/reliability.md.
//!
//! - service + simulator running: a second simulator and a second service are each refused
//!   at start (exit 2, one line naming the stream and the holder's node and pid) within 2 s,
//!   and the running pair sees nothing of it: no rejected sample, no clock jump, no deadline
//!   miss, no outage, every attitude VALID meanwhile; `ssgc status` names the simulator as
//!   the source of ESG and aiding. Then the simulator is SIGKILLed and a new one started: its
//!   publisher is registered within 1 s and the heading is VALID again within 3 s;
//! - a foreign publisher that reaches the service anyway (a service created with room for
//!   four publishers): its ESG and aiding samples are rejected as `foreign_publisher`, never
//!   used, and the heading stays VALID.
//!
//! The measured figures are printed (`-- --nocapture`).

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use bus_schema::{
    monotonic_ns, ports, AidingSample, AttitudeSolution, EsgSample, RejectReason, StatusSample,
};
use iceoryx2::prelude::*;
use ssgc_tests::client_helpers::{run_limited, ssgc, unique_prefix};
use ssgc_tests::processes::{node_on, start_ready_service, wait_until, Process, Recorder, TestDir};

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

fn status_config(dir: &TestDir) -> PathBuf {
    let config = dir.join("service.toml");
    std::fs::write(&config, "[runtime]\nstatus_rate_hz = 10\n").unwrap();
    config
}

/// A status published after `after_ns` (monotonic).
fn status_after(recorder: &Recorder, after_ns: u64) -> StatusSample {
    assert!(
        recorder.wait_for(Duration::from_secs(3), |p| p
            .status
            .is_some_and(|s| s.publish_mono_ns > after_ns)),
        "no status after the mark"
    );
    recorder.progress().status.unwrap()
}

/// `ssgc heading` exits 0 (a fresh VALID heading).
fn heading_valid(prefix: &str) -> bool {
    let (out, _) = run_limited(&mut ssgc(prefix, &["heading"]), Duration::from_secs(3));
    out.status.code() == Some(0)
}

/// Starts `name args` as a second producer: it must exit 2 within 2 s with one line on
/// stderr naming `stream` and the holder; returns that line and the time it took.
fn refused(
    name: &'static str,
    prefix: &str,
    args: &[&str],
    log: &Path,
    stream: &str,
    holder: &str,
    holder_pid: u32,
) -> (String, Duration) {
    let start = Instant::now();
    let mut second = Process::spawn(name, prefix, args, log);
    let status = second.wait(Duration::from_secs(2));
    let took = start.elapsed();
    let stderr = second.log();
    assert_eq!(
        status.and_then(|s| s.code()),
        Some(2),
        "the second {name} was not refused within 2 s:\n{stderr}"
    );
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "one line, not:\n{stderr}");
    let line = lines[0];
    assert!(line.starts_with(&format!("{name}: {stream} ")), "{line}");
    assert!(
        line.contains(&format!("node \"{holder}\" (pid {holder_pid})")),
        "{line}"
    );
    assert!(!line.contains('\u{1b}'), "no colour codes: {line:?}");
    (line.to_owned(), took)
}

/// The pids of the processes whose publishers are registered on `ssgc/esg`.
fn esg_publisher_pids(esg: &ports::PubSubService<ipc::Service, EsgSample>) -> Vec<u32> {
    let mut pids = Vec::new();
    esg.dynamic_config().list_publishers(|d| {
        if let Ok(pid) = d.node_id.pid::<ipc::Service>() {
            pids.push(pid.value() as u32);
        }
        CallbackProgression::Continue
    });
    pids
}

#[test]
fn a_second_producer_is_refused_and_a_restarted_one_taken() {
    let _serial = serial();
    let dir = TestDir::new("single-producer");
    let prefix = unique_prefix("single");
    let config = status_config(&dir);
    let service_args = [Path::new("--config"), &config];
    let mut service = start_ready_service(&prefix, &service_args, &dir.join("service.log"));
    let recorder = Recorder::start(&prefix, None);
    let mut sim = start_sim(&prefix, &dir.join("sim-1.log"), &["--speed", "1"]);
    assert!(
        wait_until(Duration::from_secs(15), || heading_valid(&prefix)),
        "no VALID heading:\n{}",
        service.log()
    );
    let before = status_after(&recorder, monotonic_ns());
    let attempt_start = monotonic_ns();

    // A second simulator and a second service while the pair runs.
    let seed = ["--scenario", scenario().to_str().unwrap(), "--seed", "99"].map(str::to_owned);
    let seed: Vec<&str> = seed.iter().map(String::as_str).collect();
    let (sim_line, sim_took) = refused(
        "ssgc-sim",
        &prefix,
        &seed,
        &dir.join("sim-second.log"),
        "ssgc/esg",
        "ssgc-sim",
        sim.pid(),
    );
    let config_arg = ["--config", config.to_str().unwrap()];
    let (service_line, service_took) = refused(
        "ssgc-service",
        &prefix,
        &config_arg,
        &dir.join("service-second.log"),
        "ssgc/attitude",
        "ssgc-service",
        service.pid(),
    );
    let attempt_end = monotonic_ns();
    // The attempts and the 200 ms after them, over which the status below is taken too.
    let window_end = attempt_end + 200_000_000;
    let after = status_after(&recorder, window_end);
    assert!(heading_valid(&prefix), "{}", service.log());

    // The running pair saw nothing.
    assert_eq!(after.rejected_total(), 0, "{after:?}");
    assert_eq!(after.clock_jumps, before.clock_jumps, "clock jumps");
    assert_eq!(after.clock_jumps, 0);
    assert_eq!(
        after.deadline_misses, before.deadline_misses,
        "deadline misses"
    );
    assert_eq!(
        after.esg_stale_events, before.esg_stale_events,
        "ESG outages"
    );
    assert_eq!((after.esg_missed, after.aiding_missed), (0, 0));
    assert!(after.esg_processed > before.esg_processed);
    for s in [&after.esg_source, &after.aiding_source] {
        assert_eq!((s.name(), s.pid), ("ssgc-sim", sim.pid()), "{after:?}");
    }
    let (out, _) = run_limited(&mut ssgc(&prefix, &["status"]), Duration::from_secs(3));
    let text = String::from_utf8_lossy(&out.stdout);
    let sources = format!(
        "sources  esg node \"ssgc-sim\" (pid {0})  aiding node \"ssgc-sim\" (pid {0})",
        sim.pid()
    );
    assert!(text.contains(&sources), "{text}");
    assert!(text.contains("clock jumps 0"), "{text}");

    // SIGKILL of the simulator, a new one at once.
    let node = node_on(&prefix, "single-producer-test");
    let esg = ports::open::<_, EsgSample>(&node).expect("ssgc/esg");
    let old_pid = sim.pid();
    sim.signal(libc::SIGKILL);
    assert!(sim.wait(Duration::from_secs(2)).is_some());
    let killed = monotonic_ns();
    assert!(
        recorder.wait_for(Duration::from_secs(2), |p| p
            .stale
            .iter()
            .any(|a| a.publish_mono_ns > killed)),
        "no ESG_STALE after the kill"
    );
    let spawned = Instant::now();
    let new_sim = start_sim(&prefix, &dir.join("sim-2.log"), &["--speed", "1"]);
    let registered = wait_until(Duration::from_secs(1), || {
        esg_publisher_pids(&esg) == [new_sim.pid()]
    });
    let publisher_after = spawned.elapsed();
    assert!(
        registered,
        "the new simulator's publisher is not alone on ssgc/esg within 1 s: {:?} (old {old_pid}):\n{}",
        esg_publisher_pids(&esg),
        new_sim.log()
    );
    let valid = wait_until(Duration::from_secs(3), || heading_valid(&prefix));
    let valid_after = spawned.elapsed();
    assert!(valid, "no VALID heading within 3 s:\n{}", service.log());
    assert!(valid_after <= Duration::from_secs(3), "{valid_after:?}");
    let last = status_after(&recorder, monotonic_ns());
    assert_eq!(last.esg_source.pid, new_sim.pid(), "{last:?}");
    assert_eq!(last.aiding_source.pid, new_sim.pid(), "{last:?}");
    assert_eq!(last.rejected_total(), 0, "{last:?}");
    assert_eq!(last.clock_jumps, 1, "the restart's backward jump");
    assert!(service.is_running());
    service.signal(libc::SIGTERM);
    service.expect_success(Duration::from_secs(2));
    drop(new_sim);

    let recorded = recorder.finish();
    let during: Vec<&AttitudeSolution> = recorded
        .attitudes
        .iter()
        .filter(|a| a.publish_mono_ns >= attempt_start && a.publish_mono_ns <= window_end)
        .collect();
    assert!(during.len() > 5, "{}", during.len());
    assert!(
        during.iter().all(|a| a.has(AttitudeSolution::VALID)),
        "an attitude not VALID during the attempts"
    );
    eprintln!(
        "second simulator refused in {:.0} ms: {sim_line}\nsecond service refused in {:.0} ms: \
         {service_line}\nover the attempts ({:.2} s, {} attitudes, all VALID): {} ESG samples \
         processed, rejected 0, clock jumps 0, deadline misses +0, outages +0\nSIGKILL of the \
         simulator: the new one's publisher registered {:.0} ms after its start, VALID {:.0} ms \
         after it; 1 clock jump, 0 rejected",
        sim_took.as_secs_f64() * 1e3,
        service_took.as_secs_f64() * 1e3,
        (attempt_end - attempt_start) as f64 * 1e-9,
        during.len(),
        after.esg_processed - before.esg_processed,
        publisher_after.as_secs_f64() * 1e3,
        valid_after.as_secs_f64() * 1e3,
    );
}

/// Creates `ssgc/esg` or `ssgc/aiding` with the topic's QoS but room for four publishers, as a
/// build before issue 18 did: a second publisher is then admitted.
fn open_roomy<T: bus_schema::Topic>(
    node: &Node<ipc::Service>,
) -> ports::PubSubService<ipc::Service, T> {
    let q = T::QOS;
    node.service_builder(&q.service.try_into().unwrap())
        .publish_subscribe::<T>()
        .history_size(q.history_size)
        .subscriber_max_buffer_size(q.subscriber_max_buffer_size)
        .max_publishers(4)
        .max_subscribers(q.max_subscribers)
        .max_nodes(q.max_nodes)
        .enable_safe_overflow(q.safe_overflow)
        .create()
        .expect("create the service")
}

#[test]
fn samples_of_a_foreign_publisher_are_rejected_and_never_used() {
    let _serial = serial();
    let dir = TestDir::new("foreign-publisher");
    let prefix = unique_prefix("foreign");
    let node = node_on(&prefix, "foreign-injector");
    let esg = open_roomy::<EsgSample>(&node);
    let aiding = open_roomy::<AidingSample>(&node);
    let config = status_config(&dir);
    let mut service = start_ready_service(
        &prefix,
        &[Path::new("--config"), &config],
        &dir.join("service.log"),
    );
    let recorder = Recorder::start(&prefix, None);
    let sim = start_sim(&prefix, &dir.join("sim.log"), &["--speed", "1"]);
    let sim_pid = sim.pid();
    assert!(
        wait_until(Duration::from_secs(15), || heading_valid(&prefix)),
        "no VALID heading:\n{}",
        service.log()
    );
    let before = status_after(&recorder, monotonic_ns());

    // The injector's samples are well-formed: only their origin is wrong.
    let esg_pub = ports::publisher(&esg).expect("a second ESG publisher (room for four)");
    let aiding_pub = ports::publisher(&aiding).expect("a second aiding publisher");
    // Off the simulator's 10 ms grid: an attitude of this time would answer a foreign sample.
    let foreign_t_ns = before.t_ns + 1_000_000_003;
    let start = monotonic_ns();
    const ESG_N: u64 = 50;
    const AIDING_N: u64 = 5;
    for i in 0..ESG_N {
        let sample = EsgSample {
            seq: i,
            t_ns: foreign_t_ns,
            publish_mono_ns: monotonic_ns(),
            h1_pickoff: [0.0, 0.0, 1.0],
            ..EsgSample::default()
        };
        esg_pub.send_copy(sample).expect("send");
        if i % 10 == 0 {
            let a = AidingSample {
                seq: i / 10,
                t_ns: sample.t_ns,
                lat_rad: 0.1,
                flags: AidingSample::POSITION_VALID,
                ..AidingSample::default()
            };
            aiding_pub.send_copy(a).expect("send");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let end = monotonic_ns();
    let after = status_after(&recorder, end + 200_000_000);
    assert!(heading_valid(&prefix), "{}", service.log());
    assert_eq!(
        after.rejected_by(RejectReason::ForeignPublisher),
        ESG_N + AIDING_N,
        "{after:?}"
    );
    assert_eq!(
        after.rejected_total(),
        ESG_N + AIDING_N,
        "only foreign rejections"
    );
    assert_eq!(after.clock_jumps, 0, "the foreign clock was never taken");
    assert_eq!(after.esg_stale_events, before.esg_stale_events);
    assert_eq!(after.esg_source.pid, sim.pid());
    assert_eq!(after.aiding_source.pid, sim.pid());
    let (out, _) = run_limited(
        &mut ssgc(&prefix, &["status", "--json"]),
        Duration::from_secs(3),
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("status JSON");
    assert_eq!(
        json["counters"]["rejected"]["foreign_publisher"],
        ESG_N + AIDING_N
    );
    assert_eq!(json["sources"]["esg"]["pid"], sim.pid());
    let log = service.log();
    assert!(log.contains("from a foreign publisher"), "{log}");
    assert!(!log.contains("new publisher"), "{log}");
    drop((esg_pub, aiding_pub));
    service.signal(libc::SIGTERM);
    service.expect_success(Duration::from_secs(2));
    drop(sim);
    let recorded = recorder.finish();
    let during: Vec<&AttitudeSolution> = recorded
        .attitudes
        .iter()
        .filter(|a| a.publish_mono_ns >= start && a.publish_mono_ns <= end)
        .collect();
    assert!(
        during.iter().all(|a| a.has(AttitudeSolution::VALID)),
        "an attitude not VALID while the foreign samples came"
    );
    assert!(
        recorded.attitudes.iter().all(|a| a.t_ns != foreign_t_ns),
        "a foreign sample was answered"
    );
    eprintln!(
        "foreign publisher: {ESG_N} ESG and {AIDING_N} aiding samples rejected as \
         foreign_publisher, {} attitudes meanwhile all VALID, 0 clock jumps; sources still \
         node \"ssgc-sim\" (pid {sim_pid})",
        during.len(),
    );
}
