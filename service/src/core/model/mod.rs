//! The nonlinear functions the filter is built on, and their analytic linearizations:
//! the heading of the triad (10)–(11) and its fixed point, the mapped drift (9), the
//! measurements z1, z2 (12), (13), (15) and the vertical channel z_v (§5.3), the error
//! dynamics (18) and the noise sensitivities. Tests check every Jacobian here against
//! central finite differences of the functions here.

use super::state::{StateRow, C_ENH, DELTA, H1, H3, K0, N};
use esg_model::chain::{
    body_from_case_at, body_from_case_zero, geographic_from_body, inertial_from_geographic,
    inertial_from_geographic_at,
};
use esg_model::drift_model::{perpendicular, DriftModel, N_COEFFS};
use esg_model::earth::{radii_of_curvature, sidereal_angle, RAD_S_PER_DEG_H};
use esg_model::frames::{
    left_jacobian, rotation_and_left_jacobian, rotation_from_vector, rx, ry, rz, skew, Body, Case,
    Dcm, Geographic, Inertial, Pickoff, QuasiInertial, Vec3,
};
use esg_model::gyro::H2_INERTIAL;
use esg_model::triad::{triad, FixedPoint, TriadError, TriadInputs, Turn};
use nalgebra::{Matrix2, Matrix3, SMatrix, Vector3};

mod linearization;
mod measurement;

pub use linearization::{
    drift_and_jacobian_in, drift_jacobian, dynamics_rows, heading_gradient, heading_sensitivity,
    heading_sensitivity_in, heading_slope_in, mapped_drift_in, HeadingSensitivity,
};
pub use measurement::{
    calibration_jacobian, calibration_noise_jacobian, position_sigmas_rad, roll_pitch_by_tilt,
    vertical_error_jacobian, vertical_jacobian, vertical_noise_jacobian, NoiseSigmas,
    NOISE_SOURCES,
};

/// The estimated quantities the nonlinear functions depend on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// ĥ1^i, unit.
    pub h1: Vec3<Inertial>,
    /// Drift coefficients, deg/h.
    pub coefficients: [f64; N_COEFFS],
    /// Pickoff misalignment δ̂, rad.
    pub misalignment: [f64; 3],
    /// Ĉ_ENH, deg/h.
    pub c_enh: [f64; 3],
}

impl Estimate {
    /// The estimate moved by the error-state vector `x` (ĥ1 along the int axes 1 and 3,
    /// renormalized): `est.moved(x)` is what an estimate with error `x` from `self` would be.
    pub fn moved(&self, x: &[f64; N], int: &Dcm<QuasiInertial, Inertial>) -> Estimate {
        let q = int.transpose();
        let dh = q.m.column(0) * x[H1] + q.m.column(2) * x[H3];
        let mut e = *self;
        e.h1 = Vec3::from_vector((self.h1.v + dh).normalize());
        for j in 0..N_COEFFS {
            e.coefficients[j] += x[K0 + j];
        }
        for j in 0..3 {
            e.misalignment[j] += x[DELTA + j];
            e.c_enh[j] += x[C_ENH + j];
        }
        e
    }

    /// Full-state feedback (§5.4): the estimate minus the estimated error.
    pub fn corrected(&self, x: &[f64; N], int: &Dcm<QuasiInertial, Inertial>) -> Estimate {
        self.moved(&x.map(|v| -v), int)
    }

    /// [`Estimate::moved`] with the azimuthal part of the ĥ1 move (along `up × ĥ1`) applied
    /// as a rotation about the vertical `up` instead of along the great circle: equal to
    /// first order, but a heading error is such a rotation, and z_v (which only sees
    /// `up · ĥ1`) then carries no curvature term in it. Along the great circle a 140′
    /// azimuthal error leaves ≈ sin φ · 140′²/2 ≈ 150″ in z_v, against √R ≈ 17″ (§5.3).
    /// Also returns that rotation (inertial axes), which carries the Δh covariance along.
    pub fn moved_about_vertical(
        &self,
        x: &[f64; N],
        int: &Dcm<QuasiInertial, Inertial>,
        up: &Vector3<f64>,
    ) -> (Estimate, Matrix3<f64>) {
        let q = int.transpose();
        let dh = q.m.column(0) * x[H1] + q.m.column(2) * x[H3];
        let across = up.cross(&self.h1.v);
        let r = across.norm();
        let mut e = self.moved(x, int);
        if r < 1e-6 {
            // ĥ1 on the vertical: no azimuth to rotate.
            return (e, Matrix3::identity());
        }
        let east = across / r;
        let d_az = dh.dot(&east);
        let h = (self.h1.v + dh - east * d_az).normalize();
        let r_h = up.cross(&h).norm().max(1e-6);
        let (sa, ca) = (d_az / r_h).sin_cos();
        // Rodrigues about the unit vertical.
        let rot = Matrix3::identity() * ca + skew(up) * sa + up * up.transpose() * (1.0 - ca);
        e.h1 = Vec3::from_vector((rot * h).normalize());
        (e, rot)
    }

    /// Full-state feedback with [`Estimate::moved_about_vertical`].
    pub fn corrected_about_vertical(
        &self,
        x: &[f64; N],
        int: &Dcm<QuasiInertial, Inertial>,
        up: &Vector3<f64>,
    ) -> (Estimate, Matrix3<f64>) {
        self.moved_about_vertical(&x.map(|v| -v), int, up)
    }
}

/// The frozen triad `C^int_i = (C^i_q)^T` at ĥ1 (§1, `int`).
pub fn quasi_inertial_frame(
    h1: &Vec3<Inertial>,
) -> Result<Dcm<QuasiInertial, Inertial>, TriadError> {
    Ok(Dcm::from_matrix(triad(h1, &H2_INERTIAL)?.m.transpose()))
}

/// The measured data of one working step: pickoff, case drive, IMU, position, time.
#[derive(Debug, Clone, Copy)]
pub struct Epoch {
    /// Time of validity, UTC ns.
    pub t_ns: u64,
    /// Pickoff reading h1^kn,S.
    pub h1_pickoff: Vec3<Pickoff>,
    /// `C^c_kp(ψ)` from the mount and the case angle.
    pub body_from_case: Dcm<Body, Case>,
    /// IMU pitch, rad.
    pub pitch: f64,
    /// IMU roll, rad.
    pub roll: f64,
    /// Specific force in case axes, g0.
    pub n_case: Vec3<Case>,
    /// Geodetic latitude, rad.
    pub lat: f64,
    /// Longitude, rad.
    pub lon: f64,
    /// Sidereal angle S, rad.
    pub sidereal: f64,
}

/// What a working step takes from inputs that change seldom or never, kept across steps and
/// computed again only when such an input changes (bit for bit), so the numbers are those of
/// computing them every step: `C^c_b C^b_kp0` of the mount (fixed at installation), sin and cos
/// of the latitude (the aiding's, at the measurement rate), `R(δ̂)` and `J_l(δ̂)` (δ̂ moves only
/// in a measurement update).
#[derive(Debug, Clone, Copy, Default)]
pub struct SlowFrames {
    mount: Option<([u64; 2], Matrix3<f64>)>,
    latitude: Option<(u64, (f64, f64))>,
    misalignment: Option<([u64; 3], RotationAndJacobian)>,
}

/// `R(δ̂)` and `J_l(δ̂)`.
type RotationAndJacobian = (Matrix3<f64>, Matrix3<f64>);

impl SlowFrames {
    fn body_from_case_zero(&mut self, mount_azimuth: f64, mount_tilt: f64) -> Matrix3<f64> {
        let key = [mount_azimuth.to_bits(), mount_tilt.to_bits()];
        match self.mount {
            Some((k, m)) if k == key => m,
            _ => {
                let m = body_from_case_zero(mount_azimuth, mount_tilt);
                self.mount = Some((key, m));
                m
            }
        }
    }

    fn latitude_sin_cos(&mut self, lat: f64) -> (f64, f64) {
        match self.latitude {
            Some((k, sc)) if k == lat.to_bits() => sc,
            _ => {
                let sc = lat.sin_cos();
                self.latitude = Some((lat.to_bits(), sc));
                sc
            }
        }
    }

    /// `R(δ̂)` and `J_l(δ̂)`.
    fn misalignment(&mut self, misalignment: &[f64; 3]) -> RotationAndJacobian {
        let key = misalignment.map(f64::to_bits);
        match self.misalignment {
            Some((k, r)) if k == key => r,
            _ => {
                let r = rotation_and_left_jacobian(&Vector3::from_row_slice(misalignment));
                self.misalignment = Some((key, r));
                r
            }
        }
    }
}

impl Epoch {
    /// Builds the epoch; `specific_force` in body axes, m/s².
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        t_ns: u64,
        h1_pickoff: Vec3<Pickoff>,
        mount_azimuth: f64,
        mount_tilt: f64,
        case_angle: f64,
        pitch: f64,
        roll: f64,
        specific_force: Vec3<Body>,
        lat: f64,
        lon: f64,
    ) -> Self {
        Self::with_slow_frames(
            &mut SlowFrames::default(),
            t_ns,
            h1_pickoff,
            mount_azimuth,
            mount_tilt,
            case_angle,
            pitch,
            roll,
            specific_force,
            lat,
            lon,
        )
    }

    /// [`Epoch::new`] with the mount from `slow`.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn with_slow_frames(
        slow: &mut SlowFrames,
        t_ns: u64,
        h1_pickoff: Vec3<Pickoff>,
        mount_azimuth: f64,
        mount_tilt: f64,
        case_angle: f64,
        pitch: f64,
        roll: f64,
        specific_force: Vec3<Body>,
        lat: f64,
        lon: f64,
    ) -> Self {
        let c_c_kp = body_from_case_at(
            &slow.body_from_case_zero(mount_azimuth, mount_tilt),
            case_angle,
        );
        Self {
            t_ns,
            h1_pickoff,
            body_from_case: c_c_kp,
            pitch,
            roll,
            n_case: c_c_kp.transpose() * specific_force.scale(1.0 / esg_model::earth::G0),
            lat,
            lon,
            sidereal: sidereal_angle(t_ns),
        }
    }

    /// `C^i_h`.
    pub fn inertial_from_geographic(&self) -> Dcm<Inertial, Geographic> {
        inertial_from_geographic(self.lat, self.lon, self.sidereal)
    }

    /// `C^i_h` with the latitude's sine and cosine from `slow`.
    fn inertial_from_geographic_with(&self, slow: &mut SlowFrames) -> Dcm<Inertial, Geographic> {
        inertial_from_geographic_at(slow.latitude_sin_cos(self.lat), self.lon, self.sidereal)
    }

    /// `h^kp = C^kp_kn(δ̂) h1^kn,S`, the measured spin axis in case axes.
    pub fn spin_axis_case(&self, misalignment: &[f64; 3]) -> Vec3<Case> {
        let r = rotation_from_vector(&Vector3::from_row_slice(misalignment));
        Vec3::from_vector((r * self.h1_pickoff.v).normalize())
    }

    /// `u^c = (Rx(θ) Ry(γ))^T e_H`: the up direction in body axes from roll and pitch alone.
    pub fn up_body(&self) -> Vec3<Body> {
        Vec3::from_vector((rx(self.pitch) * ry(self.roll)).transpose() * Vector3::z())
    }

    /// The triad inputs of (10) for the estimate.
    pub fn triad_inputs(&self, est: &Estimate) -> Result<TriadInputs, TriadError> {
        let h1_body = self.body_from_case * self.spin_axis_case(&est.misalignment);
        TriadInputs::new(
            h1_body,
            &est.h1,
            &H2_INERTIAL,
            &self.inertial_from_geographic(),
            self.pitch,
            self.roll,
        )
    }
}

/// What the functions of one working step share, built once per step from the epoch and the
/// estimate: `C^i_h`, the level part `Rx(θ) Ry(γ)` of `C^h_c`, the measured spin axis through
/// δ̂ and its derivative, and the triad inputs. The functions of `(est, epoch)` below build it
/// themselves; the working step builds it once and calls their `_in` forms.
#[derive(Debug, Clone, Copy)]
pub struct EpochFrames {
    /// `C^i_h`.
    pub inertial_from_geographic: Dcm<Inertial, Geographic>,
    /// `Rx(θ) Ry(γ)`: `C^h_c = Rz(−K) Rx(θ) Ry(γ)`.
    level_from_body: Matrix3<f64>,
    /// `Rx(−θ)` and `Ry(−γ)`.
    rx_minus_pitch: Matrix3<f64>,
    ry_minus_roll: Matrix3<f64>,
    /// `C^kp_kn(δ̂) = R(δ̂)`.
    case_from_pickoff: Matrix3<f64>,
    /// `h^kp`, the measured spin axis in case axes.
    pub spin_axis_case: Vec3<Case>,
    /// `∂h^kp/∂δ̂`.
    spin_axis_case_by_misalignment: Matrix3<f64>,
    /// The triad inputs of (10).
    pub triad: TriadInputs,
}

impl EpochFrames {
    /// The frames of `epoch` for the estimate `est`.
    pub fn new(epoch: &Epoch, est: &Estimate) -> Result<Self, TriadError> {
        Self::with_slow_frames(epoch, est, &mut SlowFrames::default())
    }

    /// [`EpochFrames::new`] with the latitude's sine and cosine, `R(δ̂)` and `J_l(δ̂)` from
    /// `slow`.
    #[inline] // built in the caller's frame, not copied out of a `Result`
    pub fn with_slow_frames(
        epoch: &Epoch,
        est: &Estimate,
        slow: &mut SlowFrames,
    ) -> Result<Self, TriadError> {
        let c_i_h = epoch.inertial_from_geographic_with(slow);
        let (rx_pitch, ry_roll) = (rx(epoch.pitch), ry(epoch.roll));
        let level_from_body = rx_pitch * ry_roll;
        let (case_from_pickoff, left_jacobian_of_delta) = slow.misalignment(&est.misalignment);
        let h = Vec3::<Case>::from_vector((case_from_pickoff * epoch.h1_pickoff.v).normalize());
        let h1_body = epoch.body_from_case * h;
        let triad = TriadInputs::with_level_from_body(
            h1_body,
            &est.h1,
            &H2_INERTIAL,
            &c_i_h,
            epoch.pitch,
            epoch.roll,
            &level_from_body,
        )?;
        Ok(Self {
            inertial_from_geographic: c_i_h,
            level_from_body,
            rx_minus_pitch: rx_pitch.transpose(),
            ry_minus_roll: ry_roll.transpose(),
            case_from_pickoff,
            spin_axis_case: h,
            spin_axis_case_by_misalignment: -skew(&h.v) * left_jacobian_of_delta,
            triad,
        })
    }

    /// `C^h_c` at heading `k`: `Rz(−k) Rx(θ) Ry(γ)`.
    fn geographic_from_body(&self, k: &Turn) -> Matrix3<f64> {
        let (s, c) = (k.sin(), k.cos());
        let l = &self.level_from_body;
        let mut m = *l;
        for j in 0..3 {
            m[(0, j)] = c * l[(0, j)] + s * l[(1, j)];
            m[(1, j)] = -s * l[(0, j)] + c * l[(1, j)];
        }
        m
    }
}

/// Where the heading that builds h2^c (4) and maps the drift (9) comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AttitudeSource {
    /// Calibration: a reference heading (rad).
    Reference(f64),
    /// Correction: the instrument's own heading, the fixed point of §4 (guess, rad).
    Own(f64),
}

/// The heading of the mode's attitude source: `(mapping heading, output heading)`.
pub fn heading(
    est: &Estimate,
    epoch: &Epoch,
    source: AttitudeSource,
) -> Result<(f64, f64), TriadError> {
    let t = epoch.triad_inputs(est)?;
    match source {
        AttitudeSource::Reference(k) => Ok((k, t.heading(k)?)),
        AttitudeSource::Own(guess) => {
            let FixedPoint { heading, .. } = t.heading_fixed_point(guess)?;
            Ok((heading, heading))
        }
    }
}

/// The mapped drift ω^i (9) with the estimated model, at mapping heading `k`.
pub fn mapped_drift<M: DriftModel>(
    model: &M,
    est: &Estimate,
    epoch: &Epoch,
    k: f64,
) -> Vec3<Inertial> {
    let c_i_h = epoch.inertial_from_geographic();
    let c_i_kp = c_i_h * geographic_from_body(k, epoch.pitch, epoch.roll) * epoch.body_from_case;
    let h = epoch.spin_axis_case(&est.misalignment);
    let w = model.drift(&est.coefficients, &h.v, &epoch.n_case.v);
    let w_perp = Vec3::<Case>::from_vector(perpendicular(&w, &h.v));
    c_i_kp * w_perp + c_i_h * Vec3::<Geographic>::from_array(est.c_enh).scale(RAD_S_PER_DEG_H)
}

/// z1, z2 of calibration (12), (13), (15): predicted minus measured, with reference heading
/// `k_ref`.
pub fn calibration_measurement(
    est: &Estimate,
    epoch: &Epoch,
    k_ref: f64,
    int: &Dcm<QuasiInertial, Inertial>,
) -> [f64; 2] {
    let c_i_h = epoch.inertial_from_geographic();
    let c_i_c = c_i_h * geographic_from_body(k_ref, epoch.pitch, epoch.roll);
    let h1_c = epoch.body_from_case * epoch.spin_axis_case(&est.misalignment);
    let h2_c = c_i_c.transpose() * H2_INERTIAL;
    let z1 = est.h1.dot(&H2_INERTIAL) - h1_c.dot(&h2_c);
    let h1_et = c_i_c * h1_c;
    let z2 = (*int * (est.h1 - h1_et)).x();
    [z1, z2]
}

/// z_v of correction (§5.3): the vertical channel, which needs no heading.
pub fn vertical_measurement(est: &Estimate, epoch: &Epoch) -> f64 {
    let up_i = epoch.inertial_from_geographic().m.column(2).into_owned();
    let h1_c = epoch.body_from_case * epoch.spin_axis_case(&est.misalignment);
    up_i.dot(&est.h1.v) - epoch.up_body().dot(&h1_c)
}

/// `d ĥ1 / d x_{h1,h3}`: the int axes 1 and 3 projected perpendicular to ĥ1 (renormalization).
pub(super) fn spin_axis_directions(
    h1: &Vec3<Inertial>,
    int: &Dcm<QuasiInertial, Inertial>,
) -> (Vector3<f64>, Vector3<f64>) {
    let q = int.m.transpose();
    let p = Matrix3::identity() - h1.v * h1.v.transpose();
    (p * q.column(0), p * q.column(2))
}

/// `∂h^kp/∂δ̂ = −[h^kp×] J_l(δ̂)`.
pub(super) fn spin_axis_case_by_misalignment(
    h: &Vec3<Case>,
    misalignment: &[f64; 3],
) -> Matrix3<f64> {
    -skew(&h.v) * left_jacobian(&Vector3::from_row_slice(misalignment))
}
