//! Two-dimensional charts: points with error bars, lines, confidence bands, segment sets,
//! polygons and labelled markers on shared axes.
//!
//! Layout is computed before anything is drawn ([`Layout`]): tick counts are cut until the
//! estimated tick labels fit side by side, the y label area is sized from the widest tick label,
//! and the right margin leaves room for half of the last x tick label (plotters centres it on
//! the tick, and without a font it cannot measure it). With `equal_aspect` the data ranges are
//! widened about their centres until one data unit is the same number of pixels on both axes;
//! the tick labels change the plot width, so layout is iterated a few times to a fixed point.

use plotters::coord::ranged1d::Ranged;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{palette, text_width, xml_clean, FONT};
use crate::error::{Error, Result};

/// A chart: titled axes with any number of series drawn in order (later series on top).
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// x-axis label including its unit, e.g. `"frequency [Hz]"`.
    pub x_label: String,
    /// y-axis label including its unit.
    pub y_label: String,
    /// The data, drawn in order.
    pub series: Vec<Series>,
    /// Fixed x range `(min, max)`; `None` fits all series with a 5% margin.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range `(min, max)`; `None` fits all series with a 5% margin.
    pub y_range: Option<(f64, f64)>,
    /// One data unit spans the same length on both axes (shapes and paths drawn to scale).
    pub equal_aspect: bool,
    /// Small caption under the plot, wrapped to the chart width.
    pub note: Option<String>,
}

/// One data series of a [`Chart`].
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text; an empty label gives no legend entry.
    pub label: String,
    /// Index into the colour-blind-safe palette ([`super::palette`]), cycling.
    pub color: usize,
    /// What to draw.
    pub kind: SeriesKind,
}

/// The shape of a [`Series`]. Non-finite values are skipped (lines and bands are broken there).
#[derive(Debug, Clone, PartialEq)]
pub enum SeriesKind {
    /// Markers at `(x[i], y[i])`, with vertical error bars `y ± yerr[i]` when given.
    Points {
        /// Abscissae.
        x: Vec<f64>,
        /// Ordinates.
        y: Vec<f64>,
        /// Half-lengths of the error bars (same length as `x`); negative entries draw no bar.
        yerr: Option<Vec<f64>>,
    },
    /// A polyline through `(x[i], y[i])`.
    Line {
        /// Abscissae.
        x: Vec<f64>,
        /// Ordinates.
        y: Vec<f64>,
        /// Dashed instead of solid.
        dashed: bool,
    },
    /// A translucent filled band between `lo[i]` and `hi[i]` over `x[i]`.
    Band {
        /// Abscissae.
        x: Vec<f64>,
        /// Lower edge.
        lo: Vec<f64>,
        /// Upper edge.
        hi: Vec<f64>,
    },
    /// Independent thin straight lines, e.g. the coupling of a Fréchet distance.
    Segments {
        /// `(start, end)` of each line.
        pairs: Vec<((f64, f64), (f64, f64))>,
    },
    /// A closed outline through `(x[i], y[i])`, e.g. a robot shape.
    Polygon {
        /// Abscissae of the vertices.
        x: Vec<f64>,
        /// Ordinates of the vertices.
        y: Vec<f64>,
        /// Fill the inside translucently.
        filled: bool,
    },
    /// A highlighted point with a text label beside it, e.g. an optimum.
    Marker {
        /// Abscissa.
        x: f64,
        /// Ordinate.
        y: f64,
        /// Text shown next to the point.
        text: String,
    },
}

/// Rendered font sizes in pixels (plotters' SVG backend divides the requested size by 1.24).
const TITLE_PX: f64 = 16.0;
const DESC_PX: f64 = 13.0;
const TICK_PX: f64 = 12.0;
const LEGEND_PX: f64 = 12.0;
const NOTE_PX: f64 = 11.0;
/// Distance from the axis to a tick label (plotters: twice the tick mark length of 5).
const TICK_GAP: f64 = 10.0;
const LEFT_MARGIN: f64 = 10.0;
const LEGEND_ROW: f64 = 20.0;
const LEGEND_SAMPLE: f64 = 26.0;
/// Smallest plot area (pixels) left after the margins, below which the chart is refused.
const MIN_PLOT: f64 = 40.0;

/// Renders `chart` as a standalone SVG document of `width` × `height` pixels.
///
/// # Errors
/// [`Error::Invalid`] when a series has mismatched lengths, a given range is not finite or has
/// `max < min`, the size leaves no room for the plot, or plotters fails.
pub fn chart_svg(chart: &Chart, width: u32, height: u32) -> Result<String> {
    for s in &chart.series {
        check_lengths(s)?;
    }
    let x = axis_range(
        chart.x_range,
        "x",
        chart.series.iter().flat_map(|s| xs(&s.kind)),
    )?;
    let y = axis_range(
        chart.y_range,
        "y",
        chart.series.iter().flat_map(|s| ys(&s.kind)),
    )?;
    let legend: Vec<&Series> = chart
        .series
        .iter()
        .filter(|s| !s.label.is_empty())
        .collect();
    let labels: Vec<&str> = legend.iter().map(|s| s.label.as_str()).collect();
    let frame = Frame {
        width: f64::from(width),
        height: f64::from(height),
        title: &chart.title,
        x_label: &chart.x_label,
        y_label: &chart.y_label,
        legend: &labels,
        note: chart.note.as_deref(),
    };
    let layout = Layout::new(&frame, x, y, chart.equal_aspect)?;

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut ctx = layout.build(&root)?;
        layout.draw_mesh(&mut ctx, &frame)?;
        layout.draw_title_legend_note(&root, &frame, |x, y, i| {
            legend_sample(&root, &legend[i].kind, palette(legend[i].color), x, y)
        })?;
        root.present().map_err(draw_err)?;
    }
    let mut data = String::new();
    let clip = {
        let root = SVGBackend::with_string(&mut data, (width, height)).into_drawing_area();
        let mut ctx = layout.build(&root)?;
        for s in &chart.series {
            draw_series(&mut ctx, s)?;
        }
        root.present().map_err(draw_err)?;
        ctx.plotting_area().get_pixel_range()
    };
    splice_clipped(&mut svg, &data, clip)
}

/// What surrounds a plot: texts whose sizes set the margins. Shared with the heatmap.
pub(super) struct Frame<'a> {
    pub width: f64,
    pub height: f64,
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub legend: &'a [&'a str],
    pub note: Option<&'a str>,
}

/// Pixel layout and final data ranges of a plot, computed before drawing.
pub(super) struct Layout {
    top: f64,
    bottom: f64,
    right: f64,
    x_area: f64,
    y_area: f64,
    pub x: (f64, f64),
    pub y: (f64, f64),
    x_ticks: Vec<f64>,
    y_ticks: Vec<f64>,
    legend_rows: Vec<Vec<(usize, f64)>>,
    note_lines: Vec<String>,
}

impl Layout {
    /// Lays out a plot of `frame` with data ranges `x`, `y`; `extra_right` pixels are kept free
    /// on the right (the heatmap's colour bar).
    pub(super) fn with_reserve(
        frame: &Frame,
        x: (f64, f64),
        y: (f64, f64),
        equal_aspect: bool,
        extra_right: f64,
    ) -> Result<Layout> {
        let top = if frame.title.is_empty() {
            12.0
        } else {
            TITLE_PX * 2.0 + 4.0
        };
        let usable = frame.width - 2.0 * LEFT_MARGIN;
        let legend_rows = legend_rows(frame.legend, usable);
        let note_lines = frame
            .note
            .map(|n| wrap(n, usable, NOTE_PX))
            .unwrap_or_default();
        let bottom = 6.0
            + legend_rows.len() as f64 * LEGEND_ROW
            + note_lines.len() as f64 * NOTE_PX * 1.4
            + if note_lines.is_empty() { 0.0 } else { 4.0 };
        let x_area = TICK_GAP + TICK_PX * 1.2 + 6.0 + DESC_PX * 1.3;
        let mut l = Layout {
            top,
            bottom,
            right: 16.0 + extra_right,
            x_area,
            y_area: 60.0,
            x,
            y,
            x_ticks: Vec::new(),
            y_ticks: Vec::new(),
            legend_rows,
            note_lines,
        };
        // The tick labels set the plot width, which sets the ticks (and with equal aspect the
        // ranges): three passes settle it for any realistic label lengths.
        for _ in 0..3 {
            let (pw, ph) = l.plot_size(frame);
            if pw < MIN_PLOT || ph < MIN_PLOT {
                return Err(Error::Invalid(format!(
                    "chart of {} x {} px leaves a plot area of {pw:.0} x {ph:.0} px; \
                     at least {MIN_PLOT} x {MIN_PLOT} px are needed",
                    frame.width, frame.height
                )));
            }
            if equal_aspect {
                (l.x, l.y) = equalise(x, y, pw, ph);
            }
            l.y_ticks = fit_ticks(l.y, ph, |labels| labels.len() as f64 * TICK_PX * 2.2);
            l.x_ticks = fit_ticks(l.x, pw, |labels| {
                labels.iter().map(|s| text_width(s, TICK_PX) + 14.0).sum()
            });
            let y_labels = tick_labels(&l.y_ticks);
            let widest = y_labels
                .iter()
                .map(|s| text_width(s, TICK_PX))
                .fold(0.0, f64::max);
            l.y_area = DESC_PX * 1.4 + 8.0 + widest + TICK_GAP;
            let last = tick_labels(&l.x_ticks)
                .last()
                .map_or(0.0, |s| text_width(s, TICK_PX));
            l.right = (last / 2.0 + 8.0).max(16.0) + extra_right;
        }
        Ok(l)
    }

    /// [`Layout::with_reserve`] with nothing reserved on the right.
    fn new(frame: &Frame, x: (f64, f64), y: (f64, f64), equal_aspect: bool) -> Result<Layout> {
        Layout::with_reserve(frame, x, y, equal_aspect, 0.0)
    }

    /// Width and height in pixels of the plotting area.
    fn plot_size(&self, frame: &Frame) -> (f64, f64) {
        (
            frame.width - LEFT_MARGIN - self.right - self.y_area,
            frame.height - self.top - self.bottom - self.x_area,
        )
    }

    /// The cartesian chart on `root` with this layout (draws nothing).
    pub(super) fn build<'a, 'b>(
        &self,
        root: &'a DrawingArea<SVGBackend<'b>, Shift>,
    ) -> Result<ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>> {
        let area = root.margin(
            px(self.top),
            px(self.bottom),
            px(LEFT_MARGIN),
            px(self.right),
        );
        ChartBuilder::on(&area)
            .x_label_area_size(px(self.x_area))
            .y_label_area_size(px(self.y_area))
            .build_cartesian_2d(self.x.0..self.x.1, self.y.0..self.y.1)
            .map_err(draw_err)
    }

    /// Grid, axes, tick labels and axis labels.
    pub(super) fn draw_mesh(
        &self,
        ctx: &mut ChartContext<SVGBackend, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        frame: &Frame,
    ) -> Result<()> {
        let x_fmt = tick_formatter(&self.x_ticks);
        let y_fmt = tick_formatter(&self.y_ticks);
        let x_desc = xml_clean(frame.x_label);
        let y_desc = xml_clean(frame.y_label);
        ctx.configure_mesh()
            .x_labels(self.x_ticks.len().max(1))
            .y_labels(self.y_ticks.len().max(1))
            .max_light_lines(0)
            .bold_line_style(RGBColor(225, 225, 225))
            .axis_style(RGBColor(60, 60, 60))
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .label_style(font(TICK_PX, BLACK))
            .axis_desc_style(font(DESC_PX, BLACK))
            .x_desc(x_desc)
            .y_desc(y_desc)
            .draw()
            .map_err(draw_err)
    }

    /// Title, legend strip (each entry's sample drawn by `sample(x, y, index)`) and note.
    pub(super) fn draw_title_legend_note<F>(
        &self,
        root: &DrawingArea<SVGBackend, Shift>,
        frame: &Frame,
        mut sample: F,
    ) -> Result<()>
    where
        F: FnMut(i32, i32, usize) -> Result<()>,
    {
        if !frame.title.is_empty() {
            let style = font(TITLE_PX, BLACK).pos(Pos::new(HPos::Center, VPos::Center));
            root.draw_text(
                &xml_clean(frame.title),
                &style,
                (px(frame.width / 2.0), px(self.top / 2.0)),
            )
            .map_err(draw_err)?;
        }
        let mut y = frame.height - self.bottom + 4.0 + LEGEND_ROW / 2.0;
        for row in &self.legend_rows {
            let mut x = LEFT_MARGIN;
            for &(i, w) in row {
                sample(px(x), px(y), i)?;
                let label = frame.legend.get(i).copied().unwrap_or_default();
                let style = font(LEGEND_PX, BLACK).pos(Pos::new(HPos::Left, VPos::Center));
                root.draw_text(
                    &xml_clean(label),
                    &style,
                    (px(x + LEGEND_SAMPLE + 4.0), px(y)),
                )
                .map_err(draw_err)?;
                x += w;
            }
            y += LEGEND_ROW;
        }
        let mut y = frame.height - self.bottom
            + 6.0
            + self.legend_rows.len() as f64 * LEGEND_ROW
            + NOTE_PX * 0.7;
        for line in &self.note_lines {
            let style = font(NOTE_PX, RGBColor(70, 70, 70)).pos(Pos::new(HPos::Left, VPos::Center));
            root.draw_text(&xml_clean(line), &style, (px(LEFT_MARGIN), px(y)))
                .map_err(draw_err)?;
            y += NOTE_PX * 1.4;
        }
        Ok(())
    }
}

/// Legend entries `(index, width)` packed into rows no wider than `usable` pixels.
fn legend_rows(labels: &[&str], usable: f64) -> Vec<Vec<(usize, f64)>> {
    let mut rows: Vec<Vec<(usize, f64)>> = Vec::new();
    let mut used = 0.0;
    for (i, l) in labels.iter().enumerate() {
        let w = LEGEND_SAMPLE + 4.0 + text_width(l, LEGEND_PX) + 18.0;
        match rows.last_mut() {
            Some(row) if used + w <= usable => row.push((i, w)),
            _ => {
                rows.push(vec![(i, w)]);
                used = 0.0;
            }
        }
        used += w;
    }
    rows
}

/// `text` broken at spaces into lines of at most `usable` estimated pixels (a longer word stays
/// whole on its own line).
fn wrap(text: &str, usable: f64, size: f64) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for para in text.lines() {
        let mut line = String::new();
        for word in para.split_whitespace() {
            let candidate = if line.is_empty() {
                word.to_string()
            } else {
                format!("{line} {word}")
            };
            if text_width(&candidate, size) > usable && !line.is_empty() {
                lines.push(std::mem::take(&mut line));
                line = word.to_string();
            } else {
                line = candidate;
            }
        }
        lines.push(line);
    }
    lines
}

/// A text style of rendered size `size` pixels.
pub(super) fn font(size: f64, color: RGBColor) -> TextStyle<'static> {
    (FONT, size * 1.24).into_font().color(&color)
}

/// Rounds a layout length to whole pixels (layout lengths are small and positive).
pub(super) fn px(v: f64) -> i32 {
    v.round() as i32
}

/// Any plotters error as [`Error::Invalid`].
pub(super) fn draw_err<E: std::error::Error + Send + Sync>(
    e: plotters::drawing::DrawingAreaErrorKind<E>,
) -> Error {
    Error::Invalid(format!("drawing the chart failed: {e}"))
}

/// The largest set of plotters' key points on `range` (at most 10) whose labels, as measured by
/// `extent`, fit in `length` pixels.
fn fit_ticks(range: (f64, f64), length: f64, extent: impl Fn(&[String]) -> f64) -> Vec<f64> {
    let coord = RangedCoordf64::from(range.0..range.1);
    let mut ticks = coord.key_points(2usize);
    for n in (2..=10usize).rev() {
        let candidate = coord.key_points(n);
        if extent(&tick_labels(&candidate)) <= length {
            ticks = candidate;
            break;
        }
    }
    ticks
}

/// Labels of `ticks` as [`format_tick`] writes them.
pub(super) fn tick_labels(ticks: &[f64]) -> Vec<String> {
    let (step, max) = tick_scale(ticks);
    ticks.iter().map(|&t| format_tick(t, step, max)).collect()
}

/// A plotters label formatter consistent with [`tick_labels`].
fn tick_formatter(ticks: &[f64]) -> impl Fn(&f64) -> String {
    let (step, max) = tick_scale(ticks);
    move |v: &f64| format_tick(*v, step, max)
}

/// Tick step and largest tick magnitude.
fn tick_scale(ticks: &[f64]) -> (f64, f64) {
    let step = match ticks {
        [a, b, ..] => (b - a).abs(),
        _ => 1.0,
    };
    let max = ticks.iter().fold(0.0, |m: f64, t| m.max(t.abs()));
    (step, max)
}

/// `v` with just enough digits to tell ticks `step` apart: fixed-point for magnitudes in
/// [1e-3, 1e5), scientific outside it.
pub(super) fn format_tick(v: f64, step: f64, max: f64) -> String {
    let step = if step > 0.0 && step.is_finite() {
        step
    } else {
        1.0
    };
    // Ticks are multiples of the step: a sum that is not exactly zero would print as "-0.0".
    let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
    let step_exp = (step.log10() + 1e-9).floor();
    if v == 0.0 {
        // "0.0e0" reads worse than a plain zero among scientific labels.
        if !(1e-3..1e5).contains(&max) {
            return "0".into();
        }
    }
    if max >= 1e5 || (max > 0.0 && max < 1e-3) {
        let digits = ((max.log10() + 1e-9).floor() - step_exp).clamp(0.0, 6.0) as usize;
        format!("{v:.digits$e}")
    } else {
        let digits = (-step_exp).clamp(0.0, 10.0) as usize;
        format!("{v:.digits$}")
    }
}

/// Widens `x` and `y` about their centres so that both axes have the same data units per pixel
/// on a `pw` × `ph` pixel plot.
fn equalise(x: (f64, f64), y: (f64, f64), pw: f64, ph: f64) -> ((f64, f64), (f64, f64)) {
    let scale = ((x.1 - x.0) / pw).max((y.1 - y.0) / ph);
    let around = |r: (f64, f64), pixels: f64| {
        let mid = 0.5 * (r.0 + r.1);
        let half = 0.5 * scale * pixels;
        (mid - half, mid + half)
    };
    (around(x, pw), around(y, ph))
}

/// The axis range: `given` (checked, widened if degenerate) or the finite `values` with a 5%
/// margin each side; `(0, 1)` when there are none.
pub(super) fn axis_range(
    given: Option<(f64, f64)>,
    axis: &str,
    values: impl Iterator<Item = f64>,
) -> Result<(f64, f64)> {
    if let Some((lo, hi)) = given {
        if !lo.is_finite() || !hi.is_finite() || hi < lo {
            return Err(Error::Invalid(format!(
                "{axis} range ({lo}, {hi}) must be finite with min <= max"
            )));
        }
        return Ok(widen(lo, hi));
    }
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return Ok((0.0, 1.0));
    }
    let margin = 0.05 * (hi - lo);
    Ok(widen(lo - margin, hi + margin))
}

/// `(lo, hi)`, widened when its span is too small to place distinct ticks (all values equal).
fn widen(lo: f64, hi: f64) -> (f64, f64) {
    let mid = 0.5 * (lo + hi);
    if hi - lo > mid.abs() * 1e-9 && hi - lo > f64::MIN_POSITIVE {
        return (lo, hi);
    }
    let half = if mid == 0.0 { 1.0 } else { 0.05 * mid.abs() };
    (mid - half, mid + half)
}

/// All x values of a series (non-finite ones included; the caller filters).
fn xs(kind: &SeriesKind) -> Vec<f64> {
    match kind {
        SeriesKind::Points { x, .. }
        | SeriesKind::Line { x, .. }
        | SeriesKind::Band { x, .. }
        | SeriesKind::Polygon { x, .. } => x.clone(),
        SeriesKind::Segments { pairs } => pairs.iter().flat_map(|(a, b)| [a.0, b.0]).collect(),
        SeriesKind::Marker { x, .. } => vec![*x],
    }
}

/// All y values a series needs visible, error-bar ends included.
fn ys(kind: &SeriesKind) -> Vec<f64> {
    match kind {
        SeriesKind::Points { y, yerr, .. } => match yerr {
            Some(e) => y
                .iter()
                .zip(e)
                .flat_map(|(&y, &e)| {
                    let e = if e.is_finite() && e > 0.0 { e } else { 0.0 };
                    [y - e, y + e]
                })
                .collect(),
            None => y.clone(),
        },
        SeriesKind::Line { y, .. } | SeriesKind::Polygon { y, .. } => y.clone(),
        SeriesKind::Band { lo, hi, .. } => lo.iter().chain(hi).copied().collect(),
        SeriesKind::Segments { pairs } => pairs.iter().flat_map(|(a, b)| [a.1, b.1]).collect(),
        SeriesKind::Marker { y, .. } => vec![*y],
    }
}

/// Checks that the parallel vectors of a series have equal lengths.
fn check_lengths(s: &Series) -> Result<()> {
    let lens: Vec<(&str, usize)> = match &s.kind {
        SeriesKind::Points { x, y, yerr } => {
            let mut v = vec![("x", x.len()), ("y", y.len())];
            if let Some(e) = yerr {
                v.push(("yerr", e.len()));
            }
            v
        }
        SeriesKind::Line { x, y, .. } | SeriesKind::Polygon { x, y, .. } => {
            vec![("x", x.len()), ("y", y.len())]
        }
        SeriesKind::Band { x, lo, hi } => vec![("x", x.len()), ("lo", lo.len()), ("hi", hi.len())],
        SeriesKind::Segments { .. } | SeriesKind::Marker { .. } => Vec::new(),
    };
    match lens
        .iter()
        .find(|(_, n)| Some(n) != lens.first().map(|(_, n)| n))
    {
        Some((name, n)) => Err(Error::Invalid(format!(
            "series `{}`: `{name}` has {n} values but `{}` has {}",
            s.label,
            lens.first().map_or("", |l| l.0),
            lens.first().map_or(0, |l| l.1)
        ))),
        None => Ok(()),
    }
}

/// Maximal runs of consecutive points whose coordinates are all finite.
fn finite_runs<const N: usize>(points: impl Iterator<Item = [f64; N]>) -> Vec<Vec<[f64; N]>> {
    let mut runs = vec![Vec::new()];
    for p in points {
        if p.iter().all(|v| v.is_finite()) {
            if let Some(run) = runs.last_mut() {
                run.push(p);
            }
        } else if runs.last().is_some_and(|r| !r.is_empty()) {
            runs.push(Vec::new());
        }
    }
    runs.retain(|r| !r.is_empty());
    runs
}

type Ctx<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws one series into the data layer.
fn draw_series(ctx: &mut Ctx, s: &Series) -> Result<()> {
    let color = palette(s.color);
    match &s.kind {
        SeriesKind::Points { x, y, yerr } => {
            if let Some(e) = yerr {
                let bar = color.stroke_width(1);
                let bars: Vec<(f64, f64, f64)> = x
                    .iter()
                    .zip(y)
                    .zip(e)
                    .filter(|((x, y), e)| {
                        x.is_finite() && y.is_finite() && e.is_finite() && **e > 0.0
                    })
                    .map(|((&x, &y), &e)| (x, y, e))
                    .collect();
                ctx.draw_series(
                    bars.iter()
                        .map(|&(x, y, e)| PathElement::new(vec![(x, y - e), (x, y + e)], bar)),
                )
                .map_err(draw_err)?;
                // Caps are a fixed pixel width, so they are offsets from the bar ends.
                let ends = bars.iter().flat_map(|&(x, y, e)| [(x, y - e), (x, y + e)]);
                ctx.draw_series(
                    ends.map(|p| {
                        EmptyElement::at(p) + PathElement::new(vec![(-3, 0), (3, 0)], bar)
                    }),
                )
                .map_err(draw_err)?;
            }
            let pts = finite_runs(x.iter().zip(y).map(|(&x, &y)| [x, y]));
            ctx.draw_series(
                pts.iter()
                    .flatten()
                    .map(|p| Circle::new((p[0], p[1]), 3, color.filled())),
            )
            .map_err(draw_err)?;
        }
        SeriesKind::Line { x, y, dashed } => {
            let style = color.stroke_width(2);
            for run in finite_runs(x.iter().zip(y).map(|(&x, &y)| [x, y])) {
                let pts: Vec<(f64, f64)> = run.iter().map(|p| (p[0], p[1])).collect();
                if *dashed {
                    ctx.draw_series(DashedLineSeries::new(pts, 7, 5, style))
                        .map_err(draw_err)?;
                } else {
                    ctx.draw_series(LineSeries::new(pts, style))
                        .map_err(draw_err)?;
                }
            }
        }
        SeriesKind::Band { x, lo, hi } => {
            let fill = color.mix(0.25).filled();
            let runs = finite_runs(x.iter().zip(lo).zip(hi).map(|((&x, &l), &h)| [x, l, h]));
            ctx.draw_series(runs.iter().filter(|r| r.len() >= 2).map(|run| {
                let upper = run.iter().map(|p| (p[0], p[2]));
                let lower = run.iter().rev().map(|p| (p[0], p[1]));
                Polygon::new(upper.chain(lower).collect::<Vec<_>>(), fill)
            }))
            .map_err(draw_err)?;
        }
        SeriesKind::Segments { pairs } => {
            let style = color.mix(0.6).stroke_width(1);
            let finite = pairs
                .iter()
                .filter(|(a, b)| [a.0, a.1, b.0, b.1].iter().all(|v| v.is_finite()));
            ctx.draw_series(finite.map(|&(a, b)| PathElement::new(vec![a, b], style)))
                .map_err(draw_err)?;
        }
        SeriesKind::Polygon { x, y, filled } => {
            let pts: Vec<(f64, f64)> = x
                .iter()
                .zip(y)
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .map(|(&x, &y)| (x, y))
                .collect();
            if *filled && pts.len() >= 3 {
                ctx.draw_series(std::iter::once(Polygon::new(
                    pts.clone(),
                    color.mix(0.3).filled(),
                )))
                .map_err(draw_err)?;
            }
            let closed: Vec<(f64, f64)> = pts.iter().chain(pts.first()).copied().collect();
            ctx.draw_series(std::iter::once(PathElement::new(
                closed,
                color.stroke_width(2),
            )))
            .map_err(draw_err)?;
        }
        SeriesKind::Marker { x, y, text } => {
            if x.is_finite() && y.is_finite() {
                draw_marker(ctx, (*x, *y), text, color)?;
            }
        }
    }
    Ok(())
}

/// A ringed cross at `at` with `text` beside it, placed towards the plot centre so that the
/// text stays inside the (clipped) plotting area.
pub(super) fn draw_marker(
    ctx: &mut Ctx,
    at: (f64, f64),
    text: &str,
    color: RGBColor,
) -> Result<()> {
    let (px_at, py_at) = ctx.backend_coord(&at);
    let (xr, yr) = ctx.plotting_area().get_pixel_range();
    let right_half = f64::from(px_at) > 0.5 * f64::from(xr.start + xr.end);
    let upper_half = f64::from(py_at) < 0.5 * f64::from(yr.start + yr.end);
    let (h, dx) = if right_half {
        (HPos::Right, -9)
    } else {
        (HPos::Left, 9)
    };
    let (v, dy) = if upper_half {
        (VPos::Top, 6)
    } else {
        (VPos::Bottom, -6)
    };
    let ring = ShapeStyle::from(&color).stroke_width(2);
    let text = xml_clean(text);
    // A translucent white box behind the text keeps it readable over data and heatmap cells.
    let w = px(text_width(&text, LEGEND_PX)) + 2;
    let hgt = px(LEGEND_PX * 1.3);
    let bx = if right_half {
        (dx - w, dx + 2)
    } else {
        (dx - 2, dx + w)
    };
    let by = if upper_half {
        (dy - 1, dy + hgt)
    } else {
        (dy - hgt, dy + 1)
    };
    let style = font(LEGEND_PX, BLACK).pos(Pos::new(h, v));
    let element = EmptyElement::at(at)
        + Circle::new((0, 0), 6, WHITE.filled())
        + Circle::new((0, 0), 6, ring)
        + PathElement::new(vec![(-9, 0), (9, 0)], ring)
        + PathElement::new(vec![(0, -9), (0, 9)], ring)
        + Rectangle::new([(bx.0, by.0), (bx.1, by.1)], WHITE.mix(0.8).filled())
        + Text::new(text, (dx, dy), style);
    ctx.draw_series(std::iter::once(element))
        .map_err(draw_err)?;
    Ok(())
}

/// The legend sample of a series kind, drawn in a 26 × 14 px box whose left-middle is `(x, y)`.
fn legend_sample(
    root: &DrawingArea<SVGBackend, Shift>,
    kind: &SeriesKind,
    color: RGBColor,
    x: i32,
    y: i32,
) -> Result<()> {
    let w = px(LEGEND_SAMPLE);
    let line = color.stroke_width(2);
    let r = match kind {
        SeriesKind::Points { yerr, .. } => {
            if yerr.is_some() {
                root.draw(&PathElement::new(
                    vec![(x + w / 2, y - 6), (x + w / 2, y + 6)],
                    color,
                ))
                .map_err(draw_err)?;
            }
            root.draw(&Circle::new((x + w / 2, y), 3, color.filled()))
        }
        SeriesKind::Line { dashed: false, .. } => {
            root.draw(&PathElement::new(vec![(x, y), (x + w, y)], line))
        }
        SeriesKind::Line { dashed: true, .. } => root.draw(&DashedPathElement::new(
            vec![(x, y), (x + w, y)],
            7,
            5,
            line,
        )),
        SeriesKind::Band { .. } => root.draw(&Rectangle::new(
            [(x, y - 6), (x + w, y + 6)],
            color.mix(0.25).filled(),
        )),
        SeriesKind::Segments { .. } => root.draw(&PathElement::new(
            vec![(x, y + 5), (x + w, y - 5)],
            color.mix(0.6).stroke_width(1),
        )),
        SeriesKind::Polygon { filled, .. } => {
            if *filled {
                root.draw(&Rectangle::new(
                    [(x, y - 6), (x + w, y + 6)],
                    color.mix(0.3).filled(),
                ))
                .map_err(draw_err)?;
            }
            root.draw(&Rectangle::new([(x, y - 6), (x + w, y + 6)], line))
        }
        SeriesKind::Marker { .. } => {
            let c = (x + w / 2, y);
            root.draw(&Circle::new(c, 5, line)).map_err(draw_err)?;
            root.draw(&PathElement::new(vec![(c.0 - 8, y), (c.0 + 8, y)], line))
                .map_err(draw_err)?;
            root.draw(&PathElement::new(vec![(c.0, y - 7), (c.0, y + 7)], line))
        }
    };
    r.map_err(draw_err)
}

/// Inserts the body of the SVG document `data` into `svg`, clipped to the pixel rectangle
/// `clip`, just before `svg`'s closing tag.
pub(super) fn splice_clipped(
    svg: &mut String,
    data: &str,
    clip: (std::ops::Range<i32>, std::ops::Range<i32>),
) -> Result<String> {
    let missing = || Error::Invalid("plotters wrote an SVG document without <svg> tags".into());
    let body_start = data.find(">\n").ok_or_else(missing)? + 2;
    let body_end = data.rfind("</svg>").ok_or_else(missing)?;
    let body = data.get(body_start..body_end).ok_or_else(missing)?;
    let close = svg.rfind("</svg>").ok_or_else(missing)?;
    let (xr, yr) = clip;
    let group = format!(
        "<defs><clipPath id=\"plot-area\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/>\
         </clipPath></defs>\n<g clip-path=\"url(#plot-area)\">\n{body}</g>\n",
        xr.start,
        yr.start,
        xr.end - xr.start,
        yr.end - yr.start
    );
    svg.insert_str(close, &group);
    Ok(std::mem::take(svg))
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// The text content of every `<text>` element of `svg`, which must parse as XML.
    pub(crate) fn texts(svg: &str) -> Vec<String> {
        let doc = roxmltree::Document::parse(svg).unwrap();
        doc.descendants()
            .filter(|n| n.has_tag_name("text"))
            .map(|n| n.text().unwrap_or("").trim().to_string())
            .collect()
    }

    /// One series of every kind, with special characters in the labels.
    pub(crate) fn every_kind() -> Chart {
        let x: Vec<f64> = (0..20).map(|i| f64::from(i) * 0.5).collect();
        let y: Vec<f64> = x.iter().map(|x| (x * 0.7).sin() * 3.0).collect();
        Chart {
            title: "Stride <fit> & data".into(),
            x_label: "frequency [Hz]".into(),
            y_label: "stride [µm²]".into(),
            series: vec![
                Series {
                    label: "95% band".into(),
                    color: 0,
                    kind: SeriesKind::Band {
                        x: x.clone(),
                        lo: y.iter().map(|v| v - 0.5).collect(),
                        hi: y.iter().map(|v| v + 0.5).collect(),
                    },
                },
                Series {
                    label: "model".into(),
                    color: 0,
                    kind: SeriesKind::Line {
                        x: x.clone(),
                        y: y.clone(),
                        dashed: false,
                    },
                },
                Series {
                    label: "initial guess".into(),
                    color: 2,
                    kind: SeriesKind::Line {
                        x: x.clone(),
                        y: y.iter().map(|v| v * 0.8).collect(),
                        dashed: true,
                    },
                },
                Series {
                    label: "measured (n = 3)".into(),
                    color: 1,
                    kind: SeriesKind::Points {
                        x: x.clone(),
                        y: y.iter().map(|v| v + 0.2).collect(),
                        yerr: Some(vec![0.3; x.len()]),
                    },
                },
                Series {
                    label: "coupling".into(),
                    color: 4,
                    kind: SeriesKind::Segments {
                        pairs: x
                            .iter()
                            .zip(&y)
                            .map(|(&a, &b)| ((a, b), (a, b + 0.2)))
                            .collect(),
                    },
                },
                Series {
                    label: "body".into(),
                    color: 3,
                    kind: SeriesKind::Polygon {
                        x: vec![1.0, 3.0, 2.0],
                        y: vec![-2.5, -2.5, -1.0],
                        filled: true,
                    },
                },
                Series {
                    label: String::new(),
                    color: 1,
                    kind: SeriesKind::Marker {
                        x: 5.5,
                        y: 2.0,
                        text: "optimum <1> & co".into(),
                    },
                },
            ],
            x_range: None,
            y_range: None,
            equal_aspect: false,
            note: Some("Error bars: ±1 standard deviation over 3 runs; µ & < kept.".into()),
        }
    }

    #[test]
    fn every_kind_parses_with_title_labels_and_legend() {
        let c = every_kind();
        let svg = chart_svg(&c, 720, 480).unwrap();
        let t = texts(&svg);
        for want in [
            "Stride <fit> & data",
            "frequency [Hz]",
            "stride [µm²]",
            "95% band",
            "measured (n = 3)",
            "optimum <1> & co",
            "Error bars: ±1 standard deviation over 3 runs; µ & < kept.",
        ] {
            assert!(
                t.iter().any(|s| s == want),
                "missing text {want:?} in {t:?}"
            );
        }
        assert!(svg.contains("Stride &lt;fit&gt; &amp; data"));
        // Six labelled series, six legend texts; the unlabelled marker has none.
        let legend = [
            "95% band",
            "model",
            "initial guess",
            "measured (n = 3)",
            "coupling",
            "body",
        ];
        assert_eq!(t.iter().filter(|s| legend.contains(&s.as_str())).count(), 6);
        // The data layer is clipped to the plotting area.
        let doc = roxmltree::Document::parse(&svg).unwrap();
        assert!(doc.descendants().any(|n| n.has_tag_name("clipPath")));
        // The 20 measured points are drawn as r = 3 markers.
        let circles = doc
            .descendants()
            .filter(|n| n.has_tag_name("circle") && n.attribute("r") == Some("3"))
            .count();
        assert!(circles >= 20, "{circles} circles");
    }

    #[test]
    fn auto_range_adds_five_percent() {
        let r = axis_range(None, "x", [2.0, 4.0, f64::NAN, 12.0].into_iter()).unwrap();
        assert!(
            (r.0 - 1.5).abs() < 1e-12 && (r.1 - 12.5).abs() < 1e-12,
            "{r:?}"
        );
    }

    #[test]
    fn degenerate_ranges_are_widened() {
        assert_eq!(
            axis_range(None, "x", std::iter::empty()).unwrap(),
            (0.0, 1.0)
        );
        assert_eq!(
            axis_range(None, "x", [f64::NAN].into_iter()).unwrap(),
            (0.0, 1.0)
        );
        let r = axis_range(None, "x", [2.0, 2.0].into_iter()).unwrap();
        assert!(
            (r.0 - 1.9).abs() < 1e-12 && (r.1 - 2.1).abs() < 1e-12,
            "{r:?}"
        );
        assert_eq!(
            axis_range(Some((0.0, 0.0)), "x", std::iter::empty()).unwrap(),
            (-1.0, 1.0)
        );
        assert!(axis_range(Some((1.0, 0.0)), "x", std::iter::empty()).is_err());
        assert!(axis_range(Some((0.0, f64::INFINITY)), "x", std::iter::empty()).is_err());
    }

    #[test]
    fn degenerate_charts_render() {
        let mut c = Chart {
            title: String::new(),
            x_label: "x [m]".into(),
            y_label: "y [m]".into(),
            series: vec![],
            x_range: None,
            y_range: None,
            equal_aspect: false,
            note: None,
        };
        texts(&chart_svg(&c, 400, 300).unwrap());
        c.series = vec![
            Series {
                label: "same x".into(),
                color: 0,
                kind: SeriesKind::Line {
                    x: vec![1.0; 3],
                    y: vec![0.0, f64::NAN, 2.0],
                    dashed: false,
                },
            },
            Series {
                label: "empty".into(),
                color: 1,
                kind: SeriesKind::Points {
                    x: vec![],
                    y: vec![],
                    yerr: Some(vec![]),
                },
            },
            Series {
                label: "nan band".into(),
                color: 2,
                kind: SeriesKind::Band {
                    x: vec![f64::NAN],
                    lo: vec![0.0],
                    hi: vec![1.0],
                },
            },
            Series {
                label: "tiny polygon".into(),
                color: 3,
                kind: SeriesKind::Polygon {
                    x: vec![1.0],
                    y: vec![1.0],
                    filled: true,
                },
            },
            Series {
                label: "inf marker".into(),
                color: 4,
                kind: SeriesKind::Marker {
                    x: f64::INFINITY,
                    y: 0.0,
                    text: "∞".into(),
                },
            },
        ];
        c.equal_aspect = true;
        let t = texts(&chart_svg(&c, 400, 300).unwrap());
        assert!(t.iter().any(|s| s == "x [m]") && t.iter().any(|s| s == "y [m]"));
        // A single point, all equal: the range is widened around it.
        c.series.truncate(1);
        c.series[0].kind = SeriesKind::Points {
            x: vec![3.0],
            y: vec![3.0],
            yerr: None,
        };
        texts(&chart_svg(&c, 400, 300).unwrap());
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let mut c = every_kind();
        c.series[1].kind = SeriesKind::Line {
            x: vec![1.0, 2.0],
            y: vec![1.0],
            dashed: false,
        };
        let e = chart_svg(&c, 600, 400).unwrap_err().to_string();
        assert!(e.contains("`y` has 1 values but `x` has 2"), "{e}");
        let c = every_kind();
        assert!(chart_svg(&c, 60, 40).is_err());
        assert!(chart_svg(&c, 0, 0).is_err());
    }

    #[test]
    fn equal_aspect_gives_equal_scales() {
        let (x, y) = equalise((0.0, 10.0), (0.0, 1.0), 500.0, 250.0);
        // 10 units over 500 px: 0.02 per px on both axes, y centred on 0.5.
        assert!((x.1 - x.0 - 10.0).abs() < 1e-12);
        assert!(
            (y.1 - y.0 - 5.0).abs() < 1e-12 && (y.0 + 2.0).abs() < 1e-12,
            "{y:?}"
        );
        // End to end: the drawn plot area has equal pixels per unit.
        let c = Chart {
            title: "square".into(),
            x_label: "x [mm]".into(),
            y_label: "y [mm]".into(),
            series: vec![Series {
                label: String::new(),
                color: 0,
                kind: SeriesKind::Polygon {
                    x: vec![0.0, 1.0, 1.0, 0.0],
                    y: vec![0.0, 0.0, 1.0, 1.0],
                    filled: false,
                },
            }],
            x_range: None,
            y_range: None,
            equal_aspect: true,
            note: None,
        };
        let svg = chart_svg(&c, 700, 400).unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let outline = doc
            .descendants()
            .find(|n| n.has_tag_name("polyline") && n.attribute("stroke-width") == Some("2"))
            .unwrap();
        let pts: Vec<(f64, f64)> = outline
            .attribute("points")
            .unwrap()
            .split_whitespace()
            .map(|p| {
                let (a, b) = p.split_once(',').unwrap();
                (a.parse().unwrap(), b.parse().unwrap())
            })
            .collect();
        let w = (pts[1].0 - pts[0].0).abs();
        let h = (pts[2].1 - pts[1].1).abs();
        assert!(
            w > 100.0 && (w - h).abs() <= 2.0,
            "unit square drawn {w} x {h} px"
        );
    }

    #[test]
    fn tick_labels_have_just_enough_digits() {
        assert_eq!(format_tick(0.30000000000000004, 0.1, 1.0), "0.3");
        assert_eq!(format_tick(-1e-17, 0.1, 1.0), "0.0");
        assert_eq!(format_tick(250.0, 50.0, 500.0), "250");
        assert_eq!(format_tick(0.0025, 0.0005, 0.004), "0.0025");
        assert_eq!(format_tick(0.00015, 0.00005, 0.0003), "1.5e-4");
        assert_eq!(format_tick(2.5e6, 5e5, 3e6), "2.5e6");
        assert_eq!(format_tick(0.0, 5e4, 1e5), "0");
        assert_eq!(format_tick(0.0, 0.5, 1.0), "0.0");
    }

    #[test]
    fn x_ticks_do_not_overlap_on_narrow_charts() {
        // Long labels (1.000002e6 style) on a narrow plot: ticks are thinned until they fit.
        let ticks = fit_ticks((1_000_000.0, 1_000_010.0), 150.0, |labels| {
            labels.iter().map(|s| text_width(s, TICK_PX) + 14.0).sum()
        });
        let labels = tick_labels(&ticks);
        let total: f64 = labels.iter().map(|s| text_width(s, TICK_PX) + 14.0).sum();
        assert!(
            ticks.len() >= 2 && (ticks.len() == 2 || total <= 150.0),
            "{labels:?}"
        );
    }

    #[test]
    fn out_of_range_data_stays_inside_the_clip() {
        let mut c = every_kind();
        c.x_range = Some((2.0, 4.0));
        c.y_range = Some((-1.0, 1.0));
        let svg = chart_svg(&c, 600, 400).unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let group = doc
            .descendants()
            .find(|n| n.attribute("clip-path") == Some("url(#plot-area)"))
            .unwrap();
        // Every data element is inside the clipped group.
        let inside = group
            .descendants()
            .filter(|n| n.has_tag_name("polygon"))
            .count();
        let all = doc
            .descendants()
            .filter(|n| n.has_tag_name("polygon"))
            .count();
        assert!(inside > 0 && inside == all);
    }

    #[test]
    fn legend_wraps_into_rows() {
        let labels = ["aaaaaaaaaa"; 5];
        // Each entry: 26 + 4 + 10 x 12 x 0.62 + 18 = 122.4 px; 300 px hold two per row.
        let rows = legend_rows(&labels, 300.0);
        assert_eq!(rows.iter().map(Vec::len).collect::<Vec<_>>(), [2, 2, 1]);
        assert_eq!(
            wrap("one two three", 8.0 * 11.0 * 0.62, 11.0),
            ["one two", "three"]
        );
    }
}
