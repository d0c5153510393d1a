//! Properties of the filter over runs of the simulator, in-process: covariance symmetric
//! positive definite over 24 h, heading wrapping across north, and the mode rules of §5.1.

mod common;

use esg_model::earth::{wrap_pi, ARCMIN};
use sensors_sim::scenario::Turn;
use ssgc_service::core::estimator::Mode;

#[test]
fn covariance_stays_symmetric_positive_definite_over_24_h() {
    let mut sc = common::load("paper-fig3-calibration.toml");
    sc.time.duration_h = 24.0;
    sc.filter.switch_to_correction_at_h = None;
    let mut est = common::estimator(&sc);
    let switch_at = sc.working_steps() / 2;
    let mut checked = 0;
    for (i, step) in common::simulator(&sc).enumerate() {
        if i as u64 == switch_at {
            est.set_mode(Mode::Correction).unwrap();
        }
        let out = common::feed(&mut est, &step).unwrap();
        assert!(out.heading.is_finite() && out.heading_sigma.is_finite());
        if step.is_measurement() {
            let cov = est.covariance();
            let p = cov.matrix();
            assert_eq!(*p, p.transpose(), "P not symmetric at step {i}");
            assert!(
                cov.is_positive_definite(),
                "P not positive definite at step {i}"
            );
            checked += 1;
        }
    }
    assert_eq!(est.mode(), Mode::Correction);
    assert_eq!(est.counters().covariance_refusals, 0);
    assert_eq!(checked, 24 * 3600);
}

fn correction_run(heading_deg: f64, turns: Vec<Turn>, hours: f64) -> (f64, usize) {
    let mut sc = common::load("paper-fig3-correction.toml");
    sc.time.duration_h = hours;
    sc.motion.heading_deg = heading_deg;
    sc.motion.turns = turns;
    sc.filter.initial_heading_error_arcmin = 0.0;
    let mut est = common::estimator(&sc);
    let mut max_err: f64 = 0.0;
    let mut crossings = 0;
    let mut last: Option<f64> = None;
    for (i, step) in common::simulator(&sc).enumerate() {
        let out = common::feed(&mut est, &step).unwrap();
        assert!(
            (0.0..std::f64::consts::TAU).contains(&out.heading),
            "heading {} out of [0, 2π)",
            out.heading
        );
        if let Some(l) = last {
            if (out.heading - l).abs() > std::f64::consts::PI {
                crossings += 1;
            }
        }
        last = Some(out.heading);
        let err = wrap_pi(out.heading - step.truth.heading).abs();
        // The error stays inside 5σ of the filter's own heading σ at every sample.
        assert!(
            err < 5.0 * out.heading_sigma,
            "step {i}: error {}′ vs σ {}′",
            err / ARCMIN,
            out.heading_sigma / ARCMIN
        );
        if i > 60_000 {
            max_err = max_err.max(err);
        }
    }
    (max_err, crossings)
}

#[test]
fn heading_wraps_at_north_for_a_vehicle_on_359_9_degrees() {
    let (max_err, crossings) = correction_run(359.9, vec![], 1.0);
    assert!(max_err < 10.0 * ARCMIN, "max error {}′", max_err / ARCMIN);
    // Yaw ±1° about 359.9° crosses north many times.
    assert!(crossings > 100, "only {crossings} crossings of north");
}

#[test]
fn heading_follows_a_turn_through_north() {
    let turns = vec![Turn {
        at_h: 0.5,
        to_heading_deg: 20.0,
        rate_deg_s: 0.5,
    }];
    let (max_err, crossings) = correction_run(340.0, turns, 1.0);
    assert!(max_err < 10.0 * ARCMIN, "max error {}′", max_err / ARCMIN);
    assert!(crossings >= 1);
}

#[test]
fn mode_switch_keeps_every_state_and_never_coincides_with_a_reset() {
    let mut sc = common::load("paper-fig3-calibration.toml");
    sc.time.duration_h = 0.5;
    let mut est = common::estimator(&sc);
    let steps: Vec<_> = common::simulator(&sc).collect();
    let first = common::feed(&mut est, &steps[0]).unwrap();
    assert_eq!(first.mode, Mode::Calibration);
    assert!(first.mode_change.is_some());
    let n = steps.len();
    for s in &steps[1..n / 2] {
        common::feed(&mut est, s).unwrap();
    }
    // Switch on a step without a measurement: nothing but the mode may change.
    let mut i = n / 2;
    while steps[i].aiding.is_some() {
        i += 1;
    }
    let before = est.snapshot();
    let p_before = *est.covariance().matrix();
    est.set_mode(Mode::Correction).unwrap();
    let out = common::feed(&mut est, &steps[i]).unwrap();
    assert_eq!(out.mode, Mode::Correction);
    let after = est.snapshot();
    assert_eq!(before.coefficients, after.coefficients);
    assert_eq!(before.misalignment, after.misalignment);
    assert_eq!(
        before.c_enh, after.c_enh,
        "C_ENH must be kept at the switch"
    );
    assert_eq!(p_before, *est.covariance().matrix());
    // A reset and a switch requested together: the reset step keeps the mode.
    est.reset_filter();
    est.set_mode(Mode::Calibration).unwrap();
    let out = common::feed(&mut est, &steps[i + 1]).unwrap();
    assert!(out.reset);
    assert_eq!(out.mode, Mode::Correction);
    assert!(out.mode_change.is_none());
    let out = common::feed(&mut est, &steps[i + 2]).unwrap();
    assert_eq!(out.mode, Mode::Calibration);
    assert!(out.mode_change.is_some());
}

#[test]
fn deferred_heading_sigma_is_the_steps_bit_for_bit_and_leaves_the_core_the_same() {
    let mut sc = common::load("paper-fig3-calibration.toml");
    sc.time.duration_h = 1.0;
    sc.filter.switch_to_correction_at_h = None;
    let mut full = common::estimator(&sc);
    let mut lean = common::estimator(&sc);
    assert_eq!(lean.heading_sigma(), None);
    let switch_at = sc.working_steps() / 2;
    let mut compared = 0;
    for (i, step) in common::simulator(&sc).enumerate() {
        if i as u64 == switch_at {
            full.set_mode(Mode::Correction).unwrap();
            lean.set_mode(Mode::Correction).unwrap();
        }
        let a = common::feed(&mut full, &step).unwrap();
        common::give_aiding(&mut lean, &step);
        let b = lean.step_deferred(&common::esg_input(&step)).unwrap();
        assert_eq!(a.heading.to_bits(), b.heading.to_bits(), "step {i}");
        // Asked at some steps only, as the in-process drive does.
        if i % 7 == 0 || step.is_measurement() {
            let sigma = lean.heading_sigma().unwrap();
            assert_eq!(a.heading_sigma.to_bits(), sigma.to_bits(), "step {i}");
            assert_eq!(a, b.with_sigma(sigma), "step {i}");
            compared += 1;
        }
    }
    assert!(compared > 50_000 && full.mode() == Mode::Correction);
    // Debug text: the innovations hold NaN (a 1-D update), which `==` never matches.
    let (a, b) = (full.export_state(), lean.export_state());
    assert!(format!("{a:?}") == format!("{b:?}"), "the cores differ");
}
