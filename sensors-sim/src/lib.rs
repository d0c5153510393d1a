//! `ssgc-sim`, the simulator of the SSGC (ARCHITECTURE.md): from a scenario file it computes the
//! truth (Earth rotation, vehicle motion, the instrument chain and the spin axis of the real
//! gyro under its true drift, ALGORITHMS.md §1–§3), the sensor outputs with seeded noise, and
//! publishes them on the bus (`ssgc/esg`, `ssgc/aiding`, and `ssgc/truth` for evaluation). The
//! library is also driven in-process by the lab (`ssgc-lab`).
//!
//! | module | holds |
//! |---|---|
//! | [`scenario`] | the scenario file, validated key by key |
//! | [`motion`], [`truth`] | the vehicle's motion and the truth model |
//! | [`sensors`], [`streams`] | sensor outputs and their independent random streams |
//! | [`imu`] | the strapdown IMU of `[imu] grade = "mems" \| "fog"` (`ssgc/imu`) |
//! | [`simulator`] | the per-step facade: truth, ESG sample, aiding message |
//! | [`payloads`] | readings and truth → bus payloads |
//! | [`truth_csv`], [`truth_file`] | `truth.csv` |
pub mod imu;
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
