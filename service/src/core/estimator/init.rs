//! Initialisation: INIT → a working mode once position and a usable heading are known (ĥ1
//! formed by (8)), and the a-priori covariance it starts from (also after a reset or a lockout).

use super::{DriftModel, Estimator, Mode, ModeChange, StartMode, StepError};
use crate::core::ekf::Covariance;
use crate::core::inputs::Position;
use crate::core::model::{quasi_inertial_frame, Epoch};
use crate::core::state::{C_ENH, DELTA, H1, H3, K0, N};
use esg_model::chain::geographic_from_body;
use esg_model::drift_model::N_COEFFS;
use esg_model::earth::{ARCMIN, ARCSEC};

impl<M: DriftModel> Estimator<M> {
    /// The step in INIT: the mode change when ĥ1 could be formed, else `Initialising`.
    pub(super) fn initialise_mode(
        &mut self,
        epoch: &Epoch,
        position: &Position,
    ) -> Result<ModeChange, StepError> {
        let from = self.mode;
        if !self.try_initialise(epoch, position)? {
            return Err(StepError::Initialising);
        }
        Ok(ModeChange {
            from,
            to: self.mode,
        })
    }

    /// The a-priori covariance: spin axis from the start-up heading σ, the rest from the prior.
    fn initial_sigmas(&self, heading_sigma: f64, lat: f64) -> [f64; N] {
        let mut s = [0.0; N];
        // A heading error δK tilts ĥ1 horizontally by δK cos φ (22); pickoff and roll/pitch
        // errors of the forming sample add.
        let h = ((heading_sigma * lat.cos()).powi(2)
            + self.tuning.pickoff_sigma.powi(2)
            + self.tuning.roll_pitch_sigma.powi(2))
        .sqrt()
        .max(ARCSEC);
        s[H1] = h;
        s[H3] = h;
        s[K0..K0 + N_COEFFS].copy_from_slice(&self.prior.coefficient_sigmas);
        s[DELTA..DELTA + 3].copy_from_slice(&self.prior.misalignment_sigmas);
        s[C_ENH..C_ENH + 3].copy_from_slice(&self.prior.c_enh_sigmas);
        for v in &mut s {
            *v = v.max(1e-9);
        }
        s
    }

    pub(super) fn reset_covariance(&mut self, position: &Position) {
        self.reset_covariance_with(position, 10.0 * ARCMIN);
        self.book.counters.resets += 1;
    }

    /// P from the prior, with a heading σ of at least `min_heading_sigma`.
    pub(super) fn reset_covariance_with(&mut self, position: &Position, min_heading_sigma: f64) {
        let heading_sigma = (self.filter.cov.spin_axis_sigma() / position.lat.cos().max(1e-3))
            .max(min_heading_sigma);
        self.filter.cov = Covariance::from_sigmas(
            &self.initial_sigmas(heading_sigma, position.lat),
            &self.tuning.process,
        );
        self.book.considering = self.mode == Mode::Correction;
    }

    /// INIT → a working mode once position and a usable heading are known: ĥ1^i(t0) =
    /// C^i_c C^c_kn h1^kn,S (8).
    fn try_initialise(&mut self, epoch: &Epoch, position: &Position) -> Result<bool, StepError> {
        let want_correction = match self.start_mode {
            StartMode::Correction => true,
            StartMode::Calibration => false,
            StartMode::Auto => self.aiding.reference.is_none() && self.aiding.coarse.is_some(),
        };
        let (heading, sigma, mode) =
            match (want_correction, self.aiding.reference, self.aiding.coarse) {
                (false, Some(r), _) => (r.heading, r.sigma, Mode::Calibration),
                (true, _, Some((h, s))) => (h, s, Mode::Correction),
                (true, Some(r), None) => (r.heading, r.sigma, Mode::Correction),
                _ => return Ok(false),
            };
        let c_i_c = epoch.inertial_from_geographic()
            * geographic_from_body(heading, epoch.pitch, epoch.roll);
        let h1_body = epoch.body_from_case * epoch.spin_axis_case(&self.filter.est.misalignment);
        self.filter.est.h1 = (c_i_c * h1_body).normalize();
        self.filter.int = quasi_inertial_frame(&self.filter.est.h1)?;
        self.filter.cov = Covariance::from_sigmas(
            &self.initial_sigmas(sigma, position.lat),
            &self.tuning.process,
        );
        self.track.own_heading = Some(heading);
        self.track.own_heading_t_ns = Some(epoch.t_ns);
        if let Some(r) = self.aiding.reference.as_mut() {
            r.own_at_fix = heading;
        }
        self.mode = mode;
        self.book.considering = mode == Mode::Correction;
        Ok(true)
    }
}
