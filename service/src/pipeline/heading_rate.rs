//! The heading rate dψ/dt of the published attitude (for NMEA ROT): an exponential average, time
//! constant [`TAU_S`], of the differences of consecutive solved headings (wrapped to ±π) over
//! their time step.
//!
//! - Only solved headings count (`VALID` or `HEADING_DEGRADED`); a held, stale or unavailable
//!   solution publishes no rate and the next solved one starts afresh, as do a mode change and a
//!   step outside (0, [`MAX_GAP_NS`]].
//! - Until [`TAU_S`] of differences have been averaged the weight is 1/n (a plain mean), so the
//!   start carries no bias; `HEADING_RATE_VALID` is set from then on, on `VALID` solutions only.
//! - Noise: for white heading noise σψ per sample at step Δt ≪ τ the average telescopes to
//!   σ_rate ≈ σψ/τ (1 arcmin of heading noise → 1°/min with τ = 1 s), independent of the rate;
//!   a turn at constant rate is followed with a lag of τ (63 % of a rate step after τ).
//!
//! ```
//! use bus_schema::{AttitudeSolution, MODE_CORRECTION};
//! use ssgc_service::pipeline::heading_rate::HeadingRate;
//!
//! let mut rate = HeadingRate::default();
//! let mut last = AttitudeSolution::default();
//! for k in 0..200u64 {
//!     let a = AttitudeSolution {
//!         t_ns: k * 10_000_000,
//!         heading_rad: 1.0 + 0.01 * k as f64 * 0.01, // 0.01 rad/s
//!         mode: MODE_CORRECTION,
//!         flags: AttitudeSolution::VALID,
//!         ..AttitudeSolution::default()
//!     };
//!     last = rate.apply(a);
//! }
//! assert!(last.has(AttitudeSolution::HEADING_RATE_VALID));
//! assert!((last.heading_rate_rad_s - 0.01).abs() < 1e-9);
//! ```

use bus_schema::validate::MAX_ABS_HEADING_RATE_RAD_S;
use bus_schema::AttitudeSolution;
use esg_model::earth::wrap_pi;

/// Time constant of the average, s.
pub const TAU_S: f64 = 1.0;
/// Largest step between two solved headings that continues the average, ns.
pub const MAX_GAP_NS: u64 = 500_000_000;

/// The running heading-rate estimate.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct HeadingRate {
    /// The last solved heading: (t_ns, heading, mode).
    last: Option<(u64, f64, u32)>,
    /// Averaged rate, rad/s.
    rate: f64,
    /// Differences averaged since the start.
    n: u64,
    /// Time covered by them, s.
    span_s: f64,
}

impl HeadingRate {
    /// `a` with its heading rate and `HEADING_RATE_VALID` set where the rate is settled.
    pub fn apply(&mut self, mut a: AttitudeSolution) -> AttitudeSolution {
        a.flags &= !AttitudeSolution::HEADING_RATE_VALID;
        a.heading_rate_rad_s = 0.0;
        let solved = a.flags & (AttitudeSolution::VALID | AttitudeSolution::HEADING_DEGRADED) != 0
            && a.flags & (AttitudeSolution::HEADING_UNAVAILABLE | AttitudeSolution::ESG_STALE) == 0
            && a.heading_rad.is_finite();
        if !solved {
            *self = Self::default();
            return a;
        }
        let previous = self.last.replace((a.t_ns, a.heading_rad, a.mode));
        let Some((t0, h0, mode0)) = previous else {
            return a;
        };
        let dt_ns = a.t_ns.wrapping_sub(t0);
        if mode0 != a.mode || a.t_ns <= t0 || dt_ns > MAX_GAP_NS {
            self.restart(a);
            return a;
        }
        let dt = dt_ns as f64 * 1e-9;
        let difference = wrap_pi(a.heading_rad - h0) / dt;
        if difference.abs() > MAX_ABS_HEADING_RATE_RAD_S {
            self.restart(a);
            return a;
        }
        self.n += 1;
        self.span_s += dt;
        let weight = (1.0 / self.n as f64).max(dt / (TAU_S + dt));
        self.rate += weight * (difference - self.rate);
        if self.span_s >= TAU_S && a.has(AttitudeSolution::VALID) {
            a.heading_rate_rad_s = self.rate;
            a.flags |= AttitudeSolution::HEADING_RATE_VALID;
        }
        a
    }

    fn restart(&mut self, a: AttitudeSolution) {
        *self = Self {
            last: Some((a.t_ns, a.heading_rad, a.mode)),
            ..Self::default()
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus_schema::{wrap_two_pi, MODE_CALIBRATION, MODE_CORRECTION};

    const DT_NS: u64 = 10_000_000;

    fn solution(k: u64, heading: f64, flags: u32) -> AttitudeSolution {
        AttitudeSolution {
            t_ns: 1_000_000_000 + k * DT_NS,
            heading_rad: wrap_two_pi(heading),
            mode: MODE_CORRECTION,
            flags,
            ..AttitudeSolution::default()
        }
    }

    #[test]
    fn a_constant_turn_across_north_is_its_rate_after_tau() {
        let mut r = HeadingRate::default();
        let rate = -0.05; // bow to port, across 0/2π
        for k in 0..300 {
            let a = r.apply(solution(
                k,
                0.3 + rate * k as f64 * 0.01,
                AttitudeSolution::VALID,
            ));
            assert!(a.validate().is_ok());
            let settled = k as f64 * 0.01 >= TAU_S;
            assert_eq!(a.has(AttitudeSolution::HEADING_RATE_VALID), settled, "{k}");
            if settled {
                assert!((a.heading_rate_rad_s - rate).abs() < 1e-9, "{a:?}");
            }
        }
    }

    #[test]
    fn noise_at_100_hz_is_sigma_over_tau() {
        let sigma = (1.0_f64 / 60.0).to_radians(); // 1 arcmin
                                                   // xorshift64 and Box–Muller: standard normal numbers without a dependency.
        let mut state = 0x9E37_79B9_7F4A_7C15_u64;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let mut normal =
            move || (-2.0 * uniform().ln()).sqrt() * (std::f64::consts::TAU * uniform()).cos();
        let mut r = HeadingRate::default();
        let mut sum2 = 0.0;
        let mut count = 0;
        for k in 0..100_000 {
            let a = r.apply(solution(k, 2.0 + sigma * normal(), AttitudeSolution::VALID));
            if k > 1000 {
                sum2 += a.heading_rate_rad_s * a.heading_rate_rad_s;
                count += 1;
            }
        }
        let rms = (sum2 / count as f64).sqrt();
        let expected = sigma / TAU_S;
        assert!((rms / expected - 1.0).abs() < 0.1, "{rms} vs {expected}");
    }

    #[test]
    fn held_stale_mode_change_and_gaps_restart_without_a_rate() {
        let mut r = HeadingRate::default();
        for k in 0..200 {
            r.apply(solution(k, 1.0, AttitudeSolution::VALID));
        }
        let held = r.apply(solution(200, 1.0, AttitudeSolution::AIDING_STALE));
        assert!(!held.has(AttitudeSolution::HEADING_RATE_VALID));
        let after = r.apply(solution(201, 1.0, AttitudeSolution::VALID));
        assert!(!after.has(AttitudeSolution::HEADING_RATE_VALID));

        let mut r = HeadingRate::default();
        for k in 0..200 {
            r.apply(solution(k, 1.0, AttitudeSolution::VALID));
        }
        let switched = r.apply(AttitudeSolution {
            mode: MODE_CALIBRATION,
            ..solution(200, 2.0, AttitudeSolution::VALID)
        });
        assert!(!switched.has(AttitudeSolution::HEADING_RATE_VALID));
        let gap = r.apply(solution(300, 2.0, AttitudeSolution::VALID));
        assert!(!gap.has(AttitudeSolution::HEADING_RATE_VALID));

        let mut r = HeadingRate::default();
        for k in 0..200 {
            let degraded = r.apply(solution(k, 1.0, AttitudeSolution::HEADING_DEGRADED));
            assert!(!degraded.has(AttitudeSolution::HEADING_RATE_VALID));
        }
        let valid = r.apply(solution(200, 1.0, AttitudeSolution::VALID));
        assert!(valid.has(AttitudeSolution::HEADING_RATE_VALID));
    }
}
