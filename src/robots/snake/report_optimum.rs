//! The snake's optimum report: the common grid-optimum report
//! ([`crate::report::optimum::grid_optimum_report`]) over frequency × pressure at the best
//! phase lag, with the snake's own figure, the body at the optimum.

use std::path::Path;

use super::report_fit::body_chart;
use crate::error::Result;
use crate::optimise::{OptResult, Problem};
use crate::report::optimum::{excluded_ranges, grid_optimum_report, SpeedLine, SpeedMap};
use crate::report::parts::{series, write_svg};
use crate::report::MapConstraint;
use crate::report::SeriesKind;
use crate::robots::snake::model::PSI;
use crate::robots::snake::optimise::SnakeSearch;

/// Writes the report of a snake gait optimisation into `dir`: the speed map over frequency ×
/// pressure at the best phase lag with the optimum marked, speed against frequency through the
/// optimum, the body at the optimum, and the answer's table.
///
/// # Errors
/// Chart errors, [`crate::Error::Io`] for the files.
pub fn optimum_report(
    problem: &Problem,
    opt: &OptResult,
    search: &SnakeSearch,
    dir: &Path,
) -> Result<()> {
    let (fs, ps, map) = &search.map;
    let best = &search.best;
    let limit = search.limits.heading_drift_max;
    let drift_label = format!("heading drift ≤ {limit:.2} rad");
    // map[if][ip] → heatmap z[iy = pressure][ix = frequency].
    let by_pressure = |m: &[Vec<f64>], scale: f64, offset: f64| -> Vec<Vec<f64>> {
        (0..ps.len())
            .map(|ip| (0..fs.len()).map(|jf| m[jf][ip] * scale - offset).collect())
            .collect()
    };
    let speed_map = SpeedMap {
        title: format!(
            "Mean CoM speed over {} s at phase lag {:.3} rad",
            search.limits.duration, search.map_lag
        ),
        y_label: "pressure [psi]",
        y_unit: "psi",
        frequencies: fs.clone(),
        y: ps.iter().map(|p| p / PSI).collect(),
        z: by_pressure(map, 1e3, 0.0),
        constraints: vec![MapConstraint {
            label: drift_label.clone(),
            margin: by_pressure(&search.drift, 1.0, limit),
        }],
        optimum_y: best.pressure / PSI,
        slice: format!(
            "The map is the grid's phase lag {:.3} rad nearest the optimum's {:.3} rad.{}",
            search.map_lag,
            best.phase_lag,
            opt.predicted
                .get("heading_drift")
                .map_or(String::new(), |d| format!(
                    " The optimum's heading drift is {:.3} rad against the limit {limit:.2} rad.",
                    d.value
                ))
        ),
    };
    let margin: Vec<f64> = search.line_drift.iter().map(|d| d - limit).collect();
    let line = SpeedLine {
        title: "Speed against frequency through the optimum",
        curves: vec![series(
            format!(
                "{:.2} psi, lag {:.3} rad",
                best.pressure / PSI,
                best.phase_lag
            ),
            0,
            SeriesKind::Line {
                x: search.line.clone(),
                y: search.at_optimum.clone(),
                dashed: false,
            },
        )],
        excluded: vec![(
            format!("excluded: heading drift > {limit:.2} rad"),
            excluded_ranges(&search.line, &margin),
        )],
        note: None,
        decimals: 3,
        color: 1,
    };
    let rows = [
        ("frequency", "frequency", 4),
        ("pressure", "pressure", 3),
        ("phase lag", "phase_lag", 3),
        ("speed", "speed", 2),
        ("body lengths per second", "body_lengths_per_s", 3),
        ("heading drift", "heading_drift", 3),
    ];
    grid_optimum_report(
        problem,
        opt,
        speed_map,
        line,
        &|dir, figures| write_svg(dir, "body.svg", &body_chart(&search.body)?, figures),
        ("fastest straight gait within the limits", &rows),
        dir,
    )
}
