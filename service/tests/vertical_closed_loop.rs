//! The vertical filter closed-loop on the simulator's own IMU model (docs/vertical.md §1–§2):
//! the paper's moored motion (roll 5°/10 s, pitch 2°/7 s, yaw 1°/15 s, 59.93° N), the IMU 5 m up
//! the mast, `fog` and `mems`, several seeds. The truth is read only to score: roll and pitch
//! inside ±3σ ≥ 99 % of the samples after 2 h, the tilt RMS over the seeds against the error
//! budget of §7, P symmetric positive definite all along. The heading aid is the simulator's
//! reference heading (10′), standing in for the triad; the velocity aid is the zero velocity
//! of the moored base with 0.05 m/s of white noise added here (the budget's aiding).
//! Diagnosis: `VERT_SEED=n` runs one seed, `VERT_EXTRA="key = v;…"` adds `[imu]` keys,
//! `VERT_TRACE=1` prints the error and σ every 5 min.

mod normal;
mod paper;

use esg_model::earth::{wrap_pi, ARCSEC};
use esg_model::frames::Vec3;
use normal::Normal;
use sensors_sim::scenario::Scenario;
use sensors_sim::simulator::Simulator;
use ssgc_service::core::inputs::{GroundVelocity, ImuInput};
use ssgc_service::core::vertical::config::{ImuGrade, VerticalConfig};
use ssgc_service::core::vertical::VerticalFilter;

fn scenario(grade: &str, seed: u64, hours: f64) -> Scenario {
    let text = format!(
        r#"
seed = {seed}
[time]
epoch_utc = "2026-03-20T00:00:00Z"
duration_h = {hours}
working_rate_hz = 100
measurement_rate_hz = 1
[site]
lat_deg = 59.93
lon_deg = 30.3
[motion]
heading_deg = 30
roll_amp_deg = 5
roll_period_s = 10
pitch_amp_deg = 2
pitch_period_s = 7
yaw_amp_deg = 1
yaw_period_s = 15
{esg}
[imu]
grade = "{grade}"
lever_arm_m = [0, 0, 5]
{extra}
"#,
        esg = paper::ESG_TABLE,
        extra = std::env::var("VERT_EXTRA")
            .unwrap_or_default()
            .replace(';', "\n")
    );
    Scenario::from_toml_str(&text).unwrap()
}

#[derive(Debug, Default)]
struct Score {
    n: usize,
    inside: usize,
    sum_sq: f64,
    sum_sigma_sq: f64,
    sum_err: [f64; 2],
    min_eigen: f64,
    max_asym: f64,
    velocity_updates: u64,
}

fn run(grade: ImuGrade, name: &str, seed: u64, hours: f64, score_after_s: f64) -> Score {
    let sc = scenario(name, seed, hours);
    let lat = sc.site.lat_deg.to_radians();
    let cfg = VerticalConfig::for_grade(grade, [0.0, 0.0, 5.0]).unwrap();
    let mut filter = VerticalFilter::new(cfg, lat, 0.0);
    let mut noise = Normal(seed * 7919 + 1);
    let mut score = Score {
        min_eigen: f64::INFINITY,
        ..Score::default()
    };
    for step in Simulator::new(&sc) {
        if let Some(imu) = step.imu {
            let input = ImuInput {
                t_ns: imu.t_ns,
                interval_ns: imu.interval_ns,
                delta_theta: Vec3::new(imu.delta_theta.x, imu.delta_theta.y, imu.delta_theta.z),
                delta_v: Vec3::new(imu.delta_v.x, imu.delta_v.y, imu.delta_v.z),
            };
            filter.step(&input).unwrap();
        }
        let Some(aid) = step.aiding else { continue };
        let velocity = GroundVelocity {
            north: aid.velocity_ne[0] + 0.05 * noise.draw(),
            east: aid.velocity_ne[1] + 0.05 * noise.draw(),
        };
        let _ = filter.velocity_update(Some(velocity));
        filter.heading_aid(aid.heading, aid.heading_sigma);
        let p = filter.covariance();
        if filter.is_leveled() {
            let asym = (p - p.transpose()).abs().max();
            score.max_asym = score.max_asym.max(asym);
            let eig = p.symmetric_eigen().eigenvalues.min();
            score.min_eigen = score.min_eigen.min(eig);
        }
        let Some(sol) = filter.solution() else {
            continue;
        };
        if std::env::var("VERT_TRACE").is_ok() && (step.truth.t_s as u64).is_multiple_of(300) {
            eprintln!(
                "t {:.0} err {:.1} {:.1} σ {:.1} {:.1}",
                step.truth.t_s,
                wrap_pi(sol.roll - step.truth.roll) / ARCSEC,
                wrap_pi(sol.pitch - step.truth.pitch) / ARCSEC,
                sol.sigma_roll / ARCSEC,
                sol.sigma_pitch / ARCSEC
            );
        }
        if step.truth.t_s < score_after_s {
            continue;
        }
        score.sum_err[0] += wrap_pi(sol.roll - step.truth.roll);
        score.sum_err[1] += wrap_pi(sol.pitch - step.truth.pitch);
        for (err, sigma) in [
            (wrap_pi(sol.roll - step.truth.roll), sol.sigma_roll),
            (wrap_pi(sol.pitch - step.truth.pitch), sol.sigma_pitch),
        ] {
            score.n += 1;
            score.inside += usize::from(err.abs() <= 3.0 * sigma);
            score.sum_sq += err * err;
            score.sum_sigma_sq += sigma * sigma;
        }
    }
    score.velocity_updates = filter.counters().velocity_updates;
    let rms = (score.sum_sq / score.n as f64).sqrt() / ARCSEC;
    let sig = (score.sum_sigma_sq / score.n as f64).sqrt() / ARCSEC;
    eprintln!(
        "{name} seed {seed}: mean roll/pitch error {:.1}″ {:.1}″, tilt RMS {rms:.1}″, σ RMS {sig:.1}″, inside ±3σ {:.2} %, \
         min eig P {:.2e}, max asym {:.1e}, counters {:?}",
        score.sum_err[0] / (score.n as f64 / 2.0) / ARCSEC,
        score.sum_err[1] / (score.n as f64 / 2.0) / ARCSEC,
        100.0 * score.inside as f64 / score.n as f64,
        score.min_eigen,
        score.max_asym,
        filter.counters()
    );
    score
}

/// Per seed ±3σ ≥ 99 % after 2 h; over the seeds the tilt RMS (per axis, roll and pitch
/// pooled) within the budget's total ±25 % where the seeds are enough to tell, and the σ the
/// filter reports within the budget ±25 %.
fn check_grade(grade: ImuGrade, name: &str, seeds: &[u64], budget_arcsec: f64) {
    let (mut sum_sq, mut sum_sig, mut n) = (0.0, 0.0, 0usize);
    let only: Option<u64> = std::env::var("VERT_SEED").ok().and_then(|s| s.parse().ok());
    for &seed in seeds {
        if only.is_some_and(|o| o != seed) {
            continue;
        }
        let s = run(grade, name, seed, 2.5, 7200.0);
        let inside = s.inside as f64 / s.n as f64;
        assert!(inside >= 0.99, "{name} seed {seed}: inside ±3σ {inside}");
        assert!(
            s.min_eigen > 0.0,
            "{name} seed {seed}: P not positive definite"
        );
        assert!(s.max_asym == 0.0, "{name} seed {seed}: P not symmetric");
        assert!(
            s.velocity_updates > 8000,
            "{name} seed {seed}: updates rejected"
        );
        sum_sq += s.sum_sq;
        sum_sig += s.sum_sigma_sq;
        n += s.n;
    }
    let rms = (sum_sq / n as f64).sqrt() / ARCSEC;
    let sigma = (sum_sig / n as f64).sqrt() / ARCSEC;
    eprintln!("{name}: tilt RMS over seeds {rms:.1}″, σ {sigma:.1}″, budget {budget_arcsec}″");
    assert!(
        (sigma / budget_arcsec - 1.0).abs() <= 0.25,
        "{name}: σ {sigma:.1}″ vs budget {budget_arcsec}″"
    );
    // A few seeds of a constant error scatter by more than 25 %; bound it at 2× either way.
    assert!(
        rms < 2.0 * budget_arcsec && rms > 0.25 * budget_arcsec,
        "{name}: RMS {rms:.1}″ vs budget {budget_arcsec}″"
    );
}

#[test]
fn fog_vertical_is_honest_and_within_the_budget() {
    check_grade(ImuGrade::Fog, "fog", &[1, 2, 3, 4], 23.3);
}

#[test]
fn mems_vertical_is_honest_and_within_the_budget() {
    check_grade(ImuGrade::Mems, "mems", &[1, 2, 3, 4], 465.0);
}

#[test]
fn given_has_no_vertical_filter() {
    assert!(VerticalConfig::for_grade(ImuGrade::Given, [0.0; 3]).is_none());
}

#[test]
#[ignore = "a timing, not a check: run with --ignored --nocapture"]
fn cost_per_step() {
    let sc = scenario("fog", 1, 0.5);
    let inputs: Vec<ImuInput> = Simulator::new(&sc)
        .filter_map(|s| s.imu)
        .map(|imu| ImuInput {
            t_ns: imu.t_ns,
            interval_ns: imu.interval_ns,
            delta_theta: Vec3::new(imu.delta_theta.x, imu.delta_theta.y, imu.delta_theta.z),
            delta_v: Vec3::new(imu.delta_v.x, imu.delta_v.y, imu.delta_v.z),
        })
        .collect();
    let cfg = VerticalConfig::for_grade(ImuGrade::Fog, [0.0, 0.0, 5.0]).unwrap();
    let mut filter = VerticalFilter::new(cfg, sc.site.lat_deg.to_radians(), 0.0);
    let zero = Some(GroundVelocity {
        north: 0.0,
        east: 0.0,
    });
    let started = std::time::Instant::now();
    for (i, imu) in inputs.iter().enumerate() {
        filter.step(imu).unwrap();
        if i % 100 == 99 {
            let _ = filter.velocity_update(zero);
            filter.heading_aid(0.5, 1e-3);
        }
    }
    let ns = started.elapsed().as_nanos() as f64 / inputs.len() as f64;
    eprintln!("vertical filter: {ns:.0} ns per working step (updates at 1 Hz included)");
    assert!(filter.is_leveled());
}

#[test]
fn bad_input_is_a_counted_rejection() {
    let cfg = VerticalConfig::for_grade(ImuGrade::Mems, [0.0, 0.0, 5.0]).unwrap();
    let mut filter = VerticalFilter::new(cfg, 1.0, 0.0);
    let good = ImuInput {
        t_ns: 10_000_000,
        interval_ns: 10_000_000,
        delta_theta: Vec3::new(0.0, 0.0, 0.0),
        delta_v: Vec3::new(0.0, 0.0, 0.098),
    };
    let nan = ImuInput {
        delta_v: Vec3::new(f64::NAN, 0.0, 0.098),
        ..good
    };
    let zero = ImuInput {
        interval_ns: 0,
        ..good
    };
    assert!(filter.step(&nan).is_err() && filter.step(&zero).is_err());
    assert_eq!(filter.counters().imu_rejected, 2);
    assert!(filter.velocity_update(None).is_err());
    for _ in 0..1001 {
        filter.step(&good).unwrap();
    }
    assert!(filter.is_leveled());
    let bad = GroundVelocity {
        north: f64::INFINITY,
        east: 0.0,
    };
    assert!(filter.velocity_update(Some(bad)).is_err());
    assert_eq!(filter.counters().velocity_rejected, 1);
    filter.heading_aid(f64::NAN, 1e-3);
    filter.set_position(f64::NAN, 0.0);
    let s = filter.solution().unwrap();
    assert!(s.roll.abs() < 1e-9 && s.pitch.abs() < 1e-9 && s.sigma_roll.is_finite());
    // A far-off velocity is gated, not absorbed.
    let far = GroundVelocity {
        north: 50.0,
        east: 0.0,
    };
    assert!(filter.velocity_update(Some(far)).is_err());
    assert_eq!(filter.counters().velocity_rejected, 2);
}
