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
use nalgebra::{Matrix3, SMatrix, Vector3};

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
fn spin_axis_directions(
    h1: &Vec3<Inertial>,
    int: &Dcm<QuasiInertial, Inertial>,
) -> (Vector3<f64>, Vector3<f64>) {
    let q = int.m.transpose();
    let p = Matrix3::identity() - h1.v * h1.v.transpose();
    (p * q.column(0), p * q.column(2))
}

/// `∂h^kp/∂δ̂ = −[h^kp×] J_l(δ̂)`.
fn spin_axis_case_by_misalignment(h: &Vec3<Case>, misalignment: &[f64; 3]) -> Matrix3<f64> {
    -skew(&h.v) * left_jacobian(&Vector3::from_row_slice(misalignment))
}

/// `dK/dε` for a small rotation ε (geographic axes) of `C^h_c`: (11) differentiated.
fn heading_by_rotation(c_h_c: &Dcm<Geographic, Body>) -> Vector3<f64> {
    let b = c_h_c.m.column(1);
    let rho2 = b.x * b.x + b.y * b.y;
    Vector3::new(b.z * b.x / rho2, b.z * b.y / rho2, -1.0)
}

/// Sensitivities of the triad heading G(K', x) of (10)–(11) at one epoch.
#[derive(Debug, Clone, Copy)]
pub struct HeadingSensitivity {
    /// ∂G/∂x (only Δh and Δδ columns are non-zero).
    pub by_state: StateRow,
    /// ∂G/∂K' (the heading that builds h2^c); ≈ sin²φ.
    pub by_h2_heading: f64,
    /// ∂G/∂φ for a small rotation φ of the pickoff reading (pickoff noise), per axis.
    pub by_pickoff: [f64; 3],
    /// ∂G/∂γ (roll) and ∂G/∂θ (pitch).
    pub by_roll_pitch: [f64; 2],
}

/// ∂G/∂(x, K', noise) at heading `k_h2` for h2^c: analytic, through the triad rotations.
pub fn heading_sensitivity(
    est: &Estimate,
    epoch: &Epoch,
    int: &Dcm<QuasiInertial, Inertial>,
    k_h2: f64,
) -> Result<HeadingSensitivity, TriadError> {
    heading_sensitivity_in(
        &EpochFrames::new(epoch, est)?,
        est,
        epoch,
        int,
        &Turn::new(k_h2),
    )
}

/// The rotation θ of a triad (6) for changes `da`, `db` of its two vectors a, b,
/// `θ = q1 (q3·da) + a (q1·db − cos β q1·da)/sin β − q3 (q1·da)`, seen through `u`: the two
/// linear forms of `u · θ = wa · da + wb · db`.
fn triad_rotation_forms(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    u: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let c = a.cross(b);
    let sin_b = c.norm();
    let cos_b = a.dot(b);
    let q1 = c / sin_b;
    let q3 = q1.cross(a);
    // u·θ = (u·q1)(q3·da) + (u·a)(q1·db − cos β q1·da)/sin β − (u·q3)(q1·da).
    let (uq1, ua, uq3) = (u.dot(&q1), u.dot(a), u.dot(&q3));
    let wa = q3 * uq1 - q1 * (ua * cos_b / sin_b + uq3);
    let wb = q1 * (ua / sin_b);
    (wa, wb)
}

/// [`heading_sensitivity`] with the frames of the step.
pub fn heading_sensitivity_in(
    frames: &EpochFrames,
    est: &Estimate,
    epoch: &Epoch,
    int: &Dcm<QuasiInertial, Inertial>,
    k_h2: &Turn,
) -> Result<HeadingSensitivity, TriadError> {
    let t = &frames.triad;
    let solution = t.solve_turn(k_h2)?;
    let c_h_c = solution.attitude;
    let g = heading_by_rotation(&c_h_c);
    let c_h_i = t.geographic_from_inertial;
    let a_c = t.h1_body.v;
    let b_c = solution.h2_body.v;
    // ε = C^h_i θ_i − C^h_c θ_c, seen through g: linear forms on the changes of the triad
    // vectors in inertial axes (a only: h2^i is fixed) and in body axes (a and b).
    let (wa_i, _) = triad_rotation_forms(&est.h1.v, &H2_INERTIAL.v, &(c_h_i.m.transpose() * g));
    let (wa_c, wb_c) = triad_rotation_forms(&a_c, &b_c, &-(c_h_c.m.transpose() * g));

    let mut by_state = StateRow::zeros();
    let (v1, v3) = spin_axis_directions(&est.h1, int);
    by_state[H1] = wa_i.dot(&v1);
    by_state[H3] = wa_i.dot(&v3);
    // ∂h1^c/∂δ̂ = C^c_kp ∂h^kp/∂δ̂: the form through C^c_kp first.
    let wa_case = epoch.body_from_case.m.transpose() * wa_c;
    let by_delta = frames.spin_axis_case_by_misalignment.transpose() * wa_case;
    for j in 0..3 {
        by_state[DELTA + j] = by_delta[j];
    }
    // h2^c = Ry(−γ) Rx(−θ) Rz(K') h2^h.
    let rzk_h2 = solution.h2_level;
    let (ryi, rxi) = (&frames.ry_minus_roll, &frames.rx_minus_pitch);
    let by_h2_heading = wb_c.dot(&(ryi * (rxi * Vector3::new(-rzk_h2.y, rzk_h2.x, 0.0))));
    let by_roll = wb_c.dot(&-Vector3::y().cross(&b_c));
    let by_pitch = wb_c.dot(&-(ryi * Vector3::x().cross(&(rxi * rzk_h2))));
    // Pickoff noise: h^kn → R(φ) h^kn, so h1^c changes by −C^c_kn [h^kn×] φ; the form
    // r · (−[h^kn×] φ) = φ · (h^kn × r).
    let r = frames.case_from_pickoff.transpose() * wa_case;
    let by_pickoff = epoch.h1_pickoff.v.cross(&r);
    Ok(HeadingSensitivity {
        by_state,
        by_h2_heading,
        by_pickoff: [by_pickoff.x, by_pickoff.y, by_pickoff.z],
        by_roll_pitch: [by_roll, by_pitch],
    })
}

/// ∂K/∂x of the output heading: in correction by the implicit-function rule on the fixed
/// point K = G(K, x), `G_x / (1 − G_K)`; in calibration (reference fixed) `G_x`.
pub fn heading_gradient(s: &HeadingSensitivity, own: bool) -> StateRow {
    if own {
        s.by_state / (1.0 - s.by_h2_heading)
    } else {
        s.by_state
    }
}

/// ∂ω^i/∂x (3 × 20) of the mapped drift; `dk_dx` is ∂(mapping heading)/∂x (zero in
/// calibration, where the reference heading maps the drift).
pub fn drift_jacobian<M: DriftModel>(
    model: &M,
    est: &Estimate,
    epoch: &Epoch,
    k: f64,
    dk_dx: Option<&StateRow>,
) -> SMatrix<f64, 3, N> {
    let c_i_h = epoch.inertial_from_geographic();
    let c_i_kp =
        (c_i_h * geographic_from_body(k, epoch.pitch, epoch.roll)).m * epoch.body_from_case.m;
    let h = epoch.spin_axis_case(&est.misalignment);
    let dh_dd = spin_axis_case_by_misalignment(&h, &est.misalignment);
    drift_jacobian_of(model, est, epoch, &c_i_h.m, &c_i_kp, &h.v, &dh_dd, dk_dx).1
}

/// The mapped drift ω^i (9) and ∂ω^i/∂x at mapping heading `k`, sharing the frames of the step
/// ([`mapped_drift`], [`drift_jacobian`]).
pub fn drift_and_jacobian_in<M: DriftModel>(
    model: &M,
    frames: &EpochFrames,
    est: &Estimate,
    epoch: &Epoch,
    k: &Turn,
    dk_dx: Option<&StateRow>,
) -> (Vec3<Inertial>, SMatrix<f64, 3, N>) {
    let c_i_h = frames.inertial_from_geographic.m;
    let c_i_kp = c_i_h * frames.geographic_from_body(k) * epoch.body_from_case.m;
    drift_jacobian_of(
        model,
        est,
        epoch,
        &c_i_h,
        &c_i_kp,
        &frames.spin_axis_case.v,
        &frames.spin_axis_case_by_misalignment,
        dk_dx,
    )
}

/// ω^i and ∂ω^i/∂x from `C^i_h`, `C^i_kp`, h^kp and ∂h^kp/∂δ̂. The model is linear in its
/// coefficients (the contract of [`DriftModel`]): ω^kp is the basis summed with them.
#[allow(clippy::too_many_arguments)]
fn drift_jacobian_of<M: DriftModel>(
    model: &M,
    est: &Estimate,
    epoch: &Epoch,
    c_i_h: &Matrix3<f64>,
    c_i_kp: &Matrix3<f64>,
    h: &Vector3<f64>,
    dh_dd: &Matrix3<f64>,
    dk_dx: Option<&StateRow>,
) -> (Vec3<Inertial>, SMatrix<f64, 3, N>) {
    let n = epoch.n_case.v;
    let basis = model.basis(h, &n);
    let mut w = Vector3::zeros();
    for (f, k) in basis.iter().zip(&est.coefficients) {
        w += f * *k;
    }
    let w = w * RAD_S_PER_DEG_H;
    let w_case_i = c_i_kp * perpendicular(&w, h);
    let omega = Vec3::from_vector(
        w_case_i + c_i_h * (Vector3::from_row_slice(&est.c_enh) * RAD_S_PER_DEG_H),
    );
    let p = Matrix3::identity() - h * h.transpose();
    let c_i_kp_p = c_i_kp * p * RAD_S_PER_DEG_H;
    let mut jac = SMatrix::<f64, 3, N>::zeros();
    for (j, f) in basis.iter().enumerate() {
        jac.set_column(K0 + j, &(c_i_kp_p * f));
    }
    let jh = model.jacobian_h(&est.coefficients, h, &n) * RAD_S_PER_DEG_H;
    // ∂ω⊥/∂h = P⊥ J − (ωᵀh) I − h ωᵀ, through ∂h/∂δ̂ (§5.2 M_δ).
    let m_delta = (p * jh - Matrix3::identity() * w.dot(h) - h * w.transpose()) * dh_dd;
    let d = c_i_kp * m_delta;
    for j in 0..3 {
        jac.set_column(DELTA + j, &d.column(j).into_owned());
        jac.set_column(C_ENH + j, &(c_i_h.column(j) * RAD_S_PER_DEG_H));
    }
    if let Some(dk) = dk_dx {
        // Rotation of the case-mapped drift about the vertical: dω/dK = −H^i × ω_case^i.
        let up = c_i_h.column(2).into_owned();
        let dw_dk = -up.cross(&w_case_i);
        jac += dw_dk * dk;
    }
    (omega, jac)
}

/// The two non-zero rows of F (18): Δh' = Δω × ĥ + ω × Δh, in int axes 1 and 3.
pub fn dynamics_rows(
    drift_jac: &SMatrix<f64, 3, N>,
    omega: &Vec3<Inertial>,
    h1: &Vec3<Inertial>,
    int: &Dcm<QuasiInertial, Inertial>,
) -> SMatrix<f64, 2, N> {
    let h = int.m * h1.v;
    let w = int.m * omega.v;
    let (v1, v3) = spin_axis_directions(h1, int);
    let dh = [int.m * v1, int.m * v3];
    // (Δω × h) and (ω × Δh), components 1 and 3 of int: rows 0 and 2 of −[h×] C^int_i
    // applied to ∂ω^i/∂x.
    let sk_int = -skew(&h) * int.m;
    let rows = SMatrix::<f64, 2, 3>::from_rows(&[sk_int.row(0), sk_int.row(2)]);
    let mut f = rows * drift_jac;
    for (c, idx) in [H1, H3].into_iter().enumerate() {
        let x = w.cross(&dh[c]);
        f[(0, idx)] += x[0];
        f[(1, idx)] += x[2];
    }
    f
}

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
