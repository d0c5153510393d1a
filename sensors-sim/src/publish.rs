//! The simulator's side of the bus: `ssgc/esg`, `ssgc/aiding` and `ssgc/truth` with their event
//! services, and the mapping from the sensors' readings to the payloads.
//!
//! Every sample is numbered per topic from 0, stamped with `publish_mono_ns` right before it is
//! sent, validated (a failure is a bug of the simulator), sent with
//! [`lockstep::send_lossless`] (no sample lost, order kept, at any speed) and followed by a
//! notification on the topic's event service, so that a consumer's WaitSet wakes (in lockstep
//! once per [`LOCKSTEP_NOTIFY_EVERY`] samples of `ssgc/esg` and `ssgc/imu`, [`Bus::lockstep`]).
//!
//! ```ignore
//! let stop: &'static AtomicBool = ...;
//! let mut bus = Bus::open("ssgc-sim", stop, true, false)?;
//! bus.aiding.as_mut().unwrap().publish(aiding_sample(&reading))?; // before the ESG sample
//! bus.esg.publish(esg_sample(&step.esg))?;
//! ```

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use bus_schema::lockstep::{self, NotifyBatch, SendLosslessError};
use bus_schema::ports::{self, OpenError, PubSubService};
use bus_schema::{
    monotonic_ns, qos, AidingSample, EsgSample, ImuSample, Topic, TruthSample, ValidationError,
};
use iceoryx2::port::notifier::{Notifier, NotifierNotifyError};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::{BackpressureInfo, SendError};
use iceoryx2::prelude::*;

/// Why a sample could not be published.
#[derive(Debug, thiserror::Error)]
pub enum PublishError {
    /// The payload failed its own validation: a bug of the simulator.
    #[error("bug: {service} sample {seq} fails validation: {source}")]
    Invalid {
        /// The service name.
        service: &'static str,
        /// Its sequence number.
        seq: u64,
        /// The rule it breaks.
        source: ValidationError,
    },
    /// A subscriber did not read for [`qos::LOCKSTEP_STALL_TIMEOUT`] (stuck, or dead and not
    /// yet cleaned up), or the run was stopped while waiting for it.
    #[error("{service}: a subscriber stopped reading (nothing taken for {timeout:?})")]
    Stalled {
        /// The service name.
        service: &'static str,
        /// The stall timeout.
        timeout: Duration,
    },
    /// Sending failed otherwise.
    #[error("{0}")]
    Send(SendLosslessError),
    /// The wake-up notification could not be sent.
    #[error("cannot notify {service}: {source:?}")]
    Notify {
        /// The event service name.
        service: &'static str,
        /// The cause.
        source: NotifierNotifyError,
    },
}

/// A payload the simulator publishes: numbered, stamped and validated before sending.
pub trait Outgoing: Topic {
    /// Sets `seq` and `publish_mono_ns`.
    fn stamp(&mut self, seq: u64, publish_mono_ns: u64);
    /// The payload's `validate()`.
    fn check(&self) -> Result<(), ValidationError>;
}

macro_rules! outgoing {
    ($($t:ty),*) => {$(
        impl Outgoing for $t {
            fn stamp(&mut self, seq: u64, publish_mono_ns: u64) {
                self.seq = seq;
                self.publish_mono_ns = publish_mono_ns;
            }
            fn check(&self) -> Result<(), ValidationError> {
                self.validate()
            }
        }
    )*};
}
outgoing!(EsgSample, ImuSample, AidingSample, TruthSample);

/// One topic: its service, publisher, the notifier of its event service and the next `seq`.
pub struct Channel<T: Outgoing> {
    publisher: Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    service: PubSubService<ipc::Service, T>,
    next_seq: u64,
    /// One notification per [`Channel::notify_every`] samples.
    notify: NotifyBatch,
}

pub use bus_schema::lockstep::LOCKSTEP_NOTIFY_EVERY;

impl<T: Outgoing> Channel<T> {
    fn open(node: &Node<ipc::Service>, stop: &'static AtomicBool) -> Result<Self, OpenError> {
        let service = ports::open::<_, T>(node)?;
        let publisher = lossless_publisher(&service, stop)?;
        let notifier = ports::notifier(&ports::open_topic_event::<_, T>(node)?)?;
        Ok(Self {
            publisher,
            notifier,
            service,
            next_seq: 0,
            notify: NotifyBatch::default(),
        })
    }

    /// Notifies once per `n` samples sent instead of after each (lockstep only: a consumer
    /// waiting for the sample in between would wait for the next `n`). [`Channel::flush`]
    /// notifies the rest.
    pub fn notify_every(&mut self, n: u64) {
        self.notify.set_every(n);
    }

    /// Notifies the samples sent since the last notification, if any.
    pub fn flush(&mut self) -> Result<(), PublishError> {
        self.notify
            .flush(&self.notifier)
            .map_err(|source| PublishError::Notify {
                service: T::QOS.event,
                source,
            })
    }

    /// Numbers, stamps, validates, sends (lossless) and notifies (once per
    /// [`Channel::notify_every`] samples); returns the stamp. With no
    /// subscriber registered the sample would reach nobody (no history on these topics): it is
    /// numbered but neither sent nor notified (`ssgc/truth` in `ssgc experiment`, every step).
    pub fn publish(&mut self, mut value: T) -> Result<u64, PublishError> {
        let publish_mono_ns = monotonic_ns();
        value.stamp(self.next_seq, publish_mono_ns);
        value.check().map_err(|source| PublishError::Invalid {
            service: T::QOS.service,
            seq: self.next_seq,
            source,
        })?;
        let subscribers = self.subscribers();
        if T::QOS.history_size == 0 && subscribers == 0 {
            self.next_seq += 1;
            return Ok(publish_mono_ns);
        }
        lockstep::send_lossless_expecting(
            &self.publisher,
            &self.service,
            value,
            qos::LOCKSTEP_STALL_TIMEOUT,
            subscribers,
        )
        .map_err(|e| match e {
            SendLosslessError::Send {
                source: SendError::UnableToDeliver,
                ..
            } => PublishError::Stalled {
                service: T::QOS.service,
                timeout: qos::LOCKSTEP_STALL_TIMEOUT,
            },
            e => PublishError::Send(e),
        })?;
        self.next_seq += 1;
        self.notify
            .sent(&self.notifier)
            .map_err(|source| PublishError::Notify {
                service: T::QOS.event,
                source,
            })?;
        Ok(publish_mono_ns)
    }

    /// Subscribers registered with the service now.
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// The service name.
    pub fn name(&self) -> &'static str {
        T::QOS.service
    }

    /// Samples published so far.
    pub fn published(&self) -> u64 {
        self.next_seq
    }

    /// Waits until the topic has a subscriber; false on timeout or stop.
    pub fn wait_for_subscriber(&self, timeout: Duration, stop: &AtomicBool) -> bool {
        let start = std::time::Instant::now();
        while !stop.load(Ordering::Relaxed) && start.elapsed() < timeout {
            if lockstep::wait_for_subscribers(&self.service, 1, Duration::from_millis(100)) {
                return true;
            }
        }
        false
    }
}

/// [`ports::publisher`] with one addition: a stop request (SIGINT/SIGTERM) ends the wait for a
/// full subscriber at once, so that the simulator stops within a second even while the
/// consumer, stopped by the same Ctrl-C, no longer reads.
fn lossless_publisher<T: Topic>(
    service: &PubSubService<ipc::Service, T>,
    stop: &'static AtomicBool,
) -> Result<Publisher<ipc::Service, T, ()>, OpenError> {
    service
        .publisher_builder()
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .set_backpressure_handler(move |info: &BackpressureInfo| {
            lockstep::on_full_buffer(info, stop.load(Ordering::Relaxed))
        })
        .create()
        .map_err(|source| ports::publisher_error(service, source))
}

/// The simulator's node and its three topics (ports are dropped before the node).
pub struct Bus {
    /// `ssgc/esg`.
    pub esg: Channel<EsgSample>,
    /// `ssgc/imu` (grades `mems` and `fog` only).
    pub imu: Option<Channel<ImuSample>>,
    /// `ssgc/aiding` (None with `--aiding-to`: the aiding goes out as NMEA instead).
    pub aiding: Option<Channel<AidingSample>>,
    /// `ssgc/truth`.
    pub truth: Channel<TruthSample>,
    /// Kept alive (and dropped last) for the ports.
    _node: Node<ipc::Service>,
}

impl Bus {
    /// Lockstep (`--speed max`): `ssgc/esg` and `ssgc/imu` notify once per
    /// [`LOCKSTEP_NOTIFY_EVERY`] samples; [`Bus::flush`] at the end of the run.
    pub fn lockstep(&mut self) {
        self.esg.notify_every(LOCKSTEP_NOTIFY_EVERY);
        if let Some(imu) = self.imu.as_mut() {
            imu.notify_every(LOCKSTEP_NOTIFY_EVERY);
        }
    }

    /// Notifies what [`Bus::lockstep`] left unnotified.
    pub fn flush(&mut self) -> Result<(), PublishError> {
        if let Some(imu) = self.imu.as_mut() {
            imu.flush()?;
        }
        self.esg.flush()
    }

    /// Creates the node `name` and opens the topics (`ssgc/aiding` only `with_aiding`,
    /// `ssgc/imu` only `with_imu`). `stop` aborts blocked sends.
    pub fn open(
        name: &str,
        stop: &'static AtomicBool,
        with_aiding: bool,
        with_imu: bool,
    ) -> Result<Bus, OpenError> {
        let node = ports::node(name)?;
        Ok(Bus {
            esg: Channel::open(&node, stop)?,
            imu: with_imu.then(|| Channel::open(&node, stop)).transpose()?,
            aiding: with_aiding
                .then(|| Channel::open(&node, stop))
                .transpose()?,
            truth: Channel::open(&node, stop)?,
            _node: node,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sensors_sim::payloads::{aiding_sample, esg_sample, truth_sample};
    use sensors_sim::scenario::{FilterMode, Scenario};
    use sensors_sim::simulator::Simulator;

    const SCENARIO: &str = include_str!("../tests/data/short.toml");

    #[test]
    fn every_payload_of_a_run_validates() {
        let mut scenario = Scenario::from_toml_str(SCENARIO).unwrap();
        for mode in [FilterMode::Calibration, FilterMode::Correction] {
            scenario.filter.mode = mode;
            let (mut esg, mut aiding) = (0, 0);
            for step in Simulator::new(&scenario).take(500) {
                esg_sample(&step.esg).validate().unwrap();
                truth_sample(&step.truth).validate().unwrap();
                if let Some(a) = step.aiding {
                    let sample = aiding_sample(&a);
                    sample.validate().unwrap();
                    assert!(sample.has(AidingSample::POSITION_VALID));
                    let kind = if mode == FilterMode::Calibration {
                        AidingSample::REF_HEADING_VALID
                    } else {
                        AidingSample::COARSE_HEADING_VALID
                    };
                    assert!(sample.has(kind), "{mode:?}");
                    assert_eq!(sample.t_ns, step.esg.t_ns);
                    aiding += 1;
                }
                esg += 1;
            }
            assert_eq!((esg, aiding), (500, 5));
        }
    }
}
