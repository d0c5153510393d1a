//! The core driven by the simulator library in-process (no bus): a rolling, noise-free
//! correction-mode run from an exact coarse heading with exact a-priori values must give the
//! true heading at every epoch (the prediction (8)–(9) and the fixed point are consistent with
//! the truth model).

mod common;

use esg_model::earth::wrap_pi;
use ssgc_service::core::estimator::Mode;

#[test]
fn noise_free_correction_heading_equals_truth() {
    let sc = common::load("noise-free-correction.toml");
    let mut est = common::estimator(&sc);
    let mut max_err: f64 = 0.0;
    let mut n = 0u64;
    for step in common::simulator(&sc) {
        let out = common::feed(&mut est, &step).expect("step");
        assert_eq!(out.mode, Mode::Correction);
        max_err = max_err.max(wrap_pi(out.heading - step.truth.heading).abs());
        n += 1;
    }
    assert_eq!(n, sc.working_steps());
    assert!(max_err < 1e-5, "max heading error {max_err:e} rad");
    eprintln!("max heading error over 1 h: {max_err:e} rad");
}
