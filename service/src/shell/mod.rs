//! The process shell of `ssgc-service`: the command line, the files, the bus, the clock and the
//! deadlines around the pure estimation core.
//!
//! | module | holds |
//! |---|---|
//! | [`cli`] | the command line (*contract*) and its one-line usage errors |
//! | [`startup`] | config, calibration → core `Prior`, start mode; the `--checkpoint` to resume from |
//! | [`checkpointing`] | resuming from a checkpoint, writing one every `runtime.checkpoint_interval_s` and at shutdown |
//! | [`bus`] | the service's node and ports; the listeners of the event-driven strategies |
//! | [`convert`] | bus payloads → core inputs (with the config's noise overrides) |
//! | [`aiding_queue`] | aiding held until the working step it belongs to |
//! | [`staleness`] | ESG/aiding outages: `*_STALE` flags, counted and logged once per outage |
//! | [`time_base`] | ESG order checks; jumps of the producer's clock (restart, stepped clock) |
//! | [`modes`] | mode and mode reason, the timed switch to correction, mode-change logs |
//! | [`processor`] | one working cycle: inputs → core → attitude; control; status |
//! | [`attitude`] | the `AttitudeSolution` of a step, a rejected sample or an outage |
//! | [`status`] | the `StatusSample` |
//! | [`control`] | `ssgc/control` requests → actions and responses |
//! | [`estimate_csv`] | `--estimate-csv` (ARCHITECTURE.md columns plus `t_ns`) |
//! | [`cycle_stats`] | allocation-free cycle-time histogram |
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

pub mod aiding_queue;
pub mod attitude;
pub mod bus;
pub mod checkpointing;
pub mod cli;
pub mod control;
pub mod convert;
pub mod cycle_stats;
pub mod estimate_csv;
pub mod heading_rate;
pub mod modes;
#[cfg(test)]
mod no_alloc_tests;
pub mod processor;
pub mod run;
pub mod staleness;
pub mod startup;
pub mod status;
pub mod time_base;
pub mod wait_busy;
pub mod wait_event;
pub mod wait_hybrid;
