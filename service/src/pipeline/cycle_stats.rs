//! Cycle-time statistics without allocation: a fixed log-linear histogram (HDR-like, 1/16
//! octave resolution, ≤ 4.4 % quantile error) from 16 ns to ~68 s.

/// Sub-buckets per power of two.
const SUB: usize = 16;
/// Powers of two covered above 16 ns.
const OCTAVES: usize = 32;
const BUCKETS: usize = SUB * OCTAVES + SUB;

/// A histogram of durations in nanoseconds.
#[derive(Clone)]
pub struct CycleStats {
    counts: [u64; BUCKETS],
    total: u64,
    max_ns: u64,
}

impl Default for CycleStats {
    fn default() -> Self {
        Self {
            counts: [0; BUCKETS],
            total: 0,
            max_ns: 0,
        }
    }
}

impl core::fmt::Debug for CycleStats {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "CycleStats(n={}, p50={}ns, p99={}ns, max={}ns)",
            self.total,
            self.quantile_ns(0.5),
            self.quantile_ns(0.99),
            self.max_ns
        )
    }
}

fn bucket_of(ns: u64) -> usize {
    if ns < SUB as u64 {
        return ns as usize;
    }
    let octave = 63 - ns.leading_zeros() as usize; // ≥ 4
    let sub = ((ns >> (octave - 4)) & (SUB as u64 - 1)) as usize;
    ((octave - 3) * SUB + sub).min(BUCKETS - 1)
}

fn bucket_upper(b: usize) -> u64 {
    if b < SUB {
        return b as u64;
    }
    let octave = b / SUB + 3;
    let sub = (b % SUB) as u64;
    ((SUB as u64 + sub + 1) << (octave - 4)) - 1
}

impl CycleStats {
    /// Records one duration.
    pub fn record(&mut self, ns: u64) {
        self.counts[bucket_of(ns)] += 1;
        self.total += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// Number of recorded durations.
    pub fn count(&self) -> u64 {
        self.total
    }

    /// Largest recorded duration.
    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }

    /// Upper bound of the bucket holding quantile `q` (0 when empty).
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.total == 0 {
            return 0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.total as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (b, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return bucket_upper(b).min(self.max_ns);
            }
        }
        self.max_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_within_the_bucket_resolution() {
        let mut s = CycleStats::default();
        for ns in 1..=10_000u64 {
            s.record(ns);
        }
        for (q, want) in [(0.5, 5_000.0), (0.99, 9_900.0)] {
            let got = s.quantile_ns(q) as f64;
            assert!((got - want).abs() / want < 0.07, "q{q}: {got} vs {want}");
        }
        assert_eq!(s.max_ns(), 10_000);
        assert_eq!(s.count(), 10_000);
        for ns in [0u64, 15, 16, 17, 1000, 1 << 40, u64::MAX] {
            let b = bucket_of(ns);
            assert!(b < BUCKETS);
            if ns < (1 << 36) {
                assert!(bucket_upper(b) >= ns, "{ns}");
            }
        }
    }
}
