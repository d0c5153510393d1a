//! Outages of one input (ESG or aiding): stale once no sample arrived for its deadline,
//! counted and logged once per outage, cleared (and logged) when data returns.
//!
//! Before the first sample ever, the input is *waiting*, not stale: a service started before
//! the simulator publishes no attitude and raises no flag until the first ESG sample.
//!
//! The event-driven strategies learn of a missed deadline from the WaitSet and confirm it with
//! [`Staleness::deadline_passed`]; the busy strategy asks [`Staleness::due`] on each poll.
//!
//! ```
//! use ssgc_service::pipeline::staleness::Staleness;
//!
//! let mut esg = Staleness::new("ESG", 20_000_000);
//! assert!(!esg.deadline_passed(1_000_000_000)); // nothing ever arrived: waiting
//! esg.arrived(1_000_000_000);
//! assert!(!esg.deadline_passed(1_010_000_000));
//! assert!(esg.deadline_passed(1_020_000_000));
//! assert!(esg.deadline_passed(1_040_000_000)); // the same outage
//! assert_eq!(esg.events(), 1);
//! esg.arrived(1_050_000_000);
//! assert!(!esg.is_stale());
//! ```

/// The outage state of one input.
#[derive(Debug, Clone)]
pub struct Staleness {
    name: &'static str,
    deadline_ns: u64,
    last_arrival_ns: Option<u64>,
    stale_since_ns: Option<u64>,
    next_due_ns: Option<u64>,
    events: u64,
}

impl Staleness {
    /// `name` is for the log; `deadline_ns` the longest silence that is not an outage.
    pub fn new(name: &'static str, deadline_ns: u64) -> Self {
        Self {
            name,
            deadline_ns,
            last_arrival_ns: None,
            stale_since_ns: None,
            next_due_ns: None,
            events: 0,
        }
    }

    /// A sample arrived at `now_ns` (monotonic): ends an outage.
    #[inline]
    pub fn arrived(&mut self, now_ns: u64) {
        if let Some(since) = self.stale_since_ns.take() {
            self.log_resumed(since, now_ns);
        }
        self.last_arrival_ns = Some(now_ns);
        self.next_due_ns = Some(now_ns.saturating_add(self.deadline_ns));
    }

    #[cold]
    fn log_resumed(&self, since: u64, now_ns: u64) {
        let silent_s = now_ns.saturating_sub(since) as f64 * 1e-9;
        tracing::info!("{} data resumed after {silent_s:.3} s", self.name);
    }

    /// A deadline was reported at `now_ns`: true if the input is stale (it has been seen, and
    /// nothing arrived for about a deadline; a sample that arrived in the same wake-up wins).
    pub fn deadline_passed(&mut self, now_ns: u64) -> bool {
        let Some(last) = self.last_arrival_ns else {
            return false;
        };
        // A quarter of tolerance: a timer that fires a hair early must not cost a period.
        if now_ns.saturating_sub(last) < self.deadline_ns - self.deadline_ns / 4 {
            return false;
        }
        if self.stale_since_ns.is_none() {
            self.stale_since_ns = Some(last);
            self.events += 1;
            let silent_ms = now_ns.saturating_sub(last) as f64 * 1e-6;
            tracing::warn!("{} data stale: no sample for {silent_ms:.1} ms", self.name);
        }
        true
    }

    /// For strategies that keep their own clock: true when a deadline is due at `now_ns`
    /// (then the next one is due a deadline later, as a WaitSet re-arms).
    pub fn due(&mut self, now_ns: u64) -> bool {
        match self.next_due_ns {
            Some(due) if now_ns >= due => {
                self.next_due_ns = Some(now_ns.saturating_add(self.deadline_ns));
                true
            }
            _ => false,
        }
    }

    /// In an outage.
    pub fn is_stale(&self) -> bool {
        self.stale_since_ns.is_some()
    }

    /// At least one sample has arrived.
    pub fn seen(&self) -> bool {
        self.last_arrival_ns.is_some()
    }

    /// Monotonic time of the last arrival.
    pub fn last_arrival_ns(&self) -> Option<u64> {
        self.last_arrival_ns
    }

    /// Outages so far.
    pub fn events(&self) -> u64 {
        self.events
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn due_rearms_and_follows_arrivals() {
        let mut s = Staleness::new("aiding", 100);
        assert!(!s.due(1_000));
        s.arrived(1_000);
        assert!(!s.due(1_099));
        assert!(s.due(1_100));
        assert!(!s.due(1_150));
        assert!(s.due(1_200));
        s.arrived(1_210);
        assert!(!s.due(1_300));
        assert!(s.due(1_310));
        assert!(s.deadline_passed(1_310));
        assert!(s.is_stale() && s.seen());
        assert_eq!(s.events(), 1);
    }
}
