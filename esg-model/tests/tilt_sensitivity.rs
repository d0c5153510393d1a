//! The heading error a vertical error produces through the triad and the correction-mode fixed
//! point (docs/vertical.md, "Heading sensitivity to tilt"): with the spin axis on the pole and the
//! predicted ĥ1 exact, a vertical error ε (small rotation of the believed attitude, geographic
//! axes) gives δK = −tan φ · ε_N, and nothing from ε_E.

use esg_model::chain::{geographic_from_body, heading_pitch_roll, inertial_from_geographic};
use esg_model::earth::wrap_pi;
use esg_model::frames::{rotation_from_vector, Body, Dcm, Inertial, Vec3};
use esg_model::triad::TriadInputs;
use nalgebra::Vector3;

/// The fixed-point heading minus the true heading when the IMU reports the vertical of
/// `R(ε) C^h_c` (ε in geographic axes E, N, H) instead of the true one.
fn heading_error(lat: f64, heading: f64, pitch: f64, roll: f64, eps: Vector3<f64>) -> f64 {
    let lon = 0.53;
    let sidereal = 2.3;
    let c_i_h = inertial_from_geographic(lat, lon, sidereal);
    let c_h_c = geographic_from_body(heading, pitch, roll);
    let h1_i = Vec3::<Inertial>::new(0.0, 0.0, -1.0);
    let h2_i = Vec3::<Inertial>::new(1.0, 0.0, 0.0);
    let h1_c: Vec3<Body> = (c_i_h * c_h_c).transpose() * h1_i;
    let believed: Dcm<_, Body> = Dcm::from_matrix(rotation_from_vector(&eps) * c_h_c.m);
    let (_, pitch_b, roll_b) = heading_pitch_roll(&believed);
    let t = TriadInputs::new(h1_c, &h1_i, &h2_i, &c_i_h, pitch_b, roll_b).unwrap();
    let k = t.heading_fixed_point(heading).unwrap().heading;
    wrap_pi(k - heading)
}

#[test]
fn east_west_tilt_turns_the_heading_by_tan_latitude() {
    let tilt = 1e-5;
    for lat_deg in [30.0_f64, 45.0, 60.0, 75.0] {
        let lat = lat_deg.to_radians();
        for (heading, pitch, roll) in [(0.52, 0.0, 0.0), (2.1, 0.03, -0.08), (4.4, -0.02, 0.05)] {
            let about_north =
                heading_error(lat, heading, pitch, roll, Vector3::new(0.0, tilt, 0.0));
            let expected = -lat.tan() * tilt;
            // First order; the attitude's own tilt couples ε · (θ, γ) into the extraction (11),
            // amplified by the fixed point's 1 / cos² φ.
            let coupling =
                0.03 * expected.abs() + 1.5 * tilt * (pitch.abs() + roll.abs()) / lat.cos().powi(2);
            assert!(
                (about_north - expected).abs() < coupling,
                "{lat_deg}° K {heading}: δK {about_north:e}, −tan φ ε_N {expected:e}"
            );
            let about_east = heading_error(lat, heading, pitch, roll, Vector3::new(tilt, 0.0, 0.0));
            assert!(
                about_east.abs() < coupling,
                "{lat_deg}° K {heading}: ε_E gave δK {about_east:e}"
            );
        }
    }
}

#[test]
fn the_sensitivity_is_linear_over_the_mems_tilt_range() {
    // 2 mg of accelerometer bias: 2e-3 rad of tilt.
    let lat = 60f64.to_radians();
    for tilt in [1e-6, 1e-4, 2e-3] {
        let d = heading_error(lat, 0.52, 0.0, 0.0, Vector3::new(0.0, tilt, 0.0));
        let expected = -lat.tan() * tilt;
        assert!(
            (d - expected).abs() < 0.01 * expected.abs(),
            "tilt {tilt:e}: δK {d:e} vs {expected:e}"
        );
    }
}
