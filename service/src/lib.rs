//! `ssgc-service`, the gyrocompass service (ARCHITECTURE.md): from the ESG samples and the
//! aiding messages on the bus it estimates the heading, with the drift of the real gyro
//! predicted by the 12-coefficient model and corrected by the 20-state EKF (ALGORITHMS.md), in
//! calibration or correction mode, and publishes the attitude and its status.
//!
//! | module | holds |
//! |---|---|
//! | [`core`] | the pure estimation core: prediction, the triad heading, the EKF (no I/O, no clock) |
//! | [`files`] | the config and calibration files, the checkpoint |
//! | [`shell`] | the process: command line, bus, clock, deadlines, control requests |
pub mod core;
pub mod files;
pub mod pipeline;
pub mod shell;
