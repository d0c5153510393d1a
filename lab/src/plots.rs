//! The experiment's figures (paper Fig. 3) as PNG files, drawn with plotters' bitmap backend.
//!
//! | file | shows |
//! |---|---|
//! | `fig3a.png` | error of k0 with ±3σ over the run |
//! | `fig3b.png` | error of k1N with ±3σ |
//! | `fig3c.png` | errors of δ1, δ2, δ3 with ±3σ (three panels) |
//! | `fig3d.png` | heading error, its 10-min mean and ±3σ over the whole correction segment |
//! | `fig3e.png` | the same 40–90 h into the segment (only if it lasts beyond 40 h) |
//!
//! Text uses DejaVu Sans embedded in the binary (crate `dejavu`) through plotters' `ab_glyph`
//! feature, so no system font, fontconfig or font-kit is needed at build or run time.
//! Long series are reduced to a min/max envelope of [`MAX_POINTS`] buckets, which keeps every
//! peak visible.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::analysis::{trailing_mean, Joined, MEAN_WINDOW_S};

/// Buckets of the envelope of one series.
pub const MAX_POINTS: usize = 2_000;
/// Font family name the plots use (registered by [`register_font`]).
pub(crate) const FONT: &str = "sans-serif";
const WIDTH: u32 = 1200;
const PANEL_HEIGHT: u32 = 360;

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw {}: {message}", path.display())]
pub struct PlotError {
    /// The PNG file.
    pub path: PathBuf,
    /// What plotters said.
    pub message: String,
}

impl crate::exit::Failure for PlotError {}

/// Points of a curve.
type Points = Vec<(f64, f64)>;

/// One panel: a curve and, optionally, its ±3σ band and a smoothed curve.
pub struct Panel<'a> {
    pub y_label: String,
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub three_sigma: Option<Vec<f64>>,
    /// A second curve over the same `x` (label, values), e.g. the 10-min mean.
    pub smoothed: Option<(&'static str, Vec<f64>)>,
    /// The y range covers the band too (else only the curves: a wide initial σ would flatten
    /// them).
    pub range_includes_band: bool,
}

/// Registers the embedded font once.
pub(crate) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_err()
        {
            tracing::warn!("the embedded DejaVu Sans font is invalid: plots have no text");
        }
    });
}

/// `(x, y)` reduced to the min and max of `max_points` equal buckets (finite values only).
pub fn envelope(x: &[f64], y: &[f64], max_points: usize) -> Vec<(f64, f64)> {
    let points: Vec<(f64, f64)> = x
        .iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .collect();
    if points.len() <= 2 * max_points {
        return points;
    }
    let per_bucket = points.len().div_ceil(max_points);
    points
        .chunks(per_bucket)
        .flat_map(|chunk| {
            let lo = chunk
                .iter()
                .copied()
                .fold(chunk[0], |m, p| if p.1 < m.1 { p } else { m });
            let hi = chunk
                .iter()
                .copied()
                .fold(chunk[0], |m, p| if p.1 > m.1 { p } else { m });
            if lo.0 <= hi.0 {
                [lo, hi]
            } else {
                [hi, lo]
            }
        })
        .collect()
}

fn bounds(series: &[&[(f64, f64)]]) -> Option<((f64, f64), (f64, f64))> {
    let all = series.iter().flat_map(|s| s.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in all {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if x0 > x1 {
        return None;
    }
    let pad = ((y1 - y0) * 0.05).max(1e-12);
    Some(((x0, x1.max(x0 + 1e-9)), (y0 - pad, y1 + pad)))
}

/// Draws `panels` stacked vertically into `path`.
pub fn draw_panels(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel],
) -> Result<(), PlotError> {
    register_font();
    let fail = |e: &dyn std::fmt::Display| PlotError {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let height = PANEL_HEIGHT * panels.len() as u32 + 50;
    let root = BitMapBackend::new(path, (WIDTH, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(&e))?;
    let root = root
        .titled(title, (FONT, 24).into_font())
        .map_err(|e| fail(&e))?;
    for (area, panel) in root.split_evenly((panels.len(), 1)).iter().zip(panels) {
        let curve = envelope(panel.x, panel.y, MAX_POINTS);
        let band: Option<(Points, Points)> = panel.three_sigma.as_ref().map(|s| {
            let minus: Vec<f64> = s.iter().map(|v| -v).collect();
            (
                envelope(panel.x, s, MAX_POINTS),
                envelope(panel.x, &minus, MAX_POINTS),
            )
        });
        let smoothed = panel
            .smoothed
            .as_ref()
            .map(|(label, y)| (*label, envelope(panel.x, y, MAX_POINTS)));
        let mut all: Vec<&[(f64, f64)]> = vec![&curve];
        if let (Some((up, down)), true) = (&band, panel.range_includes_band) {
            all.extend([up.as_slice(), down.as_slice()]);
        }
        let Some((xr, yr)) = bounds(&all) else {
            continue;
        };
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(90)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(|e| fail(&e))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(panel.y_label.as_str())
            .label_style((FONT, 15))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()
            .map_err(|e| fail(&e))?;
        if let Some((up, down)) = band {
            let grey = RGBColor(150, 150, 150);
            chart
                .draw_series(LineSeries::new(up, &grey))
                .map_err(|e| fail(&e))?
                .label("±3σ")
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], grey));
            chart
                .draw_series(LineSeries::new(down, &grey))
                .map_err(|e| fail(&e))?;
        }
        chart
            .draw_series(LineSeries::new(curve, &BLUE))
            .map_err(|e| fail(&e))?
            .label("error")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE));
        if let Some((label, points)) = smoothed {
            let style = RED.stroke_width(2);
            chart
                .draw_series(LineSeries::new(points, style))
                .map_err(|e| fail(&e))?
                .label(label)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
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

/// Writes fig3a … fig3e into `dir`; returns the files written.
pub fn draw_figures(joined: &Joined, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let t_h: Vec<f64> = joined.t_s.iter().map(|t| t / 3600.0).collect();
    let series = |name: &str| joined.estimates.iter().find(|q| q.name == name);
    let panel = |name: &str, label: &str| {
        series(name).map(|q| Panel {
            y_label: format!("{label} error, {}", q.unit),
            x: &t_h,
            y: &q.error,
            three_sigma: Some(q.sigma.iter().map(|s| 3.0 * s).collect()),
            smoothed: None,
            range_includes_band: true,
        })
    };
    let mut written = Vec::new();
    let mut draw = |file: &str, title: &str, x_label: &str, panels: Vec<Panel>| {
        if panels.is_empty() {
            return Ok(());
        }
        let path = dir.join(file);
        draw_panels(&path, title, x_label, &panels)?;
        written.push(path);
        Ok::<(), PlotError>(())
    };
    let run = "time since start, h";
    draw(
        "fig3a.png",
        "Fig. 3a: k0 estimate error",
        run,
        panel("k0", "k0").into_iter().collect(),
    )?;
    draw(
        "fig3b.png",
        "Fig. 3b: k1N estimate error",
        run,
        panel("k1N", "k1N").into_iter().collect(),
    )?;
    let deltas = [("delta1", "δ1"), ("delta2", "δ2"), ("delta3", "δ3")]
        .iter()
        .filter_map(|(n, l)| panel(n, l))
        .collect();
    draw(
        "fig3c.png",
        "Fig. 3c: misalignment estimate errors",
        run,
        deltas,
    )?;

    let (segment, rows) = joined.heading_segment();
    if let Some(&first) = rows.first() {
        let start_h = t_h[first];
        let x: Vec<f64> = rows.iter().map(|&i| t_h[i] - start_h).collect();
        let y: Vec<f64> = rows
            .iter()
            .map(|&i| joined.heading_error_arcmin[i])
            .collect();
        let s3: Vec<f64> = rows
            .iter()
            .map(|&i| 3.0 * joined.heading_sigma_arcmin[i])
            .collect();
        let x_label = format!("time since the start of {segment}, h");
        let t_s: Vec<f64> = x.iter().map(|h| h * 3600.0).collect();
        let mean = trailing_mean(&t_s, &y, MEAN_WINDOW_S);
        let heading_panel = |x, y, s3: &[f64], mean: &[f64]| Panel {
            y_label: "heading error, arcmin".to_owned(),
            x,
            y,
            three_sigma: Some(s3.to_vec()),
            smoothed: Some(("10-min mean", mean.to_vec())),
            range_includes_band: false,
        };
        let title = format!("Fig. 3d: heading error ({segment})");
        draw(
            "fig3d.png",
            &title,
            &x_label,
            vec![heading_panel(&x, &y, &s3, &mean)],
        )?;
        if x.last().is_some_and(|&end| end > 40.0) {
            let from = x.partition_point(|&t| t < 40.0);
            let to = x.partition_point(|&t| t <= 90.0);
            let title = format!("Fig. 3e: heading error 40–90 h ({segment})");
            let (x, y, s3, mean) = (&x[from..to], &y[from..to], &s3[from..to], &mean[from..to]);
            let panel = heading_panel(x, y, s3, mean);
            draw("fig3e.png", &title, &x_label, vec![panel])?;
        }
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_keeps_the_extremes() {
        let x: Vec<f64> = (0..10_000).map(f64::from).collect();
        let mut y = vec![0.0; 10_000];
        y[4321] = 7.0;
        y[9000] = -3.0;
        let e = envelope(&x, &y, 100);
        assert!(e.len() <= 200);
        assert!(e.contains(&(4321.0, 7.0)) && e.contains(&(9000.0, -3.0)));
        assert!(e.windows(2).all(|w| w[0].0 <= w[1].0));
        assert_eq!(
            envelope(&[0.0, 1.0], &[f64::NAN, 1.0], 10),
            vec![(1.0, 1.0)]
        );
    }

    #[test]
    fn a_panel_is_drawn_with_text() {
        let path = std::env::temp_dir().join(format!("ssgc-plot-test-{}.png", std::process::id()));
        let x: Vec<f64> = (0..500).map(|k| f64::from(k) / 10.0).collect();
        let y: Vec<f64> = x.iter().map(|t| (-t / 10.0).exp() * t.sin()).collect();
        let panels = [Panel {
            y_label: "k0 error, deg/h".to_owned(),
            x: &x,
            y: &y,
            three_sigma: Some(x.iter().map(|t| 3.0 * (-t / 20.0).exp()).collect()),
            smoothed: Some(("mean", vec![0.0; x.len()])),
            range_includes_band: false,
        }];
        draw_panels(&path, "test", "time, h", &panels).unwrap();
        let size = std::fs::metadata(&path).unwrap().len();
        assert!(size > 5_000, "{size} bytes");
        std::fs::remove_file(&path).unwrap();
    }
}
