//! Clocks of the process shell: `CLOCK_MONOTONIC` for latency, the wall clock for stamping
//! requests. The estimation core never reads a clock; it takes `t_ns` from the samples.
//!
//! ```
//! let a = bus_schema::monotonic_ns();
//! let b = bus_schema::monotonic_ns();
//! assert!(b >= a);
//! ```

/// `CLOCK_MONOTONIC` in ns: comparable across processes on one machine (unlike
/// `std::time::Instant`, whose value is opaque), so `publish_mono_ns` of another process can be
/// subtracted from it.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux, so
    // the call cannot fail.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    debug_assert_eq!(rc, 0);
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// One absolute `clock_nanosleep` on CLOCK_MONOTONIC to `wake_ns`; returns at once if it has
/// passed, or early on a signal (EINTR): callers that must not wake early loop on
/// [`monotonic_ns`].
pub fn sleep_until_monotonic_ns(wake_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (wake_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (wake_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: a valid, normalized timespec; the remainder may be null with TIMER_ABSTIME.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            core::ptr::null_mut(),
        );
    }
}

/// Wall-clock UTC in ns since the Unix epoch (0 if the clock is before 1970).
pub fn utc_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}
