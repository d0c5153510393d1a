//! `runtime.wait_strategy = "busy"`: spin on the ESG subscriber for the latency floor (one
//! core at 100 %). Deadlines, the status period, control requests, late joiners and
//! SIGINT/SIGTERM (iceoryx2's signal handler, through `Node::wait(0)`) are looked at every
//! [`TICK_NS`] by the monotonic clock. No WaitSet and no listeners.

use bus_schema::monotonic_ns;

use crate::shell::bus::Bus;
use crate::shell::processor::{Processor, Wake};
use crate::shell::wait::{signal_poll, status_period, LoopError, Stop};

/// How often the clock-driven work runs, ns.
pub const TICK_NS: u64 = 1_000_000;

/// Runs cycles until a stop signal.
pub fn run(bus: &Bus, processor: &mut Processor) -> Result<Stop, LoopError> {
    let status_period_ns = status_period(processor.config()).as_nanos() as u64;
    let start = monotonic_ns();
    let mut next_status = start + status_period_ns;
    let mut next_tick = start;
    loop {
        processor.poll_inputs(bus)?;
        let now = monotonic_ns();
        if now >= next_tick {
            next_tick = now + TICK_NS;
            let (esg_deadline, aiding_deadline) = processor.due_deadlines(now);
            let status = now >= next_status;
            if status {
                next_status = now + status_period_ns;
            }
            let wake = Wake {
                esg_deadline,
                aiding_deadline,
                status,
            };
            processor.cycle(bus, wake)?;
            if let Some(stop) = signal_poll(bus.node()) {
                return Ok(stop);
            }
        }
        core::hint::spin_loop();
    }
}
