//! The pure estimation core that the process shell drives: no I/O, no clock.

pub mod ekf;
pub mod estimator;
pub mod inputs;
pub mod model;
pub mod state;
pub mod vertical;
