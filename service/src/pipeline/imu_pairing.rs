//! IMU samples held until the ESG step of the same time of validity.
//!
//! The simulator publishes both at the working rate with the same `t_ns`, the IMU sample first.
//! The shell takes `ssgc/imu` right after each ESG sample, only while [`ImuPairing::wants`]
//! says the newest held sample is older than that ESG sample (and never more than
//! [`CAPACITY`] ahead), so the queue holds about one sample and the pairing does not depend
//! on how far ahead the shell reads. At each accepted ESG step of time t the pipeline takes
//! out every held sample with `t_ns` ≤ t, in order, for the vertical:
//!
//! | case | what happens |
//! |---|---|
//! | IMU of `t_ns` = t held | paired: the vertical has the sample of this step |
//! | IMU older than t (its ESG sample missed or rejected) | given to the vertical, counted `imu_unpaired` |
//! | no IMU of t (missed, late, in an outage), the IMU stream having begun at or before t | the step uses the last vertical: `IMU_STALE`, counted `esg_without_imu` |
//! | IMU newer than t (ESG late) | kept for its own step |
//! | queue full (no ESG step for long) | the oldest goes to the vertical at once, counted `imu_unpaired` |
//!
//! So no case waits: an ESG step never waits for an IMU sample, and an IMU sample never
//! waits for more than [`CAPACITY`] samples. Fixed capacity, no allocation.
//!
//! ```
//! use esg_model::frames::Vec3;
//! use ssgc_service::core::inputs::ImuInput;
//! use ssgc_service::pipeline::imu_pairing::ImuPairing;
//!
//! let imu = |t_ns| ImuInput {
//!     t_ns,
//!     interval_ns: 10,
//!     delta_theta: Vec3::from_array([0.0; 3]),
//!     delta_v: Vec3::from_array([0.0; 3]),
//! };
//! let mut q = ImuPairing::default();
//! assert!(q.wants(100));
//! assert!(q.push(imu(100)).is_none());
//! assert!(!q.wants(100)); // the sample of t = 100 is here: read no further
//! assert!(q.push(imu(110)).is_none());
//! assert_eq!(q.pop_at_or_before(100).map(|i| i.t_ns), Some(100));
//! assert!(q.pop_at_or_before(100).is_none()); // 110 waits for its step
//! assert_eq!(q.len(), 1);
//! ```

use crate::core::inputs::ImuInput;

/// Samples held at most.
pub const CAPACITY: usize = 16;

/// A FIFO of IMU samples in arrival order.
#[derive(Debug, Clone, Default)]
pub struct ImuPairing {
    items: [Option<ImuInput>; CAPACITY],
    head: usize,
    len: usize,
}

impl ImuPairing {
    /// True while the shell should read another IMU sample for the ESG step of `t_ns`: the
    /// queue has room and holds nothing at or after `t_ns`.
    #[inline]
    pub fn wants(&self, t_ns: u64) -> bool {
        self.len < CAPACITY && self.newest().is_none_or(|n| n.t_ns < t_ns)
    }

    /// Appends `imu`; when full, the oldest sample is taken out and returned (for the
    /// vertical, unpaired).
    pub fn push(&mut self, imu: ImuInput) -> Option<ImuInput> {
        let evicted = if self.len == CAPACITY {
            self.pop()
        } else {
            None
        };
        self.items[(self.head + self.len) % CAPACITY] = Some(imu);
        self.len += 1;
        evicted
    }

    /// The oldest sample if its `t_ns` is at or before `t_ns`.
    #[inline]
    pub fn pop_at_or_before(&mut self, t_ns: u64) -> Option<ImuInput> {
        match self.items[self.head] {
            Some(imu) if self.len > 0 && imu.t_ns <= t_ns => self.pop(),
            _ => None,
        }
    }

    /// Takes out the oldest sample, if any.
    pub fn pop(&mut self) -> Option<ImuInput> {
        if self.len == 0 {
            return None;
        }
        let imu = self.items[self.head].take();
        self.head = (self.head + 1) % CAPACITY;
        self.len -= 1;
        imu
    }

    /// The newest sample held.
    pub fn newest(&self) -> Option<&ImuInput> {
        match self.len {
            0 => None,
            n => self.items[(self.head + n - 1) % CAPACITY].as_ref(),
        }
    }

    /// Samples held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Nothing held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use esg_model::frames::Vec3;

    fn imu(t_ns: u64) -> ImuInput {
        ImuInput {
            t_ns,
            interval_ns: 10,
            delta_theta: Vec3::from_array([t_ns as f64, 0.0, 0.0]),
            delta_v: Vec3::from_array([0.0; 3]),
        }
    }

    #[test]
    fn pairs_by_time_of_validity_in_order() {
        let mut q = ImuPairing::default();
        // ESG of t = 30 late: 10 and 20 (their ESG missed) come out before 30, 40 stays.
        for t in [10, 20, 30, 40] {
            assert!(q.push(imu(t)).is_none());
        }
        let out: Vec<u64> = core::iter::from_fn(|| q.pop_at_or_before(30))
            .map(|i| i.t_ns)
            .collect();
        assert_eq!(out, [10, 20, 30]);
        assert_eq!(q.newest().map(|i| i.t_ns), Some(40));
        assert!(!q.wants(40) && q.wants(50));
        // An ESG step with no IMU of its time takes nothing newer.
        assert!(q.pop_at_or_before(35).is_none());
        assert_eq!(q.len(), 1);
    }

    #[test]
    fn full_queue_evicts_the_oldest_and_stops_wanting() {
        let mut q = ImuPairing::default();
        for t in 0..CAPACITY as u64 {
            assert!(q.push(imu(t)).is_none());
        }
        assert!(!q.wants(u64::MAX)); // full: the shell stops reading
        assert_eq!(q.push(imu(100)).map(|i| i.t_ns), Some(0));
        assert_eq!(q.len(), CAPACITY);
        assert_eq!(q.pop().map(|i| i.t_ns), Some(1));
        while q.pop().is_some() {}
        assert!(q.is_empty() && q.newest().is_none() && q.wants(0));
    }
}
