//! Real-time pacing against CLOCK_MONOTONIC with absolute deadlines: step k is due at
//! `start + k · period / speed`, computed from k, never by adding up sleeps, so sleep errors
//! do not accumulate (no drift over hours). A late step is sent at once; later steps keep their
//! own deadlines, so the schedule catches up.
//!
//! ```ignore
//! let pacer = Pacer::new(10_000_000, 1.0); // 100 Hz, real time
//! for k in 0..100 {
//!     pacer.sleep_until(pacer.deadline_ns(k), &stop);
//!     // publish step k
//! }
//! ```

use std::sync::atomic::{AtomicBool, Ordering};

use bus_schema::monotonic_ns;

/// The last stretch before a deadline is spun instead of slept: a sleeping thread wakes up
/// late by the timer slack (50 µs by default) plus the wake-up latency (about 110 µs median on
/// the 2-vCPU VM of the measurements). At most a tenth of the period is spun, so that a fast
/// `--speed N` does not turn into a busy loop.
const SPIN_NS: u64 = 200_000;

/// The schedule of a paced run.
#[derive(Debug, Clone, Copy)]
pub struct Pacer {
    start_ns: u64,
    /// Wall-clock period of one working step, ns (fractional at odd speed factors).
    period_ns: f64,
    /// How long before a deadline sleeping ends and spinning starts.
    spin_ns: u64,
    /// Speed factor (1 = real time).
    speed: f64,
}

impl Pacer {
    /// A schedule starting now, one step every `working_period_ns / speed` ns.
    pub fn new(working_period_ns: u64, speed: f64) -> Self {
        let period_ns = working_period_ns as f64 / speed;
        Self {
            start_ns: monotonic_ns(),
            period_ns,
            spin_ns: SPIN_NS.min((period_ns / 10.0) as u64),
            speed,
        }
    }

    /// Wall-clock period of one step, ns.
    pub fn period_ns(&self) -> f64 {
        self.period_ns
    }

    /// CLOCK_MONOTONIC at which step `k` is due (exact in f64 for k · period < 2^53 ns, about
    /// 100 days of wall time).
    pub fn deadline_ns(&self, k: u64) -> u64 {
        self.start_ns + (k as f64 * self.period_ns).round() as u64
    }

    /// CLOCK_MONOTONIC at which a sample `offset_ns` of sample time after the first one is due
    /// (a replay, whose samples need not be evenly spaced).
    pub fn deadline_at_offset_ns(&self, offset_ns: u64) -> u64 {
        self.start_ns + (offset_ns as f64 / self.speed).round() as u64
    }

    /// Sleeps until `deadline_ns` (clock_nanosleep with TIMER_ABSTIME to [`SPIN_NS`] before
    /// it, then spins). Returns early when `stop` is set (a signal interrupts the sleep).
    pub fn sleep_until(&self, deadline_ns: u64, stop: &AtomicBool) {
        let wake_ns = deadline_ns.saturating_sub(self.spin_ns);
        while monotonic_ns() < wake_ns {
            if stop.load(Ordering::Relaxed) {
                return;
            }
            // EINTR loops back to the stop check.
            bus_schema::sleep_until_monotonic_ns(wake_ns);
        }
        while monotonic_ns() < deadline_ns {
            if stop.load(Ordering::Relaxed) {
                return;
            }
            core::hint::spin_loop();
        }
    }
}

/// How late publications were against their deadlines (allocation-free).
#[derive(Debug, Clone, Copy, Default)]
pub struct Lateness {
    count: u64,
    sum_ns: u128,
    max_ns: u64,
    /// Publications more than one working period late.
    over_one_period: u64,
}

impl Lateness {
    /// Records a publication at `published_ns` due at `deadline_ns` (early counts as 0).
    pub fn record(&mut self, published_ns: u64, deadline_ns: u64, period_ns: f64) {
        let late = published_ns.saturating_sub(deadline_ns);
        self.count += 1;
        self.sum_ns += u128::from(late);
        self.max_ns = self.max_ns.max(late);
        if late as f64 > period_ns {
            self.over_one_period += 1;
        }
    }

    /// Mean lateness, µs.
    pub fn mean_us(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum_ns as f64 / self.count as f64 / 1e3
        }
    }

    /// Worst lateness, µs.
    pub fn max_us(&self) -> f64 {
        self.max_ns as f64 / 1e3
    }

    /// Publications more than one period late.
    pub fn over_one_period(&self) -> u64 {
        self.over_one_period
    }
}

#[cfg(test)]
mod tests {
    const NS_PER_S: u64 = 1_000_000_000;
    use super::*;

    #[test]
    fn deadlines_are_absolute_and_do_not_drift() {
        let pacer = Pacer {
            start_ns: 5,
            period_ns: 10_000_000.0 / 3.0,
            spin_ns: 0,
            speed: 3.0,
        };
        assert_eq!(pacer.deadline_ns(0), 5);
        assert_eq!(pacer.deadline_ns(3), 5 + 10_000_000);
        // 90 h at 100 Hz and speed 3: still exact to the nanosecond.
        let k = 90 * 3600 * 100 * 3;
        assert_eq!(pacer.deadline_ns(k), 5 + 90 * 3600 * NS_PER_S);
        assert_eq!(pacer.deadline_at_offset_ns(3 * NS_PER_S), 5 + NS_PER_S);
    }

    #[test]
    fn sleeping_reaches_the_deadline_and_a_stop_cuts_it_short() {
        let pacer = Pacer::new(10_000_000, 1.0);
        let stop = AtomicBool::new(false);
        let deadline = pacer.deadline_ns(2);
        pacer.sleep_until(deadline, &stop);
        assert!(monotonic_ns() >= deadline);
        stop.store(true, Ordering::Relaxed);
        let before = monotonic_ns();
        pacer.sleep_until(before + NS_PER_S, &stop);
        assert!(monotonic_ns() - before < NS_PER_S / 10);
    }

    #[test]
    fn lateness_keeps_mean_max_and_count_of_late_steps() {
        let mut l = Lateness::default();
        l.record(100, 200, 1000.0); // early
        l.record(1200, 1000, 1000.0);
        l.record(3500, 2000, 1000.0);
        assert_eq!(l.max_us(), 1.5);
        assert!((l.mean_us() - 1.7 / 3.0).abs() < 1e-12);
        assert_eq!(l.over_one_period(), 1);
    }
}
