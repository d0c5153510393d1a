//! The service's node and ports, opened with the QoS of `bus_schema`: it subscribes `ssgc/esg`,
//! `ssgc/aiding` and `ssgc/imu` (never `ssgc/truth`), publishes `ssgc/attitude` and `ssgc/status` with a
//! notification on their event services, and serves `ssgc/control`. The listeners that wake a
//! WaitSet are opened only by the strategies that wait on one ([`Listeners`]).
//!
//! Fields drop in declaration order: every port before the node, so a clean exit leaves no
//! resource behind.
//!
//! ```no_run
//! use ssgc_service::shell::bus::{Bus, Listeners};
//!
//! # fn main() -> Result<(), bus_schema::OpenError> {
//! let bus = Bus::open("ssgc-service")?;
//! let listeners = Listeners::open(&bus)?;
//! # Ok(())
//! # }
//! ```

use bus_schema::ports::{self, ControlServer, OpenError, PubSubService};
use bus_schema::{qos, AidingSample, AttitudeSolution, EsgSample, ImuSample, StatusSample};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::{ReceiveError, SendError};
use iceoryx2::prelude::*;

/// Why a port failed while the service runs (after a successful start).
#[derive(Debug, Clone, thiserror::Error)]
pub enum BusError {
    /// A subscriber or the control server could not receive.
    #[error("cannot receive from {service}: {source}")]
    Receive {
        /// The service name.
        service: &'static str,
        /// The cause.
        source: ReceiveError,
    },
    /// A publisher could not send.
    #[error("cannot send on {service}: {source}")]
    Send {
        /// The service name.
        service: &'static str,
        /// The cause.
        source: SendError,
    },
    /// A publisher could not update its connections (late joiners).
    #[error("cannot update the connections of {service}: {source}")]
    Connections {
        /// The service name.
        service: &'static str,
        /// The cause.
        source: ConnectionFailure,
    },
}

/// The service's ports.
pub struct Bus {
    /// `ssgc/esg` (lossless: drained every cycle, or the simulator waits).
    pub esg: Subscriber<ipc::Service, EsgSample, ()>,
    /// `ssgc/aiding` (lossless).
    pub aiding: Subscriber<ipc::Service, AidingSample, ()>,
    /// `ssgc/imu` (lossless; published only by an IMU grade, read before each ESG step).
    pub imu: Subscriber<ipc::Service, ImuSample, ()>,
    /// `ssgc/attitude` (history 1).
    pub attitude: Publisher<ipc::Service, AttitudeSolution, ()>,
    /// `ssgc/attitude/event`.
    pub attitude_event: Notifier<ipc::Service>,
    /// `ssgc/status` (history 1).
    pub status: Publisher<ipc::Service, StatusSample, ()>,
    /// `ssgc/status/event`.
    pub status_event: Notifier<ipc::Service>,
    /// `ssgc/control`.
    pub control: ControlServer<ipc::Service>,
    /// The `ssgc/esg` service (its publishers: who the samples come from).
    pub esg_service: PubSubService<ipc::Service, EsgSample>,
    /// The `ssgc/aiding` service.
    pub aiding_service: PubSubService<ipc::Service, AidingSample>,
    /// The `ssgc/imu` service.
    pub imu_service: PubSubService<ipc::Service, ImuSample>,
    /// The `ssgc/attitude` service (whether anybody subscribes).
    pub attitude_service: PubSubService<ipc::Service, AttitudeSolution>,
    node: Node<ipc::Service>,
}

impl Bus {
    /// Creates the node `name` (on the bus of `SSGC_IOX2_PREFIX`) and opens every port,
    /// creating the services that do not exist yet, so the service may start before or after
    /// the simulator.
    pub fn open(name: &str) -> Result<Bus, OpenError> {
        Self::on_node(ports::node(name)?)
    }

    /// Opens every port on `node` (e.g. a node with its own resource prefix, in tests).
    ///
    /// The produced streams come first: a second service is refused ([`OpenError::Taken`])
    /// before it subscribes to anything, so the running pipeline never waits for it.
    pub fn on_node(node: Node<ipc::Service>) -> Result<Bus, OpenError> {
        let attitude_service = ports::open::<_, AttitudeSolution>(&node)?;
        let attitude = ports::publisher(&attitude_service)?;
        let status = ports::publisher(&ports::open::<_, StatusSample>(&node)?)?;
        let control = ports::control_server(&ports::open_control(&node)?)?;
        let attitude_event =
            ports::notifier(&ports::open_topic_event::<_, AttitudeSolution>(&node)?)?;
        let status_event = ports::notifier(&ports::open_topic_event::<_, StatusSample>(&node)?)?;
        let esg_service = ports::open::<_, EsgSample>(&node)?;
        let esg = ports::subscriber(&esg_service)?;
        let aiding_service = ports::open::<_, AidingSample>(&node)?;
        let aiding = ports::subscriber(&aiding_service)?;
        let imu_service = ports::open::<_, ImuSample>(&node)?;
        let imu = ports::subscriber(&imu_service)?;
        Ok(Bus {
            esg,
            aiding,
            imu,
            attitude,
            attitude_event,
            status,
            status_event,
            control,
            esg_service,
            aiding_service,
            imu_service,
            attitude_service,
            node,
        })
    }

    /// The node (iceoryx2's signal-aware `wait`).
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }
}

/// The listeners of the input and control event services, for a WaitSet.
pub struct Listeners {
    /// `ssgc/esg/event`: the simulator notifies after each ESG sample.
    pub esg: Listener<ipc::Service>,
    /// `ssgc/aiding/event`.
    pub aiding: Listener<ipc::Service>,
    /// `ssgc/control/event`: a client notifies after sending a request.
    pub control: Listener<ipc::Service>,
}

impl Listeners {
    /// Opens the three listeners on the bus's node.
    pub fn open(bus: &Bus) -> Result<Listeners, OpenError> {
        let node = bus.node();
        Ok(Listeners {
            esg: ports::listener(&ports::open_topic_event::<_, EsgSample>(node)?)?,
            aiding: ports::listener(&ports::open_topic_event::<_, AidingSample>(node)?)?,
            control: ports::listener(&ports::open_event(node, qos::CONTROL_EVENT, None)?)?,
        })
    }

    /// Takes every pending notification of `listener` (otherwise the WaitSet wakes at once
    /// again). A failure only means a spurious next wake-up, so it is ignored.
    pub fn drain(listener: &Listener<ipc::Service>) {
        let _ = listener.try_wait(|_| {});
    }
}
