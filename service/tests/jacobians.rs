//! Every analytic Jacobian of the filter against central finite differences of the
//! implemented nonlinear functions (relative error < 1e-5), at operating points over
//! latitudes 10°–80°, rolled and pitched, turned case, misaligned pickoff, in both modes.

#![allow(clippy::needless_range_loop)] // index loops over state columns read like the maths

use esg_model::chain::{
    body_from_case, geographic_from_body, inertial_from_geographic, pickoff_from_case,
};
use esg_model::drift_model::{HarmonicDriftModel, PAPER_COEFFS_DEG_H};
use esg_model::earth::{sidereal_angle, wrap_pi, ARCMIN};
use esg_model::frames::{rotation_from_vector, Inertial, Vec3};
use nalgebra::{SMatrix, Vector3};
use ssgc_service::core::model::*;
use ssgc_service::core::state::{N, STATE_NAMES};

struct Point {
    est: Estimate,
    epoch: Epoch,
    int: esg_model::frames::Dcm<esg_model::frames::QuasiInertial, Inertial>,
    heading: f64,
}

fn points() -> Vec<Point> {
    let mut out = Vec::new();
    let t0 = 1_773_964_800_000_000_000u64; // 2026-03-20
    for (i, &lat_deg) in [10.0_f64, 35.0, 59.93, 80.0].iter().enumerate() {
        let lat = lat_deg.to_radians();
        let lon = 0.53 - 0.4 * i as f64;
        let t_ns = t0 + 3_600_000_000_000 * i as u64;
        let (k, th, ga) = (
            (30.0 + 77.0 * i as f64).to_radians(),
            0.03 - 0.02 * i as f64,
            -0.08 + 0.05 * i as f64,
        );
        let (az, tilt, psi) = (wrap_pi(-k + 0.01) + 7.0, lat - 0.004, 0.7 + 1.9 * i as f64);
        let delta = [10.0 * ARCMIN, -8.0 * ARCMIN, 6.0 * ARCMIN];
        let est_delta = [9.0 * ARCMIN, -7.0 * ARCMIN, 7.0 * ARCMIN];
        let c_i_h = inertial_from_geographic(lat, lon, sidereal_angle(t_ns));
        let c_c_kp = body_from_case(az, tilt, psi);
        let c_i_kp = c_i_h * geographic_from_body(k, th, ga) * c_c_kp;
        let h1_true = Vec3::<Inertial>::new(0.002, -0.003, -1.0).normalize();
        let h_kn = pickoff_from_case(&delta) * (c_i_kp.transpose() * h1_true);
        let f_body = Vec3::new(0.3, -0.2, 9.7);
        let epoch = Epoch::new(t_ns, h_kn, az, tilt, psi, th, ga, f_body, lat, lon);
        let est = Estimate {
            h1: Vec3::<Inertial>::new(0.0025, -0.0027, -1.0).normalize(),
            coefficients: PAPER_COEFFS_DEG_H,
            misalignment: est_delta,
            c_enh: [0.01, -0.02, 0.015],
        };
        // The int frame frozen a little before: ĥ1 has moved since.
        let int = quasi_inertial_frame(&Vec3::new(0.0026, -0.0026, -1.0).normalize()).unwrap();
        out.push(Point {
            est,
            epoch,
            int,
            heading: k,
        });
    }
    out
}

fn unit(c: usize) -> [f64; N] {
    let mut x = [0.0; N];
    x[c] = 1.0;
    x
}

fn scaled(c: usize, e: f64) -> [f64; N] {
    let mut x = unit(c);
    x[c] = e;
    x
}

/// Step per state: radians for Δh and δ, deg/h for coefficients and C_ENH.
fn eps(c: usize) -> f64 {
    match c {
        0 | 1 | 14..=16 => 1e-6,
        _ => 1e-4,
    }
}

fn check(name: &str, analytic: f64, fd: f64, scale: f64) {
    let err = (analytic - fd).abs() / scale.max(1e-300);
    assert!(
        err < 1e-5,
        "{name}: analytic {analytic:e} vs fd {fd:e} (rel {err:e})"
    );
}

fn own_heading(est: &Estimate, epoch: &Epoch, guess: f64) -> f64 {
    heading(est, epoch, AttitudeSource::Own(guess)).unwrap().1
}

#[test]
fn heading_sensitivity_matches_finite_differences() {
    for (pi, p) in points().iter().enumerate() {
        let k_ref = p.heading + 0.003;
        let s = heading_sensitivity(&p.est, &p.epoch, &p.int, k_ref).unwrap();
        let g =
            |est: &Estimate, ep: &Epoch, k: f64| ep.triad_inputs(est).unwrap().heading(k).unwrap();
        let scale = s.by_state.abs().max();
        for c in 0..N {
            let e = eps(c);
            let fd = wrap_pi(
                g(&p.est.moved(&scaled(c, e), &p.int), &p.epoch, k_ref)
                    - g(&p.est.moved(&scaled(c, -e), &p.int), &p.epoch, k_ref),
            ) / (2.0 * e);
            check(
                &format!("pt {pi} G_x[{}]", STATE_NAMES[c]),
                s.by_state[c],
                fd,
                scale,
            );
        }
        let e = 1e-6;
        let fd =
            wrap_pi(g(&p.est, &p.epoch, k_ref + e) - g(&p.est, &p.epoch, k_ref - e)) / (2.0 * e);
        check(&format!("pt {pi} G_K"), s.by_h2_heading, fd, 1.0);
        for j in 0..3 {
            let mut d = Vector3::zeros();
            d[j] = e;
            let mut ep_p = p.epoch;
            ep_p.h1_pickoff = Vec3::from_vector(rotation_from_vector(&d) * p.epoch.h1_pickoff.v);
            let mut ep_m = p.epoch;
            ep_m.h1_pickoff = Vec3::from_vector(rotation_from_vector(&-d) * p.epoch.h1_pickoff.v);
            let fd = wrap_pi(g(&p.est, &ep_p, k_ref) - g(&p.est, &ep_m, k_ref)) / (2.0 * e);
            check(&format!("pt {pi} G_pickoff[{j}]"), s.by_pickoff[j], fd, 1.0);
        }
        for j in 0..2 {
            let (mut ep_p, mut ep_m) = (p.epoch, p.epoch);
            if j == 0 {
                ep_p.roll += e;
                ep_m.roll -= e;
            } else {
                ep_p.pitch += e;
                ep_m.pitch -= e;
            }
            let fd = wrap_pi(g(&p.est, &ep_p, k_ref) - g(&p.est, &ep_m, k_ref)) / (2.0 * e);
            check(
                &format!("pt {pi} G_rollpitch[{j}]"),
                s.by_roll_pitch[j],
                fd,
                1.0,
            );
        }
    }
}

#[test]
fn fixed_point_heading_gradient_matches_finite_differences_and_22() {
    for (pi, p) in points().iter().enumerate() {
        let k = own_heading(&p.est, &p.epoch, p.heading);
        let s = heading_sensitivity(&p.est, &p.epoch, &p.int, k).unwrap();
        let grad = heading_gradient(&s, true);
        let scale = grad.abs().max();
        for c in 0..N {
            let e = eps(c);
            let fd = wrap_pi(
                own_heading(&p.est.moved(&scaled(c, e), &p.int), &p.epoch, k)
                    - own_heading(&p.est.moved(&scaled(c, -e), &p.int), &p.epoch, k),
            ) / (2.0 * e);
            check(
                &format!("pt {pi} dK/dx[{}]", STATE_NAMES[c]),
                grad[c],
                fd,
                scale,
            );
        }
        // (22): δK ≈ (sin α Δh_x − cos α Δh_y)/cos φ for a level base; with roll and pitch it
        // differs by a few percent, so compare the magnitude of the Δh gradient loosely.
        let mag = (grad[0].powi(2) + grad[1].powi(2)).sqrt();
        let want = 1.0 / p.epoch.lat.cos();
        assert!(
            (mag - want).abs() / want < 0.25,
            "pt {pi}: |dK/dh| {mag} vs 1/cos φ {want}"
        );
    }
}

fn drift_fd(p: &Point, own: bool, k_map: f64) -> SMatrix<f64, 3, N> {
    let model = HarmonicDriftModel;
    let w = |est: &Estimate| {
        let k = if own {
            own_heading(est, &p.epoch, k_map)
        } else {
            k_map
        };
        mapped_drift(&model, est, &p.epoch, k).v
    };
    let mut m = SMatrix::<f64, 3, N>::zeros();
    for c in 0..N {
        let e = eps(c);
        let d = (w(&p.est.moved(&scaled(c, e), &p.int)) - w(&p.est.moved(&scaled(c, -e), &p.int)))
            / (2.0 * e);
        m.set_column(c, &d);
    }
    m
}

#[test]
fn drift_and_dynamics_jacobians_match_finite_differences_in_both_modes() {
    let model = HarmonicDriftModel;
    for (pi, p) in points().iter().enumerate() {
        for own in [false, true] {
            let k = if own {
                own_heading(&p.est, &p.epoch, p.heading)
            } else {
                p.heading + 0.002
            };
            let s = heading_sensitivity(&p.est, &p.epoch, &p.int, k).unwrap();
            let dk = heading_gradient(&s, true);
            let jac = drift_jacobian(&model, &p.est, &p.epoch, k, own.then_some(&dk));
            let fd = drift_fd(p, own, k);
            for c in 0..N {
                let scale = fd.column(c).norm().max(jac.column(c).norm());
                if scale == 0.0 {
                    continue;
                }
                for r in 0..3 {
                    check(
                        &format!("pt {pi} own {own} dω[{r}]/d{}", STATE_NAMES[c]),
                        jac[(r, c)],
                        fd[(r, c)],
                        scale,
                    );
                }
            }
            // F rows: derivative of C^int (ω × ĥ) in int 1 and 3 along the estimate.
            let omega = mapped_drift(&model, &p.est, &p.epoch, k);
            let f = dynamics_rows(&jac, &omega, &p.est.h1, &p.int);
            let g = |x: &[f64; N]| {
                let est = p.est.moved(x, &p.int);
                let kk = if own {
                    own_heading(&est, &p.epoch, k)
                } else {
                    k
                };
                let w = mapped_drift(&model, &est, &p.epoch, kk);
                p.int.m * w.v.cross(&est.h1.v)
            };
            for c in 0..N {
                let e = eps(c);
                let d = (g(&scaled(c, e)) - g(&scaled(c, -e))) / (2.0 * e);
                let scale = d.norm().max(f.column(c).norm());
                if scale == 0.0 {
                    continue;
                }
                check(
                    &format!("pt {pi} own {own} F[0][{}]", STATE_NAMES[c]),
                    f[(0, c)],
                    d[0],
                    scale,
                );
                check(
                    &format!("pt {pi} own {own} F[1][{}]", STATE_NAMES[c]),
                    f[(1, c)],
                    d[2],
                    scale,
                );
            }
        }
    }
}

#[test]
fn measurement_jacobians_match_finite_differences() {
    for (pi, p) in points().iter().enumerate() {
        let k_ref = p.heading - 0.002;
        let h = calibration_jacobian(&p.est, &p.epoch, k_ref, &p.int);
        let hv = vertical_jacobian(&p.est, &p.epoch, &p.int);
        let scale = h.abs().max();
        for c in 0..N {
            let e = eps(c);
            let zp = calibration_measurement(
                &p.est.moved(&scaled(c, e), &p.int),
                &p.epoch,
                k_ref,
                &p.int,
            );
            let zm = calibration_measurement(
                &p.est.moved(&scaled(c, -e), &p.int),
                &p.epoch,
                k_ref,
                &p.int,
            );
            for r in 0..2 {
                check(
                    &format!("pt {pi} H[{r}][{}]", STATE_NAMES[c]),
                    h[(r, c)],
                    (zp[r] - zm[r]) / (2.0 * e),
                    scale,
                );
            }
            let vp = vertical_measurement(&p.est.moved(&scaled(c, e), &p.int), &p.epoch);
            let vm = vertical_measurement(&p.est.moved(&scaled(c, -e), &p.int), &p.epoch);
            check(
                &format!("pt {pi} Hv[{}]", STATE_NAMES[c]),
                hv[c],
                (vp - vm) / (2.0 * e),
                hv.abs().max(),
            );
        }
    }
}

#[test]
fn noise_jacobians_match_finite_differences() {
    for (pi, p) in points().iter().enumerate() {
        let k_ref = p.heading + 0.001;
        let g = calibration_noise_jacobian(&p.est, &p.epoch, k_ref, &p.int);
        let gv = vertical_noise_jacobian(&p.est, &p.epoch);
        let e = 1e-6;
        for j in 0..8 {
            let perturb = |sign: f64| {
                let mut ep = p.epoch;
                let mut k = k_ref;
                let d = sign * e;
                match j {
                    0..=2 => {
                        let mut v = Vector3::zeros();
                        v[j] = d;
                        ep.h1_pickoff =
                            Vec3::from_vector(rotation_from_vector(&v) * ep.h1_pickoff.v);
                    }
                    3 => ep.roll += d,
                    4 => ep.pitch += d,
                    5 => ep.lat += d,
                    6 => ep.lon += d,
                    _ => k += d,
                }
                (
                    calibration_measurement(&p.est, &ep, k, &p.int),
                    vertical_measurement(&p.est, &ep),
                )
            };
            let ((zp, vp), (zm, vm)) = (perturb(1.0), perturb(-1.0));
            for r in 0..2 {
                check(
                    &format!("pt {pi} G[{r}][{}]", NOISE_SOURCES[j]),
                    g[(r, j)],
                    (zp[r] - zm[r]) / (2.0 * e),
                    g.abs().max(),
                );
            }
            check(
                &format!("pt {pi} Gv[{}]", NOISE_SOURCES[j]),
                gv[j],
                (vp - vm) / (2.0 * e),
                gv.abs().max(),
            );
        }
    }
}

#[test]
fn correction_pair_principal_direction_is_the_vertical_channel() {
    // With the own heading, z1 and z2 carry one scalar: the Δh block of their H (built with the
    // fixed-point heading) has rank ≈ 1, its principal direction parallel to z_v's row.
    for p in points().iter().take(3) {
        let hz = |x: &[f64; N]| {
            let est = p.est.moved(x, &p.int);
            let k = own_heading(&est, &p.epoch, p.heading);
            calibration_measurement(&est, &p.epoch, k, &p.int)
        };
        let e = 1e-7;
        let mut m = nalgebra::Matrix2::zeros();
        for (c, idx) in [0usize, 1].into_iter().enumerate() {
            let (zp, zm) = (hz(&scaled(idx, e)), hz(&scaled(idx, -e)));
            m[(0, c)] = (zp[0] - zm[0]) / (2.0 * e);
            m[(1, c)] = (zp[1] - zm[1]) / (2.0 * e);
        }
        let svd = m.svd(true, true);
        let v = svd.v_t.unwrap().row(0).into_owned();
        let hv = vertical_jacobian(&p.est, &p.epoch, &p.int);
        let r = nalgebra::RowVector2::new(hv[0], hv[1]);
        let cos = (v.dot(&r) / (v.norm() * r.norm())).abs();
        let ratio = svd.singular_values[1] / svd.singular_values[0];
        assert!(cos > 0.999, "|cos| {cos}");
        assert!(ratio < 1e-2, "singular value ratio {ratio}");
    }
    let _ = unit(0);
}

#[test]
fn the_vertical_retraction_agrees_to_first_order_and_keeps_the_azimuth_out_of_z_v() {
    for (i, p) in points().iter().enumerate() {
        let up = p.epoch.inertial_from_geographic().m.column(2).into_owned();
        // First order: the same H row as the great-circle move (central differences).
        let hv = vertical_jacobian(&p.est, &p.epoch, &p.int);
        for c in [0, 1] {
            let e = eps(c);
            let vp = vertical_measurement(
                &p.est.moved_about_vertical(&scaled(c, e), &p.int, &up).0,
                &p.epoch,
            );
            let vm = vertical_measurement(
                &p.est.moved_about_vertical(&scaled(c, -e), &p.int, &up).0,
                &p.epoch,
            );
            let fd = (vp - vm) / (2.0 * e);
            assert!(
                (fd - hv[c]).abs() < 1e-6 * hv[c].abs().max(1.0),
                "point {i}, state {c}: fd {fd}, analytic {}",
                hv[c]
            );
        }
        // A 2° move along up × ĥ1 (a heading error): about the vertical, up · ĥ1 and so z_v
        // stay exactly the same; along the great circle they change by the curvature.
        // (In the int frame of ĥ1 itself, which an update builds before the next one.)
        let int = quasi_inertial_frame(&p.est.h1).unwrap();
        let east = up.cross(&p.est.h1.v).normalize();
        let q = int.m;
        let a = 2.0_f64.to_radians();
        let mut x = [0.0; N];
        x[0] = a * q.row(0).dot(&east.transpose());
        x[1] = a * q.row(2).dot(&east.transpose());
        let (about, rot) = p.est.moved_about_vertical(&x, &int, &up);
        let great = p.est.moved(&x, &int);
        let z0 = up.dot(&p.est.h1.v);
        assert!((up.dot(&about.h1.v) - z0).abs() < 1e-14, "point {i}");
        let curvature = (up.dot(&great.h1.v) - z0).abs();
        assert!(curvature > 1e-5 * z0.abs(), "point {i}: {curvature}");
        // The returned rotation is the one that moved ĥ1.
        assert!((rot * p.est.h1.v - about.h1.v).norm() < 1e-14, "point {i}");
    }
}

#[test]
fn the_drift_alone_is_the_drift_of_the_jacobian_step_bit_for_bit() {
    // The steps between evaluations of F take ω^i from `mapped_drift_in`: the same numbers.
    let model = HarmonicDriftModel;
    for (pi, p) in points().iter().enumerate() {
        let frames = EpochFrames::new(&p.epoch, &p.est).unwrap();
        for k in [p.heading, p.heading + 0.002] {
            let turn = esg_model::triad::Turn::new(k);
            let alone = mapped_drift_in(&model, &frames, &p.est, &p.epoch, &turn);
            let (with_jac, _) =
                drift_and_jacobian_in(&model, &frames, &p.est, &p.epoch, &turn, None);
            assert_eq!(
                alone.to_array().map(f64::to_bits),
                with_jac.to_array().map(f64::to_bits),
                "pt {pi}"
            );
            let reference = mapped_drift(&model, &p.est, &p.epoch, k);
            assert!(
                (alone.v - reference.v).norm() <= 1e-12 * reference.v.norm(),
                "pt {pi}"
            );
        }
    }
}

#[test]
fn consider_jacobians_match_finite_differences() {
    // ε = (ε_E, ε_N), the vertical's tilt error in geographic axes (docs/vertical.md §6): the
    // believed attitude R(ε) C^h_c, its roll and pitch by the extraction (11); ∂z/∂ε of both
    // modes' measurements and ∂K/∂ε of the own heading through the fixed point, (V10).
    for (pi, p) in points().iter().enumerate() {
        let k_ref = p.heading + 0.001;
        let own = own_heading(&p.est, &p.epoch, p.heading);
        let (th, ga) = (p.epoch.pitch, p.epoch.roll);
        let he = vertical_error_jacobian(
            &calibration_noise_jacobian(&p.est, &p.epoch, k_ref, &p.int),
            k_ref,
            th,
            ga,
        );
        let hv = vertical_error_jacobian(&vertical_noise_jacobian(&p.est, &p.epoch), own, th, ga);
        let s = heading_sensitivity(&p.est, &p.epoch, &p.int, own).unwrap();
        let j = roll_pitch_by_tilt(own, th, ga);
        let rp = [
            s.by_roll_pitch[0] / (1.0 - s.by_h2_heading),
            s.by_roll_pitch[1] / (1.0 - s.by_h2_heading),
        ];
        let gk = [
            rp[0] * j[(0, 0)] + rp[1] * j[(1, 0)],
            rp[0] * j[(0, 1)] + rp[1] * j[(1, 1)],
        ];
        // z_v at 59.93°: ∂z_v/∂ε ≈ (cos φ, 0), ∂K/∂ε ≈ (0, −tan φ) on a near-level base (V8).
        if pi == 2 {
            let lat = p.epoch.lat;
            assert!(
                (hv[0] - lat.cos()).abs() < 0.05 && hv[1].abs() < 0.05,
                "{hv}"
            );
            assert!(
                gk[0].abs() < 0.2 && (gk[1] + lat.tan()).abs() < 0.2,
                "{gk:?}"
            );
        }
        let e = 1e-6;
        for jc in 0..2 {
            let tilted = |sign: f64, k: f64| {
                let mut eps = Vector3::zeros();
                eps[jc] = sign * e;
                let c = rotation_from_vector(&eps) * geographic_from_body(k, th, ga).m;
                let mut ep = p.epoch;
                ep.pitch = c[(2, 1)].asin();
                ep.roll = (-c[(2, 0)]).atan2(c[(2, 2)]);
                ep
            };
            let dz = |k: f64| {
                let (zp, zm) = (tilted(1.0, k), tilted(-1.0, k));
                (
                    calibration_measurement(&p.est, &zp, k_ref, &p.int),
                    calibration_measurement(&p.est, &zm, k_ref, &p.int),
                    vertical_measurement(&p.est, &zp),
                    vertical_measurement(&p.est, &zm),
                )
            };
            let (cp, _, _, _) = dz(k_ref);
            let (_, cm, _, _) = dz(k_ref);
            for r in 0..2 {
                check(
                    &format!("pt {pi} H_e[{r}][{jc}]"),
                    he[(r, jc)],
                    (cp[r] - cm[r]) / (2.0 * e),
                    he.abs().max(),
                );
            }
            let (_, _, vp, vm) = dz(own);
            check(
                &format!("pt {pi} Hv_e[{jc}]"),
                hv[jc],
                (vp - vm) / (2.0 * e),
                hv.abs().max(),
            );
            let kp = own_heading(&p.est, &tilted(1.0, own), own);
            let km = own_heading(&p.est, &tilted(-1.0, own), own);
            check(
                &format!("pt {pi} dK/de[{jc}]"),
                gk[jc],
                wrap_pi(kp - km) / (2.0 * e),
                gk[0].abs().max(gk[1].abs()),
            );
        }
    }
}
