//! The filter where the triad is ill-conditioned or the data jump: a degraded heading is
//! flagged and not fed back, and a run of gated innovations re-opens the covariance
//! (lockout recovery) instead of leaving the filter deaf for good.

mod common;

use esg_model::drift_model::HarmonicDriftModel;
use esg_model::earth::{wrap_pi, ARCMIN};
use ssgc_service::core::estimator::{Estimator, FilterTuning, Mode};

/// Limits as the config spells them: degraded above `degraded_deg` of spin-axis elevation,
/// drift mapped with the mean heading above `mapped_deg`.
fn tuning(degraded_deg: f64, mapped_deg: f64) -> FilterTuning {
    let c = |deg: f64| deg.to_radians().cos().powi(2);
    FilterTuning {
        min_triad_conditioning: c(degraded_deg),
        map_min_conditioning: c(mapped_deg),
        ..FilterTuning::default()
    }
}

#[test]
fn a_steep_spin_axis_degrades_the_heading_and_the_filter_stays_consistent() {
    // At 80° N the polar spin axis is 80° above the horizon: with the limit lowered to 79°
    // every step is degraded (the default 85° would pass it).
    let mut sc = common::load("paper-fig3-correction.toml");
    sc.site.lat_deg = 80.0;
    sc.time.duration_h = 1.0;
    sc.filter.initial_heading_error_arcmin = 0.0;
    let mut est = common::estimator(&sc);
    let base = *est.tuning();
    est.set_tuning(FilterTuning {
        pickoff_sigma: base.pickoff_sigma,
        roll_pitch_sigma: base.roll_pitch_sigma,
        ..tuning(79.0, 70.0)
    });
    let mut steps = 0u64;
    let mut worst_ratio: f64 = 0.0;
    for step in common::simulator(&sc) {
        let out = common::feed(&mut est, &step).unwrap();
        assert!(out.degraded, "step {steps} not degraded at 80°");
        assert!(out.heading.is_finite() && out.heading_sigma.is_finite());
        let err = wrap_pi(out.heading - step.truth.heading).abs();
        worst_ratio = worst_ratio.max(err / out.heading_sigma);
        if step.is_measurement() {
            assert!(est.covariance().is_positive_definite());
        }
        steps += 1;
    }
    assert_eq!(est.counters().degraded_steps, steps);
    assert_eq!(est.mode(), Mode::Correction);
    // The σ put out covers the (large) error of the ill-conditioned fixed point.
    assert!(worst_ratio < 6.0, "error reached {worst_ratio:.1} σ");
    assert!(est.counters().updates > 3000, "updates stopped");
}

#[test]
fn the_default_limits_leave_a_well_conditioned_run_alone() {
    let mut sc = common::load("paper-fig3-correction.toml");
    sc.time.duration_h = 0.5;
    sc.filter.initial_heading_error_arcmin = 0.0;
    let mut est = common::estimator(&sc);
    for step in common::simulator(&sc) {
        assert!(!common::feed(&mut est, &step).unwrap().degraded);
    }
    assert_eq!(est.counters().degraded_steps, 0);
    assert_eq!(est.counters().recoveries, 0);
}

#[test]
fn a_lockout_of_gated_innovations_reopens_the_covariance_and_the_filter_converges() {
    // One hour into a good run the spin-axis estimate is knocked 1° off (an upset the filter
    // cannot know of, its P still says arcseconds): every vertical-channel innovation is then
    // far outside the gate, until the recovery re-opens P.
    let mut sc = common::load("paper-fig3-correction.toml");
    sc.time.duration_h = 8.0;
    sc.filter.initial_heading_error_arcmin = 0.0;
    let mut est = common::estimator(&sc);
    let upset_at = (3600.0 * sc.time.working_rate_hz) as usize;
    let mut recovered_at = None;
    let mut last_err = f64::NAN;
    let mut updates_at_upset = 0;
    for (i, step) in common::simulator(&sc).enumerate() {
        if i == upset_at {
            let mut state = est.export_state();
            let r = nalgebra::Rotation3::from_axis_angle(
                &nalgebra::Vector3::x_axis(),
                1f64.to_radians(),
            );
            let h1 = r * nalgebra::Vector3::from(state.h1);
            state.h1 = [h1.x, h1.y, h1.z];
            est = Estimator::from_state(HarmonicDriftModel, state).unwrap();
            updates_at_upset = est.counters().updates;
        }
        let out = common::feed(&mut est, &step).unwrap();
        if out.recovered {
            recovered_at.get_or_insert(i);
        }
        if step.is_measurement() {
            assert!(est.covariance().is_positive_definite(), "P at step {i}");
        }
        last_err = wrap_pi(out.heading - step.truth.heading).abs();
    }
    let c = *est.counters();
    let Some(recovered_at) = recovered_at else {
        panic!("no recovery: {c:?}, final error {}′", last_err / ARCMIN);
    };
    assert_eq!(c.recoveries, 1, "{c:?}");
    assert!(c.gated >= 60, "{c:?}");
    // 60 gated in a row at 1 Hz: a minute after the upset.
    let after_s = (recovered_at - upset_at) as f64 / sc.time.working_rate_hz;
    assert!(
        (55.0..120.0).contains(&after_s),
        "recovered {after_s} s after the upset"
    );
    // Without the recovery every later innovation would be gated: here the filter took the
    // data again and the compass effect brought the heading back.
    assert!(c.updates > updates_at_upset + 6 * 3600, "{c:?}");
    assert!(
        last_err < 5.0 * ARCMIN,
        "final error {}′",
        last_err / ARCMIN
    );
}

#[test]
fn a_correction_start_considers_the_parameters_until_the_spin_axis_is_known() {
    // The paper's coarse start (100′, σ 120′) with a Schmidt phase down to 3′.
    let mut sc = common::load("paper-fig3-correction.toml");
    sc.time.duration_h = 1.0;
    let mut est = common::estimator(&sc);
    let limit = 3.0 * ARCMIN;
    est.set_tuning(FilterTuning {
        consider_parameters_above_sigma: limit,
        ..*est.tuning()
    });
    let mut considered = 0;
    let mut phase_over = false;
    let mut moved_after = false;
    for step in common::simulator(&sc) {
        let sigma = est.covariance().spin_axis_sigma();
        let params = (*est.coefficients(), *est.misalignment(), *est.c_enh());
        let p_params = est
            .covariance()
            .matrix()
            .fixed_view::<18, 18>(2, 2)
            .into_owned();
        let updates = est.counters().updates;
        common::feed(&mut est, &step).unwrap();
        if est.counters().updates == updates + 1 {
            let now = (*est.coefficients(), *est.misalignment(), *est.c_enh());
            // The phase ends for good at the first update with σ at or below the limit.
            phase_over |= sigma <= limit;
            if !phase_over {
                // x̂ of the parameters untouched, their covariance updated.
                assert_eq!(now, params);
                let p_now = est
                    .covariance()
                    .matrix()
                    .fixed_view::<18, 18>(2, 2)
                    .into_owned();
                assert_ne!(p_now, p_params);
                considered += 1;
            } else if now != params {
                moved_after = true;
            }
            assert!(est.covariance().is_positive_definite());
        }
    }
    assert!(considered > 10, "only {considered} considered updates");
    assert!(
        moved_after,
        "the parameters never moved after the spin axis settled"
    );
}

#[test]
fn a_calibration_start_has_no_schmidt_phase() {
    // In calibration the spin-axis σ stays above 3′ while the drift σ is large: considering
    // the parameters there would keep them from ever being learned.
    let mut sc = common::load("paper-fig3-calibration.toml");
    sc.time.duration_h = 0.01;
    let mut est = common::estimator(&sc);
    est.set_tuning(FilterTuning {
        consider_parameters_above_sigma: 3.0 * ARCMIN,
        ..*est.tuning()
    });
    let mut first = None;
    for step in common::simulator(&sc) {
        let sigma = est.covariance().spin_axis_sigma();
        let params = *est.coefficients();
        let updates = est.counters().updates;
        common::feed(&mut est, &step).unwrap();
        if est.counters().updates == updates + 1 && first.is_none() {
            first = Some((sigma, params != *est.coefficients()));
        }
    }
    let (sigma, moved) = first.expect("an update");
    assert!(
        sigma > est.tuning().consider_parameters_above_sigma,
        "σ {sigma}"
    );
    assert!(
        moved,
        "the first calibration update left the coefficients alone"
    );
}
