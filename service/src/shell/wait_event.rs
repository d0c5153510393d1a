//! `runtime.wait_strategy = "event"` (default): sleep in an iceoryx2 WaitSet until an input
//! arrives, a deadline passes or the status is due. No CPU when idle; the wake-up costs the
//! event socket and the scheduler (microseconds to tens of microseconds on a VM).
//!
//! The WaitSet holds: `attach_deadline(ssgc/esg/event, esg_deadline)`,
//! `attach_deadline(ssgc/aiding/event, aiding_deadline)`, `attach_notification(ssgc/control/event)`
//! and `attach_interval(status period)`. Listeners are drained with `try_wait`. After a cycle
//! cut at [`crate::shell::processor::MAX_BATCH`] samples the WaitSet is only polled (zero
//! timeout): the rest of the queue may already have had its notification drained. iceoryx2's
//! WaitSet allocates a `Vec` per wake-up (its own, not ours) and reports a pending
//! SIGINT/SIGTERM as `TerminationRequest`.

use core::time::Duration;

use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use crate::files::ServiceConfig;
use crate::shell::bus::{Bus, Listeners};
use crate::shell::processor::{Processor, Wake};
use crate::shell::wait::{status_period, LoopError, Stop};

/// Runs cycles until a stop signal.
pub fn run(bus: &Bus, processor: &mut Processor) -> Result<Stop, LoopError> {
    let config = processor.config().clone();
    with_waiter(bus, &config, |waiter| loop {
        let timeout = match processor.backlogged() {
            true => Duration::ZERO,
            false => Duration::MAX,
        };
        let (wake, stop) = waiter.wait(timeout)?;
        processor.cycle(bus, wake)?;
        if let Some(stop) = stop {
            return Ok(stop);
        }
    })
}

/// A WaitSet with the service's attachments.
pub struct Waiter<'w, 'a> {
    waitset: &'w WaitSet<ipc::Service>,
    listeners: &'a Listeners,
    esg: WaitSetGuard<'w, 'a, ipc::Service>,
    aiding: WaitSetGuard<'w, 'a, ipc::Service>,
    control: WaitSetGuard<'w, 'a, ipc::Service>,
    status: WaitSetGuard<'w, 'static, ipc::Service>,
}

/// Opens the listeners, builds the WaitSet and calls `f` with it.
pub fn with_waiter<R>(
    bus: &Bus,
    config: &ServiceConfig,
    f: impl FnOnce(&Waiter<'_, '_>) -> Result<R, LoopError>,
) -> Result<R, LoopError> {
    let listeners = Listeners::open(bus)?;
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(LoopError::WaitSetCreate)?;
    let nanos = Duration::from_nanos;
    let waiter = Waiter {
        waitset: &waitset,
        listeners: &listeners,
        esg: waitset
            .attach_deadline(&listeners.esg, nanos(config.esg_deadline_ns()))
            .map_err(LoopError::WaitSetAttach)?,
        aiding: waitset
            .attach_deadline(&listeners.aiding, nanos(config.aiding_deadline_ns()))
            .map_err(LoopError::WaitSetAttach)?,
        control: waitset
            .attach_notification(&listeners.control)
            .map_err(LoopError::WaitSetAttach)?,
        status: waitset
            .attach_interval(status_period(config))
            .map_err(LoopError::WaitSetAttach)?,
    };
    f(&waiter)
}

impl Waiter<'_, '_> {
    /// Waits at most `timeout` for an attachment, drains the listeners that fired, and says
    /// what woke it and whether a stop signal came.
    pub fn wait(&self, timeout: Duration) -> Result<(Wake, Option<Stop>), LoopError> {
        let mut wake = Wake::default();
        let on_event = |id: WaitSetAttachmentId<ipc::Service>| {
            if id.has_event_from(&self.esg) {
                Listeners::drain(&self.listeners.esg);
            }
            if id.has_event_from(&self.aiding) {
                Listeners::drain(&self.listeners.aiding);
            }
            if id.has_event_from(&self.control) {
                Listeners::drain(&self.listeners.control);
            }
            wake.esg_deadline |= id.has_missed_deadline(&self.esg);
            wake.aiding_deadline |= id.has_missed_deadline(&self.aiding);
            wake.status |= id.has_event_from(&self.status);
            CallbackProgression::Continue
        };
        let result = self
            .waitset
            .wait_and_process_once_with_timeout(on_event, timeout)
            .map_err(LoopError::WaitSetRun)?;
        // `Interrupt` is any signal that cut the wait short; a SIGINT/SIGTERM among them is
        // reported as `TerminationRequest` by the next call, before it waits.
        let stop = match result {
            WaitSetRunResult::TerminationRequest => Some(Stop),
            WaitSetRunResult::Interrupt
            | WaitSetRunResult::StopRequest
            | WaitSetRunResult::AllEventsHandled => None,
        };
        Ok((wake, stop))
    }
}
