//! The evaluation of an experiment: `truth.csv` and `estimate.csv` joined on their time, errors
//! of the heading and of every estimated quantity, and the numbers of `summary.json`. Pure
//! functions over loaded columns; no files, no clock.
//!
//! - **Heading** (in the correction-mode rows, or the whole run if there are none): final
//!   error; RMS and largest |error| over the last 40 % of that segment; the transient times
//!   after which the 10-min trailing mean of the error stays within 5′ and 2′ (hours since the
//!   segment's start).
//! - **Each estimate** (coefficients and C_ENH in deg/h, misalignment in arcmin): final error,
//!   final σ, and the time after which |error| stays below 3σ *and* within 10 % of its final
//!   value (10 % of max(|final error|, final σ), so that a final error near 0 does not ask for an
//!   impossible band).
//!
//! ```
//! use ssgc_lab::analysis::{settled_since, trailing_mean};
//!
//! let t = [0.0, 1.0, 2.0, 3.0];
//! assert_eq!(trailing_mean(&t, &[4.0, 2.0, 0.0, 0.0], 1.5), vec![4.0, 3.0, 1.0, 0.0]);
//! assert_eq!(settled_since(&t, |i| i != 1), Some(2.0));
//! ```

use std::collections::BTreeMap;

use bus_schema::{COEFFICIENT_NAMES, MODE_CALIBRATION, MODE_CORRECTION};
use esg_model::earth::wrap_pi;
use serde::Serialize;

use crate::columns::{Table, TableError};
use crate::format::ARCMIN_PER_RAD;

/// Window of the mean heading error of the transient criteria, s (10 min).
pub const MEAN_WINDOW_S: f64 = 600.0;
/// Fraction of the heading segment at its end over which RMS and max are taken.
pub const STEADY_FRACTION: f64 = 0.4;
/// Settling band of an estimate: this fraction of max(|final error|, final σ).
pub const SETTLE_BAND: f64 = 0.1;

/// Rows of `a` and `b` with the same time (to the microsecond), both sorted by time.
pub fn join_on_time(a: &[f64], b: &[f64]) -> Vec<(usize, usize)> {
    let key = |t: f64| (t * 1e6).round() as i64;
    let (mut i, mut j, mut pairs) = (0, 0, Vec::with_capacity(a.len().min(b.len())));
    while i < a.len() && j < b.len() {
        match key(a[i]).cmp(&key(b[j])) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                pairs.push((i, j));
                i += 1;
                j += 1;
            }
        }
    }
    pairs
}

/// Mean of `x` over the trailing window (t − window, t] at each sample (sorted `t`).
pub fn trailing_mean(t: &[f64], x: &[f64], window: f64) -> Vec<f64> {
    let (mut start, mut sum) = (0, 0.0);
    (0..t.len())
        .map(|i| {
            sum += x[i];
            while t[start] <= t[i] - window {
                sum -= x[start];
                start += 1;
            }
            sum / (i - start + 1) as f64
        })
        .collect()
}

/// The time from which `ok` holds for every later sample; `None` if it fails at the end.
pub fn settled_since(t: &[f64], ok: impl Fn(usize) -> bool) -> Option<f64> {
    let first_of_last_run = (0..t.len()).rev().take_while(|&i| ok(i)).last()?;
    Some(t[first_of_last_run])
}

/// Root mean square (NaN when empty).
pub fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// Largest |x| (NaN when empty).
pub fn max_abs(x: &[f64]) -> f64 {
    x.iter().map(|v| v.abs()).fold(f64::NAN, f64::max)
}

/// The heading numbers of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeadingSummary {
    /// `correction` (the correction-mode rows) or `whole run`.
    pub segment: &'static str,
    /// Start and end of the segment, h since the scenario epoch.
    pub segment_start_h: f64,
    pub segment_end_h: f64,
    pub final_error_arcmin: f64,
    pub rms_last_40pct_arcmin: f64,
    pub max_abs_last_40pct_arcmin: f64,
    /// Share of the last 40 % with |error| ≤ 3σ.
    pub within_3sigma_last_40pct: f64,
    /// The 10-min mean error at the end.
    pub mean_10min_final_arcmin: f64,
    /// Hours after the segment's start from which the 10-min mean stays within 5′ (2′).
    pub within_5arcmin_after_h: Option<f64>,
    pub within_2arcmin_after_h: Option<f64>,
    pub within_1arcmin_after_h: Option<f64>,
    /// Hours after the segment's start at which the 10-min mean is first within 5′ (1′),
    /// whether or not it stays: the transient when later stretches of bad geometry break
    /// "stays within".
    pub first_within_5arcmin_h: Option<f64>,
    pub first_within_1arcmin_h: Option<f64>,
    /// Over the last 40 h of the segment (the whole segment when shorter): per-sample RMS,
    /// RMS of the 10-min mean, both arcmin.
    pub rms_last_40h_arcmin: f64,
    pub rms_10min_mean_last_40h_arcmin: f64,
    /// Share of the samples after the segment's first 2 h with |error| ≤ 3σ.
    pub within_3sigma_after_2h: f64,
}

impl HeadingSummary {
    /// From the segment's times (s), errors and σ (arcmin); `None` if it is empty.
    pub fn compute(
        segment: &'static str,
        t_s: &[f64],
        error_arcmin: &[f64],
        sigma_arcmin: &[f64],
    ) -> Option<HeadingSummary> {
        let (&start, &end) = (t_s.first()?, t_s.last()?);
        let steady = t_s.partition_point(|&t| t < start + (1.0 - STEADY_FRACTION) * (end - start));
        let tail = &error_arcmin[steady..];
        let contained = tail
            .iter()
            .zip(&sigma_arcmin[steady..])
            .filter(|(e, s)| e.abs() <= 3.0 * **s)
            .count();
        let mean = trailing_mean(t_s, error_arcmin, MEAN_WINDOW_S);
        let last_40h = t_s.partition_point(|&t| t < (end - 40.0 * 3600.0).max(start));
        // The trailing mean needs a full window before it means anything.
        let first = |limit: f64| {
            (0..t_s.len())
                .find(|&i| t_s[i] - start >= MEAN_WINDOW_S && mean[i].abs() <= limit)
                .map(|i| (t_s[i] - start) / 3600.0)
        };
        let within = |limit: f64| {
            settled_since(t_s, |i| mean[i].abs() <= limit).map(|t| (t - start) / 3600.0)
        };
        Some(HeadingSummary {
            segment,
            segment_start_h: start / 3600.0,
            segment_end_h: end / 3600.0,
            final_error_arcmin: *error_arcmin.last()?,
            rms_last_40pct_arcmin: rms(tail),
            max_abs_last_40pct_arcmin: max_abs(tail),
            within_3sigma_last_40pct: contained as f64 / tail.len() as f64,
            mean_10min_final_arcmin: *mean.last()?,
            within_5arcmin_after_h: within(5.0),
            within_2arcmin_after_h: within(2.0),
            within_1arcmin_after_h: within(1.0),
            first_within_5arcmin_h: first(5.0),
            first_within_1arcmin_h: first(1.0),
            rms_last_40h_arcmin: rms(&error_arcmin[last_40h..]),
            rms_10min_mean_last_40h_arcmin: rms(&mean[last_40h..]),
            within_3sigma_after_2h: {
                let from = t_s.partition_point(|&t| t < start + 7200.0);
                let n = t_s.len() - from;
                let inside = (from..t_s.len())
                    .filter(|&i| error_arcmin[i].abs() <= 3.0 * sigma_arcmin[i])
                    .count();
                inside as f64 / n.max(1) as f64
            },
        })
    }
}

/// The numbers of one estimated quantity in `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QuantitySummary {
    pub unit: &'static str,
    pub final_error: f64,
    pub final_sigma: f64,
    /// Hours since the epoch from which |error| < 3σ and |error − final| ≤ 10 % band.
    pub settled_after_h: Option<f64>,
    /// Share of the rows after the first hour with |error| ≤ 3σ.
    pub within_3sigma_after_1h: f64,
}

impl QuantitySummary {
    /// From times (s), errors and σ in `unit`; rows with a non-finite value are skipped.
    pub fn compute(
        unit: &'static str,
        t_s: &[f64],
        error: &[f64],
        sigma: &[f64],
    ) -> Option<QuantitySummary> {
        let rows: Vec<usize> = (0..t_s.len())
            .filter(|&i| error[i].is_finite() && sigma[i].is_finite())
            .collect();
        let &last = rows.last()?;
        let (final_error, final_sigma) = (error[last], sigma[last]);
        let band = SETTLE_BAND * final_error.abs().max(final_sigma);
        let t: Vec<f64> = rows.iter().map(|&i| t_s[i]).collect();
        let settled = settled_since(&t, |k| {
            let i = rows[k];
            error[i].abs() < 3.0 * sigma[i] && (error[i] - final_error).abs() <= band
        });
        let after: Vec<usize> = rows.iter().copied().filter(|&i| t_s[i] >= 3600.0).collect();
        let inside = after
            .iter()
            .filter(|&&i| error[i].abs() <= 3.0 * sigma[i])
            .count();
        Some(QuantitySummary {
            unit,
            final_error,
            final_sigma,
            settled_after_h: settled.map(|t| t / 3600.0),
            within_3sigma_after_1h: inside as f64 / after.len().max(1) as f64,
        })
    }
}

/// Error and σ of one estimated quantity over the joined rows.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorSeries {
    pub name: String,
    pub unit: &'static str,
    pub error: Vec<f64>,
    pub sigma: Vec<f64>,
}

/// truth.csv and estimate.csv joined: the errors everything else is computed from.
#[derive(Debug, Clone, PartialEq)]
pub struct Joined {
    /// Seconds since the scenario epoch.
    pub t_s: Vec<f64>,
    /// Mode code of each row.
    pub mode: Vec<f64>,
    /// Heading error (estimate − truth, wrapped), arcmin; NaN without a heading.
    pub heading_error_arcmin: Vec<f64>,
    pub heading_sigma_arcmin: Vec<f64>,
    /// Coefficients, misalignment (arcmin) and C_ENH, in that order.
    pub estimates: Vec<ErrorSeries>,
    /// NIS of the update at each row (NaN where the file has none).
    pub nis: Vec<f64>,
    /// The heading of the row was degraded (HEADING_DEGRADED; false where the file has no
    /// such column).
    pub degraded: Vec<bool>,
    /// The triad was degraded and the IMU carried the heading (`degraded` = 2: VALID).
    pub carried: Vec<bool>,
    /// Roll and pitch errors against truth, arcsec, with their σ; empty for an estimate file
    /// without the vertical's columns (written before them: they end at `degraded`).
    pub vertical: Vec<ErrorSeries>,
}

/// Arcseconds per radian.
pub const ARCSEC_PER_RAD: f64 = ARCMIN_PER_RAD * 60.0;

/// Names and units of the estimated quantities (CSV columns); misalignment is scaled to arcmin.
pub fn quantities() -> Vec<(&'static str, &'static str, f64)> {
    let mut q: Vec<_> = COEFFICIENT_NAMES
        .iter()
        .map(|n| (*n, "deg/h", 1.0))
        .collect();
    q.extend(["delta1", "delta2", "delta3"].map(|n| (n, "arcmin", ARCMIN_PER_RAD)));
    q.extend(["c_e", "c_n", "c_h"].map(|n| (n, "deg/h", 1.0)));
    q
}

impl Joined {
    /// Joins the two tables on `t_s` and forms the errors.
    pub fn new(truth: &Table, estimate: &Table) -> Result<Joined, TableError> {
        Self::build(truth, estimate, true)
    }

    /// [`Joined::new`] for an estimate table of the heading only (`t_s`, `mode`,
    /// `heading_rad`, `heading_sigma_rad`, optionally `degraded`): the recorded attitude of
    /// `ssgc analyze --recording`. No estimates of the coefficients, δ and C_ENH.
    pub fn heading_only(truth: &Table, attitude: &Table) -> Result<Joined, TableError> {
        Self::build(truth, attitude, false)
    }

    fn build(truth: &Table, estimate: &Table, quantities: bool) -> Result<Joined, TableError> {
        let pairs = join_on_time(truth.column("t_s")?, estimate.column("t_s")?);
        let pick = |table: &Table, name: &str, right: bool| -> Result<Vec<f64>, TableError> {
            let column = table.column(name)?;
            Ok(pairs
                .iter()
                .map(|&(i, j)| column[if right { j } else { i }])
                .collect())
        };
        let true_heading = pick(truth, "heading_rad", false)?;
        let heading = pick(estimate, "heading_rad", true)?;
        let heading_error_arcmin = heading
            .iter()
            .zip(&true_heading)
            .map(|(e, t)| wrap_pi(e - t) * ARCMIN_PER_RAD)
            .collect();
        let heading_sigma_arcmin = pick(estimate, "heading_sigma_rad", true)?
            .iter()
            .map(|s| s * ARCMIN_PER_RAD)
            .collect();
        let mut estimates = Vec::new();
        let wanted = if quantities {
            self::quantities()
        } else {
            Vec::new()
        };
        for (name, unit, scale) in wanted {
            let truth_values = pick(truth, name, false)?;
            let values = pick(estimate, name, true)?;
            let sigma = pick(estimate, &format!("sigma_{name}"), true)?;
            estimates.push(ErrorSeries {
                name: name.to_owned(),
                unit,
                error: values
                    .iter()
                    .zip(&truth_values)
                    .map(|(e, t)| (e - t) * scale)
                    .collect(),
                sigma: sigma.iter().map(|s| s * scale).collect(),
            });
        }
        let nis = pick(estimate, "nis", true).unwrap_or_else(|_| vec![f64::NAN; pairs.len()]);
        let flag = pick(estimate, "degraded", true).unwrap_or_else(|_| vec![0.0; pairs.len()]);
        let degraded = flag.iter().map(|&x| x != 0.0 && x != 2.0).collect();
        let carried = flag.iter().map(|&x| x == 2.0).collect();
        let mut vertical = Vec::new();
        if quantities && estimate.column("roll_rad").is_ok() {
            for (name, column) in [("roll", "roll_rad"), ("pitch", "pitch_rad")] {
                let truth_values = pick(truth, column, false)?;
                let values = pick(estimate, column, true)?;
                let sigma = pick(estimate, &format!("sigma_{column}"), true)?;
                vertical.push(ErrorSeries {
                    name: name.to_owned(),
                    unit: "arcsec",
                    error: values
                        .iter()
                        .zip(&truth_values)
                        .map(|(e, t)| wrap_pi(e - t) * ARCSEC_PER_RAD)
                        .collect(),
                    sigma: sigma.iter().map(|s| s * ARCSEC_PER_RAD).collect(),
                });
            }
        }
        Ok(Joined {
            nis,
            degraded,
            carried,
            vertical,
            t_s: pick(truth, "t_s", false)?,
            mode: pick(estimate, "mode", true)?,
            heading_error_arcmin,
            heading_sigma_arcmin,
            estimates,
        })
    }

    /// Rows of the heading segment: correction mode if any row is, else every row; only rows
    /// with a heading.
    pub fn heading_segment(&self) -> (&'static str, Vec<usize>) {
        let has_heading = |i: &usize| self.heading_error_arcmin[*i].is_finite();
        let correction: Vec<usize> = (0..self.t_s.len())
            .filter(|&i| self.mode[i] == f64::from(MODE_CORRECTION))
            .filter(has_heading)
            .collect();
        if correction.is_empty() {
            (
                "whole run",
                (0..self.t_s.len()).filter(has_heading).collect(),
            )
        } else {
            ("correction", correction)
        }
    }

    /// The numbers of `summary.json`.
    pub fn summary(&self) -> Summary {
        let (segment, rows) = self.heading_segment();
        let take = |v: &[f64]| rows.iter().map(|&i| v[i]).collect::<Vec<_>>();
        let heading = HeadingSummary::compute(
            segment,
            &take(&self.t_s),
            &take(&self.heading_error_arcmin),
            &take(&self.heading_sigma_arcmin),
        );
        let valid: Vec<usize> = rows
            .iter()
            .copied()
            .filter(|&i| !self.degraded[i])
            .collect();
        let take_valid = |v: &[f64]| valid.iter().map(|&i| v[i]).collect::<Vec<_>>();
        let degraded_share = 1.0 - valid.len() as f64 / rows.len().max(1) as f64;
        // The same figures over the rows a user would take (degraded ones are not VALID).
        let heading_valid_only = (degraded_share > 0.0)
            .then(|| {
                HeadingSummary::compute(
                    segment,
                    &take_valid(&self.t_s),
                    &take_valid(&self.heading_error_arcmin),
                    &take_valid(&self.heading_sigma_arcmin),
                )
            })
            .flatten();
        let carried: Vec<usize> = rows.iter().copied().filter(|&i| self.carried[i]).collect();
        let heading_carried = CarriedSummary::compute(
            rows.len(),
            &carried,
            &self.heading_error_arcmin,
            &self.heading_sigma_arcmin,
        );
        let estimates = self
            .estimates
            .iter()
            .filter_map(|q| {
                QuantitySummary::compute(q.unit, &self.t_s, &q.error, &q.sigma)
                    .map(|s| (q.name.clone(), s))
            })
            .collect();
        let vertical = self
            .vertical
            .iter()
            .filter_map(|q| {
                QuantitySummary::compute(q.unit, &self.t_s, &q.error, &q.sigma)
                    .map(|s| (q.name.clone(), s))
            })
            .collect();
        let mean_nis = |mode: u32| {
            let v: Vec<f64> = (0..self.t_s.len())
                .filter(|&i| self.mode[i] == f64::from(mode) && self.t_s[i] >= 3600.0)
                .map(|i| self.nis[i])
                .filter(|x| x.is_finite())
                .collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        Summary {
            mean_nis_calibration: mean_nis(MODE_CALIBRATION),
            mean_nis_correction: mean_nis(MODE_CORRECTION),
            rows: self.t_s.len(),
            duration_h: self.t_s.last().map_or(0.0, |t| t / 3600.0),
            heading,
            heading_degraded_share: degraded_share,
            heading_valid_only,
            heading_carried,
            estimates,
            vertical,
        }
    }
}

/// Carried rows closer than this (rows: 10 min at 1 Hz) are one window (near its edges the
/// triad flickers in and out of its degraded state).
pub const WINDOW_GAP_ROWS: usize = 600;

/// The rows where the IMU carried the heading (docs/vertical.md §11), of the heading segment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CarriedSummary {
    /// Share of the heading segment's rows.
    pub share: f64,
    pub rows: usize,
    /// Runs of carried rows, gaps under [`WINDOW_GAP_ROWS`] rows bridged (the windows).
    pub windows: usize,
    /// Share of the carried rows with |error| ≤ 3σ.
    pub inside_3sigma: f64,
    /// max |error| / σ over the carried rows.
    pub max_error_over_sigma: f64,
    pub max_abs_error_arcmin: f64,
    pub rms_error_arcmin: f64,
    /// σ at the first and the last row of each window, arcmin.
    pub sigma_first_arcmin: Vec<f64>,
    pub sigma_last_arcmin: Vec<f64>,
}

impl CarriedSummary {
    /// Over `carried` (indices into `error`, `sigma`, in order) of `segment_rows` rows; `None`
    /// when there is none.
    pub fn compute(
        segment_rows: usize,
        carried: &[usize],
        error: &[f64],
        sigma: &[f64],
    ) -> Option<Self> {
        if carried.is_empty() {
            return None;
        }
        let (mut inside, mut max_ratio, mut max_err, mut sum2) = (0usize, 0f64, 0f64, 0f64);
        let (mut first, mut last) = (Vec::new(), Vec::new());
        for (k, &i) in carried.iter().enumerate() {
            let (e, s) = (error[i].abs(), sigma[i]);
            if e <= 3.0 * s {
                inside += 1;
            }
            max_ratio = max_ratio.max(e / s);
            max_err = max_err.max(e);
            sum2 += e * e;
            // A window: carried rows with gaps of less than WINDOW_GAP_ROWS rows.
            if k == 0 || carried[k - 1] + WINDOW_GAP_ROWS < i {
                first.push(s);
                if k > 0 {
                    last.push(sigma[carried[k - 1]]);
                }
            }
        }
        last.push(sigma[*carried.last()?]);
        let n = carried.len();
        Some(Self {
            share: n as f64 / segment_rows.max(1) as f64,
            rows: n,
            windows: first.len(),
            inside_3sigma: inside as f64 / n as f64,
            max_error_over_sigma: max_ratio,
            max_abs_error_arcmin: max_err,
            rms_error_arcmin: (sum2 / n as f64).sqrt(),
            sigma_first_arcmin: first,
            sigma_last_arcmin: last,
        })
    }
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Joined rows (measurement instants).
    pub rows: usize,
    /// Time of the last joined row, h since the epoch.
    pub duration_h: f64,
    pub heading: Option<HeadingSummary>,
    /// Share of the heading segment's rows whose heading was degraded.
    pub heading_degraded_share: f64,
    /// `heading` over the rows that were not degraded; absent when none was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub heading_valid_only: Option<HeadingSummary>,
    /// The rows where the IMU carried the heading; absent when none was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub heading_carried: Option<CarriedSummary>,
    pub estimates: BTreeMap<String, QuantitySummary>,
    /// Roll and pitch (arcsec) against truth; absent for an estimate file without them.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub vertical: BTreeMap<String, QuantitySummary>,
    /// Mean NIS after the first hour of the calibration rows (2 dof) and correction rows (1 dof).
    pub mean_nis_calibration: Option<f64>,
    pub mean_nis_correction: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn join_matches_equal_times_only() {
        let a = [0.0, 1.0, 2.0, 3.0];
        let b = [1.0000000001, 2.0, 2.5, 3.0, 4.0];
        assert_eq!(join_on_time(&a, &b), vec![(1, 0), (2, 1), (3, 3)]);
    }

    #[test]
    fn heading_errors_wrap_into_minus_pi_to_pi() {
        use std::f64::consts::PI;
        assert!((wrap_pi(2.0 * PI - 0.1) + 0.1).abs() < 1e-12);
        assert!((wrap_pi(-2.0 * PI + 0.1) - 0.1).abs() < 1e-12);
        // esg-model's one convention, [−π, π).
        assert_eq!(wrap_pi(-PI), -PI);
        assert_eq!(wrap_pi(PI), -PI);
    }

    #[test]
    fn trailing_mean_drops_old_samples() {
        let t: Vec<f64> = (0..10).map(f64::from).collect();
        let x: Vec<f64> = (0..10).map(f64::from).collect();
        let m = trailing_mean(&t, &x, 3.0);
        assert_eq!(m[0], 0.0);
        assert_eq!(m[2], 1.0);
        assert_eq!(m[9], 8.0); // (7 + 8 + 9) / 3
    }

    #[test]
    fn settled_needs_the_condition_to_hold_to_the_end() {
        let t = [0.0, 1.0, 2.0];
        assert_eq!(settled_since(&t, |_| true), Some(0.0));
        assert_eq!(settled_since(&t, |i| i != 2), None);
        assert_eq!(settled_since(&[], |_| true), None);
    }

    #[test]
    fn heading_transient_and_steady_state() {
        // 100′ decaying with a 1 h time constant for 10 h, sampled each minute.
        let t: Vec<f64> = (0..=600).map(|k| f64::from(k) * 60.0).collect();
        let e: Vec<f64> = t.iter().map(|t| 100.0 * (-t / 3600.0).exp()).collect();
        let s = vec![1.0; t.len()];
        let h = HeadingSummary::compute("correction", &t, &e, &s).unwrap();
        // The trailing mean lags: within 5′ a little after ln(20) h = 3.0 h.
        let t5 = h.within_5arcmin_after_h.unwrap();
        assert!(t5 > 3.0 && t5 < 3.2, "{t5}");
        let t2 = h.within_2arcmin_after_h.unwrap();
        assert!(t2 > 3.9 && t2 < 4.1, "{t2}");
        assert!(h.max_abs_last_40pct_arcmin < 0.3);
        assert_eq!(h.within_3sigma_last_40pct, 1.0);
        assert_eq!(h.segment_end_h, 10.0);
    }

    #[test]
    fn estimate_settles_inside_3_sigma_and_near_its_final_value() {
        let t: Vec<f64> = (0..100).map(|k| f64::from(k) * 3600.0).collect();
        let sigma: Vec<f64> = (0..100).map(|k| 1.0 / (1.0 + f64::from(k))).collect();
        let error: Vec<f64> = (0..100).map(|k| if k < 30 { 0.5 } else { 0.002 }).collect();
        let q = QuantitySummary::compute("deg/h", &t, &error, &sigma).unwrap();
        assert_eq!(q.final_error, 0.002);
        assert_eq!(q.settled_after_h, Some(30.0));
        let never = QuantitySummary::compute("deg/h", &t, &vec![1.0; 100], &sigma).unwrap();
        assert_eq!(never.settled_after_h, None);
    }

    #[test]
    fn joined_tables_give_errors_in_their_units() {
        let mut truth = String::from("t_s,heading_rad");
        let mut estimate = String::from("t_s,mode,heading_rad,heading_sigma_rad");
        for (name, _, _) in quantities() {
            truth += &format!(",{name}");
            estimate += &format!(",{name},sigma_{name}");
        }
        truth += "\n";
        estimate += "\n";
        for k in 0..3 {
            truth += &format!("{k},0.001");
            estimate += &format!("{k},correction,6.2,0.0003");
            for _ in quantities() {
                truth += ",0.5";
                estimate += ",0.5001,0.001";
            }
            truth += "\n";
            estimate += "\n";
        }
        let truth = Table::from_reader(truth.as_bytes(), "truth.csv").unwrap();
        let estimate = Table::from_reader(estimate.as_bytes(), "estimate.csv").unwrap();
        let joined = Joined::new(&truth, &estimate).unwrap();
        let expected = wrap_pi(6.2 - 0.001) * ARCMIN_PER_RAD;
        assert!((joined.heading_error_arcmin[0] - expected).abs() < 1e-9);
        assert!(expected < 0.0);
        let summary = joined.summary();
        assert_eq!(summary.heading.as_ref().unwrap().segment, "correction");
        let delta = &summary.estimates["delta1"];
        assert_eq!(delta.unit, "arcmin");
        assert!((delta.final_error - 1e-4 * ARCMIN_PER_RAD).abs() < 1e-9);
        assert_eq!(summary.estimates.len(), 18);
        // A file of the 48 columns before the vertical's: no roll and pitch, said by absence.
        assert!(joined.vertical.is_empty() && summary.vertical.is_empty());
    }

    #[test]
    fn roll_and_pitch_errors_against_truth_in_arcsec() {
        let mut truth = String::from("t_s,heading_rad,roll_rad,pitch_rad");
        let mut estimate = String::from(
            "t_s,mode,heading_rad,heading_sigma_rad,roll_rad,pitch_rad,sigma_roll_rad,sigma_pitch_rad",
        );
        for (name, _, _) in quantities() {
            truth += &format!(",{name}");
            estimate += &format!(",{name},sigma_{name}");
        }
        truth += "\n";
        estimate += "\n";
        let arcsec = 1.0 / ARCSEC_PER_RAD;
        for k in 0..4 {
            truth += &format!("{k},0.001,0.05,-0.02");
            let roll = 0.05 + 10.0 * arcsec;
            let pitch = -0.02 - 100.0 * arcsec;
            let s = 30.0 * arcsec;
            estimate += &format!("{k},2,0.001,0.0003,{roll},{pitch},{s},{s}");
            for _ in quantities() {
                truth += ",0.5";
                estimate += ",0.5,0.001";
            }
            truth += "\n";
            estimate += "\n";
        }
        let truth = Table::from_reader(truth.as_bytes(), "truth.csv").unwrap();
        let estimate = Table::from_reader(estimate.as_bytes(), "estimate.csv").unwrap();
        let joined = Joined::new(&truth, &estimate).unwrap();
        let names: Vec<&str> = joined.vertical.iter().map(|q| q.name.as_str()).collect();
        assert_eq!(names, ["roll", "pitch"]);
        assert!((joined.vertical[0].error[0] - 10.0).abs() < 1e-6);
        assert!((joined.vertical[1].error[3] + 100.0).abs() < 1e-6);
        assert!((joined.vertical[1].sigma[0] - 30.0).abs() < 1e-9);
        let summary = joined.summary();
        assert_eq!(summary.vertical["roll"].unit, "arcsec");
        assert!((summary.vertical["pitch"].final_error + 100.0).abs() < 1e-6);
    }
}
