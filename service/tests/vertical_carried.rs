//! The heading the IMU's gyros carry where the triad has none (docs/vertical.md §11): the
//! vertical filter on the simulator's IMU under way (10 kn, paper rolling, 59.93° N, lever arm
//! 5 m), its azimuth aided every 10 s by the true heading with 1′ of white noise for 2 h (the
//! triad's part), then 2 h without any heading aid, with a 90° turn at 2.5 h. Through the
//! unaided part the carried heading must stay inside ±3σ at every minute while its σ is within
//! the limit the service puts it out with (1°), and its σ must grow; for `fog` it stays within a
//! few arcminutes (its velocity updates in the turn may lower it a little: the turn makes the
//! azimuth observable). The truth is read only to score.

mod normal;
mod paper;

use esg_model::earth::{wrap_pi, ARCMIN};
use esg_model::frames::Vec3;
use normal::Normal;
use sensors_sim::scenario::Scenario;
use sensors_sim::simulator::Simulator;
use ssgc_service::core::inputs::{GroundVelocity, ImuInput};
use ssgc_service::core::vertical::config::{ImuGrade, VerticalConfig};
use ssgc_service::core::vertical::{VerticalFilter, CARRIED_SIGMA_LIMIT};

const AIDED_S: f64 = 7200.0;

fn scenario(grade: &str, seed: u64) -> Scenario {
    let text = format!(
        r#"
seed = {seed}
[time]
epoch_utc = "2026-03-20T00:00:00Z"
duration_h = 4
working_rate_hz = 100
measurement_rate_hz = 1
[site]
lat_deg = 59.93
lon_deg = 30.3
[motion]
heading_deg = 30
speed_kn = 10
roll_amp_deg = 5
roll_period_s = 10
pitch_amp_deg = 2
pitch_period_s = 7
yaw_amp_deg = 1
yaw_period_s = 15
[[motion.turns]]
at_h = 2.5
to_heading_deg = 120
rate_deg_s = 1
{esg}
[imu]
grade = "{grade}"
lever_arm_m = [0, 0, 5]
"#,
        esg = paper::ESG_TABLE
    );
    Scenario::from_toml_str(&text).unwrap()
}

/// (max |error|/σ over the unaided minutes while σ ≤ [`CARRIED_SIGMA_LIMIT`] (where the service
/// puts it out), σ at the first and last unaided minute, max |error|), arcmin.
fn run(grade: ImuGrade, name: &str, seed: u64) -> (f64, f64, f64, f64) {
    let sc = scenario(name, seed);
    let cfg = VerticalConfig::for_grade(grade, [0.0, 0.0, 5.0]).unwrap();
    let mut filter = VerticalFilter::new(cfg, sc.site.lat_deg.to_radians(), 0.0);
    let mut noise = Normal(seed * 104_729 + 3);
    let (mut worst, mut first, mut last, mut max_err) = (0f64, f64::NAN, f64::NAN, 0f64);
    for step in Simulator::new(&sc) {
        if let Some(imu) = step.imu {
            filter
                .step(&ImuInput {
                    t_ns: imu.t_ns,
                    interval_ns: imu.interval_ns,
                    delta_theta: Vec3::new(imu.delta_theta.x, imu.delta_theta.y, imu.delta_theta.z),
                    delta_v: Vec3::new(imu.delta_v.x, imu.delta_v.y, imu.delta_v.z),
                })
                .unwrap();
        }
        let Some(aid) = step.aiding else { continue };
        let t = step.truth.t_s;
        filter.set_position(aid.lat, aid.height);
        let _ = filter.velocity_update(Some(GroundVelocity {
            north: aid.velocity_ne[0] + 0.05 * noise.draw(),
            east: aid.velocity_ne[1] + 0.05 * noise.draw(),
        }));
        if t < AIDED_S {
            let k = step.truth.heading + ARCMIN * noise.draw();
            filter.heading_aid(k.rem_euclid(std::f64::consts::TAU), ARCMIN);
            continue;
        }
        if !(t as u64).is_multiple_of(60) {
            continue;
        }
        let (k, sigma) = filter.carried_heading().expect("aided and leveled");
        let err = wrap_pi(k - step.truth.heading).abs();
        if std::env::var("VERT_TRACE").is_ok() {
            eprintln!("t {t:.0} err {:.2}′ σ {:.2}′", err / ARCMIN, sigma / ARCMIN);
        }
        if sigma <= CARRIED_SIGMA_LIMIT {
            worst = worst.max(err / sigma);
        }
        max_err = max_err.max(err);
        first = if first.is_nan() { sigma } else { first };
        last = sigma;
    }
    (worst, first / ARCMIN, last / ARCMIN, max_err / ARCMIN)
}

#[test]
fn fog_carries_the_heading_inside_three_sigma() {
    for seed in 1..=3 {
        let (worst, first, last, max_err) = run(ImuGrade::Fog, "fog", seed);
        eprintln!(
            "fog seed {seed}: max |err|/σ {worst:.2}, σ {first:.2}′ → {last:.2}′, max |err| {max_err:.2}′"
        );
        assert!(worst <= 3.0, "fog seed {seed}: {worst} σ");
        assert!(last > first, "fog seed {seed}: σ did not grow");
        assert!(last < 10.0, "fog seed {seed}: σ {last}′ after 2 h");
    }
}

#[test]
fn mems_carries_the_heading_with_an_honest_sigma() {
    for seed in 1..=3 {
        let (worst, first, last, max_err) = run(ImuGrade::Mems, "mems", seed);
        eprintln!(
            "mems seed {seed}: max |err|/σ {worst:.2}, σ {first:.2}′ → {last:.2}′, max |err| {max_err:.2}′"
        );
        assert!(worst <= 3.0, "mems seed {seed}: {worst} σ");
        assert!(last > first, "mems seed {seed}: σ did not grow");
    }
}
