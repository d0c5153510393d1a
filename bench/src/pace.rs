//! Absolute-deadline sleeping for the bench's publisher: `clock_nanosleep(TIMER_ABSTIME)` to
//! shortly before the deadline, the rest polled by the caller (like the simulator's pacer).

use bus_schema::{monotonic_ns, sleep_until_monotonic_ns};

/// Sleeps until `wake_ns` (CLOCK_MONOTONIC) unless it has passed; an EINTR sleeps again.
pub fn sleep_until(wake_ns: u64) {
    while monotonic_ns() < wake_ns {
        sleep_until_monotonic_ns(wake_ns);
    }
}
