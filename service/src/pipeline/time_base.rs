//! The ESG producer's clock as the service follows it: order checks, and the jumps of a
//! restarted producer or a stepped clock (docs/reliability.md, "Peer faults").
//!
//! - In order (`seq` and `t_ns` increase): accepted; a `seq` gap counts missed samples. A
//!   forward jump of `t_ns` is accepted as it is (the core bridges it by prediction); it is
//!   reported as a jump when `seq` says fewer samples were sent than the time gap implies.
//! - A **new publisher** (the simulator restarted): its first sample is accepted whatever its
//!   time; a time behind the last sample is a backward jump.
//! - The **same publisher** going back in time: rejected (`time_backwards`, counted) until
//!   `resync_samples` consecutive samples (`seq` +1 each, `t_ns` increasing) agree on the new
//!   time base; the last of them is accepted as a backward jump. One stray stamp therefore
//!   never moves the time base, and a real step of the clock costs `resync_samples` samples.
//! - A repeated or old `seq` is rejected (`duplicate_seq`) as before.
//!
//! ```
//! use ssgc_service::pipeline::time_base::{TimeBase, Verdict};
//!
//! let period = 10_000_000;
//! let mut tb = TimeBase::new(period, 3);
//! assert_eq!(tb.check(0, 1_000 * period, false), Ok(Verdict::InOrder { missed: 0, jump_ns: 0 }));
//! assert_eq!(tb.check(1, 1_001 * period, false), Ok(Verdict::InOrder { missed: 0, jump_ns: 0 }));
//! // The clock steps back by 500 periods: two rejections, then the new base is taken.
//! assert!(tb.check(2, 502 * period, false).is_err());
//! assert!(tb.check(3, 503 * period, false).is_err());
//! assert_eq!(tb.check(4, 504 * period, false), Ok(Verdict::Jump { missed: 0, jump_ns: -497 * period as i64 }));
//! ```

use bus_schema::{SequenceTracker, ValidationError};

/// What to do with a sample that passed the order checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// In order. `missed`: samples lost before it (gap in `seq`); `jump_ns`: how much later
    /// than `seq` implies it is (0 within two working periods).
    InOrder {
        /// Samples missed.
        missed: u64,
        /// Forward jump of the clock beyond the samples missed, ns.
        jump_ns: i64,
    },
    /// A new time base starts here, behind the last accepted sample by `-jump_ns` (a restarted
    /// producer, or the same one whose clock stepped back).
    Jump {
        /// Samples missed (0 for a new publisher: its `seq` starts afresh).
        missed: u64,
        /// Signed change of `t_ns` from the last accepted sample, ns (≤ 0).
        jump_ns: i64,
    },
}

impl Verdict {
    /// The jump of the clock, ns (0: none).
    pub fn jump_ns(&self) -> i64 {
        match *self {
            Verdict::InOrder { jump_ns, .. } | Verdict::Jump { jump_ns, .. } => jump_ns,
        }
    }
}

/// Samples behind the time base that agree among themselves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Candidate {
    seq: u64,
    t_ns: u64,
    count: u32,
}

/// The order state of the ESG stream. Allocation-free, `Copy`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TimeBase {
    tracker: SequenceTracker,
    period_ns: u64,
    resync_samples: u32,
    candidate: Option<Candidate>,
    /// The publisher changed and none of its samples was accepted yet.
    new_publisher: bool,
}

impl TimeBase {
    /// A time base for a stream of working period `period_ns`; a backward step of the same
    /// publisher is taken after `resync_samples` (≥ 1) consistent samples.
    pub fn new(period_ns: u64, resync_samples: u32) -> Self {
        Self {
            tracker: SequenceTracker::new(),
            period_ns,
            resync_samples: resync_samples.max(1),
            candidate: None,
            new_publisher: false,
        }
    }

    /// Checks the sample `seq`, `t_ns`; `new_publisher` when it comes from another publisher
    /// than the last one.
    pub fn check(
        &mut self,
        seq: u64,
        t_ns: u64,
        new_publisher: bool,
    ) -> Result<Verdict, ValidationError> {
        // Remembered until one of its samples is accepted (its first may fail validation).
        self.new_publisher |= new_publisher;
        let Some((last_seq, last_t_ns)) = self.tracker.last_seq().zip(self.tracker.last_t_ns())
        else {
            self.tracker.check(seq, t_ns)?;
            return Ok(Verdict::InOrder {
                missed: 0,
                jump_ns: 0,
            });
        };
        let signed = t_ns as i128 - last_t_ns as i128;
        let signed_ns = signed.clamp(i64::MIN as i128, i64::MAX as i128) as i64;
        if self.new_publisher {
            self.new_publisher = false;
            self.candidate = None;
            self.tracker.reset();
            self.tracker.check(seq, t_ns)?;
            return Ok(if signed_ns <= 0 {
                Verdict::Jump {
                    missed: 0,
                    jump_ns: signed_ns,
                }
            } else {
                Verdict::InOrder {
                    missed: 0,
                    jump_ns: 0,
                }
            });
        }
        match self.tracker.check(seq, t_ns) {
            Ok(missed) => {
                self.candidate = None;
                let expected = (missed as i128 + 1) * self.period_ns as i128;
                let beyond = signed - expected;
                let jump_ns = if beyond > 2 * self.period_ns as i128 {
                    beyond.min(i64::MAX as i128) as i64
                } else {
                    0
                };
                Ok(Verdict::InOrder { missed, jump_ns })
            }
            Err(e @ ValidationError::TimeBackwards { .. }) => {
                let follows = self
                    .candidate
                    .filter(|c| seq == c.seq.wrapping_add(1) && t_ns > c.t_ns);
                let count = follows.map_or(1, |c| c.count + 1);
                if count < self.resync_samples {
                    self.candidate = Some(Candidate { seq, t_ns, count });
                    return Err(e);
                }
                self.candidate = None;
                self.tracker.reset();
                self.tracker.check(seq, t_ns)?;
                // The rejected candidates were received, not missed.
                let first_seq = seq.saturating_sub(u64::from(count - 1));
                Ok(Verdict::Jump {
                    missed: first_seq.saturating_sub(last_seq + 1),
                    jump_ns: signed_ns,
                })
            }
            Err(e) => Err(e),
        }
    }

    /// Forgets the stream (the next sample is accepted as a first one).
    pub fn reset(&mut self) {
        self.tracker.reset();
        self.candidate = None;
        self.new_publisher = false;
    }

    /// The last accepted `t_ns`.
    pub fn last_t_ns(&self) -> Option<u64> {
        self.tracker.last_t_ns()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = 10_000_000;
    const T0: u64 = 1_773_964_800_000_000_000;

    fn in_order(missed: u64, jump_ns: i64) -> Result<Verdict, ValidationError> {
        Ok(Verdict::InOrder { missed, jump_ns })
    }

    #[test]
    fn gaps_are_missed_samples_and_forward_steps_are_jumps() {
        let mut tb = TimeBase::new(P, 10);
        assert_eq!(tb.check(0, T0, false), in_order(0, 0));
        // Five samples lost: the time agrees with seq.
        assert_eq!(tb.check(6, T0 + 6 * P, false), in_order(5, 0));
        // Jitter within two periods is no jump.
        assert_eq!(tb.check(7, T0 + 9 * P, false), in_order(0, 0));
        // seq +1 but 2 s later: the clock stepped forward.
        assert_eq!(
            tb.check(8, T0 + 209 * P, false),
            in_order(0, 199 * P as i64)
        );
    }

    #[test]
    fn a_stray_old_stamp_is_rejected_and_changes_nothing() {
        let mut tb = TimeBase::new(P, 3);
        tb.check(0, T0, false).unwrap();
        tb.check(1, T0 + P, false).unwrap();
        assert!(matches!(
            tb.check(2, T0 - 100 * P, false),
            Err(ValidationError::TimeBackwards { .. })
        ));
        assert_eq!(tb.check(3, T0 + 3 * P, false), in_order(1, 0));
        // Non-consecutive backward samples never make a new base.
        for k in 0..10 {
            let r = tb.check(5 + 2 * k, T0 - 50 * P + k * P, false);
            assert!(r.is_err(), "{k}: {r:?}");
        }
        assert_eq!(tb.last_t_ns(), Some(T0 + 3 * P));
        assert!(matches!(
            tb.check(3, T0 + 9 * P, false),
            Err(ValidationError::DuplicateSeq { .. })
        ));
    }

    #[test]
    fn a_backward_step_is_taken_after_the_resync_samples() {
        let mut tb = TimeBase::new(P, 10);
        tb.check(0, T0, false).unwrap();
        tb.check(1, T0 + P, false).unwrap();
        let back = T0 - 200 * P;
        for k in 0..9 {
            assert!(tb.check(2 + k, back + k * P, false).is_err(), "{k}");
        }
        assert_eq!(
            tb.check(11, back + 9 * P, false),
            Ok(Verdict::Jump {
                missed: 0,
                jump_ns: (back + 9 * P) as i64 - (T0 + P) as i64
            })
        );
        assert_eq!(tb.check(12, back + 10 * P, false), in_order(0, 0));
    }

    #[test]
    fn a_new_publisher_is_taken_at_once_whatever_its_time() {
        let mut tb = TimeBase::new(P, 10);
        tb.check(500, T0 + 500 * P, false).unwrap();
        assert_eq!(
            tb.check(0, T0, true),
            Ok(Verdict::Jump {
                missed: 0,
                jump_ns: -(500 * P as i64)
            })
        );
        assert_eq!(tb.check(1, T0 + P, false), in_order(0, 0));
        // Another restart, later in time: an outage, no jump.
        assert_eq!(tb.check(0, T0 + 900 * P, true), in_order(0, 0));
        // Equal time from a new publisher is a (zero) jump, not a rejection.
        assert_eq!(
            tb.check(0, T0 + 900 * P, true),
            Ok(Verdict::Jump {
                missed: 0,
                jump_ns: 0
            })
        );
    }
}
