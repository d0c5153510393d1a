//! χ² quantiles for the NEES bounds of a Monte Carlo run: the average NEES of N runs of a
//! consistent filter with d degrees of freedom each is χ²(N·d)/N, so its two-sided 95 % band is
//! `[quantile(0.025, N·d), quantile(0.975, N·d)] / N` (Bar-Shalom, Li & Kirubarajan, §5.4.2).
//!
//! The CDF is the regularized lower incomplete gamma function P(k/2, x/2), by its series below
//! a + 1 and by Lentz's continued fraction above (Numerical Recipes §6.2); the quantile is found
//! by bisection, which is monotone and needs no derivative.
//!
//! ```
//! use ssgc_lab::montecarlo::chi2::quantile;
//!
//! assert!((quantile(0.975, 1.0) - 5.023886).abs() < 1e-5);
//! assert!((quantile(0.025, 50.0) - 32.35736).abs() < 1e-4);
//! ```

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms; relative error below 1e-15).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 − x) = π / sin(πx).
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let series = G[1..]
        .iter()
        .enumerate()
        .fold(G[0], |acc, (i, g)| acc + g / (x + (i + 1) as f64));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + series.ln()
}

/// The regularized lower incomplete gamma function P(a, x), a > 0, x ≥ 0.
fn lower_gamma_regularized(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let front = (-x + a * x.ln() - ln_gamma(a)).exp();
    if x < a + 1.0 {
        let (mut term, mut sum, mut n) = (1.0 / a, 1.0 / a, a);
        for _ in 0..10_000 {
            n += 1.0;
            term *= x / n;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (sum * front).min(1.0)
    } else {
        // Q(a, x) by the continued fraction, modified Lentz.
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (1.0 - front * h).max(0.0)
    }
}

/// P(χ²_k ≤ x).
pub fn cdf(x: f64, k: f64) -> f64 {
    lower_gamma_regularized(0.5 * k, 0.5 * x)
}

/// The `p` quantile of χ² with `k` > 0 degrees of freedom (NaN for k ≤ 0 or p outside (0, 1)).
pub fn quantile(p: f64, k: f64) -> f64 {
    if !(k > 0.0 && p > 0.0 && p < 1.0) {
        return f64::NAN;
    }
    let (mut lo, mut hi) = (0.0_f64, k.max(1.0));
    while cdf(hi, k) < p {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid, k) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-13 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The two-sided 95 % band of the average NEES of `runs` runs with `dof_total` degrees of
/// freedom in all (the sum over the runs): `quantile(0.025 | 0.975, dof_total) / runs`.
pub fn average_nees_bounds(dof_total: f64, runs: usize) -> (f64, f64) {
    let n = runs as f64;
    (
        quantile(0.025, dof_total) / n,
        quantile(0.975, dof_total) / n,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Table values (Abramowitz & Stegun 26.8; NIST handbook 1.3.6.7.4).
    #[test]
    fn quantiles_match_the_tables() {
        let table = [
            (0.025, 1.0, 0.000_982_069),
            (0.975, 1.0, 5.023_886),
            (0.975, 2.0, 7.377_759),
            (0.025, 10.0, 3.246_973),
            (0.975, 10.0, 20.483_18),
            (0.025, 50.0, 32.357_36),
            (0.975, 50.0, 71.420_20),
            (0.025, 100.0, 74.221_93),
            (0.975, 100.0, 129.561_2),
        ];
        for (p, k, want) in table {
            let got = quantile(p, k);
            assert!(
                ((got - want) / want).abs() < 2e-6,
                "χ²({p}, {k}) = {got}, table {want}"
            );
        }
    }

    #[test]
    fn large_dof_follows_wilson_hilferty() {
        // For k = 1000 the Wilson–Hilferty cube approximation is good to ~1e-4.
        for (p, z) in [(0.025, -1.959_964), (0.975, 1.959_964)] {
            let k: f64 = 1000.0;
            let c = 2.0 / (9.0 * k);
            let wh = k * (1.0 - c + z * c.sqrt()).powi(3);
            let got = quantile(p, k);
            assert!(((got - wh) / wh).abs() < 1e-4, "{got} vs {wh}");
        }
    }

    #[test]
    fn the_cdf_inverts_and_matches_the_filter_gate() {
        for k in [1.0, 3.0, 20.0, 400.0] {
            for p in [0.01, 0.5, 0.99] {
                assert!((cdf(quantile(p, k), k) - p).abs() < 1e-10);
            }
        }
        let gate = ssgc_service::core::ekf::chi2_threshold(1, 0.9999);
        assert!((quantile(0.9999, 1.0) - gate).abs() < 1e-6 * gate);
        assert!((quantile(0.9999, 2.0) - (-2.0 * 1e-4_f64.ln())).abs() < 1e-9);
        assert!(quantile(0.5, 0.0).is_nan() && quantile(1.0, 3.0).is_nan());
    }

    #[test]
    fn bounds_shrink_towards_the_dof_with_more_runs() {
        let (lo, hi) = average_nees_bounds(50.0, 50);
        assert!((lo - 32.357_36 / 50.0).abs() < 1e-6 && (hi - 71.420_20 / 50.0).abs() < 1e-6);
        let (lo1, hi1) = average_nees_bounds(1.0, 1);
        assert!(lo1 < lo && hi1 > hi);
    }
}
