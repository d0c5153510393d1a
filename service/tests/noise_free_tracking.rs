//! The core driven by the simulator library in-process (no bus): a rolling, noise-free
//! correction-mode run from an exact coarse heading with exact a-priori values must give the
//! true heading at every epoch (the prediction (8)–(9) and the fixed point are consistent with
//! the truth model).

use esg_model::earth::wrap_pi;
use esg_model::frames::Vec3;
use sensors_sim::scenario::Scenario;
use sensors_sim::sensors::HeadingKind;
use sensors_sim::simulator::Simulator;
use ssgc_service::core::estimator::{Estimator, Mode, Prior};
use ssgc_service::core::inputs::{AidingInput, EsgInput, HeadingAid, Position};

fn scenario(minutes: f64) -> Scenario {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/noise-free-correction.toml"
    );
    let mut s = Scenario::load(path).expect("scenario");
    s.time.duration_h = minutes / 60.0;
    s
}

#[test]
fn noise_free_correction_heading_equals_truth() {
    let sc = scenario(60.0);
    let prior = Prior {
        coefficients: sc.a_priori_coefficients_deg_h(),
        misalignment: sc.a_priori_misalignment_rad(),
        c_enh: sc.a_priori_c_enh_deg_h(),
        ..Prior::default()
    };
    let mut est = Estimator::new(prior);
    let mut max_err: f64 = 0.0;
    let mut n = 0u64;
    for step in Simulator::new(&sc) {
        if let Some(a) = step.aiding {
            let heading = match a.heading_kind {
                HeadingKind::Reference => HeadingAid::Reference {
                    heading: a.heading,
                    sigma: a.heading_sigma,
                },
                HeadingKind::Coarse => HeadingAid::Coarse {
                    heading: a.heading,
                    sigma: a.heading_sigma,
                },
                HeadingKind::Unavailable => HeadingAid::None,
            };
            est.aiding(&AidingInput {
                t_ns: a.t_ns,
                position: Some(Position {
                    lat: a.lat,
                    lon: a.lon,
                    height: a.height,
                    sigma_m: a.position_sigma_m,
                }),
                heading,
            });
        }
        let e = step.esg;
        let out = est
            .step(&EsgInput {
                t_ns: e.t_ns,
                h1_pickoff: e.h1_pickoff,
                case_angle: e.case_angle,
                mount_azimuth: e.mount_azimuth,
                mount_tilt: e.mount_tilt,
                roll: e.roll,
                pitch: e.pitch,
                specific_force: Vec3::from_vector(e.specific_force.v),
            })
            .expect("step");
        assert_eq!(out.mode, Mode::Correction);
        let err = wrap_pi(out.heading - step.truth.heading).abs();
        max_err = max_err.max(err);
        n += 1;
    }
    assert_eq!(n, sc.working_steps());
    assert!(max_err < 1e-5, "max heading error {max_err:e} rad");
    eprintln!("max heading error over 1 h: {max_err:e} rad");
}
