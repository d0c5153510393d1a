//! The statistics over the runs of a Monte Carlo experiment, per epoch of the grid and over the
//! evaluated part of the run. Runs are added in seed order, so every sum is formed in the same
//! order whatever the thread count: the results depend on the seeds only.
//!
//! Per epoch: mean and RMS error and mean filter σ of the heading and of every state; the
//! average NEES of the heading (1 dof per run), of the full state (the numerical rank of P) and
//! of the informed subspace (see [`super::probe::nees`]), with the 95 % χ² band of the average
//! of N runs; the share of runs inside ±3σ.

use serde::Serialize;
use ssgc_service::core::state::{N, STATE_NAMES};

use super::chi2::average_nees_bounds;
use super::probe::RunRecord;

/// Running sums of one quantity at one epoch.
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    error: f64,
    error_sq: f64,
    sigma: f64,
    inside: u32,
}

impl Moments {
    fn add(&mut self, error: f64, sigma: f64) {
        self.error += error;
        self.error_sq += error * error;
        self.sigma += sigma;
        self.inside += u32::from(error.abs() <= 3.0 * sigma);
    }
}

#[derive(Debug, Clone)]
struct EpochSums {
    t_s: f64,
    mode: u32,
    runs: u32,
    heading: Moments,
    heading_nees: f64,
    states: [Moments; N],
    full_nees: f64,
    full_dof: u64,
    informed_nees: f64,
    informed_dof: u64,
    tilt_nees: f64,
    tilt_runs: u32,
}

/// One epoch over the runs (angles in arcmin, Δh and δ in arcsec, coefficients and C_ENH in
/// deg/h, as [`display_scale`] gives).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpochRow {
    pub t_h: f64,
    pub mode: u32,
    pub runs: u32,
    pub heading_mean_error: f64,
    pub heading_rms_error: f64,
    pub heading_mean_sigma: f64,
    /// Share of the runs with |heading error| ≤ 3σ.
    pub heading_inside_3sigma: f64,
    /// Average NEES and its 95 % band.
    pub heading_nees: Band,
    pub full_nees: Band,
    /// Degrees of freedom per run (mean over the runs).
    pub full_dof: f64,
    pub informed_nees: Band,
    pub informed_dof: f64,
    /// Average NEES of the vertical's (roll, pitch) error, 2 dof per run.
    pub tilt_nees: Band,
    /// Per state: mean error, RMS error, mean σ.
    pub state_mean_error: [f64; N],
    pub state_rms_error: [f64; N],
    pub state_mean_sigma: [f64; N],
}

/// An average NEES and its band (NaN when there are no degrees of freedom).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Band {
    pub value: f64,
    pub lower: f64,
    pub upper: f64,
}

impl Band {
    fn new(sum: f64, dof_total: f64, runs: u32) -> Self {
        if dof_total <= 0.0 || runs == 0 {
            return Band {
                value: f64::NAN,
                lower: f64::NAN,
                upper: f64::NAN,
            };
        }
        let (lower, upper) = average_nees_bounds(dof_total, runs as usize);
        Band {
            value: sum / f64::from(runs),
            lower,
            upper,
        }
    }

    /// Inside the band (false when undefined).
    pub fn inside(&self) -> bool {
        self.value >= self.lower && self.value <= self.upper
    }
}

/// Factor from the state's unit to the unit of the tables: arcsec for Δh and δ, deg/h else.
pub fn display_scale(state: usize) -> f64 {
    let arcsec_per_rad = 180.0 / std::f64::consts::PI * 3600.0;
    match STATE_NAMES[state] {
        "dh1" | "dh3" | "delta1" | "delta2" | "delta3" => arcsec_per_rad,
        _ => 1.0,
    }
}

/// The unit of [`display_scale`].
pub fn display_unit(state: usize) -> &'static str {
    if display_scale(state) == 1.0 {
        "deg/h"
    } else {
        "arcsec"
    }
}

/// Per-run figures (`runs.csv`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    pub seed: u64,
    /// Heading error at the first epoch (the coarse or reference start), arcmin.
    pub initial_heading_error_arcmin: f64,
    /// RMS of the 1 Hz heading error after the skipped start, arcmin.
    pub heading_rms_arcmin: f64,
    /// RMS over the last 40 % of the run, arcmin.
    pub steady_heading_rms_arcmin: f64,
    /// Share of the 1 Hz instants after the skipped start with |heading error| ≤ 3σ.
    pub heading_inside_3sigma: f64,
    pub final_heading_error_arcmin: f64,
    pub updates: u64,
    pub gated: u64,
}

/// The runs so far, summed epoch by epoch.
#[derive(Debug, Clone, Default)]
pub struct Ensemble {
    epochs: Vec<EpochSums>,
    runs: Vec<RunSummary>,
    counted: u64,
    heading_inside: u64,
    state_inside: [u64; N],
    tilt_inside: u64,
    heading_sq_sum: f64,
    steady_sq_sum: f64,
    steady_counted: u64,
    /// Heading error per run on the grid, arcmin (for the figure).
    pub heading_errors: Vec<Vec<f64>>,
}

const ARCMIN_PER_RAD: f64 = crate::format::ARCMIN_PER_RAD;

impl Ensemble {
    /// Adds a run (call in seed order).
    pub fn add(&mut self, r: &RunRecord) {
        for (k, e) in r.epochs.iter().enumerate() {
            if k == self.epochs.len() {
                self.epochs.push(EpochSums {
                    t_s: e.t_s,
                    mode: e.mode,
                    runs: 0,
                    heading: Moments::default(),
                    heading_nees: 0.0,
                    states: [Moments::default(); N],
                    full_nees: 0.0,
                    full_dof: 0,
                    informed_nees: 0.0,
                    informed_dof: 0,
                    tilt_nees: 0.0,
                    tilt_runs: 0,
                });
            }
            let s = &mut self.epochs[k];
            s.runs += 1;
            s.heading.add(e.heading_error, e.heading_sigma);
            s.heading_nees += (e.heading_error / e.heading_sigma).powi(2);
            for i in 0..N {
                s.states[i].add(e.errors[i], e.sigmas[i]);
            }
            s.full_nees += e.nees.full;
            s.full_dof += u64::from(e.nees.full_dof);
            s.informed_nees += e.nees.informed;
            s.informed_dof += u64::from(e.nees.informed_dof);
            if e.tilt_nees.is_finite() {
                s.tilt_nees += e.tilt_nees;
                s.tilt_runs += 1;
            }
        }
        self.tilt_inside += r.tilt_inside;
        self.counted += r.counted;
        self.heading_inside += r.heading_inside;
        for i in 0..N {
            self.state_inside[i] += r.state_inside[i];
        }
        self.heading_sq_sum += r.heading_sq_sum;
        self.steady_sq_sum += r.steady_sq_sum;
        self.steady_counted += r.steady_counted;
        self.heading_errors.push(
            r.epochs
                .iter()
                .map(|e| e.heading_error * ARCMIN_PER_RAD)
                .collect(),
        );
        let share = |a: u64, b: u64| a as f64 / b as f64;
        self.runs.push(RunSummary {
            seed: r.seed,
            initial_heading_error_arcmin: r
                .epochs
                .first()
                .map_or(f64::NAN, |e| e.heading_error * ARCMIN_PER_RAD),
            heading_rms_arcmin: (r.heading_sq_sum / r.counted as f64).sqrt() * ARCMIN_PER_RAD,
            steady_heading_rms_arcmin: (r.steady_sq_sum / r.steady_counted as f64).sqrt()
                * ARCMIN_PER_RAD,
            heading_inside_3sigma: share(r.heading_inside, r.counted),
            final_heading_error_arcmin: r.final_heading_error * ARCMIN_PER_RAD,
            updates: r.updates,
            gated: r.gated,
        });
    }

    /// The per-run figures.
    pub fn runs(&self) -> &[RunSummary] {
        &self.runs
    }

    /// The epoch rows.
    pub fn rows(&self) -> Vec<EpochRow> {
        self.epochs
            .iter()
            .map(|s| {
                let n = f64::from(s.runs);
                let mean = |m: &Moments, k: f64| m.error / n * k;
                let rms = |m: &Moments, k: f64| (m.error_sq / n).sqrt() * k;
                let sig = |m: &Moments, k: f64| m.sigma / n * k;
                let per_state = |f: &dyn Fn(&Moments, f64) -> f64| {
                    let mut a = [0.0; N];
                    for (i, v) in a.iter_mut().enumerate() {
                        *v = f(&s.states[i], display_scale(i));
                    }
                    a
                };
                EpochRow {
                    t_h: s.t_s / 3600.0,
                    mode: s.mode,
                    runs: s.runs,
                    heading_mean_error: mean(&s.heading, ARCMIN_PER_RAD),
                    heading_rms_error: rms(&s.heading, ARCMIN_PER_RAD),
                    heading_mean_sigma: sig(&s.heading, ARCMIN_PER_RAD),
                    heading_inside_3sigma: f64::from(s.heading.inside) / n,
                    heading_nees: Band::new(s.heading_nees, n, s.runs),
                    full_nees: Band::new(s.full_nees, s.full_dof as f64, s.runs),
                    full_dof: s.full_dof as f64 / n,
                    informed_nees: Band::new(s.informed_nees, s.informed_dof as f64, s.runs),
                    informed_dof: s.informed_dof as f64 / n,
                    tilt_nees: Band::new(s.tilt_nees, 2.0 * f64::from(s.tilt_runs), s.tilt_runs),
                    state_mean_error: per_state(&mean),
                    state_rms_error: per_state(&rms),
                    state_mean_sigma: per_state(&sig),
                }
            })
            .collect()
    }

    /// The figures over the evaluated part (epochs from `skip_h`, instants after the skip).
    pub fn summary(&self, skip_h: f64) -> Summary {
        let rows = self.rows();
        let evaluated: Vec<&EpochRow> = rows.iter().filter(|r| r.t_h >= skip_h).collect();
        let band_stats = |band: &dyn Fn(&EpochRow) -> (Band, f64)| {
            let defined: Vec<(Band, f64)> = evaluated
                .iter()
                .map(|r| band(r))
                .filter(|(b, _)| b.value.is_finite())
                .collect();
            let m = defined.len() as f64;
            NeesStats {
                epochs: defined.len(),
                inside_share: defined.iter().filter(|(b, _)| b.inside()).count() as f64 / m,
                above_share: defined.iter().filter(|(b, _)| b.value > b.upper).count() as f64 / m,
                below_share: defined.iter().filter(|(b, _)| b.value < b.lower).count() as f64 / m,
                mean_per_dof: defined.iter().map(|(b, d)| b.value / d).sum::<f64>() / m,
                mean_dof: defined.iter().map(|(_, d)| d).sum::<f64>() / m,
            }
        };
        let share = |a: u64| a as f64 / self.counted as f64;
        let mut containment = serde_json::Map::new();
        for (name, inside) in STATE_NAMES.iter().zip(&self.state_inside) {
            containment.insert((*name).to_owned(), serde_json::json!(share(*inside)));
        }
        Summary {
            runs: self.runs.len(),
            evaluated_from_h: skip_h,
            epochs_evaluated: evaluated.len(),
            heading_rms_arcmin: (self.heading_sq_sum / self.counted as f64).sqrt() * ARCMIN_PER_RAD,
            steady_heading_rms_arcmin: (self.steady_sq_sum / self.steady_counted as f64).sqrt()
                * ARCMIN_PER_RAD,
            heading_inside_3sigma: share(self.heading_inside),
            state_inside_3sigma: serde_json::Value::Object(containment),
            heading_nees: band_stats(&|r| (r.heading_nees, 1.0)),
            full_nees: band_stats(&|r| (r.full_nees, r.full_dof)),
            informed_nees: band_stats(&|r| (r.informed_nees, r.informed_dof)),
            tilt_nees: band_stats(&|r| (r.tilt_nees, 2.0)),
            tilt_inside_3sigma: self.tilt_inside as f64 / (2 * self.counted) as f64,
            gated: self.runs.iter().map(|r| r.gated).sum(),
            updates: self.runs.iter().map(|r| r.updates).sum(),
        }
    }
}

/// How an average NEES behaved over the evaluated epochs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NeesStats {
    /// Epochs where it is defined.
    pub epochs: usize,
    /// Shares of those epochs inside, above and below the 95 % band.
    pub inside_share: f64,
    pub above_share: f64,
    pub below_share: f64,
    /// Time mean of the average NEES divided by its dof (1 for a consistent filter).
    pub mean_per_dof: f64,
    /// Mean dof per run.
    pub mean_dof: f64,
}

/// The figures of `montecarlo.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub runs: usize,
    pub evaluated_from_h: f64,
    pub epochs_evaluated: usize,
    /// RMS of the 1 Hz heading error over all runs after the skip, arcmin.
    pub heading_rms_arcmin: f64,
    /// The same over the last 40 % of the run.
    pub steady_heading_rms_arcmin: f64,
    /// Share of the 1 Hz instants of all runs after the skip with |error| ≤ 3σ.
    pub heading_inside_3sigma: f64,
    pub state_inside_3sigma: serde_json::Value,
    pub heading_nees: NeesStats,
    pub full_nees: NeesStats,
    pub informed_nees: NeesStats,
    /// The vertical's (roll, pitch) NEES, 2 dof, and the share of the 1 Hz instants (per
    /// axis) inside ±3σ of the tilt σ the ESG filter takes.
    pub tilt_nees: NeesStats,
    pub tilt_inside_3sigma: f64,
    /// Innovations gated and updates made, all runs.
    pub gated: u64,
    pub updates: u64,
}
