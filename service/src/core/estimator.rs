//! The estimation core: forms ĥ1 at start (8), predicts it at the working rate with the drift
//! model (8)–(9), and computes the heading with the triad (10)–(11) in the mode's attitude
//! source. Pure: no I/O and no clock; time comes in with the samples.
//!
//! ```
//! use ssgc_service::core::estimator::{Estimator, Mode, Prior};
//! let est = Estimator::new(Prior::default());
//! assert_eq!(est.mode(), Mode::Init);
//! ```

use super::inputs::{AidingInput, EsgInput, HeadingAid, Position};
use esg_model::chain::{body_from_case, geographic_from_body, inertial_from_geographic, pickoff_from_case};
use esg_model::drift_model::{perpendicular, DriftModel, HarmonicDriftModel, N_COEFFS};
use esg_model::earth::{sidereal_angle, wrap_pi, wrap_two_pi, G0, RAD_S_PER_DEG_H};
use esg_model::frames::{Body, Case, Dcm, Geographic, Inertial, Vec3};
use esg_model::gyro::{propagate_spin_axis, H2_INERTIAL};
use esg_model::triad::{TriadError, TriadInputs, MAX_LATITUDE};

/// Operating mode (ALGORITHMS.md §5.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Waiting for the first ESG sample and aiding message.
    Init,
    /// Reference heading and position: estimate ĥ1, coefficients, δ, C_ENH.
    Calibration,
    /// Position only: own heading by the fixed point; the compass effect.
    Correction,
}

impl Mode {
    /// The bus code of `bus_schema` (`MODE_INIT`…).
    pub fn code(self) -> u32 {
        match self {
            Mode::Init => 0,
            Mode::Calibration => 1,
            Mode::Correction => 2,
        }
    }
}

/// The a-priori model values and their σ, from the calibration file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prior {
    /// Drift coefficients, deg/h.
    pub coefficients: [f64; N_COEFFS],
    /// Their 1σ, deg/h.
    pub coefficient_sigmas: [f64; N_COEFFS],
    /// Pickoff misalignment δ̂, rad.
    pub misalignment: [f64; 3],
    /// Its 1σ, rad.
    pub misalignment_sigmas: [f64; 3],
    /// Geographic drifts Ĉ_ENH, deg/h.
    pub c_enh: [f64; 3],
    /// Their 1σ, deg/h.
    pub c_enh_sigmas: [f64; 3],
}

impl Default for Prior {
    /// Nothing known: zero model, σ of the paper's a-priori errors.
    fn default() -> Self {
        Self {
            coefficients: [0.0; N_COEFFS],
            coefficient_sigmas: [0.06; N_COEFFS],
            misalignment: [0.0; 3],
            misalignment_sigmas: [10.0 * esg_model::earth::ARCMIN; 3],
            c_enh: [0.0; 3],
            c_enh_sigmas: [0.01; 3],
        }
    }
}

/// How the run starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartMode {
    /// Calibration when the first aiding carries a reference heading, correction when it
    /// carries a coarse heading.
    Auto,
    /// Calibration only (waits for a reference heading).
    Calibration,
    /// Correction only (waits for a coarse or reference heading to form ĥ1).
    Correction,
}

/// Why a working step produced no heading.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum StepError {
    /// `t_ns` did not increase.
    #[error("time went backwards or repeated: {t_ns} after {last_ns}")]
    TimeNotIncreasing {
        /// The sample's time.
        t_ns: u64,
        /// The previous sample's time.
        last_ns: u64,
    },
    /// Still in INIT: no position or no heading to form ĥ1 from.
    #[error("waiting for aiding to initialise")]
    Initialising,
    /// No triad (degenerate geometry or polar latitude).
    #[error(transparent)]
    Triad(#[from] TriadError),
}

/// The attitude of one working step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput {
    /// Heading, rad in [0, 2π).
    pub heading: f64,
    /// Heading 1σ, rad.
    pub heading_sigma: f64,
    /// IMU pitch, rad.
    pub pitch: f64,
    /// IMU roll, rad.
    pub roll: f64,
    /// Mode in force.
    pub mode: Mode,
    /// The reference heading used is older than two measurement periods (calibration).
    pub reference_stale: bool,
}

/// The geometry of the last working step, which the filter linearizes about.
#[derive(Debug, Clone, Copy)]
pub struct StepGeometry {
    /// `C^i_kp` from the mode's attitude source.
    pub inertial_from_case: Dcm<Inertial, Case>,
    /// `C^i_h`.
    pub inertial_from_geographic: Dcm<Inertial, Geographic>,
    /// Measured spin axis in case axes through δ̂, `h^kp = C^kp_kn(δ̂) h1^kn`.
    pub h_case: Vec3<Case>,
    /// Specific force in case axes, g0.
    pub n_case: Vec3<Case>,
    /// Heading used to map the drift (reference or own), rad.
    pub mapping_heading: f64,
    /// The mapped drift ω^i (9), rad/s.
    pub omega: Vec3<Inertial>,
}

/// A held reference heading: carried between aiding messages by the increments of the
/// instrument's own heading (the reference arrives at 1 Hz, the vehicle yaws in between).
#[derive(Debug, Clone, Copy)]
struct HeldReference {
    heading: f64,
    sigma: f64,
    own_at_fix: f64,
    t_ns: u64,
}

/// The gyrocompass estimation core.
#[derive(Debug, Clone)]
pub struct Estimator<M: DriftModel = HarmonicDriftModel> {
    model: M,
    mode: Mode,
    start_mode: StartMode,
    prior: Prior,
    /// ĥ1^i, the predicted spin axis.
    h1: Vec3<Inertial>,
    coefficients: [f64; N_COEFFS],
    misalignment: [f64; 3],
    c_enh: [f64; 3],
    /// Spin-axis 1σ per axis, rad (from the start-up heading σ until the filter owns it).
    spin_axis_sigma: f64,
    last_t_ns: Option<u64>,
    omega: Vec3<Inertial>,
    position: Option<Position>,
    reference: Option<HeldReference>,
    coarse: Option<(f64, f64)>,
    pending_aiding: Option<AidingInput>,
    own_heading: Option<f64>,
    geometry: Option<StepGeometry>,
    measurement_period_ns: u64,
}

impl Estimator<HarmonicDriftModel> {
    /// A core with the harmonic drift model, starting in `StartMode::Auto`.
    pub fn new(prior: Prior) -> Self {
        Self::with_model(HarmonicDriftModel, prior, StartMode::Auto)
    }
}

impl<M: DriftModel> Estimator<M> {
    /// A core with another drift model and start mode.
    pub fn with_model(model: M, prior: Prior, start_mode: StartMode) -> Self {
        Self {
            model,
            mode: Mode::Init,
            start_mode,
            prior,
            h1: esg_model::gyro::H1_NOMINAL_INERTIAL,
            coefficients: prior.coefficients,
            misalignment: prior.misalignment,
            c_enh: prior.c_enh,
            spin_axis_sigma: 0.0,
            last_t_ns: None,
            omega: Vec3::zeros(),
            position: None,
            reference: None,
            coarse: None,
            pending_aiding: None,
            own_heading: None,
            geometry: None,
            measurement_period_ns: 1_000_000_000,
        }
    }

    /// Sets the measurement period used to judge a held reference heading stale.
    pub fn set_measurement_period_ns(&mut self, ns: u64) {
        self.measurement_period_ns = ns.max(1);
    }

    /// The mode in force.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The a-priori values the core started from.
    pub fn prior(&self) -> &Prior {
        &self.prior
    }

    /// ĥ1^i.
    pub fn spin_axis(&self) -> Vec3<Inertial> {
        self.h1
    }

    /// Coefficient estimates, deg/h.
    pub fn coefficients(&self) -> &[f64; N_COEFFS] {
        &self.coefficients
    }

    /// δ̂, rad.
    pub fn misalignment(&self) -> &[f64; 3] {
        &self.misalignment
    }

    /// Ĉ_ENH, deg/h.
    pub fn c_enh(&self) -> &[f64; 3] {
        &self.c_enh
    }

    /// The geometry of the last working step.
    pub fn geometry(&self) -> Option<&StepGeometry> {
        self.geometry.as_ref()
    }

    /// The estimate with its σ.
    pub fn snapshot(&self) -> EstimateSnapshot {
        EstimateSnapshot {
            mode: self.mode,
            spin_axis: self.h1.to_array(),
            coefficients: self.coefficients,
            coefficient_sigmas: self.prior.coefficient_sigmas,
            misalignment: self.misalignment,
            misalignment_sigmas: self.prior.misalignment_sigmas,
            c_enh: self.c_enh,
            c_enh_sigmas: self.prior.c_enh_sigmas,
            innovations: [f64::NAN; 2],
            nis: f64::NAN,
            gated: 0,
            updates: 0,
        }
    }

    /// The last position received.
    pub fn position(&self) -> Option<&Position> {
        self.position.as_ref()
    }

    /// Switches to `mode` (commanded). INIT cannot be commanded; correction needs ĥ1.
    pub fn set_mode(&mut self, mode: Mode) -> Result<(), ModeError> {
        match (self.mode, mode) {
            (_, Mode::Init) => Err(ModeError::InitNotCommandable),
            (Mode::Init, _) => {
                self.start_mode = match mode {
                    Mode::Correction => StartMode::Correction,
                    _ => StartMode::Calibration,
                };
                Ok(())
            }
            (a, b) if a == b => Ok(()),
            (_, b) => {
                self.mode = b;
                Ok(())
            }
        }
    }

    /// Takes an aiding message; it is applied at the working step whose time reaches its time
    /// of validity, so that ĥ1 and the measured spin axis refer to the same instant.
    pub fn aiding(&mut self, aid: &AidingInput) -> AidingOutcome {
        let outcome = if self.pending_aiding.is_some() {
            AidingOutcome::ReplacedPending
        } else {
            AidingOutcome::Queued
        };
        self.pending_aiding = Some(*aid);
        outcome
    }

    /// One working step: propagate ĥ1 to the sample's time, apply a due aiding message, and
    /// solve the heading.
    pub fn step(&mut self, esg: &EsgInput) -> Result<StepOutput, StepError> {
        if let Some(last) = self.last_t_ns {
            if esg.t_ns <= last {
                return Err(StepError::TimeNotIncreasing {
                    t_ns: esg.t_ns,
                    last_ns: last,
                });
            }
            if self.mode != Mode::Init {
                let dt = (esg.t_ns - last) as f64 * 1e-9;
                // (8): rotation by the rate of the previous step over dt.
                self.h1 = propagate_spin_axis(&self.h1, &self.omega, dt);
            }
        }
        self.last_t_ns = Some(esg.t_ns);

        if let Some(aid) = self.pending_aiding {
            if aid.t_ns <= esg.t_ns {
                self.pending_aiding = None;
                self.take_aiding(&aid);
            }
        }

        let position = self.position.ok_or(StepError::Initialising)?;
        if self.mode == Mode::Init && !self.try_initialise(esg, &position) {
            return Err(StepError::Initialising);
        }
        if position.lat.abs() > MAX_LATITUDE {
            return Err(TriadError::PolarLatitude {
                lat_deg: position.lat.to_degrees(),
            }
            .into());
        }

        let s = sidereal_angle(esg.t_ns);
        let c_i_h = inertial_from_geographic(position.lat, position.lon, s);
        let c_c_kp = body_from_case(esg.mount_azimuth, esg.mount_tilt, esg.case_angle);
        let c_kp_kn = pickoff_from_case(&self.misalignment).transpose();
        let h_case: Vec3<Case> = (c_kp_kn * esg.h1_pickoff).normalize();
        let h1_body: Vec3<Body> = c_c_kp * h_case;
        let triad = TriadInputs::new(h1_body, &self.h1, &H2_INERTIAL, &c_i_h, esg.pitch, esg.roll)?;

        // Own heading: the fixed point of §4, started from the last solution.
        let guess = self
            .own_heading
            .or(self.reference.map(|r| r.heading))
            .or(self.coarse.map(|c| c.0))
            .unwrap_or(0.0);
        let own = triad.heading_fixed_point(guess)?.heading;
        self.own_heading = Some(own);

        let mut reference_stale = false;
        let (mapping_heading, heading) = match (self.mode, self.reference) {
            (Mode::Calibration, Some(r)) => {
                reference_stale = esg.t_ns.saturating_sub(r.t_ns) > 2 * self.measurement_period_ns;
                let held = wrap_two_pi(r.heading + wrap_pi(own - r.own_at_fix));
                (held, triad.heading(held)?)
            }
            _ => (own, own),
        };

        let c_i_kp = c_i_h * geographic_from_body(mapping_heading, esg.pitch, esg.roll) * c_c_kp;
        let n_case: Vec3<Case> = c_c_kp.transpose() * esg.specific_force.scale(1.0 / G0);
        self.omega = self.mapped_drift(&h_case, &n_case, &c_i_kp, &c_i_h);
        self.geometry = Some(StepGeometry {
            inertial_from_case: c_i_kp,
            inertial_from_geographic: c_i_h,
            h_case,
            n_case,
            mapping_heading,
            omega: self.omega,
        });

        Ok(StepOutput {
            heading,
            heading_sigma: self.heading_sigma(&position),
            pitch: esg.pitch,
            roll: esg.roll,
            mode: self.mode,
            reference_stale,
        })
    }

    /// ω^i = C^i_kp ω⊥^kp + C^i_h Ĉ_ENH (9) with the estimated model.
    fn mapped_drift(
        &self,
        h_case: &Vec3<Case>,
        n_case: &Vec3<Case>,
        c_i_kp: &Dcm<Inertial, Case>,
        c_i_h: &Dcm<Inertial, Geographic>,
    ) -> Vec3<Inertial> {
        let w = self.model.drift(&self.coefficients, &h_case.v, &n_case.v);
        let w_perp = Vec3::<Case>::from_vector(perpendicular(&w, &h_case.v));
        let c = Vec3::<Geographic>::from_array(self.c_enh).scale(RAD_S_PER_DEG_H);
        *c_i_kp * w_perp + *c_i_h * c
    }

    /// Heading σ from the spin-axis σ through (22): δK ≈ |Δh_horizontal| / cos φ.
    fn heading_sigma(&self, position: &Position) -> f64 {
        self.spin_axis_sigma / position.lat.cos().max(1e-3)
    }

    fn take_aiding(&mut self, aid: &AidingInput) {
        if let Some(p) = aid.position {
            self.position = Some(p);
        }
        match aid.heading {
            HeadingAid::Reference { heading, sigma } => {
                self.reference = Some(HeldReference {
                    heading,
                    sigma,
                    own_at_fix: self.own_heading.unwrap_or(heading),
                    t_ns: aid.t_ns,
                });
            }
            HeadingAid::Coarse { heading, sigma } => self.coarse = Some((heading, sigma)),
            HeadingAid::None => {}
        }
    }

    /// INIT → a working mode once position and a usable heading are known: ĥ1^i(t0) =
    /// C^i_c C^c_kn h1^kn,S (8).
    fn try_initialise(&mut self, esg: &EsgInput, position: &Position) -> bool {
        let want_correction = match self.start_mode {
            StartMode::Correction => true,
            StartMode::Calibration => false,
            StartMode::Auto => self.reference.is_none() && self.coarse.is_some(),
        };
        let (heading, sigma, mode) = match (want_correction, self.reference, self.coarse) {
            (false, Some(r), _) => (r.heading, r.sigma, Mode::Calibration),
            (true, _, Some((h, s))) => (h, s, Mode::Correction),
            (true, Some(r), None) => (r.heading, r.sigma, Mode::Correction),
            _ => return false,
        };
        let s = sidereal_angle(esg.t_ns);
        let c_i_h = inertial_from_geographic(position.lat, position.lon, s);
        let c_i_c = c_i_h * geographic_from_body(heading, esg.pitch, esg.roll);
        let c_c_kn = body_from_case(esg.mount_azimuth, esg.mount_tilt, esg.case_angle)
            * pickoff_from_case(&self.misalignment).transpose();
        self.h1 = esg_model::gyro::spin_axis_inertial(&c_i_c, &c_c_kn, &esg.h1_pickoff);
        // A heading error δK tilts ĥ1 horizontally by δK cos φ (22).
        self.spin_axis_sigma = sigma * position.lat.cos();
        self.own_heading = Some(heading);
        if let Some(r) = self.reference.as_mut() {
            r.own_at_fix = heading;
        }
        self.mode = mode;
        true
    }
}

/// Everything the shell reports about the estimate: status, estimate CSV, calibration file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateSnapshot {
    /// Mode in force.
    pub mode: Mode,
    /// ĥ1^i.
    pub spin_axis: [f64; 3],
    /// Coefficient estimates and 1σ, deg/h.
    pub coefficients: [f64; N_COEFFS],
    /// 1σ of the coefficients, deg/h.
    pub coefficient_sigmas: [f64; N_COEFFS],
    /// δ̂, rad.
    pub misalignment: [f64; 3],
    /// 1σ of δ̂, rad.
    pub misalignment_sigmas: [f64; 3],
    /// Ĉ_ENH, deg/h.
    pub c_enh: [f64; 3],
    /// 1σ of Ĉ_ENH, deg/h.
    pub c_enh_sigmas: [f64; 3],
    /// The last innovations (z1, z2; z_v in the first slot in correction), NaN before any.
    pub innovations: [f64; 2],
    /// Normalized innovation squared of the last update, NaN before any.
    pub nis: f64,
    /// Innovations rejected by the χ² gate so far.
    pub gated: u64,
    /// Measurement updates applied so far.
    pub updates: u64,
}

/// What happened to an aiding message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AidingOutcome {
    /// Queued for the working step at its time of validity.
    Queued,
    /// Queued; an older message not yet applied was replaced.
    ReplacedPending,
}

/// A mode command that cannot be carried out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ModeError {
    /// INIT is entered only at start.
    #[error("INIT cannot be commanded")]
    InitNotCommandable,
}
