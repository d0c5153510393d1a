//! The vertical filter's analytic Jacobians (docs/vertical.md §4) against central finite
//! differences of the implemented nonlinear functions (relative error < 1e-5 per column):
//! F of (V5) from the mechanization's rates, H of (V6) from the predicted measurement, the
//! roll/pitch and heading maps of the σ. Operating points: latitudes 10°–80°, rolled, pitched,
//! turning, under way.

#![allow(clippy::needless_range_loop)] // index loops over state columns read like the maths

use nalgebra::{Matrix3, SMatrix, Vector3};
use ssgc_service::core::vertical::model::*;

struct Point {
    place: Place,
    c: Matrix3<f64>,
    v: Vector3<f64>,
    omega: Vector3<f64>,
    f: Vector3<f64>,
    bg: [Vector3<f64>; 2],
    ba: [Vector3<f64>; 2],
    lever: Vector3<f64>,
}

fn points() -> Vec<Point> {
    [10.0_f64, 35.0, 59.93, 80.0]
        .iter()
        .enumerate()
        .map(|(i, &lat)| {
            let k = i as f64;
            let c = rot(&Vector3::new(
                0.08 - 0.03 * k,
                -0.05 + 0.02 * k,
                0.5 + 1.3 * k,
            ));
            Point {
                place: Place::new(lat.to_radians(), 20.0 * k),
                c,
                v: Vector3::new(3.0 - k, 4.0 + 0.5 * k, 0.1),
                omega: Vector3::new(0.03, -0.01 + 0.004 * k, 0.005 * k),
                f: c.transpose() * Vector3::new(0.2, -0.1, 9.81) + Vector3::new(0.0, 0.17, 0.0),
                bg: [
                    Vector3::new(1e-4, -2e-4, 5e-5),
                    Vector3::new(-1e-5, 2e-5, 3e-5),
                ],
                ba: [
                    Vector3::new(0.02, -0.01, 0.015),
                    Vector3::new(5e-4, -4e-4, 1e-4),
                ],
                lever: Vector3::new(0.3, -1.0, 5.0),
            }
        })
        .collect()
}

const TAU_G: f64 = 3600.0;
const TAU_A: f64 = 1800.0;

/// The perturbed estimate of an error state x (estimate minus truth).
struct Estimate {
    c: Matrix3<f64>,
    v: Vector3<f64>,
    bg: [Vector3<f64>; 2],
    ba: [Vector3<f64>; 2],
}

fn v3(x: &Vec18, i: usize) -> Vector3<f64> {
    Vector3::new(x[i], x[i + 1], x[i + 2])
}

fn estimate(p: &Point, x: &Vec18) -> Estimate {
    Estimate {
        c: rot(&(-v3(x, PSI))) * p.c,
        v: p.v + v3(x, DV),
        bg: [p.bg[0] + v3(x, BG0), p.bg[1] + v3(x, BG1)],
        ba: [p.ba[0] + v3(x, BA0), p.ba[1] + v3(x, BA1)],
    }
}

/// The error state's rate from the mechanization of the estimate and of the truth, both fed
/// the same sensor output (true rate + true bias). ψ from `C Ĉᵀ = R(ψ)`: its rate is
/// `J_l(ψ)⁻¹ vee(Ṙ Rᵀ)`, and since `vee(Ṙ Rᵀ)` vanishes at x = 0 the factor `J_l⁻¹` does not
/// change the Jacobian there.
fn error_rate(p: &Point, x: &Vec18) -> Vec18 {
    let e = estimate(p, x);
    let omega_meas = p.omega + p.bg[0] + p.bg[1];
    let f_meas = p.f + p.ba[0] + p.ba[1];
    let (c_dot, v_dot) = mechanization_rates(&p.place, &p.c, &p.v, &p.omega, &p.f);
    let (ce_dot, ve_dot) = mechanization_rates(
        &p.place,
        &e.c,
        &e.v,
        &(omega_meas - e.bg[0] - e.bg[1]),
        &(f_meas - e.ba[0] - e.ba[1]),
    );
    let r = p.c * e.c.transpose();
    let r_dot = c_dot * e.c.transpose() + p.c * ce_dot.transpose();
    let w = r_dot * r.transpose();
    let mut out = Vec18::zeros();
    out[PSI] = w[(2, 1)];
    out[PSI + 1] = w[(0, 2)];
    out[PSI + 2] = w[(1, 0)];
    let dv = ve_dot - v_dot;
    for i in 0..3 {
        out[DV + i] = dv[i];
        // Turn-on biases constant; the Gauss–Markov estimate and truth both decay.
        out[BG1 + i] = -(e.bg[1][i] - p.bg[1][i]) / TAU_G;
        out[BA1 + i] = -(e.ba[1][i] - p.ba[1][i]) / TAU_A;
    }
    out
}

fn steps() -> Vec18 {
    let mut h = Vec18::zeros();
    for i in 0..3 {
        h[PSI + i] = 1e-6;
        h[DV + i] = 1e-3;
        h[BG0 + i] = 1e-7;
        h[BG1 + i] = 1e-7;
        h[BA0 + i] = 1e-4;
        h[BA1 + i] = 1e-4;
    }
    h
}

/// Central differences of `fun` over the error state, column by column.
fn numeric<const M: usize>(fun: impl Fn(&Vec18) -> SMatrix<f64, M, 1>) -> SMatrix<f64, M, N> {
    let h = steps();
    let mut j = SMatrix::<f64, M, N>::zeros();
    for col in 0..N {
        let mut xp = Vec18::zeros();
        xp[col] = h[col];
        let d = (fun(&xp) - fun(&(-xp))) / (2.0 * h[col]);
        j.set_column(col, &d);
    }
    j
}

fn assert_columns_close<const M: usize>(
    what: &str,
    analytic: &SMatrix<f64, M, N>,
    numeric: &SMatrix<f64, M, N>,
) {
    for col in 0..N {
        let a = analytic.column(col);
        let n = numeric.column(col);
        let scale = a.norm().max(n.norm());
        let err = (a - n).norm();
        if scale == 0.0 {
            continue;
        }
        assert!(
            err <= 1e-5 * scale,
            "{what} column {col}: relative error {:.2e}\nanalytic {a:?}\nnumeric {n:?}",
            err / scale
        );
    }
}

#[test]
fn f_of_v5_is_the_jacobian_of_the_mechanization() {
    for p in points() {
        let f = error_jacobian(&p.place, &p.c, &p.v, &(p.c * p.f), TAU_G, TAU_A);
        let num = numeric(|x| error_rate(&p, x));
        assert_columns_close("F", &f, &num);
        // Not trivially zero: the Schuler and Earth-rate couplings are there.
        assert!(f[(PSI, DV + 1)] != 0.0 && f[(DV, PSI + 1)] != 0.0);
    }
}

#[test]
fn h_of_v6_is_the_jacobian_of_the_predicted_velocity() {
    for p in points() {
        let v_aid = Vector3::new(p.v.x, p.v.y, 0.0);
        let omega_meas = p.omega + p.bg[0] + p.bg[1];
        // The truth: the IMU moves with the centre plus the lever arm's velocity.
        let v_imu = v_aid + p.c * p.omega.cross(&p.lever);
        let z = |x: &Vec18| {
            let e = estimate(&p, x);
            let v_est = v_imu + v3(x, DV);
            velocity_innovation(
                &e.c,
                &v_est,
                &v_aid,
                &(omega_meas - e.bg[0] - e.bg[1]),
                &p.lever,
            )
        };
        assert!(z(&Vec18::zeros()).norm() < 1e-12);
        let h = velocity_jacobian(&p.c, &p.omega, &p.lever);
        assert_columns_close("H", &h, &numeric(z));
    }
}

#[test]
fn the_euler_and_heading_maps_are_the_jacobians_of_the_extraction() {
    for p in points() {
        let rp = |x: &Vec18| {
            let (r, q) = roll_pitch(&estimate(&p, x).c);
            SMatrix::<f64, 2, 1>::new(r, q)
        };
        let mut analytic = SMatrix::<f64, 2, N>::zeros();
        analytic
            .fixed_view_mut::<2, 3>(0, PSI)
            .copy_from(&roll_pitch_jacobian(&p.c));
        assert_columns_close("roll/pitch", &analytic, &numeric(rp));
        let k0 = heading(&p.c);
        let k = |x: &Vec18| {
            let d = esg_model::earth::wrap_pi(heading(&estimate(&p, x).c) - k0);
            SMatrix::<f64, 1, 1>::new(d)
        };
        assert_columns_close("heading", &heading_jacobian(&p.c), &numeric(k));
    }
}
