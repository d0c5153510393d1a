//! Tests of the truth model, the motion and the sensors against independent computations.

use core::f64::consts::{PI, TAU};

use esg_model::chain::{
    body_from_case, geographic_from_body, inertial_from_geographic, pickoff_from_case,
};
use esg_model::earth::{sidereal_angle, wrap_pi, ARCMIN, ARCSEC, G0};
use esg_model::gyro::drift_inertial;
use esg_model::{Case, Geographic, HarmonicDriftModel, Inertial, Vec3};
use nalgebra::Vector3;

use crate::motion::MotionProfile;
use crate::scenario::Scenario;
use crate::sensors::{HeadingKind, SensorModel};
use crate::simulator::Simulator;
use crate::truth::TruthModel;

const PAPER_ESG: &str = "k0 = 3.7\nk1N = 0.1\nk2 = -1\nk3N = 0.2\nk4 = 3.72\nk5N = 0.3\n\
    mu12 = 0.2\nmu23 = 0.2\nmu31 = 0.2\nnu12 = 0.1\nnu23 = 0.1\nnu31 = 0.1\n";
const ZERO_ESG: &str = "k0 = 0\nk1N = 0\nk2 = 0\nk3N = 0\nk4 = 0\nk5N = 0\n\
    mu12 = 0\nmu23 = 0\nmu31 = 0\nnu12 = 0\nnu23 = 0\nnu31 = 0\n";

/// A scenario of `duration_h` at 59.93° N with the given `[esg]` body and extra tables.
fn scenario(duration_h: f64, esg: &str, extra: &str) -> Scenario {
    let text = format!(
        "seed = 7\n[time]\nepoch_utc = \"2026-03-20T00:00:00Z\"\nduration_h = {duration_h}\n\
         [site]\nlat_deg = 59.93\nlon_deg = 30.3\n[esg]\n{esg}\n{extra}"
    );
    Scenario::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}"))
}

const ROLLING: &str = "[motion]\nheading_deg = 30\nspeed_kn = 12\nroll_amp_deg = 5\n\
    roll_period_s = 10\npitch_amp_deg = 2\npitch_period_s = 7\nyaw_amp_deg = 1\nyaw_period_s = 15\n\
    [[motion.turns]]\nat_h = 0.02\nto_heading_deg = 300\nrate_deg_s = 3\n";

const NOISY: &str = "pickoff_noise_arcsec = 15\n[imu]\nroll_pitch_noise_arcsec = 30\n\
    accel_noise_mps2 = 0.001\n[aiding]\nposition_noise_m = 10\nref_heading_noise_arcmin = 10\n";

/// (1) Without drift the spin axis does not move at all, whatever the vehicle does.
#[test]
fn zero_drift_leaves_the_spin_axis_fixed_for_an_hour() {
    let s = scenario(
        1.0,
        &format!("{ZERO_ESG}misalignment_arcmin = [10, -10, 10]"),
        ROLLING,
    );
    let mut truth = TruthModel::new(&s);
    let h0 = truth.epoch().h1_inertial;
    assert_eq!(h0.to_array(), [0.0, 0.0, -1.0]);
    for _ in 1..s.working_steps() {
        let e = truth.step();
        assert_eq!(e.h1_inertial, h0);
        assert_eq!(e.drift_inertial.to_array(), [0.0; 3]);
    }
    // The vehicle did move, turn and roll meanwhile.
    let last = truth.epoch();
    assert!(
        (last.heading.to_degrees() - 300.0).abs() < 1.5,
        "{}",
        last.heading
    );
    assert!(last.lat > 59.93_f64.to_radians());
}

/// The spin axis stays unit with drift (and with a coefficient random walk) over an hour of a
/// moving, rolling vehicle.
#[test]
fn spin_axis_stays_unit_with_drift() {
    let esg = format!(
        "{PAPER_ESG}c_enh_deg_h = [0.01, -0.01, 0.02]\ndrift_random_walk_deg_h_per_sqrt_h = 0.01"
    );
    let s = scenario(1.0, &esg, ROLLING);
    let mut truth = TruthModel::new(&s);
    let mut worst: f64 = 0.0;
    for _ in 1..s.working_steps() {
        worst = worst.max((truth.step().h1_inertial.norm() - 1.0).abs());
    }
    assert!(worst < 1e-15, "{worst:e}");
    let k = truth.epoch().coefficients_deg_h;
    assert_ne!(k, s.coefficients_deg_h(), "random walk did not act");
    assert!((k[0] - 3.7).abs() < 0.1);
}

/// The drift ω^i of (9) built independently from the esg-model chain at time `t_s` for a still
/// level vehicle at the site.
fn independent_drift(s: &Scenario, h1: &Vec3<Inertial>, t_s: f64) -> Vec3<Inertial> {
    let lat = s.site.lat_deg.to_radians();
    let lon = s.site.lon_deg.to_radians();
    let heading = s.motion.heading_deg.to_radians();
    let t_ns = s.epoch_ns() + (t_s * 1e9).round() as u64;
    let c_i_h = inertial_from_geographic(lat, lon, sidereal_angle(t_ns));
    let c_h_c = geographic_from_body(heading, 0.0, 0.0);
    let psi = TAU * (t_s / s.esg.modulation_period_s).fract();
    let c_c_kp = body_from_case((-heading).rem_euclid(TAU), lat, psi);
    let c_i_kp = c_i_h * c_h_c * c_c_kp;
    let g = crate::motion::normal_gravity(lat, 0.0);
    let n_kp: Vec3<Case> =
        c_c_kp.transpose() * (c_h_c.transpose() * Vec3::<Geographic>::new(0.0, 0.0, g / G0));
    let h_kp = c_i_kp.transpose() * *h1;
    drift_inertial(
        &HarmonicDriftModel,
        &s.coefficients_deg_h(),
        &s.c_enh_deg_h(),
        &h_kp,
        &n_kp,
        &c_i_kp,
        &c_i_h,
    )
}

/// (2) Still vehicle: over 1 h the motion of h1 is the integral of the analytic rate ω⊥ × h
/// (ω from an independent construction of the chain); locally the finite-difference rate is
/// ω × h.
#[test]
fn spin_axis_follows_the_analytic_drift_rate() {
    let s = scenario(
        1.0,
        &format!("{PAPER_ESG}c_enh_deg_h = [0.01, -0.01, 0.02]"),
        "",
    );
    let mut truth = TruthModel::new(&s);
    let dt = truth.dt();
    let mut history = Vec::with_capacity(s.working_steps() as usize);
    history.push(truth.epoch().h1_inertial);
    for _ in 1..=s.working_steps() {
        history.push(truth.step().h1_inertial);
    }
    let duration = s.working_steps() as f64 * dt;

    // Local rate: central difference over ±1 s against ω × h, at times across the hour.
    let mut worst: f64 = 0.0;
    let steps = (1.0 / dt).round() as usize;
    for k in (steps..history.len() - steps).step_by(37_003) {
        let rate = (history[k + steps] - history[k - steps]).scale(1.0 / (2.0 * steps as f64 * dt));
        let t = k as f64 * dt;
        let analytic = independent_drift(&s, &history[k], t).cross(&history[k]);
        worst = worst.max((rate - analytic).norm() / analytic.norm());
    }
    assert!(worst < 1e-3, "local rate relative error {worst:e}");

    // Whole hour: RK4 of dh/dt = ω(t, h) × h with a 1 s step on the independent chain.
    let mut h = history[0];
    let n = duration.round() as usize;
    let step = duration / n as f64;
    let f = |t: f64, h: &Vec3<Inertial>| independent_drift(&s, h, t).cross(h);
    for i in 0..n {
        let t = i as f64 * step;
        let k1 = f(t, &h);
        let k2 = f(t + step / 2.0, &(h + k1.scale(step / 2.0)));
        let k3 = f(t + step / 2.0, &(h + k2.scale(step / 2.0)));
        let k4 = f(t + step, &(h + k3.scale(step)));
        h = (h + (k1 + k2.scale(2.0) + k3.scale(2.0) + k4).scale(step / 6.0)).normalize();
    }
    let simulated = *history.last().unwrap() - history[0];
    let reference = h - history[0];
    let relative = (simulated - reference).norm() / reference.norm();
    eprintln!(
        "|Δh| over 1 h = {:.3e} rad; local rate relative error {worst:.2e}; \
         whole hour vs RK4 {relative:.2e}",
        reference.norm()
    );
    assert!(reference.norm() > 1e-4, "the drift must move h1 measurably");
    assert!(relative < 1e-6, "{relative:e}");
}

/// (3) The noise-free pickoff reading is `C^kn_kp C^kp_i h1^i` and unit.
#[test]
fn noise_free_pickoff_reading_is_the_chain_image_of_h1() {
    let esg =
        format!("{PAPER_ESG}misalignment_arcmin = [10, -8, 6]\nc_enh_deg_h = [0.01, -0.01, 0.02]");
    let s = scenario(0.1, &esg, ROLLING);
    let mut sim = Simulator::new(&s);
    let delta = s.misalignment_rad();
    while let Some(step) = sim.next_step() {
        let t = &step.truth;
        let c_i_kp = inertial_from_geographic(t.lat, t.lon, sidereal_angle(t.t_ns))
            * geographic_from_body(t.heading, t.pitch, t.roll)
            * body_from_case(t.mount_azimuth, t.mount_tilt, t.case_angle);
        let expected = pickoff_from_case(&delta) * (c_i_kp.transpose() * t.h1_inertial);
        let reading = step.esg.h1_pickoff;
        assert!(
            (reading - expected).norm() < 1e-12,
            "{reading:?} vs {expected:?}"
        );
        assert!((reading.norm() - 1.0).abs() < 1e-12);
        // Noise-free: the IMU and accelerometers pass the truth through.
        assert_eq!(step.esg.roll, t.roll);
        assert_eq!(step.esg.specific_force, t.specific_force_body);
    }
}

/// At installation the case axis zkp is on the south celestial pole, and so is h1.
#[test]
fn installation_puts_the_case_axis_on_the_south_pole() {
    let s = scenario(0.1, PAPER_ESG, ROLLING);
    let truth = TruthModel::new(&s);
    let e = truth.epoch();
    let z_case = e.inertial_from_case * Vec3::<Case>::new(0.0, 0.0, 1.0);
    assert!((z_case - Vec3::new(0.0, 0.0, -1.0)).norm() < 1e-15);
    assert!((e.h1_case().z() - 1.0).abs() < 1e-15);
    assert!((e.mount_azimuth - (TAU - 30f64.to_radians())).abs() < 1e-15);
    assert_eq!(e.mount_tilt, 59.93f64.to_radians());
}

/// Specific force: gravity up for a still level vehicle; the centripetal v · dC/dt to starboard
/// in a starboard turn.
#[test]
fn specific_force_of_still_and_turning_vehicle() {
    let s = scenario(0.1, PAPER_ESG, "");
    let e = *TruthModel::new(&s).epoch();
    let g = crate::motion::normal_gravity(e.lat, 0.0);
    assert!((e.specific_force_body - Vec3::new(0.0, 0.0, g)).norm() < 1e-12);
    assert!((g - 9.8192).abs() < 1e-3, "{g}");

    let turning = "[motion]\nheading_deg = 10\nspeed_kn = 20\n[[motion.turns]]\nat_h = 0\n\
                   to_heading_deg = 100\nrate_deg_s = 1\n";
    let s = scenario(0.1, PAPER_ESG, turning);
    let mut truth = TruthModel::new(&s);
    for _ in 0..3000 {
        truth.step();
    }
    let e = truth.epoch();
    let expected = 20.0 * crate::motion::KNOT_MPS * 1f64.to_radians();
    let f = e.specific_force_body;
    // Starboard (xc) acceleration toward the inside of the turn, plus ≈ 1e-3 m/s² Coriolis.
    assert!((f.x() - expected).abs() < 2e-3, "{} vs {expected}", f.x());
    assert!(f.y().abs() < 2e-3);
}

/// (4) A turn through north takes the short way, wraps into [0, 2π) and ends on the target.
#[test]
fn turn_through_north_wraps_and_ends_at_the_target() {
    for (from, to, sign) in [
        (350.0, 20.0, 1.0),
        (20.0, 350.0, -1.0),
        (340.0, 190.0, -1.0),
    ] {
        let motion = format!(
            "[motion]\nheading_deg = {from}\n[[motion.turns]]\nat_h = 0.01\nto_heading_deg = {to}\n\
             rate_deg_s = 2\n"
        );
        let s = scenario(0.1, ZERO_ESG, &motion);
        let profile = MotionProfile::new(&s);
        let mut previous = profile.attitude(0.0).heading;
        assert!((previous - f64::to_radians(from)).abs() < 1e-12);
        let mut turned = 0.0;
        for i in 1..=12_000 {
            let h = profile.attitude(i as f64 * 0.01).heading;
            assert!((0.0..TAU).contains(&h), "{h}");
            let step = wrap_pi(h - previous);
            assert!(step * sign >= 0.0, "turned the wrong way at {i}: {step}");
            assert!(step.abs() <= 2f64.to_radians() * 0.01 + 1e-12);
            turned += step;
            previous = h;
        }
        let expected = wrap_pi(f64::to_radians(to) - f64::to_radians(from));
        assert!((turned - expected).abs() < 1e-9, "{turned} vs {expected}");
        assert!((previous - f64::to_radians(to)).abs() < 1e-12, "{previous}");
        let turn = profile.turns()[0];
        assert!((turn.end_s - turn.start_s - expected.abs().to_degrees() / 2.0).abs() < 1e-9);
    }
}

/// Yaw, pitch and roll are the configured sines; the heading with yaw wraps across north.
#[test]
fn rolling_follows_the_configured_sines() {
    let motion = "[motion]\nheading_deg = 0.5\nroll_amp_deg = 5\nroll_period_s = 10\n\
                  pitch_amp_deg = 2\npitch_period_s = 7\nyaw_amp_deg = 1\nyaw_period_s = 15\n";
    let s = scenario(0.1, ZERO_ESG, motion);
    let profile = MotionProfile::new(&s);
    let a = profile.attitude(2.5);
    assert!((a.roll - 5f64.to_radians()).abs() < 1e-12);
    let a = profile.attitude(1.75);
    assert!((a.pitch - 2f64.to_radians()).abs() < 1e-12);
    let a = profile.attitude(11.25); // yaw at −1°: heading −0.5° → 359.5°
    assert!(
        (a.heading - 359.5f64.to_radians()).abs() < 1e-12,
        "{}",
        a.heading
    );
    assert_eq!(a.course, 0.5f64.to_radians());
}

/// Position integration: due north at 10 kn for an hour moves 10 nautical miles of meridian.
#[test]
fn position_integrates_on_the_ellipsoid() {
    let s = scenario(1.0, ZERO_ESG, "[motion]\nheading_deg = 0\nspeed_kn = 10\n");
    let mut sim = Simulator::new(&s);
    let first = sim.next_step().unwrap().truth;
    let last = sim.last().unwrap().truth;
    let (m, _) = esg_model::earth::radii_of_curvature(0.5 * (first.lat + last.lat));
    let distance = (last.lat - first.lat) * m;
    let expected = 18_520.0 * (last.t_s / 3600.0);
    assert!(
        (distance - expected).abs() < 0.01,
        "{distance} vs {expected}"
    );
    assert!((last.lon - first.lon).abs() < 1e-15);
}

/// (5) The same seed gives bit-identical output; another seed does not; one noise level does
/// not change another source's numbers.
#[test]
fn same_seed_is_bit_identical() {
    let esg = format!("{PAPER_ESG}drift_random_walk_deg_h_per_sqrt_h = 0.01\n{NOISY}");
    let s = scenario(0.05, &esg, ROLLING);
    let run = |s: &Scenario| Simulator::new(s).collect::<Vec<_>>();
    let (a, b) = (run(&s), run(&s));
    assert_eq!(a.len(), b.len());
    let bits = |v: [f64; 3]| v.map(f64::to_bits);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(
            bits(x.esg.h1_pickoff.to_array()),
            bits(y.esg.h1_pickoff.to_array())
        );
        assert_eq!(
            bits(x.truth.h1_inertial.to_array()),
            bits(y.truth.h1_inertial.to_array())
        );
        assert_eq!(x.esg.roll.to_bits(), y.esg.roll.to_bits());
        assert_eq!(
            x.aiding.map(|r| (r.lat.to_bits(), r.heading.to_bits())),
            y.aiding.map(|r| (r.lat.to_bits(), r.heading.to_bits()))
        );
        assert_eq!(x, y);
    }

    let mut other = s.clone();
    other.seed += 1;
    let c = run(&other);
    assert_ne!(a[10].esg.h1_pickoff, c[10].esg.h1_pickoff);

    // Louder accelerometers: pickoff, roll/pitch and aiding noise unchanged.
    let mut louder = s.clone();
    louder.imu.accel_noise_mps2 = 0.01;
    let d = run(&louder);
    for (x, y) in a.iter().zip(&d) {
        assert_eq!(x.esg.h1_pickoff, y.esg.h1_pickoff);
        assert_eq!(x.esg.pitch, y.esg.pitch);
        assert_eq!(x.aiding, y.aiding);
        assert_ne!(x.esg.specific_force, y.esg.specific_force);
    }
}

/// Sample standard deviation.
fn std(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
}

/// (6) Noise statistics over 20000 samples: within 5 % of the configured σ.
#[test]
fn noise_statistics_match_the_configuration() {
    let esg = format!("{PAPER_ESG}misalignment_arcmin = [10, -10, 10]\n{NOISY}");
    let s = scenario(0.1, &esg, ROLLING);
    let mut truth = TruthModel::new(&s);
    let mut sensors = SensorModel::new(&s);
    let n = 20_000;
    let (mut p1, mut p2, mut roll, mut ax, mut lat, mut heading) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    for _ in 0..n {
        let e = *truth.step();
        let clean = e.h1_pickoff().v;
        let reading = sensors.esg(&e);
        // Two axes perpendicular to the clean reading.
        let e1 = clean.cross(&Vector3::x()).normalize();
        let e2 = clean.cross(&e1);
        let d = reading.h1_pickoff.v - clean;
        p1.push(d.dot(&e1));
        p2.push(d.dot(&e2));
        roll.push(reading.roll - e.roll);
        ax.push(reading.specific_force.x() - e.specific_force_body.x());
        let aiding = sensors.aiding(&e);
        let (m, _) = esg_model::earth::radii_of_curvature(e.lat);
        lat.push((aiding.lat - e.lat) * m);
        heading.push(wrap_pi(aiding.heading - e.heading));
        assert_eq!(aiding.heading_kind, HeadingKind::Reference);
    }
    let check = |name: &str, x: &[f64], sigma: f64| {
        let ratio = std(x) / sigma;
        assert!((ratio - 1.0).abs() < 0.05, "{name}: std/σ = {ratio}");
    };
    check("pickoff 1", &p1, 15.0 * ARCSEC);
    check("pickoff 2", &p2, 15.0 * ARCSEC);
    check("roll", &roll, 30.0 * ARCSEC);
    check("accel x", &ax, 0.001);
    check("latitude", &lat, 10.0);
    check("ref heading", &heading, 10.0 * ARCMIN);
}

/// Aiding: first message at t = 0, then every measurement period; the reference heading stops
/// at `ref_heading_until_h`; a correction-mode start sends the coarse heading instead.
#[test]
fn aiding_schedule_and_heading_kinds() {
    let s = scenario(0.01, PAPER_ESG, "[aiding]\nref_heading_until_h = 0.005\n");
    let steps: Vec<_> = Simulator::new(&s).collect();
    assert_eq!(steps.len() as u64, s.working_steps());
    let aiding: Vec<_> = steps.iter().filter_map(|s| s.aiding).collect();
    assert_eq!(aiding.len(), 36);
    assert_eq!(aiding[0].t_ns, s.epoch_ns());
    assert!(steps[0].aiding.is_some() && steps[100].aiding.is_some() && steps[99].aiding.is_none());
    for a in &aiding {
        let t = (a.t_ns - s.epoch_ns()) as f64 * 1e-9;
        let kind = if t < 18.0 {
            HeadingKind::Reference
        } else {
            HeadingKind::Unavailable
        };
        assert_eq!(a.heading_kind, kind, "t = {t}");
    }

    let correction = "[motion]\nheading_deg = 359\n[aiding]\nref_heading_until_h = 0\n\
                      [filter]\nmode = \"correction\"\ninitial_heading_error_arcmin = 100\n";
    let s = scenario(0.01, PAPER_ESG, correction);
    let first = Simulator::new(&s).next_step().unwrap().aiding.unwrap();
    assert_eq!(first.heading_kind, HeadingKind::Coarse);
    let expected = (359.0 + 100.0 / 60.0 - 360.0) * PI / 180.0;
    assert!(
        (first.heading - expected).abs() < 1e-12,
        "{}",
        first.heading
    );
    assert!((first.heading_sigma - 120.0 * ARCMIN).abs() < 1e-15);
}

/// Throughput of the whole simulator (truth + noisy sensors) on the paper's scenario:
/// `cargo test --release -p sensors-sim -- --ignored --nocapture throughput`.
#[test]
#[ignore]
fn throughput() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/paper-fig3-calibration.toml"
    );
    let s = Scenario::load(path).unwrap();
    let n = 2_000_000;
    let mut sim = Simulator::new(&s);
    let start = std::time::Instant::now();
    let mut check = 0.0;
    for _ in 0..n {
        let step = sim.next_step().unwrap();
        check += step.esg.h1_pickoff.x();
    }
    let elapsed = start.elapsed().as_secs_f64();
    let start = std::time::Instant::now();
    for k in 0..n {
        check += sidereal_angle(s.epoch_ns() + k * 10_000_000);
    }
    let sidereal = start.elapsed().as_secs_f64();
    eprintln!(
        "{n} steps in {elapsed:.3} s: {:.0} steps/s ({:.2} µs/step; sidereal_angle {:.0} ns/call) [{check:.3}]",
        n as f64 / elapsed,
        elapsed / n as f64 * 1e6,
        sidereal / n as f64 * 1e9,
    );
}

/// truth.csv: header of the contract, rows that read back bit for bit.
#[test]
fn truth_csv_rows_read_back_exactly() {
    use crate::truth_csv::{truth_csv_record, write_truth_header, write_truth_row};
    let esg =
        format!("{PAPER_ESG}misalignment_arcmin = [10, -8, 6]\nc_enh_deg_h = [0.01, -0.01, 0.02]");
    let s = scenario(0.03, &esg, ROLLING);
    let rows: Vec<_> = Simulator::new(&s)
        .filter(|s| s.is_measurement())
        .map(|s| s.truth)
        .collect();
    let mut writer = csv::Writer::from_writer(Vec::new());
    write_truth_header(&mut writer).unwrap();
    for row in &rows {
        write_truth_row(&mut writer, row).unwrap();
    }
    let bytes = writer.into_inner().unwrap();
    let mut reader = csv::Reader::from_reader(bytes.as_slice());
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    let expected = "t_s, heading_rad, pitch_rad, roll_rad, lat_rad, lon_rad, h1_x, h1_y, h1_z, \
        k0, k1N, k2, k3N, k4, k5N, mu12, mu23, mu31, nu12, nu23, nu31, delta1, delta2, delta3, \
        c_e, c_n, c_h";
    assert_eq!(header, expected.split(", ").collect::<Vec<_>>());
    let mut n = 0;
    for (record, truth) in reader.deserialize::<Vec<f64>>().zip(&rows) {
        assert_eq!(record.unwrap(), truth_csv_record(truth).to_vec());
        n += 1;
    }
    assert_eq!(n, rows.len());
    assert_eq!(n, 108);
}

mod allocations {
    //! A counting allocator for this test binary: per-thread counts, so tests running in
    //! parallel do not disturb each other.
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    struct Counting;

    thread_local! {
        static COUNT: Cell<u64> = const { Cell::new(0) };
    }

    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
            // SAFETY: forwarded unchanged to the system allocator.
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            // SAFETY: forwarded unchanged to the system allocator.
            unsafe { System.dealloc(ptr, layout) }
        }
    }

    #[global_allocator]
    static GLOBAL: Counting = Counting;

    /// Allocations made by this thread so far.
    pub fn count() -> u64 {
        COUNT.with(Cell::get)
    }
}

/// The working step allocates nothing.
#[test]
fn stepping_is_allocation_free() {
    let esg = format!("{PAPER_ESG}drift_random_walk_deg_h_per_sqrt_h = 0.01\n{NOISY}");
    let s = scenario(0.1, &esg, ROLLING);
    let mut sim = Simulator::new(&s);
    sim.next_step();
    let before = allocations::count();
    let mut steps = 0;
    while let Some(step) = sim.next_step() {
        std::hint::black_box(&step);
        steps += 1;
    }
    assert_eq!(steps, s.working_steps() - 1);
    assert_eq!(allocations::count() - before, 0);
}
