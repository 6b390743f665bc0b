//! The report of a grid-searched optimum, the same for every robot whose search is
//! [`crate::optimise::search::maximise`]: the speed map over two drive variables with the
//! optimum marked, speed against frequency through the optimum (curves the optimise stage
//! computed), the robot's own figures, and the answer's table read by name from the result's
//! drive and prediction.

use std::path::Path;

use super::parts::{chart, optimum_marker, optimum_page, write_svg, H, W};
use super::{chart_svg, heatmap_svg, Heatmap, Series};
use crate::error::Result;
use crate::optimise::{OptResult, Problem, Quantity};

/// The speed map: frequency along x, another drive variable along y.
pub(crate) struct SpeedMap {
    /// Title above the map.
    pub title: String,
    /// The y axis's label with its unit.
    pub y_label: &'static str,
    /// Grid frequencies (Hz).
    pub frequencies: Vec<f64>,
    /// Grid values of the y variable, in the label's unit.
    pub y: Vec<f64>,
    /// Speeds (mm/s, non-finite where infeasible), `z[iy][ix]`.
    pub z: Vec<Vec<f64>>,
    /// The optimum's y, in the label's unit.
    pub optimum_y: f64,
}

/// Speed against frequency through the optimum.
pub(crate) struct SpeedLine {
    /// Title above the chart.
    pub title: &'static str,
    /// The curves, drawn in this order.
    pub curves: Vec<Series>,
    /// A note under the chart.
    pub note: Option<String>,
    /// Decimals of the frequency in the optimum's marker.
    pub decimals: usize,
    /// Palette index of the marker.
    pub color: usize,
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
    let hm = Heatmap {
        title: map.title,
        x_label: "frequency [Hz]".into(),
        y_label: map.y_label.into(),
        z_label: "speed [mm/s]".into(),
        x: map.frequencies,
        y: map.y,
        z: map.z,
        marker: Some((
            frequency,
            map.optimum_y,
            format!("optimum {:.1} mm/s", speed.value),
        )),
    };
    write_svg(dir, "speed_map.svg", &heatmap_svg(&hm, W, H)?, &mut figures)?;

    let mut c = chart(line.title, "frequency [Hz]", "speed [mm/s]");
    c.series = line.curves;
    c.note = line.note;
    c.series
        .push(optimum_marker(&speed, frequency, line.decimals, line.color));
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
    table.push(vec!["active limits".into(), opt.active_limits.join(", ")]);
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
}
