//! `ssgc`: the thin command-line client of the SSGC bus, plus `up` (a demonstration with the
//! simulator and the service as child processes) and `experiment` (a lockstep run and its
//! evaluation). The binary (`main.rs`) only parses the command line and turns errors into one
//! line and an exit code ([`exit`]).
//!
//! | module | holds |
//! |---|---|
//! | [`cli`] | the command line (clap) |
//! | [`exit`] | exit codes and the `Failure` trait |
//! | [`bus`] | the client node, latest-value topics opened only if they exist |
//! | [`format`] | an attitude as a line or JSON |
//! | [`heading`], [`watch`], [`status`], [`control`] | the bus commands |
//! | [`signals`] | Ctrl-C and SIGTERM as a polled flag |
//! | [`children`], [`launch`] | child processes: find, start, stop; service before simulator |
//! | [`service_inputs`] | scenario → calibration file and service config |
//! | [`up`], [`experiment`] | the two run commands |
//! | [`columns`], [`analysis`], [`plots`] | CSV columns, the evaluation, the figures |
//! | [`inprocess`], [`montecarlo`] | simulator + core in one process; N seeded runs, NEES and containment |

pub mod analysis;
pub mod bus;
pub mod children;
pub mod cli;
pub mod columns;
pub mod control;
pub mod exit;
pub mod experiment;
pub mod format;
pub mod heading;
pub mod inprocess;
pub mod launch;
pub mod montecarlo;
pub mod plots;
pub mod service_inputs;
pub mod signals;
pub mod status;
pub mod up;
pub mod watch;
