//! `runtime.wait_strategy = "hybrid"`: for a producer at the known working rate. The loop
//! locks onto the producer's period ([`Phase`], from the samples' `publish_mono_ns`, the
//! producer's CLOCK_MONOTONIC on this host), sleeps **in the WaitSet** until a lead before the
//! next sample is due, polls the subscriber until the same lead after, then falls back to the
//! WaitSet of the event strategy with a timeout of one period (zero when the poll found the
//! sample: the WaitSet still drains the listeners, keeps its deadlines and reports the status
//! period).
//!
//! Sleeping in the WaitSet (not `Node::wait`) means that whatever comes during the sleep wakes
//! the loop at once: a sample earlier than predicted (a producer faster than the working rate,
//! `--speed max`), the aiding, a control request, the status period, a deadline or a signal.
//! An ESG sample taken on such a wake-up is processed as in the event strategy. A backlog (more
//! than one sample at once) or a sample later than the window skips the sleep.
//!
//! The lead is [`LEAD_NS`] plus the recent oversleep of the machine ([`Oversleep`]): a VM
//! wakes a sleeper 50–300 µs late, bare metal tens of µs. The poll per sample lasts about the
//! lead, so at 100 Hz the strategy costs roughly lead / period of a core (2–5 %).
//!
//! Before polling, the loop runs a throw-away step on a copy of the core
//! ([`Processor::warm_up`], see [`crate::pipeline::Pipeline::warm_up`]): the real step then finds its code and data in the caches.
//!
//! Latency close to the busy strategy's at a few per cent of a core while the producer keeps
//! its rate; otherwise it behaves as the event strategy, and while the poll keeps missing the
//! samples (a machine whose CPUs are taken preempts it) it waits as the event strategy does,
//! at the event strategy's CPU ([`LockIn`]).
//!
//! The WaitSet's timeout has millisecond resolution (epoll, rounded up): the loop sleeps
//! there for the whole milliseconds before the wake-up time and the rest in `clock_nanosleep`.
//! Before, the rounding put every wake-up up to 1 ms late at the same phase of every period,
//! after the sample, whose event then woke the loop: the strategy never polled (`ssgc-bench
//! latency` prints where the samples were taken).

use core::time::Duration;

use bus_schema::monotonic_ns;

use crate::shell::bus::Bus;
use crate::shell::processor::Processor;
use crate::shell::wait::{LoopError, Stop};
use crate::shell::wait_event::with_waiter;

/// Wake up this long (plus the oversleep estimate) before the next sample is due, and poll
/// until this long after, ns. Every 50 µs of it costs 0.5 % of a core at 100 Hz; at 150 µs
/// the strategy spent 5.4 %, at 100 µs 4.3 %, with the same share taken by polling.
pub const LEAD_NS: u64 = 100_000;

/// A millisecond, ns: the resolution of the WaitSet's timeout.
const MS: u64 = 1_000_000;

/// Publications the phase is estimated from.
const WINDOW: usize = 8;

/// Runs cycles until a stop signal.
pub fn run(bus: &Bus, processor: &mut Processor) -> Result<Stop, LoopError> {
    let config = processor.config().clone();
    let period = config.working_period_ns();
    let (mut by_poll, mut by_sleep, mut by_waitset) = (0u64, 0u64, 0u64);
    tighten_timer_slack();
    let stop = with_waiter(bus, &config, |waiter| {
        let mut phase = Phase::new(period);
        let mut oversleep = Oversleep::default();
        let mut backlog = true;
        let mut lock = LockIn::default();
        loop {
            let mut polled = 0;
            let due = (!backlog && lock.wants_poll())
                .then(|| phase.next_due())
                .flatten();
            let tried = due.is_some();
            if let Some(due) = due {
                let lead = (LEAD_NS + oversleep.estimate()).min(period / 2);
                let wake_at = due.saturating_sub(lead);
                let mut now = monotonic_ns();
                // Sleep in the WaitSet: anything that comes before `wake_at` is handled now.
                // A wake-up for something else than an ESG sample sleeps again. Its timeout
                // has millisecond resolution, rounded up (epoll), which would put the wake-up
                // up to 1 ms late, at the same phase every period: only whole milliseconds
                // there, the rest by a precise sleep.
                let mut taken = 0;
                while taken == 0 && now < wake_at {
                    let whole_ms = (wake_at - now) / MS * MS;
                    if whole_ms == 0 {
                        bus_schema::sleep_until_monotonic_ns(wake_at);
                        now = monotonic_ns();
                        oversleep.record(now.saturating_sub(wake_at));
                        break;
                    }
                    let (wake, stop) = waiter.wait(Duration::from_nanos(whole_ms))?;
                    taken = processor.cycle(bus, wake)?;
                    if let Some(stop) = stop {
                        return Ok(stop);
                    }
                    now = monotonic_ns();
                    // Woken at or after `wake_at`: the timer's lateness, whether or not the
                    // sample came meanwhile (a late wake-up that finds it must widen the lead).
                    if now >= wake_at {
                        oversleep.record(now - wake_at);
                    }
                }
                if taken > 0 {
                    by_sleep += taken;
                    lock.record(false);
                    observe(processor, &mut phase);
                    backlog = taken > 1;
                    continue;
                }
                // Warm the caches with a throw-away step (a CPU that slept comes back cold),
                // then poll the window around the predicted time; a sample later than the
                // window is the WaitSet's business.
                processor.warm_up();
                while polled == 0 && monotonic_ns() < due + lead {
                    polled = processor.poll_inputs(bus)?;
                    core::hint::spin_loop();
                }
            }
            let timeout = match polled == 0 && !processor.backlogged() {
                true => Duration::from_nanos(period),
                false => Duration::ZERO,
            };
            let (wake, stop) = waiter.wait(timeout)?;
            let taken = processor.cycle(bus, wake)?;
            by_poll += polled;
            by_waitset += taken;
            match (tried, polled + taken > 0) {
                (true, true) => lock.record(polled > 0),
                (false, true) => lock.skip(),
                (_, false) => {}
            }
            if let Some(stop) = stop {
                return Ok(stop);
            }
            observe(processor, &mut phase);
            backlog = polled > 1 || taken > 1;
        }
    });
    tracing::info!(
        "hybrid wait: ESG samples taken {by_poll} by polling, {by_sleep} on waking from the \
         sleep, {by_waitset} after the WaitSet"
    );
    stop
}

/// A timer slack of 1 ns for this thread: the default 50 µs would add to every sleep's
/// lateness and so to the lead.
fn tighten_timer_slack() {
    // SAFETY: prctl(PR_SET_TIMERSLACK) takes an integer and touches no memory of ours.
    let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong) };
    if rc != 0 {
        tracing::debug!(
            "hybrid wait: timer slack unchanged: {}",
            std::io::Error::last_os_error()
        );
    }
}

/// The last accepted sample's publication time into the phase.
fn observe(processor: &Processor, phase: &mut Phase) {
    if let Some(published) = processor.last_esg_publish_mono_ns() {
        phase.observe(published);
    }
}

/// Whether the poll pays: of the last 16 samples the loop tried to poll for, how many the
/// poll took. While fewer than a quarter, the loop waits as the event strategy does (no sleep
/// to a lead, no poll: on a machine whose CPUs are taken the poll is preempted and misses the
/// sample anyway), and tries the poll again on every [`LockIn::PROBE_EVERY`]-th sample; one
/// sample taken by such a probe locks in again.
///
/// A quarter, not a half: on an idle VM the poll takes 90 % of the samples but misses them in
/// bursts (the hypervisor takes a CPU for 1–100 ms, `ssgc-bench stalls`), and at a half such a
/// burst dropped the loop out of the poll for most of the run. Under load the poll takes a
/// few per cent, well below either threshold.
///
/// ```
/// use ssgc_service::shell::wait_hybrid::LockIn;
///
/// let mut lock = LockIn::default();
/// assert!(lock.wants_poll());
/// for _ in 0..12 {
///     lock.record(false); // the sample came after the poll window
/// }
/// assert!(lock.wants_poll()); // 4 of the last 16: still polling
/// lock.record(false);
/// assert!(!lock.wants_poll()); // 3 of the last 16: wait for the event
/// for _ in 0..LockIn::PROBE_EVERY {
///     lock.skip();
/// }
/// assert!(lock.wants_poll()); // a probe
/// lock.record(true);
/// assert!(lock.wants_poll()); // locked in again
/// ```
#[derive(Debug, Clone, Copy)]
pub struct LockIn {
    /// One bit per sample tried, newest lowest: 1 = taken by the poll.
    hits: u16,
    /// Samples taken without trying since the last try.
    skipped: u32,
}

impl Default for LockIn {
    /// Locked in: the first samples are tried.
    fn default() -> Self {
        Self {
            hits: u16::MAX,
            skipped: 0,
        }
    }
}

impl LockIn {
    /// Samples between two probes while not locked in.
    pub const PROBE_EVERY: u32 = 8;

    fn locked(&self) -> bool {
        self.hits.count_ones() >= 4
    }

    /// Whether to sleep to the lead and poll for the next sample.
    pub fn wants_poll(&self) -> bool {
        self.locked() || self.skipped >= Self::PROBE_EVERY
    }

    /// A sample the loop tried to poll for: taken by the poll or not.
    pub fn record(&mut self, by_poll: bool) {
        self.hits = if by_poll && !self.locked() {
            u16::MAX
        } else {
            (self.hits << 1) | u16::from(by_poll)
        };
        self.skipped = 0;
    }

    /// A sample taken without trying.
    pub fn skip(&mut self) {
        self.skipped = self.skipped.saturating_add(1);
    }
}

/// How late a sleep ends: the largest recent oversleep, forgotten by a quarter per sleep, at
/// most 0.3 ms. The lead is paid in spinning at every sample, so it follows the usual
/// lateness, not the VM's worst: a wake-up later than the lead finds the sample waiting and
/// costs only the excess (on this VM a 100 Hz sleep wakes p50 150 µs, p90 0.3–4 ms late;
/// with an eighth and 0.5 ms the hybrid spent 6 % of a core, with these 4.7 %).
#[derive(Debug, Clone, Copy, Default)]
pub struct Oversleep {
    estimate_ns: u64,
}

impl Oversleep {
    /// Upper bound of a credible oversleep (beyond it the thread was preempted), ns.
    const CAP_NS: u64 = 300_000;

    /// A sleep ended `late_ns` after its target.
    pub fn record(&mut self, late_ns: u64) {
        let decayed = self.estimate_ns - self.estimate_ns / 4;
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
        assert_eq!(o.estimate(), 120_000);
        o.record(50_000_000); // a preemption, not an oversleep
        assert_eq!(o.estimate(), Oversleep::CAP_NS);
    }
}
