//! Diagnostic (not part of the product): runs a scenario in-process and prints the heading
//! sensitivity terms per step in a time window.
use esg_model::drift_model::HarmonicDriftModel;
use sensors_sim::payloads::{aiding_sample, esg_sample};
use sensors_sim::scenario::Scenario;
use sensors_sim::simulator::Simulator;
use ssgc_service::core::estimator::Estimator;
use ssgc_service::core::model::heading_sensitivity;
use ssgc_service::files::{Calibration, ServiceConfig};
use ssgc_service::shell::convert::{aiding_input, esg_input};
use ssgc_service::shell::startup::{core_start_mode, filter_tuning, prior_from_calibration};
use std::path::Path;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let scenario = Scenario::load(Path::new(&a[1])).unwrap();
    let dir = Path::new(&a[2]);
    let from_h: f64 = a[3].parse().unwrap();
    let to_h: f64 = a[4].parse().unwrap();
    let every: usize = a.get(5).map_or(100, |s| s.parse().unwrap());
    let config = ServiceConfig::load(&dir.join("service.toml")).unwrap();
    let cal = Calibration::load(&dir.join("calibration-in.toml")).unwrap();
    let mut est = Estimator::with_model(
        HarmonicDriftModel,
        prior_from_calibration(&cal),
        core_start_mode(config.filter.start_mode),
    );
    est.set_tuning(filter_tuning(&config));
    est.set_measurement_period_ns(config.measurement_period_ns());
    let sim = Simulator::new(&scenario);
    let mut th = f64::NAN;
    for (i, step) in sim.enumerate() {
        if let Some(ai) = &step.aiding {
            est.aiding(&aiding_input(&aiding_sample(ai)));
            th = step.truth.heading;
        }
        let s = esg_sample(&step.esg);
        let r = est.step(&esg_input(&s));
        let t_h = i as f64 * 0.01 / 3600.0;
        if t_h < from_h || i % every != 0 {
            continue;
        }
        if t_h > to_h {
            break;
        }
        let g = est.geometry().unwrap();
        let sens = heading_sensitivity(
            est.estimate(),
            &g.epoch,
            est.quasi_inertial(),
            g.mapping_heading,
        )
        .unwrap();
        let h1b = g.epoch.triad_inputs(est.estimate()).unwrap().h1_body.v;
        let o = r.unwrap();
        let err = esg_model::earth::wrap_pi(o.heading - th).to_degrees() * 60.0;
        println!(
            "{t_h:.5} err {err:8.2} sig {:7.2} GK {:.5} gx {:.3e} {:.3e} pick {:.2} {:.2} {:.2} rp {:.2} {:.2} pitch {:.2} roll {:.2} h1b {:.4} {:.4} {:.4}",
            o.heading_sigma.to_degrees() * 60.0,
            sens.by_h2_heading,
            sens.by_state[0],
            sens.by_state[1],
            sens.by_pickoff[0],
            sens.by_pickoff[1],
            sens.by_pickoff[2],
            sens.by_roll_pitch[0],
            sens.by_roll_pitch[1],
            o.pitch.to_degrees(),
            o.roll.to_degrees(),
            h1b.x, h1b.y, h1b.z
        );
    }
}
