//! The real pipeline: `target/release/ssgc-service` with a config choosing the wait strategy,
//! fed by the bench as `ssgc-sim` would feed it (lossless publish + event notification on
//! `ssgc/aiding` and `ssgc/esg`), its `ssgc/attitude` busy-polled by the bench and its
//! `ssgc/status` read for the service's own cycle-time counters.

use std::path::Path;
use std::time::Duration;

use bus_schema::lockstep::send_lossless;
use bus_schema::ports::{self, PubSubService};
use bus_schema::{
    monotonic_ns, qos, AidingSample, AttitudeSolution, EsgSample, StatusSample, Topic,
};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use sensors_sim::scenario::Scenario;
use ssgc_lab::service_inputs::write_service_inputs;

use crate::cli::{Pattern, Strategy};
use crate::error::BenchError;
use crate::peer::Peer;
use crate::samples::Step;
use crate::transport::{Reply, Transport};

/// How long the service may take to open its ports.
const START_TIMEOUT: Duration = Duration::from_secs(20);

/// A lossless input topic of the service, as the simulator opens it.
struct Input<T: Topic> {
    publisher: Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    service: PubSubService<ipc::Service, T>,
}

impl<T: Topic> Input<T> {
    fn open(node: &Node<ipc::Service>) -> Result<Self, BenchError> {
        let service = ports::open::<_, T>(node)?;
        Ok(Self {
            publisher: ports::publisher(&service)?,
            notifier: ports::notifier(&ports::open_topic_event::<_, T>(node)?)?,
            service,
        })
    }

    fn publish(&self, value: T) -> Result<(), BenchError> {
        send_lossless(
            &self.publisher,
            &self.service,
            value,
            qos::LOCKSTEP_STALL_TIMEOUT,
        )
        .map_err(|e| BenchError::Bus(e.to_string()))?;
        self.notifier
            .notify()
            .map_err(|e| BenchError::Bus(format!("notify {}: {e:?}", T::QOS.event)))?;
        Ok(())
    }
}

/// The bench's side of the real pipeline (ports drop before the node, the service last).
pub struct Ours {
    esg: Input<EsgSample>,
    aiding: Input<AidingSample>,
    attitude: Subscriber<ipc::Service, AttitudeSolution, ()>,
    status: Subscriber<ipc::Service, StatusSample, ()>,
    _attitude_service: PubSubService<ipc::Service, AttitudeSolution>,
    _status_service: PubSubService<ipc::Service, StatusSample>,
    _node: Node<ipc::Service>,
    service: Option<Peer>,
    last_status: Option<StatusSample>,
}

/// Writes the service's config (the scenario's, at the pattern's working rate, with the
/// strategy) and calibration into `dir`; returns `(config, calibration)`.
fn write_inputs(
    scenario: &Scenario,
    pattern: Pattern,
    strategy: Strategy,
    dir: &Path,
) -> Result<(String, String), BenchError> {
    let mut scenario = scenario.clone();
    scenario.time.working_rate_hz = pattern.working_rate_hz();
    scenario.service.wait_strategy = Some(strategy);
    let inputs = write_service_inputs(&scenario, "the bench's scenario", dir)?;
    let text = |p: &Path| p.display().to_string();
    Ok((text(&inputs.config), text(&inputs.calibration)))
}

impl Ours {
    /// Opens the bench's ports, starts `service_bin` and waits until it is connected.
    pub fn start(
        service_bin: &Path,
        scenario: &Scenario,
        pattern: Pattern,
        strategy: Strategy,
        dir: &Path,
    ) -> Result<Ours, BenchError> {
        let (config, calibration) = write_inputs(scenario, pattern, strategy, dir)?;
        let node = ports::node("ssgc-bench")?;
        let esg = Input::<EsgSample>::open(&node)?;
        let aiding = Input::<AidingSample>::open(&node)?;
        let attitude_service = ports::open::<_, AttitudeSolution>(&node)?;
        let attitude = ports::subscriber_with_buffer(
            &attitude_service,
            qos::ATTITUDE.subscriber_max_buffer_size,
        )?;
        let status_service = ports::open::<_, StatusSample>(&node)?;
        let status = ports::subscriber(&status_service)?;
        let mut service = Peer::spawn(
            &format!("ssgc-service ({})", strategy.name()),
            service_bin,
            &["--config", &config, "--calibration", &calibration],
            &dir.join("service.log"),
        )?;
        let connected = service.wait_until("open its ports", START_TIMEOUT, || {
            esg.service.dynamic_config().number_of_subscribers() >= 1
                && aiding.service.dynamic_config().number_of_subscribers() >= 1
                && attitude_service.dynamic_config().number_of_publishers() >= 1
        });
        let ours = Ours {
            esg,
            aiding,
            attitude,
            status,
            _attitude_service: attitude_service,
            _status_service: status_service,
            _node: node,
            service: Some(service),
            last_status: None,
        };
        match connected {
            Ok(()) => Ok(ours),
            Err(e) => Err(e), // dropping `ours` stops the service
        }
    }

    /// The latest status the service published (drains the subscriber).
    pub fn latest_status(&mut self) -> Option<StatusSample> {
        while let Ok(Some(sample)) = self.status.receive() {
            self.last_status = Some(*sample.payload());
        }
        self.last_status
    }

    /// Waits up to `timeout` for a status published after `after_mono_ns`.
    pub fn status_after(&mut self, after_mono_ns: u64, timeout: Duration) -> Option<StatusSample> {
        let start = std::time::Instant::now();
        loop {
            let latest = self.latest_status();
            if latest.is_some_and(|s| s.publish_mono_ns > after_mono_ns)
                || start.elapsed() > timeout
            {
                return latest;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Stops the service (SIGINT); true if it exited by itself.
    pub fn stop(&mut self) -> bool {
        self.service.take().is_some_and(Peer::stop)
    }
}

impl Drop for Ours {
    fn drop(&mut self) {
        self.stop();
    }
}

impl Transport for Ours {
    fn send(&mut self, step: &Step) -> Result<(), BenchError> {
        if let Some(mut aiding) = step.aiding {
            aiding.publish_mono_ns = monotonic_ns();
            self.aiding.publish(aiding)?;
        }
        let mut esg = step.esg;
        esg.publish_mono_ns = monotonic_ns();
        self.esg.publish(esg)
    }

    fn poll(&mut self) -> Result<Option<Reply>, BenchError> {
        let received = self
            .attitude
            .receive()
            .map_err(|e| BenchError::Bus(format!("receive ssgc/attitude: {e}")))?;
        Ok(received.map(|s| Reply {
            source_seq: s.source_seq,
            source_publish_mono_ns: s.source_publish_mono_ns,
        }))
    }

    fn peer_pid(&self) -> u32 {
        self.service.as_ref().map_or(0, Peer::pid)
    }
}
