//! `runtime.wait_strategy = "hybrid"`: for a producer at the known working rate. The loop
//! locks onto the producer's period ([`Phase`], from the samples' `publish_mono_ns`), sleeps
//! (signal-aware, `Node::wait`) until a lead before the next sample is due, polls the
//! subscriber until the same lead after, then falls back to the WaitSet of the event strategy
//! with a short timeout (zero when the poll found the sample: the WaitSet still drains the
//! listeners, keeps its deadlines and reports the status period). A backlog (more than one
//! sample at once, e.g. `--speed max`) or a sample later than the window skips the sleep.
//!
//! The lead is [`LEAD_NS`] plus the recent oversleep of the machine ([`Oversleep`]): a VM
//! wakes a sleeper 100–300 µs late, bare metal tens of µs.
//!
//! Latency close to the busy strategy's at a fraction of its CPU while the producer keeps its
//! rate; otherwise it behaves as the event strategy.

use core::time::Duration;

use bus_schema::monotonic_ns;

use crate::shell::bus::Bus;
use crate::shell::processor::Processor;
use crate::shell::run::{sleep, LoopError, Stop};
use crate::shell::wait_event::with_waiter;

/// Wake up this long before the next sample is due, and poll until this long after, ns.
pub const LEAD_NS: u64 = 500_000;

/// Publications the phase is estimated from.
const WINDOW: usize = 8;

/// Runs cycles until a stop signal.
pub fn run(bus: &Bus, processor: &mut Processor) -> Result<Stop, LoopError> {
    let config = processor.config().clone();
    let period = config.working_period_ns();
    let (mut by_poll, mut by_waitset) = (0u64, 0u64);
    let stop = with_waiter(bus, &config, |waiter| {
        let mut phase = Phase::new(period);
        let mut oversleep = Oversleep::default();
        let mut backlog = true;
        loop {
            let mut polled = 0;
            if let (false, Some(due)) = (backlog, phase.next_due()) {
                let lead = (LEAD_NS + oversleep.estimate()).min(period / 2);
                let now = monotonic_ns();
                // A sample later than the window is the WaitSet's business.
                if now < due + lead {
                    let wake_at = due.saturating_sub(lead);
                    if now < wake_at {
                        if let Some(stop) = sleep(bus.node(), wake_at - now) {
                            return Ok(stop);
                        }
                        oversleep.record(monotonic_ns().saturating_sub(wake_at));
                    }
                    while polled == 0 && monotonic_ns() < due + lead {
                        polled = processor.poll_inputs(bus)?;
                        core::hint::spin_loop();
                    }
                }
            }
            let timeout = match polled {
                0 => Duration::from_nanos(period),
                _ => Duration::ZERO,
            };
            let (wake, stop) = waiter.wait(timeout)?;
            let taken = processor.cycle(bus, wake)?;
            by_poll += polled;
            by_waitset += taken;
            if let Some(stop) = stop {
                return Ok(stop);
            }
            if let Some(published) = processor.last_esg_publish_mono_ns() {
                phase.observe(published);
            }
            backlog = polled > 1 || taken > 1;
        }
    });
    tracing::info!(
        "hybrid wait: {by_poll} ESG samples taken by polling, {by_waitset} after the WaitSet"
    );
    stop
}

/// How late a sleep ends: the largest recent oversleep, forgotten by an eighth per sleep.
#[derive(Debug, Clone, Copy, Default)]
pub struct Oversleep {
    estimate_ns: u64,
}

impl Oversleep {
    /// Upper bound of a credible oversleep (beyond it the thread was preempted), ns.
    const CAP_NS: u64 = 2_000_000;

    /// A sleep ended `late_ns` after its target.
    pub fn record(&mut self, late_ns: u64) {
        let decayed = self.estimate_ns - self.estimate_ns / 8;
        self.estimate_ns = decayed.max(late_ns.min(Self::CAP_NS));
    }

    /// The current estimate, ns.
    pub fn estimate(&self) -> u64 {
        self.estimate_ns
    }
}

/// When the producer's next sample is due: the earliest projection, one period after the
/// last sample, of the last [`WINDOW`] publication times onto the period grid. A late sample
/// does not delay the expectation for the next one (producers pace on absolute deadlines);
/// a lasting shift of the producer's phase is followed after [`WINDOW`] samples.
///
/// ```
/// use ssgc_service::shell::wait_hybrid::Phase;
///
/// let mut phase = Phase::new(10_000_000);
/// phase.observe(1_000_000_000);
/// phase.observe(1_012_000_000); // 2 ms late
/// assert_eq!(phase.next_due(), Some(1_020_000_000)); // on the grid, not 10 ms after it
/// ```
#[derive(Debug, Clone)]
pub struct Phase {
    period: u64,
    published: [u64; WINDOW],
    seen: usize,
}

impl Phase {
    /// A phase for samples every `period` ns.
    pub fn new(period: u64) -> Self {
        Self {
            period: period.max(1),
            published: [0; WINDOW],
            seen: 0,
        }
    }

    /// A sample published at `published_ns` (monotonic); the same one again is ignored.
    pub fn observe(&mut self, published_ns: u64) {
        if self.seen > 0 && self.published[(self.seen - 1) % WINDOW] == published_ns {
            return;
        }
        self.published[self.seen % WINDOW] = published_ns;
        self.seen += 1;
    }

    /// When the sample after the last one is due, if a sample was seen.
    pub fn next_due(&self) -> Option<u64> {
        let last = *self.published.get((self.seen.checked_sub(1)?) % WINDOW)?;
        let periods = |p: u64| (last.saturating_sub(p) + self.period / 2) / self.period + 1;
        self.published[..self.seen.min(WINDOW)]
            .iter()
            .map(|&p| p + periods(p) * self.period)
            .min()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn late_samples_do_not_shift_the_grid_and_a_lasting_shift_is_followed() {
        let ms = 1_000_000;
        let mut p = Phase::new(10 * ms);
        assert_eq!(p.next_due(), None);
        p.observe(1_000 * ms);
        assert_eq!(p.next_due(), Some(1_010 * ms));
        p.observe(1_009 * ms); // 1 ms early: the grid moves at once
        assert_eq!(p.next_due(), Some(1_019 * ms));
        p.observe(1_021 * ms); // 2 ms late: it does not
        assert_eq!(p.next_due(), Some(1_029 * ms));
        p.observe(1_021 * ms); // the same sample again: nothing changes
        assert_eq!(p.next_due(), Some(1_029 * ms));
        for k in 0..WINDOW as u64 {
            p.observe(1_032 * ms + k * 10 * ms); // the producer now runs 3 ms later
        }
        assert_eq!(p.next_due(), Some(1_032 * ms + WINDOW as u64 * 10 * ms));
    }

    #[test]
    fn the_oversleep_estimate_takes_the_peaks_and_decays() {
        let mut o = Oversleep::default();
        o.record(160_000);
        o.record(100_000);
        assert_eq!(o.estimate(), 140_000);
        o.record(50_000_000); // a preemption, not an oversleep
        assert_eq!(o.estimate(), Oversleep::CAP_NS);
    }
}
