//! The report of a grid-searched optimum, the same for every robot whose search is
//! [`crate::optimise::search::Grid`]: the speed map over two drive variables with the
//! optimum marked and each limit's boundary drawn, speed against frequency through the optimum
//! (curves the optimise stage computed) with the frequencies a limit excludes shaded, the
//! robot's own figures, and the answer's table read by name from the result's drive and
//! prediction. Captions are written from the drawn numbers, so they cannot drift from the figure.

use std::path::Path;

use super::parts::series;
use super::parts::{chart, optimum_marker, optimum_page, write_svg, H, W};
use super::{chart_svg, heatmap_svg, Axis, Heatmap, MapConstraint, MapMarker, Series, SeriesKind};
use crate::error::Result;
use crate::optimise::{OptResult, Problem, Quantity};

/// The speed map: frequency along x, another drive variable along y.
pub(crate) struct SpeedMap {
    /// Title above the map.
    pub title: String,
    /// The y axis's label with its unit.
    pub y_label: &'static str,
    /// The y variable's unit, as the caption prints it.
    pub y_unit: &'static str,
    /// Grid frequencies (Hz).
    pub frequencies: Vec<f64>,
    /// Grid values of the y variable, in the label's unit.
    pub y: Vec<f64>,
    /// Speeds (mm/s) at every grid node, allowed or not (non-finite: no value), `z[iy][ix]`.
    pub z: Vec<Vec<f64>>,
    /// The limits the search enforced beyond its box, each with its margin on the grid.
    pub constraints: Vec<MapConstraint>,
    /// The optimum's y, in the label's unit.
    pub optimum_y: f64,
    /// The caption's sentence on where the map cuts the third drive variable.
    pub slice: String,
}

/// Speed against frequency through the optimum.
pub(crate) struct SpeedLine {
    /// Title above the chart.
    pub title: &'static str,
    /// The curves, drawn in this order.
    pub curves: Vec<Series>,
    /// Frequency ranges (Hz) a limit excludes along the curves, each with its legend text.
    pub excluded: Vec<(String, Vec<(f64, f64)>)>,
    /// A note under the chart.
    pub note: Option<String>,
    /// Decimals of the frequency in the optimum's marker.
    pub decimals: usize,
    /// Palette index of the marker.
    pub color: usize,
}

/// The ranges of `x` where `margin` > 0 (excluded), each end where the margin's linear
/// interpolation between samples crosses zero; a range reaching the first or last sample runs
/// on to −∞ or +∞ (the limit does not stop where the samples do). Non-finite margins count as
/// allowed.
pub(crate) fn excluded_ranges(x: &[f64], margin: &[f64]) -> Vec<(f64, f64)> {
    let out = |i: usize| margin.get(i).is_some_and(|&m| m > 0.0);
    let crossing = |i: usize| {
        let (m0, m1) = (margin[i], margin[i + 1]);
        x[i] + m0 / (m0 - m1) * (x[i + 1] - x[i])
    };
    let n = x.len().min(margin.len());
    let mut ranges = Vec::new();
    let mut start: Option<f64> = None;
    for i in 0..n {
        match (out(i), start) {
            (true, None) => {
                start = Some(if i == 0 || !margin[i - 1].is_finite() {
                    f64::NEG_INFINITY
                } else {
                    crossing(i - 1)
                });
            }
            (false, Some(s)) => {
                let end = if margin[i].is_finite() {
                    crossing(i - 1)
                } else {
                    x[i]
                };
                ranges.push((s, end));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        ranges.push((s, f64::INFINITY));
    }
    ranges
}

/// One row of the answer's table: label, the drive or predicted quantity's name, decimals.
pub(crate) type Row<'a> = (&'a str, &'a str, usize);

/// A quantity as the answer's table prints it: value, standard error when there is one, unit
/// (none for a dimensionless `–`).
fn cell(q: &Quantity, d: usize) -> String {
    let se = q
        .stderr
        .map_or(String::new(), |e| format!(" ± {e:.d$} (1 s.e.)"));
    match q.unit.as_str() {
        "" | "–" => format!("{:.d$}{se}", q.value),
        unit => format!("{:.d$}{se} {unit}", q.value),
    }
}

/// Writes the report of a grid-searched optimum into `dir`: `speed_map.svg`,
/// `speed_at_optimum.svg`, the figures `extra` writes (their names pushed to the list it is
/// given), and the answer's page: titled `what`, with `rows`, then the active limits and the
/// parameters' source.
///
/// # Errors
/// Chart errors, the errors of `extra`, [`crate::Error::Io`].
pub(crate) fn grid_optimum_report(
    problem: &Problem,
    opt: &OptResult,
    map: SpeedMap,
    line: SpeedLine,
    extra: &dyn Fn(&Path, &mut Vec<String>) -> Result<()>,
    (what, rows): (&str, &[Row]),
    dir: &Path,
) -> Result<()> {
    let mut figures = Vec::new();
    let speed = opt
        .predicted
        .get("speed")
        .unwrap_or_else(|| Quantity::new(f64::NAN, "mm/s"));
    let frequency = opt.schedule.value("frequency");
    let mut hm = Heatmap {
        title: map.title,
        x_label: "frequency [Hz]".into(),
        y_label: map.y_label.into(),
        z_label: "speed [mm/s]".into(),
        x: map.frequencies,
        y: map.y,
        z: map.z,
        constraints: map.constraints,
        marker: Some(MapMarker {
            x: frequency,
            y: map.optimum_y,
            z: speed.value,
            text: format!("optimum {:.1} mm/s", speed.value),
        }),
        note: None,
    };
    hm.note = Some(format!(
        "Ringed cross: the optimum, {:.1} mm/s at {frequency:.d$} Hz and {:.2} {}, refined by \
         Nelder–Mead from the best grid nodes, so it lies off the grid. {} {}",
        speed.value,
        map.optimum_y,
        map.y_unit,
        hm.marker_note(["Hz", map.y_unit, "mm/s"], [line.decimals, 2, 1]),
        map.slice,
        d = line.decimals
    ));
    write_svg(dir, "speed_map.svg", &heatmap_svg(&hm, W, H)?, &mut figures)?;

    let mut c = chart(line.title, "frequency [Hz]", "speed [mm/s]");
    // The excluded ranges first, under the curves; one legend entry per limit.
    for (label, ranges) in &line.excluded {
        for (k, &(from, to)) in ranges.iter().enumerate() {
            let text = if k == 0 { label.clone() } else { String::new() };
            let kind = SeriesKind::Span {
                axis: Axis::X,
                from,
                to,
            };
            c.series.push(series(text, 7, kind));
        }
    }
    c.series.extend(line.curves);
    c.note = line.note;
    c.series.push(optimum_marker(
        &speed,
        frequency,
        [1, line.decimals],
        line.color,
    ));
    write_svg(
        dir,
        "speed_at_optimum.svg",
        &chart_svg(&c, W, H)?,
        &mut figures,
    )?;
    extra(dir, &mut figures)?;

    let mut table: Vec<Vec<String>> = rows
        .iter()
        .map(|&(label, name, d)| {
            let q = opt.schedule.get(name).or_else(|| opt.predicted.get(name));
            vec![label.into(), q.map_or("–".into(), |q| cell(&q, d))]
        })
        .collect();
    let active = match opt.active_limits.join(", ") {
        none if none.is_empty() => "none".to_string(),
        names => names,
    };
    table.push(vec!["active limits".into(), active]);
    table.push(vec!["parameters".into(), opt.params_source.clone()]);
    optimum_page(
        problem,
        what,
        table,
        &opt.warnings,
        figures,
        opt.elapsed_s,
        dir,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_print_value_error_and_unit() {
        let mut q = Quantity::new(111.52565, "mm/s");
        assert_eq!(cell(&q, 1), "111.5 mm/s");
        q.stderr = Some(1.7478);
        assert_eq!(cell(&q, 1), "111.5 ± 1.7 (1 s.e.) mm/s");
        assert_eq!(cell(&Quantity::new(0.39712, "–"), 3), "0.397");
    }

    #[test]
    fn excluded_ranges_end_where_the_margin_crosses_zero() {
        let x = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        // Excluded from 0.5 to 2.75 and from 4.5 on: the last range runs to the plot's edge.
        let m = [-1.0, 1.0, 3.0, -1.0, -2.0, 2.0];
        assert_eq!(excluded_ranges(&x, &m), [(0.5, 2.75), (4.5, f64::INFINITY)]);
        // Excluded at the first sample: from −∞.
        assert_eq!(
            excluded_ranges(&x[..3], &[2.0, -2.0, -1.0]),
            [(f64::NEG_INFINITY, 0.5)]
        );
        // A margin exactly 0 is allowed (the search's rule); NaN counts as allowed.
        assert!(excluded_ranges(&x[..3], &[0.0, f64::NAN, -1.0]).is_empty());
    }

    #[test]
    fn a_slice_shades_the_excluded_range_and_names_the_limit() {
        // Power C·V²·f over a 40 mW cap along frequency: excluded above 14.11 Hz.
        let f: Vec<f64> = (0..=20).map(|i| 1.0 + 2.0 * f64::from(i)).collect();
        let cap_hz = 40e-3 / (35e-12 * 9e3 * 9e3);
        let margin: Vec<f64> = f.iter().map(|f| 35e-12 * 81e6 * f - 40e-3).collect();
        let ranges = excluded_ranges(&f, &margin);
        assert_eq!(ranges.len(), 1);
        assert!((ranges[0].0 - cap_hz).abs() < 1e-9, "{ranges:?}");
        let mut c = chart("slice", "frequency [Hz]", "speed [mm/s]");
        c.series.push(series(
            "excluded: power > 40.0 mW",
            7,
            SeriesKind::Span {
                axis: Axis::X,
                from: ranges[0].0,
                to: ranges[0].1,
            },
        ));
        c.series.push(series(
            "9.00 kV",
            0,
            SeriesKind::Line {
                x: f.clone(),
                y: f.iter().map(|f| f * 3.0).collect(),
                dashed: false,
            },
        ));
        let svg = chart_svg(&c, W, H).unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        assert!(doc
            .descendants()
            .any(|n| n.text().map(str::trim) == Some("excluded: power > 40.0 mW")));
        // The strip: a translucent rect inside the clipped data layer, from the cap to the
        // plot's right edge.
        let clip = doc
            .descendants()
            .find(|n| n.attribute("clip-path").is_some())
            .unwrap();
        let strips: Vec<_> = clip
            .descendants()
            .filter(|n| n.has_tag_name("rect") && n.attribute("opacity").is_some())
            .collect();
        assert_eq!(strips.len(), 1, "{svg}");
    }
}
