//! placeholder
pub mod scenario;
pub mod motion;
pub mod payloads;
pub mod sensors;
pub mod simulator;
pub mod streams;
pub mod truth;
pub mod truth_csv;
pub mod truth_file;
#[cfg(test)]
mod sim_tests;
