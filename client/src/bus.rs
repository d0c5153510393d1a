//! The client's view of the bus: a node, the latest-value topics (`ssgc/attitude`,
//! `ssgc/status`) opened only if they exist, and their latest sample.
//!
//! A client never creates a service: [`Feed::open`] uses `ports::open_existing`, so with no
//! service running it fails at once with [`BusError::NoService`] instead of waiting.
//!
//! ```no_run
//! use std::time::Duration;
//! use bus_schema::AttitudeSolution;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let node = ssgc_client::bus::client_node()?;
//! let attitude = ssgc_client::bus::Feed::<AttitudeSolution>::open(&node)?;
//! let latest = attitude.first(Duration::from_secs(1))?;
//! println!("{}", latest.heading_rad);
//! # Ok(())
//! # }
//! ```

use std::time::{Duration, Instant};

use bus_schema::ports::{self, OpenError, PubSubService};
use bus_schema::Topic;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::ReceiveError;
use iceoryx2::prelude::*;

use crate::exit::{self, Failure};

/// Pause between two polls of a subscriber.
pub const POLL_PAUSE: Duration = Duration::from_millis(5);
/// How long a topic may exist without a publisher before it counts as a dead service's leftover
/// (covers a service that has created the topic but not yet its publisher).
const NO_PUBLISHER_GRACE: Duration = Duration::from_millis(200);

/// Why the bus could not give a sample.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The topic does not exist: no service is running on this bus.
    #[error("no gyrocompass service on the bus ({service} not found)")]
    NoService {
        /// The topic.
        service: &'static str,
    },
    /// The topic exists but has no publisher: a stale entry left by a dead service.
    #[error("no gyrocompass service on the bus ({service} has no publisher)")]
    NoPublisher {
        /// The topic.
        service: &'static str,
    },
    /// A publisher exists but sent nothing within the timeout: the service is stalled.
    #[error("the service sent nothing on {service} within {timeout:?} (stalled?)")]
    Silent {
        /// The topic.
        service: &'static str,
        /// How long the client waited.
        timeout: Duration,
    },
    /// The node, the topic or the subscriber could not be opened.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// Receiving failed.
    #[error("cannot receive from {service}: {source}")]
    Receive {
        /// The topic.
        service: &'static str,
        /// The cause.
        source: ReceiveError,
    },
}

impl Failure for BusError {
    fn exit_code(&self) -> u8 {
        match self {
            BusError::NoService { .. } | BusError::NoPublisher { .. } => exit::NO_SERVICE,
            BusError::Silent { .. } => exit::NOT_VALID,
            BusError::Open(_) | BusError::Receive { .. } => exit::FAILURE,
        }
    }
}

/// The client's node (its name need not be unique; the pid tells processes apart).
pub fn client_node() -> Result<Node<ipc::Service>, OpenError> {
    ports::node("ssgc-client")
}

/// Removes what dead processes left on the bus: a SIGKILLed service's ports stay registered
/// until some process cleans its node, and until then its publisher still counts.
pub fn remove_dead_nodes(node: &Node<ipc::Service>) {
    let _ = Node::<ipc::Service>::list(node.config(), |state| {
        if let NodeState::Dead(view) = state {
            let _ = view.try_remove_stale_resources();
        }
        CallbackProgression::Continue
    });
}

/// A subscriber on an existing latest-value topic, with the whole history requested.
pub struct Feed<T: Topic> {
    service: PubSubService<ipc::Service, T>,
    subscriber: Subscriber<ipc::Service, T, ()>,
}

impl<T: Topic> Feed<T> {
    /// Opens `T::QOS.service` if it exists and subscribes; [`BusError::NoService`] if not.
    pub fn open(node: &Node<ipc::Service>) -> Result<Self, BusError> {
        let service = match ports::open_existing::<_, T>(node) {
            Ok(service) => service,
            Err(OpenError::NotFound { .. }) => {
                return Err(BusError::NoService {
                    service: T::QOS.service,
                })
            }
            Err(e) => return Err(e.into()),
        };
        let subscriber = ports::subscriber(&service)?;
        Ok(Self {
            service,
            subscriber,
        })
    }

    /// Publishers connected to the topic.
    pub fn publishers(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }

    /// Takes every buffered sample and returns the newest, if any.
    pub fn drain(&self) -> Result<Option<T>, BusError> {
        let mut latest = None;
        loop {
            match self.subscriber.receive() {
                Ok(Some(sample)) => latest = Some(*sample),
                Ok(None) => return Ok(latest),
                Err(source) => {
                    return Err(BusError::Receive {
                        service: T::QOS.service,
                        source,
                    })
                }
            }
        }
    }

    /// The latest sample (history or live), polling for at most `timeout`. Fails early with
    /// [`BusError::NoPublisher`] when nobody publishes, with [`BusError::Silent`] at the timeout.
    pub fn first(&self, timeout: Duration) -> Result<T, BusError> {
        let start = Instant::now();
        loop {
            if let Some(sample) = self.drain()? {
                return Ok(sample);
            }
            let elapsed = start.elapsed();
            if self.publishers() == 0 && (elapsed >= NO_PUBLISHER_GRACE || elapsed >= timeout) {
                return Err(BusError::NoPublisher {
                    service: T::QOS.service,
                });
            }
            if elapsed >= timeout {
                return Err(BusError::Silent {
                    service: T::QOS.service,
                    timeout,
                });
            }
            std::thread::sleep(POLL_PAUSE);
        }
    }
}

/// A [`Feed`] opened on first use, for a topic whose service is still starting: until the
/// topic exists, [`LazyFeed::drain`] returns `None`.
pub struct LazyFeed<T: Topic> {
    feed: Option<Feed<T>>,
}

impl<T: Topic> Default for LazyFeed<T> {
    fn default() -> Self {
        Self { feed: None }
    }
}

impl<T: Topic> LazyFeed<T> {
    /// Opens the topic if needed, then takes every buffered sample and returns the newest.
    pub fn drain(&mut self, node: &Node<ipc::Service>) -> Result<Option<T>, BusError> {
        if self.feed.is_none() {
            self.feed = match Feed::open(node) {
                Ok(feed) => Some(feed),
                Err(BusError::NoService { .. }) => return Ok(None),
                Err(e) => return Err(e),
            };
        }
        self.feed.as_ref().map_or(Ok(None), Feed::drain)
    }
}
