//! The experiment's figures (paper Fig. 3) as PNG files, drawn with plotters' bitmap backend.
//!
//! | file | shows |
//! |---|---|
//! | `fig3a.png` | error of k0 with ±3σ |
//! | `fig3b.png` | error of k1N with ±3σ |
//! | `fig3c.png` | errors of δ1, δ2, δ3 with ±3σ (one row each) |
//! | `fig3d.png` | heading error, its 10-min mean and ±3σ over the heading segment |
//! | `fig3e.png` | the 10-min mean alone 40–90 h into the segment (only if it lasts beyond 40 h) |
//! | `vertical.png` | roll and pitch errors against truth with ±3σ, arcsec (one row each; only from an estimate file with the vertical's columns) |
//!
//! Every row has two panels side by side. Left, the **transient** on a log time axis from the
//! first row after the start to the end (seconds, minutes and hours each get their share), the
//! y range covering the curves and the ±3σ band up to twice their extent (the band is cut where
//! it leaves the panel). Right, the **steady state** over the last
//! [`STEADY_FRACTION`](crate::analysis::STEADY_FRACTION) of the time span (the window of the
//! summary's RMS), the y range symmetric about 0 and set by the band and the errors in that
//! window, so that an error outside 3σ is still drawn; its caption gives the RMS and the share
//! inside ±3σ there. `fig3e` stays because the per-sample noise (±3′) hides the 10-min mean
//! (≈ 0.05′) at the scale of `fig3d`; it is the paper's window, scaled to the mean.
//!
//! Text uses DejaVu Sans embedded in the binary (crate `dejavu`) through plotters' `ab_glyph`
//! feature, so no system font, fontconfig or font-kit is needed at build or run time.
//! Long series are reduced to a min/max envelope of [`MAX_POINTS`] buckets (equal in log time on
//! the transient panel), which keeps every peak visible.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::analysis::{rms, trailing_mean, Joined, MEAN_WINDOW_S, STEADY_FRACTION};

/// Buckets of the envelope of one series.
pub const MAX_POINTS: usize = 2_000;
/// Font family name the plots use (registered by [`register_font`]).
pub(crate) const FONT: &str = "sans-serif";
/// Width of a figure; each of its two panels takes half.
pub(crate) const WIDTH: u32 = 1600;
const PANEL_HEIGHT: u32 = 380;
/// How far the transient's y range follows the ±3σ band: this many times the curves' extent.
pub const TRANSIENT_BAND_REACH: f64 = 2.0;
/// Candidate ticks of a log time axis, h: 1 s, 10 s, 1 min, 10 min, 1 h, 10 h, 100 h, 1000 h.
const LOG_TICKS_H: [f64; 8] = [
    1.0 / 3600.0,
    10.0 / 3600.0,
    1.0 / 60.0,
    1.0 / 6.0,
    1.0,
    10.0,
    100.0,
    1000.0,
];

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
pub type Points = Vec<(f64, f64)>;

/// One row of a figure: a curve and, optionally, its ±3σ band and a smoothed curve, over time
/// in hours.
pub struct Panel<'a> {
    /// Quantity and unit, e.g. `δ1 error, arcmin`.
    pub y_label: String,
    /// Unit for the captions.
    pub unit: &'static str,
    /// Legend of the curve, e.g. `error`.
    pub label: &'static str,
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub three_sigma: Option<Vec<f64>>,
    /// A second curve over the same `x` (label, values), e.g. the 10-min mean.
    pub smoothed: Option<(&'static str, Vec<f64>)>,
}

/// The x and y ranges of one chart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranges {
    pub x: (f64, f64),
    pub y: (f64, f64),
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

/// The lowest and the highest point of `chunk`, in time order (one point if they coincide).
fn extremes(chunk: &[(f64, f64)]) -> impl Iterator<Item = (f64, f64)> {
    let lo = chunk
        .iter()
        .copied()
        .fold(chunk[0], |m, p| if p.1 < m.1 { p } else { m });
    let hi = chunk
        .iter()
        .copied()
        .fold(chunk[0], |m, p| if p.1 > m.1 { p } else { m });
    let pair = if lo.0 <= hi.0 { [lo, hi] } else { [hi, lo] };
    pair.into_iter().take(if lo == hi { 1 } else { 2 })
}

/// The finite points of `(x, y)`, with one `(x, NaN)` where a run of non-finite y between
/// finite ones was left out: the curve is broken there, not joined across.
fn finite_points(x: &[f64], y: &[f64]) -> Points {
    let mut out: Points = Vec::with_capacity(x.len());
    let mut gap = false;
    for (&a, &b) in x.iter().zip(y) {
        if !a.is_finite() {
            continue;
        }
        if b.is_finite() {
            if gap && !out.is_empty() {
                out.push((a, f64::NAN));
            }
            gap = false;
            out.push((a, b));
        } else {
            gap = true;
        }
    }
    out
}

/// `points` reduced piece by piece (between the gap markers of [`finite_points`]), each to
/// its share of `max_points`.
fn reduce_pieces(
    points: Points,
    max_points: usize,
    reduce: impl Fn(&[(f64, f64)], usize) -> Points,
) -> Points {
    if points.len() <= 2 * max_points {
        return points;
    }
    let total = points.len();
    let mut out = Vec::with_capacity(2 * max_points + 16);
    for piece in points.split(|p| p.1.is_nan()) {
        if piece.is_empty() {
            continue;
        }
        if !out.is_empty() {
            out.push((piece[0].0, f64::NAN));
        }
        let share = (max_points * piece.len()).div_ceil(total).max(1);
        out.extend(reduce(piece, share));
    }
    out
}

/// `(x, y)` reduced to the min and max of `max_points` equal buckets (finite values only).
pub fn envelope(x: &[f64], y: &[f64], max_points: usize) -> Points {
    reduce_pieces(finite_points(x, y), max_points, |piece, n| {
        if piece.len() <= 2 * n {
            return piece.to_vec();
        }
        let per_bucket = piece.len().div_ceil(n);
        piece.chunks(per_bucket).flat_map(extremes).collect()
    })
}

/// As [`envelope`] for a log time axis: buckets of equal width in ln x, rows with x ≤ 0 left
/// out, so that the first seconds keep every row while the hours are reduced.
pub fn envelope_log(x: &[f64], y: &[f64], max_points: usize) -> Points {
    let points: Points = finite_points(x, y)
        .into_iter()
        .filter(|p| p.0 > 0.0)
        .collect();
    let (Some(first), Some(last)) = (points.first(), points.last()) else {
        return points;
    };
    if points.len() <= 2 * max_points || last.0 <= first.0 {
        return points;
    }
    let (l0, width) = (
        first.0.ln(),
        (last.0.ln() - first.0.ln()) / max_points as f64,
    );
    let bucket = |p: &(f64, f64)| (((p.0.ln() - l0) / width) as usize).min(max_points - 1);
    // A gap marker is a bucket of its own, so that the break survives the reduction.
    points
        .chunk_by(|a, b| bucket(a) == bucket(b) && a.1.is_nan() == b.1.is_nan())
        .flat_map(|chunk| -> Points {
            if chunk[0].1.is_nan() {
                vec![chunk[0]]
            } else {
                extremes(chunk).collect()
            }
        })
        .collect()
}

/// `points` cut to the pieces inside y0 ≤ y ≤ y1, ends interpolated at the limits.
pub fn clip(points: &[(f64, f64)], y0: f64, y1: f64) -> Vec<Points> {
    let inside = |p: &(f64, f64)| (y0..=y1).contains(&p.1);
    let mut pieces: Vec<Points> = Vec::new();
    let mut current: Points = Vec::new();
    if let Some(p) = points.first().filter(|p| inside(p)) {
        current.push(*p);
    }
    for w in points.windows(2) {
        let (p, q) = (w[0], w[1]);
        if p.1.is_nan() || q.1.is_nan() {
            // A gap marker: the curve breaks here.
            if !current.is_empty() {
                pieces.push(std::mem::take(&mut current));
            }
            if inside(&q) {
                current.push(q);
            }
            continue;
        }
        let dy = q.1 - p.1;
        // Parameters of the segment p + s (q − p) where it is inside, s in [0, 1].
        let (mut s0, mut s1) = (0.0_f64, 1.0_f64);
        if dy == 0.0 {
            if !inside(&p) {
                (s0, s1) = (1.0, 0.0);
            }
        } else {
            let (a, b) = ((y0 - p.1) / dy, (y1 - p.1) / dy);
            let (a, b) = if a <= b { (a, b) } else { (b, a) };
            (s0, s1) = (s0.max(a), s1.min(b));
        }
        if s0 > s1 {
            if !current.is_empty() {
                pieces.push(std::mem::take(&mut current));
            }
            continue;
        }
        let at = |s: f64| (p.0 + s * (q.0 - p.0), p.1 + s * dy);
        if current.is_empty() {
            current.push(if s0 == 0.0 { p } else { at(s0) });
        }
        current.push(if s1 == 1.0 { q } else { at(s1) });
        if s1 < 1.0 {
            pieces.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        pieces.push(current);
    }
    pieces
}

/// Smallest and largest finite value of `series` at `rows`.
fn span(series: &[&[f64]], rows: impl Iterator<Item = usize> + Clone) -> Option<(f64, f64)> {
    let (lo, hi) = series
        .iter()
        .flat_map(|s| rows.clone().filter_map(|i| s.get(i).copied()))
        .filter(|v| v.is_finite())
        .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)));
    (lo <= hi).then_some((lo, hi))
}

/// The transient panel's ranges: x from the first positive time to the last (a log axis); y
/// covering `curves` there, and the ±3σ band up to [`TRANSIENT_BAND_REACH`] × their largest
/// |value|, padded by 5 %.
pub fn transient_ranges(
    x: &[f64],
    curves: &[&[f64]],
    three_sigma: Option<&[f64]>,
) -> Option<Ranges> {
    let rows: Vec<usize> = (0..x.len())
        .filter(|&i| x[i] > 0.0 && x[i].is_finite())
        .collect();
    let (&first, &last) = (rows.first()?, rows.last()?);
    let (mut lo, mut hi) = span(curves, rows.iter().copied())?;
    if let Some((_, band)) = three_sigma.and_then(|s| span(&[s], rows.iter().copied())) {
        let band = band.min(TRANSIENT_BAND_REACH * lo.abs().max(hi.abs()));
        (lo, hi) = (lo.min(-band), hi.max(band));
    }
    let pad = ((hi - lo) * 0.05)
        .max(hi.abs().max(lo.abs()) * 1e-3)
        .max(1e-12);
    Some(Ranges {
        x: (x[first], x[last].max(x[first] * (1.0 + 1e-9))),
        y: (lo - pad, hi + pad),
    })
}

/// First row of the steady-state window: the last [`STEADY_FRACTION`] of the span of `x`.
pub fn steady_start(x: &[f64]) -> usize {
    match (x.first(), x.last()) {
        (Some(&a), Some(&b)) => x.partition_point(|&t| t < a + (1.0 - STEADY_FRACTION) * (b - a)),
        _ => 0,
    }
}

/// The ranges of a window from row `from` to the end: x over it, y symmetric about 0 and
/// covering both the ±3σ band and every |value| of `curves` in it (5 % margin).
pub fn window_ranges(
    x: &[f64],
    from: usize,
    curves: &[&[f64]],
    three_sigma: Option<&[f64]>,
) -> Option<Ranges> {
    let (&x0, &x1) = (x.get(from)?, x.last()?);
    let mut all: Vec<&[f64]> = curves.to_vec();
    all.extend(three_sigma);
    let (lo, hi) = span(&all, from..x.len())?;
    let reach = (lo.abs().max(hi.abs()) * 1.05).max(1e-12);
    Some(Ranges {
        x: (x0, x1.max(x0 + 1e-9)),
        y: (-reach, reach),
    })
}

/// The steady-state panel's ranges: [`window_ranges`] from [`steady_start`].
pub fn steady_ranges(x: &[f64], curves: &[&[f64]], three_sigma: Option<&[f64]>) -> Option<Ranges> {
    window_ranges(x, steady_start(x), curves, three_sigma)
}

/// A tick label of a linear axis spanning `range`: as many decimals as a tenth of the range
/// needs, and no "-0".
pub fn tick_label(v: &f64, range: f64) -> String {
    let decimals = (-(range.abs() / 10.0).log10()).ceil().clamp(0.0, 9.0) as usize;
    let text = format!("{v:.decimals$}");
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        "0".to_owned()
    } else {
        text
    }
}

/// The ticks of [`LOG_TICKS_H`] within `x` (h; a relative 1e-9 beyond its ends counts, as the
/// first row on a 1-min grid is 1/60 h up to rounding).
pub(crate) fn log_ticks(x: (f64, f64)) -> Vec<f64> {
    LOG_TICKS_H
        .iter()
        .copied()
        .filter(|t| *t >= x.0 * (1.0 - 1e-9) && *t <= x.1 * (1.0 + 1e-9))
        .collect()
}

/// A tick label of a log time axis given in hours.
pub(crate) fn log_time_label(h: &f64) -> String {
    let s = h * 3600.0;
    if s < 59.5 {
        format!("{s:.0} s")
    } else if s < 3599.0 {
        format!("{:.0} min", s / 60.0)
    } else {
        format!("{h:.0} h")
    }
}

fn legend_line(colour: ShapeStyle) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour)
}

/// The curves of one chart in its data coordinates.
struct Curves {
    label: &'static str,
    error: Points,
    band: Option<(Points, Points)>,
    smoothed: Option<(&'static str, Points)>,
}

impl Curves {
    fn of(panel: &Panel, from: usize, reduce: fn(&[f64], &[f64], usize) -> Points) -> Curves {
        let x = &panel.x[from..];
        let band = panel.three_sigma.as_ref().map(|s| {
            let minus: Vec<f64> = s[from..].iter().map(|v| -v).collect();
            (
                reduce(x, &s[from..], MAX_POINTS),
                reduce(x, &minus, MAX_POINTS),
            )
        });
        Curves {
            label: panel.label,
            error: reduce(x, &panel.y[from..], MAX_POINTS),
            band,
            smoothed: panel
                .smoothed
                .as_ref()
                .map(|(label, y)| (*label, reduce(x, &y[from..], MAX_POINTS))),
        }
    }
}

/// Draws `curves` cut to `y` onto `chart` with the zero line, and the legend if asked (every
/// curve in it, also one that is off the panel).
fn draw_curves<'a, DB: DrawingBackend + 'a, X: Ranged<ValueType = f64>>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, RangedCoordf64>>,
    curves: Curves,
    x: (f64, f64),
    y: (f64, f64),
    legend: bool,
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    chart
        .draw_series(LineSeries::new([(x.0, 0.0), (x.1, 0.0)], BLACK.mix(0.6)))
        .map_err(e)?;
    // At least one (maybe empty) piece per curve, which carries its legend entry.
    let pieces = |points: &Points| {
        let mut p = clip(points, y.0, y.1);
        if p.is_empty() {
            p.push(Vec::new());
        }
        p
    };
    let blue: ShapeStyle = BLUE.into();
    for (k, piece) in pieces(&curves.error).into_iter().enumerate() {
        let drawn = chart.draw_series(LineSeries::new(piece, blue)).map_err(e)?;
        if k == 0 {
            drawn.label(curves.label).legend(legend_line(blue));
        }
    }
    if let Some((up, down)) = &curves.band {
        let grey: ShapeStyle = RGBColor(100, 100, 100).stroke_width(2);
        for (k, piece) in pieces(up).into_iter().chain(pieces(down)).enumerate() {
            let drawn = chart.draw_series(LineSeries::new(piece, grey)).map_err(e)?;
            if k == 0 {
                drawn.label("±3σ").legend(legend_line(grey));
            }
        }
    }
    if let Some((label, points)) = &curves.smoothed {
        let red = RED.stroke_width(2);
        for (k, piece) in pieces(points).into_iter().enumerate() {
            let drawn = chart.draw_series(LineSeries::new(piece, red)).map_err(e)?;
            if k == 0 {
                drawn.label(*label).legend(legend_line(red));
            }
        }
    }
    if !legend {
        return Ok(());
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 15))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(e)
}

/// RMS of the finite values of `y` from row `from`, and the share of them inside ±`three_sigma`.
fn window_stats(panel: &Panel, from: usize) -> (f64, Option<f64>) {
    let rows: Vec<usize> = (from..panel.y.len())
        .filter(|&i| panel.y[i].is_finite())
        .collect();
    let values: Vec<f64> = rows.iter().map(|&i| panel.y[i]).collect();
    let inside = panel.three_sigma.as_ref().map(|s| {
        let n = rows.iter().filter(|&&i| panel.y[i].abs() <= s[i]).count();
        n as f64 / rows.len().max(1) as f64
    });
    (rms(&values), inside)
}

/// The transient of `panel` on a log time axis into `area`.
fn draw_transient<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    x_label: &str,
) -> Result<(), String> {
    let mut curves: Vec<&[f64]> = vec![panel.y];
    curves.extend(panel.smoothed.as_ref().map(|(_, y)| y.as_slice()));
    let Some(r) = transient_ranges(panel.x, &curves, panel.three_sigma.as_deref()) else {
        return Ok(());
    };
    let ticks = log_ticks(r.x);
    let shown = (0..panel.x.len()).filter(|&i| panel.x[i] > 0.0);
    let band_max = panel
        .three_sigma
        .as_ref()
        .and_then(|s| span(&[s], shown))
        .map(|(_, hi)| hi);
    let mut caption = "transient (log time)".to_owned();
    if let Some(b) = band_max.filter(|b| *b > r.y.1) {
        caption += &format!(", ±3σ (up to {} {}) cut", tick_label(&b, b), panel.unit);
    }
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 17))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d(
            (r.x.0..r.x.1).log_scale().with_key_points(ticks),
            r.y.0..r.y.1,
        )
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(format!("{x_label} (log scale)"))
        .y_desc(panel.y_label.as_str())
        .x_label_formatter(&log_time_label)
        .y_label_formatter(&|v| tick_label(v, r.y.1 - r.y.0))
        .label_style((FONT, 15))
        .light_line_style(RGBColor(238, 238, 238))
        .draw()
        .map_err(|e| e.to_string())?;
    draw_curves(
        &mut chart,
        Curves::of(panel, 0, envelope_log),
        r.x,
        r.y,
        true,
    )
}

/// `panel` from row `from` on a linear time axis into `area`, scaled by [`window_ranges`].
fn draw_window<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    (from, caption): (usize, &str),
    x_label: &str,
    legend: bool,
) -> Result<(), String> {
    let mut curves: Vec<&[f64]> = vec![panel.y];
    curves.extend(panel.smoothed.as_ref().map(|(_, y)| y.as_slice()));
    let Some(r) = window_ranges(panel.x, from, &curves, panel.three_sigma.as_deref()) else {
        return Ok(());
    };
    let (rms, inside) = window_stats(panel, from);
    let mut caption = format!("{caption}: RMS {rms:.3} {}", panel.unit);
    if let Some(share) = inside {
        caption += &format!(", {:.1} % inside ±3σ", 100.0 * share);
    }
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 17))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d(r.x.0..r.x.1, r.y.0..r.y.1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(format!("{x_label}, h"))
        .y_desc(panel.y_label.as_str())
        .y_label_formatter(&|v| tick_label(v, r.y.1 - r.y.0))
        .label_style((FONT, 15))
        .light_line_style(RGBColor(238, 238, 238))
        .draw()
        .map_err(|e| e.to_string())?;
    draw_curves(
        &mut chart,
        Curves::of(panel, from, envelope),
        r.x,
        r.y,
        legend,
    )
}

fn figure<'a>(
    root: DrawingArea<BitMapBackend<'a>, Shift>,
    path: &Path,
    title: &str,
) -> Result<DrawingArea<BitMapBackend<'a>, Shift>, PlotError> {
    register_font();
    let fail = |e: &dyn std::fmt::Display| PlotError {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    root.fill(&WHITE).map_err(|e| fail(&e))?;
    root.titled(title, (FONT, 24).into_font())
        .map_err(|e| fail(&e))
}

/// Draws a figure of `size` pixels with `draw` in memory and writes it to `path` as PNG.
pub(crate) fn render(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), PlotError>,
) -> Result<(), PlotError> {
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    draw(BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area())?;
    write_png(path, size, &rgb)
}

/// Writes 8-bit RGB pixels to `path` as PNG, fast deflate, every row filtered by `Paeth`:
/// the bitmap backend's own writer tries all five filters on each row, which takes longer and
/// gives files only 5–15 % smaller on these figures.
fn write_png(path: &Path, (w, h): (u32, u32), rgb: &[u8]) -> Result<(), PlotError> {
    let fail = |e: &dyn std::fmt::Display| PlotError {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Fast);
    encoder.set_filter(png::FilterType::Paeth);
    encoder.set_adaptive_filter(png::AdaptiveFilterType::NonAdaptive);
    let mut writer = encoder.write_header().map_err(|e| fail(&e))?;
    writer.write_image_data(rgb).map_err(|e| fail(&e))?;
    writer.finish().map_err(|e| fail(&e))?;
    std::fs::write(path, bytes).map_err(|e| fail(&e))
}

/// Draws `panels` one row each into `path`: the transient on the left, the steady state over
/// the last [`STEADY_FRACTION`] on the right. `x_label` names the time axis (hours).
pub fn draw_panels(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel],
) -> Result<(), PlotError> {
    let fail = |message: String| PlotError {
        path: path.to_path_buf(),
        message,
    };
    let steady = format!("steady state, last {:.0} %", 100.0 * STEADY_FRACTION);
    let height = PANEL_HEIGHT * panels.len() as u32 + 50;
    render(path, (WIDTH, height), |root| {
        let root = figure(root, path, title)?;
        let areas = root.split_evenly((panels.len(), 2));
        for (pair, panel) in areas.chunks(2).zip(panels) {
            draw_transient(&pair[0], panel, x_label).map_err(fail)?;
            // One legend per row, in the transient panel: the band fills the steady one's
            // corners.
            let window = (steady_start(panel.x), steady.as_str());
            draw_window(&pair[1], panel, window, x_label, false).map_err(fail)?;
        }
        root.present().map_err(|e| fail(e.to_string()))
    })
}

/// Draws `panel` alone over its whole time span on a linear axis into `path`.
pub fn draw_single(
    path: &Path,
    title: &str,
    caption: &str,
    x_label: &str,
    panel: &Panel,
) -> Result<(), PlotError> {
    let fail = |message: String| PlotError {
        path: path.to_path_buf(),
        message,
    };
    render(path, (WIDTH, PANEL_HEIGHT + 50), |root| {
        let root = figure(root, path, title)?;
        draw_window(&root, panel, (0, caption), x_label, false).map_err(fail)?;
        root.present().map_err(|e| fail(e.to_string()))
    })
}

/// Writes fig3a … fig3e into `dir`; returns the files written.
pub fn draw_figures(joined: &Joined, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let t_h: Vec<f64> = joined.t_s.iter().map(|t| t / 3600.0).collect();
    let series = |name: &str| joined.estimates.iter().find(|q| q.name == name);
    let panel = |name: &str, label: &str| {
        series(name).map(|q| Panel {
            y_label: format!("{label} error, {}", q.unit),
            unit: q.unit,
            label: "error",
            x: &t_h,
            y: &q.error,
            three_sigma: Some(q.sigma.iter().map(|s| 3.0 * s).collect()),
            smoothed: None,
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
    let run = "time since start";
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
    let vertical = joined
        .vertical
        .iter()
        .map(|q| Panel {
            y_label: format!("{} error, {}", q.name, q.unit),
            unit: q.unit,
            label: "error",
            x: &t_h,
            y: &q.error,
            three_sigma: Some(q.sigma.iter().map(|s| 3.0 * s).collect()),
            smoothed: None,
        })
        .collect();
    draw("vertical.png", "Roll and pitch errors", run, vertical)?;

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
        let x_label = match segment {
            "whole run" => "time since start".to_owned(),
            _ => format!("time since the start of {segment}"),
        };
        let t_s: Vec<f64> = x.iter().map(|h| h * 3600.0).collect();
        // Degraded rows (HEADING_DEGRADED: not VALID, σ of tens of degrees) are left out of the
        // curves, the mean and the scale; the title says how many.
        let degraded: Vec<bool> = rows.iter().map(|&i| joined.degraded[i]).collect();
        let valid: Vec<usize> = (0..rows.len()).filter(|&k| !degraded[k]).collect();
        let valid_mean = trailing_mean(
            &valid.iter().map(|&k| t_s[k]).collect::<Vec<_>>(),
            &valid.iter().map(|&k| y[k]).collect::<Vec<_>>(),
            MEAN_WINDOW_S,
        );
        let mut mean = vec![f64::NAN; rows.len()];
        for (&k, m) in valid.iter().zip(valid_mean) {
            mean[k] = m;
        }
        let hide = |v: Vec<f64>| -> Vec<f64> {
            v.into_iter()
                .zip(&degraded)
                .map(|(v, &d)| if d { f64::NAN } else { v })
                .collect()
        };
        let (y, s3) = (hide(y), hide(s3));
        let degraded_share = 1.0 - valid.len() as f64 / rows.len().max(1) as f64;
        let heading = Panel {
            y_label: "heading error, arcmin".to_owned(),
            unit: "arcmin",
            label: "error",
            x: &x,
            y: &y,
            three_sigma: Some(s3),
            smoothed: Some(("10-min mean", mean.clone())),
        };
        let mut title = format!("Fig. 3d: heading error ({segment})");
        if degraded_share > 0.0 {
            title += &format!(
                ", VALID rows ({:.1} % degraded, not drawn)",
                100.0 * degraded_share
            );
        }
        let carried = rows.iter().filter(|&&i| joined.carried[i]).count();
        if carried > 0 {
            title += &format!(
                " ({:.1} % carried by the IMU)",
                100.0 * carried as f64 / rows.len().max(1) as f64
            );
        }
        draw("fig3d.png", &title, &x_label, vec![heading])?;
        if x.last().is_some_and(|&end| end > 40.0) {
            let from = x.partition_point(|&t| t < 40.0);
            let to = x.partition_point(|&t| t <= 90.0);
            let title = format!("Fig. 3e: 10-min mean heading error 40–90 h ({segment})");
            let panel = Panel {
                y_label: "10-min mean heading error, arcmin".to_owned(),
                unit: "arcmin",
                label: "10-min mean",
                x: &x[from..to],
                y: &mean[from..to],
                three_sigma: None,
                smoothed: None,
            };
            let path = dir.join("fig3e.png");
            draw_single(&path, &title, "10-min mean", &x_label, &panel)?;
            written.push(path);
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
    fn the_log_envelope_keeps_the_first_rows_and_the_extremes() {
        // 50 h at 1 Hz, in hours.
        let x: Vec<f64> = (0..180_000).map(|k| f64::from(k) / 3600.0).collect();
        let mut y: Vec<f64> = (0..180_000).map(|k| f64::from(k % 7)).collect();
        y[150_000] = 40.0;
        let e = envelope_log(&x, &y, 500);
        assert!(e.len() <= 1_000, "{}", e.len());
        // t = 0 is left out; the first minute keeps every row.
        assert_eq!(e[0], (x[1], y[1]));
        assert!((1..60).all(|k| e.contains(&(x[k], y[k]))));
        assert!(e.contains(&(x[150_000], 40.0)));
        assert!(e.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn a_run_of_missing_values_breaks_the_curve() {
        let x: Vec<f64> = (0..10).map(f64::from).collect();
        let mut y: Vec<f64> = x.iter().map(|v| v * 0.1).collect();
        y[4] = f64::NAN;
        y[5] = f64::NAN;
        let points = finite_points(&x, &y);
        assert_eq!(points.len(), 9, "8 values and one marker");
        assert!(points[4].1.is_nan() && points[4].0 == 6.0);
        let pieces = clip(&points, -1.0, 2.0);
        assert_eq!(pieces.len(), 2);
        assert_eq!(pieces[0].last().unwrap().0, 3.0);
        assert_eq!(pieces[1][0].0, 6.0);
        // Reduced, the break stays and both sides keep their extremes.
        let long_x: Vec<f64> = (0..100_000).map(f64::from).collect();
        let mut long_y: Vec<f64> = long_x.iter().map(|v| (v * 0.01).sin()).collect();
        long_y[50_000..60_000].fill(f64::NAN);
        for reduced in [
            envelope(&long_x, &long_y, 500),
            envelope_log(&long_x, &long_y, 500),
        ] {
            let breaks = reduced.iter().filter(|p| p.1.is_nan()).count();
            assert_eq!(breaks, 1);
            assert!(reduced.len() < 3_000);
            assert_eq!(clip(&reduced, -2.0, 2.0).len(), 2);
        }
        // Leading missing values leave no marker.
        assert!(!finite_points(&[0.0, 1.0], &[f64::NAN, 1.0])[0].1.is_nan());
    }

    #[test]
    fn clipping_cuts_at_the_limits() {
        let points = [(0.0, 0.0), (1.0, 2.0), (2.0, 0.0), (3.0, -4.0), (4.0, 0.5)];
        let pieces = clip(&points, -1.0, 1.0);
        assert_eq!(
            pieces,
            vec![
                vec![(0.0, 0.0), (0.5, 1.0)],
                vec![(1.5, 1.0), (2.0, 0.0), (2.25, -1.0)],
                vec![(3.0 + 3.0 / 4.5, -1.0), (4.0, 0.5)],
            ]
        );
        assert_eq!(
            clip(&[(0.0, 5.0), (1.0, 5.0)], -1.0, 1.0),
            Vec::<Points>::new()
        );
        assert_eq!(clip(&[(0.0, 0.5)], -1.0, 1.0), vec![vec![(0.0, 0.5)]]);
    }

    /// A 50 h run at 1 Hz (hours): error 10 e^(−t/0.2 h) plus a ±0.02 ripple, σ from 12 down to
    /// 0.05.
    fn decaying() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let x: Vec<f64> = (0..180_000).map(|k| f64::from(k) / 3600.0).collect();
        let y = x
            .iter()
            .enumerate()
            .map(|(k, t)| 10.0 * (-t / 0.2).exp() + 0.02 * (k as f64 * 1.7).sin())
            .collect();
        let s3 = x
            .iter()
            .map(|t| 3.0 * (12.0 * (-t / 0.1).exp() + 0.05))
            .collect();
        (x, y, s3)
    }

    #[test]
    fn the_steady_range_is_set_by_the_final_band_not_the_initial_error() {
        let (x, y, s3) = decaying();
        let final_band = *s3.last().unwrap();
        let r = steady_ranges(&x, &[&y], Some(&s3)).unwrap();
        assert_eq!(r.x, (30.0, x[x.len() - 1]));
        assert_eq!(steady_start(&x), 108_000);
        assert_eq!(r.y.0, -r.y.1);
        assert!(
            r.y.1 >= final_band && r.y.1 <= 1.2 * final_band,
            "{:?} for a final 3σ of {final_band}",
            r.y
        );
        // An error outside the band in the window is still inside the range.
        let mut spiked = y.clone();
        spiked[170_000] = -4.0;
        let r = steady_ranges(&x, &[&spiked], Some(&s3)).unwrap();
        assert!(r.y.0 < -4.0 && r.y.1 <= 4.3, "{:?}", r.y);
    }

    #[test]
    fn the_transient_range_covers_the_curve_from_the_first_second() {
        let (x, y, s3) = decaying();
        let r = transient_ranges(&x, &[&y], Some(&s3)).unwrap();
        assert_eq!(r.x, (1.0 / 3600.0, x[x.len() - 1]));
        // The curve (≈ 10 at 1 s) and the band up to twice its extent; not the 37.5 of 3σ.
        assert!(r.y.1 > 2.0 * y[1] && r.y.1 < 2.2 * y[1], "{:?}", r.y);
        assert!(r.y.0 < -2.0 * y[1], "{:?}", r.y);
        let r = transient_ranges(&x, &[&y], None).unwrap();
        assert!(r.y.0 < -0.02 && r.y.0 > -1.0 && r.y.1 > y[1], "{:?}", r.y);
        assert_eq!(transient_ranges(&[0.0], &[&[1.0]], None), None);
        assert_eq!(transient_ranges(&[1.0], &[&[f64::NAN]], None), None);
    }

    #[test]
    fn tick_labels_have_the_decimals_of_the_range() {
        assert_eq!(tick_label(&0.05, 0.4), "0.05");
        assert_eq!(tick_label(&-0.1, 0.4), "-0.10");
        assert_eq!(tick_label(&-1e-17, 0.4), "0");
        assert_eq!(tick_label(&300.0, 720.0), "300");
        assert_eq!(tick_label(&-3.0, 8.8), "-3.0");
        assert_eq!(tick_label(&0.0, 0.0), "0");
    }

    #[test]
    fn log_ticks_read_as_seconds_minutes_and_hours() {
        let labels: Vec<String> = LOG_TICKS_H.iter().map(log_time_label).collect();
        assert_eq!(
            labels,
            ["1 s", "10 s", "1 min", "10 min", "1 h", "10 h", "100 h", "1000 h"]
        );
        assert_eq!(
            log_ticks((60.0 / 3600.0, 6.0)),
            [1.0 / 60.0, 1.0 / 6.0, 1.0]
        );
    }

    #[test]
    fn a_panel_is_drawn_with_text() {
        let path = std::env::temp_dir().join(format!("ssgc-plot-test-{}.png", std::process::id()));
        let x: Vec<f64> = (0..500).map(|k| f64::from(k) / 10.0).collect();
        let y: Vec<f64> = x.iter().map(|t| (-t / 10.0).exp() * t.sin()).collect();
        let panels = [Panel {
            y_label: "k0 error, deg/h".to_owned(),
            unit: "deg/h",
            label: "error",
            x: &x,
            y: &y,
            three_sigma: Some(x.iter().map(|t| 3.0 * (-t / 20.0).exp()).collect()),
            smoothed: Some(("mean", vec![0.0; x.len()])),
        }];
        draw_panels(&path, "test", "time", &panels).unwrap();
        let size = std::fs::metadata(&path).unwrap().len();
        assert!(size > 5_000, "{size} bytes");
        std::fs::remove_file(&path).unwrap();
    }
}
