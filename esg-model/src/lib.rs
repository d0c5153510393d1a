//! Shared physics of the SSGC: WGS-84 and sidereal time, the frames and the
//! mount / case / pickoff chain, the ESG drift model and the triad heading.
//!
//! Models only: no I/O, no clock. Used by the simulator (truth) and the service (estimate).
//!
//! ```
//! use esg_model::chain::{geographic_from_body, heading_of};
//! let c_h_c = geographic_from_body(0.5, 0.01, -0.02);
//! assert!((heading_of(&c_h_c) - 0.5).abs() < 1e-12);
//! ```

pub mod chain;
pub mod drift_model;
pub mod earth;
pub mod frames;
pub mod gyro;
pub mod names;
pub mod triad;

pub use drift_model::{DriftModel, HarmonicDriftModel, COEFF_NAMES, N_COEFFS};
pub use frames::{
    Body, Case, Dcm, Frame, Geographic, Inertial, Mount, Pickoff, QuasiInertial, Triad, Vec3,
};
