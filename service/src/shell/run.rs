//! A whole run: files, bus, the loop of `runtime.wait_strategy`, clean shutdown.
//!
//! Start-up reads every file before it logs anything, so that a bad file or option gives one
//! line on stderr. The loop ends on SIGINT/SIGTERM within a second (the WaitSet returns at
//! once; the busy loop looks every millisecond; the hybrid sleep is interrupted); then the
//! estimate CSV is flushed and the ports are dropped before the node, leaving no stale shared
//! memory. Exit codes: 0 after a signal, 2 for bad options or files or a stream held by another
//! service, 1 for a failure of the bus or of the estimate file while running.

use bus_schema::{monotonic_ns, OpenError};

use crate::files::estimate_csv::{EstimateCsv, EstimateCsvError};
use crate::files::WaitStrategy;
use crate::shell::bus::Bus;
use crate::shell::cli::Cli;
use crate::shell::processor::Processor;
use crate::shell::startup::{Startup, StartupError};
use crate::shell::wait::{signal_poll, LoopError, Stop};
use crate::shell::{wait_busy, wait_event, wait_hybrid};

/// The node name (*contract*).
pub const NODE_NAME: &str = "ssgc-service";

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A bad config, calibration file or option.
    #[error(transparent)]
    Startup(#[from] StartupError),
    /// The estimate file could not be created.
    #[error(transparent)]
    CreateCsv(EstimateCsvError),
    /// The bus could not be opened (e.g. a peer with another schema version).
    #[error(transparent)]
    Open(#[from] OpenError),
    /// The working loop failed.
    #[error(transparent)]
    Loop(#[from] LoopError),
    /// Writing the estimate file failed during the run (the service went on without it).
    #[error(transparent)]
    WriteCsv(EstimateCsvError),
}

impl RunError {
    /// The process exit code: 2 for what the user gave, 1 for what failed while running.
    pub fn exit_code(&self) -> u8 {
        match self {
            RunError::Startup(_) | RunError::CreateCsv(_) => 2,
            RunError::Open(e) if e.is_taken() => 2,
            RunError::Open(_) | RunError::Loop(_) | RunError::WriteCsv(_) => 1,
        }
    }
}

/// Runs the service until SIGINT/SIGTERM (at once, after start-up and shutdown, when
/// `stop_pending`: one came before the signal capture was read first in `main`).
pub fn run(cli: &Cli, stop_pending: bool) -> Result<(), RunError> {
    let mut startup = Startup::load(cli)?;
    // The bus before any file is written: a second service is refused untouched.
    let bus = Bus::open(NODE_NAME)?;
    let csv = cli
        .estimate_csv
        .as_deref()
        .map(|path| EstimateCsv::create(path, monotonic_ns()))
        .transpose()
        .map_err(RunError::CreateCsv)?;
    // `main` installed the capture; a signal that came during start-up is pending here.
    let stopped_early = signal_poll(bus.node()).is_some() || stop_pending;
    if stopped_early {
        tracing::info!("a stop signal arrived during start-up");
    }

    let config = &startup.config;
    tracing::info!(
        "ssgc-service: {} Hz working, {} Hz measurement, start mode {:?}, wait strategy {:?}, \
         ESG deadline {} ms, calibration file {}, waiting for ssgc/esg",
        config.rates.working_rate_hz,
        config.rates.measurement_rate_hz,
        config.filter.start_mode,
        config.runtime.wait_strategy,
        config.esg_deadline_ns() as f64 * 1e-6,
        startup.calibration_out.display(),
    );
    let mut processor = Processor::new(
        startup.config.clone(),
        startup.prior,
        startup.start_mode(),
        startup.calibration_out.clone(),
        csv,
    );
    if let Some(path) = &startup.checkpoint {
        processor.set_checkpoint_file(path.clone());
    }
    if let Some(cp) = startup.resume.take() {
        if let Err(e) = processor.resume(cp) {
            tracing::warn!("checkpoint refused: {e}; starting from the calibration file");
        }
    }
    let result = match startup.config.runtime.wait_strategy {
        _ if stopped_early => Ok(Stop),
        WaitStrategy::Event => wait_event::run(&bus, &mut processor),
        WaitStrategy::Busy => wait_busy::run(&bus, &mut processor),
        WaitStrategy::Hybrid => wait_hybrid::run(&bus, &mut processor),
    };
    if result.is_ok() {
        tracing::info!("SIGINT/SIGTERM received");
    }
    let finished = processor.finish();
    drop(bus);
    result?;
    finished.map_err(RunError::WriteCsv)
}
