//! Opening nodes, services and ports with the QoS of [`crate::qos`].
//!
//! Every function is generic over the iceoryx2 service type `S` (`ipc::Service` between
//! processes; `ipc_threadsafe::Service` for ports that must cross threads, `local::Service` for
//! tests within a process). Errors name the service and keep the iceoryx2 cause, so that a
//! process can print one clear line and callers can match on the cause.
//!
//! ```no_run
//! use bus_schema::{ports, AttitudeSolution, EsgSample};
//!
//! # fn main() -> Result<(), ports::OpenError> {
//! let node = ports::node("ssgc-service")?;
//! let esg = ports::open::<_, EsgSample>(&node)?;
//! let esg_subscriber = ports::subscriber(&esg)?;
//! let esg_listener = ports::listener(&ports::open_topic_event::<_, EsgSample>(&node)?)?;
//! let attitude = ports::open::<_, AttitudeSolution>(&node)?;
//! let attitude_publisher = ports::publisher(&attitude)?;
//! # Ok(())
//! # }
//! ```

use core::time::Duration;
use std::sync::Once;

use iceoryx2::config::Config;
use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::node::{NodeCreationFailure, NodeState, NodeView};
use iceoryx2::port::client::Client;
use iceoryx2::port::listener::{Listener, ListenerCreateError};
use iceoryx2::port::notifier::{Notifier, NotifierCreateError};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::port::BackpressureInfo;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::builder::request_response::RequestResponseOpenOrCreateError;
use iceoryx2::service::port_factory::client::ClientCreateError;
use iceoryx2::service::port_factory::server::ServerCreateError;
use iceoryx2::service::port_factory::{event, publish_subscribe, request_response};
use iceoryx2::service::service_name::ServiceNameError;

use crate::control::{ControlRequest, ControlResponse};
use crate::qos::{self, Topic};

/// A publish-subscribe service of payload `T`.
pub type PubSubService<S, T> = publish_subscribe::PortFactory<S, T, ()>;
/// An event service.
pub type EventService<S> = event::PortFactory<S>;
/// The `ssgc/control` request-response service.
pub type ControlService<S> =
    request_response::PortFactory<S, ControlRequest, (), ControlResponse, ()>;
/// The service's end of `ssgc/control`.
pub type ControlServer<S> = Server<S, ControlRequest, (), ControlResponse, ()>;
/// A client's end of `ssgc/control`.
pub type ControlClient<S> = Client<S, ControlRequest, (), ControlResponse, ()>;

/// Environment variable that, when set, gives the iceoryx2 resource prefix (default `iox2_`):
/// processes with the same prefix share a bus, others do not (parallel test runs).
pub const PREFIX_ENV: &str = "SSGC_IOX2_PREFIX";

/// Why a node, service or port could not be opened.
#[derive(Debug, Clone, thiserror::Error)]
pub enum OpenError {
    /// The node name is not a valid iceoryx2 node name (too long).
    #[error("invalid node name {name:?}: {source}")]
    NodeName {
        /// The name.
        name: String,
        /// The cause.
        source: SemanticStringError,
    },
    /// The prefix from [`PREFIX_ENV`] is not a valid file name.
    #[error("invalid {PREFIX_ENV} {prefix:?}: {source}")]
    Prefix {
        /// The prefix.
        prefix: String,
        /// The cause.
        source: SemanticStringError,
    },
    /// iceoryx2 could not create the node.
    #[error("cannot create node {name:?}: {source}")]
    Node {
        /// The node name.
        name: String,
        /// The cause.
        source: NodeCreationFailure,
    },
    /// The service name is not a valid iceoryx2 service name.
    #[error("invalid service name {service:?}: {source}")]
    ServiceName {
        /// The service name.
        service: String,
        /// The cause.
        source: ServiceNameError,
    },
    /// [`open_existing`] found no such service: its producer is not running.
    #[error("service {service} does not exist (is its producer running?)")]
    NotFound {
        /// The service name.
        service: String,
    },
    /// A publish-subscribe service could not be opened or created; `IncompatibleTypes` means
    /// the peer uses another schema version.
    #[error("cannot open {service}: {source}")]
    PubSub {
        /// The service name.
        service: String,
        /// The cause.
        source: PublishSubscribeOpenOrCreateError,
    },
    /// An existing publish-subscribe service could not be opened.
    #[error("cannot open {service}: {source}")]
    PubSubOpen {
        /// The service name.
        service: String,
        /// The cause.
        source: PublishSubscribeOpenError,
    },
    /// An event service could not be opened or created (`IncompatibleDeadline`: the creator
    /// gave another deadline).
    #[error("cannot open {service}: {source}")]
    Event {
        /// The service name.
        service: String,
        /// The cause.
        source: EventOpenOrCreateError,
    },
    /// The control service could not be opened or created.
    #[error("cannot open {service}: {source}")]
    Control {
        /// The service name.
        service: String,
        /// The cause.
        source: RequestResponseOpenOrCreateError,
    },
    /// The stream already has its producer (a live publisher or control server): one producer
    /// per stream, so a second one is refused at start.
    #[error(
        "{service} already has its producer: {holder}; stop it first (one producer per stream)"
    )]
    Taken {
        /// The service name.
        service: String,
        /// Who holds it: node name and pid.
        holder: String,
    },
    /// A publisher could not be created.
    #[error("cannot create a publisher on {service}: {source}")]
    Publisher {
        /// The service name.
        service: String,
        /// The cause.
        source: PublisherCreateError,
    },
    /// A subscriber could not be created.
    #[error("cannot create a subscriber on {service}: {source}")]
    Subscriber {
        /// The service name.
        service: String,
        /// The cause.
        source: SubscriberCreateError,
    },
    /// A notifier could not be created.
    #[error("cannot create a notifier on {service}: {source}")]
    Notifier {
        /// The service name.
        service: String,
        /// The cause.
        source: NotifierCreateError,
    },
    /// A listener could not be created.
    #[error("cannot create a listener on {service}: {source}")]
    Listener {
        /// The service name.
        service: String,
        /// The cause.
        source: ListenerCreateError,
    },
    /// A control server could not be created (`ExceedsMaxSupportedServers`: another service
    /// is running).
    #[error("cannot create a server on {service}: {source}")]
    Server {
        /// The service name.
        service: String,
        /// The cause.
        source: ServerCreateError,
    },
    /// A control client could not be created.
    #[error("cannot create a client on {service}: {source}")]
    Client {
        /// The service name.
        service: String,
        /// The cause.
        source: ClientCreateError,
    },
}

impl OpenError {
    /// True if the stream already has its producer ([`OpenError::Taken`]).
    pub fn is_taken(&self) -> bool {
        matches!(self, OpenError::Taken { .. })
    }
}

/// Installs iceoryx2's signal capture now (SIGINT, SIGTERM and the other non-fatal signals
/// are recorded instead of killing the process); true if SIGINT or SIGTERM is already pending.
///
/// iceoryx2 installs it lazily, at the first shared-memory creation or wait: a SIGTERM before
/// that takes the default action (killed, no shutdown work). A process calls this first thing
/// in `main`; the later `Node::wait` / WaitSet report the signal as `TerminationRequest`.
/// Reading the pending state clears it, hence the return value.
pub fn capture_termination_signals() -> bool {
    iceoryx2_bb_posix::signal::SignalHandler::termination_requested()
}

/// Sets the iceoryx2 log level from `IOX2_LOG_LEVEL`, else to `Error`, so that warnings such as
/// "No config file was loaded" stay quiet by default, and, when stderr is not a terminal (a log
/// file), replaces iceoryx2's console logger (ANSI colours always) by a plain one. Runs once
/// per process; [`node`] calls it.
pub fn init_logging() {
    static INIT: Once = Once::new();
    INIT.call_once(|| {
        use std::io::IsTerminal;
        set_log_level_from_env_or(LogLevel::Error);
        if !std::io::stderr().is_terminal() {
            static PLAIN: PlainLogger = PlainLogger;
            set_logger(&PLAIN);
        }
    });
}

/// iceoryx2's log lines without colour codes: `iceoryx2 <level>: <origin>: <message>`.
struct PlainLogger;

impl iceoryx2_log::Log for PlainLogger {
    fn log(
        &self,
        log_level: LogLevel,
        origin: core::fmt::Arguments,
        formatted_message: core::fmt::Arguments,
    ) {
        eprintln!("iceoryx2 {log_level:?}: {origin}: {formatted_message}");
    }
}

/// An `ipc::Service` node named `name` (see [`node_for`]).
pub fn node(name: &str) -> Result<Node<ipc::Service>, OpenError> {
    node_for::<ipc::Service>(name)
}

/// Expired connections a subscriber keeps (a publisher gone with samples still queued):
/// one publisher per topic, so a restart leaves one at a time. Every `receive()` walks these
/// slots (iceoryx2's default of 128 cost ≈ 500 instructions per receive).
pub const SUBSCRIBER_EXPIRED_CONNECTIONS: usize = 4;

/// The iceoryx2 config of this process's bus: the global one with
/// [`SUBSCRIBER_EXPIRED_CONNECTIONS`], and the resource prefix of [`PREFIX_ENV`] when set.
pub fn bus_config() -> Result<Config, OpenError> {
    let mut config = Config::global_config().clone();
    let pub_sub = &mut config.defaults.publish_subscribe;
    pub_sub.subscriber_expired_connection_buffer =
        SUBSCRIBER_EXPIRED_CONNECTIONS.max(pub_sub.subscriber_max_borrowed_samples);
    if let Ok(prefix) = std::env::var(PREFIX_ENV) {
        config.global.prefix =
            FileName::new(prefix.as_bytes()).map_err(|source| OpenError::Prefix {
                prefix: prefix.clone(),
                source,
            })?;
    }
    Ok(config)
}

/// A node named `name` for service type `S`, after [`init_logging`]. With [`PREFIX_ENV`] set it
/// uses that resource prefix. Creating a node also removes the resources of dead nodes.
pub fn node_for<S: Service>(name: &str) -> Result<Node<S>, OpenError> {
    init_logging();
    let node_name = NodeName::new(name).map_err(|source| OpenError::NodeName {
        name: name.to_owned(),
        source,
    })?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&bus_config()?)
        .create::<S>()
        .map_err(|source| OpenError::Node {
            name: name.to_owned(),
            source,
        })
}

/// A process on the bus, as far as iceoryx2's node registry tells.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeIdentity {
    /// The node name ("?" when its details cannot be read).
    pub name: String,
    /// The pid of its process, if known.
    pub pid: Option<u32>,
}

impl core::fmt::Display for NodeIdentity {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.pid {
            Some(pid) => write!(f, "node {:?} (pid {pid})", self.name),
            None => write!(f, "node {:?} (pid unknown)", self.name),
        }
    }
}

/// The name and pid of node `id`, looked up in the node registry of [`bus_config`]; the pid
/// also comes from the id itself. Allocates: for start-up and rare events only.
pub fn identify_node<S: Service>(id: &UniqueNodeId) -> NodeIdentity {
    let mut found = NodeIdentity {
        name: "?".to_owned(),
        pid: id
            .pid::<S>()
            .ok()
            .and_then(|p| u32::try_from(p.value()).ok()),
    };
    let Ok(config) = bus_config() else {
        return found;
    };
    let _ = Node::<S>::list(&config, |state| {
        let details = match &state {
            NodeState::Alive(v) if v.id() == id => v.details(),
            NodeState::Dead(v) if v.id() == id => v.details(),
            _ => return CallbackProgression::Continue,
        };
        if let Some(d) = details {
            found.name = d.name().to_string();
            found.pid = u32::try_from(d.process_id().value()).ok().or(found.pid);
        }
        CallbackProgression::Stop
    });
    found
}

/// The node of publisher `publisher` on `service`, if it is registered there.
pub fn publisher_node<S: Service, T: Topic>(
    service: &PubSubService<S, T>,
    publisher: &iceoryx2::identifiers::UniquePublisherId,
) -> Option<UniqueNodeId> {
    let mut node = None;
    service.dynamic_config().list_publishers(|d| {
        if d.publisher_id == *publisher {
            node = Some(d.node_id);
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    });
    node
}

/// The nodes holding the publishers of `service`, for the refusal line.
fn publisher_holders<S: Service, T: Topic>(service: &PubSubService<S, T>) -> String {
    let mut nodes = Vec::new();
    service.dynamic_config().list_publishers(|d| {
        nodes.push(d.node_id);
        CallbackProgression::Continue
    });
    describe_holders::<S>(&nodes)
}

fn describe_holders<S: Service>(nodes: &[UniqueNodeId]) -> String {
    if nodes.is_empty() {
        return "a process that left meanwhile".to_owned();
    }
    nodes
        .iter()
        .map(|id| identify_node::<S>(id).to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The error of a failed publisher creation on `service`: [`OpenError::Taken`], naming the
/// holder, when the service already has its producer.
pub fn publisher_error<S: Service, T: Topic>(
    service: &PubSubService<S, T>,
    source: PublisherCreateError,
) -> OpenError {
    match source {
        PublisherCreateError::ExceedsMaxSupportedPublishers => OpenError::Taken {
            service: service.name().to_string(),
            holder: publisher_holders(service),
        },
        source => OpenError::Publisher {
            service: service.name().to_string(),
            source,
        },
    }
}

fn service_name(name: &str) -> Result<ServiceName, OpenError> {
    ServiceName::new(name).map_err(|source| OpenError::ServiceName {
        service: name.to_owned(),
        source,
    })
}

/// Opens or creates the topic of `T` (`T::QOS.service`) with its QoS.
pub fn open<S: Service, T: Topic>(node: &Node<S>) -> Result<PubSubService<S, T>, OpenError> {
    open_as::<S, T>(node, T::QOS.service)
}

/// Opens or creates a topic of `T` with its QoS under another name (tests, benchmarks).
pub fn open_as<S: Service, T: Topic>(
    node: &Node<S>,
    name: &str,
) -> Result<PubSubService<S, T>, OpenError> {
    let q = T::QOS;
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .history_size(q.history_size)
        .subscriber_max_buffer_size(q.subscriber_max_buffer_size)
        .max_publishers(q.max_publishers)
        .max_subscribers(q.max_subscribers)
        .max_nodes(q.max_nodes)
        .enable_safe_overflow(q.safe_overflow)
        .open_or_create()
        .map_err(|source| OpenError::PubSub {
            service: name.to_owned(),
            source,
        })
}

/// Opens the topic of `T` only if it exists (a client that must not create the service);
/// `DoesNotExist` becomes [`OpenError::NotFound`].
pub fn open_existing<S: Service, T: Topic>(
    node: &Node<S>,
) -> Result<PubSubService<S, T>, OpenError> {
    let q = T::QOS;
    node.service_builder(&service_name(q.service)?)
        .publish_subscribe::<T>()
        .history_size(q.history_size)
        .subscriber_max_buffer_size(q.subscriber_max_buffer_size)
        .enable_safe_overflow(q.safe_overflow)
        .open()
        .map_err(|source| match source {
            PublishSubscribeOpenError::DoesNotExist => OpenError::NotFound {
                service: q.service.to_owned(),
            },
            source => OpenError::PubSubOpen {
                service: q.service.to_owned(),
                source,
            },
        })
}

/// A publisher with the topic's backpressure: on lossless topics `RetryUntilDelivered` (set
/// explicitly, a config file cannot change it) that fails after
/// [`qos::LOCKSTEP_STALL_TIMEOUT`] with `SendError::UnableToDeliver`.
pub fn publisher<S: Service, T: Topic>(
    service: &PubSubService<S, T>,
) -> Result<Publisher<S, T, ()>, OpenError> {
    let mut builder = service
        .publisher_builder()
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered);
    if !T::QOS.safe_overflow {
        builder = builder.set_backpressure_handler(|info: &BackpressureInfo| {
            crate::lockstep::on_full_buffer(info, false)
        });
    }
    builder
        .create()
        .map_err(|source| publisher_error(service, source))
}

/// A subscriber with the topic's buffer that asks for the whole history (the latest sample
/// on attitude and status).
pub fn subscriber<S: Service, T: Topic>(
    service: &PubSubService<S, T>,
) -> Result<Subscriber<S, T, ()>, OpenError> {
    subscriber_with_buffer(service, T::QOS.subscriber_buffer_size)
}

/// A subscriber with `buffer_size` (at most `subscriber_max_buffer_size`) that asks for the
/// whole history.
pub fn subscriber_with_buffer<S: Service, T: Topic>(
    service: &PubSubService<S, T>,
    buffer_size: usize,
) -> Result<Subscriber<S, T, ()>, OpenError> {
    service
        .subscriber_builder()
        .buffer_size(buffer_size)
        .history_request(T::QOS.history_size.min(buffer_size))
        .create()
        .map_err(|source| OpenError::Subscriber {
            service: service.name().to_string(),
            source,
        })
}

/// Opens or creates the event service `name`. `deadline` is a property of the service and
/// must be the same for every opener (or `None` for all): prefer `None` and give the deadline
/// to the consumer's `WaitSet::attach_deadline` instead.
pub fn open_event<S: Service>(
    node: &Node<S>,
    name: &str,
    deadline: Option<Duration>,
) -> Result<EventService<S>, OpenError> {
    let mut builder = node
        .service_builder(&service_name(name)?)
        .event()
        .max_notifiers(qos::EVENT_MAX_NOTIFIERS)
        .max_listeners(qos::EVENT_MAX_LISTENERS)
        .max_nodes(qos::MAX_NODES);
    if let Some(d) = deadline {
        builder = builder.deadline(d);
    }
    builder.open_or_create().map_err(|source| OpenError::Event {
        service: name.to_owned(),
        source,
    })
}

/// Opens or creates the event service next to the topic of `T`, without a deadline.
pub fn open_topic_event<S: Service, T: Topic>(
    node: &Node<S>,
) -> Result<EventService<S>, OpenError> {
    open_event(node, T::QOS.event, None)
}

/// A notifier on an event service.
pub fn notifier<S: Service>(service: &EventService<S>) -> Result<Notifier<S>, OpenError> {
    service
        .notifier_builder()
        .create()
        .map_err(|source| OpenError::Notifier {
            service: service.name().to_string(),
            source,
        })
}

/// A listener on an event service (attach it to a `WaitSet`, drain it with `try_wait`).
pub fn listener<S: Service>(service: &EventService<S>) -> Result<Listener<S>, OpenError> {
    service
        .listener_builder()
        .create()
        .map_err(|source| OpenError::Listener {
            service: service.name().to_string(),
            source,
        })
}

/// Opens or creates `ssgc/control`.
pub fn open_control<S: Service>(node: &Node<S>) -> Result<ControlService<S>, OpenError> {
    open_control_as(node, qos::CONTROL.service)
}

/// Opens or creates a control service under another name (tests).
pub fn open_control_as<S: Service>(
    node: &Node<S>,
    name: &str,
) -> Result<ControlService<S>, OpenError> {
    let q = qos::CONTROL;
    node.service_builder(&service_name(name)?)
        .request_response::<ControlRequest, ControlResponse>()
        .max_servers(q.max_servers)
        .max_clients(q.max_clients)
        .max_nodes(q.max_nodes)
        .max_active_requests_per_client(q.max_active_requests_per_client)
        .max_response_buffer_size(q.max_response_buffer_size)
        .open_or_create()
        .map_err(|source| OpenError::Control {
            service: name.to_owned(),
            source,
        })
}

/// The service's server on the control service.
pub fn control_server<S: Service>(
    service: &ControlService<S>,
) -> Result<ControlServer<S>, OpenError> {
    service
        .server_builder()
        .create()
        .map_err(|source| match source {
            ServerCreateError::ExceedsMaxSupportedServers => {
                let mut nodes = Vec::new();
                service.dynamic_config().list_servers(|d| {
                    nodes.push(d.node_id);
                    CallbackProgression::Continue
                });
                OpenError::Taken {
                    service: service.name().to_string(),
                    holder: describe_holders::<S>(&nodes),
                }
            }
            source => OpenError::Server {
                service: service.name().to_string(),
                source,
            },
        })
}

/// A client on the control service.
pub fn control_client<S: Service>(
    service: &ControlService<S>,
) -> Result<ControlClient<S>, OpenError> {
    service
        .client_builder()
        .create()
        .map_err(|source| OpenError::Client {
            service: service.name().to_string(),
            source,
        })
}
