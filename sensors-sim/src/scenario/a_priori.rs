//! The true values of a scenario and the a-priori values (true + error, with their σ) that an
//! experiment gives the filter.

use super::{Scenario, ARCMIN_TO_RAD};

/// Floors of the default a-priori σ (ARCHITECTURE.md): a zero error must not give a zero σ.
const SIGMA_FLOOR_DEG_H: f64 = 1e-4;
const SIGMA_FLOOR_ARCMIN: f64 = 0.1;
/// Default σ = this × |a-priori error| (ARCHITECTURE.md).
const SIGMA_PER_ERROR: f64 = 1.2;

impl Scenario {
    /// True drift coefficients, deg/h, in the order of [`COEFFICIENT_NAMES`](super::COEFFICIENT_NAMES).
    pub fn coefficients_deg_h(&self) -> [f64; 12] {
        let e = &self.esg;
        [
            e.k0, e.k1n, e.k2, e.k3n, e.k4, e.k5n, e.mu12, e.mu23, e.mu31, e.nu12, e.nu23, e.nu31,
        ]
    }

    /// True pickoff misalignment δ, rad.
    pub fn misalignment_rad(&self) -> [f64; 3] {
        self.esg.misalignment_arcmin.map(|a| a * ARCMIN_TO_RAD)
    }

    /// True geographic drifts `[C_E, C_N, C_H]`, deg/h.
    pub fn c_enh_deg_h(&self) -> [f64; 3] {
        self.esg.c_enh_deg_h
    }

    /// The coefficients the filter starts from: true + a-priori error, deg/h.
    pub fn a_priori_coefficients_deg_h(&self) -> [f64; 12] {
        add(self.coefficients_deg_h(), self.filter.a_priori_error_deg_h)
    }

    pub fn a_priori_coefficient_sigmas_deg_h(&self) -> [f64; 12] {
        self.filter
            .a_priori_sigma_deg_h
            .unwrap_or_else(|| default_sigmas(self.filter.a_priori_error_deg_h, SIGMA_FLOOR_DEG_H))
    }

    /// A-priori − true misalignment, arcmin (default: −δ, so that δ̂ = 0).
    pub fn a_priori_misalignment_error_arcmin(&self) -> [f64; 3] {
        self.filter
            .a_priori_misalignment_error_arcmin
            .unwrap_or(self.esg.misalignment_arcmin.map(|a| -a))
    }

    /// The misalignment δ̂ the filter starts from, rad.
    pub fn a_priori_misalignment_rad(&self) -> [f64; 3] {
        add(
            self.esg.misalignment_arcmin,
            self.a_priori_misalignment_error_arcmin(),
        )
        .map(|a| a * ARCMIN_TO_RAD)
    }

    pub fn a_priori_misalignment_sigma_rad(&self) -> [f64; 3] {
        self.filter
            .a_priori_misalignment_sigma_arcmin
            .unwrap_or_else(|| {
                default_sigmas(
                    self.a_priori_misalignment_error_arcmin(),
                    SIGMA_FLOOR_ARCMIN,
                )
            })
            .map(|a| a * ARCMIN_TO_RAD)
    }

    /// A-priori − true C_ENH, deg/h (default: −C_ENH, so that Ĉ = 0).
    pub fn a_priori_c_enh_error_deg_h(&self) -> [f64; 3] {
        self.filter
            .a_priori_c_enh_error_deg_h
            .unwrap_or(self.esg.c_enh_deg_h.map(|c| -c))
    }

    /// The C_ENH the filter starts from, deg/h.
    pub fn a_priori_c_enh_deg_h(&self) -> [f64; 3] {
        add(self.esg.c_enh_deg_h, self.a_priori_c_enh_error_deg_h())
    }

    pub fn a_priori_c_enh_sigma_deg_h(&self) -> [f64; 3] {
        self.filter
            .a_priori_c_enh_sigma_deg_h
            .unwrap_or_else(|| default_sigmas(self.a_priori_c_enh_error_deg_h(), SIGMA_FLOOR_DEG_H))
    }

    /// σ of the coarse initial heading, arcmin.
    pub fn initial_heading_sigma_arcmin(&self) -> f64 {
        let f = &self.filter;
        f.initial_heading_sigma_arcmin.unwrap_or_else(|| {
            (SIGMA_PER_ERROR * f.initial_heading_error_arcmin.abs()).max(SIGMA_FLOOR_ARCMIN)
        })
    }
}

fn add<const N: usize>(a: [f64; N], b: [f64; N]) -> [f64; N] {
    std::array::from_fn(|i| a[i] + b[i])
}

fn default_sigmas<const N: usize>(errors: [f64; N], floor: f64) -> [f64; N] {
    errors.map(|e| (SIGMA_PER_ERROR * e.abs()).max(floor))
}
