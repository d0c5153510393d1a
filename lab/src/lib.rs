//! `ssgc-lab`: the lab commands of `ssgc`, which `ssgc` runs for the subcommands it does not
//! hold itself (`ssgc up` is `ssgc-lab up`): `up` (a demonstration with the simulator and the
//! service as child processes), `experiment` (a lockstep run and its evaluation), `analyze`
//! and `montecarlo` (N seeded in-process runs). They link the simulator and the estimation
//! core; the thin client (`ssgc-client`) links the bus schema only. The binary (`main.rs`)
//! parses the command line and turns errors into one line and an exit code ([`exit`]).
//!
//! | module | holds |
//! |---|---|
//! | [`cli`] | the command line (clap) |
//! | [`bus`], [`control`], [`exit`], [`format`], [`signals`] | the thin client's, re-exported |
//! | [`children`], [`launch`] | child processes: find, start, stop; service before simulator |
//! | [`service_inputs`] | scenario → calibration file and service config |
//! | [`up`], [`experiment`] | the two run commands |
//! | [`nmea_aiding`] | `ssgc experiment --aiding-via nmea`: the aiding through `ssgc-nmea in` |
//! | [`columns`], [`analysis`], [`plots`] | CSV columns, the evaluation, the figures |
//! | [`inprocess`], [`montecarlo`] | simulator + core in one process; N seeded runs, NEES and containment |
//! | [`recording`] | `--record`, `--replay`, `analyze --recording`: MCAP recordings of runs |

pub use ssgc_client::{bus, control, exit, format, signals};

pub mod analysis;
pub mod children;
pub mod cli;
pub mod columns;
pub mod experiment;
pub mod inprocess;
pub mod launch;
pub mod montecarlo;
pub mod nmea_aiding;
pub mod plots;
pub mod recording;
pub mod service_inputs;
pub mod up;
