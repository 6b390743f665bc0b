//! Drawing each series kind into the data layer (points with error bars, lines, bands, segment
//! sets, polygons, labelled markers), the values each needs visible, and its legend sample.
//!
//! Hand-written on plotters' elements: the series kinds are the reports' own.

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{draw_err, font, px, Series, SeriesKind, LEGEND_PX, LEGEND_SAMPLE};
use crate::error::{Error, Result};
use crate::report::{palette, text_width, xml_clean};

/// All x values of a series (non-finite ones included; the caller filters).
pub(super) fn xs(kind: &SeriesKind) -> Vec<f64> {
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
        SeriesKind::Line { y, .. } | SeriesKind::Polygon { y, .. } => y.clone(),
        SeriesKind::Band { lo, hi, .. } => lo.iter().chain(hi).copied().collect(),
        SeriesKind::Segments { pairs } => pairs.iter().flat_map(|(a, b)| [a.1, b.1]).collect(),
        SeriesKind::Marker { y, .. } => vec![*y],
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
pub(in crate::report) fn draw_marker(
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
