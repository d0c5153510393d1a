//! Baselines (a) and (b): the same payloads (`EsgSample` out, `AttitudeSolution` back) over
//! bare iceoryx2 between the bench and a relay process (`ssgc-bench relay-iox2`), on the
//! services `bench/request` and `bench/reply` with the QoS of `ssgc/esg` and `ssgc/attitude`.
//!
//! - (a) floor: the relay busy-polls its subscriber; no events.
//! - (b) event: the bench notifies `bench/request/event` after each send; the relay sleeps in
//!   a WaitSet, wakes, drains the listener, receives, replies and notifies `bench/reply/event`.
//!
//! The bench busy-polls the reply in both, as in every pipeline. A request with
//! `seq == u64::MAX` stops the relay; so does the death of the bench (parent check).

use std::path::Path;
use std::time::Duration;

use bus_schema::ports::{self, PubSubService};
use bus_schema::{monotonic_ns, AttitudeSolution, EsgSample};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::error::BenchError;
use crate::peer::Peer;
use crate::samples::Step;
use crate::transport::{Reply, Transport};

const REQUEST: &str = "bench/request";
const REQUEST_EVENT: &str = "bench/request/event";
const REPLY: &str = "bench/reply";
const REPLY_EVENT: &str = "bench/reply/event";
/// The request that stops the relay.
const STOP_SEQ: u64 = u64::MAX;

fn bus<E: std::fmt::Display>(what: &'static str) -> impl Fn(E) -> BenchError {
    move |e| BenchError::Bus(format!("{what}: {e}"))
}

/// The bench's side of a bare-iceoryx2 pipeline.
pub struct Iox2Pair {
    request: Publisher<ipc::Service, EsgSample, ()>,
    request_event: Option<Notifier<ipc::Service>>,
    reply: Subscriber<ipc::Service, AttitudeSolution, ()>,
    _request_service: PubSubService<ipc::Service, EsgSample>,
    _reply_service: PubSubService<ipc::Service, AttitudeSolution>,
    _node: Node<ipc::Service>,
    relay: Option<Peer>,
}

impl Iox2Pair {
    /// Opens the ports, starts the relay (`busy`: the floor) and waits until it is connected.
    pub fn start(bench_bin: &Path, busy: bool, dir: &Path) -> Result<Iox2Pair, BenchError> {
        let node = ports::node("ssgc-bench")?;
        let request_service = ports::open_as::<_, EsgSample>(&node, REQUEST)?;
        let request = ports::publisher(&request_service)?;
        let request_event = match busy {
            true => None,
            false => Some(ports::notifier(&ports::open_event(
                &node,
                REQUEST_EVENT,
                None,
            )?)?),
        };
        let reply_service = ports::open_as::<_, AttitudeSolution>(&node, REPLY)?;
        let reply = ports::subscriber_with_buffer(&reply_service, 16)?;
        let args: &[&str] = if busy {
            &["relay-iox2", "--busy"]
        } else {
            &["relay-iox2"]
        };
        let label = if busy {
            "relay (busy)"
        } else {
            "relay (event)"
        };
        let mut relay = Peer::spawn(label, bench_bin, args, &dir.join("relay-iox2.log"))?;
        relay.wait_until("connect", Duration::from_secs(10), || {
            request_service.dynamic_config().number_of_subscribers() >= 1
                && reply_service.dynamic_config().number_of_publishers() >= 1
        })?;
        Ok(Iox2Pair {
            request,
            request_event,
            reply,
            _request_service: request_service,
            _reply_service: reply_service,
            _node: node,
            relay: Some(relay),
        })
    }

    /// Asks the relay to stop and waits for it.
    pub fn stop(&mut self) {
        let stop = EsgSample {
            seq: STOP_SEQ,
            ..EsgSample::default()
        };
        let _ = self.request.send_copy(stop);
        if let Some(n) = &self.request_event {
            let _ = n.notify();
        }
        if let Some(relay) = self.relay.take() {
            relay.stop();
        }
    }
}

impl Drop for Iox2Pair {
    fn drop(&mut self) {
        self.stop();
    }
}

impl Transport for Iox2Pair {
    fn send(&mut self, step: &Step) -> Result<(), BenchError> {
        let mut esg = step.esg;
        esg.publish_mono_ns = monotonic_ns();
        self.request
            .send_copy(esg)
            .map_err(bus("send bench/request"))?;
        if let Some(n) = &self.request_event {
            n.notify()
                .map_err(|e| BenchError::Bus(format!("notify: {e:?}")))?;
        }
        Ok(())
    }

    fn poll(&mut self) -> Result<Option<Reply>, BenchError> {
        let received = self.reply.receive().map_err(bus("receive bench/reply"))?;
        Ok(received.map(|s| Reply {
            source_seq: s.source_seq,
            source_publish_mono_ns: s.source_publish_mono_ns,
        }))
    }

    fn peer_pid(&self) -> u32 {
        self.relay.as_ref().map_or(0, Peer::pid)
    }
}

/// The relay process: answers every request with an `AttitudeSolution` carrying its `seq`
/// and `publish_mono_ns`, until the stop request or the bench's death.
pub fn relay(busy: bool) -> Result<(), BenchError> {
    // SAFETY: getppid has no preconditions.
    let parent = unsafe { libc::getppid() };
    let orphaned = || unsafe { libc::getppid() } != parent;
    let node = ports::node("ssgc-bench-relay")?;
    let request_service = ports::open_as::<_, EsgSample>(&node, REQUEST)?;
    let request = ports::subscriber(&request_service)?;
    let reply_service = ports::open_as::<_, AttitudeSolution>(&node, REPLY)?;
    let reply = ports::publisher(&reply_service)?;
    let mut answered = 0u64;
    if busy {
        let mut spins = 0u32;
        loop {
            if answer_all(&request, &reply, None, &mut answered)? {
                return Ok(());
            }
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(1 << 20) && orphaned() {
                return Ok(());
            }
            core::hint::spin_loop();
        }
    }
    let listener = ports::listener(&ports::open_event(&node, REQUEST_EVENT, None)?)?;
    let notifier = ports::notifier(&ports::open_event(&node, REPLY_EVENT, None)?)?;
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(bus("create WaitSet"))?;
    let guard = waitset
        .attach_notification(&listener)
        .map_err(bus("attach"))?;
    loop {
        let mut woke = false;
        waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    if id.has_event_from(&guard) {
                        let _ = listener.try_wait(|_| {});
                        woke = true;
                    }
                    CallbackProgression::Continue
                },
                Duration::from_secs(1),
            )
            .map_err(bus("WaitSet"))?;
        if answer_all(&request, &reply, Some(&notifier), &mut answered)? || (!woke && orphaned()) {
            return Ok(());
        }
    }
}

/// Answers every pending request; true on the stop request.
fn answer_all(
    request: &Subscriber<ipc::Service, EsgSample, ()>,
    reply: &Publisher<ipc::Service, AttitudeSolution, ()>,
    notifier: Option<&Notifier<ipc::Service>>,
    answered: &mut u64,
) -> Result<bool, BenchError> {
    while let Some(sample) = request.receive().map_err(bus("receive bench/request"))? {
        let s = *sample.payload();
        drop(sample);
        if s.seq == STOP_SEQ {
            return Ok(true);
        }
        let answer = AttitudeSolution {
            seq: *answered,
            t_ns: s.t_ns,
            publish_mono_ns: monotonic_ns(),
            pitch_rad: s.pitch_rad,
            roll_rad: s.roll_rad,
            flags: AttitudeSolution::VALID,
            source_seq: s.seq,
            source_publish_mono_ns: s.publish_mono_ns,
            ..AttitudeSolution::default()
        };
        reply.send_copy(answer).map_err(bus("send bench/reply"))?;
        *answered += 1;
        if let Some(n) = notifier {
            let _ = n.notify();
        }
    }
    Ok(false)
}
