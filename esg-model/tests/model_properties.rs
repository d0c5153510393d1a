//! Analytic derivatives against central finite differences, angle wrapping, and the
//! correction-mode fixed point at high latitude.

use esg_model::chain::{body_from_case, geographic_from_body, inertial_from_geographic};
use esg_model::drift_model::{DriftModel, HarmonicDriftModel, PAPER_COEFFS_DEG_H};
use esg_model::earth::{wrap_pi, wrap_two_pi};
use esg_model::frames::{left_jacobian, rotation_from_vector, skew, Inertial, Vec3};
use esg_model::gyro::H2_INERTIAL;
use esg_model::triad::TriadInputs;
use nalgebra::{Matrix3, Vector3};

#[test]
fn drift_jacobian_matches_finite_differences() {
    let model = HarmonicDriftModel;
    let h = Vector3::new(0.3, -0.5, 0.81).normalize();
    let n = Vector3::new(0.05, -0.1, 0.99);
    let j = model.jacobian_h(&PAPER_COEFFS_DEG_H, &h, &n);
    let f = |h: &Vector3<f64>| {
        let b = model.basis(h, &n);
        (0..12).fold(Vector3::zeros(), |acc, i| {
            acc + b[i] * PAPER_COEFFS_DEG_H[i]
        })
    };
    let eps = 1e-6;
    for c in 0..3 {
        let mut hp = h;
        let mut hm = h;
        hp[c] += eps;
        hm[c] -= eps;
        let d = (f(&hp) - f(&hm)) / (2.0 * eps);
        for r in 0..3 {
            let err = (d[r] - j[(r, c)]).abs() / j.abs().max().max(1e-12);
            assert!(err < 1e-8, "J[{r}][{c}] = {} vs fd {}", j[(r, c)], d[r]);
        }
    }
}

#[test]
fn left_jacobian_matches_finite_differences() {
    let phi = Vector3::new(0.003, -0.0025, 0.0018);
    let jl = left_jacobian(&phi);
    let r0 = rotation_from_vector(&phi);
    let eps = 1e-7;
    for c in 0..3 {
        let mut d = Vector3::zeros();
        d[c] = eps;
        // R(phi + d) R(phi)^T ≈ I + [(J_l d)×]
        let rp = rotation_from_vector(&(phi + d)) * r0.transpose();
        let rm = rotation_from_vector(&(phi - d)) * r0.transpose();
        let s: Matrix3<f64> = (rp - rm) / (2.0 * eps);
        let v = Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)]);
        for r in 0..3 {
            assert!((v[r] - jl[(r, c)]).abs() < 1e-7, "J_l[{r}][{c}]");
        }
    }
    assert!((skew(&phi) * phi).norm() < 1e-18);
}

#[test]
fn angles_wrap_into_their_ranges() {
    use core::f64::consts::{PI, TAU};
    assert_eq!(wrap_two_pi(TAU), 0.0);
    assert_eq!(wrap_two_pi(-1e-18), 0.0);
    assert!((wrap_two_pi(-0.1) - (TAU - 0.1)).abs() < 1e-15);
    assert!((wrap_pi(PI + 0.1) - (-PI + 0.1)).abs() < 1e-14);
    assert!((wrap_pi(TAU - 0.001) + 0.001).abs() < 1e-14);
    for k in [0.0, 1e-9, TAU - 1e-9, 359.9_f64.to_radians()] {
        let w = wrap_two_pi(k);
        assert!((0.0..TAU).contains(&w));
    }
}

/// A vehicle near north at high latitude: the fixed point converges in a few evaluations from a
/// 100′ error, wraps across north, and G_K ≈ sin²φ.
#[test]
fn correction_fixed_point_converges_near_north_at_high_latitude() {
    for lat_deg in [10.0_f64, 59.93, 75.0, 84.0] {
        for heading_deg in [359.9_f64, 0.05, 123.0] {
            let lat = lat_deg.to_radians();
            let (k, th, ga) = (heading_deg.to_radians(), 0.02, -0.05);
            let c_i_h = inertial_from_geographic(lat, 0.53, 1.1);
            let c_h_c = geographic_from_body(k, th, ga);
            let c_c_kp = body_from_case(wrap_two_pi(-0.3), lat, 2.0);
            let c_i_kp = c_i_h * c_h_c * c_c_kp;
            // A spin axis near the south pole, seen exactly by the pickoff.
            let h1_i = Vec3::<Inertial>::new(0.001, -0.002, -1.0).normalize();
            let h1_c = c_c_kp * (c_i_kp.transpose() * h1_i);
            let inputs = TriadInputs::new(h1_c, &h1_i, &H2_INERTIAL, &c_i_h, th, ga).unwrap();
            let guess = k + (100.0_f64 / 60.0).to_radians();
            let fp = inputs.heading_fixed_point(guess).unwrap();
            assert!(
                wrap_pi(fp.heading - k).abs() < 1e-9,
                "lat {lat_deg} K {heading_deg}: {fp:?}"
            );
            assert!((0.0..core::f64::consts::TAU).contains(&fp.heading));
            assert!(fp.evaluations <= 12, "lat {lat_deg}: {fp:?}");
            let slope = inputs.slope(k).unwrap();
            let s2 = lat.sin().powi(2);
            assert!(
                (slope - s2).abs() < 0.25 * s2 + 0.02,
                "lat {lat_deg}: G_K {slope} vs sin² {s2}"
            );
        }
    }
}
