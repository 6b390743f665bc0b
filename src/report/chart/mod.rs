//! Two-dimensional charts: points with error bars, lines, confidence bands, segment sets,
//! polygons and labelled markers on shared axes.
//!
//! Layout is computed before anything is drawn ([`Layout`]): tick counts are cut until the
//! estimated tick labels fit side by side, the y label area is sized from the widest tick label,
//! and the right margin leaves room for half of the last x tick label (plotters centres it on
//! the tick, and without a font it cannot measure it). With `equal_aspect` the data ranges are
//! widened about their centres until one data unit is the same number of pixels on both axes;
//! the tick labels change the plot width, so layout is iterated a few times to a fixed point.
//!
//! This file holds the chart's description, [`chart_svg`] and the clipping splice that puts the
//! data layer inside the plotting area; `layout` sizes the margins, legend and note, `axes`
//! chooses ranges and ticks, and `series` draws each series kind and its legend sample.

mod axes;
mod layout;
mod series;

pub(super) use axes::{axis_range, tick_labels};
pub(super) use layout::{Frame, Layout};
pub(super) use series::{draw_marker, marker_sample};

use plotters::prelude::*;

use super::{palette, FONT};
use crate::error::{Error, Result};
use series::{check_lengths, draw_series, legend_sample, xs, ys};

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
    /// A highlighted point (a ringed cross), e.g. an optimum. Its text is its legend entry
    /// (when the series label is empty), never drawn over the data.
    Marker {
        /// Abscissa.
        x: f64,
        /// Ordinate.
        y: f64,
        /// The legend text when the series has no label.
        text: String,
    },
    /// Markers of a chosen shape at `(x[i], y[i])`: open circles for a start, crosses for a
    /// failure, triangles for an end.
    Symbols {
        /// Abscissae.
        x: Vec<f64>,
        /// Ordinates.
        y: Vec<f64>,
        /// The marker drawn at each point.
        shape: Shape,
    },
    /// Straight lines with an arrowhead at their end, e.g. the direction of time on a path.
    Arrows {
        /// `(tail, head)` of each arrow.
        pairs: Vec<((f64, f64), (f64, f64))>,
    },
    /// A shaded region across the whole plot, e.g. where a constraint excludes the drive.
    /// It does not widen the axis ranges.
    Span {
        /// Whether the region is an interval of x (a vertical strip) or of y.
        axis: Axis,
        /// Lower end (may be infinite: the strip runs to the plot's edge).
        from: f64,
        /// Upper end.
        to: f64,
    },
}

/// The axis a [`SeriesKind::Span`] is an interval of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// A vertical strip `from ≤ x ≤ to`.
    X,
    /// A horizontal strip `from ≤ y ≤ to`.
    Y,
}

/// The marker shape of a [`SeriesKind::Symbols`] series.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// A filled disc (as [`SeriesKind::Points`]).
    Disc,
    /// An open ring.
    Ring,
    /// A diagonal cross, ×.
    Cross,
    /// A filled upward triangle.
    Triangle,
    /// A filled square.
    Square,
    /// A filled diamond.
    Diamond,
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
        .filter(|s| !legend_label(s).is_empty())
        .collect();
    let labels: Vec<&str> = legend.iter().map(|s| legend_label(s)).collect();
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

/// The legend text of a series: its label, or a marker's own text when it has none.
fn legend_label(s: &Series) -> &str {
    match &s.kind {
        SeriesKind::Marker { text, .. } if s.label.is_empty() => text,
        _ => &s.label,
    }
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
    use super::axes::equalise;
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
    fn symbols_arrows_spans_and_markers_draw_outside_the_legend_text() {
        let c = Chart {
            title: "shapes".into(),
            x_label: "x [mm]".into(),
            y_label: "y [mm]".into(),
            series: vec![
                Series {
                    label: "excluded".into(),
                    color: 7,
                    kind: SeriesKind::Span {
                        axis: Axis::X,
                        from: 8.0,
                        to: f64::INFINITY,
                    },
                },
                Series {
                    label: "±1σ".into(),
                    color: 7,
                    kind: SeriesKind::Span {
                        axis: Axis::Y,
                        from: -1.0,
                        to: 1.0,
                    },
                },
                Series {
                    label: "start".into(),
                    color: 0,
                    kind: SeriesKind::Symbols {
                        x: vec![0.0],
                        y: vec![0.0],
                        shape: Shape::Ring,
                    },
                },
                Series {
                    label: "failed".into(),
                    color: 1,
                    kind: SeriesKind::Symbols {
                        x: vec![1.0, 2.0, f64::NAN],
                        y: vec![1.0, 2.0, 3.0],
                        shape: Shape::Cross,
                    },
                },
                Series {
                    label: "time".into(),
                    color: 2,
                    kind: SeriesKind::Arrows {
                        pairs: vec![((0.0, 0.0), (5.0, 2.0)), ((5.0, 2.0), (5.0, 2.0))],
                    },
                },
                Series {
                    label: String::new(),
                    color: 1,
                    kind: SeriesKind::Marker {
                        x: 9.0,
                        y: 4.0,
                        text: "optimum 84 mm/s".into(),
                    },
                },
            ],
            x_range: None,
            y_range: None,
            equal_aspect: false,
            note: None,
        };
        let svg = chart_svg(&c, 600, 400).unwrap();
        let t = texts(&svg);
        for want in [
            "excluded",
            "±1σ",
            "start",
            "failed",
            "time",
            "optimum 84 mm/s",
        ] {
            assert_eq!(
                t.iter().filter(|s| *s == want).count(),
                1,
                "{want:?} in {t:?}"
            );
        }
        // The marker's text is only in the legend: no text inside the clipped data layer.
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let group = doc
            .descendants()
            .find(|n| n.attribute("clip-path") == Some("url(#plot-area)"))
            .unwrap();
        assert!(!group.descendants().any(|n| n.has_tag_name("text")));
        // The spans do not widen the axes: the x range ends near the marker at 9, not at ∞.
        assert!(t.iter().any(|s| s == "9" || s == "8"), "{t:?}");
        // Two crosses (the NaN point is skipped), each of two strokes.
        let polylines = group
            .descendants()
            .filter(|n| n.has_tag_name("polyline") || n.has_tag_name("line"))
            .count();
        assert!(polylines >= 4, "{polylines}");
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
}
