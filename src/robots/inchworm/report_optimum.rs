//! The inchworm's optimum report: the speed map over the search grid, speed against frequency
//! through the optimum, and the answer's table.

use std::path::Path;

use rayon::prelude::*;

use crate::error::Result;
use crate::optimise::Problem;
use crate::report::parts::{chart, optimum_marker, optimum_page, series, write_svg, H, W};
use crate::report::{chart_svg, heatmap_svg, Heatmap, SeriesKind};
use crate::robots::inchworm::model::Drive;
use crate::robots::inchworm::optimise::{InchwormOptimum, Search};

/// Writes the report of an inchworm drive optimisation into `dir`.
///
/// # Errors
/// Model errors while drawing curves, [`crate::Error::Io`] for the files.
pub fn optimum_report(
    problem: &Problem,
    opt: &InchwormOptimum,
    search: &Search,
    dir: &Path,
) -> Result<()> {
    let mut figures = Vec::new();
    let (vs, fs, map) = &search.grid;
    let best = &search.best;
    let hm = Heatmap {
        title: format!(
            "Steady speed over the search grid at duty {:.2} (blank: over the power cap)",
            best.duty
        ),
        x_label: "frequency [Hz]".into(),
        y_label: "voltage [kV]".into(),
        z_label: "speed [mm/s]".into(),
        x: fs.clone(),
        y: vs.iter().map(|v| v / 1e3).collect(),
        z: map
            .iter()
            .map(|row| row.iter().map(|s| s * 1e3).collect())
            .collect(),
        marker: Some((
            best.frequency,
            best.voltage / 1e3,
            format!("optimum {:.1} mm/s", opt.predicted.speed.value),
        )),
    };
    write_svg(dir, "speed_map.svg", &heatmap_svg(&hm, W, H)?, &mut figures)?;

    let mut c = chart(
        "Speed against frequency at the optimum's voltage and duty",
        "frequency [Hz]",
        "speed [mm/s]",
    );
    let (flo, fhi) = search.limits.frequency;
    let xs: Vec<f64> = (0..=80)
        .map(|i| flo + (fhi - flo) * i as f64 / 80.0)
        .collect();
    let curve = |v: f64| -> Result<Vec<f64>> {
        xs.par_iter()
            .map(|&f| {
                search
                    .model
                    .steady_speed(&Drive::new(v, f, best.duty)?)
                    .map(|s| s * 1e3)
            })
            .collect()
    };
    c.series.push(series(
        format!("{:.2} kV (optimum)", best.voltage / 1e3),
        0,
        SeriesKind::Line {
            x: xs.clone(),
            y: curve(best.voltage)?,
            dashed: false,
        },
    ));
    let vmax = search.limits.voltage.1;
    if (vmax - best.voltage).abs() > 1.0 {
        c.series.push(series(
            format!("{:.2} kV (supply limit)", vmax / 1e3),
            1,
            SeriesKind::Line {
                x: xs.clone(),
                y: curve(vmax)?,
                dashed: true,
            },
        ));
    }
    if let Some(pm) = search.limits.power_max {
        c.note = Some(format!(
            "Power cap {:.1} mW (P = C·V²·f, C = {:.1} pF): at {:.2} kV it allows up to {:.1} Hz.",
            pm * 1e3,
            search.model.capacitance * 1e12,
            best.voltage / 1e3,
            pm / (search.model.capacitance * best.voltage * best.voltage)
        ));
    }
    c.series
        .push(optimum_marker(&opt.predicted.speed, best.frequency, 2, 2));
    write_svg(
        dir,
        "speed_at_optimum.svg",
        &chart_svg(&c, W, H)?,
        &mut figures,
    )?;

    let s = &opt.schedule;
    let p = &opt.predicted;
    let rows = vec![
        vec!["voltage".into(), format!("{:.3} kV", s.voltage.value)],
        vec!["frequency".into(), format!("{:.3} Hz", s.frequency.value)],
        vec!["duty".into(), format!("{:.3}", s.duty.value)],
        vec![
            "speed".into(),
            format!(
                "{:.1}{} mm/s",
                p.speed.value,
                p.speed
                    .stderr
                    .map_or(String::new(), |e| format!(" ± {e:.1} (1 s.e.)"))
            ),
        ],
        vec!["power".into(), format!("{:.1} mW", p.power.value)],
        vec![
            "energy per cycle".into(),
            format!("{:.2} mJ", p.energy_per_cycle.value),
        ],
        vec!["active limits".into(), opt.active_limits.join(", ")],
        vec!["parameters".into(), opt.params_source.clone()],
    ];
    optimum_page(
        problem,
        "fastest drive within the limits",
        rows,
        &opt.warnings,
        figures,
        dir,
    )
}
