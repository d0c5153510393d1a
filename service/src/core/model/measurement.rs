//! The measurement Jacobians H (19)–(21) and of the vertical channel (§5.3), and the noise
//! sensitivities G of both.

use super::*;

/// H of (19)–(21) for calibration (2 × 20).
pub fn calibration_jacobian(
    est: &Estimate,
    epoch: &Epoch,
    k_ref: f64,
    int: &Dcm<QuasiInertial, Inertial>,
) -> SMatrix<f64, 2, N> {
    let c_i_c =
        epoch.inertial_from_geographic() * geographic_from_body(k_ref, epoch.pitch, epoch.roll);
    let h2_c = c_i_c.transpose().m * H2_INERTIAL.v;
    let h = epoch.spin_axis_case(&est.misalignment);
    let dh_dd = spin_axis_case_by_misalignment(&h, &est.misalignment);
    let (v1, v3) = spin_axis_directions(&est.h1, int);
    let mut m = SMatrix::<f64, 2, N>::zeros();
    m[(0, H1)] = H2_INERTIAL.v.dot(&v1);
    m[(0, H3)] = H2_INERTIAL.v.dot(&v3);
    m[(1, H1)] = (int.m * v1)[0];
    m[(1, H3)] = (int.m * v3)[0];
    let r1 = -(h2_c.transpose() * epoch.body_from_case.m * dh_dd);
    let r2 = -(int.m * c_i_c.m * epoch.body_from_case.m * dh_dd)
        .row(0)
        .into_owned();
    for j in 0..3 {
        m[(0, DELTA + j)] = r1[j];
        m[(1, DELTA + j)] = r2[j];
    }
    m
}

/// H of z_v (1 × 20).
pub fn vertical_jacobian(
    est: &Estimate,
    epoch: &Epoch,
    int: &Dcm<QuasiInertial, Inertial>,
) -> StateRow {
    let up_i = epoch.inertial_from_geographic().m.column(2).into_owned();
    let h = epoch.spin_axis_case(&est.misalignment);
    let dh_dd = spin_axis_case_by_misalignment(&h, &est.misalignment);
    let (v1, v3) = spin_axis_directions(&est.h1, int);
    let mut m = StateRow::zeros();
    m[H1] = up_i.dot(&v1);
    m[H3] = up_i.dot(&v3);
    let r = -(epoch.up_body().v.transpose() * epoch.body_from_case.m * dh_dd);
    for j in 0..3 {
        m[DELTA + j] = r[j];
    }
    m
}

/// Noise sources of the measurements, in the column order of the G matrices.
pub const NOISE_SOURCES: [&str; 8] = [
    "pickoff_x",
    "pickoff_y",
    "pickoff_z",
    "roll",
    "pitch",
    "lat",
    "lon",
    "ref_heading",
];

/// 1σ of the noise sources, in `NOISE_SOURCES` order (rad).
pub type NoiseSigmas = [f64; 8];

/// ∂(roll, pitch)/∂ε for a small tilt ε = (ε_E, ε_N) of the vertical, geographic axes, that
/// makes the believed attitude `R(ε) C^h_c` (docs/vertical.md §5): (11) differentiated, rows
/// roll, pitch.
pub fn roll_pitch_by_tilt(heading: f64, pitch: f64, roll: f64) -> Matrix2<f64> {
    let c = geographic_from_body(heading, pitch, roll).m;
    let (a, b) = (-c[(2, 0)], c[(2, 2)]);
    let den = a * a + b * b;
    let cp = (1.0 - c[(2, 1)].powi(2)).max(1e-30).sqrt();
    let mut j = Matrix2::zeros();
    for i in 0..2 {
        let dc = skew(&Vector3::ith(i, 1.0)) * c;
        let (da, db) = (-dc[(2, 0)], dc[(2, 2)]);
        j[(0, i)] = (b * da - a * db) / den;
        j[(1, i)] = dc[(2, 1)] / cp;
    }
    j
}

/// ∂z/∂ε of the consider state ε = (ε_E, ε_N), the vertical's tilt error in geographic axes
/// (docs/vertical.md §6), from a noise sensitivity G (z_v's or (z1, z2)'s): its roll and pitch
/// columns (`NOISE_SOURCES` 3, 4) through [`roll_pitch_by_tilt`] at the attitude the
/// measurement is built with.
pub fn vertical_error_jacobian<const D: usize>(
    g: &SMatrix<f64, D, 8>,
    heading: f64,
    pitch: f64,
    roll: f64,
) -> SMatrix<f64, D, 2> {
    g.fixed_columns::<2>(3) * roll_pitch_by_tilt(heading, pitch, roll)
}

/// σ of latitude and longitude (rad) for a horizontal position σ in metres.
pub fn position_sigmas_rad(lat: f64, height: f64, sigma_m: f64) -> (f64, f64) {
    let (m, n) = radii_of_curvature(lat);
    (
        sigma_m / (m + height),
        sigma_m / ((n + height) * lat.cos().max(1e-6)),
    )
}

/// ∂C^i_h/∂lat and ∂C^i_h/∂lon applied to a vector in geographic axes.
fn geographic_derivatives(
    c_i_h: &Dcm<Inertial, Geographic>,
    lat: f64,
    v_h: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let (e, n, u) = (c_i_h.m.column(0), c_i_h.m.column(1), c_i_h.m.column(2));
    let (s, c) = lat.sin_cos();
    let d_lat = -u * v_h.y + n * v_h.z;
    let d_lon = (n * s - u * c) * v_h.x - e * (s * v_h.y) + e * (c * v_h.z);
    (d_lat, d_lon)
}

/// G = ∂(z1, z2)/∂(noise) for calibration (2 × 8).
pub fn calibration_noise_jacobian(
    est: &Estimate,
    epoch: &Epoch,
    k_ref: f64,
    int: &Dcm<QuasiInertial, Inertial>,
) -> SMatrix<f64, 2, 8> {
    let c_i_h = epoch.inertial_from_geographic();
    let c_h_c = geographic_from_body(k_ref, epoch.pitch, epoch.roll);
    let c_i_c = c_i_h * c_h_c;
    let h1_c = (epoch.body_from_case * epoch.spin_axis_case(&est.misalignment)).v;
    let h2_h = c_i_h.transpose().m * H2_INERTIAL.v;
    let (ryi, rxi, rzk) = (ry(-epoch.roll), rx(-epoch.pitch), rz(k_ref));
    let h2_c = ryi * rxi * rzk * h2_h;
    let c_c_kn =
        epoch.body_from_case.m * rotation_from_vector(&Vector3::from_row_slice(&est.misalignment));
    let dh1c_dphi = -c_c_kn * skew(&epoch.h1_pickoff.v);
    let row0 = int.m.row(0).into_owned();
    let mut g = SMatrix::<f64, 2, 8>::zeros();
    // Pickoff.
    let g1 = -(h2_c.transpose() * dh1c_dphi);
    let g2 = -(row0 * c_i_c.m * dh1c_dphi);
    for j in 0..3 {
        g[(0, j)] = g1[j];
        g[(1, j)] = g2[j];
    }
    // Roll, pitch, reference heading: z1 through h2^c, z2 through C^i_c.
    let (rzm, rxp, ryp) = (rz(-k_ref), rx(epoch.pitch), ry(epoch.roll));
    g[(0, 3)] = -h1_c.dot(&(-Vector3::y().cross(&h2_c)));
    g[(0, 4)] = -h1_c.dot(&(ryi * (-Vector3::x().cross(&(rxi * rzk * h2_h)))));
    g[(0, 7)] = -h1_c.dot(&(ryi * rxi * Vector3::z().cross(&(rzk * h2_h))));
    let ci = int.m * c_i_h.m;
    g[(1, 3)] = -(ci.row(0) * rzm * rxp * Vector3::y().cross(&(ryp * h1_c)))[0];
    g[(1, 4)] = -(ci.row(0) * rzm * Vector3::x().cross(&(rxp * ryp * h1_c)))[0];
    g[(1, 7)] = (ci.row(0) * Vector3::z().cross(&(c_h_c.m * h1_c)))[0];
    // Position: z1 through h2^h = C^h_i h2^i, z2 through C^i_h.
    let e = c_i_h.m.column(0).into_owned();
    let n = c_i_h.m.column(1).into_owned();
    let u = c_i_h.m.column(2).into_owned();
    let (s, c) = epoch.lat.sin_cos();
    let h2 = H2_INERTIAL.v;
    let dh2h_dlat = Vector3::new(0.0, -u.dot(&h2), n.dot(&h2));
    let dh2h_dlon = Vector3::new((n * s - u * c).dot(&h2), -s * e.dot(&h2), c * e.dot(&h2));
    g[(0, 5)] = -h1_c.dot(&(ryi * rxi * rzk * dh2h_dlat));
    g[(0, 6)] = -h1_c.dot(&(ryi * rxi * rzk * dh2h_dlon));
    let h1_h = c_h_c.m * h1_c;
    let (d_lat, d_lon) = geographic_derivatives(&c_i_h, epoch.lat, &h1_h);
    g[(1, 5)] = -row0.dot(&d_lat.transpose());
    g[(1, 6)] = -row0.dot(&d_lon.transpose());
    g
}

/// G = ∂z_v/∂(noise) for correction (1 × 8; the reference-heading column is zero).
pub fn vertical_noise_jacobian(est: &Estimate, epoch: &Epoch) -> SMatrix<f64, 1, 8> {
    let c_i_h = epoch.inertial_from_geographic();
    let h1_c = (epoch.body_from_case * epoch.spin_axis_case(&est.misalignment)).v;
    let u_c = epoch.up_body().v;
    let c_c_kn =
        epoch.body_from_case.m * rotation_from_vector(&Vector3::from_row_slice(&est.misalignment));
    let dh1c_dphi = -c_c_kn * skew(&epoch.h1_pickoff.v);
    let mut g = SMatrix::<f64, 1, 8>::zeros();
    let gp = -(u_c.transpose() * dh1c_dphi);
    for j in 0..3 {
        g[j] = gp[j];
    }
    let ryi = ry(-epoch.roll);
    let rxi = rx(-epoch.pitch);
    g[3] = -h1_c.dot(&(-Vector3::y().cross(&u_c)));
    g[4] = -h1_c.dot(&(ryi * (-Vector3::x().cross(&(rxi * Vector3::z())))));
    let n = c_i_h.m.column(1).into_owned();
    let e = c_i_h.m.column(0).into_owned();
    g[5] = n.dot(&est.h1.v);
    g[6] = epoch.lat.cos() * e.dot(&est.h1.v);
    g
}
