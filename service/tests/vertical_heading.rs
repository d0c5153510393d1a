//! The heading through the IMU vertical (docs/vertical.md §5–§7): the paper's correction
//! scenario (moored, 59.93° N, coarse start 100′ off) with `[imu] grade = "fog"` or `"mems"`,
//! the IMU 5 m up the mast, the core driven as the service drives it (payloads → conversions),
//! roll and pitch from [`ImuVertical`], the ESG filter's roll/pitch σ from the vertical's σ
//! and its consider state from the vertical's tilt covariance (docs/vertical.md §6;
//! the augmented covariance positive definite at every update), the triad heading fed back to
//! the vertical's azimuth. The truth is read only to score.
//! `VERT_HOURS` sets the run's length (default 8 h; scores over the last 40 %), `VERT_SEEDS`
//! the seeds (default `1`, e.g. `1,2,3,4,5`).

mod common;

use esg_model::earth::{wrap_pi, ARCMIN, ARCSEC};
use sensors_sim::payloads::{aiding_sample, esg_sample, imu_sample};
use sensors_sim::scenario::Scenario;
use ssgc_service::core::estimator::FilterTuning;
use ssgc_service::core::vertical::config::{ImuGrade, VerticalConfig};
use ssgc_service::core::vertical::ImuVertical;
use ssgc_service::pipeline::convert;
use ssgc_service::pipeline::vertical::Vertical;

#[derive(Debug)]
struct Figures {
    per_sample_rms_arcmin: f64,
    ten_min_rms_arcmin: f64,
    within_5_arcmin_h: f64,
    heading_inside: f64,
    #[allow(dead_code)] // printed
    tilt_rms_arcsec: f64,
    tilt_inside: f64,
}

fn scenario(grade: &str, seed: u64, hours: f64) -> Scenario {
    let path = format!(
        "{}/../scenarios/paper-fig3-correction.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut text = std::fs::read_to_string(path).unwrap();
    if grade != "given" {
        text = text.replace(
            "[imu]\n",
            &format!("[imu]\ngrade = \"{grade}\"\nlever_arm_m = [0, 0, 5]\n"),
        );
    }
    let mut sc = Scenario::from_toml_str(&text).unwrap();
    sc.seed = seed;
    sc.time.duration_h = hours;
    sc
}

fn seeds() -> Vec<u64> {
    std::env::var("VERT_SEEDS")
        .unwrap_or_else(|_| "1".to_string())
        .split(',')
        .map(|s| s.trim().parse().unwrap())
        .collect()
}

fn run(grade: ImuGrade, name: &str, seed: u64) -> Figures {
    let started = std::time::Instant::now();
    let hours: f64 = std::env::var("VERT_HOURS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(8.0);
    let sc = scenario(name, seed, hours);
    let mut est = common::estimator(&sc);
    let mut vertical = VerticalConfig::for_grade(grade, [0.0, 0.0, 5.0]).map(|cfg| {
        Vertical::Imu(Box::new(ImuVertical::new(
            cfg,
            sc.site.lat_deg.to_radians(),
            0.0,
        )))
    });
    let (mut spd_checked, mut spd_failed) = (0u64, 0u64);
    let t0 = sc.epoch_ns();
    let score_from_s = 0.6 * hours * 3600.0;
    let mut window: Vec<f64> = Vec::new();
    let (mut ten_min, mut per_sample) = (Vec::new(), Vec::new());
    let (mut within_5, mut last_outside_5) = (None::<f64>, 0.0_f64);
    let (mut h_in, mut h_n, mut t_sq, mut t_in, mut t_n) = (0u64, 0u64, 0.0, 0u64, 0u64);
    let mut sigma_in_force = est.tuning().roll_pitch_sigma;
    for step in common::simulator(&sc) {
        if let (Some(v), Some(imu)) = (&mut vertical, &step.imu) {
            v.on_imu(&convert::imu_input(&imu_sample(imu)));
        }
        if let Some(a) = &step.aiding {
            let aid = convert::aiding_input(&aiding_sample(a));
            est.aiding(&aid);
            if let Some(v) = &mut vertical {
                v.on_aiding(&aid);
                est.set_vertical_tilt_covariance(v.correlated_covariance(), v.heading());
                if let Some((variance, tau_s)) = v.tilt_wander() {
                    est.set_vertical_tilt_wander(variance, tau_s);
                }
            }
        }
        let mut input = convert::esg_input(&esg_sample(&step.esg));
        let mut sol = None;
        if let Some(v) = &mut vertical {
            let s = v.solution(&input, true);
            input.roll = s.roll;
            input.pitch = s.pitch;
            let sigma = s.sigma_roll.max(s.sigma_pitch);
            if (sigma / sigma_in_force - 1.0).abs() > 0.01 {
                sigma_in_force = sigma;
                est.set_tuning(FilterTuning {
                    roll_pitch_sigma: sigma,
                    ..*est.tuning()
                });
            }
            sol = Some(s);
        }
        let Ok(out) = est.step(&input) else { continue };
        if let Some(v) = &mut vertical {
            // As the pipeline: only a well-conditioned triad aids the IMU's heading.
            if !out.degraded && est.heading_mappable() {
                let sigma_state = est
                    .heading_state_variance()
                    .map_or(out.heading_sigma, f64::sqrt);
                v.on_heading(out.heading, out.heading_sigma, sigma_state);
            }
        }
        if !step.is_measurement() {
            continue;
        }
        if est.covariance().consider().is_some() {
            spd_checked += 1;
            let a = est.covariance().augmented();
            let symmetric = (a - a.transpose()).abs().max() <= 1e-12 * a.abs().max();
            spd_failed += u64::from(!symmetric || a.cholesky().is_none());
        }
        let t_s = (step.esg.t_ns - t0) as f64 * 1e-9;
        let err = wrap_pi(out.heading - step.truth.heading);
        window.push(err);
        if window.len() == 600 {
            let mean = window.iter().sum::<f64>() / 600.0;
            if mean.abs() > 5.0 * ARCMIN {
                last_outside_5 = t_s;
                within_5 = None;
            } else if within_5.is_none() {
                within_5 = Some(last_outside_5);
            }
            if t_s >= score_from_s {
                ten_min.push(mean);
            }
            window.clear();
        }
        if t_s >= 7200.0 {
            h_n += 1;
            h_in += u64::from(err.abs() <= 3.0 * out.heading_sigma);
            if let Some(s) = sol {
                for (e, sg) in [
                    (wrap_pi(s.roll - step.truth.roll), s.sigma_roll),
                    (wrap_pi(s.pitch - step.truth.pitch), s.sigma_pitch),
                ] {
                    t_n += 1;
                    t_in += u64::from(e.abs() <= 3.0 * sg);
                    t_sq += e * e;
                }
            }
        }
        if t_s >= score_from_s {
            per_sample.push(err);
        }
    }
    let rms = |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt();
    let f = Figures {
        per_sample_rms_arcmin: rms(&per_sample) / ARCMIN,
        ten_min_rms_arcmin: rms(&ten_min) / ARCMIN,
        within_5_arcmin_h: within_5.unwrap_or(f64::NAN) / 3600.0,
        heading_inside: h_in as f64 / h_n as f64,
        tilt_rms_arcsec: (t_sq / t_n.max(1) as f64).sqrt() / ARCSEC,
        tilt_inside: t_in as f64 / t_n.max(1) as f64,
    };
    eprintln!(
        "{name} seed {seed} ({hours} h, {:.1} s): {f:?}",
        started.elapsed().as_secs_f64()
    );
    if let Some(Vertical::Imu(v)) = &vertical {
        eprintln!("  vertical counters {:?}", v.filter().counters());
        // The consider state is in force after leveling, and P_a stays SPD.
        assert!(spd_checked > 0);
    }
    assert_eq!(
        spd_failed, 0,
        "augmented P not SPD at {spd_failed} of {spd_checked}"
    );
    f
}

/// Over the seeds: ±3σ containment of heading and tilt pooled ≥ 99 % (≥ 98 % per seed: a
/// seed's constant tilt of 1.8σ puts 1 % of its samples beyond 3σ), the heading RMS pooled.
fn pooled(grade: ImuGrade, name: &str) -> (Vec<Figures>, f64, f64, f64, f64) {
    let figures: Vec<Figures> = seeds().into_iter().map(|s| run(grade, name, s)).collect();
    let n = figures.len() as f64;
    let mean = |f: &dyn Fn(&Figures) -> f64| figures.iter().map(f).sum::<f64>() / n;
    let rms = |f: &dyn Fn(&Figures) -> f64| {
        (figures.iter().map(|x| f(x).powi(2)).sum::<f64>() / n).sqrt()
    };
    let heading_inside = mean(&|f| f.heading_inside);
    let tilt_inside = mean(&|f| f.tilt_inside);
    let per_sample = rms(&|f| f.per_sample_rms_arcmin);
    let ten_min = rms(&|f| f.ten_min_rms_arcmin);
    eprintln!(
        "{name} over {n} seeds: heading per-sample RMS {per_sample:.3}′, 10-min-mean RMS \
         {ten_min:.3}′, inside ±3σ heading {:.2} % tilt {:.2} %",
        100.0 * heading_inside,
        100.0 * tilt_inside
    );
    for f in &figures {
        assert!(f.heading_inside >= 0.98, "{f:?}");
    }
    (figures, heading_inside, tilt_inside, per_sample, ten_min)
}

#[test]
fn fog_vertical_heading_on_the_paper_correction_scenario() {
    let (figures, heading_inside, tilt_inside, per_sample, ten_min) = pooled(ImuGrade::Fog, "fog");
    assert!(heading_inside >= 0.99 && tilt_inside >= 0.99);
    // The bounds, on the seeds' RMS (the budget's constant offset of σ 0.67′ is
    // beyond 1′ on some seeds, §7).
    assert!(per_sample <= 1.5, "{per_sample}");
    assert!(ten_min <= 1.0, "{ten_min}");
    for f in &figures {
        assert!(f.within_5_arcmin_h <= 2.0, "{f:?}");
    }
}

#[test]
fn mems_vertical_heading_is_honest() {
    let (_, heading_inside, tilt_inside, _, _) = pooled(ImuGrade::Mems, "mems");
    assert!(heading_inside >= 0.99 && tilt_inside >= 0.99);
}

#[test]
#[ignore = "the comparison run of the given vertical; run with --ignored"]
fn given_vertical_heading_for_comparison() {
    let (_, heading_inside, _, _, _) = pooled(ImuGrade::Given, "given");
    assert!(heading_inside >= 0.99);
}
