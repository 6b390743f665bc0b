//! The inchworm's optimum report: the common grid-optimum report
//! ([`crate::report::optimum::grid_optimum_report`]) with the inchworm's curves (at the
//! optimum's voltage and at the supply's limit) and its power-cap note.

use std::path::Path;

use crate::error::Result;
use crate::optimise::{OptResult, Problem};
use crate::report::optimum::{grid_optimum_report, SpeedLine, SpeedMap};
use crate::report::parts::series;
use crate::report::SeriesKind;
use crate::robots::inchworm::optimise::Search;

/// Writes the report of an inchworm drive optimisation into `dir`.
///
/// # Errors
/// Chart errors, [`crate::Error::Io`] for the files.
pub fn optimum_report(
    problem: &Problem,
    opt: &OptResult,
    search: &Search,
    dir: &Path,
) -> Result<()> {
    let (vs, fs, map) = &search.grid;
    let best = &search.best;
    let speed_map = SpeedMap {
        title: format!(
            "Steady speed over the search grid at duty {:.2} (blank: over the power cap)",
            best.duty
        ),
        y_label: "voltage [kV]",
        frequencies: fs.clone(),
        y: vs.iter().map(|v| v / 1e3).collect(),
        z: map
            .iter()
            .map(|row| row.iter().map(|s| s * 1e3).collect())
            .collect(),
        optimum_y: best.voltage / 1e3,
    };
    let mut curves = vec![series(
        format!("{:.2} kV (optimum)", best.voltage / 1e3),
        0,
        SeriesKind::Line {
            x: search.line.clone(),
            y: search.at_optimum.clone(),
            dashed: false,
        },
    )];
    if let Some(top) = &search.at_supply_limit {
        curves.push(series(
            format!("{:.2} kV (supply limit)", search.limits.voltage.1 / 1e3),
            1,
            SeriesKind::Line {
                x: search.line.clone(),
                y: top.clone(),
                dashed: true,
            },
        ));
    }
    let note = search.limits.power_max.map(|pm| {
        format!(
            "Power cap {:.1} mW (P = C·V²·f, C = {:.1} pF): at {:.2} kV it allows up to {:.1} Hz.",
            pm * 1e3,
            search.model.capacitance * 1e12,
            best.voltage / 1e3,
            pm / (search.model.capacitance * best.voltage * best.voltage)
        )
    });
    let line = SpeedLine {
        title: "Speed against frequency at the optimum's voltage and duty",
        curves,
        note,
        decimals: 2,
        color: 2,
    };
    let rows = [
        ("voltage", "voltage", 3),
        ("frequency", "frequency", 3),
        ("duty", "duty", 3),
        ("speed", "speed", 1),
        ("power", "power", 1),
        ("energy per cycle", "energy_per_cycle", 2),
    ];
    grid_optimum_report(
        problem,
        opt,
        speed_map,
        line,
        &|_, _| Ok(()),
        ("fastest drive within the limits", &rows),
        dir,
    )
}
