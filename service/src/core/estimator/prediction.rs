//! Prediction at the working rate: ĥ1 rotated by the mapped drift (8)–(9) every step; the two
//! non-zero rows of F (18) evaluated every [`DYNAMICS_PERIOD_S`] and held in between, Φ taken
//! over each held interval; the heading σ over an ESG outage.

use std::cell::{Cell, OnceCell};

use super::heading::{HeadingSolution, LastHeading};
use super::{DriftModel, Estimator, Mode, StepError, StepGeometry};
use crate::core::model::{
    drift_and_jacobian_in, dynamics_rows, mapped_drift_in, Epoch, EpochFrames,
};
use esg_model::gyro::propagate_spin_axis;
use esg_model::triad::Turn;

/// Period of the evaluations of F (18), s. F moves with the vehicle's attitude and the case
/// drive, slowly against it (its entries are drift rates ≈ 1e-4 rad/s: F dT ≈ 1e-5 over it);
/// ĥ1 and the heading are still computed every step.
pub const DYNAMICS_PERIOD_S: f64 = 0.1;

impl<M: DriftModel> Estimator<M> {
    /// Propagates ĥ1 and Φ from the last step to `t_ns` (not in INIT); `TimeNotIncreasing`
    /// unless `t_ns` is later or the step crosses a jump of the producer's clock.
    pub(super) fn predict_to(&mut self, t_ns: u64, across_jump: bool) -> Result<(), StepError> {
        if let Some(last) = self.clock.last_t_ns {
            if t_ns <= last && !across_jump {
                return Err(StepError::TimeNotIncreasing {
                    t_ns,
                    last_ns: last,
                });
            }
            if self.mode != Mode::Init {
                let dt = (t_ns as i128 - last as i128) as f64 * 1e-9;
                self.clock.step_dt = dt;
                // (8): rotation by the rate of the previous step over dt.
                self.filter.est.h1 =
                    propagate_spin_axis(&self.filter.est.h1, &self.filter.omega, dt);
                self.filter.cov.hold(dt.abs());
            }
        }
        self.clock.last_t_ns = Some(t_ns);
        Ok(())
    }

    /// Maps the drift (9) with the step's mapping heading: ω^i for the next prediction, the
    /// heading's noise and the geometry the filter linearizes about; F when due (`force`, right
    /// after a propagation, or [`DYNAMICS_PERIOD_S`] after the last evaluation).
    pub(super) fn map_drift(
        &mut self,
        frames: &EpochFrames,
        epoch: Epoch,
        h: HeadingSolution,
        force: bool,
    ) {
        let correction = self.mode == Mode::Correction;
        self.track.last_heading = Some(LastHeading {
            frames: *frames,
            h1: self.filter.est.h1,
            int: self.filter.int,
            own_turn: h.own_turn,
            terms: match &h.sens {
                Some(s) => OnceCell::from(Some(self.heading_terms_from(s, h.own, &epoch))),
                None => OnceCell::new(),
            },
            asked: Cell::new(false),
        });
        // ω^i is set below.
        self.track.geometry = Some(StepGeometry {
            epoch,
            mapping_heading: h.mapping_heading,
            omega: self.filter.omega,
        });
        let mapping_turn = if h.mapping_heading.to_bits() == h.own.to_bits() {
            h.own_turn
        } else {
            Turn::new(h.mapping_heading)
        };
        let cov = &self.filter.cov;
        let due = force
            || cov.since_propagation_s() == 0.0
            || cov.held_s() + 0.5 * self.clock.step_dt >= DYNAMICS_PERIOD_S;
        if due {
            // A held mapping heading does not depend on the state.
            let grad = if correction && h.mappable {
                self.memo_terms().map(|t| t.gradient)
            } else {
                None
            };
            let (omega, drift_jac) = drift_and_jacobian_in(
                &self.model,
                frames,
                &self.filter.est,
                &epoch,
                &mapping_turn,
                grad.as_ref(),
            );
            self.filter.omega = omega;
            let f = dynamics_rows(&drift_jac, &omega, &self.filter.est.h1, &self.filter.int);
            self.filter.cov.set_dynamics(&f);
        } else {
            self.filter.omega =
                mapped_drift_in(&self.model, frames, &self.filter.est, &epoch, &mapping_turn);
        }
        if let Some(g) = &mut self.track.geometry {
            g.omega = self.filter.omega;
        }
    }

    /// σ of the last heading `dt_s` after the last step with no sample in between (an ESG
    /// outage): the heading's variance grows by the prediction of P over `dt_s`. Nothing is
    /// changed; `None` before the first heading.
    pub fn coasting_heading_sigma(&self, heading_sigma: f64, dt_s: f64) -> Option<f64> {
        let grad = self.heading_terms()?.gradient;
        if !(heading_sigma.is_finite() && dt_s.is_finite() && dt_s > 0.0) {
            return heading_sigma.is_finite().then_some(heading_sigma);
        }
        let mut predicted = self.filter.cov.clone();
        predicted.hold(dt_s);
        let growth = predicted.output_variance(&grad) - self.filter.cov.output_variance(&grad);
        Some((heading_sigma * heading_sigma + growth.max(0.0)).sqrt())
    }
}
