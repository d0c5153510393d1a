//! placeholder
pub mod motion;
pub mod pacing;
pub mod payloads;
pub mod scenario;
pub mod sensors;
#[cfg(test)]
mod sim_tests;
pub mod simulator;
pub mod streams;
pub mod truth;
pub mod truth_csv;
pub mod truth_file;
