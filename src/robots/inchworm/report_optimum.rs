//! The inchworm's optimum report: the common grid-optimum report
//! ([`crate::report::optimum::grid_optimum_report`]) with the inchworm's curves (at the
//! optimum's voltage and at the supply's limit) and its power-cap note.

use std::path::Path;

use crate::error::Result;
use crate::optimise::{OptResult, Problem};
use crate::report::optimum::{excluded_ranges, grid_optimum_report, SpeedLine, SpeedMap};
use crate::report::parts::series;
use crate::report::MapConstraint;
use crate::report::SeriesKind;
use crate::robots::inchworm::model::Drive;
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
    let model = &search.model;
    // The power cap's margin (mW over it) at a drive, when there is a cap.
    let over = |v: f64, f: f64, duty: f64| -> Result<Option<f64>> {
        let d = Drive::new(v, f, duty)?;
        Ok(search
            .limits
            .power_max
            .map(|pm| (model.power(&d) - pm) * 1e3))
    };
    let cap_label = search
        .limits
        .power_max
        .map(|pm| format!("power ≤ {:.1} mW", pm * 1e3));
    let mut constraints = Vec::new();
    if let Some(label) = &cap_label {
        let margin = vs
            .iter()
            .map(|&v| {
                fs.iter()
                    .map(|&f| Ok(over(v, f, search.map_duty)?.unwrap_or(f64::NAN)))
                    .collect::<Result<Vec<f64>>>()
            })
            .collect::<Result<Vec<Vec<f64>>>>()?;
        constraints.push(MapConstraint {
            label: label.clone(),
            margin,
        });
    }
    let speed_map = SpeedMap {
        title: format!(
            "Steady speed over the search grid at duty {:.2}",
            search.map_duty
        ),
        y_label: "voltage [kV]",
        y_unit: "kV",
        frequencies: fs.clone(),
        y: vs.iter().map(|v| v / 1e3).collect(),
        z: map
            .iter()
            .map(|row| row.iter().map(|s| s * 1e3).collect())
            .collect(),
        constraints,
        optimum_y: best.voltage / 1e3,
        slice: format!(
            "The map is the grid's duty {:.2} nearest the optimum's {:.3}.",
            search.map_duty, best.duty
        ),
    };
    let mut excluded = Vec::new();
    if let Some(pm) = search.limits.power_max {
        let margin = search
            .line
            .iter()
            .map(|&f| Ok(over(best.voltage, f, best.duty)?.unwrap_or(f64::NAN)))
            .collect::<Result<Vec<f64>>>()?;
        excluded.push((
            format!(
                "excluded: power > {:.1} mW at {:.2} kV",
                pm * 1e3,
                best.voltage / 1e3
            ),
            excluded_ranges(&search.line, &margin),
        ));
    }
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
        excluded,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optimise::shard::Design;
    use crate::robots::inchworm::optimise::{design_size, evaluate_design, optimise_from};

    /// Every text of the SVG at `path`, joined by spaces (a wrapped caption reads whole again).
    fn text_of(path: &Path) -> String {
        let svg = std::fs::read_to_string(path).unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        doc.descendants()
            .filter(|n| n.has_tag_name("text"))
            .map(|n| n.text().unwrap_or("").trim().to_string())
            .collect::<Vec<_>>()
            .join(" ")
    }

    #[test]
    fn the_power_cap_is_a_boundary_on_the_map_and_shaded_on_the_slice() {
        let d = tempfile::tempdir().unwrap();
        let toml = d.path().join("p.toml");
        std::fs::write(
            &toml,
            "name = \"p\"\nmodel = \"inchworm\"\nobjective = \"speed\"\n[limits]\n\
             voltage_max = 9.0\nfrequency = [1.0, 20.0]\npower_max = 30.0\n",
        )
        .unwrap();
        let (problem, _) = crate::robots::registry().read_problem(&toml).unwrap();
        let all: Vec<usize> = (0..design_size(&problem).unwrap()).collect();
        let design = Design {
            points: evaluate_design(&problem, &all, &|_| {}).unwrap(),
            elapsed_s: 0.0,
        };
        let (opt, search) = optimise_from(&problem, &design, &|_| {}).unwrap();
        optimum_report(&problem, &opt, &search, d.path()).unwrap();
        let speed = opt.predicted.get("speed").unwrap().value;
        let frequency = opt.schedule.value("frequency");
        let map = text_of(&d.path().join("speed_map.svg"));
        // The caption states the optimum as the table does, and the limit is in the legend.
        assert!(
            map.contains(&format!(
                "the optimum, {speed:.1} mm/s at {frequency:.2} Hz"
            )),
            "{map}"
        );
        assert!(map.contains("boundary of power ≤ 30.0 mW"), "{map}");
        let slice = text_of(&d.path().join("speed_at_optimum.svg"));
        let v = search.best.voltage / 1e3;
        assert!(
            slice.contains(&format!("excluded: power > 30.0 mW at {v:.2} kV")),
            "{slice}"
        );
        // Without a fit there is no standard error: the marker reads speed and frequency.
        assert!(
            slice.contains(&format!("{speed:.1} mm/s at {frequency:.2} Hz")),
            "{slice}"
        );
    }
}
