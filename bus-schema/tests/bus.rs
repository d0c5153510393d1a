//! Round trips through `ipc::Service` within one process. Every test uses service names with
//! the pid and its own name, so parallel tests (and parallel `cargo test` runs) do not collide.

use std::time::{Duration, Instant};

use bus_schema::lockstep;
use bus_schema::ports::{self, OpenError};
use bus_schema::{
    monotonic_ns, AidingSample, AttitudeSolution, ControlCommand, ControlReason, ControlRequest,
    ControlResponse, EsgSample, Mode, SequenceTracker,
};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};

fn name(test: &str, topic: &str) -> String {
    format!("ssgc-test/{}/{test}/{topic}", std::process::id())
}

fn esg(seq: u64) -> EsgSample {
    EsgSample {
        seq,
        t_ns: 1_000 + seq * 10_000_000,
        publish_mono_ns: monotonic_ns(),
        h1_pickoff: [0.0, 0.6, 0.8],
        case_angle_rad: 0.1 * seq as f64 % 6.0,
        specific_force_mps2: [0.0, 0.0, -9.81],
        ..EsgSample::default()
    }
}

fn attitude(seq: u64) -> AttitudeSolution {
    AttitudeSolution {
        seq,
        t_ns: seq,
        publish_mono_ns: monotonic_ns(),
        heading_rad: 0.5,
        heading_sigma_rad: 1e-4,
        mode: Mode::Calibration as u32,
        flags: AttitudeSolution::VALID,
        source_seq: seq,
        ..AttitudeSolution::default()
    }
}

#[test]
fn esg_round_trip_is_valid_and_in_sequence() -> Result<(), Box<dyn std::error::Error>> {
    let node = ports::node("esg-round-trip")?;
    let service = ports::open_as::<_, EsgSample>(&node, &name("esg_round_trip", "esg"))?;
    let subscriber = ports::subscriber(&service)?;
    let publisher = ports::publisher(&service)?;

    for seq in 1..=3 {
        let sample = publisher.loan_uninit()?.write_payload(esg(seq));
        assert_eq!(sample.send()?, 1, "one subscriber reached");
    }
    let mut tracker = SequenceTracker::new();
    for seq in 1..=3 {
        let sample = subscriber.receive()?.expect("sample");
        sample.validate()?;
        assert_eq!(sample.h1_pickoff, esg(seq).h1_pickoff);
        assert_eq!(tracker.check(sample.seq, sample.t_ns)?, 0);
    }
    assert!(subscriber.receive()?.is_none());
    Ok(())
}

#[test]
fn a_subscriber_older_than_the_publisher_drops_beyond_its_buffer_until_it_connects(
) -> Result<(), Box<dyn std::error::Error>> {
    // Pins the iceoryx2 0.10 behaviour that `lockstep::send_lossless` works around.
    let node = ports::node("half-open")?;
    let service = ports::open_as::<_, EsgSample>(&node, &name("half_open", "esg"))?;
    let subscriber = ports::subscriber(&service)?;
    let publisher = ports::publisher(&service)?; // after the subscriber
    let buffer = bus_schema::qos::ESG.subscriber_buffer_size;
    let reached: Vec<usize> = (0..buffer as u64 + 36)
        .map(|seq| publisher.send_copy(esg(seq)))
        .collect::<Result<_, _>>()?;
    assert!(reached[..buffer].iter().all(|n| *n == 1));
    assert!(
        reached[buffer..].iter().all(|n| *n == 0),
        "dropped, not blocked"
    );
    let mut count = 0;
    while subscriber.receive()?.is_some() {
        count += 1;
    }
    assert_eq!(count, buffer);
    Ok(())
}

#[test]
fn send_lossless_waits_for_a_late_connecting_slow_subscriber(
) -> Result<(), Box<dyn std::error::Error>> {
    const N: u64 = 3 * bus_schema::qos::ESG.subscriber_buffer_size as u64; // well beyond the buffer
    let service_name = name("lossless", "esg");
    let node = ports::node("lossless-consumer")?;
    let service = ports::open_as::<_, EsgSample>(&node, &service_name)?;
    let subscriber = ports::subscriber(&service)?;
    let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();

    // The producer has its own node and ports on its own thread (ipc ports are not Send).
    let producer = std::thread::spawn(move || -> Result<Duration, String> {
        let run = || -> Result<Duration, Box<dyn std::error::Error>> {
            let node = ports::node("lossless-producer")?;
            let service = ports::open_as::<_, EsgSample>(&node, &service_name)?;
            let publisher = ports::publisher(&service)?;
            assert!(lockstep::wait_for_subscribers(
                &service,
                1,
                Duration::from_secs(5)
            ));
            let start = Instant::now();
            for seq in 0..N {
                lockstep::send_lossless(&publisher, &service, esg(seq), Duration::from_secs(5))?;
            }
            let elapsed = start.elapsed();
            done_rx.recv()?; // keep the publisher until everything is read
            Ok(elapsed)
        };
        run().map_err(|e| e.to_string())
    });

    // A consumer that connects late and reads slowly: the producer must wait, not drop.
    std::thread::sleep(Duration::from_millis(200));
    let mut tracker = SequenceTracker::new();
    let mut received = 0;
    let deadline = Instant::now() + Duration::from_secs(20);
    while received < N && Instant::now() < deadline {
        match subscriber.receive()? {
            Some(sample) => {
                assert_eq!(tracker.check(sample.seq, sample.t_ns)?, 0, "no gap");
                received += 1;
                if received % 50 == 0 {
                    std::thread::sleep(Duration::from_millis(20));
                }
            }
            None => std::thread::sleep(Duration::from_micros(100)),
        }
    }
    done_tx.send(())?;
    let producer_time = producer.join().expect("producer thread")?;
    assert_eq!(received, N);
    assert!(
        producer_time >= Duration::from_millis(200),
        "{producer_time:?}: it never waited"
    );
    Ok(())
}

#[test]
fn attitude_late_joiner_gets_the_latest_value() -> Result<(), Box<dyn std::error::Error>> {
    let node = ports::node("attitude-late-join")?;
    let service = ports::open_as::<_, AttitudeSolution>(&node, &name("late_join", "attitude"))?;
    let publisher = ports::publisher(&service)?;
    for seq in 1..=5 {
        publisher.send_copy(attitude(seq))?;
    }

    let late = ports::subscriber(&service)?;
    // History is handed over by the publisher when it updates its connections, which every
    // send does; a 1 Hz publisher can call update_connections() to serve late joiners sooner.
    assert!(
        late.receive()?.is_none(),
        "nothing before the publisher updates"
    );
    publisher.update_connections()?;
    let sample = late.receive()?.expect("history sample");
    assert_eq!(sample.seq, 5, "only the latest");
    sample.validate()?;
    drop(sample);
    assert!(late.receive()?.is_none());

    publisher.send_copy(attitude(6))?;
    assert_eq!(late.receive()?.expect("live sample").seq, 6);
    Ok(())
}

#[test]
fn attitude_overflow_keeps_the_newest_and_never_blocks() -> Result<(), Box<dyn std::error::Error>> {
    let node = ports::node("attitude-overflow")?;
    let service = ports::open_as::<_, AttitudeSolution>(&node, &name("overflow", "attitude"))?;
    let publisher = ports::publisher(&service)?;
    let slow = ports::subscriber(&service)?; // buffer 4, never read until the end
    for seq in 1..=100 {
        publisher.send_copy(attitude(seq))?;
    }
    let mut seqs = vec![];
    while let Some(s) = slow.receive()? {
        seqs.push(s.seq);
    }
    assert_eq!(seqs, vec![97, 98, 99, 100]);
    Ok(())
}

#[test]
fn another_schema_version_fails_at_open() -> Result<(), Box<dyn std::error::Error>> {
    let node = ports::node("schema-mismatch")?;
    let service_name = name("schema", "esg");
    let _esg = ports::open_as::<_, EsgSample>(&node, &service_name)?;
    match ports::open_as::<_, AidingSample>(&node, &service_name) {
        Err(OpenError::PubSub {
            service,
            source:
                PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                    PublishSubscribeOpenError::IncompatibleTypes,
                ),
        }) => assert_eq!(service, service_name),
        other => panic!("expected IncompatibleTypes, got {other:?}"),
    }
    Ok(())
}

#[test]
fn event_wakes_a_waitset_and_a_silent_input_hits_its_deadline(
) -> Result<(), Box<dyn std::error::Error>> {
    let node = ports::node("event-deadline")?;
    let events = ports::open_event(&node, &name("event", "esg/event"), None)?;
    let notifier = ports::notifier(&events)?;
    let listener = ports::listener(&events)?;
    let waitset = WaitSetBuilder::new().create::<ipc::Service>()?;
    let guard = waitset.attach_deadline(&listener, Duration::from_millis(30))?;

    notifier.notify()?;
    let (mut events_seen, mut missed) = (0, 0);
    let mut on_wake = |id: WaitSetAttachmentId<ipc::Service>| {
        if id.has_event_from(&guard) {
            listener
                .try_wait(|activation| events_seen += activation.count)
                .expect("drain listener");
        }
        if id.has_missed_deadline(&guard) {
            missed += 1;
        }
        CallbackProgression::Continue
    };
    waitset.wait_and_process_once_with_timeout(&mut on_wake, Duration::from_secs(1))?;
    waitset.wait_and_process_once_with_timeout(&mut on_wake, Duration::from_secs(1))?;
    assert_eq!(events_seen, 1);
    assert_eq!(missed, 1, "the second wake-up is the deadline");
    Ok(())
}

#[test]
fn control_request_response_round_trip() -> Result<(), Box<dyn std::error::Error>> {
    let node = ports::node("control-round-trip")?;
    let service = ports::open_control_as(&node, &name("control", "control"))?;
    let server = ports::control_server(&service)?;
    let client = ports::control_client(&service)?;

    let good = client.send_copy(ControlRequest::new(ControlCommand::SetMode(
        Mode::Correction,
    )))?;
    let bad = client.send_copy(ControlRequest {
        command: 42,
        ..ControlRequest::default()
    })?;

    while let Some(request) = server.receive()? {
        let response = match request.validate() {
            Ok(ControlCommand::SetMode(mode)) => {
                ControlResponse::accept(&format!("mode {}", mode.name()))
            }
            Ok(_) => ControlResponse::reject(ControlReason::NotAllowedInMode, "not now"),
            Err(e) => ControlResponse::reject(e.reason(), &e.to_string()),
        };
        request.send_copy(response)?;
    }

    let response = good.receive()?.expect("response to SetMode");
    assert!(response.is_accepted());
    assert_eq!(response.message(), "mode correction");
    let response = bad.receive()?.expect("response to the unknown command");
    assert_eq!(response.reason(), Some(ControlReason::UnknownCommand));
    assert_eq!(response.message(), "unknown command code 42");
    Ok(())
}

#[test]
fn open_existing_reports_a_missing_service() -> Result<(), Box<dyn std::error::Error>> {
    // The contract name on a bus prefix of this test's own: no running service can be there.
    let mut config = iceoryx2::config::Config::global_config().clone();
    let prefix = format!("t{}oe_", std::process::id());
    config.global.prefix = FileName::new(prefix.as_bytes())?;
    ports::init_logging();
    let node = NodeBuilder::new()
        .name(&NodeName::new("open-existing")?)
        .config(&config)
        .create::<ipc::Service>()?;
    match ports::open_existing::<_, AttitudeSolution>(&node) {
        Err(OpenError::NotFound { service }) => assert_eq!(service, "ssgc/attitude"),
        Ok(_) => panic!("ssgc/attitude exists on the fresh prefix {prefix}"),
        Err(e) => return Err(e.into()),
    }
    // Once created (as the service does), it is found.
    let created = ports::open::<_, AttitudeSolution>(&node)?;
    let opened = ports::open_existing::<_, AttitudeSolution>(&node)?;
    assert_eq!(opened.name().as_str(), "ssgc/attitude");
    drop((opened, created, node));
    // The prefix's management segment outlives the node; nobody else uses it.
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.starts_with(&prefix) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
    Ok(())
}

#[test]
fn a_connected_lossless_publisher_blocks_until_the_subscriber_reads(
) -> Result<(), Box<dyn std::error::Error>> {
    const N: u64 = 3 * bus_schema::qos::ESG.subscriber_buffer_size as u64; // beyond the buffer
    let service_name = name("blocking", "esg");
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<()>();
    let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
    let producer = std::thread::spawn(move || -> Result<(Duration, Vec<usize>), String> {
        let run = || -> Result<(Duration, Vec<usize>), Box<dyn std::error::Error>> {
            let node = ports::node("blocking-producer")?;
            let service = ports::open_as::<_, EsgSample>(&node, &service_name)?;
            let publisher = ports::publisher(&service)?; // before the subscriber
            ready_tx.send(())?;
            assert!(lockstep::wait_for_subscribers(
                &service,
                1,
                Duration::from_secs(5)
            ));
            let start = Instant::now();
            let reached = (0..N)
                .map(|seq| publisher.send_copy(esg(seq)))
                .collect::<Result<Vec<_>, _>>()?;
            let elapsed = start.elapsed();
            done_rx.recv()?;
            Ok((elapsed, reached))
        };
        run().map_err(|e| e.to_string())
    });
    ready_rx.recv()?;
    let node = ports::node("blocking-consumer")?;
    let service = ports::open_as::<_, EsgSample>(&node, &name("blocking", "esg"))?;
    let subscriber = ports::subscriber(&service)?; // connects to the existing publisher
    std::thread::sleep(Duration::from_millis(200));
    let mut tracker = SequenceTracker::new();
    let mut received = 0;
    let deadline = Instant::now() + Duration::from_secs(20);
    while received < N && Instant::now() < deadline {
        match subscriber.receive()? {
            Some(sample) => {
                assert_eq!(tracker.check(sample.seq, sample.t_ns)?, 0, "no gap");
                received += 1;
            }
            None => std::thread::sleep(Duration::from_micros(100)),
        }
    }
    done_tx.send(())?;
    let (elapsed, reached) = producer.join().expect("producer thread")?;
    assert_eq!(received, N);
    assert!(
        reached.iter().all(|n| *n == 1),
        "every send reached the subscriber"
    );
    assert!(
        elapsed >= Duration::from_millis(150),
        "{elapsed:?}: send() never blocked"
    );
    Ok(())
}
