//! `ssgc-sim --speed max` against a subscriber of this test process: every sample arrives, in
//! order, aiding before the ESG sample of its step; a consumer that stops reading makes the
//! simulator fail with one line instead of hanging; a stop signal ends a blocked run at once.
//!
//! Measurements (numbers printed, nothing asserted on timing):
//! `cargo test --release -p sensors-sim --test lockstep -- --nocapture --include-ignored`

mod common;

use std::time::{Duration, Instant};

use bus_schema::ports;
use bus_schema::{monotonic_ns, AidingSample, EsgSample, TruthSample};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use common::{Sim, PERIOD_NS, SHORT_STEPS, STEPS_PER_MEASUREMENT};

/// The consumer's WaitSet timeout: the bound on a lost wake-up.
const WAKE_TIMEOUT: Duration = Duration::from_millis(20);

/// The consumer side: ESG and aiding subscribers, woken by the ESG event.
struct Consumer {
    esg: Subscriber<ipc::Service, EsgSample, ()>,
    aiding: Subscriber<ipc::Service, AidingSample, ()>,
    esg_events: Listener<ipc::Service>,
    // Services after the ports, node last.
    _services: (
        ports::PubSubService<ipc::Service, EsgSample>,
        ports::PubSubService<ipc::Service, AidingSample>,
    ),
    _node: Node<ipc::Service>,
}

impl Consumer {
    fn new(prefix: &str) -> Consumer {
        let node = common::node(prefix, "lockstep-consumer");
        let esg_service = ports::open::<_, EsgSample>(&node).expect("ssgc/esg");
        let aiding_service = ports::open::<_, AidingSample>(&node).expect("ssgc/aiding");
        let events = ports::open_topic_event::<_, EsgSample>(&node).expect("ssgc/esg/event");
        Consumer {
            esg: ports::subscriber(&esg_service).expect("esg subscriber"),
            aiding: ports::subscriber(&aiding_service).expect("aiding subscriber"),
            esg_events: ports::listener(&events).expect("listener"),
            _services: (esg_service, aiding_service),
            _node: node,
        }
    }
}

/// What the consumer saw.
#[derive(Default)]
struct Seen {
    esg: u64,
    /// `t_ns` of every aiding message, in arrival order.
    aiding_t_ns: Vec<u64>,
    first_esg_mono_ns: u64,
    last_esg_mono_ns: u64,
    /// Wake-ups by timeout that found samples: notifications iceoryx2 lost.
    lost_wake_ups: u64,
}

impl Seen {
    /// Takes each ESG sample, then drains the aiding (everything sent before that sample is
    /// visible now), and checks numbering and that the aiding of a measurement step arrived
    /// with its ESG sample.
    fn drain(&mut self, c: &Consumer) {
        loop {
            let Some(s) = c.esg.receive().expect("receive esg") else {
                return;
            };
            while let Some(a) = c.aiding.receive().expect("receive aiding") {
                a.validate().expect("valid aiding");
                assert_eq!(
                    a.seq,
                    self.aiding_t_ns.len() as u64,
                    "aiding seq without gap"
                );
                self.aiding_t_ns.push(a.t_ns);
            }
            s.validate().expect("valid esg");
            assert_eq!(s.seq, self.esg, "esg seq without gap or duplicate");
            if s.seq % STEPS_PER_MEASUREMENT == 0 {
                let m = (s.seq / STEPS_PER_MEASUREMENT) as usize;
                assert_eq!(
                    self.aiding_t_ns.get(m),
                    Some(&s.t_ns),
                    "the aiding of step {} is there when its ESG sample is",
                    s.seq
                );
            }
            if self.esg == 0 {
                self.first_esg_mono_ns = monotonic_ns();
            }
            self.esg += 1;
            self.last_esg_mono_ns = monotonic_ns();
        }
    }
}

#[test]
fn speed_max_delivers_every_sample_in_order_to_a_lockstep_subscriber() {
    let prefix = common::prefix("lockstep");
    let truth_csv = common::scratch("lockstep-truth.csv");
    let (seen, status, stderr) =
        consume_in_lockstep(&prefix, &common::data("short.toml"), &truth_csv);
    assert!(status.success(), "{status}: {stderr}");
    assert_eq!(seen.esg, SHORT_STEPS, "every working step");
    assert_eq!(
        seen.aiding_t_ns.len() as u64,
        SHORT_STEPS / STEPS_PER_MEASUREMENT
    );

    let mut reader = csv::Reader::from_path(&truth_csv).expect("truth.csv");
    let header = reader.headers().expect("header").clone();
    let t_ns_column = header
        .iter()
        .position(|h| h == "t_ns")
        .expect("t_ns column");
    assert!(header.iter().any(|h| h == "t_s") && header.iter().any(|h| h == "c_h"));
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.expect("row")).collect();
    let truth_t_ns: Vec<u64> = rows
        .iter()
        .map(|r| r[t_ns_column].parse().unwrap())
        .collect();
    assert_eq!(
        truth_t_ns, seen.aiding_t_ns,
        "truth rows join aiding on t_ns"
    );

    let span_s = (seen.last_esg_mono_ns - seen.first_esg_mono_ns) as f64 * 1e-9;
    println!(
        "lockstep: {} ESG + {} aiding samples received in {span_s:.3} s = {:.0} ESG samples/s \
         ({:.0} × real time), {} lost wake-ups",
        seen.esg,
        seen.aiding_t_ns.len(),
        seen.esg as f64 / span_s,
        seen.esg as f64 / span_s * PERIOD_NS as f64 * 1e-9,
        seen.lost_wake_ups,
    );
    println!("ssgc-sim: {}", stderr.lines().last().unwrap_or(""));
    assert_eq!(common::leftovers(&prefix), Vec::<std::path::PathBuf>::new());
    common::remove_global_mgmt(&prefix);
}

/// Runs the short scenario at `--speed max` against a [`Consumer`] woken by its WaitSet.
fn consume_in_lockstep(
    prefix: &str,
    scenario: &std::path::Path,
    truth_csv: &std::path::Path,
) -> (Seen, std::process::ExitStatus, String) {
    let consumer = Consumer::new(prefix);
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .expect("waitset");
    let guard = waitset
        .attach_notification(&consumer.esg_events)
        .expect("attach");

    let mut sim = Sim::spawn(
        prefix,
        &[
            "--scenario",
            scenario.to_str().unwrap(),
            "--speed",
            "max",
            "--truth-csv",
            truth_csv.to_str().unwrap(),
        ],
    );
    let mut seen = Seen::default();
    let deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        let mut woken = false;
        let mut on_event = |id: WaitSetAttachmentId<ipc::Service>| {
            woken |= id.has_event_from(&guard);
            CallbackProgression::Continue
        };
        waitset
            .wait_and_process_once_with_timeout(&mut on_event, WAKE_TIMEOUT)
            .expect("wait");
        // Drain the listener on every wake-up, the timeout included: iceoryx2 0.10 can lose a
        // wake-up (its listener state stays "notified" with an empty socket, so notifiers stop
        // sending); try_wait resets it.
        consumer
            .esg_events
            .try_wait(|_| {})
            .expect("drain listener");
        let before = seen.esg;
        seen.drain(&consumer);
        if !woken && seen.esg > before {
            seen.lost_wake_ups += 1;
        }
        if let Some(status) = sim.exited() {
            seen.drain(&consumer); // what was sent before the exit
            break status;
        }
        assert!(Instant::now() < deadline, "ssgc-sim did not finish");
    };
    let stderr = sim.stderr();
    (seen, status, stderr)
}

/// Throughput of `--speed max` over one simulated hour (360 000 steps) with the counting
/// consumer. Prints numbers; asserts only counts.
#[test]
#[ignore = "a measurement, run with --include-ignored --nocapture"]
fn lockstep_throughput_over_one_hour() {
    let prefix = common::prefix("hour");
    let text = std::fs::read_to_string(common::data("short.toml")).unwrap();
    let scenario = common::scratch("hour.toml");
    std::fs::write(
        &scenario,
        text.replacen("duration_h = 0.05", "duration_h = 1", 1),
    )
    .unwrap();
    let truth_csv = common::scratch("hour-truth.csv");
    let start = Instant::now();
    let (seen, status, stderr) = consume_in_lockstep(&prefix, &scenario, &truth_csv);
    let wall = start.elapsed();
    assert!(status.success(), "{status}: {stderr}");
    assert_eq!(seen.esg, 360_000);
    let span_s = (seen.last_esg_mono_ns - seen.first_esg_mono_ns) as f64 * 1e-9;
    println!(
        "lockstep, 1 h: {} ESG samples in {span_s:.3} s = {:.0} samples/s (process start to \
         exit {wall:.2?}), {} lost wake-ups",
        seen.esg,
        seen.esg as f64 / span_s,
        seen.lost_wake_ups,
    );
    println!("ssgc-sim: {}", stderr.lines().last().unwrap_or(""));
    assert_eq!(common::leftovers(&prefix), Vec::<std::path::PathBuf>::new());
    common::remove_global_mgmt(&prefix);
}

#[test]
fn a_consumer_that_stops_reading_fails_the_run_with_one_line() {
    let prefix = common::prefix("stall");
    let consumer = Consumer::new(&prefix);
    let scenario = common::data("short.toml");
    let mut sim = Sim::spawn(
        &prefix,
        &["--scenario", scenario.to_str().unwrap(), "--speed", "max"],
    );
    // Read a few samples (this completes the connection), then stop reading, as a consumer
    // that hangs or died and was not yet cleaned up.
    let mut seen = 0;
    let start = Instant::now();
    while seen < 10 && start.elapsed() < Duration::from_secs(10) {
        while consumer.aiding.receive().unwrap().is_some() {}
        match consumer.esg.receive().unwrap() {
            Some(_) => seen += 1,
            None => std::thread::sleep(Duration::from_micros(200)),
        }
    }
    assert_eq!(seen, 10);
    let stalled = Instant::now();
    let status = sim.wait(Duration::from_secs(30)).expect("ssgc-sim gave up");
    let waited = stalled.elapsed();
    let stderr = sim.stderr();
    assert_eq!(status.code(), Some(1), "{stderr}");
    let last = stderr.lines().last().unwrap_or("");
    assert!(
        last.starts_with("ssgc-sim: ") && last.contains("ssgc/"),
        "{stderr}"
    );
    println!("stalled consumer: ssgc-sim exited 1 after {waited:.1?}: {last}");
    drop(consumer);
    assert_eq!(common::leftovers(&prefix), Vec::<std::path::PathBuf>::new());
    common::remove_global_mgmt(&prefix);
}

#[test]
fn a_consumer_that_leaves_ends_the_run_with_one_line() {
    let prefix = common::prefix("leave");
    let consumer = Consumer::new(&prefix);
    let scenario = common::data("short.toml");
    let mut sim = Sim::spawn(
        &prefix,
        &["--scenario", scenario.to_str().unwrap(), "--speed", "max"],
    );
    let mut seen = 0;
    let start = Instant::now();
    while seen < 1500 && start.elapsed() < Duration::from_secs(10) {
        while consumer.aiding.receive().unwrap().is_some() {}
        match consumer.esg.receive().unwrap() {
            Some(_) => seen += 1,
            None => std::thread::sleep(Duration::from_micros(100)),
        }
    }
    assert_eq!(seen, 1500);
    drop(consumer); // unsubscribes cleanly, as a service that exits
    let status = sim.wait(Duration::from_secs(5)).expect("ssgc-sim ended");
    let stderr = sim.stderr();
    assert_eq!(status.code(), Some(1), "{stderr}");
    let last = stderr.lines().last().unwrap_or("");
    assert!(last.contains("every subscriber left ssgc/"), "{stderr}");
    assert_eq!(common::leftovers(&prefix), Vec::<std::path::PathBuf>::new());
    common::remove_global_mgmt(&prefix);
}

#[test]
fn sigint_ends_a_run_blocked_on_a_full_subscriber_at_once() {
    let prefix = common::prefix("blocked");
    let consumer = Consumer::new(&prefix);
    let truth_csv = common::scratch("blocked-truth.csv");
    let scenario = common::data("short.toml");
    let mut sim = Sim::spawn(
        &prefix,
        &[
            "--scenario",
            scenario.to_str().unwrap(),
            "--speed",
            "max",
            "--truth-csv",
            truth_csv.to_str().unwrap(),
        ],
    );
    let start = Instant::now();
    while consumer.esg.receive().unwrap().is_none() && start.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_micros(200));
    }
    std::thread::sleep(Duration::from_millis(300)); // blocked in send by now
    sim.signal(libc::SIGINT);
    let signalled = Instant::now();
    let status = sim.wait(Duration::from_secs(5)).expect("ssgc-sim stopped");
    let took = signalled.elapsed();
    let stderr = sim.stderr();
    assert!(status.success(), "{status}: {stderr}");
    assert!(took < Duration::from_secs(1), "stopped after {took:?}");
    let text = std::fs::read_to_string(&truth_csv).unwrap();
    assert!(text.starts_with("t_s,") && text.ends_with('\n'), "flushed");
    println!("blocked run: SIGINT → exit 0 in {took:.1?}");
    drop(consumer);
    assert_eq!(common::leftovers(&prefix), Vec::<std::path::PathBuf>::new());
    common::remove_global_mgmt(&prefix);
}

/// `--speed 1` for 10 s with a WaitSet subscriber: mean rate, lateness of the publications
/// against the schedule k · 10 ms, and delivery latency. Prints numbers; asserts only counts.
#[test]
#[ignore = "takes 10 s; a measurement, run with --include-ignored --nocapture"]
fn real_time_rate_and_lateness() {
    let prefix = common::prefix("realtime");
    measure_real_time(&prefix);
    assert_eq!(common::leftovers(&prefix), Vec::<std::path::PathBuf>::new());
    common::remove_global_mgmt(&prefix);
}

fn measure_real_time(prefix: &str) {
    const STEPS: u64 = 1_000;
    let node = common::node(prefix, "realtime-consumer");
    let service = ports::open::<_, EsgSample>(&node).unwrap();
    let esg = ports::subscriber(&service).unwrap();
    let truth_service = ports::open::<_, TruthSample>(&node).unwrap();
    let truth = ports::subscriber(&truth_service).unwrap();
    let listener =
        ports::listener(&ports::open_topic_event::<_, EsgSample>(&node).unwrap()).unwrap();
    let waitset = WaitSetBuilder::new().create::<ipc::Service>().unwrap();
    let _guard = waitset.attach_notification(&listener).unwrap();
    let scenario = common::data("short.toml");
    let mut sim = Sim::spawn(
        prefix,
        &[
            "--scenario",
            scenario.to_str().unwrap(),
            "--max-steps",
            &STEPS.to_string(),
        ],
    );

    let (mut n, mut first_pub, mut last_pub) = (0u64, 0u64, 0u64);
    let (mut lateness, mut latency) = (Vec::new(), Vec::new());
    let mut truths = 0;
    while sim.exited().is_none() || n < STEPS {
        let mut on_event = |_: WaitSetAttachmentId<ipc::Service>| CallbackProgression::Continue;
        waitset
            .wait_and_process_once_with_timeout(&mut on_event, Duration::from_millis(100))
            .unwrap();
        listener.try_wait(|_| {}).unwrap(); // on every wake-up (see consume_in_lockstep)
        while truth.receive().unwrap().is_some() {
            truths += 1;
        }
        while let Some(s) = esg.receive().unwrap() {
            let now = monotonic_ns();
            assert_eq!(s.seq, n);
            if n == 0 {
                first_pub = s.publish_mono_ns;
            }
            let due = first_pub + n * PERIOD_NS;
            lateness.push(s.publish_mono_ns.saturating_sub(due));
            latency.push(now - s.publish_mono_ns);
            last_pub = s.publish_mono_ns;
            n += 1;
        }
        if sim.exited().is_some() && n < STEPS {
            break;
        }
    }
    let stderr = sim.stderr();
    assert_eq!(n, STEPS, "{stderr}");
    assert_eq!(truths, STEPS / STEPS_PER_MEASUREMENT);
    let span_s = (last_pub - first_pub) as f64 * 1e-9;
    println!(
        "real time: {n} samples, mean rate {:.4} Hz over {span_s:.3} s",
        (n - 1) as f64 / span_s
    );
    println!(
        "  lateness vs step 0 + k·10 ms: {}",
        percentiles(&mut lateness)
    );
    println!(
        "  delivery latency (WaitSet wake-up): {}",
        percentiles(&mut latency)
    );
    println!("ssgc-sim: {}", stderr.lines().last().unwrap_or(""));
}

/// "mean … p50 … p99 … max …" in µs.
fn percentiles(ns: &mut [u64]) -> String {
    ns.sort_unstable();
    let at = |q: f64| ns[((ns.len() - 1) as f64 * q).round() as usize] as f64 / 1e3;
    let mean = ns.iter().sum::<u64>() as f64 / ns.len() as f64 / 1e3;
    format!(
        "mean {mean:.1} µs, p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
        at(0.5),
        at(0.99),
        at(1.0)
    )
}
