//! The process shell of `ssgc-service`: the command line, the files, the bus, the clock and the
//! deadlines around the [`crate::pipeline::Pipeline`], which does everything a sample leads to.
//!
//! | module | holds |
//! |---|---|
//! | [`cli`] | the command line (*contract*) and its one-line usage errors |
//! | [`startup`] | config, calibration, start mode; the `--checkpoint` to resume from |
//! | [`bus`] | the service's node and ports; the listeners of the event-driven strategies |
//! | [`processor`] | one cycle: the bus's samples and requests into the pipeline, its results onto the bus and into the files |
//! | [`wait`] | what the loops share: stop signals, loop errors, the status period |
//! | [`origin`] | the publisher each input stream is locked onto; foreign samples rejected |
//! | [`wait_event`], [`wait_busy`], [`wait_hybrid`] | the three `runtime.wait_strategy` loops |
//! | [`run`] | start-up, the chosen loop, clean shutdown |
//!
//! Every wait strategy only decides *when* to call [`processor::Processor::cycle`]; what a
//! cycle does (and so every attitude, status value and CSV row computed from the samples) is
//! the same for all three.
//!
//! ```
//! use ssgc_service::shell::cli::Cli;
//!
//! let cli = Cli::parse_from_args(["ssgc-service", "--estimate-csv", "estimate.csv"]).unwrap();
//! assert_eq!(cli.estimate_csv.unwrap().to_str(), Some("estimate.csv"));
//! let error = Cli::parse_from_args(["ssgc-service", "--frobnicate"]).unwrap_err();
//! assert!(!error.to_string().contains('\n'));
//! ```

#[cfg(test)]
mod attitude_tests;
pub mod bus;
pub mod cli;
#[cfg(test)]
mod no_alloc_tests;
pub mod origin;
pub mod processor;
pub mod run;
pub mod startup;
pub mod wait;
pub mod wait_busy;
pub mod wait_event;
pub mod wait_hybrid;
