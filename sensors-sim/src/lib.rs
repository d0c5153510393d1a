//! placeholder
pub mod scenario;
pub mod motion;
pub mod sensors;
pub mod simulator;
pub mod streams;
pub mod truth;
pub mod truth_csv;
#[cfg(test)]
mod sim_tests;
