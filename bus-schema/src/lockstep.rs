//! Lossless sending for `--speed max`: what `RetryUntilDelivered` alone does not guarantee.
//!
//! A publisher waits for a full subscriber only while the connection is complete on both
//! sides. A subscriber that existed *before* the publisher completes its side only when it next
//! calls `receive()` (or `update_connections()`); until then the publisher fills its buffer and
//! then `send()` returns without delivering to it (iceoryx2's `NoConnectedReceiverAndBufferIsFull`,
//! counted as 0 recipients, no error). [`send_lossless`] detects that from the recipient count
//! and sends the same sample again until every subscriber has it.
//!
//! ```no_run
//! use std::time::Duration;
//! use bus_schema::{lockstep, ports, EsgSample};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let node = ports::node("ssgc-sim")?;
//! let esg = ports::open::<_, EsgSample>(&node)?;
//! let publisher = ports::publisher(&esg)?;
//! if !lockstep::wait_for_subscribers(&esg, 1, Duration::from_secs(10)) {
//!     return Err("no ssgc-service subscribed to ssgc/esg".into());
//! }
//! let sample = EsgSample { h1_pickoff: [0.0, 0.0, 1.0], ..EsgSample::default() };
//! lockstep::send_lossless(&publisher, &esg, sample, Duration::from_secs(10))?;
//! # Ok(())
//! # }
//! ```

use core::time::Duration;
use std::time::Instant;

use iceoryx2::port::notifier::{Notifier, NotifierNotifyError};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::{BackpressureAction, BackpressureInfo, SendError};
use iceoryx2::prelude::*;

use crate::ports::PubSubService;
use crate::qos::Topic;

/// Samples per notification on `ssgc/esg` and `ssgc/imu` in lockstep (`--speed max`, the
/// simulator and the replay): a notification costs as much as a third of a send, and a
/// consumer that is awake reads the queue without it. Far below the 1 024-sample queue, so the
/// consumer is always told of most of what waits when the producer blocks on it.
pub const LOCKSTEP_NOTIFY_EVERY: u64 = 32;

/// The notifications of one topic: one per `every` samples sent (1 unless set, e.g. to
/// [`LOCKSTEP_NOTIFY_EVERY`] in lockstep), the rest at [`NotifyBatch::flush`].
#[derive(Debug, Clone, Copy)]
pub struct NotifyBatch {
    every: u64,
    unnotified: u64,
}

impl Default for NotifyBatch {
    fn default() -> Self {
        Self {
            every: 1,
            unnotified: 0,
        }
    }
}

impl NotifyBatch {
    /// Notifies once per `n` samples sent (lockstep only: a consumer waiting for a sample in
    /// between would wait for the next `n`).
    pub fn set_every(&mut self, n: u64) {
        self.every = n.max(1);
    }

    /// Counts one sample sent and notifies once `every` are unnotified.
    pub fn sent<S: Service>(&mut self, notifier: &Notifier<S>) -> Result<(), NotifierNotifyError> {
        self.unnotified += 1;
        if self.unnotified >= self.every {
            self.flush(notifier)
        } else {
            Ok(())
        }
    }

    /// Notifies the samples sent since the last notification, if any.
    pub fn flush<S: Service>(&mut self, notifier: &Notifier<S>) -> Result<(), NotifierNotifyError> {
        if self.unnotified == 0 {
            return Ok(());
        }
        self.unnotified = 0;
        notifier.notify().map(|_| ())
    }
}

/// Pause between two attempts while a subscriber completes its connection.
const RETRY_PAUSE: Duration = Duration::from_micros(100);

/// How long a lossless publisher sleeps per retry while a subscriber's buffer is full.
///
/// iceoryx2's own wait between retries is a `sched_yield` (about 10 000 of them before it
/// sleeps): a producer faster than its consumer would spin on a core for the whole run. A full
/// buffer holds [`crate::qos::ESG`]'s 1 024 samples, milliseconds of the consumer's work, so a
/// sleep of this length (plus a VM's oversleep) still finds samples queued when it ends.
pub const FULL_BUFFER_PAUSE: Duration = Duration::from_micros(100);

/// The back-pressure handler of the lossless publishers: while the stall timeout has not
/// passed and no `stop` is asked for, sleep [`FULL_BUFFER_PAUSE`] and retry; then give up
/// (`send()` fails with `UnableToDeliver`).
pub fn on_full_buffer(info: &BackpressureInfo, stop: bool) -> BackpressureAction {
    if info.elapsed_time >= crate::qos::LOCKSTEP_STALL_TIMEOUT || stop {
        return BackpressureAction::DiscardDataAndFail;
    }
    std::thread::sleep(FULL_BUFFER_PAUSE);
    BackpressureAction::Retry
}

/// Why [`send_lossless`] failed.
#[derive(Debug, Clone, thiserror::Error)]
pub enum SendLosslessError {
    /// iceoryx2 failed to send; `UnableToDeliver` after [`crate::qos::LOCKSTEP_STALL_TIMEOUT`]
    /// means a subscriber stopped reading (stuck, or dead and not yet cleaned up).
    #[error("cannot send on {service}: {source}")]
    Send {
        /// The service name.
        service: String,
        /// The cause.
        source: SendError,
    },
    /// A subscriber did not complete its connection within the timeout.
    #[error("{service}: reached {reached} of {expected} subscribers within {timeout:?}")]
    NotDelivered {
        /// The service name.
        service: String,
        /// Subscribers reached by the last attempt.
        reached: usize,
        /// Subscribers registered with the service.
        expected: usize,
        /// The timeout.
        timeout: Duration,
    },
}

/// Waits until the service has at least `count` subscribers; false on timeout.
pub fn wait_for_subscribers<S: Service, T: Topic>(
    service: &PubSubService<S, T>,
    count: usize,
    timeout: Duration,
) -> bool {
    let start = Instant::now();
    while service.dynamic_config().number_of_subscribers() < count {
        if start.elapsed() > timeout {
            return false;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    true
}

/// Sends `value` until every subscriber registered with the service has received it, and
/// returns the number reached. Sending again reaches connected subscribers twice: their
/// [`crate::SequenceTracker`] rejects the copy as `DuplicateSeq` (this happens only if a
/// subscriber is still connecting while another is already connected).
pub fn send_lossless<S: Service, T: Topic>(
    publisher: &Publisher<S, T, ()>,
    service: &PubSubService<S, T>,
    value: T,
    timeout: Duration,
) -> Result<usize, SendLosslessError> {
    let expected = service.dynamic_config().number_of_subscribers();
    send_lossless_expecting(publisher, service, value, timeout, expected)
}

/// [`send_lossless`] for a caller that has just read the number of subscribers (`expected`,
/// `number_of_subscribers()`): the first attempt does not read it again (it walks an index
/// set); a retry does.
pub fn send_lossless_expecting<S: Service, T: Topic>(
    publisher: &Publisher<S, T, ()>,
    service: &PubSubService<S, T>,
    value: T,
    timeout: Duration,
    mut expected: usize,
) -> Result<usize, SendLosslessError> {
    // The clock is read only once an attempt falls short (not per sample).
    let mut start = None;
    loop {
        let reached = publisher
            .send_copy(value)
            .map_err(|source| SendLosslessError::Send {
                service: service.name().to_string(),
                source,
            })?;
        if reached >= expected {
            return Ok(reached);
        }
        if start.get_or_insert_with(Instant::now).elapsed() > timeout {
            return Err(SendLosslessError::NotDelivered {
                service: service.name().to_string(),
                reached,
                expected,
                timeout,
            });
        }
        std::thread::sleep(RETRY_PAUSE);
        expected = service.dynamic_config().number_of_subscribers();
    }
}
