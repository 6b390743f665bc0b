//! Drawing each series kind into the data layer (points with error bars, lines, bands, segment
//! sets, polygons, labelled markers), the values each needs visible, and its legend sample.
//!
//! Hand-written on plotters' elements: the series kinds are the reports' own.

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::{draw_err, px, Axis, Series, SeriesKind, Shape, LEGEND_SAMPLE};
use crate::error::{Error, Result};
use crate::report::palette;

/// All x values of a series (non-finite ones included; the caller filters).
pub(super) fn xs(kind: &SeriesKind) -> Vec<f64> {
    match kind {
        SeriesKind::Points { x, .. }
        | SeriesKind::Line { x, .. }
        | SeriesKind::Band { x, .. }
        | SeriesKind::Polygon { x, .. }
        | SeriesKind::Symbols { x, .. } => x.clone(),
        SeriesKind::Segments { pairs } | SeriesKind::Arrows { pairs } => {
            pairs.iter().flat_map(|(a, b)| [a.0, b.0]).collect()
        }
        SeriesKind::Marker { x, .. } => vec![*x],
        SeriesKind::Span { .. } => Vec::new(),
    }
}

/// All y values a series needs visible, error-bar ends included.
pub(super) fn ys(kind: &SeriesKind) -> Vec<f64> {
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
        SeriesKind::Line { y, .. }
        | SeriesKind::Polygon { y, .. }
        | SeriesKind::Symbols { y, .. } => y.clone(),
        SeriesKind::Band { lo, hi, .. } => lo.iter().chain(hi).copied().collect(),
        SeriesKind::Segments { pairs } | SeriesKind::Arrows { pairs } => {
            pairs.iter().flat_map(|(a, b)| [a.1, b.1]).collect()
        }
        SeriesKind::Marker { y, .. } => vec![*y],
        SeriesKind::Span { .. } => Vec::new(),
    }
}

/// Checks that the parallel vectors of a series have equal lengths.
pub(super) fn check_lengths(s: &Series) -> Result<()> {
    let lens: Vec<(&str, usize)> = match &s.kind {
        SeriesKind::Points { x, y, yerr } => {
            let mut v = vec![("x", x.len()), ("y", y.len())];
            if let Some(e) = yerr {
                v.push(("yerr", e.len()));
            }
            v
        }
        SeriesKind::Line { x, y, .. }
        | SeriesKind::Polygon { x, y, .. }
        | SeriesKind::Symbols { x, y, .. } => {
            vec![("x", x.len()), ("y", y.len())]
        }
        SeriesKind::Band { x, lo, hi } => vec![("x", x.len()), ("lo", lo.len()), ("hi", hi.len())],
        SeriesKind::Segments { .. }
        | SeriesKind::Arrows { .. }
        | SeriesKind::Marker { .. }
        | SeriesKind::Span { .. } => Vec::new(),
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
pub(super) fn draw_series(ctx: &mut Ctx, s: &Series) -> Result<()> {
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
        SeriesKind::Marker { x, y, .. } => {
            if x.is_finite() && y.is_finite() {
                draw_marker(ctx, (*x, *y), color)?;
            }
        }
        SeriesKind::Symbols { x, y, shape } => {
            let at = x
                .iter()
                .zip(y)
                .filter(|(x, y)| x.is_finite() && y.is_finite());
            draw_symbols(
                ctx.plotting_area(),
                at.map(|(&x, &y)| (x, y)),
                *shape,
                color,
            )?;
        }
        SeriesKind::Arrows { pairs } => {
            let style = color.stroke_width(2);
            for &(tail, head) in pairs
                .iter()
                .filter(|(a, b)| [a.0, a.1, b.0, b.1].iter().all(|v| v.is_finite()))
            {
                // The head is drawn in pixels, so it keeps its size on any axis scale.
                let (t, h) = (ctx.backend_coord(&tail), ctx.backend_coord(&head));
                let (dx, dy) = (f64::from(h.0 - t.0), f64::from(h.1 - t.1));
                let len = dx.hypot(dy);
                ctx.draw_series(std::iter::once(PathElement::new(vec![tail, head], style)))
                    .map_err(draw_err)?;
                if len > 0.0 {
                    let (ux, uy) = (dx / len, dy / len);
                    let wing = |side: f64| {
                        (
                            px(-8.0 * ux - side * 4.5 * uy),
                            px(-8.0 * uy + side * 4.5 * ux),
                        )
                    };
                    let head_shape = EmptyElement::at(head)
                        + Polygon::new(vec![(0, 0), wing(1.0), wing(-1.0)], color.filled());
                    ctx.draw_series(std::iter::once(head_shape))
                        .map_err(draw_err)?;
                }
            }
        }
        SeriesKind::Span { axis, from, to } => {
            let (xr, yr) = (ctx.x_range(), ctx.y_range());
            let clamp = |v: f64, r: &std::ops::Range<f64>| v.clamp(r.start, r.end);
            let corners = match axis {
                Axis::X => [(clamp(*from, &xr), yr.start), (clamp(*to, &xr), yr.end)],
                Axis::Y => [(xr.start, clamp(*from, &yr)), (xr.end, clamp(*to, &yr))],
            };
            if !from.is_nan() && !to.is_nan() && from < to {
                ctx.draw_series(std::iter::once(Rectangle::new(
                    corners,
                    color.mix(0.15).filled(),
                )))
                .map_err(draw_err)?;
            }
        }
    }
    Ok(())
}

/// Draws a [`Shape`] marker (about 8 px across) at each of `at` on `area`, which is the plot
/// (data coordinates) or the legend strip (pixels).
fn draw_symbols<DB, CT>(
    area: &DrawingArea<DB, CT>,
    at: impl Iterator<Item = CT::From>,
    shape: Shape,
    color: RGBColor,
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    CT: plotters::coord::CoordTranslate,
    CT::From: Clone,
{
    let line = color.stroke_width(2);
    for p in at {
        let base = EmptyElement::at(p);
        let r = match shape {
            Shape::Disc => area.draw(&(base + Circle::new((0, 0), 3, color.filled()))),
            Shape::Ring => area.draw(&(base + Circle::new((0, 0), 5, line))),
            Shape::Cross => area.draw(
                &(base
                    + PathElement::new(vec![(-4, -4), (4, 4)], line)
                    + PathElement::new(vec![(-4, 4), (4, -4)], line)),
            ),
            Shape::Triangle => {
                area.draw(&(base + Polygon::new(vec![(0, -5), (5, 4), (-5, 4)], color.filled())))
            }
            Shape::Square => {
                area.draw(&(base + Rectangle::new([(-4, -4), (4, 4)], color.filled())))
            }
            Shape::Diamond => area.draw(
                &(base + Polygon::new(vec![(0, -5), (5, 0), (0, 5), (-5, 0)], color.filled())),
            ),
        };
        r.map_err(draw_err)?;
    }
    Ok(())
}

/// A ringed cross at `at`. Its text is in the legend: a label beside the point would cover the
/// data around it.
pub(in crate::report) fn draw_marker(ctx: &mut Ctx, at: (f64, f64), color: RGBColor) -> Result<()> {
    let ring = ShapeStyle::from(&color).stroke_width(2);
    let element = EmptyElement::at(at)
        + Circle::new((0, 0), 6, WHITE.filled())
        + Circle::new((0, 0), 6, ring)
        + PathElement::new(vec![(-9, 0), (9, 0)], ring)
        + PathElement::new(vec![(0, -9), (0, 9)], ring);
    ctx.draw_series(std::iter::once(element))
        .map_err(draw_err)?;
    Ok(())
}

/// The legend sample of a series kind, drawn in a 26 × 14 px box whose left-middle is `(x, y)`.
pub(super) fn legend_sample(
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
        SeriesKind::Symbols { shape, .. } => {
            return draw_symbols(root, std::iter::once((x + w / 2, y)), *shape, color);
        }
        SeriesKind::Arrows { .. } => {
            root.draw(&PathElement::new(vec![(x, y), (x + w - 6, y)], line))
                .map_err(draw_err)?;
            root.draw(&Polygon::new(
                vec![(x + w, y), (x + w - 8, y - 4), (x + w - 8, y + 4)],
                color.filled(),
            ))
        }
        SeriesKind::Span { .. } => root.draw(&Rectangle::new(
            [(x, y - 6), (x + w, y + 6)],
            color.mix(0.15).filled(),
        )),
        SeriesKind::Marker { .. } => return marker_sample(root, color, x, y),
    };
    r.map_err(draw_err)
}

/// The legend sample of a marker (a ringed cross), also used by heatmaps.
pub(in crate::report) fn marker_sample(
    root: &DrawingArea<SVGBackend, Shift>,
    color: RGBColor,
    x: i32,
    y: i32,
) -> Result<()> {
    let line = color.stroke_width(2);
    let c = (x + px(LEGEND_SAMPLE) / 2, y);
    root.draw(&Circle::new(c, 5, line)).map_err(draw_err)?;
    root.draw(&PathElement::new(vec![(c.0 - 8, y), (c.0 + 8, y)], line))
        .map_err(draw_err)?;
    root.draw(&PathElement::new(vec![(c.0, y - 7), (c.0, y + 7)], line))
        .map_err(draw_err)
}
