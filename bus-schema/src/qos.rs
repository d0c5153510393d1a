//! Service names (*contract*) and quality of service: the one place both sides read.
//!
//! iceoryx2 treats the settings given at open as minimum requirements (and overflow and event
//! deadlines as exact ones), so a process that asks for other values than the creator gave fails
//! to open. Open every service through [`crate::ports`], which applies these values.
//!
//! **Event services** sit next to the data services, named `<data service>/event`
//! (`ssgc/esg/event`, …, `ssgc/control/event`). A producer notifies after each publish (the
//! simulator in lockstep once per 32 ESG or IMU samples and at the end of its run: a consumer that
//! is awake drains the queue without it); the consumer's WaitSet wakes on the listener and
//! drains the subscriber.
//!
//! **Lossless topics** (`ssgc/esg`, `ssgc/imu`, `ssgc/aiding`, `ssgc/truth`): no safe overflow,
//! and publishers use `BackpressureStrategy::RetryUntilDelivered`: when a connected subscriber's
//! buffer is full, `send()` blocks inside the publisher (sleeps of
//! [`crate::lockstep::FULL_BUFFER_PAUSE`], the handler of [`crate::ports::publisher`]) until
//! that subscriber takes a sample, so `--speed max` runs in lockstep. Consequences: every
//! subscriber of these topics must drain them, or it stalls the simulator; after
//! [`LOCKSTEP_STALL_TIMEOUT`] `send()` gives up with `SendError::UnableToDeliver` instead of
//! hanging (a consumer that died looks connected until its node is cleaned up). A sample sent while no subscriber exists reaches nobody, and a
//! subscriber older than the publisher is only half connected until its next `receive()`:
//! beyond its buffer, samples are dropped, not waited for. Lockstep producers therefore use
//! [`crate::lockstep::wait_for_subscribers`] and [`crate::lockstep::send_lossless`].
//!
//! **Latest-value topics** (`ssgc/attitude`, `ssgc/status`): safe overflow (the oldest sample is
//! overwritten, a slow client never blocks the service) and a history of 1: a late subscriber
//! asks for it with `history_request(1)` and receives the latest sample as soon as the publisher
//! next sends (history is delivered by the publisher, when it updates its connections).
//!
//! ```
//! use bus_schema::{qos, EsgSample, Topic};
//!
//! assert_eq!(qos::ESG.service, "ssgc/esg");
//! assert_eq!(<EsgSample as Topic>::QOS.event, "ssgc/esg/event");
//! assert!(!qos::ESG.safe_overflow && qos::ATTITUDE.history_size == 1);
//! ```

use core::fmt::Debug;
use core::time::Duration;

use iceoryx2::prelude::ZeroCopySend;

use crate::payloads::{
    AidingSample, AttitudeSolution, EsgSample, ImuSample, StatusSample, TruthSample,
};

/// `ssgc/esg`: ESG samples, simulator → service, working rate.
pub const ESG_SERVICE: &str = "ssgc/esg";
/// `ssgc/aiding`: aiding, simulator → service, measurement rate.
pub const AIDING_SERVICE: &str = "ssgc/aiding";
/// `ssgc/imu`: IMU increments, simulator → service, working rate (grades `mems`, `fog`).
pub const IMU_SERVICE: &str = "ssgc/imu";
/// `ssgc/truth`: truth, simulator → evaluation (never opened by the service).
pub const TRUTH_SERVICE: &str = "ssgc/truth";
/// `ssgc/attitude`: attitude, service → clients, working rate.
pub const ATTITUDE_SERVICE: &str = "ssgc/attitude";
/// `ssgc/status`: status, service → clients, 1 Hz.
pub const STATUS_SERVICE: &str = "ssgc/status";
/// `ssgc/control`: control request-response, clients → service.
pub const CONTROL_SERVICE: &str = "ssgc/control";

/// Wake-up events of `ssgc/esg`.
pub const ESG_EVENT: &str = "ssgc/esg/event";
/// Wake-up events of `ssgc/aiding`.
pub const AIDING_EVENT: &str = "ssgc/aiding/event";
/// Wake-up events of `ssgc/imu`.
pub const IMU_EVENT: &str = "ssgc/imu/event";
/// Wake-up events of `ssgc/truth`.
pub const TRUTH_EVENT: &str = "ssgc/truth/event";
/// Wake-up events of `ssgc/attitude`.
pub const ATTITUDE_EVENT: &str = "ssgc/attitude/event";
/// Wake-up events of `ssgc/status`.
pub const STATUS_EVENT: &str = "ssgc/status/event";
/// Wake-up events of `ssgc/control` (a client notifies after sending a request).
pub const CONTROL_EVENT: &str = "ssgc/control/event";

/// Publish-subscribe settings of one topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PubSubQos {
    /// Service name.
    pub service: &'static str,
    /// Name of the event service next to it.
    pub event: &'static str,
    /// Samples the publisher keeps for late subscribers.
    pub history_size: usize,
    /// Largest buffer a subscriber may ask for (service property).
    pub subscriber_max_buffer_size: usize,
    /// Buffer the subscribers made by [`crate::ports::subscriber`] ask for.
    pub subscriber_buffer_size: usize,
    /// Publishers the service admits.
    pub max_publishers: usize,
    /// Subscribers the service admits.
    pub max_subscribers: usize,
    /// Nodes (roughly: processes) that may open the service.
    pub max_nodes: usize,
    /// True: a full subscriber buffer overwrites its oldest sample; false: the publisher waits.
    pub safe_overflow: bool,
}

/// Publishers per topic: one producer at a time. A second producer is refused at start
/// (`ExceedsMaxSupportedPublishers`); a restarted one takes the place of a dead one once
/// iceoryx2's dead-node cleanup (at every node creation) has removed its ports.
pub const MAX_PUBLISHERS: usize = 1;
/// Subscribers per topic.
pub const MAX_SUBSCRIBERS: usize = 16;
/// Nodes per service.
pub const MAX_NODES: usize = 32;

const fn lossless(service: &'static str, event: &'static str, buffer: usize) -> PubSubQos {
    PubSubQos {
        service,
        event,
        history_size: 0,
        subscriber_max_buffer_size: buffer,
        subscriber_buffer_size: buffer,
        max_publishers: MAX_PUBLISHERS,
        max_subscribers: MAX_SUBSCRIBERS,
        max_nodes: MAX_NODES,
        safe_overflow: false,
    }
}

const fn latest(service: &'static str, event: &'static str, max: usize, own: usize) -> PubSubQos {
    PubSubQos {
        service,
        event,
        history_size: 1,
        subscriber_max_buffer_size: max,
        subscriber_buffer_size: own,
        max_publishers: MAX_PUBLISHERS,
        max_subscribers: MAX_SUBSCRIBERS,
        max_nodes: MAX_NODES,
        safe_overflow: true,
    }
}

/// `ssgc/esg`: lossless, 1 024 samples (10.24 s at 100 Hz) of slack before the simulator
/// waits; in lockstep a milliseconds-long queue, so that the producer sleeps while it is full
/// ([`crate::lockstep::FULL_BUFFER_PAUSE`]) and the consumer never finds it empty meanwhile.
pub const ESG: PubSubQos = lossless(ESG_SERVICE, ESG_EVENT, 1024);
/// `ssgc/imu`: lossless, as `ssgc/esg`.
pub const IMU: PubSubQos = lossless(IMU_SERVICE, IMU_EVENT, 1024);
/// `ssgc/aiding`: lossless.
pub const AIDING: PubSubQos = lossless(AIDING_SERVICE, AIDING_EVENT, 16);
/// `ssgc/truth`: lossless.
pub const TRUTH: PubSubQos = lossless(TRUTH_SERVICE, TRUTH_EVENT, 16);
/// `ssgc/attitude`: latest value; clients buffer 4, a recorder up to 4 ESG buffers. In
/// lockstep a recorder that also takes `ssgc/esg` holds the simulator back, so the attitudes
/// published and not yet taken stay below its own ESG buffer plus the service's (the service
/// lags the simulator by at most its queue) plus a few held ones: the recording is lossless.
pub const ATTITUDE: PubSubQos = latest(
    ATTITUDE_SERVICE,
    ATTITUDE_EVENT,
    4 * ESG.subscriber_max_buffer_size,
    4,
);
/// `ssgc/status`: latest value; clients buffer 2 (up to 4 on request).
pub const STATUS: PubSubQos = latest(STATUS_SERVICE, STATUS_EVENT, 4, 2);

/// How long a lossless publisher waits for a full subscriber before `send()` fails.
pub const LOCKSTEP_STALL_TIMEOUT: Duration = Duration::from_secs(10);

/// Notifiers per event service.
pub const EVENT_MAX_NOTIFIERS: usize = 16;
/// Listeners per event service.
pub const EVENT_MAX_LISTENERS: usize = 16;

/// Missed periods after which an input is stale: ESG within 2 working periods, aiding within
/// 2 measurement periods.
pub const DEADLINE_PERIODS: u32 = 2;

/// The staleness deadline of an input arriving at `rate_hz`: [`DEADLINE_PERIODS`] periods.
pub fn deadline_for_rate(rate_hz: f64) -> Duration {
    Duration::from_secs_f64(f64::from(DEADLINE_PERIODS) / rate_hz)
}

/// Request-response settings of `ssgc/control`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControlQos {
    /// Service name.
    pub service: &'static str,
    /// Name of the event service next to it.
    pub event: &'static str,
    /// Servers admitted: one service at a time (as [`MAX_PUBLISHERS`]).
    pub max_servers: usize,
    /// Clients admitted.
    pub max_clients: usize,
    /// Nodes admitted.
    pub max_nodes: usize,
    /// Requests a client may have in flight.
    pub max_active_requests_per_client: usize,
    /// Responses buffered per request.
    pub max_response_buffer_size: usize,
}

/// `ssgc/control`.
pub const CONTROL: ControlQos = ControlQos {
    service: CONTROL_SERVICE,
    event: CONTROL_EVENT,
    max_servers: 1,
    max_clients: MAX_SUBSCRIBERS,
    max_nodes: MAX_NODES,
    max_active_requests_per_client: 4,
    max_response_buffer_size: 2,
};

/// A payload type bound to its topic: `T::QOS` is the single source of its name and QoS.
pub trait Topic: Debug + Copy + ZeroCopySend + 'static {
    /// Name and QoS of the topic.
    const QOS: PubSubQos;
}

impl Topic for EsgSample {
    const QOS: PubSubQos = ESG;
}
impl Topic for ImuSample {
    const QOS: PubSubQos = IMU;
}
impl Topic for AidingSample {
    const QOS: PubSubQos = AIDING;
}
impl Topic for TruthSample {
    const QOS: PubSubQos = TRUTH;
}
impl Topic for AttitudeSolution {
    const QOS: PubSubQos = ATTITUDE;
}
impl Topic for StatusSample {
    const QOS: PubSubQos = STATUS;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn event_names_sit_next_to_the_data_services() {
        for q in [ESG, IMU, AIDING, TRUTH, ATTITUDE, STATUS] {
            assert_eq!(q.event, format!("{}/event", q.service));
            assert!(q.subscriber_buffer_size <= q.subscriber_max_buffer_size);
            assert!(q.history_size <= q.subscriber_buffer_size);
        }
        assert_eq!(CONTROL.event, format!("{}/event", CONTROL.service));
        // One producer per stream.
        for q in [ESG, IMU, AIDING, TRUTH, ATTITUDE, STATUS] {
            assert_eq!(q.max_publishers, 1, "{}", q.service);
        }
        assert_eq!(CONTROL.max_servers, 1);
        assert_eq!(deadline_for_rate(100.0), Duration::from_millis(20));
    }
}
