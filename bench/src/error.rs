//! Why a benchmark failed: one enum, one line each.

use std::path::PathBuf;

use bus_schema::ports::OpenError;

/// Why a benchmark could not run to its end.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A node, service or port could not be opened.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// The scenario could not be read.
    #[error(transparent)]
    Scenario(#[from] sensors_sim::scenario::ScenarioError),
    /// The service config could not be read back or written.
    #[error(transparent)]
    Config(#[from] ssgc_service::files::ConfigError),
    /// The service's config or calibration file could not be derived or written.
    #[error(transparent)]
    Inputs(#[from] ssgc_lab::service_inputs::ServiceInputsError),
    /// A file, socket or process operation failed.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A program the benchmark runs is not built.
    #[error("{} not found: run `cargo build --release` first", path.display())]
    MissingBinary {
        /// Where it was looked for.
        path: PathBuf,
    },
    /// The second process did not come up in time, or died.
    #[error("{0}")]
    Peer(String),
    /// A port failed while measuring.
    #[error("{0}")]
    Bus(String),
    /// An argument out of its range.
    #[error("{0}")]
    Usage(String),
    /// A figure could not be encoded.
    #[error("cannot encode the JSON report: {0}")]
    Json(#[from] serde_json::Error),
}

impl BenchError {
    /// An I/O error with what was being done.
    pub fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> BenchError {
        let what = what.into();
        move |source| BenchError::Io { what, source }
    }
}
