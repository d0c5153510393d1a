//! The service's files: the calibration file (estimates carried from one start to the next) and
//! the config file (`--config`). Both are TOML, reject unknown keys, and report every problem as
//! one line naming the file and the key.
//!
//! ```
//! use ssgc_service::files::{ServiceConfig, WaitStrategy};
//!
//! let config = ServiceConfig::from_toml_str("[runtime]\nwait_strategy = \"hybrid\"\n")?;
//! assert_eq!(config.runtime.wait_strategy, WaitStrategy::Hybrid);
//! assert_eq!(config.rates.working_rate_hz, 100.0);
//!
//! let error = ServiceConfig::from_toml_str("[runtime]\nwait = \"busy\"\n").unwrap_err();
//! assert!(error.to_string().contains("unknown key `runtime.wait`"));
//! # Ok::<(), ssgc_service::files::ConfigError>(())
//! ```

mod calibration;
pub mod checkpoint;
mod config;
pub mod estimate_csv;

pub use calibration::{
    format_utc, Calibration, CalibrationError, DriftCoefficients, Estimate, FORMAT_VERSION,
};
pub use config::{
    ConfigError, FilterConfig, ImuSection, NoiseModel, Rates, RuntimeConfig, ServiceConfig,
    StartMode, WaitStrategy,
};

use std::io::Write as _;
use std::path::Path;

/// Writes `contents` so that `path` holds either the old or the new file, never a torn one, even
/// across a crash: a temporary file in the same directory, fsync, rename, fsync of the directory.
pub(crate) fn write_atomically(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    };
    let name = path.file_name().ok_or_else(|| {
        std::io::Error::new(std::io::ErrorKind::InvalidInput, "path names no file")
    })?;
    let mut temp_name = std::ffi::OsString::from(".");
    temp_name.push(name);
    temp_name.push(format!(".tmp.{}", std::process::id()));
    let temp = dir.join(temp_name);

    let written = (|| {
        let mut file = std::fs::File::create(&temp)?;
        file.write_all(contents)?;
        file.sync_all()?;
        std::fs::rename(&temp, path)
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&temp);
    }
    written?;
    // The rename is durable only once the directory entry is on disk.
    std::fs::File::open(dir)?.sync_all()
}
