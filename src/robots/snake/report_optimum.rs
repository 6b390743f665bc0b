//! The snake's optimum report: the common grid-optimum report
//! ([`crate::report::optimum::grid_optimum_report`]) over frequency × pressure at the best
//! phase lag, with the snake's own figure, the body at the optimum.

use std::path::Path;

use super::report_fit::body_chart;
use crate::error::Result;
use crate::optimise::{OptResult, Problem};
use crate::report::optimum::{grid_optimum_report, SpeedLine, SpeedMap};
use crate::report::parts::{series, write_svg};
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
    // map[if][ip] → heatmap z[iy = pressure][ix = frequency].
    let z: Vec<Vec<f64>> = (0..ps.len())
        .map(|ip| (0..fs.len()).map(|jf| map[jf][ip] * 1e3).collect())
        .collect();
    let speed_map = SpeedMap {
        title: format!(
            "Mean CoM speed over {} s at phase lag {:.2} rad (grey: heading drifts over {:.2} rad)",
            search.limits.duration, best.phase_lag, search.limits.heading_drift_max
        ),
        y_label: "pressure [psi]",
        frequencies: fs.clone(),
        y: ps.iter().map(|p| p / PSI).collect(),
        z,
        optimum_y: best.pressure / PSI,
    };
    let line = SpeedLine {
        title: "Speed against frequency through the optimum",
        curves: vec![series(
            format!(
                "{:.2} psi, lag {:.2} rad",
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
