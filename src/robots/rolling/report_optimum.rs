//! The rolling robot's schedule-optimisation report: shape snapshots at the phase boundaries
//! (to scale), the optimum's CoM track against the paper schedule's, pressures over time, the
//! slope sweep with the paper's reported points and the slope discrepancy stated in numbers, and
//! the answer's table.
//!
//! Everything drawn was computed by the optimisation ([`RollingSearch`]): the snapshots placed
//! from the simulated pose ([`crate::robots::rolling::optimise::world_profile`]), the tracks,
//! the sampled pressures and the sweeps. Each snapshot gets its own panel, centred on its CoM,
//! so shapes that barely move between boundaries do not overlap; the CoM track shows the travel.

use std::path::Path;

use crate::error::Result;
use crate::optimise::{Named, OptResult, Problem, Quantity};
use crate::report::parts::{chart, optimum_page, series, write_svg, H, W};
use crate::report::{chart_svg, Chart, SeriesKind};
use crate::robots::rolling::model::Point;
use crate::robots::rolling::optimise::{Goal, RollingSearch, Snapshot, SweepPoint, PAPER_REPORTED};

/// Panel pitch of the snapshot figure (mm): wide enough for a 200-mm triangle lying on an edge.
const PANEL_W: f64 = 320.0;
/// Row pitch of the snapshot figure (mm).
const PANEL_H: f64 = 300.0;

fn snapshots(shots: &[Snapshot], which: &str) -> Result<String> {
    let mut c = chart(
        &format!("Shapes at the phase boundaries: {which} (to scale, one panel each)"),
        "x − CoM x + panel offset [mm]",
        "height [mm]",
    );
    c.equal_aspect = true;
    for (k, shot) in shots.iter().enumerate() {
        let (t, com, p) = (shot.t, shot.com, shot.pressures);
        let (ox, oy) = ((k % 3) as f64 * PANEL_W, -((k / 3) as f64) * PANEL_H);
        let shift = |p: &Point| [p[0] - com[0] + ox, p[1] + oy];
        let pts: Vec<Point> = shot.profile.iter().map(shift).collect();
        c.series.push(series(
            "",
            7,
            SeriesKind::Line {
                x: vec![ox - 0.45 * PANEL_W, ox + 0.45 * PANEL_W],
                y: vec![oy, oy],
                dashed: false,
            },
        ));
        c.series.push(series(
            format!(
                "{}: t = {t:.2} s, p1 {:.3}, p2 {:.3} MPa, CoM x {:.0} mm",
                k + 1,
                p[0] / 1e6,
                p[1] / 1e6,
                // + 0.0 turns a rounded −0 into 0.
                com[0].round() + 0.0
            ),
            k,
            SeriesKind::Polygon {
                x: pts.iter().map(|p| p[0]).collect(),
                y: pts.iter().map(|p| p[1]).collect(),
                filled: true,
            },
        ));
        c.series.push(series(
            "",
            k,
            SeriesKind::Marker {
                x: ox,
                y: com[1] + oy,
                text: format!("{}", k + 1),
            },
        ));
    }
    c.note = Some(
        "Each panel is centred on the CoM (ringed, numbered) and has its own ground line (black); \
         panels are 320 mm apart, rows 300 mm. Pressures are of the cycle's edges 1 (stiffened) \
         and 2 (bent, on the ground at the start)."
            .into(),
    );
    chart_svg(&c, W, 560)
}

fn track_charts(opt: &OptResult, search: &RollingSearch) -> (Chart, Chart) {
    let (best, paper) = &search.tracks;
    let label = |what: &str, p: &Named, period: f64| {
        format!(
            "{what}: {period:.2} s cycle, {:.1} mm stride, {:.1} mm/s",
            p.value("level_stride"),
            p.value("speed")
        )
    };
    let lb = label("optimum", &opt.predicted, opt.schedule.value("period"));
    let lp = label(
        "paper schedule",
        &search.paper_predicted,
        search.paper_schedule.value("period"),
    );
    let mut xy = chart(
        &format!(
            "Level CoM track over {} cycle(s): optimum and paper schedule",
            search.limits.cycles
        ),
        "x [mm]",
        "CoM height [mm]",
    );
    xy.equal_aspect = true;
    let mut xt = chart("Level CoM advance against time", "time [s]", "x [mm]");
    for (i, (run, l, dashed)) in [(best, lb, false), (paper, lp, true)]
        .into_iter()
        .enumerate()
    {
        let mm = |v: &[f64]| v.iter().map(|v| v * 1e3).collect::<Vec<_>>();
        xy.series.push(series(
            l.clone(),
            i,
            SeriesKind::Line {
                x: mm(&run.x),
                y: mm(&run.y),
                dashed,
            },
        ));
        xt.series.push(series(
            l,
            i,
            SeriesKind::Line {
                x: run.t.clone(),
                y: mm(&run.x),
                dashed,
            },
        ));
    }
    (xy, xt)
}

fn pressure_chart(search: &RollingSearch) -> Chart {
    let mut c = chart(
        "Pressures over one cycle: optimum (solid) and paper schedule (dashed)",
        "time [s]",
        "pressure [MPa]",
    );
    let (best, paper) = &search.pressures;
    for (curve, what, dashed) in [(best, "optimum", false), (paper, "paper", true)] {
        for (e, name) in [(0, "p1 (edge 1, stiffened)"), (1, "p2 (edge 2, bent)")] {
            c.series.push(series(
                format!("{what} {name}"),
                e,
                SeriesKind::Line {
                    x: curve.t.clone(),
                    y: curve.mpa[e].clone(),
                    dashed,
                },
            ));
        }
    }
    c.note = Some(
        "Five phases in the paper's order (stiffen edge 1, bend edge 2, hold, release edge 2, \
         release edge 1), cosine ramps over each whole phase; 0.2 MPa is the valves' limit."
            .into(),
    );
    c
}

/// The stride at `deg` in a sweep, if that slope was run.
fn stride_at(sweep: &[SweepPoint], deg: f64) -> Option<f64> {
    sweep
        .iter()
        .find(|p| (p.slope_deg - deg).abs() < 1e-6)
        .map(|p| p.stride_mm)
}

/// The sentence stating the slope discrepancy between this model and the paper, with numbers:
/// from the paper schedule's performance `paper` and its slope sweep.
pub(crate) fn discrepancy(paper: &Named, sweep: &[SweepPoint]) -> String {
    let (r_level, r_8, r_max) = PAPER_REPORTED;
    let fmt = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.1} mm"));
    let max = paper
        .get("sweep_max_slope")
        .map_or("does not roll on level ground".to_string(), |m| {
            format!("keeps rolling up to {:.0}°", m.value)
        });
    format!(
        "Slope discrepancy: with the paper's schedule this model strides {} on level ground \
         (paper: {:.0} mm), {} on 8° (paper: {:.0} mm) and {max} (paper: {:.0}°, 9° fails).",
        fmt(stride_at(sweep, 0.0)),
        r_level * 1e3,
        fmt(stride_at(sweep, 8.0)),
        r_8 * 1e3,
        r_max.to_degrees()
    )
}

fn sweep_chart(search: &RollingSearch) -> Chart {
    let mut c = chart(
        "Slope sweep: first-cycle stride against slope",
        "slope [°]",
        "stride [mm]",
    );
    let (best, paper) = &search.sweeps;
    for (i, (sweep, what)) in [(best, "optimum"), (paper, "paper schedule")]
        .into_iter()
        .enumerate()
    {
        let (rolled, failed): (Vec<&SweepPoint>, Vec<&SweepPoint>) =
            sweep.iter().partition(|s| s.rolled);
        // NaN where a slope does not roll, so the line breaks there instead of bridging it.
        c.series.push(series(
            format!("{what} (this model): rolls"),
            i,
            SeriesKind::Line {
                x: sweep.iter().map(|s| s.slope_deg).collect(),
                y: sweep
                    .iter()
                    .map(|s| if s.rolled { s.stride_mm } else { f64::NAN })
                    .collect(),
                dashed: i == 1,
            },
        ));
        c.series.push(series(
            "",
            i,
            SeriesKind::Points {
                x: rolled.iter().map(|s| s.slope_deg).collect(),
                y: rolled.iter().map(|s| s.stride_mm).collect(),
                yerr: None,
            },
        ));
        c.series.push(series(
            format!("{what}: does not roll"),
            i + 3,
            SeriesKind::Points {
                x: failed.iter().map(|s| s.slope_deg).collect(),
                y: failed.iter().map(|s| s.stride_mm).collect(),
                yerr: None,
            },
        ));
    }
    let (r_level, r_8, r_max) = PAPER_REPORTED;
    c.series.push(series(
        "paper (Wang et al. 2019): 106 mm level, 65 mm on 8°",
        7,
        SeriesKind::Points {
            x: vec![0.0, 8.0],
            y: vec![r_level * 1e3, r_8 * 1e3],
            yerr: None,
        },
    ));
    c.series.push(series(
        "paper's maximum slope 8° (9° fails)",
        7,
        SeriesKind::Line {
            x: vec![r_max.to_degrees(); 2],
            y: vec![0.0, 120.0],
            dashed: true,
        },
    ));
    c.note = Some(discrepancy(&search.paper_predicted, paper));
    c
}

/// Writes the report of a rolling-schedule optimisation into `dir`.
///
/// # Errors
/// Chart errors; [`crate::Error::Io`] for the files.
pub fn optimum_report(
    problem: &Problem,
    opt: &OptResult,
    search: &RollingSearch,
    dir: &Path,
) -> Result<()> {
    let mut figures = Vec::new();
    let (xy, xt) = track_charts(opt, search);
    write_svg(dir, "com_track.svg", &chart_svg(&xy, W, H)?, &mut figures)?;
    write_svg(dir, "com_x.svg", &chart_svg(&xt, W, H)?, &mut figures)?;
    write_svg(
        dir,
        "pressures.svg",
        &chart_svg(&pressure_chart(search), W, H)?,
        &mut figures,
    )?;
    write_svg(
        dir,
        "slope_sweep.svg",
        &chart_svg(&sweep_chart(search), W, H)?,
        &mut figures,
    )?;
    write_svg(
        dir,
        "snapshots_optimum.svg",
        &snapshots(&search.snapshots.0, "optimum")?,
        &mut figures,
    )?;
    write_svg(
        dir,
        "snapshots_paper.svg",
        &snapshots(&search.snapshots.1, "paper schedule")?,
        &mut figures,
    )?;

    let (s, ps) = (&opt.schedule, &search.paper_schedule);
    let (p, q) = (&opt.predicted, &search.paper_predicted);
    let missing = || Quantity::new(f64::NAN, "");
    let both = |a: &Named, b: &Named, name: &str, d: usize| {
        let (a, b) = (a.get(name).unwrap_or_else(missing), b.value(name));
        format!("{:.d$} {} (paper {b:.d$})", a.value, a.unit)
    };
    let slope = |x: &Named| {
        x.get("sweep_max_slope")
            .map_or("does not roll".to_string(), |m| format!("{:.0}°", m.value))
    };
    let mut rows: Vec<Vec<String>> = [
        ("stiffen edge 1", "stiffen", 3),
        ("bend edge 2", "bend", 3),
        ("hold", "hold", 3),
        ("release edge 2", "release_bend", 3),
        ("release edge 1", "release_stiffen", 3),
        ("cycle", "period", 3),
        ("p1", "p1", 4),
        ("p2", "p2", 4),
    ]
    .iter()
    .map(|&(label, name, d)| vec![label.into(), both(s, ps, name, d)])
    .collect();
    rows.push(vec!["level speed".into(), both(p, q, "speed", 2)]);
    rows.push(vec!["level stride".into(), both(p, q, "level_stride", 1)]);
    rows.push(vec![
        "rolls up to (sweep)".into(),
        format!("{} (paper schedule {})", slope(p), slope(q)),
    ]);
    if search.goal == Goal::Slope && p.get("max_slope").is_some() && q.get("max_slope").is_some() {
        rows.push(vec![
            "max slope (bisection)".into(),
            both(p, q, "max_slope", 2),
        ]);
    }
    rows.push(vec![
        "evaluations".into(),
        format!(
            "{} ({} failed), {} cycle(s) each",
            opt.evaluations,
            opt.get_extra("failed_evaluations")
                .map_or(0, |v| v.as_u64().unwrap_or(0)),
            search.limits.cycles
        ),
    ]);
    rows.push(vec!["active limits".into(), opt.active_limits.join(", ")]);
    rows.push(vec!["parameters".into(), opt.params_source.clone()]);
    let mut warnings = opt.warnings.clone();
    warnings.push(discrepancy(&search.paper_predicted, &search.sweeps.1));
    let what = match search.goal {
        Goal::Speed => "fastest level roll within the limits",
        Goal::Slope => "steepest slope that still rolls within the limits",
    };
    optimum_page(problem, what, rows, &warnings, figures, opt.elapsed_s, dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discrepancy_sentence_carries_the_numbers() {
        let pt = |s: f64, mm: f64, rolled| SweepPoint {
            slope_deg: s,
            stride_mm: mm,
            turn_deg: -120.0,
            rolled,
        };
        let perf = Named::new().with("sweep_max_slope", Quantity::new(12.0, "deg"));
        let sweep = [
            pt(0.0, 106.2, true),
            pt(8.0, 23.1, true),
            pt(13.0, -5.0, false),
        ];
        let s = discrepancy(&perf, &sweep);
        for needle in [
            "106.2 mm",
            "23.1 mm on 8°",
            "65 mm",
            "up to 12°",
            "8°, 9° fails",
        ] {
            assert!(s.contains(needle), "{needle}: {s}");
        }
    }
}
