//! Absolute-deadline sleeping for the bench's publisher: `clock_nanosleep(TIMER_ABSTIME)` to
//! shortly before the deadline, the rest polled by the caller (like the simulator's pacer).

use bus_schema::monotonic_ns;

/// Sleeps until `wake_ns` (CLOCK_MONOTONIC) unless it has passed.
pub fn sleep_until(wake_ns: u64) {
    while monotonic_ns() < wake_ns {
        let ts = libc::timespec {
            tv_sec: (wake_ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (wake_ns % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: a valid timespec; the remainder may be null with TIMER_ABSTIME. EINTR loops.
        unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                core::ptr::null_mut(),
            );
        }
    }
}
