//! `ssgc heading [--json]`: the latest attitude (history of `ssgc/attitude`), once.
//!
//! Exit 0 when the solution is usable, 3 when it is not VALID or is ESG_STALE or
//! HEADING_UNAVAILABLE (still printed), 2 when no service is on the bus: the topic does not
//! exist, or nothing arrives within [`HEADING_TIMEOUT`] and no publisher is connected (the
//! leftover of a dead service).

use std::time::Duration;

use bus_schema::AttitudeSolution;

use crate::bus::{client_node, BusError, Feed};
use crate::exit;
use crate::format::{attitude_json, attitude_line};

/// Longest wait for the first sample.
pub const HEADING_TIMEOUT: Duration = Duration::from_secs(1);

/// Runs `ssgc heading`; returns the exit code.
pub fn run(json: bool) -> Result<u8, BusError> {
    let node = client_node()?;
    let feed = Feed::<AttitudeSolution>::open(&node)?;
    let solution = feed.first(HEADING_TIMEOUT)?;
    if json {
        println!("{}", attitude_json(&solution));
    } else {
        println!("{}", attitude_line(&solution));
    }
    Ok(if solution.is_usable() {
        exit::OK
    } else {
        exit::NOT_VALID
    })
}
