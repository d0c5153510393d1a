//! The names of the model's 18 parameters, in the order of every array of them and of the
//! filter's error state (18): the 12 drift coefficients, the pickoff misalignment δ1…δ3 and
//! the geographic drifts C_E, C_N, C_H. The files and reports (scenario, calibration file,
//! truth.csv, estimate.csv) take their keys and columns from here.
//!
//! ```
//! use esg_model::names::{join, PARAMETER_NAMES};
//!
//! const COLUMNS: [&str; 20] = join(&[&["t_s"], &PARAMETER_NAMES, &["nis"]]);
//! assert_eq!(COLUMNS[1], "k0");
//! assert_eq!(esg_model::parameter_names!("sigma_")[13], "sigma_delta2");
//! ```

/// Number of model parameters: coefficients, misalignment, C_ENH.
pub const N_PARAMETERS: usize = 18;

/// Expands to the 18 parameter names as an array of `&str`, each after the literal prefix
/// (none by default), e.g. `parameter_names!("sigma_")`.
#[macro_export]
macro_rules! parameter_names {
    () => {
        $crate::parameter_names!("")
    };
    ($prefix:literal) => {
        [
            concat!($prefix, "k0"),
            concat!($prefix, "k1N"),
            concat!($prefix, "k2"),
            concat!($prefix, "k3N"),
            concat!($prefix, "k4"),
            concat!($prefix, "k5N"),
            concat!($prefix, "mu12"),
            concat!($prefix, "mu23"),
            concat!($prefix, "mu31"),
            concat!($prefix, "nu12"),
            concat!($prefix, "nu23"),
            concat!($prefix, "nu31"),
            concat!($prefix, "delta1"),
            concat!($prefix, "delta2"),
            concat!($prefix, "delta3"),
            concat!($prefix, "c_e"),
            concat!($prefix, "c_n"),
            concat!($prefix, "c_h"),
        ]
    };
}

/// The parameter names: coefficients, then δ, then C_ENH.
pub const PARAMETER_NAMES: [&str; N_PARAMETERS] = parameter_names!();

/// The names of δ1, δ2, δ3.
pub const MISALIGNMENT_NAMES: [&str; 3] = part(&PARAMETER_NAMES, 12);

/// The names of C_E, C_N, C_H.
pub const C_ENH_NAMES: [&str; 3] = part(&PARAMETER_NAMES, 15);

/// `N` names of `names` from index `from` (at compile time).
pub const fn part<const N: usize>(names: &[&'static str], from: usize) -> [&'static str; N] {
    let mut out = [""; N];
    let mut i = 0;
    while i < N {
        out[i] = names[from + i];
        i += 1;
    }
    out
}

/// The concatenation of `parts` (at compile time); `N` must be their total length.
pub const fn join<const N: usize>(parts: &[&[&'static str]]) -> [&'static str; N] {
    let mut out = [""; N];
    let mut k = 0;
    let mut i = 0;
    while i < parts.len() {
        let mut j = 0;
        while j < parts[i].len() {
            out[k] = parts[i][j];
            k += 1;
            j += 1;
        }
        i += 1;
    }
    assert!(k == N, "the parts do not fill the array");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_are_in_the_state_order() {
        assert_eq!(crate::COEFF_NAMES, part::<12>(&PARAMETER_NAMES, 0));
        assert_eq!(MISALIGNMENT_NAMES, ["delta1", "delta2", "delta3"]);
        assert_eq!(C_ENH_NAMES, ["c_e", "c_n", "c_h"]);
        let sigmas = parameter_names!("sigma_");
        for (s, n) in sigmas.iter().zip(PARAMETER_NAMES) {
            assert_eq!(*s, format!("sigma_{n}"));
        }
    }
}
