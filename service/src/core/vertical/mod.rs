//! The place vertical from a strapdown IMU (docs/vertical.md §4): attitude and velocity from
//! the increments (Earth and transport rates removed, two-sample coning and sculling), an
//! 18-state error-state Kalman filter (ψ, δv, gyro and accelerometer turn-on and Gauss–Markov
//! biases) aided by the velocity over ground carried to the IMU by the lever arm (V6),
//! closed-loop feedback after every update, coarse leveling from the first increments, and the
//! azimuth slaved to the triad heading by a low-gain measurement. No I/O, no clock, no
//! allocation per step.

pub mod config;
pub mod model;

use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector3};

use self::config::VerticalConfig;
use self::model::{
    error_jacobian, heading, heading_jacobian, roll_pitch, roll_pitch_jacobian, rot, skew,
    velocity_innovation, velocity_jacobian, Mat18, Place, Vec18, BA0, BA1, BG0, BG1, DV, N, PSI,
};
use crate::core::inputs::{GroundVelocity, ImuInput, VerticalSolution};

/// Why an input was not used.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum VerticalError {
    /// The IMU sample was not finite or had a zero interval.
    #[error("IMU sample rejected: {0}")]
    BadImu(&'static str),
    /// The aiding carried no velocity: no update.
    #[error("no aiding velocity")]
    NoVelocity,
    /// The vertical is still leveling.
    #[error("vertical not leveled yet")]
    Leveling,
    /// The velocity innovation failed the χ² gate.
    #[error("velocity innovation gated: NIS {0:.1}")]
    Gated(f64),
    /// The innovation covariance was singular or the updated P not positive definite.
    #[error("vertical update numerically rejected")]
    Numerical,
}

/// Counters of the vertical filter, for the status.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VerticalCounters {
    /// IMU samples used.
    pub imu_steps: u64,
    /// IMU samples rejected.
    pub imu_rejected: u64,
    /// Velocity updates applied.
    pub velocity_updates: u64,
    /// Velocity updates gated or rejected.
    pub velocity_rejected: u64,
    /// Heading-aid updates applied.
    pub heading_updates: u64,
    /// Heading resets (the first aid, or a jump beyond the linear range).
    pub heading_resets: u64,
}

/// The coarse leveling's accumulators: the gyro-propagated frame of the first sample
/// (quasi-inertial over the leveling time) and the velocity increments summed in it.
#[derive(Debug, Clone, Copy)]
struct Leveling {
    c_s0_s: Matrix3<f64>,
    sum_dv: Vector3<f64>,
    omega0: Option<Vector3<f64>>,
    elapsed_s: f64,
}

/// A heading jump beyond which the slaving resets the azimuth instead of updating, rad.
const HEADING_RESET_RAD: f64 = 0.1;
/// 1σ of the azimuth before any heading aid, rad.
const AZIMUTH_SIGMA_UNAIDED: f64 = 1.0;
/// 1σ of the coarse-leveling tilt besides the accelerometer bias (the Earth's rotation over the
/// leveling time, the noise), rad.
const LEVELING_SIGMA: f64 = 5e-4;
/// Working steps per transition of the covariance (Φ = I + F Δt + F² Δt²/2 over their span).
const COVARIANCE_STEPS: u32 = 10;
/// 1σ of the initial velocity, m/s.
const VELOCITY_SIGMA0: f64 = 0.1;

/// The vertical filter.
#[derive(Debug, Clone)]
pub struct VerticalFilter {
    cfg: VerticalConfig,
    lever: Vector3<f64>,
    place: Place,
    leveling: Option<Leveling>,
    /// C^h_s (= C^h_c: the misalignment is not known).
    c: Matrix3<f64>,
    /// Velocity of the IMU, h axes.
    v: Vector3<f64>,
    bg0: Vector3<f64>,
    bg1: Vector3<f64>,
    ba0: Vector3<f64>,
    ba1: Vector3<f64>,
    /// The previous bias-corrected increments (coning, sculling, rate extrapolation).
    prev: Option<(Vector3<f64>, Vector3<f64>)>,
    /// Bias-corrected body rate at the last sample's end, rad/s.
    omega: Vector3<f64>,
    p: Mat18,
    phi: Mat18,
    /// The steps not yet in Φ: their velocity increment in h axes, span and count.
    chunk_dv_h: Vector3<f64>,
    chunk_s: f64,
    chunk_steps: u32,
    q: [f64; N],
    elapsed_s: f64,
    t_s: f64,
    last_dt_s: f64,
    last_heading_update_s: Option<f64>,
    azimuth_aided: bool,
    pending_heading: Option<f64>,
    last_velocity: Option<GroundVelocity>,
    /// The carried heading's bound (docs/vertical.md §11): the variance of the part of the
    /// azimuth error inherited from the triad's state error, taken fully correlated, rad².
    carry_var: f64,
    /// h P hᵀ of the heading right after the last heading aid, rad².
    az_var_post: f64,
    counters: VerticalCounters,
}

impl VerticalFilter {
    /// A filter that levels from its first increments, at a latitude and height.
    pub fn new(cfg: VerticalConfig, lat: f64, height: f64) -> Self {
        let e = &cfg.errors;
        let mut q = [0.0; N];
        for i in 0..3 {
            q[PSI + i] = e.arw * e.arw;
            q[DV + i] = e.vrw * e.vrw;
            q[BG1 + i] = 2.0 * e.gyro_instability.powi(2) / e.gyro_tau_s;
            q[BA1 + i] = 2.0 * e.accel_instability.powi(2) / e.accel_tau_s;
        }
        Self {
            lever: Vector3::from(cfg.lever_arm_m),
            cfg,
            place: Place::new(lat, height),
            leveling: Some(Leveling {
                c_s0_s: Matrix3::identity(),
                sum_dv: Vector3::zeros(),
                omega0: None,
                elapsed_s: 0.0,
            }),
            c: Matrix3::identity(),
            v: Vector3::zeros(),
            bg0: Vector3::zeros(),
            bg1: Vector3::zeros(),
            ba0: Vector3::zeros(),
            ba1: Vector3::zeros(),
            prev: None,
            omega: Vector3::zeros(),
            p: Mat18::zeros(),
            phi: Mat18::identity(),
            chunk_dv_h: Vector3::zeros(),
            chunk_s: 0.0,
            chunk_steps: 0,
            q,
            elapsed_s: 0.0,
            t_s: 0.0,
            last_dt_s: 0.01,
            last_heading_update_s: None,
            azimuth_aided: false,
            pending_heading: None,
            last_velocity: None,
            carry_var: 0.0,
            az_var_post: 0.0,
            counters: VerticalCounters::default(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &VerticalConfig {
        &self.cfg
    }

    /// Sets the position used for the Earth rate and gravity.
    pub fn set_position(&mut self, lat: f64, height: f64) {
        if lat.is_finite() && height.is_finite() && lat.abs() < 1.5 {
            self.place = Place::new(lat, height);
        }
    }

    /// Whether coarse leveling is done (the solution is available).
    pub fn is_leveled(&self) -> bool {
        self.leveling.is_none()
    }

    /// Counters.
    pub fn counters(&self) -> VerticalCounters {
        self.counters
    }

    /// One working-rate IMU sample.
    pub fn step(&mut self, imu: &ImuInput) -> Result<(), VerticalError> {
        let dtheta = imu.delta_theta.v;
        let dv = imu.delta_v.v;
        if imu.interval_ns == 0 {
            self.counters.imu_rejected += 1;
            return Err(VerticalError::BadImu("zero interval"));
        }
        if !(dtheta.iter().all(|x| x.is_finite()) && dv.iter().all(|x| x.is_finite())) {
            self.counters.imu_rejected += 1;
            return Err(VerticalError::BadImu("not finite"));
        }
        let dt = imu.interval_ns as f64 * 1e-9;
        self.counters.imu_steps += 1;
        self.t_s += dt;
        self.last_dt_s = dt;
        // Bias-corrected increments.
        let dth = dtheta - (self.bg0 + self.bg1) * dt;
        let dvc = dv - (self.ba0 + self.ba1) * dt;
        let (coning, sculling) = match self.prev {
            Some((pth, pv)) => (
                pth.cross(&dth) / 12.0,
                (pth.cross(&dvc) + pv.cross(&dth)) / 12.0,
            ),
            None => (Vector3::zeros(), Vector3::zeros()),
        };
        let alpha = dth + coning;
        let dv_body = dvc + dth.cross(&dvc) * 0.5 + sculling;
        self.omega = match self.prev {
            Some((pth, _)) => (dth * 1.5 - pth * 0.5) / dt,
            None => dth / dt,
        };
        self.prev = Some((dth, dvc));

        if let Some(lev) = &mut self.leveling {
            lev.sum_dv += lev.c_s0_s * dv_body;
            lev.c_s0_s *= rot(&alpha);
            lev.omega0.get_or_insert(self.omega);
            lev.elapsed_s += dt;
            if lev.elapsed_s >= self.cfg.leveling_s {
                self.finish_leveling();
            }
            return Ok(());
        }

        let w_ie = self.place.earth_rate();
        let w_he = self.place.transport_rate(&self.v);
        let w_in = w_ie + w_he;
        let dv_h = rot(&(-w_in * (0.5 * dt))) * self.c * dv_body;
        self.v += dv_h + (self.place.gravity() - (w_ie * 2.0 + w_he).cross(&self.v)) * dt;
        self.c = rot(&(-w_in * dt)) * self.c * rot(&alpha);
        let e = &self.cfg.errors;
        self.bg1 *= (-dt / e.gyro_tau_s).exp();
        self.ba1 *= (-dt / e.accel_tau_s).exp();
        self.chunk_dv_h += dv_h;
        self.chunk_s += dt;
        self.chunk_steps += 1;
        if self.chunk_steps >= COVARIANCE_STEPS {
            self.flush_chunk();
        }
        Ok(())
    }

    /// One transition of the covariance over the steps since the last: F at the current
    /// attitude with the mean specific force of those steps (their span, ≤ 0.1 s at 100 Hz, is
    /// short against the motion's periods and the loop's time constant).
    fn flush_chunk(&mut self) {
        if self.chunk_steps == 0 {
            return;
        }
        let e = &self.cfg.errors;
        let f_h = self.chunk_dv_h / self.chunk_s;
        let f = error_jacobian(
            &self.place,
            &self.c,
            &self.v,
            &f_h,
            e.gyro_tau_s,
            e.accel_tau_s,
        );
        let dt = self.chunk_s;
        self.accumulate(&f, dt);
        self.chunk_dv_h = Vector3::zeros();
        self.chunk_s = 0.0;
        self.chunk_steps = 0;
    }

    /// The attitude and P from the leveled up direction (docs/vertical.md §7: P carries the
    /// correlation of the tilt with the accelerometer bias that leveling leaves, ψ = −[e_H×]
    /// C δb_a / g).
    fn finish_leveling(&mut self) {
        let Some(lev) = self.leveling.take() else {
            return;
        };
        let omega0 = lev.omega0.unwrap_or(self.omega);
        // The lever arm's velocity change over the window, in the s0 frame.
        let lever_dv = lev.c_s0_s * self.omega.cross(&self.lever) - omega0.cross(&self.lever);
        let up_s0 = lev.sum_dv - lever_dv;
        let up = (lev.c_s0_s.transpose() * up_s0).normalize();
        let pitch = up.y.clamp(-1.0, 1.0).asin();
        let roll = (-up.x).atan2(up.z);
        let k0 = self.pending_heading.take();
        self.azimuth_aided = k0.is_some();
        let c_h_c = rz(-k0.unwrap_or(0.0)) * rx(pitch) * ry(roll);
        self.c = c_h_c;
        self.v = match self.last_velocity {
            Some(v) => Vector3::new(v.east, v.north, 0.0),
            None => Vector3::zeros(),
        } + c_h_c * self.omega.cross(&self.lever);

        let e = self.cfg.errors;
        let sb0 = self.cfg.accel_bias_sigma();
        let sb1 = e.accel_instability;
        let a = -(skew(&Vector3::z()) * self.c) / self.place.g;
        let mut p = Mat18::zeros();
        let psi = a * a.transpose() * (sb0 * sb0 + sb1 * sb1);
        p.fixed_view_mut::<3, 3>(PSI, PSI).copy_from(&psi);
        p.fixed_view_mut::<3, 3>(PSI, BA0)
            .copy_from(&(a * (sb0 * sb0)));
        p.fixed_view_mut::<3, 3>(BA0, PSI)
            .copy_from(&(a.transpose() * (sb0 * sb0)));
        p.fixed_view_mut::<3, 3>(PSI, BA1)
            .copy_from(&(a * (sb1 * sb1)));
        p.fixed_view_mut::<3, 3>(BA1, PSI)
            .copy_from(&(a.transpose() * (sb1 * sb1)));
        let s_az = if self.azimuth_aided {
            self.cfg.heading_aid_sigma_floor.max(1e-3)
        } else {
            AZIMUTH_SIGMA_UNAIDED
        };
        p[(PSI, PSI)] += LEVELING_SIGMA.powi(2);
        p[(PSI + 1, PSI + 1)] += LEVELING_SIGMA.powi(2);
        p[(PSI + 2, PSI + 2)] += s_az * s_az;
        for i in 0..3 {
            p[(DV + i, DV + i)] = VELOCITY_SIGMA0.powi(2);
            p[(BG0 + i, BG0 + i)] = e.gyro_bias.powi(2);
            p[(BG1 + i, BG1 + i)] = e.gyro_instability.powi(2);
            p[(BA0 + i, BA0 + i)] = sb0 * sb0;
            p[(BA1 + i, BA1 + i)] = sb1 * sb1;
        }
        self.p = p;
        self.phi = Mat18::identity();
        self.elapsed_s = 0.0;
    }

    /// Φ ← (I + F dT + F² dT²/2) Φ, using that only the ψ and δv rows of F are full and the
    /// bias rows are diagonal.
    fn accumulate(&mut self, f: &Mat18, dt: f64) {
        let top = f.fixed_rows::<6>(0);
        // (F²)_top = F_top,left F_top + F_top,right diag(F_bb).
        let mut f2_top: SMatrix<f64, 6, N> = top.fixed_columns::<6>(0) * top;
        for j in 6..N {
            let d = f[(j, j)];
            if d != 0.0 {
                for i in 0..6 {
                    f2_top[(i, j)] += top[(i, j)] * d;
                }
            }
        }
        let a_top = top * dt + f2_top * (0.5 * dt * dt);
        let new_top = self.phi.fixed_rows::<6>(0) + a_top * self.phi;
        self.phi.fixed_rows_mut::<6>(0).copy_from(&new_top);
        for j in 6..N {
            let d = f[(j, j)];
            if d != 0.0 {
                let s = 1.0 + d * dt + 0.5 * (d * dt).powi(2);
                let mut row = self.phi.row_mut(j);
                row *= s;
            }
        }
        self.elapsed_s += dt;
    }

    /// P ← Φ P Φᵀ + Q Δt at the current instant.
    fn propagate(&mut self) {
        self.flush_chunk();
        if self.elapsed_s == 0.0 {
            return;
        }
        let mut p = self.phi * self.p * self.phi.transpose();
        for i in 0..N {
            p[(i, i)] += self.q[i] * self.elapsed_s;
        }
        self.p = (p + p.transpose()) * 0.5;
        self.phi = Mat18::identity();
        self.elapsed_s = 0.0;
    }

    /// The velocity measurement (V6) at the instant of the last IMU sample: the aiding's
    /// velocity over ground of the centre (vertical 0), `None` when the aiding has none (no
    /// update: the σ grows). Returns the NIS.
    pub fn velocity_update(
        &mut self,
        velocity: Option<GroundVelocity>,
    ) -> Result<f64, VerticalError> {
        self.last_velocity = velocity;
        let Some(vel) = velocity else {
            return Err(VerticalError::NoVelocity);
        };
        if self.leveling.is_some() {
            return Err(VerticalError::Leveling);
        }
        if !(vel.north.is_finite() && vel.east.is_finite()) {
            self.counters.velocity_rejected += 1;
            return Err(VerticalError::Numerical);
        }
        self.propagate();
        let v_aid = Vector3::new(vel.east, vel.north, 0.0);
        let z = velocity_innovation(&self.c, &self.v, &v_aid, &self.omega, &self.lever);
        let h = velocity_jacobian(&self.c, &self.omega, &self.lever);
        // The aiding σ, plus the gyro noise of the extrapolated rate through × l.
        let dt = self.last_dt_s;
        let rate_noise = self.cfg.errors.arw.powi(2) * 2.5 / dt;
        let r_var = self.cfg.velocity_sigma_mps.powi(2) + rate_noise * self.lever.norm_squared();
        let r = Matrix3::identity() * r_var;
        match self.update(&h, &z, &r, Some(self.cfg.velocity_gate)) {
            Ok(nis) => {
                self.counters.velocity_updates += 1;
                Ok(nis)
            }
            Err(e) => {
                self.counters.velocity_rejected += 1;
                Err(e)
            }
        }
    }

    /// Whether [`VerticalFilter::heading_aid`] would use a heading given now.
    pub fn wants_heading(&self) -> bool {
        self.leveling.is_some()
            || !self.azimuth_aided
            || self
                .last_heading_update_s
                .is_none_or(|t| self.t_s - t >= self.cfg.heading_aid_interval_s)
    }

    /// The triad's heading (rad, [0, 2π)) and its σ, after each ESG step: the first aid (or a
    /// jump beyond the linear range) sets the azimuth, later ones update it at most once per
    /// `heading_aid_interval_s` with a low gain (§4, §6).
    pub fn heading_aid(&mut self, heading_rad: f64, sigma: f64) {
        self.heading_aid_split(heading_rad, sigma, sigma);
    }

    /// [`VerticalFilter::heading_aid`] with the part `sigma_state` (≤ `sigma`) of the triad's
    /// σ that comes from the ESG filter's state: slow, so the azimuth inherits it fully
    /// correlated from aid to aid (the carried heading's bound, §11); the rest is white.
    pub fn heading_aid_split(&mut self, heading_rad: f64, sigma: f64, sigma_state: f64) {
        if !(heading_rad.is_finite() && sigma.is_finite() && sigma >= 0.0) {
            return;
        }
        let sigma_state = if sigma_state.is_finite() {
            sigma_state.clamp(0.0, sigma)
        } else {
            sigma
        };
        if self.leveling.is_some() {
            self.pending_heading = Some(heading_rad);
            return;
        }
        let dk = esg_model::earth::wrap_pi(heading(&self.c) - heading_rad);
        let sigma = sigma.max(self.cfg.heading_aid_sigma_floor);
        if !self.azimuth_aided || dk.abs() > HEADING_RESET_RAD {
            self.reset_azimuth(-dk, sigma);
            self.azimuth_aided = true;
            self.last_heading_update_s = Some(self.t_s);
            self.counters.heading_resets += 1;
            self.carry_var = sigma_state * sigma_state;
            self.az_var_post = self.heading_var_of(&self.p);
            return;
        }
        if let Some(t) = self.last_heading_update_s {
            if self.t_s - t < self.cfg.heading_aid_interval_s {
                return;
            }
        }
        self.last_heading_update_s = Some(self.t_s);
        self.propagate();
        let h = heading_jacobian(&self.c);
        let z = SVector::<f64, 1>::new(dk);
        let r = SMatrix::<f64, 1, 1>::new(sigma * sigma);
        let var_pred = (h * self.p * h.transpose())[(0, 0)];
        if self.update(&h, &z, &r, None).is_ok() {
            self.counters.heading_updates += 1;
            // The correlated part: e+ = (1 − k) e + k e_triad with k the heading's gain, bounded
            // by Minkowski's inequality whatever the correlation; the growth since the last aid
            // (the gyros) is independent of it.
            let k = var_pred / (var_pred + sigma * sigma);
            let grown = (self.carry_var + (var_pred - self.az_var_post).max(0.0)).sqrt();
            self.carry_var = ((1.0 - k) * grown + k * sigma_state).powi(2);
            self.az_var_post = self.heading_var_of(&self.p);
        }
    }

    /// h P hᵀ of the strapdown heading for a covariance `p`, rad².
    fn heading_var_of(&self, p: &Mat18) -> f64 {
        let h = heading_jacobian(&self.c);
        (h * p * h.transpose())[(0, 0)]
    }

    /// The heading the IMU's gyros carry (§11): the strapdown heading, rad [0, 2π), and its
    /// 1σ, rad: the bound of the error inherited from the triad at the aids plus the growth
    /// of the filter's azimuth variance since the last one (gyro bias uncertainty, ARW,
    /// instability), propagated to now. `None` before leveling and the first heading aid.
    pub fn carried_heading(&self) -> Option<(f64, f64)> {
        if self.leveling.is_some() || !self.azimuth_aided {
            return None;
        }
        let h = heading_jacobian(&self.c);
        let u = h * self.phi;
        let mut var = (u * self.p * u.transpose())[(0, 0)];
        for i in PSI..PSI + 3 {
            var += h[(0, i)] * h[(0, i)] * self.q[i] * self.elapsed_s;
        }
        let growth = (var - self.az_var_post).max(0.0);
        Some((heading(&self.c), (self.carry_var + growth).sqrt()))
    }

    /// Turns the attitude about the vertical by `d` (K += d) and resets the azimuth variance.
    fn reset_azimuth(&mut self, d: f64, sigma: f64) {
        self.propagate();
        let r = rz(-d);
        self.c = r * self.c;
        let mut t = Mat18::identity();
        t.fixed_view_mut::<3, 3>(PSI, PSI).copy_from(&r);
        let mut p = t * self.p * t.transpose();
        for j in 0..N {
            p[(PSI + 2, j)] = 0.0;
            p[(j, PSI + 2)] = 0.0;
        }
        p[(PSI + 2, PSI + 2)] = sigma * sigma;
        self.p = p;
    }

    /// Joseph-form update with optional χ² gate, then closed-loop feedback.
    fn update<const M: usize>(
        &mut self,
        h: &SMatrix<f64, M, N>,
        z: &SVector<f64, M>,
        r: &SMatrix<f64, M, M>,
        gate: Option<f64>,
    ) -> Result<f64, VerticalError> {
        let ph = self.p * h.transpose();
        let s = h * ph + r;
        let s_inv = s.try_inverse().ok_or(VerticalError::Numerical)?;
        let nis = (z.transpose() * s_inv * z)[(0, 0)];
        if let Some(g) = gate {
            if nis.is_nan() || nis > g {
                return Err(VerticalError::Gated(nis));
            }
        }
        let mut k = ph * s_inv;
        if self.cfg.consider_horizontal_accel_bias {
            // Schmidt–Kalman: the considered states keep their estimate; Joseph's form is
            // the covariance of any gain.
            for i in [BA0, BA0 + 1, BA1, BA1 + 1] {
                k.row_mut(i).fill(0.0);
            }
        }
        let x: Vec18 = k * z;
        let ikh = Mat18::identity() - k * h;
        let p = ikh * self.p * ikh.transpose() + k * r * k.transpose();
        let p = (p + p.transpose()) * 0.5;
        if (0..N).any(|i| p[(i, i)].is_nan() || p[(i, i)] <= 0.0) {
            return Err(VerticalError::Numerical);
        }
        self.p = p;
        self.feedback(&x);
        Ok(nis)
    }

    /// Removes the estimated errors (estimate minus truth) from the nominal state.
    fn feedback(&mut self, x: &Vec18) {
        let psi = x.fixed_rows::<3>(PSI).into_owned();
        self.c = rot(&psi) * self.c;
        self.v -= x.fixed_rows::<3>(DV);
        self.bg0 -= x.fixed_rows::<3>(BG0);
        self.bg1 -= x.fixed_rows::<3>(BG1);
        self.ba0 -= x.fixed_rows::<3>(BA0);
        self.ba1 -= x.fixed_rows::<3>(BA1);
    }

    /// Roll and pitch with their σ (`None` while leveling).
    pub fn solution(&self) -> Option<VerticalSolution> {
        if self.leveling.is_some() {
            return None;
        }
        let (roll, pitch) = roll_pitch(&self.c);
        let j = roll_pitch_jacobian(&self.c);
        let pp = self.p.fixed_view::<3, 3>(PSI, PSI);
        let cov = j * pp * j.transpose();
        let floor = self.cfg.periodic_tilt_sigma().powi(2);
        Some(VerticalSolution {
            roll,
            pitch,
            sigma_roll: (cov[(0, 0)] + floor).sqrt(),
            sigma_pitch: (cov[(1, 1)] + floor).sqrt(),
        })
    }

    /// The tilt covariance in geographic axes (ψ_E, ψ_N), rad², for the heading's σ (§6).
    pub fn tilt_covariance_en(&self) -> Matrix2<f64> {
        let floor = self.cfg.periodic_tilt_sigma().powi(2);
        self.p.fixed_view::<2, 2>(PSI, PSI).into_owned() + Matrix2::identity() * floor
    }

    /// The strapdown heading, rad [0, 2π).
    pub fn heading(&self) -> f64 {
        heading(&self.c)
    }

    /// C^h_s.
    pub fn attitude(&self) -> &Matrix3<f64> {
        &self.c
    }

    /// The IMU's velocity, h axes, m/s.
    pub fn velocity(&self) -> &Vector3<f64> {
        &self.v
    }

    /// The bias estimates (gyro turn-on, gyro GM, accel turn-on, accel GM), sensor axes.
    pub fn biases(&self) -> [Vector3<f64>; 4] {
        [self.bg0, self.bg1, self.ba0, self.ba1]
    }

    /// P as of the last update (Φ since then not applied).
    pub fn covariance(&self) -> &Mat18 {
        &self.p
    }
}

fn rx(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

fn ry(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

fn rz(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// The IMU vertical as a working step uses it: the filter fed in time order, the aiding's
/// position and velocity at the step that applies them, the triad heading fed back after each
/// ESG step; while leveling, roll and pitch from the step's specific force with a σ that
/// covers the accelerations of the motion.
#[derive(Debug, Clone)]
pub struct ImuVertical {
    filter: VerticalFilter,
    /// The carried heading's σ, when last computed, was within [`CARRIED_SIGMA_LIMIT`].
    carry_valid: bool,
}

/// The largest σ of a heading the IMU carries, rad (1°): beyond it the heading is left
/// degraded, and the drift mapped with the triad's last good mean (docs/vertical.md §11).
pub const CARRIED_SIGMA_LIMIT: f64 = core::f64::consts::PI / 180.0;

/// 1σ of the roll and pitch from the specific force alone (while leveling), rad.
const ACCEL_LEVEL_SIGMA: f64 = 0.05;

impl ImuVertical {
    /// A vertical that levels from its first increments.
    pub fn new(cfg: VerticalConfig, lat: f64, height: f64) -> Self {
        Self {
            filter: VerticalFilter::new(cfg, lat, height),
            carry_valid: false,
        }
    }

    /// The filter.
    pub fn filter(&self) -> &VerticalFilter {
        &self.filter
    }

    /// An IMU sample, in time order (a rejection is counted in the filter).
    #[inline]
    pub fn on_imu(&mut self, imu: &ImuInput) {
        let _ = self.filter.step(imu);
    }

    /// An aiding message at the step that applies it: position, velocity update, and the
    /// aiding's heading (reference or coarse) for the azimuth until the triad gives one.
    pub fn on_aiding(&mut self, aiding: &crate::core::inputs::AidingInput) {
        use crate::core::inputs::HeadingAid;
        if let Some(p) = &aiding.position {
            self.filter.set_position(p.lat, p.height);
        }
        let _ = self.filter.velocity_update(aiding.velocity);
        if !self.filter.azimuth_aided {
            if let HeadingAid::Reference { heading, sigma }
            | HeadingAid::Coarse { heading, sigma } = aiding.heading
            {
                self.filter.heading_aid(heading, sigma);
            }
        }
    }

    /// The triad's heading and σ after an ESG step (the low-gain slaving of the azimuth).
    #[inline]
    pub fn on_heading(&mut self, heading: f64, sigma: f64) {
        self.filter.heading_aid(heading, sigma);
    }

    /// [`ImuVertical::on_heading`] with `sigma_state`, the part of σ from the ESG filter's
    /// state (see [`VerticalFilter::heading_aid_split`]).
    #[inline]
    pub fn on_heading_split(&mut self, heading: f64, sigma: f64, sigma_state: f64) {
        let updates = self.filter.counters.heading_updates + self.filter.counters.heading_resets;
        self.filter.heading_aid_split(heading, sigma, sigma_state);
        if self.filter.counters.heading_updates + self.filter.counters.heading_resets != updates {
            let _ = self.carried_heading();
        }
    }

    /// The heading the IMU carries and its σ ([`VerticalFilter::carried_heading`]), while
    /// the σ is within [`CARRIED_SIGMA_LIMIT`].
    #[inline]
    pub fn carried_heading(&mut self) -> Option<(f64, f64)> {
        let carried = self.filter.carried_heading();
        self.carry_valid = carried.is_some_and(|(_, s)| s <= CARRIED_SIGMA_LIMIT);
        carried.filter(|_| self.carry_valid)
    }

    /// The strapdown heading alone, rad, while the σ last computed by
    /// [`ImuVertical::carried_heading`] (at each heading aid and each carried step) was within
    /// the limit: cheap, for the drift mapping at every step.
    #[inline]
    pub fn carried_heading_angle(&self) -> Option<f64> {
        self.carry_valid.then(|| self.filter.heading())
    }

    /// Roll and pitch for the step of `esg` (its own roll and pitch are not used).
    pub fn solution(&self, esg: &crate::core::inputs::EsgInput) -> VerticalSolution {
        if let Some(s) = self.filter.solution() {
            return s;
        }
        let f = esg.specific_force.v;
        let n = f.norm();
        let (roll, pitch) = if n > 0.0 && n.is_finite() {
            ((-f.x).atan2(f.z), (f.y / n).clamp(-1.0, 1.0).asin())
        } else {
            (0.0, 0.0)
        };
        VerticalSolution {
            roll,
            pitch,
            sigma_roll: ACCEL_LEVEL_SIGMA,
            sigma_pitch: ACCEL_LEVEL_SIGMA,
        }
    }
}
