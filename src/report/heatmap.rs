//! Heatmaps of a scalar over a grid (a cost landscape over two parameters), with a colour bar.
//!
//! `x` and `y` are cell centres; cell edges are the midpoints between neighbours, with the outer
//! cells as wide as their inner neighbour's half-spacing on both sides, so that a non-uniform
//! grid draws without gaps or overlaps. The colour map is viridis, hand-interpolated from nine
//! anchors because plotters' `colormaps` feature is not enabled; non-finite cells are grey.
//!
//! Constraints are drawn, not hidden: every cell with a value keeps its colour, the cells a
//! constraint excludes are drawn pale, and each constraint's boundary is a contour line named in
//! the legend. The contour is marching squares on the constraint's signed *margin* over the cell
//! centres (> 0 excluded), with the crossing placed by linear interpolation between centres,
//! rather than the staircase of the excluded cells' edges: a cell edge is only where the grid
//! happens to stop, while the margin's zero is where the limit is, located to second order in
//! the grid spacing. Since the margin changes sign between an allowed and an excluded centre,
//! the line always separates the two, so it agrees with the pale cells. The colour bar spans every
//! value drawn, the marker's included: an optimum refined off the grid may beat every cell.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::FontTransform;

use super::chart::{
    axis_range, draw_err, draw_marker, font, marker_sample, px, splice_clipped, tick_labels, Frame,
    Layout,
};
use super::{palette, text_width, xml_clean};
use crate::error::{Error, Result};

/// A heatmap of `z` over the grid `x` × `y`.
#[derive(Debug, Clone, PartialEq)]
pub struct Heatmap {
    /// Title above the plot.
    pub title: String,
    /// x-axis label including its unit.
    pub x_label: String,
    /// y-axis label including its unit.
    pub y_label: String,
    /// Colour-bar label including its unit.
    pub z_label: String,
    /// Cell centres along x, strictly increasing.
    pub x: Vec<f64>,
    /// Cell centres along y, strictly increasing.
    pub y: Vec<f64>,
    /// Values, `z[iy][ix]`; non-finite cells (no value) are drawn grey.
    pub z: Vec<Vec<f64>>,
    /// Constraints over the same grid: each boundary is a contour named in the legend, and the
    /// cells any of them excludes are drawn pale.
    pub constraints: Vec<MapConstraint>,
    /// A highlighted point, e.g. the optimum; its value is inside the colour bar's range.
    pub marker: Option<MapMarker>,
    /// Caption under the plot, wrapped to its width.
    pub note: Option<String>,
}

/// A constraint drawn on a [`Heatmap`].
#[derive(Debug, Clone, PartialEq)]
pub struct MapConstraint {
    /// Legend text naming what is allowed, e.g. `"power ≤ 40 mW"`.
    pub label: String,
    /// Signed margin at each cell centre, `margin[iy][ix]`: > 0 excluded, ≤ 0 allowed (e.g.
    /// power − cap); non-finite where unknown. Its zero is the drawn boundary.
    pub margin: Vec<Vec<f64>>,
}

/// The highlighted point of a [`Heatmap`].
#[derive(Debug, Clone, PartialEq)]
pub struct MapMarker {
    /// Abscissa.
    pub x: f64,
    /// Ordinate.
    pub y: f64,
    /// Its value, in `z`'s unit (non-finite: none).
    pub z: f64,
    /// Legend text.
    pub text: String,
}

/// One legend entry of a heatmap, in the order drawn.
enum Entry {
    Marker,
    Boundary(usize),
    Excluded,
    NoValue,
}

impl Heatmap {
    /// Whether any constraint excludes cell `(ix, iy)`.
    fn excluded(&self, ix: usize, iy: usize) -> bool {
        self.constraints.iter().any(|c| {
            c.margin
                .get(iy)
                .and_then(|r| r.get(ix))
                .is_some_and(|&m| m > 0.0)
        })
    }

    /// The marker against the grid, for a caption, from the drawn numbers: the node nearest the
    /// marker with its value and the constraints it breaks, and the node of highest value that
    /// none excludes, written with `units` and `decimals` of x, y and z. Empty without a marker.
    pub fn marker_note(&self, units: [&str; 3], decimals: [usize; 3]) -> String {
        let Some(m) = &self.marker else {
            return String::new();
        };
        let [dx, dy, dz] = decimals;
        let [ux, uy, uz] = units;
        let node = |ix: usize, iy: usize| {
            format!(
                "{:.dz$} {uz} at {:.dx$} {ux}, {:.dy$} {uy}",
                self.z[iy][ix], self.x[ix], self.y[iy]
            )
        };
        let nearest = |grid: &[f64], v: f64| {
            (0..grid.len()).min_by(|&a, &b| (grid[a] - v).abs().total_cmp(&(grid[b] - v).abs()))
        };
        let cells = (0..self.y.len()).flat_map(|iy| (0..self.x.len()).map(move |ix| (ix, iy)));
        let best = cells
            .filter(|&(ix, iy)| self.z[iy][ix].is_finite() && !self.excluded(ix, iy))
            .max_by(|a, b| self.z[a.1][a.0].total_cmp(&self.z[b.1][b.0]));
        let mut text = String::new();
        if let (Some(ix), Some(iy)) = (nearest(&self.x, m.x), nearest(&self.y, m.y)) {
            let broken: Vec<&str> = self
                .constraints
                .iter()
                .filter(|c| c.margin[iy][ix] > 0.0)
                .map(|c| c.label.as_str())
                .collect();
            text = format!("Nearest grid node: {}", node(ix, iy));
            text += &match (broken.is_empty(), best == Some((ix, iy))) {
                (true, true) => ", the highest within the limits.".to_string(),
                (true, false) => ", within the limits.".to_string(),
                (false, _) => format!(", which breaks {}.", broken.join(" and ")),
            };
            if best == Some((ix, iy)) {
                return text;
            }
            text += " ";
        }
        if let Some((ix, iy)) = best {
            text += &format!("Highest node within the limits: {}.", node(ix, iy));
        }
        text
    }
}

/// Viridis (van der Walt & Smith, matplotlib 2.0) at z = 0, 1/8, …, 1.
const VIRIDIS: [(u8, u8, u8); 9] = [
    (68, 1, 84),
    (72, 40, 120),
    (62, 73, 137),
    (49, 104, 142),
    (38, 130, 142),
    (31, 158, 137),
    (53, 183, 121),
    (110, 206, 88),
    (253, 231, 37),
];

const BAR_GAP: f64 = 14.0;
const BAR_W: f64 = 16.0;
const TICK_PX: f64 = 12.0;
const DESC_PX: f64 = 13.0;
/// Width of a legend sample (the charts' legend sample box).
const SAMPLE_W: i32 = 26;

/// The viridis colour at `t` in [0, 1] (clamped).
fn viridis(t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let pos = t * (VIRIDIS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(VIRIDIS.len() - 2);
    let f = pos - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |a: u8, b: u8| (f64::from(a) + f * (f64::from(b) - f64::from(a))).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Cell edges around the strictly increasing centres `c` (one more edge than centres).
fn edges(c: &[f64]) -> Vec<f64> {
    match c {
        [] => Vec::new(),
        [only] => {
            let half = if *only == 0.0 { 0.5 } else { 0.05 * only.abs() };
            vec![only - half, only + half]
        }
        [first, second, ..] => {
            let mut e = Vec::with_capacity(c.len() + 1);
            e.push(first - 0.5 * (second - first));
            e.extend(c.windows(2).map(|w| 0.5 * (w[0] + w[1])));
            if let [.., a, b] = c {
                e.push(b + 0.5 * (b - a));
            }
            e
        }
    }
}

/// Checks that `v` is non-empty, finite and strictly increasing.
fn check_axis(v: &[f64], name: &str) -> Result<()> {
    if v.is_empty() {
        return Err(Error::Invalid(format!("heatmap: `{name}` is empty")));
    }
    if let Some(bad) = v.iter().find(|a| !a.is_finite()) {
        return Err(Error::Invalid(format!("heatmap: `{name}` contains {bad}")));
    }
    if let Some(w) = v.windows(2).find(|w| w[1] <= w[0]) {
        return Err(Error::Invalid(format!(
            "heatmap: `{name}` must be strictly increasing, but {} is followed by {}",
            w[0], w[1]
        )));
    }
    Ok(())
}

/// Checks that `m` (named `what`) is `ny` rows of `nx` values.
fn check_shape(m: &[Vec<f64>], what: &str, nx: usize, ny: usize) -> Result<()> {
    if m.len() != ny {
        return Err(Error::Invalid(format!(
            "heatmap: {what} has {} rows but `y` has {ny} values",
            m.len()
        )));
    }
    if let Some((iy, row)) = m.iter().enumerate().find(|(_, r)| r.len() != nx) {
        return Err(Error::Invalid(format!(
            "heatmap: row {iy} of {what} has {} values but `x` has {nx}",
            row.len()
        )));
    }
    Ok(())
}

/// The colour bar's range: every finite value of `z` and the marker's, exactly (no margin);
/// `(0, 1)` when there is none.
fn colour_range(map: &Heatmap) -> Result<(f64, f64)> {
    let marked = map.marker.as_ref().map(|m| m.z);
    let finite = map
        .z
        .iter()
        .flatten()
        .copied()
        .chain(marked)
        .filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    // Passed as a given range, which widens it when all values are equal.
    if lo <= hi {
        axis_range(Some((lo, hi)), "z", std::iter::empty())
    } else {
        Ok((0.0, 1.0))
    }
}

/// `c` mixed 60 % towards white: an excluded cell, still showing its value's hue.
fn pale(c: RGBColor) -> RGBColor {
    let mix = |v: u8| (f64::from(v) + 0.6 * (255.0 - f64::from(v))).round() as u8;
    RGBColor(mix(c.0), mix(c.1), mix(c.2))
}

/// The colour of constraint `k`'s boundary (drawn over a white casing, so that it shows on
/// dark and light cells alike).
fn boundary_color(k: usize) -> RGBColor {
    [BLACK, palette(4), palette(0), palette(2)][k % 4]
}

const NO_VALUE: RGBColor = RGBColor(190, 190, 190);

/// Renders `map` as a standalone SVG document of `width` × `height` pixels, with a colour bar
/// labelled `z_label` on the right, the constraints' boundaries and the marker.
///
/// # Errors
/// [`Error::Invalid`] when `x` or `y` is empty, not finite or not strictly increasing, when `z`
/// or a margin is not `y.len()` rows of `x.len()` values, when the size leaves no room, or
/// plotters fails.
pub fn heatmap_svg(map: &Heatmap, width: u32, height: u32) -> Result<String> {
    check_axis(&map.x, "x")?;
    check_axis(&map.y, "y")?;
    let (nx, ny) = (map.x.len(), map.y.len());
    check_shape(&map.z, "`z`", nx, ny)?;
    for c in &map.constraints {
        check_shape(&c.margin, &format!("the margin of `{}`", c.label), nx, ny)?;
    }
    let (ex, ey) = (edges(&map.x), edges(&map.y));
    let x = (ex.first().copied(), ex.last().copied());
    let y = (ey.first().copied(), ey.last().copied());
    let (Some(x0), Some(x1), Some(y0), Some(y1)) = (x.0, x.1, y.0, y.1) else {
        return Err(Error::Invalid("heatmap: empty grid".into()));
    };
    let z = colour_range(map)?;
    let excluded = |ix: usize, iy: usize| map.excluded(ix, iy);
    let cell = |ix: usize, iy: usize| map.z[iy][ix];
    let cells = || (0..ny).flat_map(move |iy| (0..nx).map(move |ix| (ix, iy)));
    let contours: Vec<Vec<Vec<(f64, f64)>>> = map
        .constraints
        .iter()
        .map(|c| contour(&map.x, &map.y, &c.margin))
        .collect();

    let z_ticks = colour_ticks(z, f64::from(height) * 0.6);
    let z_labels = tick_labels(&z_ticks);
    let widest = z_labels
        .iter()
        .map(|s| text_width(s, TICK_PX))
        .fold(0.0, f64::max);
    let reserve = BAR_GAP + BAR_W + 6.0 + widest + 8.0 + DESC_PX * 1.4;
    // Texts go in a legend below the plot, never over the cells.
    let mut entries = Vec::new();
    let mut legend: Vec<String> = Vec::new();
    if let Some(m) = &map.marker {
        entries.push(Entry::Marker);
        legend.push(m.text.clone());
    }
    for (k, c) in map.constraints.iter().enumerate() {
        entries.push(Entry::Boundary(k));
        legend.push(format!("boundary of {}", c.label));
    }
    if cells().any(|(ix, iy)| excluded(ix, iy) && cell(ix, iy).is_finite()) {
        entries.push(Entry::Excluded);
        legend.push("pale: outside the limits".into());
    }
    if cells().any(|(ix, iy)| !cell(ix, iy).is_finite()) {
        entries.push(Entry::NoValue);
        legend.push("grey: no value".into());
    }
    let legend: Vec<&str> = legend.iter().map(String::as_str).collect();
    let frame = Frame {
        width: f64::from(width),
        height: f64::from(height),
        title: &map.title,
        x_label: &map.x_label,
        y_label: &map.y_label,
        legend: &legend,
        note: map.note.as_deref(),
    };
    let layout = Layout::with_reserve(&frame, (x0, x1), (y0, y1), false, reserve)?;

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut ctx = layout.build(&root)?;
        layout.draw_mesh(&mut ctx, &frame)?;
        layout.draw_title_legend_note(&root, &frame, |x, y, i| match entries.get(i) {
            Some(Entry::Marker) => marker_sample(&root, palette(1), x, y),
            Some(Entry::Boundary(k)) => {
                for (color, w) in [(WHITE, 4), (boundary_color(*k), 2)] {
                    root.draw(&PathElement::new(
                        vec![(x, y), (x + SAMPLE_W, y)],
                        color.stroke_width(w),
                    ))
                    .map_err(draw_err)?;
                }
                Ok(())
            }
            Some(e @ (Entry::Excluded | Entry::NoValue)) => {
                let fill = match e {
                    Entry::Excluded => pale(viridis(0.5)),
                    _ => NO_VALUE,
                };
                let corners = [(x + 4, y - 6), (x + SAMPLE_W - 4, y + 6)];
                root.draw(&Rectangle::new(corners, fill.filled()))
                    .map_err(draw_err)?;
                root.draw(&Rectangle::new(corners, RGBColor(120, 120, 120)))
                    .map_err(draw_err)
            }
            None => Ok(()),
        })?;
        let (xr, yr) = ctx.plotting_area().get_pixel_range();
        let left = f64::from(xr.end) + BAR_GAP;
        let (top, bottom) = (f64::from(yr.start), f64::from(yr.end));
        // The bar as 64 bands, so the gradient is smooth without an SVG gradient element.
        let n = 64;
        for k in 0..n {
            let t0 = k as f64 / n as f64;
            let t1 = (k + 1) as f64 / n as f64;
            let yb = bottom - t0 * (bottom - top);
            let yt = bottom - t1 * (bottom - top);
            root.draw(&Rectangle::new(
                [(px(left), px(yt)), (px(left + BAR_W), px(yb))],
                viridis(0.5 * (t0 + t1)).filled(),
            ))
            .map_err(draw_err)?;
        }
        root.draw(&Rectangle::new(
            [(px(left), px(top)), (px(left + BAR_W), px(bottom))],
            RGBColor(60, 60, 60),
        ))
        .map_err(draw_err)?;
        let label_style = font(TICK_PX, BLACK).pos(Pos::new(HPos::Left, VPos::Center));
        for (t, label) in z_ticks.iter().zip(&z_labels) {
            let yp = bottom - (t - z.0) / (z.1 - z.0) * (bottom - top);
            let right = left + BAR_W;
            root.draw(&PathElement::new(
                vec![(px(right), px(yp)), (px(right + 4.0), px(yp))],
                RGBColor(60, 60, 60),
            ))
            .map_err(draw_err)?;
            root.draw_text(label, &label_style, (px(right + 6.0), px(yp)))
                .map_err(draw_err)?;
        }
        let desc_style = font(DESC_PX, BLACK)
            .transform(FontTransform::Rotate270)
            .pos(Pos::new(HPos::Center, VPos::Top));
        root.draw_text(
            &xml_clean(&map.z_label),
            &desc_style,
            (
                px(left + BAR_W + 6.0 + widest + 8.0),
                px(0.5 * (top + bottom)),
            ),
        )
        .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }

    let mut data = String::new();
    let clip = {
        let root = SVGBackend::with_string(&mut data, (width, height)).into_drawing_area();
        let mut ctx = layout.build(&root)?;
        let rects = cells().map(|(ix, iy)| {
            let v = cell(ix, iy);
            let color = match (v.is_finite(), excluded(ix, iy)) {
                (false, _) => NO_VALUE,
                (true, false) => viridis((v - z.0) / (z.1 - z.0)),
                (true, true) => pale(viridis((v - z.0) / (z.1 - z.0))),
            };
            Rectangle::new([(ex[ix], ey[iy]), (ex[ix + 1], ey[iy + 1])], color.filled())
        });
        ctx.draw_series(rects).map_err(draw_err)?;
        for (k, lines) in contours.iter().enumerate() {
            for (color, w) in [(WHITE, 4), (boundary_color(k), 2)] {
                let paths = lines
                    .iter()
                    .map(|l| PathElement::new(l.clone(), color.stroke_width(w)));
                ctx.draw_series(paths).map_err(draw_err)?;
            }
        }
        if let Some(m) = &map.marker {
            if m.x.is_finite() && m.y.is_finite() {
                draw_marker(&mut ctx, (m.x, m.y), palette(1))?;
            }
        }
        root.present().map_err(draw_err)?;
        ctx.plotting_area().get_pixel_range()
    };
    splice_clipped(&mut svg, &data, clip)
}

/// One edge between two neighbouring cell centres: `(vertical, ix, iy)` runs from centre
/// `(ix, iy)` to `(ix + 1, iy)` (horizontal) or to `(ix, iy + 1)` (vertical).
type EdgeId = (bool, usize, usize);

/// The boundary `margin = 0` over the cell centres `x` × `y`, as polylines in data coordinates:
/// marching squares, each crossing linearly interpolated along its edge, the segments joined
/// into lines (closed loops end where they start). Squares with a non-finite corner are skipped.
/// A saddle (excluded corners diagonally opposite) is resolved by the mean of its corners.
fn contour(x: &[f64], y: &[f64], margin: &[Vec<f64>]) -> Vec<Vec<(f64, f64)>> {
    let value = |ix: usize, iy: usize| margin.get(iy).and_then(|r| r.get(ix)).copied();
    let mut points: std::collections::BTreeMap<EdgeId, (f64, f64)> = Default::default();
    let mut segments: Vec<[EdgeId; 2]> = Vec::new();
    for iy in 0..y.len().saturating_sub(1) {
        for ix in 0..x.len().saturating_sub(1) {
            let corners = [(ix, iy), (ix + 1, iy), (ix + 1, iy + 1), (ix, iy + 1)];
            let Some(v) = corners
                .iter()
                .map(|&(i, j)| value(i, j).filter(|v| v.is_finite()))
                .collect::<Option<Vec<f64>>>()
            else {
                continue;
            };
            let inside: Vec<bool> = v.iter().map(|&m| m > 0.0).collect();
            // Edges of the square in order bottom, right, top, left: corner k to corner k + 1.
            let ids: [EdgeId; 4] = [
                (false, ix, iy),
                (true, ix + 1, iy),
                (false, ix, iy + 1),
                (true, ix, iy),
            ];
            let crossed: Vec<usize> = (0..4)
                .filter(|&k| inside[k] != inside[(k + 1) % 4])
                .collect();
            for &k in &crossed {
                let (a, b) = (k, (k + 1) % 4);
                let (p, q) = (corners[a], corners[b]);
                let t = v[a] / (v[a] - v[b]);
                let at = |i: usize, j: usize| (x[i], y[j]);
                let (pa, pb) = (at(p.0, p.1), at(q.0, q.1));
                points
                    .entry(ids[k])
                    .or_insert((pa.0 + t * (pb.0 - pa.0), pa.1 + t * (pb.1 - pa.1)));
            }
            match crossed.as_slice() {
                [a, b] => segments.push([ids[*a], ids[*b]]),
                [_, _, _, _] => {
                    // Corner 0's side holds the centre: corners 1 and 3 are cut off; else 0 and 2.
                    let centre = v.iter().sum::<f64>() / 4.0 > 0.0;
                    if centre == inside[0] {
                        segments.push([ids[0], ids[1]]);
                        segments.push([ids[2], ids[3]]);
                    } else {
                        segments.push([ids[3], ids[0]]);
                        segments.push([ids[1], ids[2]]);
                    }
                }
                _ => {}
            }
        }
    }
    join(&segments)
        .into_iter()
        .map(|line| line.iter().filter_map(|e| points.get(e).copied()).collect())
        .collect()
}

/// The segments (pairs of edges) chained into lines through shared edges, in a deterministic
/// order; an edge is shared by at most two segments.
fn join(segments: &[[EdgeId; 2]]) -> Vec<Vec<EdgeId>> {
    let mut at: std::collections::BTreeMap<EdgeId, Vec<usize>> = Default::default();
    for (i, s) in segments.iter().enumerate() {
        for e in s {
            at.entry(*e).or_default().push(i);
        }
    }
    let mut used = vec![false; segments.len()];
    // The unused segment at edge `e`, and the edge at its other end.
    let next = |e: EdgeId, used: &mut Vec<bool>| -> Option<EdgeId> {
        let i = *at.get(&e)?.iter().find(|&&i| !used[i])?;
        used[i] = true;
        let [a, b] = segments[i];
        Some(if a == e { b } else { a })
    };
    let mut lines = Vec::new();
    // Open lines first, from their ends (edges of one segment only), then closed loops.
    let ends: Vec<EdgeId> = at
        .iter()
        .filter(|(_, v)| v.len() == 1)
        .map(|(e, _)| *e)
        .collect();
    let loops: Vec<EdgeId> = segments.iter().map(|s| s[0]).collect();
    for start in ends.into_iter().chain(loops) {
        let mut line = vec![start];
        let mut e = start;
        while let Some(n) = next(e, &mut used) {
            line.push(n);
            e = n;
        }
        if line.len() > 1 {
            lines.push(line);
        }
    }
    lines
}

/// Colour-bar ticks: plotters' key points on `z` thinned until rows of labels fit `length` px.
fn colour_ticks(z: (f64, f64), length: f64) -> Vec<f64> {
    use plotters::coord::ranged1d::Ranged;
    let coord = plotters::coord::types::RangedCoordf64::from(z.0..z.1);
    let max_n = ((length / (TICK_PX * 2.2)).floor() as usize).clamp(2, 10);
    coord.key_points(max_n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::chart::tests::texts;

    fn landscape() -> Heatmap {
        let x: Vec<f64> = (0..15).map(|i| 1.0 + f64::from(i) * 0.5).collect();
        let y: Vec<f64> = (0..10).map(|i| 10.0 + f64::from(i) * 3.0).collect();
        let z = y
            .iter()
            .map(|y| {
                x.iter()
                    .map(|x| (x - 4.0).powi(2) + 0.01 * (y - 25.0).powi(2))
                    .collect()
            })
            .collect();
        Heatmap {
            title: "Cost <landscape> & optimum".into(),
            x_label: "frequency [Hz]".into(),
            y_label: "voltage [kV]".into(),
            z_label: "cost [mm²]".into(),
            x,
            y,
            z,
            constraints: Vec::new(),
            marker: Some(MapMarker {
                x: 4.0,
                y: 25.0,
                z: 0.0,
                text: "best: 4 Hz, 25 kV".into(),
            }),
            note: None,
        }
    }

    #[test]
    fn heatmap_parses_with_labels_and_colour_bar() {
        let svg = heatmap_svg(&landscape(), 640, 420).unwrap();
        let t = texts(&svg);
        for want in [
            "Cost <landscape> & optimum",
            "frequency [Hz]",
            "voltage [kV]",
            "cost [mm²]",
            "best: 4 Hz, 25 kV",
        ] {
            assert!(t.iter().any(|s| s == want), "missing {want:?} in {t:?}");
        }
        let doc = roxmltree::Document::parse(&svg).unwrap();
        // 150 cells plus 64 colour-bar bands, each a filled rect.
        let viridis_rects = doc
            .descendants()
            .filter(|n| n.has_tag_name("rect") && n.attribute("fill") != Some("#FFFFFF"))
            .count();
        assert!(viridis_rects >= 150 + 64, "{viridis_rects}");
        // The colour bar's label is rotated like the y axis label.
        let z = doc
            .descendants()
            .find(|n| n.text().map(str::trim) == Some("cost [mm²]"))
            .unwrap();
        assert!(z
            .attribute("transform")
            .unwrap_or("")
            .starts_with("rotate(270"));
    }

    /// A grid over [-2, 2]² with `circle` excluding the outside of the circle of radius 1.2
    /// about (0.3, -0.2).
    fn circle_map(n: usize) -> Heatmap {
        let c: Vec<f64> = (0..n)
            .map(|i| -2.0 + 4.0 * i as f64 / (n - 1) as f64)
            .collect();
        let r = |x: f64, y: f64| (x - 0.3).hypot(y + 0.2);
        Heatmap {
            title: "circle".into(),
            x_label: "x [m]".into(),
            y_label: "y [m]".into(),
            z_label: "speed [mm/s]".into(),
            z: c.iter()
                .map(|&y| c.iter().map(|&x| 10.0 * (x + y + 4.0)).collect())
                .collect(),
            constraints: vec![MapConstraint {
                label: "power ≤ 2 W".into(),
                margin: c
                    .iter()
                    .map(|&y| c.iter().map(|&x| r(x, y) - 1.2).collect())
                    .collect(),
            }],
            x: c.clone(),
            y: c,
            marker: Some(MapMarker {
                x: 0.3,
                y: -0.2,
                z: 123.4,
                text: "optimum 123.4 mm/s".into(),
            }),
            note: Some("a caption".into()),
        }
    }

    #[test]
    fn a_circular_constraint_gives_a_closed_boundary_on_the_circle() {
        let m = circle_map(21);
        let lines = contour(&m.x, &m.y, &m.constraints[0].margin);
        assert_eq!(lines.len(), 1, "{lines:?}");
        let line = &lines[0];
        // Closed, going round: many points, first = last.
        assert!(line.len() > 20, "{}", line.len());
        assert_eq!(line.first(), line.last());
        for &(x, y) in line {
            let r = (x - 0.3).hypot(y + 0.2);
            // Linear interpolation of r − R between centres 0.2 apart errs by well under 1 %.
            assert!((r - 1.2).abs() < 0.012, "({x}, {y}) at r = {r}");
        }
        // Every quadrant is visited.
        for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
            assert!(line
                .iter()
                .any(|&(x, y)| (x - 0.3) * sx > 0.5 && (y + 0.2) * sy > 0.5));
        }
    }

    #[test]
    fn a_boundary_crossing_the_grid_is_one_open_line() {
        // margin = x − 0.55 over x, y in 0..=4: a vertical line at x = 0.55.
        let c = [0.0, 1.0, 2.0, 3.0, 4.0];
        let margin: Vec<Vec<f64>> = c
            .iter()
            .map(|_| c.iter().map(|x| x - 0.55).collect())
            .collect();
        let lines = contour(&c, &c, &margin);
        assert_eq!(lines.len(), 1);
        assert_eq!(lines[0].len(), 5);
        assert!(lines[0].iter().all(|&(x, _)| (x - 0.55).abs() < 1e-12));
        // A saddle: two diagonal corners excluded, each cut off or joined by the centre's sign.
        let saddle = vec![vec![1.0, -1.0], vec![-1.0, 1.0]];
        assert_eq!(contour(&[0.0, 1.0], &[0.0, 1.0], &saddle).len(), 2);
        // No sign change, no line; a NaN corner skips its square.
        assert!(contour(&c, &c, &vec![vec![-1.0; 5]; 5]).is_empty());
        let mut holed = margin.clone();
        holed[2][0] = f64::NAN;
        assert_eq!(contour(&c, &c, &holed).len(), 2);
    }

    #[test]
    fn constraints_are_contours_in_the_legend_and_excluded_cells_keep_their_values() {
        let m = circle_map(21);
        let svg = heatmap_svg(&m, 640, 480).unwrap();
        let t = texts(&svg);
        for want in [
            "boundary of power ≤ 2 W",
            "pale: outside the limits",
            "optimum 123.4 mm/s",
            "a caption",
        ] {
            assert!(t.iter().any(|s| s == want), "missing {want:?} in {t:?}");
        }
        assert!(!t.iter().any(|s| s == "grey: no value"), "{t:?}");
        let doc = roxmltree::Document::parse(&svg).unwrap();
        // No grey cells: every cell has a value.
        let grey = doc
            .descendants()
            .filter(|n| n.attribute("fill") == Some("#BEBEBE"))
            .count();
        assert_eq!(grey, 0);
        // The boundary, casing and line, is drawn as polylines inside the clipped data layer.
        let clipped = doc
            .descendants()
            .find(|n| n.attribute("clip-path").is_some())
            .unwrap();
        let lines = clipped
            .descendants()
            .filter(|n| n.has_tag_name("polyline") && n.attribute("stroke") == Some("#000000"))
            .count();
        assert!(lines >= 1, "{lines}");
        assert!(svg.len() < 200_000);
    }

    #[test]
    fn the_colour_bar_includes_the_markers_value() {
        let m = circle_map(11);
        // Cells run 0..80 mm/s; the marker's 123.4 is beyond them.
        assert_eq!(colour_range(&m).unwrap(), (0.0, 123.4));
        let t = texts(&heatmap_svg(&m, 640, 480).unwrap());
        assert!(t.iter().any(|s| s == "120"), "{t:?}");
        let mut no_marker = m.clone();
        no_marker.marker = None;
        assert_eq!(colour_range(&no_marker).unwrap(), (0.0, 80.0));
    }

    #[test]
    fn the_marker_note_reads_the_drawn_grid() {
        // Grid 0.2 apart; z = 10·(x + y/2 + 4), outside the circle excluded. The marker at
        // (0.33, −0.21) is nearest the node (0.4, −0.2), inside the circle: 43.0 mm/s. The
        // highest allowed node is the circle's node furthest along x + y/2: (1.4, 0.2), 55.0.
        let mut m = circle_map(21);
        m.z =
            m.y.iter()
                .map(|&y| m.x.iter().map(|&x| 10.0 * (x + 0.5 * y + 4.0)).collect())
                .collect();
        m.marker = Some(MapMarker {
            x: 0.33,
            y: -0.21,
            z: 50.0,
            text: String::new(),
        });
        assert_eq!(
            m.marker_note(["m", "m", "mm/s"], [1, 1, 1]),
            "Nearest grid node: 43.0 mm/s at 0.4 m, -0.2 m, within the limits. Highest node \
             within the limits: 55.0 mm/s at 1.4 m, 0.2 m."
        );
        // A marker on an excluded node names the limit it breaks.
        m.marker = Some(MapMarker {
            x: 2.0,
            y: 2.0,
            z: 1.0,
            text: String::new(),
        });
        assert!(m.marker_note(["m", "m", "mm/s"], [1, 1, 1]).starts_with(
            "Nearest grid node: 70.0 mm/s at 2.0 m, 2.0 m, which breaks power ≤ 2 W."
        ));
        m.marker = None;
        assert_eq!(m.marker_note(["m", "m", "mm/s"], [1, 1, 1]), "");
    }

    #[test]
    fn pale_keeps_the_hue_towards_white() {
        assert_eq!(pale(RGBColor(0, 0, 0)), RGBColor(153, 153, 153));
        assert_eq!(pale(WHITE), WHITE);
    }

    #[test]
    fn viridis_ends_and_middle() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(0.5), RGBColor(38, 130, 142));
        // Halfway between the 1/8 and 2/8 anchors.
        assert_eq!(viridis(0.1875), RGBColor(67, 57, 129));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        assert_eq!(viridis(7.0), viridis(1.0));
    }

    #[test]
    fn edges_enclose_non_uniform_centres() {
        assert_eq!(edges(&[1.0, 2.0, 4.0]), [0.5, 1.5, 3.0, 5.0]);
        assert_eq!(edges(&[10.0]), [9.5, 10.5]);
        assert_eq!(edges(&[0.0]), [-0.5, 0.5]);
    }

    #[test]
    fn degenerate_heatmaps_render() {
        let mut m = landscape();
        m.x = vec![3.0];
        m.y = vec![0.0];
        m.z = vec![vec![2.0]];
        m.marker = Some(MapMarker {
            x: f64::NAN,
            y: 0.0,
            z: f64::NAN,
            text: "nowhere".into(),
        });
        texts(&heatmap_svg(&m, 400, 300).unwrap());
        m.z = vec![vec![f64::NAN]];
        texts(&heatmap_svg(&m, 400, 300).unwrap());
    }

    #[test]
    fn bad_grids_are_errors() {
        let mut m = landscape();
        m.z.pop();
        assert!(heatmap_svg(&m, 640, 420)
            .unwrap_err()
            .to_string()
            .contains("9 rows"));
        let mut m = landscape();
        m.constraints.push(MapConstraint {
            label: "c".into(),
            margin: vec![vec![0.0; 15]; 3],
        });
        assert!(heatmap_svg(&m, 640, 420)
            .unwrap_err()
            .to_string()
            .contains("margin of `c`"));
        let mut m = landscape();
        m.z[3].push(1.0);
        assert!(heatmap_svg(&m, 640, 420)
            .unwrap_err()
            .to_string()
            .contains("row 3"));
        let mut m = landscape();
        m.x.swap(0, 1);
        assert!(heatmap_svg(&m, 640, 420)
            .unwrap_err()
            .to_string()
            .contains("increasing"));
        let mut m = landscape();
        m.y = vec![];
        m.z = vec![];
        assert!(heatmap_svg(&m, 640, 420).is_err());
        assert!(heatmap_svg(&landscape(), 100, 80).is_err());
    }
}
