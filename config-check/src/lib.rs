//! What the SSGC's TOML files (the scenario, the service config, the calibration file) check
//! alike: a `toml` error turned into one line naming the key, range checks that name their key,
//! and the wait strategy both the scenario and the service config spell.
//!
//! ```
//! use ssgc_config::{check, WaitStrategy};
//!
//! let error = check::positive("time.duration_h", 0.0).unwrap_err();
//! assert_eq!(error.reason, "must be > 0 (got 0)");
//! assert_eq!("busy".parse::<WaitStrategy>(), Ok(WaitStrategy::Busy));
//! ```

pub mod check;
mod toml_error;
mod wait;

pub use check::Invalid;
pub use toml_error::one_line_toml_error;
pub use wait::WaitStrategy;
