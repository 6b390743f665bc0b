//! Heatmaps of a scalar over a grid (a cost landscape over two parameters), with a colour bar.
//!
//! `x` and `y` are cell centres; cell edges are the midpoints between neighbours, with the outer
//! cells as wide as their inner neighbour's half-spacing on both sides, so that a non-uniform
//! grid draws without gaps or overlaps. The colour map is viridis, hand-interpolated from nine
//! anchors because plotters' `colormaps` feature is not enabled; non-finite cells are grey.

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
    /// Values, `z[iy][ix]`; non-finite cells are drawn grey.
    pub z: Vec<Vec<f64>>,
    /// A highlighted point `(x, y, text)`, e.g. the optimum.
    pub marker: Option<(f64, f64, String)>,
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

/// Renders `map` as a standalone SVG document of `width` × `height` pixels, with a colour bar
/// labelled `z_label` on the right.
///
/// # Errors
/// [`Error::Invalid`] when `x` or `y` is empty, not finite or not strictly increasing, when `z`
/// is not `y.len()` rows of `x.len()` values, when the size leaves no room, or plotters fails.
pub fn heatmap_svg(map: &Heatmap, width: u32, height: u32) -> Result<String> {
    check_axis(&map.x, "x")?;
    check_axis(&map.y, "y")?;
    if map.z.len() != map.y.len() {
        return Err(Error::Invalid(format!(
            "heatmap: `z` has {} rows but `y` has {} values",
            map.z.len(),
            map.y.len()
        )));
    }
    if let Some((iy, row)) = map
        .z
        .iter()
        .enumerate()
        .find(|(_, r)| r.len() != map.x.len())
    {
        return Err(Error::Invalid(format!(
            "heatmap: row {iy} of `z` has {} values but `x` has {}",
            row.len(),
            map.x.len()
        )));
    }
    let (ex, ey) = (edges(&map.x), edges(&map.y));
    let x = (ex.first().copied(), ex.last().copied());
    let y = (ey.first().copied(), ey.last().copied());
    let (Some(x0), Some(x1), Some(y0), Some(y1)) = (x.0, x.1, y.0, y.1) else {
        return Err(Error::Invalid("heatmap: empty grid".into()));
    };
    // The colour bar spans the finite data exactly (no 5% margin); passing it as a given
    // range widens it when all values are equal.
    let finite = map.z.iter().flatten().filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
        (lo.min(v), hi.max(v))
    });
    let z = if lo <= hi {
        axis_range(Some((lo, hi)), "z", std::iter::empty())?
    } else {
        (0.0, 1.0)
    };

    let z_ticks = colour_ticks(z, f64::from(height) * 0.6);
    let z_labels = tick_labels(&z_ticks);
    let widest = z_labels
        .iter()
        .map(|s| text_width(s, TICK_PX))
        .fold(0.0, f64::max);
    let reserve = BAR_GAP + BAR_W + 6.0 + widest + 8.0 + DESC_PX * 1.4;
    // The marker's text goes in a legend below the plot, never over the cells.
    let legend: Vec<&str> = map.marker.iter().map(|m| m.2.as_str()).collect();
    let frame = Frame {
        width: f64::from(width),
        height: f64::from(height),
        title: &map.title,
        x_label: &map.x_label,
        y_label: &map.y_label,
        legend: &legend,
        note: None,
    };
    let layout = Layout::with_reserve(&frame, (x0, x1), (y0, y1), false, reserve)?;

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut ctx = layout.build(&root)?;
        layout.draw_mesh(&mut ctx, &frame)?;
        layout.draw_title_legend_note(&root, &frame, |x, y, _| {
            marker_sample(&root, palette(1), x, y)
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
        let cells = map.z.iter().enumerate().flat_map(|(iy, row)| {
            let ey = &ey;
            let ex = &ex;
            row.iter().enumerate().filter_map(move |(ix, &v)| {
                let color = if v.is_finite() {
                    viridis((v - z.0) / (z.1 - z.0))
                } else {
                    RGBColor(190, 190, 190)
                };
                let (a, b) = (ex.get(ix)?, ex.get(ix + 1)?);
                let (c, d) = (ey.get(iy)?, ey.get(iy + 1)?);
                Some(Rectangle::new([(*a, *c), (*b, *d)], color.filled()))
            })
        });
        ctx.draw_series(cells).map_err(draw_err)?;
        if let Some((mx, my, _)) = &map.marker {
            if mx.is_finite() && my.is_finite() {
                draw_marker(&mut ctx, (*mx, *my), palette(1))?;
            }
        }
        root.present().map_err(draw_err)?;
        ctx.plotting_area().get_pixel_range()
    };
    splice_clipped(&mut svg, &data, clip)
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
            marker: Some((4.0, 25.0, "best: 4 Hz, 25 kV".into())),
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
        m.marker = Some((f64::NAN, 0.0, "nowhere".into()));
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
