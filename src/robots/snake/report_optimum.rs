//! The snake's optimum report: the speed map over frequency × pressure at the best phase lag,
//! speed against frequency through the optimum, and the answer's table.

use std::path::Path;

use rayon::prelude::*;

use super::report_fit::body_chart;
use crate::error::Result;
use crate::optimise::Problem;
use crate::report::parts::{chart, optimum_marker, optimum_page, series, write_svg, H, W};
use crate::report::{chart_svg, heatmap_svg, Heatmap, SeriesKind};
use crate::robots::snake::model::{Gait, PSI};
use crate::robots::snake::optimise::{SnakeOptimum, SnakeSearch};

/// Writes the report of a snake gait optimisation into `dir`: the speed map over frequency ×
/// pressure at the best phase lag with the optimum marked, speed against frequency through the
/// optimum, and the answer's table.
///
/// # Errors
/// Model errors while drawing curves, [`Error::Io`] for the files.
pub fn optimum_report(
    problem: &Problem,
    opt: &SnakeOptimum,
    search: &SnakeSearch,
    dir: &Path,
) -> Result<()> {
    let mut figures = Vec::new();
    let (fs, ps, map) = &search.map;
    let best = &search.best;
    // map[if][ip] → heatmap z[iy = pressure][ix = frequency].
    let z: Vec<Vec<f64>> = (0..ps.len())
        .map(|ip| (0..fs.len()).map(|jf| map[jf][ip] * 1e3).collect())
        .collect();
    let hm = Heatmap {
        title: format!(
            "Mean CoM speed over {} s at phase lag {:.2} rad (grey: heading drifts over {:.2} rad)",
            search.limits.duration, best.phase_lag, search.limits.heading_drift_max
        ),
        x_label: "frequency [Hz]".into(),
        y_label: "pressure [psi]".into(),
        z_label: "speed [mm/s]".into(),
        x: fs.clone(),
        y: ps.iter().map(|p| p / PSI).collect(),
        z,
        marker: Some((
            best.frequency,
            best.pressure / PSI,
            format!("optimum {:.1} mm/s", opt.predicted.speed.value),
        )),
    };
    write_svg(dir, "speed_map.svg", &heatmap_svg(&hm, W, H)?, &mut figures)?;

    let mut c = chart(
        "Speed against frequency through the optimum",
        "frequency [Hz]",
        "speed [mm/s]",
    );
    let (flo, fhi) = search.limits.frequency;
    let xs: Vec<f64> = (0..=30)
        .map(|i| flo + (fhi - flo) * f64::from(i) / 30.0)
        .collect();
    let curve = xs
        .par_iter()
        .map(|f| {
            search
                .model
                .mean_speed(
                    &Gait::new(best.pressure, *f, best.phase_lag)?,
                    search.limits.duration,
                )
                .map(|v| v * 1e3)
        })
        .collect::<Result<Vec<f64>>>()?;
    c.series.push(series(
        format!(
            "{:.2} psi, lag {:.2} rad",
            best.pressure / PSI,
            best.phase_lag
        ),
        0,
        SeriesKind::Line {
            x: xs,
            y: curve,
            dashed: false,
        },
    ));
    c.series
        .push(optimum_marker(&opt.predicted.speed, best.frequency, 3, 1));
    write_svg(
        dir,
        "speed_at_optimum.svg",
        &chart_svg(&c, W, H)?,
        &mut figures,
    )?;
    write_svg(
        dir,
        "body.svg",
        &body_chart(&super::figures::body(&search.model, best)?)?,
        &mut figures,
    )?;

    let s = &opt.schedule;
    let p = &opt.predicted;
    let rows = vec![
        vec!["frequency".into(), format!("{:.4} Hz", s.frequency.value)],
        vec!["pressure".into(), format!("{:.3} psi", s.pressure.value)],
        vec!["phase lag".into(), format!("{:.3} rad", s.phase_lag.value)],
        vec![
            "speed".into(),
            format!(
                "{:.2}{} mm/s",
                p.speed.value,
                p.speed
                    .stderr
                    .map_or(String::new(), |e| format!(" ± {e:.2} (1 s.e.)"))
            ),
        ],
        vec![
            "body lengths per second".into(),
            format!("{:.3} 1/s", p.body_lengths_per_s.value),
        ],
        vec![
            "heading drift".into(),
            format!("{:.3} rad", p.heading_drift.value),
        ],
        vec!["active limits".into(), opt.active_limits.join(", ")],
        vec!["parameters".into(), opt.params_source.clone()],
    ];
    optimum_page(
        problem,
        "fastest straight gait within the limits",
        rows,
        &opt.warnings,
        figures,
        dir,
    )
}
