//! Scenario text shared by the vertical tests: the paper's drift coefficients (ALGORITHMS.md §6).

/// The `[esg]` table of the paper's simulation, deg/h and arcmin.
pub const ESG_TABLE: &str = "[esg]
k0 = 3.7
k1N = 0.1
k2 = -1
k3N = 0.2
k4 = 3.72
k5N = 0.3
mu12 = 0.2
mu23 = 0.2
mu31 = 0.2
nu12 = 0.1
nu23 = 0.1
nu31 = 0.1";
