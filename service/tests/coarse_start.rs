//! A correction-mode start from a coarse heading far off (issue 6): the heading error stays
//! inside the σ the core puts out from the first minute, with the default plain update; the
//! Gauss–Newton iterations that ALGORITHMS.md §5.3 recommends for such a start do not.

mod common;

use esg_model::earth::wrap_pi;
use ssgc_service::core::estimator::FilterTuning;

/// Largest |error| / σ over the first 20 min at the measurement instants (after the first
/// minute), and the share of them outside 3σ.
fn worst_ratio(iterations: u32) -> (f64, f64) {
    let mut sc = common::load("paper-fig3-correction.toml");
    sc.time.duration_h = 1.0 / 3.0;
    // 2.3 σ of the coarse heading's 120′.
    sc.filter.initial_heading_error_arcmin = 280.0;
    sc.filter.initial_heading_sigma_arcmin = Some(120.0);
    let mut est = common::estimator(&sc);
    est.set_tuning(FilterTuning {
        max_iterations: iterations,
        ..*est.tuning()
    });
    let (mut worst, mut outside, mut n) = (0.0_f64, 0u32, 0u32);
    for step in common::simulator(&sc) {
        let out = common::feed(&mut est, &step).unwrap();
        if step.is_measurement() && step.esg.t_ns - sc.epoch_ns() > 60_000_000_000 {
            let r = wrap_pi(out.heading - step.truth.heading).abs() / out.heading_sigma;
            worst = worst.max(r);
            outside += u32::from(r > 3.0);
            n += 1;
            assert!(est.covariance().is_positive_definite());
        }
    }
    (worst, f64::from(outside) / f64::from(n))
}

#[test]
fn a_coarse_start_280_arcmin_off_stays_inside_its_sigma() {
    let (worst, outside) = worst_ratio(FilterTuning::default().max_iterations);
    assert!(worst < 4.5, "error reached {worst:.1} σ");
    assert!(outside < 0.01, "{:.1} % outside 3σ", 100.0 * outside);
}

#[test]
fn iterating_the_update_of_that_start_is_overconfident() {
    // What the default replaces: 5 Gauss–Newton iterations while the spin-axis σ exceeds 10′.
    let (worst, _) = worst_ratio(5);
    assert!(
        worst > 8.0,
        "worst {worst:.1} σ: the iterated update is consistent here now"
    );
}
