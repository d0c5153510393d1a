//! Ctrl-C (SIGINT) and SIGTERM as a flag the client's loops poll: `watch`, `up` and
//! `experiment` end cleanly (and stop their children) instead of dying mid-way.
//!
//! The client never runs an iceoryx2 `WaitSet`, so iceoryx2 does not install handlers of its
//! own here; these are the only ones.
//!
//! ```no_run
//! ssgc_client::signals::install()?;
//! while !ssgc_client::signals::requested() {
//!     std::thread::sleep(std::time::Duration::from_millis(50));
//! }
//! # Ok::<(), ssgc_client::signals::SignalError>(())
//! ```

use std::sync::atomic::{AtomicI32, Ordering};

/// The first termination signal received (0: none).
static RECEIVED: AtomicI32 = AtomicI32::new(0);

/// Why the handlers could not be installed.
#[derive(Debug, thiserror::Error)]
#[error("cannot install the handler of signal {signal}: {source}")]
pub struct SignalError {
    /// The signal number.
    signal: i32,
    /// The cause.
    source: std::io::Error,
}

impl crate::exit::Failure for SignalError {}

extern "C" fn on_signal(signal: libc::c_int) {
    // Only an atomic store: async-signal-safe.
    let _ = RECEIVED.compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst);
}

/// Installs the SIGINT and SIGTERM handlers.
pub fn install() -> Result<(), SignalError> {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: a zeroed sigaction is a valid "no flags, empty mask" value; the handler only
        // stores to an atomic, which is async-signal-safe.
        let rc = unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            action.sa_flags = libc::SA_RESTART;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(signal, &action, std::ptr::null_mut())
        };
        if rc != 0 {
            return Err(SignalError {
                signal,
                source: std::io::Error::last_os_error(),
            });
        }
    }
    Ok(())
}

/// True once SIGINT or SIGTERM has arrived.
pub fn requested() -> bool {
    RECEIVED.load(Ordering::SeqCst) != 0
}

/// The name of the signal received, if any.
pub fn received_name() -> Option<&'static str> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        libc::SIGINT => Some("SIGINT"),
        libc::SIGTERM => Some("SIGTERM"),
        _ => Some("a signal"),
    }
}
