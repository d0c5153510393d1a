//! What the three wait strategies share: why a loop ends (a stop signal or an error), the
//! signal polls of iceoryx2's handler, and the status period.
//!
//! ```
//! use ssgc_service::files::ServiceConfig;
//! use ssgc_service::shell::wait::status_period;
//!
//! assert_eq!(status_period(&ServiceConfig::default()).as_millis(), 1000);
//! ```

use core::time::Duration;

use bus_schema::OpenError;
use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::*;
use iceoryx2::waitset::{WaitSetAttachmentError, WaitSetCreateError, WaitSetRunError};

use crate::files::ServiceConfig;
use crate::shell::bus::BusError;

/// The loop ended because SIGINT or SIGTERM was received.
///
/// iceoryx2 captures more signals than these two (SIGCONT, SIGTSTP, SIGUSR1, …); any of them
/// interrupts a wait (`Interrupt`), which is therefore not a stop by itself: only a pending
/// SIGINT/SIGTERM (`TerminationRequest`, read from its handler) is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stop;

/// Why the working loop failed.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    /// A port failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// A listener could not be opened.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// The WaitSet could not be created.
    #[error("cannot create the WaitSet: {0}")]
    WaitSetCreate(WaitSetCreateError),
    /// A listener or the interval could not be attached.
    #[error("cannot attach to the WaitSet: {0}")]
    WaitSetAttach(WaitSetAttachmentError),
    /// Waiting failed.
    #[error("the WaitSet failed: {0}")]
    WaitSetRun(WaitSetRunError),
}

/// Polls iceoryx2's signal handler (`Node::wait` with a zero cycle): `Some` if SIGINT or
/// SIGTERM is pending. The flag is cleared when read.
pub fn signal_poll(node: &Node<ipc::Service>) -> Option<Stop> {
    sleep(node, 0)
}

/// Sleeps `ns`, cut short by a signal; `Some` if it was SIGINT or SIGTERM.
pub fn sleep(node: &Node<ipc::Service>, ns: u64) -> Option<Stop> {
    match node.wait(Duration::from_nanos(ns)) {
        Ok(()) => None,
        Err(NodeWaitFailure::TerminationRequest) => Some(Stop),
        // Some signal cut the sleep short: `wait` reads the handler's flag first.
        Err(NodeWaitFailure::Interrupt) => match node.wait(Duration::ZERO) {
            Err(NodeWaitFailure::TerminationRequest) => Some(Stop),
            _ => None,
        },
    }
}

/// The status period of `runtime.status_rate_hz`.
pub fn status_period(config: &ServiceConfig) -> Duration {
    Duration::from_secs_f64(1.0 / config.runtime.status_rate_hz)
}
