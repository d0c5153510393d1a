//! Sequence and time order of one stream: duplicates, reordering and gaps.
//!
//! One tracker per subscribed topic. Feed it only samples that passed `validate()`; a rejected
//! sample leaves the tracker unchanged. A publisher that restarts begins a new sequence: call
//! [`SequenceTracker::reset`] when the sample header's publisher id changes, otherwise every
//! sample of the new publisher is a `DuplicateSeq` until it passes the old one.
//!
//! ```
//! use bus_schema::{SequenceTracker, ValidationError};
//!
//! let mut tracker = SequenceTracker::new();
//! assert_eq!(tracker.check(10, 1_000), Ok(0)); // the first sample starts the stream
//! assert_eq!(tracker.check(13, 4_000), Ok(2)); // seq 11 and 12 were missed
//! assert!(matches!(tracker.check(13, 5_000), Err(ValidationError::DuplicateSeq { .. })));
//! assert!(matches!(tracker.check(14, 4_000), Err(ValidationError::TimeBackwards { .. })));
//! ```

use crate::validate::ValidationError;

/// Number of samples missed between two accepted ones.
pub type Gap = u64;

/// Last accepted `seq` and `t_ns` of one stream. Allocation-free, `Copy`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SequenceTracker {
    last: Option<(u64, u64)>,
}

impl SequenceTracker {
    /// A tracker that accepts any first sample.
    pub const fn new() -> Self {
        Self { last: None }
    }

    /// Accepts the sample if `seq` and `t_ns` both increase, returning how many samples were
    /// missed since the last accepted one (0 for the first).
    pub fn check(&mut self, seq: u64, t_ns: u64) -> Result<Gap, ValidationError> {
        let gap = match self.last {
            None => 0,
            Some((last_seq, last_t_ns)) => {
                if seq <= last_seq {
                    return Err(ValidationError::DuplicateSeq { seq, last_seq });
                }
                if t_ns <= last_t_ns {
                    return Err(ValidationError::TimeBackwards { t_ns, last_t_ns });
                }
                seq - last_seq - 1
            }
        };
        self.last = Some((seq, t_ns));
        Ok(gap)
    }

    /// Forgets the stream: the next sample is accepted as a first one.
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// The last accepted `seq`, if any.
    pub fn last_seq(&self) -> Option<u64> {
        self.last.map(|(seq, _)| seq)
    }

    /// The last accepted `t_ns`, if any.
    pub fn last_t_ns(&self) -> Option<u64> {
        self.last.map(|(_, t)| t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejections_leave_the_state_unchanged() {
        let mut t = SequenceTracker::new();
        assert_eq!(t.check(0, 10), Ok(0));
        assert_eq!(t.check(1, 20), Ok(0));
        assert_eq!(
            t.check(0, 30),
            Err(ValidationError::DuplicateSeq {
                seq: 0,
                last_seq: 1
            })
        );
        assert_eq!(
            t.check(2, 20),
            Err(ValidationError::TimeBackwards {
                t_ns: 20,
                last_t_ns: 20
            })
        );
        assert_eq!(t.last_seq(), Some(1));
        assert_eq!(t.check(5, 60), Ok(3));
        t.reset();
        assert_eq!(t.check(0, 1), Ok(0));
        assert_eq!(t.last_t_ns(), Some(1));
    }
}
