//! The heading of a working step: the own heading by the fixed point of §4 (10)–(11), refused
//! on another branch, degraded where the triad carries no azimuth; the heading that maps the
//! drift (9) in the mode's attitude source; the heading σ.

use std::cell::{Cell, OnceCell};

use super::{DriftModel, Estimator, HeadingNoise, Mode, SigmaDeferred, StepError, StepOutput};
use crate::core::model::{
    heading_gradient, heading_sensitivity_in, heading_slope_in, roll_pitch_by_tilt, Epoch,
    EpochFrames, HeadingSensitivity,
};
use crate::core::state::StateRow;
use esg_model::earth::{wrap_pi, wrap_two_pi};
use esg_model::frames::{Dcm, Inertial, QuasiInertial, Vec3};
use esg_model::triad::Turn;

/// Time constant of the mean heading that maps the drift in an ill-conditioned stretch, s:
/// long against the yaw of the sea, short against a turn.
const MEAN_HEADING_TAU_S: f64 = 60.0;

/// A new fixed point farther than this plus `MAX_TURN_RATE` × the age of the last good one
/// from it is another branch of K = G(K), not the vehicle turning, rad.
const MAX_HEADING_JUMP: f64 = 10.0 * core::f64::consts::PI / 180.0;
/// rad/s.
const MAX_TURN_RATE: f64 = 3.0 * core::f64::consts::PI / 180.0;

/// The last step's own heading with what its sensitivities (10)–(11) are evaluated from (with
/// the step's epoch, in its geometry):
/// only where its σ is asked for (the output rate, not every working step) or the correction's
/// drift Jacobian needs ∂K/∂x, once.
#[derive(Clone)]
pub(super) struct LastHeading {
    pub frames: EpochFrames,
    /// ĥ1^i and the int axes of the step.
    pub h1: Vec3<Inertial>,
    pub int: Dcm<QuasiInertial, Inertial>,
    pub own_turn: Turn,
    pub terms: OnceCell<Option<HeadingTerms>>,
    /// σ was asked for: the next step evaluates its terms with the heading, not after.
    pub asked: Cell<bool>,
}

// `terms` is a memo of values derived from the other fields, not state: left out.
impl core::fmt::Debug for LastHeading {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("LastHeading")
            .field("frames", &self.frames)
            .field("h1", &self.h1)
            .field("int", &self.int)
            .field("own_turn", &self.own_turn)
            .finish_non_exhaustive()
    }
}

/// ∂K/∂x of the output heading and its per-sample noise.
#[derive(Debug, Clone, Copy)]
pub(super) struct HeadingTerms {
    pub gradient: StateRow,
    pub noise: HeadingNoise,
}

/// The heading a step solved, and how the drift is mapped with it.
#[derive(Debug, Clone, Copy)]
pub(super) struct HeadingSolution {
    /// The own heading (the fixed point, or the guess it started from when refused).
    pub own_turn: Turn,
    pub own: f64,
    /// The full sensitivity, where the last step's σ was asked for.
    pub sens: Option<HeadingSensitivity>,
    /// Not a valid solution: no fixed point, or an ill-conditioned triad.
    pub degraded: bool,
    /// Good enough to map the drift with.
    pub mappable: bool,
    /// The heading that maps the drift (9), rad.
    pub mapping_heading: f64,
    /// The held reference heading is older than two measurement periods.
    pub reference_stale: bool,
}

impl<M: DriftModel> Estimator<M> {
    /// Solves the own heading at `t_ns` and picks the mapping heading; keeps the own heading
    /// (when not degraded) and its mean (when mappable) for the next steps.
    pub(super) fn solve_heading(
        &mut self,
        frames: &EpochFrames,
        epoch: &Epoch,
        t_ns: u64,
    ) -> Result<HeadingSolution, StepError> {
        let triad = &frames.triad;
        // Own heading: the fixed point of §4, started from the last good solution. A solution
        // farther from it than a turn could take the vehicle is another branch: refused.
        let guess = self
            .track
            .own_heading
            .or(self.aiding.reference.map(|r| r.heading))
            .or(self.aiding.coarse.map(|c| c.0))
            .unwrap_or(0.0);
        let max_jump = self.track.own_heading_t_ns.map_or(f64::INFINITY, |t| {
            MAX_HEADING_JUMP + MAX_TURN_RATE * t_ns.saturating_sub(t) as f64 * 1e-9
        });
        // Not carried over from the last step: a core restored from its state must go on
        // bit for bit.
        let guess_turn = Turn::new(guess);
        let solved = triad
            .heading_fixed_point_from(&guess_turn)
            .ok()
            .map(|f| f.turn)
            .filter(|k| wrap_pi(k.angle() - guess).abs() <= max_jump);
        let own_turn = solved.unwrap_or(guess_turn);
        let own = own_turn.angle();
        // Near the vertical the spin axis carries no azimuth: G_K → 1 and the fixed point
        // amplifies every error by 1/(1 − G_K). Such a heading is put out, flagged, but
        // neither kept as the next guess nor used to map the drift.
        // G_K alone, or with everything else where σ is likely asked for again (the same
        // numbers either way).
        let eager = self
            .track
            .last_heading
            .as_ref()
            .is_some_and(|l| l.asked.get());
        let (slope, sens) = if eager {
            let s = heading_sensitivity_in(
                frames,
                &self.filter.est.h1,
                epoch,
                &self.filter.int,
                &own_turn,
            )?;
            (s.by_h2_heading, Some(s))
        } else {
            (heading_slope_in(frames, &own_turn)?, None)
        };
        let conditioning = 1.0 - slope;
        let degraded = solved.is_none() || conditioning < self.tuning.min_triad_conditioning;
        let mappable = !degraded && conditioning >= self.tuning.map_min_conditioning;
        self.track.mappable = mappable;
        if degraded {
            self.book.counters.degraded_steps += 1;
        } else {
            self.track.own_heading = Some(own);
            self.track.own_heading_t_ns = Some(t_ns);
        }
        if mappable {
            let a = (self.clock.step_dt / MEAN_HEADING_TAU_S).clamp(0.0, 1.0);
            self.track.mean_heading = Some(match self.track.mean_heading {
                Some(m) if a < 1.0 => wrap_two_pi(m + a * wrap_pi(own - m)),
                _ => own,
            });
        }
        let held = self
            .track
            .mean_heading
            .or(self.track.own_heading)
            .unwrap_or(own);

        let mut reference_stale = false;
        // The drift is mapped (9) with the mode's attitude source: in calibration the reference
        // heading, held between aiding messages. The heading put out is the instrument's own
        // in both modes: in calibration G(K_ref) would pass sin²φ of the reference noise
        // through (7.5′ RMS at 59.93° with a 10′ reference, against 1.1′ for the fixed point).
        let mapping_heading = match (self.mode, self.aiding.reference) {
            (Mode::Calibration, Some(r)) => {
                reference_stale =
                    t_ns.saturating_sub(r.t_ns) > 2 * self.clock.measurement_period_ns;
                if mappable {
                    wrap_two_pi(r.heading + wrap_pi(own - r.own_at_fix))
                } else {
                    r.heading
                }
            }
            _ if mappable => own,
            // Where the triad cannot map the drift, a heading from outside it (the IMU's,
            // docs/vertical.md §11) when one is given, else the mean of the last good minute.
            _ => self.track.external_heading.unwrap_or(held),
        };
        Ok(HeadingSolution {
            own_turn,
            own,
            sens,
            degraded,
            mappable,
            mapping_heading,
            reference_stale,
        })
    }

    /// 1σ of the heading of the last successful step, rad: ∂K/∂x P ∂K/∂xᵀ with the P now,
    /// plus the per-sample noise of the attitude source (pickoff and roll/pitch noise through
    /// the triad and the fixed point, gain 1/(1 − G_K)); π where the triad has no azimuth.
    /// `None` before the first heading.
    pub fn heading_sigma(&self) -> Option<f64> {
        let terms = self.heading_terms()?;
        let (grad, noise) = (&terms.gradient, &terms.noise);
        if noise.no_azimuth {
            return Some(core::f64::consts::PI);
        }
        let mut v = self.filter.cov.output_variance(grad);
        v += noise.pickoff_var;
        v += noise.roll_pitch_var;
        if self.filter.cov.consider().is_some() {
            // (V10): the vertical's correlated error and its cross-covariance with x.
            v += self
                .filter
                .cov
                .consider_variance(grad, &noise.roll_pitch_gradient);
        }
        Some(v.max(0.0).sqrt())
    }

    /// The part of [`Estimator::heading_sigma`]'s variance that comes from the state,
    /// ∂K/∂x P ∂K/∂xᵀ, rad² (the rest is the per-sample noise); `None` before the first
    /// heading or where the triad has no azimuth.
    pub fn heading_state_variance(&self) -> Option<f64> {
        let terms = self.heading_terms()?;
        if terms.noise.no_azimuth {
            return None;
        }
        Some(self.filter.cov.output_variance(&terms.gradient).max(0.0))
    }

    /// The last step's [`HeadingTerms`], evaluated at the first call after the step; `None`
    /// before the first heading.
    pub(super) fn heading_terms(&self) -> Option<&HeadingTerms> {
        let last = self.track.last_heading.as_ref()?;
        last.asked.set(true);
        self.memo_terms()
    }

    /// [`Estimator::heading_terms`] without marking them asked for.
    pub(super) fn memo_terms(&self) -> Option<&HeadingTerms> {
        let last = self.track.last_heading.as_ref()?;
        let epoch = &self.track.geometry.as_ref()?.epoch;
        last.terms
            .get_or_init(|| self.heading_terms_of(last, epoch))
            .as_ref()
    }

    /// ∂K/∂x (through the fixed point) and the noise of the heading of `last`.
    fn heading_terms_of(&self, last: &LastHeading, epoch: &Epoch) -> Option<HeadingTerms> {
        let s = heading_sensitivity_in(&last.frames, &last.h1, epoch, &last.int, &last.own_turn)
            .ok()?;
        Some(self.heading_terms_from(&s, last.own_turn.angle(), epoch))
    }

    /// The terms of sensitivity `s` of heading `own` at `epoch`.
    pub(super) fn heading_terms_from(
        &self,
        s: &HeadingSensitivity,
        own: f64,
        epoch: &Epoch,
    ) -> HeadingTerms {
        let mut noise = self.heading_noise_of(s);
        if self.filter.cov.consider().is_some() {
            // ∂K/∂ε in ε's geographic axes, at the attitude of the heading put out.
            let j = roll_pitch_by_tilt(own, epoch.pitch, epoch.roll);
            let g = &mut noise.roll_pitch_gradient;
            let rp = *g;
            for (i, v) in g.iter_mut().enumerate() {
                *v = rp[0] * j[(0, i)] + rp[1] * j[(1, i)];
            }
        }
        HeadingTerms {
            gradient: heading_gradient(s, true),
            noise,
        }
    }

    pub(super) fn with_sigma(&self, out: StepOutput<SigmaDeferred>) -> StepOutput {
        // The step that returned `out` stored the geometry.
        out.with_sigma(self.heading_sigma().unwrap_or(f64::NAN))
    }

    /// The per-sample noise part of σ_K²: pickoff and roll/pitch noise through the triad and
    /// the fixed point (gain 1/(1 − G_K)).
    pub(super) fn heading_noise_of(&self, s: &HeadingSensitivity) -> HeadingNoise {
        let conditioning = 1.0 - s.by_h2_heading;
        if conditioning < 1e-9 {
            return HeadingNoise {
                no_azimuth: true,
                ..HeadingNoise::default()
            };
        }
        let gain = 1.0 / conditioning;
        let sp = self.tuning.pickoff_sigma * gain;
        let sr = self.tuning.roll_pitch_sigma * gain;
        HeadingNoise {
            pickoff_var: s.by_pickoff.iter().map(|g| (g * sp).powi(2)).sum::<f64>(),
            roll_pitch_var: s
                .by_roll_pitch
                .iter()
                .map(|g| (g * sr).powi(2))
                .sum::<f64>(),
            roll_pitch_gradient: [s.by_roll_pitch[0] * gain, s.by_roll_pitch[1] * gain],
            no_azimuth: false,
        }
    }
}
