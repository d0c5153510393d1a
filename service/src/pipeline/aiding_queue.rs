//! Aiding messages held by the pipeline until the working step they belong to.
//!
//! The core keeps one pending aiding message and applies it at the first step whose time
//! reaches the message's time of validity; a second message given before that replaces the
//! first. The shell drains `ssgc/aiding` whenever it looks at the bus, which at `--speed max`
//! can be well ahead of the ESG samples being processed, so the pipeline keeps the messages here (in
//! arrival order, fixed capacity, no allocation) and hands each to the core right before the
//! step that applies it. The core therefore sees the same sequence however far ahead the
//! shell has read: the run is deterministic.
//!
//! ```
//! use ssgc_service::core::inputs::{AidingInput, HeadingAid};
//! use ssgc_service::pipeline::aiding_queue::AidingQueue;
//!
//! let aid = |t_ns| AidingInput { t_ns, position: None, heading: HeadingAid::None, velocity: None };
//! let mut queue = AidingQueue::default();
//! assert!(queue.push(aid(100)).is_none());
//! assert!(queue.push(aid(200)).is_none());
//! assert_eq!(queue.pop_due(150).map(|a| a.t_ns), Some(100));
//! assert!(queue.pop_due(150).is_none());
//! assert_eq!(queue.len(), 1);
//! ```

use crate::core::inputs::AidingInput;

/// Messages held at most (the `ssgc/aiding` subscriber buffer is 16).
pub const CAPACITY: usize = 32;

/// A FIFO of aiding messages.
#[derive(Debug, Clone, Default)]
pub struct AidingQueue {
    items: [Option<AidingInput>; CAPACITY],
    head: usize,
    len: usize,
}

impl AidingQueue {
    /// Appends `aid`; when full, the oldest message is dropped and returned.
    pub fn push(&mut self, aid: AidingInput) -> Option<AidingInput> {
        let dropped = if self.len == CAPACITY {
            self.pop()
        } else {
            None
        };
        self.items[(self.head + self.len) % CAPACITY] = Some(aid);
        self.len += 1;
        dropped
    }

    /// The oldest message if its time of validity is at or before `t_ns`.
    pub fn pop_due(&mut self, t_ns: u64) -> Option<AidingInput> {
        match self.items[self.head] {
            Some(aid) if self.len > 0 && aid.t_ns <= t_ns => self.pop(),
            _ => None,
        }
    }

    /// Drops every message whose time of validity is after `t_ns`, keeping the order of the
    /// rest (a backward jump of the clock: those belong to the old time base).
    pub fn retain_at_or_before(&mut self, t_ns: u64) {
        let mut kept = Self::default();
        while let Some(aid) = self.pop() {
            if aid.t_ns <= t_ns {
                let _ = kept.push(aid);
            }
        }
        *self = kept;
    }

    /// Messages held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when no message is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn pop(&mut self) -> Option<AidingInput> {
        if self.len == 0 {
            return None;
        }
        let aid = self.items[self.head].take();
        self.head = (self.head + 1) % CAPACITY;
        self.len -= 1;
        aid
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::inputs::HeadingAid;

    fn aid(t_ns: u64) -> AidingInput {
        AidingInput {
            t_ns,
            position: None,
            heading: HeadingAid::None,
            velocity: None,
        }
    }

    #[test]
    fn keeps_order_and_drops_the_oldest_when_full() {
        let mut q = AidingQueue::default();
        for t in 0..CAPACITY as u64 {
            assert!(q.push(aid(t)).is_none());
        }
        assert_eq!(q.push(aid(99)).map(|a| a.t_ns), Some(0));
        assert_eq!(q.len(), CAPACITY);
        let mut seen = vec![];
        while let Some(a) = q.pop_due(u64::MAX) {
            seen.push(a.t_ns);
        }
        let mut want: Vec<u64> = (1..CAPACITY as u64).collect();
        want.push(99);
        assert_eq!(seen, want);
        assert!(q.is_empty());
        assert!(q.pop_due(u64::MAX).is_none());
    }
}
