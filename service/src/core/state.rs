//! The 20-state error vector of (18): estimate minus truth, named indices.

use esg_model::names::{join, PARAMETER_NAMES};
use nalgebra::{SMatrix, SVector};

/// State dimension.
pub const N: usize = 20;
/// Δh1: spin-axis error along int1.
pub const H1: usize = 0;
/// Δh3: spin-axis error along int3.
pub const H3: usize = 1;
/// First drift coefficient error Δk0 (deg/h); the 12 follow in `COEFF_NAMES` order.
pub const K0: usize = 2;
/// First pickoff misalignment error Δδ1 (rad); three follow.
pub const DELTA: usize = 14;
/// First geographic drift error ΔC_E (deg/h); E, N, H follow.
pub const C_ENH: usize = 17;

/// A state-sized vector.
pub type StateVector = SVector<f64, N>;
/// A state-sized square matrix.
pub type StateMatrix = SMatrix<f64, N, N>;
/// A row over the state (one measurement or one output).
pub type StateRow = nalgebra::SMatrix<f64, 1, N>;

/// Names of the states, for logs and reports: Δh1, Δh3, then the model parameters.
pub const STATE_NAMES: [&str; N] = join(&[&["dh1", "dh3"], &PARAMETER_NAMES]);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_indices() {
        assert_eq!(STATE_NAMES[K0], "k0");
        assert_eq!(STATE_NAMES[DELTA], "delta1");
        assert_eq!(STATE_NAMES[C_ENH + 2], "c_h");
        // The bus schema spells the coefficients for the thin client, which links no model.
        assert_eq!(bus_schema::COEFFICIENT_NAMES, esg_model::COEFF_NAMES);
    }
}
