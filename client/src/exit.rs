//! Exit codes of `ssgc` (ARCHITECTURE.md, "Command line") and the trait that maps every error
//! to one of them, so `main` prints one line and exits with the right code.
//!
//! ```text
//! 0 ok · 1 error or request rejected · 2 no service on the bus · 3 solution not valid or stale
//! ```

use std::fmt::Display;

/// Success.
pub const OK: u8 = 0;
/// An error (bad option, file, child process) or a rejected control request.
pub const FAILURE: u8 = 1;
/// No gyrocompass service on the bus.
pub const NO_SERVICE: u8 = 2;
/// The solution is not VALID, or stale (ESG_STALE, HEADING_UNAVAILABLE, or no fresh sample).
pub const NOT_VALID: u8 = 3;

/// An error that `main` reports as `ssgc: <Display>` and exits with [`Failure::exit_code`].
pub trait Failure: Display {
    /// The process exit code for this error.
    fn exit_code(&self) -> u8 {
        FAILURE
    }
}

/// The exit code of a command's result; an error is printed first as one line `ssgc: …`.
pub fn finish<E: Failure>(result: Result<u8, E>) -> std::process::ExitCode {
    match result {
        Ok(code) => std::process::ExitCode::from(code),
        Err(e) => {
            eprintln!("ssgc: {e}");
            std::process::ExitCode::from(e.exit_code())
        }
    }
}
