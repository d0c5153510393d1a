//! The IMU model of `[imu] grade = "mems" | "fog"` (docs/vertical.md §1–§2): the increments of
//! a still IMU are the Earth's rate and gravity in body axes, each error term has the preset's
//! statistics, the lever arm gives the rolling's tangential acceleration, the draws are
//! reproducible from the seed, and `given` leaves every other output as it was.

use esg_model::earth::{G0, OMEGA_EARTH, RAD_S_PER_DEG_H};
use nalgebra::Vector3;
use sensors_sim::imu::ImuModel;
use sensors_sim::motion::{body_from_geographic, normal_gravity};
use sensors_sim::payloads::imu_sample;
use sensors_sim::scenario::Scenario;
use sensors_sim::simulator::Simulator;

const BASE: &str = include_str!("data/short.toml");

/// Every error term off: the `[imu]` keys that zero a preset.
const NO_ERRORS: &str = "gyro_bias_deg_h = 0\ngyro_instability_deg_h = 0\narw_deg_per_sqrt_h = 0\n\
    accel_bias_ug = 0\naccel_instability_ug = 0\nvrw_mps_per_sqrt_h = 0\n\
    gyro_scale_factor_ppm = 0\naccel_scale_factor_ppm = 0\n\
    gyro_misalignment_urad = 0\naccel_misalignment_urad = 0\n";

/// The short scenario with `[imu]` extended by `imu` and the rolling replaced by `motion`.
fn scenario(imu: &str, motion: Option<&str>) -> Scenario {
    let mut text = BASE.replace("[imu]\n", &format!("[imu]\n{imu}\n"));
    if let Some(m) = motion {
        let start = text.find("[motion]").unwrap();
        let end = text.find("[esg]").unwrap();
        text.replace_range(start..end, &format!("[motion]\n{m}\n\n"));
    }
    Scenario::from_toml_str(&text).unwrap()
}

fn with_only(grade: &str, keep: &str) -> String {
    let zeroed: String = NO_ERRORS
        .lines()
        .filter(|l| !l.starts_with(keep) || keep.is_empty())
        .map(|l| format!("{l}\n"))
        .collect();
    format!("grade = \"{grade}\"\n{zeroed}")
}

fn mean_and_variance(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var)
}

#[test]
fn a_still_imu_measures_the_earth_rate_and_gravity_in_body_axes() {
    let sc = scenario(&with_only("fog", "arw"), Some("heading_deg = 30"));
    let sc = {
        // Only the random walks on.
        let mut sc = sc;
        sc.imu.vrw_mps_per_sqrt_h = None;
        sc.time.duration_h = 0.2;
        sc
    };
    let truth0 = Simulator::new(&sc).next().unwrap().truth;
    let c_c_h = body_from_geographic(&motion_attitude(&sc, 0.0));
    let lat = truth0.lat;
    let earth = c_c_h.m * Vector3::new(0.0, OMEGA_EARTH * lat.cos(), OMEGA_EARTH * lat.sin());
    let gravity = c_c_h.m * Vector3::new(0.0, 0.0, normal_gravity(lat, 0.0));
    let dt = 0.01;
    let (mut sum_theta, mut sum_v, mut n) = (Vector3::zeros(), Vector3::zeros(), 0.0_f64);
    for step in Simulator::new(&sc).take(60_000) {
        let Some(imu) = step.imu else { continue };
        // The true increments are exact (a still body: constant rate and force).
        let d = (imu.true_delta_theta / dt - earth).norm();
        assert!(d < 1e-17, "{d:e} {:?} {earth:?}", imu.true_delta_theta / dt);
        assert!((imu.true_delta_v / dt - gravity).norm() < 1e-12);
        sum_theta += imu.delta_theta;
        sum_v += imu.delta_v;
        n += 1.0;
    }
    assert_eq!(n, 59_999.0);
    // Within 4σ of the random walks over n samples.
    let arw = 0.005f64.to_radians() / 60.0 * dt.sqrt();
    let vrw = 0.01 / 60.0 * dt.sqrt();
    let theta_tol = 4.0 * arw / n.sqrt() / dt;
    let v_tol = 4.0 * vrw / n.sqrt() / dt;
    let mean_rate = sum_theta / n / dt;
    let mean_force = sum_v / n / dt;
    for i in 0..3 {
        assert!(
            (mean_rate[i] - earth[i]).abs() < theta_tol,
            "axis {i}: rate {:e} vs Earth {:e} (tol {theta_tol:e})",
            mean_rate[i],
            earth[i]
        );
        assert!(
            (mean_force[i] - gravity[i]).abs() < v_tol,
            "axis {i}: force {} vs gravity {} (tol {v_tol:e})",
            mean_force[i],
            gravity[i]
        );
    }
}

fn motion_attitude(sc: &Scenario, t: f64) -> sensors_sim::motion::Attitude {
    sensors_sim::motion::MotionProfile::new(sc).attitude(t)
}

#[test]
fn the_random_walks_have_the_presets_variance() {
    for (grade, arw_deg, vrw) in [("mems", 0.2_f64, 0.06), ("fog", 0.005, 0.01)] {
        let mut sc = scenario(&format!("grade = \"{grade}\"\n{NO_ERRORS}"), None);
        sc.imu.arw_deg_per_sqrt_h = None;
        sc.imu.vrw_mps_per_sqrt_h = None;
        let (mut theta, mut v) = (Vec::new(), Vec::new());
        for step in Simulator::new(&sc).take(40_001) {
            let Some(imu) = step.imu else { continue };
            let dtheta = imu.delta_theta - imu.true_delta_theta;
            let dv = imu.delta_v - imu.true_delta_v;
            theta.extend(dtheta.iter());
            v.extend(dv.iter());
        }
        // 120 000 values: the variance's relative σ is √(2/n) = 0.4 %.
        let dt: f64 = 0.01;
        let (m_theta, var_theta) = mean_and_variance(&theta);
        let (m_v, var_v) = mean_and_variance(&v);
        let expected_theta = (arw_deg.to_radians() / 60.0) * dt.sqrt();
        let expected_v = vrw / 60.0 * dt.sqrt();
        assert!(
            (var_theta.sqrt() / expected_theta - 1.0).abs() < 0.02,
            "{grade}: ARW σ {:e} vs {expected_theta:e}",
            var_theta.sqrt()
        );
        assert!(
            (var_v.sqrt() / expected_v - 1.0).abs() < 0.02,
            "{grade}: VRW σ {:e} vs {expected_v:e}",
            var_v.sqrt()
        );
        assert!(m_theta.abs() < 4.0 * expected_theta / (theta.len() as f64).sqrt());
        assert!(m_v.abs() < 4.0 * expected_v / (v.len() as f64).sqrt());
    }
}

#[test]
fn turn_on_biases_scale_factors_and_misalignments_have_the_presets_spread() {
    let base = scenario("grade = \"mems\"", None);
    let (mut gyro_bias, mut accel_bias, mut gyro_sf, mut accel_off) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for seed in 1..=300 {
        let mut sc = base.clone();
        sc.seed = seed;
        let imu = ImuModel::new(&sc).unwrap();
        let (bg, ba) = imu.turn_on_biases();
        let (mg, ma) = imu.error_matrices();
        gyro_bias.extend(bg.iter().map(|b| b / RAD_S_PER_DEG_H));
        accel_bias.extend(ba.iter().map(|b| b / (1e-6 * G0)));
        gyro_sf.extend((0..3).map(|i| (mg[(i, i)] - 1.0) * 1e6));
        accel_off.extend(
            (0..3)
                .flat_map(|i| (0..3).filter(move |j| *j != i).map(move |j| (i, j)))
                .map(|ij| ma[ij] * 1e6),
        );
    }
    // 900 (1800) values: the σ estimate's relative σ is 2.4 % (1.7 %); 4σ bounds.
    for (name, values, sigma) in [
        ("gyro turn-on bias (deg/h)", &gyro_bias, 20.0),
        ("accel turn-on bias (µg)", &accel_bias, 2000.0),
        ("gyro scale factor (ppm)", &gyro_sf, 500.0),
        ("accel misalignment (µrad)", &accel_off, 1000.0),
    ] {
        let (mean, var) = mean_and_variance(values);
        let n = values.len() as f64;
        assert!(
            (var.sqrt() / sigma - 1.0).abs() < 4.0 / (2.0 * n).sqrt(),
            "{name}: σ {} vs {sigma}",
            var.sqrt()
        );
        assert!(mean.abs() < 4.0 * sigma / n.sqrt(), "{name}: mean {mean}");
    }
}

#[test]
fn the_turn_on_bias_is_the_mean_error_of_the_increments() {
    let sc = scenario(&with_only("mems", "gyro_bias"), None);
    let sc = {
        let mut sc = sc;
        sc.imu.accel_bias_ug = None;
        sc
    };
    let imu = ImuModel::new(&sc).unwrap();
    let (bg, ba) = imu.turn_on_biases();
    for step in Simulator::new(&sc).take(1000) {
        let Some(r) = step.imu else { continue };
        assert!(((r.delta_theta - r.true_delta_theta) / 0.01 - bg).norm() < 1e-15);
        assert!(((r.delta_v - r.true_delta_v) / 0.01 - ba).norm() < 1e-12);
    }
}

#[test]
fn the_instability_is_a_gauss_markov_process_of_the_presets_sigma() {
    // The correlation time cut to 1 s so that 2000 s hold 2000 correlation times.
    let mut sc = scenario(
        &format!(
            "{}gyro_instability_time_s = 1\n",
            with_only("fog", "gyro_instability")
        ),
        None,
    );
    sc.time.duration_h = 2000.0 / 3600.0;
    let dt = 0.01;
    let sigma = 0.01 * RAD_S_PER_DEG_H;
    let series: Vec<f64> = Simulator::new(&sc)
        .filter_map(|s| s.imu)
        .map(|r| (r.delta_theta.x - r.true_delta_theta.x) / dt)
        .collect();
    let (mean, var) = mean_and_variance(&series);
    // With 2000 correlation times the σ estimate is good to ≈ 3 % (1σ).
    assert!(
        (var.sqrt() / sigma - 1.0).abs() < 0.12,
        "σ {:e} vs {sigma:e}",
        var.sqrt()
    );
    let lag = 100; // 1 s: the autocorrelation is e^-1.
    let n = series.len() - lag;
    let cov = (0..n)
        .map(|i| (series[i] - mean) * (series[i + lag] - mean))
        .sum::<f64>()
        / n as f64;
    let rho = cov / var;
    assert!((rho - (-1f64).exp()).abs() < 0.06, "ρ(τ) = {rho}");
}

#[test]
fn the_lever_arm_adds_the_rollings_tangential_acceleration() {
    // A 5° roll of 10 s period at 5 m up the mast: 5 · 0.0873 · (2π/10)² = 0.172 m/s².
    let motion = "heading_deg = 30\nroll_amp_deg = 5\nroll_period_s = 10";
    let centre = scenario(&format!("grade = \"fog\"\n{NO_ERRORS}"), Some(motion));
    let mast = scenario(
        &format!("grade = \"fog\"\n{NO_ERRORS}lever_arm_m = [0, 0, 5]\n"),
        Some(motion),
    );
    let mut peak: f64 = 0.0;
    for (a, b) in Simulator::new(&centre)
        .zip(Simulator::new(&mast))
        .take(2001)
    {
        let (Some(a), Some(b)) = (a.imu, b.imu) else {
            continue;
        };
        assert_eq!(a.delta_theta, b.delta_theta);
        let extra = (b.delta_v - a.delta_v) / 0.01;
        peak = peak.max(extra.x.abs());
    }
    let expected = 5.0 * 5f64.to_radians() * (core::f64::consts::TAU / 10.0).powi(2);
    assert!(
        (peak / expected - 1.0).abs() < 0.01,
        "peak {peak} vs {expected}"
    );
    assert!((0.15..0.2).contains(&peak));
}

#[test]
fn a_turn_off_the_step_grid_is_integrated_exactly() {
    // 30° at 1°/s from 36.00468 s (not a working instant): the course rate is a step inside a
    // period at both ends. Level and still otherwise: body z is up, ω_z = Ω sin φ − K̇.
    let motion = "heading_deg = 0\n[[motion.turns]]\nat_h = 0.0100013\nto_heading_deg = 30\n\
        rate_deg_s = 1";
    let sc = scenario(&format!("grade = \"fog\"\n{NO_ERRORS}"), Some(motion));
    let mut sum = 0.0;
    let mut lat = 0.0;
    let mut t_end = 0.0;
    for step in Simulator::new(&sc).take(8000) {
        lat = step.truth.lat;
        t_end = step.truth.t_s;
        if let Some(imu) = step.imu {
            sum += imu.true_delta_theta.z;
        }
    }
    let expected = OMEGA_EARTH * lat.sin() * t_end - 30f64.to_radians();
    assert!(
        (sum - expected).abs() < 1e-12,
        "Σ Δθ_z {sum} vs {expected} ({:e})",
        sum - expected
    );
}

#[test]
fn the_draws_are_reproducible_from_the_seed() {
    let sc = scenario("grade = \"mems\"\nlever_arm_m = [1, 2, 5]", None);
    let run = |sc: &Scenario| -> Vec<_> { Simulator::new(sc).take(300).map(|s| s.imu).collect() };
    assert_eq!(run(&sc), run(&sc));
    let mut other = sc.clone();
    other.seed += 1;
    assert_ne!(run(&sc), run(&other));
    for r in run(&sc).into_iter().flatten() {
        imu_sample(&r).validate().unwrap();
    }
}

#[test]
fn an_imu_changes_no_other_output_and_given_publishes_none() {
    let given = scenario("", None);
    let mems = scenario("grade = \"mems\"\nlever_arm_m = [0, 10, 5]", None);
    let mut imu_samples = 0;
    for (i, (a, b)) in Simulator::new(&given)
        .zip(Simulator::new(&mems))
        .take(3000)
        .enumerate()
    {
        assert_eq!(a.imu, None);
        assert_eq!(b.imu.is_some(), i > 0, "step {i}");
        assert_eq!((a.truth, a.esg, a.aiding), (b.truth, b.esg, b.aiding));
        imu_samples += usize::from(b.imu.is_some());
    }
    assert_eq!(imu_samples, 2999);
}

#[test]
fn strapdown_keys_need_an_imu_grade() {
    for key in ["gyro_bias_deg_h = 1", "lever_arm_m = [0, 0, 1]"] {
        let text = BASE.replace("[imu]\n", &format!("[imu]\n{key}\n"));
        let err = Scenario::from_toml_str(&text).unwrap_err().to_string();
        assert!(err.contains("imu.") && err.contains("mems"), "{err}");
    }
    let text = BASE.replace(
        "[imu]\n",
        "[imu]\ngrade = \"fog\"\ngyro_instability_time_s = 0\n",
    );
    let err = Scenario::from_toml_str(&text).unwrap_err().to_string();
    assert!(err.contains("imu.gyro_instability_time_s"), "{err}");
    let text = BASE.replace("[imu]\n", "[imu]\ngrade = \"tactical\"\n");
    assert!(Scenario::from_toml_str(&text).is_err());
}
