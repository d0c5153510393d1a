//! The filter on short runs of the paper's scenarios, in-process: consistency and behaviour.
//! (The 50 h / 90 h reproductions are experiments, not tests.)

mod common;

use esg_model::earth::{wrap_pi, ARCMIN};

#[test]
#[ignore]
fn explore_calibration() {
    let mut sc = common::load("paper-fig3-calibration.toml");
    sc.time.duration_h = std::env::var("HOURS").ok().and_then(|v| v.parse().ok()).unwrap_or(2.0);
    let mut est = common::estimator(&sc);
    let spm = sc.steps_per_measurement();
    for (i, step) in common::simulator(&sc).enumerate() {
        let out = common::feed(&mut est, &step).unwrap();
        if step.is_measurement() && (i as u64 / spm) % 600 == 0 {
            let s = est.snapshot();
            let t = &step.truth;
            let e_k: Vec<String> = (0..12).map(|j| format!("{:+.4}/{:.4}", s.coefficients[j] - t.coefficients_deg_h[j], s.coefficient_sigmas[j])).collect();
            let e_d: Vec<String> = (0..3).map(|j| format!("{:+.2}/{:.2}", (s.misalignment[j] - t.misalignment_rad[j]) / ARCMIN, s.misalignment_sigmas[j] / ARCMIN)).collect();
            let e_c: Vec<String> = (0..3).map(|j| format!("{:+.4}/{:.4}", s.c_enh[j] - t.c_enh_deg_h[j], s.c_enh_sigmas[j])).collect();
            println!(
                "t={:.2}h K err {:+.3}′ σ {:.3}′ nis {:.2} gated {} upd {}\n  k {}\n  δ′ {}  C {}",
                t.t_s / 3600.0,
                wrap_pi(out.heading - t.heading) / ARCMIN,
                out.heading_sigma / ARCMIN,
                s.nis,
                s.gated,
                s.updates,
                e_k.join(" "),
                e_d.join(" "),
                e_c.join(" ")
            );
        }
    }
}

#[test]
#[ignore]
fn explore_correction() {
    let mut sc = common::load("paper-fig3-correction.toml");
    sc.time.duration_h = std::env::var("HOURS").ok().and_then(|v| v.parse().ok()).unwrap_or(6.0);
    if let Ok(lat) = std::env::var("LAT") {
        sc.site.lat_deg = lat.parse().unwrap();
    }
    let mut est = common::estimator(&sc);
    if let Ok(it) = std::env::var("ITER") {
        let mut t = *est.tuning();
        t.max_iterations = it.parse().unwrap();
        est.set_tuning(t);
    }
    let spm = sc.steps_per_measurement();
    let mut acc = (0.0, 0u32);
    for (i, step) in common::simulator(&sc).enumerate() {
        let out = common::feed(&mut est, &step).unwrap();
        acc.0 += wrap_pi(out.heading - step.truth.heading);
        acc.1 += 1;
        if step.is_measurement() && (i as u64 / spm) % 600 == 0 {
            let s = est.snapshot();
            let t = &step.truth;
            let e_c: Vec<String> = (0..3).map(|j| format!("{:+.4}/{:.4}", s.c_enh[j] - t.c_enh_deg_h[j], s.c_enh_sigmas[j])).collect();
            println!(
                "t={:.2}h K err {:+.3}′ 10-min mean {:+.3}′ σ {:.3}′ nis {:.2} gated {} upd {} it {} C {}",
                t.t_s / 3600.0,
                wrap_pi(out.heading - t.heading) / ARCMIN,
                acc.0 / acc.1 as f64 / ARCMIN,
                out.heading_sigma / ARCMIN,
                s.nis,
                s.gated,
                s.updates,
                est.last_update().iterations,
                e_c.join(" ")
            );
            acc = (0.0, 0);
        }
    }
}

#[test]
#[ignore]
fn explore_raw_errors() {
    let mut sc = common::load("paper-fig3-correction.toml");
    sc.time.duration_h = 1.0;
    sc.motion.heading_deg = 359.9;
    sc.filter.initial_heading_error_arcmin = 0.0;
    let mut est = common::estimator(&sc);
    let (mut s2, mut n, mut mx, mut tmx) = (0.0, 0.0, 0.0_f64, 0.0);
    let mut big = 0;
    for (i, step) in common::simulator(&sc).enumerate() {
        let out = common::feed(&mut est, &step).unwrap();
        let e = wrap_pi(out.heading - step.truth.heading) / ARCMIN;
        if i > 60_000 {
            s2 += e * e;
            n += 1.0;
            if e.abs() > 4.0 { big += 1; }
            if e.abs() > mx { mx = e.abs(); tmx = step.truth.t_s; }
        }
        if i % 30000 == 0 { println!("t {:.0} err {:+.2}′ σ {:.2}′ roll {:.2}°", step.truth.t_s, e, out.heading_sigma / ARCMIN, step.truth.roll.to_degrees()); }
    }
    println!("rms {:.3}′ max {:.3}′ at {:.1}s; >4′: {}", (s2 / n).sqrt(), mx, tmx, big);
}
