//! The two figures of a Monte Carlo experiment (plotters' bitmap backend, the embedded font of
//! [`crate::plots`]):
//!
//! - `heading_runs.png`: the heading error of every run on the epoch grid with the ±3σ envelope
//!   of the mean filter σ, laid out as the experiment's figures: the transient on a log time
//!   axis, and the steady state over the last 40 % scaled to the envelope and every run in it
//!   (a run that has not converged sets the scale: it is never clipped).
//! - `nees.png`: the average NEES of the heading, the full state and the informed subspace,
//!   each divided by its dof, against the 95 % band, on a log scale.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use plotters::coord::types::RangedCoordf64;

use super::ensemble::{Band, Ensemble, EpochRow};
use crate::analysis::STEADY_FRACTION;
use crate::plots::{
    clip, log_ticks, log_time_label, register_font, render, steady_start, tick_label,
    transient_ranges, window_ranges, PlotError, Ranges, FONT, WIDTH as PAIR_WIDTH,
};

const WIDTH: u32 = 1200;
const PANEL_HEIGHT: u32 = 380;

fn failure(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> PlotError + '_ {
    move |e| PlotError {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// The legend entry of a line drawn in `style`.
fn legend_line(style: ShapeStyle) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style)
}

/// Draws every run and the ±3σ envelope cut to `y` onto `chart` (rows from `from`).
fn draw_runs<'a, DB: DrawingBackend + 'a, X: Ranged<ValueType = f64>>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, RangedCoordf64>>,
    (t, from): (&[f64], usize),
    errors: &[Vec<f64>],
    band: &[f64],
    r: Ranges,
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let y = r.y;
    chart
        .draw_series(LineSeries::new(
            [(r.x.0, 0.0), (r.x.1, 0.0)],
            BLACK.mix(0.6),
        ))
        .map_err(e)?;
    let points = |v: &[f64], sign: f64| -> Vec<(f64, f64)> {
        t[from..]
            .iter()
            .zip(&v[from..])
            .filter(|(a, b)| **a > 0.0 && b.is_finite())
            .map(|(a, b)| (*a, sign * b))
            .collect()
    };
    for (k, run) in errors.iter().enumerate() {
        let colour = Palette99::pick(k).mix(0.6);
        for piece in clip(&points(run, 1.0), y.0, y.1) {
            chart
                .draw_series(LineSeries::new(piece, colour))
                .map_err(e)?;
        }
    }
    let envelope = BLACK.stroke_width(2);
    let mut pieces = clip(&points(band, 1.0), y.0, y.1);
    pieces.extend(clip(&points(band, -1.0), y.0, y.1));
    if pieces.is_empty() {
        pieces.push(Vec::new());
    }
    for (k, piece) in pieces.into_iter().enumerate() {
        let drawn = chart
            .draw_series(LineSeries::new(piece, envelope))
            .map_err(e)?;
        if k == 0 {
            drawn
                .label("±3σ (mean filter σ)")
                .legend(legend_line(envelope));
        }
    }
    Ok(())
}

/// Share of the runs' finite errors from row `from` inside ±`band`, and their RMS.
fn window_stats(errors: &[Vec<f64>], band: &[f64], from: usize) -> (f64, f64) {
    let (mut n, mut inside, mut sq) = (0usize, 0usize, 0.0);
    for run in errors {
        for (e, b) in run[from..].iter().zip(&band[from..]) {
            if e.is_finite() {
                n += 1;
                inside += usize::from(e.abs() <= *b);
                sq += e * e;
            }
        }
    }
    (
        inside as f64 / n.max(1) as f64,
        (sq / n.max(1) as f64).sqrt(),
    )
}

/// `heading_runs.png`: the transient of every run on a log time axis (its evaluation start
/// `skip_h` marked) beside the last [`STEADY_FRACTION`] scaled to the envelope and every run
/// there, as the experiment's figures ([`crate::plots`]).
pub fn heading_runs(
    ensemble: &Ensemble,
    rows: &[EpochRow],
    skip_h: f64,
    path: &Path,
) -> Result<(), PlotError> {
    render(path, (PAIR_WIDTH, PANEL_HEIGHT + 50), |root| {
        draw_heading_runs(root, ensemble, rows, skip_h, path)
    })
}

fn draw_heading_runs(
    root: DrawingArea<BitMapBackend<'_>, Shift>,
    ensemble: &Ensemble,
    rows: &[EpochRow],
    skip_h: f64,
    path: &Path,
) -> Result<(), PlotError> {
    register_font();
    let fail = failure(path);
    let fail_text = |message: String| PlotError {
        path: path.to_path_buf(),
        message,
    };
    let t: Vec<f64> = rows.iter().map(|r| r.t_h).collect();
    let band: Vec<f64> = rows.iter().map(|r| 3.0 * r.heading_mean_sigma).collect();
    let runs: Vec<&[f64]> = ensemble
        .heading_errors
        .iter()
        .map(|e| &e[..t.len().min(e.len())])
        .collect();
    let errors: Vec<Vec<f64>> = runs.iter().map(|r| r.to_vec()).collect();
    root.fill(&WHITE).map_err(|e| fail(&e))?;
    let title = format!(
        "Heading error of {} runs with the mean ±3σ",
        ensemble.heading_errors.len()
    );
    let root = root
        .titled(&title, (FONT, 24).into_font())
        .map_err(|e| fail(&e))?;
    let areas = root.split_evenly((1, 2));
    if let Some(r) = transient_ranges(&t, &runs, Some(&band)) {
        let ticks = log_ticks(r.x);
        let mut chart = ChartBuilder::on(&areas[0])
            .caption("transient (log time)", (FONT, 17))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(
                (r.x.0..r.x.1).log_scale().with_key_points(ticks),
                r.y.0..r.y.1,
            )
            .map_err(|e| fail(&e))?;
        chart
            .configure_mesh()
            .x_desc("time since start (log scale)")
            .y_desc("heading error, arcmin")
            .x_label_formatter(&log_time_label)
            .y_label_formatter(&|v| tick_label(v, r.y.1 - r.y.0))
            .label_style((FONT, 15))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()
            .map_err(|e| fail(&e))?;
        draw_runs(&mut chart, (&t, 0), &errors, &band, r).map_err(fail_text)?;
        if (r.x.0..=r.x.1).contains(&skip_h) {
            let style = RED.stroke_width(1);
            chart
                .draw_series(LineSeries::new([(skip_h, r.y.0), (skip_h, r.y.1)], style))
                .map_err(|e| fail(&e))?
                .label("evaluation start")
                .legend(legend_line(style));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 15))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| fail(&e))?;
    }
    let from = steady_start(&t);
    if let Some(r) = window_ranges(&t, from, &runs, Some(&band)) {
        let (inside, rms) = window_stats(&errors, &band, from);
        let caption = format!(
            "steady state, last {:.0} %: RMS {rms:.3} arcmin, {:.1} % inside ±3σ",
            100.0 * STEADY_FRACTION,
            100.0 * inside
        );
        let mut chart = ChartBuilder::on(&areas[1])
            .caption(caption, (FONT, 17))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(r.x.0..r.x.1, r.y.0..r.y.1)
            .map_err(|e| fail(&e))?;
        chart
            .configure_mesh()
            .x_desc("time since start, h")
            .y_desc("heading error, arcmin")
            .y_label_formatter(&|v| tick_label(v, r.y.1 - r.y.0))
            .label_style((FONT, 15))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()
            .map_err(|e| fail(&e))?;
        draw_runs(&mut chart, (&t, from), &errors, &band, r).map_err(fail_text)?;
    }
    root.present().map_err(|e| fail(&e))
}

/// Ticks 1, 2, 5 × 10^k within [y0, y1] (a log axis of positive values), finer when that gives
/// fewer than three.
fn log_value_ticks(y0: f64, y1: f64) -> Vec<f64> {
    let within = |mantissas: &[f64]| -> Vec<f64> {
        (-6..=6)
            .flat_map(|k| mantissas.iter().map(move |m| m * 10f64.powi(k)))
            .filter(|v| (y0..=y1).contains(v))
            .collect()
    };
    let coarse = within(&[1.0, 2.0, 5.0]);
    if coarse.len() >= 3 {
        return coarse;
    }
    within(&[1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
}

/// A tick label of a log axis: four decimals at most, trailing zeros dropped.
fn log_value_label(v: &f64) -> String {
    let text = format!("{v:.4}");
    text.trim_end_matches('0').trim_end_matches('.').to_owned()
}

/// `nees.png`.
pub fn nees(rows: &[EpochRow], skip_h: f64, path: &Path) -> Result<(), PlotError> {
    render(path, (WIDTH, 3 * PANEL_HEIGHT + 50), |root| {
        draw_nees(root, rows, skip_h, path)
    })
}

fn draw_nees(
    root: DrawingArea<BitMapBackend<'_>, Shift>,
    rows: &[EpochRow],
    skip_h: f64,
    path: &Path,
) -> Result<(), PlotError> {
    register_font();
    let fail = failure(path);
    type Pick = fn(&EpochRow) -> (Band, f64);
    let panels: [(&str, Pick); 3] = [
        ("heading NEES", |r| (r.heading_nees, 1.0)),
        ("full-state NEES / dof", |r| (r.full_nees, r.full_dof)),
        ("informed-subspace NEES / dof", |r| {
            (r.informed_nees, r.informed_dof)
        }),
    ];
    root.fill(&WHITE).map_err(|e| fail(&e))?;
    let runs = rows.first().map_or(0, |r| r.runs);
    let title = format!("Average NEES of {runs} runs and its 95 % band (per dof)");
    let root = root
        .titled(&title, (FONT, 24).into_font())
        .map_err(|e| fail(&e))?;
    for ((label, pick), area) in panels.iter().zip(root.split_evenly((3, 1)).iter()) {
        let series: Vec<(f64, f64, f64, f64)> = rows
            .iter()
            .filter(|r| r.t_h >= skip_h)
            .filter_map(|r| {
                let (b, dof) = pick(r);
                b.value
                    .is_finite()
                    .then(|| (r.t_h, b.value / dof, b.lower / dof, b.upper / dof))
            })
            .collect();
        let (Some(first), Some(last)) = (series.first(), series.last()) else {
            continue;
        };
        // Log scale: a NEES far outside its band stays on the chart.
        let finite = |v: &f64| v.is_finite() && *v > 0.0;
        let values = series.iter().flat_map(|s| [s.1, s.2, s.3]).filter(finite);
        let (lo, hi) = values.fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
        let (y0, y1) = ((lo * 0.8).max(1e-4), (hi * 1.25).min(1e6).max(lo * 2.0));
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(
                first.0..last.0.max(first.0 + 1e-6),
                (y0..y1)
                    .log_scale()
                    .with_key_points(log_value_ticks(y0, y1)),
            )
            .map_err(|e| fail(&e))?;
        chart
            .configure_mesh()
            .x_desc("time since start, h")
            .y_desc(*label)
            .y_label_formatter(&log_value_label)
            .label_style((FONT, 15))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()
            .map_err(|e| fail(&e))?;
        chart
            .draw_series(LineSeries::new(
                series.iter().map(|s| (s.0, s.1.clamp(y0, y1))),
                &BLUE,
            ))
            .map_err(|e| fail(&e))?
            .label("average NEES")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE));
        let grey = RGBColor(120, 120, 120).stroke_width(2);
        chart
            .draw_series(LineSeries::new(series.iter().map(|s| (s.0, s.2)), grey))
            .map_err(|e| fail(&e))?
            .label("95 % band")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], grey));
        chart
            .draw_series(LineSeries::new(series.iter().map(|s| (s.0, s.3)), grey))
            .map_err(|e| fail(&e))?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 15))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| fail(&e))?;
    }
    root.present().map_err(|e| fail(&e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_value_ticks_are_one_two_five() {
        assert_eq!(log_value_ticks(0.3, 3.0), [0.5, 1.0, 2.0]);
        let fine: Vec<String> = log_value_ticks(0.55, 1.6)
            .iter()
            .map(log_value_label)
            .collect();
        assert_eq!(fine, ["0.6", "0.7", "0.8", "0.9", "1", "1.5"]);
        assert_eq!(log_value_label(&20.0), "20");
    }
}
