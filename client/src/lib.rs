//! `ssgc`: the thin command-line client of the SSGC bus. It links the bus schema and nothing of
//! the simulator or the service; the lab commands (`up`, `experiment`, `analyze`, `montecarlo`)
//! are run by the `ssgc-lab` executable, and any other subcommand `name` by `ssgc-name`
//! ([`dispatch`]). The binary (`main.rs`) only parses the command line and turns errors into
//! one line and an exit code ([`exit`]).
//!
//! | module | holds |
//! |---|---|
//! | [`cli`] | the command line (clap) and the delegated subcommands |
//! | [`dispatch`] | finding and running `ssgc-lab` / `ssgc-<name>` |
//! | [`exit`] | exit codes and the `Failure` trait |
//! | [`bus`] | the client node, latest-value topics opened only if they exist |
//! | [`format`] | an attitude as a line or JSON, UTC times |
//! | [`heading`], [`watch`], [`status`], [`control`] | the bus commands |
//! | [`signals`] | Ctrl-C and SIGTERM as a polled flag |

pub mod bus;
pub mod cli;
pub mod control;
pub mod dispatch;
pub mod exit;
pub mod format;
pub mod heading;
pub mod signals;
pub mod status;
pub mod watch;
