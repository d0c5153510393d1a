//! The two figures of a Monte Carlo experiment (plotters' bitmap backend, the embedded font of
//! [`crate::plots`]):
//!
//! - `heading_runs.png`: the heading error of every run on the epoch grid with the ±3σ envelope
//!   of the mean filter σ; the whole run, and from the start of the evaluation on.
//! - `nees.png`: the average NEES of the heading, the full state and the informed subspace,
//!   each divided by its dof, against the 95 % band, on a log scale.

use std::path::Path;

use plotters::prelude::*;

use super::ensemble::{Band, Ensemble, EpochRow};
use crate::plots::{register_font, PlotError, FONT};

const WIDTH: u32 = 1200;
const PANEL_HEIGHT: u32 = 380;

fn failure(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> PlotError + '_ {
    move |e| PlotError {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Largest |y| over `series` (finite values), at least `floor`.
fn extent<'a>(series: impl Iterator<Item = &'a f64>, floor: f64) -> f64 {
    series
        .filter(|v| v.is_finite())
        .fold(floor, |m, v| m.max(v.abs()))
}

/// `heading_runs.png`.
pub fn heading_runs(
    ensemble: &Ensemble,
    rows: &[EpochRow],
    skip_h: f64,
    path: &Path,
) -> Result<(), PlotError> {
    register_font();
    let fail = failure(path);
    let t: Vec<f64> = rows.iter().map(|r| r.t_h).collect();
    let band: Vec<f64> = rows.iter().map(|r| 3.0 * r.heading_mean_sigma).collect();
    let skip = rows.iter().position(|r| r.t_h >= skip_h).unwrap_or(0);
    let root = BitMapBackend::new(path, (WIDTH, 2 * PANEL_HEIGHT + 50)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(&e))?;
    let title = format!(
        "Heading error of {} runs with the mean ±3σ",
        ensemble.heading_errors.len()
    );
    let root = root
        .titled(&title, (FONT, 24).into_font())
        .map_err(|e| fail(&e))?;
    let areas = root.split_evenly((2, 1));
    for (panel, area) in areas.iter().enumerate() {
        let from = if panel == 0 { 0 } else { skip };
        if from >= t.len() {
            continue;
        }
        let x0 = t[from];
        let x1 = t.last().copied().unwrap_or(x0).max(x0 + 1e-6);
        // The zoomed panel scales to the runs; the first also to the envelope.
        let runs_extent = extent(
            ensemble
                .heading_errors
                .iter()
                .flat_map(|e| e[from..].iter()),
            1e-3,
        );
        let y = if panel == 0 {
            runs_extent.max(extent(band[from..].iter(), 0.0))
        } else {
            runs_extent.max(extent(band[from..].iter(), 0.0).min(2.0 * runs_extent))
        } * 1.05;
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, -y..y)
            .map_err(|e| fail(&e))?;
        chart
            .configure_mesh()
            .x_desc("time since start, h")
            .y_desc("heading error, arcmin")
            .label_style((FONT, 15))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()
            .map_err(|e| fail(&e))?;
        for (k, errors) in ensemble.heading_errors.iter().enumerate() {
            let colour = Palette99::pick(k).mix(0.5);
            let points = t[from..]
                .iter()
                .zip(&errors[from..])
                .filter(|(_, e)| e.is_finite())
                .map(|(a, b)| (*a, b.clamp(-y, y)));
            chart
                .draw_series(LineSeries::new(points, colour))
                .map_err(|e| fail(&e))?;
        }
        let envelope = BLACK.stroke_width(2);
        for sign in [1.0, -1.0] {
            let points = t[from..]
                .iter()
                .zip(&band[from..])
                .filter(|(_, b)| b.is_finite())
                .map(|(a, b)| (*a, (sign * b).clamp(-y, y)));
            let series = chart
                .draw_series(LineSeries::new(points, envelope))
                .map_err(|e| fail(&e))?;
            if sign > 0.0 {
                series
                    .label("±3σ (mean filter σ)")
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], envelope));
            }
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
    root.present().map_err(|e| fail(&e))
}

/// `nees.png`.
pub fn nees(rows: &[EpochRow], skip_h: f64, path: &Path) -> Result<(), PlotError> {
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
    let root = BitMapBackend::new(path, (WIDTH, 3 * PANEL_HEIGHT + 50)).into_drawing_area();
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
            .build_cartesian_2d(first.0..last.0.max(first.0 + 1e-6), (y0..y1).log_scale())
            .map_err(|e| fail(&e))?;
        chart
            .configure_mesh()
            .x_desc("time since start, h")
            .y_desc(*label)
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
