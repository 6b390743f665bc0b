//! The rolling robot's schedule-optimisation report: shape snapshots at the phase boundaries
//! (small multiples at one scale), the optimum's CoM track against the paper schedule's,
//! pressures over time, the slope sweep with the paper's reported points and the slope
//! discrepancy stated in numbers, and the answer's table.
//!
//! Everything drawn was computed by the optimisation ([`RollingSearch`]): the snapshots placed
//! from the simulated pose ([`crate::robots::rolling::optimise::world_profile`]), the tracks,
//! the sampled pressures and the sweeps. The steepest schedule's tracks and snapshots are on the
//! slope it was optimised for ([`RollingSearch::track_slope`]), the fastest's on level ground.
//!
//! Choices, and why:
//! - Snapshots are one small panel per phase boundary, every panel with the same x range (the
//!   cycle's whole travel along the ground) and the same height range, so positions and sizes
//!   compare across panels; the time and what happened at that boundary title each panel.
//! - The sweep never plots a stride where the robot does not roll (that number is where a failed
//!   roll happened to stop, hundreds of mm below zero): failures are × marks in a "does not
//!   roll" strip at the bottom. Colour is the schedule, marker shape the outcome; the paper's
//!   measured values (black) are a series of their own, apart from this model run with the
//!   paper's schedule.
//! - When the search returns the paper's schedule itself, the two would draw on top of each
//!   other: they are drawn once, labelled as both.

use std::path::Path;

use crate::error::Result;
use crate::optimise::{Named, OptResult, Problem, Quantity};
use crate::report::parts::{chart, optimum_page, series, write_svg, H, W};
use crate::report::{
    chart_svg, escape_xml, panel_grid, text_width, Axis, Chart, SeriesKind, Shape,
};
use crate::robots::rolling::figures::time_arrows;
use crate::robots::rolling::model::simulate::Trajectory;
use crate::robots::rolling::optimise::{
    sweep_max_slope, Goal, RollingSearch, Snapshot, SweepPoint, Vars, PAPER_REPORTED,
};

/// Pixel width of one snapshot panel.
const SHOT_W: u32 = 400;
/// A snapshot panel's estimated plot width and the height of its title, axis and note (pixels):
/// the panel's height is chosen so that the plot has the data's aspect and equal aspect widens
/// neither axis much.
const SHOT_PLOT_W: f64 = 310.0;
const SHOT_FRAME_H: f64 = 110.0;
/// Snapshot panels per row.
const SHOT_COLS: usize = 3;

/// What has just happened at each phase boundary of the five-phase schedule, in order.
const BOUNDARY: [&str; 6] = [
    "start",
    "edge 1 stiffened",
    "edge 2 bent",
    "end of hold",
    "edge 2 released",
    "edge 1 released",
];

/// `v` degrees as a label: whole degrees without decimals, others to 0.1°.
fn deg(v: f64) -> String {
    if (v - v.round()).abs() < 1e-6 {
        format!("{:.0}°", v.round() + 0.0)
    } else {
        format!("{v:.1}°")
    }
}

/// Where the drawn runs are: "level ground" or "a 14.9° slope".
fn ground(slope_rad: f64) -> String {
    if slope_rad == 0.0 {
        "level ground".into()
    } else {
        format!("a {:.1}° slope", slope_rad.to_degrees())
    }
}

/// "1 cycle", "2 cycles".
fn cycles(n: usize) -> String {
    if n == 1 {
        "1 cycle".into()
    } else {
        format!("{n} cycles")
    }
}

/// Whether two schedules are the same (the search may return the paper's own).
fn same_schedule(a: &Vars, b: &Vars) -> bool {
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1.0);
    a.durations
        .iter()
        .zip(&b.durations)
        .all(|(x, y)| close(*x, *y))
        && close(a.p1, b.p1)
        && close(a.p2, b.p2)
}

/// The runs drawn: (run, legend name, palette index, dashed); one when the optimum is the
/// paper's schedule.
fn runs(search: &RollingSearch) -> Vec<(&Trajectory, &'static str, usize, bool)> {
    let (best, paper) = &search.tracks;
    if same_schedule(&search.best, &Vars::paper()) {
        vec![(best, "optimum = paper's schedule", 0, false)]
    } else {
        vec![
            (best, "optimum", 0, false),
            (paper, "paper's schedule", 1, true),
        ]
    }
}

/// A run's legend text: cycle, first-cycle stride and mean speed, from the run itself.
fn run_label(what: &str, run: &Trajectory, period: f64) -> String {
    let n = run.cycles.len().max(1) as f64;
    let total: f64 = run.cycles.iter().map(|c| c.stride).sum();
    let stride = run.cycles.first().map_or(0.0, |c| c.stride);
    let rolls = if run.cycles.iter().all(|c| c.rolled) && !run.cycles.is_empty() {
        ""
    } else {
        ", does not roll"
    };
    format!(
        "{what}: {period:.2} s cycle, {:.1} mm stride, {:.1} mm/s{rolls}",
        stride * 1e3,
        total * 1e3 / (n * period)
    )
}

fn track_charts(opt: &OptResult, search: &RollingSearch) -> (Chart, Chart) {
    let on = ground(search.track_slope);
    let mut xy = chart(
        &format!("CoM track on {on} over {}", cycles(search.limits.cycles)),
        "x along the ground [mm]",
        "CoM height above the ground [mm]",
    );
    xy.equal_aspect = true;
    let mut xt = chart(
        &format!("CoM advance along the ground against time, on {on}"),
        "time [s]",
        "x along the ground [mm]",
    );
    let mm = |v: &[f64]| v.iter().map(|v| v * 1e3).collect::<Vec<_>>();
    let runs = runs(search);
    // One arrow length for every run: 4 % of the widest x travel.
    let span = runs
        .iter()
        .flat_map(|r| r.0.x.iter())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    let len = 0.04 * (span.1 - span.0).max(1e-3) * 1e3;
    let (mut starts, mut ends, mut end_t) = (Vec::new(), Vec::new(), Vec::new());
    for (k, &(run, what, color, dashed)) in runs.iter().enumerate() {
        let period = if color == 0 {
            opt.schedule.value("period")
        } else {
            search.paper_schedule.value("period")
        };
        let label = run_label(what, run, period);
        let (x, y) = (mm(&run.x), mm(&run.y));
        xy.series.push(series(
            label.clone(),
            color,
            SeriesKind::Line {
                x: x.clone(),
                y: y.clone(),
                dashed,
            },
        ));
        xy.series.push(series(
            if k == 0 { "direction of time" } else { "" },
            color,
            SeriesKind::Arrows {
                pairs: time_arrows(&x, &y, 6, len),
            },
        ));
        xt.series.push(series(
            label,
            color,
            SeriesKind::Line {
                x: run.t.clone(),
                y: x.clone(),
                dashed,
            },
        ));
        if let (Some(&x0), Some(&y0), Some(&x1), Some(&y1), Some(&t1)) =
            (x.first(), y.first(), x.last(), y.last(), run.t.last())
        {
            starts.push(((x0, y0), run.t[0]));
            ends.push(((x1, y1), t1));
            end_t.push(format!("{t1:.2} s ({what})"));
        }
    }
    let start_label = "start (t = 0 s)".to_string();
    let end_label = format!("end: t = {}", end_t.join(", "));
    for (c, time_axis) in [(&mut xy, false), (&mut xt, true)] {
        for (pts, shape, label) in [
            (&starts, Shape::Ring, &start_label),
            (&ends, Shape::Triangle, &end_label),
        ] {
            let (x, y): (Vec<f64>, Vec<f64>) = pts
                .iter()
                .map(|&((x, y), t)| if time_axis { (t, x) } else { (x, y) })
                .unzip();
            c.series.push(series(
                label.clone(),
                7,
                SeriesKind::Symbols { x, y, shape },
            ));
        }
    }
    (xy, xt)
}

fn pressure_chart(search: &RollingSearch) -> Chart {
    let two = runs(search).len() == 2;
    let mut c = chart(
        if two {
            "Pressures over one cycle: optimum (solid) and paper's schedule (dashed)"
        } else {
            "Pressures over one cycle: optimum = paper's schedule"
        },
        "time [s]",
        "pressure [MPa]",
    );
    let (best, paper) = &search.pressures;
    let curves = if two {
        vec![(best, "optimum", false), (paper, "paper's schedule", true)]
    } else {
        vec![(best, "optimum = paper's schedule", false)]
    };
    for (curve, what, dashed) in curves {
        for (e, name) in [(0, "p1 (edge 1, stiffened)"), (1, "p2 (edge 2, bent)")] {
            c.series.push(series(
                format!("{what}: {name}"),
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

/// How a sweep's outcome reads: the slope up to which every slope of the sweep rolls and the
/// steepest isolated success beyond it (the roll/no-roll outcome near roll-over is not monotone).
pub(crate) fn steepest_sentence(sweep: &[SweepPoint]) -> String {
    let every = sweep_max_slope(sweep);
    let top = sweep
        .iter()
        .filter(|p| p.rolled)
        .map(|p| p.slope_deg)
        .reduce(f64::max);
    let first_fail = sweep.iter().find(|p| !p.rolled).map(|p| p.slope_deg);
    match (every, top) {
        (_, None) => "does not roll at any slope of the sweep".into(),
        (None, Some(y)) => format!(
            "does not roll on level ground; isolated successes up to {}",
            deg(y)
        ),
        (Some(x), Some(y)) if y > x + 1e-9 => format!(
            "rolls at every slope ≤ {}, isolated successes up to {}",
            deg(x),
            deg(y)
        ),
        (Some(x), Some(_)) => match first_fail {
            Some(f) => format!("rolls at every slope ≤ {}, at none from {}", deg(x), deg(f)),
            None => format!(
                "rolls at every slope of the sweep, up to its end at {}",
                deg(x)
            ),
        },
    }
}

/// The sentence stating the slope discrepancy between this model and the paper, with numbers,
/// from the paper schedule's slope sweep in this model.
pub(crate) fn discrepancy(sweep: &[SweepPoint]) -> String {
    let (r_level, r_8, r_max) = PAPER_REPORTED;
    let fmt = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.1} mm"));
    format!(
        "Slope discrepancy: with the paper's schedule this model strides {} on level ground \
         (paper: {:.0} mm), {} on 8° (paper: {:.0} mm) and {} (paper: rolls up to {}, {} fails).",
        fmt(stride_at(sweep, 0.0)),
        r_level * 1e3,
        fmt(stride_at(sweep, 8.0)),
        r_8 * 1e3,
        steepest_sentence(sweep),
        deg(r_max.to_degrees()),
        deg(r_max.to_degrees() + 1.0)
    )
}

/// The slope sweep of the optimum (`best`) and of the paper's schedule, run every `step_deg`
/// up to `max_deg`; `merged` when the optimum is the paper's schedule.
fn sweep_chart(
    best: &[SweepPoint],
    paper: &[SweepPoint],
    merged: bool,
    (step_deg, max_deg): (f64, f64),
) -> Chart {
    let mut c = chart(
        "Slope sweep: first-cycle stride against slope",
        "slope [°]",
        "stride [mm]",
    );
    let (r_level, r_8, r_max) = PAPER_REPORTED;
    let sweeps: Vec<(&[SweepPoint], &str, usize, bool)> = if merged {
        vec![(best, "optimum = paper's schedule (this model)", 0, false)]
    } else {
        vec![
            (best, "optimum (this model)", 0, false),
            (paper, "paper's schedule (this model)", 1, true),
        ]
    };
    let top = sweeps
        .iter()
        .flat_map(|s| s.0.iter())
        .filter(|p| p.rolled)
        .map(|p| p.stride_mm)
        .fold(r_level * 1e3, f64::max);
    let ymax = 1.08 * top;
    // The strip's height carries no stride: failures sit in it one row per series.
    let strip = 0.08 * ymax;
    let rows = sweeps.len() + 1;
    let row = |k: usize| strip * (k as f64 + 1.0) / (rows as f64 + 1.0);
    c.y_range = Some((0.0, ymax));
    // The strip first, so that everything is drawn over it.
    c.series.push(series(
        "does not roll (× at its slope; the strip's height is no stride)",
        7,
        SeriesKind::Span {
            axis: Axis::Y,
            from: 0.0,
            to: strip,
        },
    ));
    let mut note = vec![format!(
        "Every {} from 0 to {}.",
        deg(step_deg),
        deg(max_deg)
    )];
    for (k, &(sweep, what, color, dashed)) in sweeps.iter().enumerate() {
        let (rolled, failed): (Vec<&SweepPoint>, Vec<&SweepPoint>) =
            sweep.iter().partition(|s| s.rolled);
        // NaN where a slope does not roll, so the line breaks there instead of bridging it.
        c.series.push(series(
            "",
            color,
            SeriesKind::Line {
                x: sweep.iter().map(|s| s.slope_deg).collect(),
                y: sweep
                    .iter()
                    .map(|s| if s.rolled { s.stride_mm } else { f64::NAN })
                    .collect(),
                dashed,
            },
        ));
        c.series.push(series(
            format!("{what}: rolls"),
            color,
            SeriesKind::Symbols {
                x: rolled.iter().map(|s| s.slope_deg).collect(),
                y: rolled.iter().map(|s| s.stride_mm).collect(),
                shape: Shape::Disc,
            },
        ));
        if !failed.is_empty() {
            c.series.push(series(
                format!("{what}: does not roll"),
                color,
                SeriesKind::Symbols {
                    x: failed.iter().map(|s| s.slope_deg).collect(),
                    y: vec![row(k); failed.len()],
                    shape: Shape::Cross,
                },
            ));
        }
        // The paper's schedule is stated in the discrepancy sentence.
        if k == 0 && !merged {
            note.push(format!(
                "Optimum (this model): {}.",
                steepest_sentence(sweep)
            ));
        }
    }
    c.series.push(series(
        format!(
            "paper (measured, Wang et al. 2019): rolls, {:.0} mm level, {:.0} mm on 8°",
            r_level * 1e3,
            r_8 * 1e3
        ),
        7,
        SeriesKind::Symbols {
            x: vec![0.0, 8.0],
            y: vec![r_level * 1e3, r_8 * 1e3],
            shape: Shape::Diamond,
        },
    ));
    let fails = r_max.to_degrees() + 1.0;
    c.series.push(series(
        format!("paper (measured): does not roll on {}", deg(fails)),
        7,
        SeriesKind::Symbols {
            x: vec![fails],
            y: vec![row(sweeps.len())],
            shape: Shape::Cross,
        },
    ));
    note.push(discrepancy(paper));
    c.note = Some(note.join(" "));
    c
}

/// One panel per snapshot, all with the same ranges and equal aspect (one scale): `run` is the
/// run the snapshots were taken along, whose CoM path up to each snapshot is drawn.
fn snapshot_panels(shots: &[Snapshot], run: &Trajectory) -> Vec<Chart> {
    let (mut x0, mut x1, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, 0.0_f64);
    let mut y0 = 0.0_f64;
    for p in shots.iter().flat_map(|s| &s.profile) {
        (x0, x1) = (x0.min(p[0]), x1.max(p[0]));
        (y0, y1) = (y0.min(p[1]), y1.max(p[1]));
    }
    if x0 > x1 {
        (x0, x1) = (0.0, 1.0);
    }
    let pad = 0.04 * (x1 - x0);
    let (xr, yr) = ((x0 - pad, x1 + pad), (y0 - pad, y1 + pad));
    // The CoM path at about one point a pixel of the panel.
    let thin = (run.t.len() / SHOT_W as usize).max(1);
    shots
        .iter()
        .enumerate()
        .map(|(k, shot)| {
            let what = BOUNDARY.get(k).copied().unwrap_or("phase boundary");
            let mut c = chart(
                &format!("t = {:.2} s: {what}", shot.t),
                "x along the ground [mm]",
                "height [mm]",
            );
            (c.x_range, c.y_range, c.equal_aspect) = (Some(xr), Some(yr), true);
            // The ground: shaded below y = 0 across the whole panel.
            c.series.push(series(
                "",
                7,
                SeriesKind::Span {
                    axis: Axis::Y,
                    from: f64::NEG_INFINITY,
                    to: 0.0,
                },
            ));
            let (px, py): (Vec<f64>, Vec<f64>) = (0..run.t.len())
                .step_by(thin)
                .take_while(|&j| run.t[j] <= shot.t + 1e-9)
                .map(|j| (run.x[j] * 1e3, run.y[j] * 1e3))
                .unzip();
            c.series.push(series(
                "",
                1,
                SeriesKind::Line {
                    x: px,
                    y: py,
                    dashed: false,
                },
            ));
            c.series.push(series(
                "",
                0,
                SeriesKind::Polygon {
                    x: shot.profile.iter().map(|p| p[0]).collect(),
                    y: shot.profile.iter().map(|p| p[1]).collect(),
                    filled: true,
                },
            ));
            c.series.push(series(
                "",
                7,
                SeriesKind::Symbols {
                    x: vec![shot.com[0]],
                    y: vec![shot.com[1]],
                    shape: Shape::Ring,
                },
            ));
            let p = shot.pressures;
            c.note = Some(format!(
                "p1 {:.3} MPa, p2 {:.3} MPa; CoM at x = {:.0} mm",
                p[0] / 1e6,
                p[1] / 1e6,
                // + 0.0 turns a rounded −0 into 0.
                shot.com[0].round() + 0.0
            ));
            c
        })
        .collect()
}

/// `body` (an SVG document `w` × `h` px) under `title` with `note` wrapped beneath it, as one
/// document: the small-multiple grid has no title or caption of its own.
fn titled(body: &str, w: u32, h: u32, title: &str, note: &str) -> String {
    const TOP: f64 = 34.0;
    const LINE: f64 = 17.0;
    let mut lines: Vec<String> = vec![String::new()];
    for word in note.split_whitespace() {
        let last = lines.last_mut().map_or(0.0, |l| text_width(l, 12.0));
        if last + text_width(word, 12.0) > f64::from(w) - 30.0 {
            lines.push(String::new());
        }
        if let Some(l) = lines.last_mut() {
            if !l.is_empty() {
                l.push(' ');
            }
            l.push_str(word);
        }
    }
    let total = TOP + f64::from(h) + LINE * lines.len() as f64 + 8.0;
    let mut out = format!(
        "<svg width=\"{w}\" height=\"{total:.0}\" viewBox=\"0 0 {w} {total:.0}\" \
         xmlns=\"http://www.w3.org/2000/svg\">\n<rect width=\"{w}\" height=\"{total:.0}\" \
         fill=\"white\"/>\n<text x=\"{}\" y=\"22\" text-anchor=\"middle\" font-family=\"sans-serif\" \
         font-size=\"16\">{}</text>\n",
        w / 2,
        escape_xml(title)
    );
    out.push_str(&body.replacen("<svg ", &format!("<svg x=\"0\" y=\"{TOP}\" "), 1));
    for (i, l) in lines.iter().enumerate() {
        out.push_str(&format!(
            "<text x=\"12\" y=\"{:.0}\" font-family=\"sans-serif\" font-size=\"12\" \
             fill=\"#555555\">{}</text>\n",
            TOP + f64::from(h) + LINE * (i as f64 + 0.9),
            escape_xml(l)
        ));
    }
    out.push_str("</svg>\n");
    out
}

/// The snapshot figure of `shots` taken along `run` on `slope` (rad), `which` schedule.
fn snapshots(shots: &[Snapshot], run: &Trajectory, slope: f64, which: &str) -> Result<String> {
    let panels = snapshot_panels(shots, run);
    let aspect = match panels.first().map(|c| (c.x_range, c.y_range)) {
        Some((Some(x), Some(y))) => (y.1 - y.0) / (x.1 - x.0),
        _ => 0.5,
    };
    let shot_h = (SHOT_PLOT_W * aspect + SHOT_FRAME_H).clamp(220.0, 420.0) as u32;
    let svgs = panels
        .iter()
        .map(|c| chart_svg(c, SHOT_W, shot_h))
        .collect::<Result<Vec<_>>>()?;
    let grid = panel_grid(&svgs, SHOT_COLS, SHOT_W, shot_h)?;
    let cols = SHOT_COLS.min(svgs.len()) as u32;
    let rows = svgs.len().div_ceil(SHOT_COLS) as u32;
    let frame = if slope == 0.0 {
        "x along the ground, height above it".to_string()
    } else {
        format!(
            "the ground's frame: x up the {:.1}° slope, height normal to it",
            slope.to_degrees()
        )
    };
    let note = format!(
        "Each panel: the shape at that time (blue), its CoM (ring), the CoM's path so far \
         (vermillion) and the ground (grey); {frame}. Every panel has the same axes and scale (equal \
         aspect), so positions and shapes compare across panels. Pressures of edges 1 \
         (stiffened) and 2 (bent, on the ground at the start)."
    );
    Ok(titled(
        &grid,
        cols * SHOT_W,
        rows * shot_h,
        &format!(
            "Shapes at the phase boundaries: {which} on {}",
            ground(slope)
        ),
        &note,
    ))
}

/// A quantity's unit as printed after its value: `°` for degrees, nothing when dimensionless.
fn unit_suffix(unit: &str) -> String {
    match unit {
        "deg" | "°" => "°".into(),
        "" | "–" => String::new(),
        u => format!(" {u}"),
    }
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
        &chart_svg(
            &sweep_chart(
                &search.sweeps.0,
                &search.sweeps.1,
                runs(search).len() == 1,
                (
                    search.limits.sweep_step.to_degrees(),
                    search.limits.sweep_max.to_degrees(),
                ),
            ),
            W,
            600,
        )?,
        &mut figures,
    )?;
    let (shots, tracks, slope) = (&search.snapshots, &search.tracks, search.track_slope);
    write_svg(
        dir,
        "snapshots_optimum.svg",
        &snapshots(&shots.0, &tracks.0, slope, "optimum")?,
        &mut figures,
    )?;
    write_svg(
        dir,
        "snapshots_paper.svg",
        &snapshots(&shots.1, &tracks.1, slope, "paper's schedule")?,
        &mut figures,
    )?;

    let (s, ps) = (&opt.schedule, &search.paper_schedule);
    let (p, q) = (&opt.predicted, &search.paper_predicted);
    let missing = || Quantity::new(f64::NAN, "");
    let both = |a: &Named, b: &Named, name: &str, d: usize| {
        let (a, b) = (a.get(name).unwrap_or_else(missing), b.value(name));
        let u = unit_suffix(&a.unit);
        format!("{:.d$}{u} (paper's schedule {b:.d$}{u})", a.value)
    };
    let merged = same_schedule(&search.best, &Vars::paper());
    let slopes = if merged {
        format!(
            "{} (the optimum is the paper's schedule)",
            steepest_sentence(&search.sweeps.0)
        )
    } else {
        format!(
            "{} (paper's schedule: {})",
            steepest_sentence(&search.sweeps.0),
            steepest_sentence(&search.sweeps.1)
        )
    };
    // The answer leads the table (and so the overview's headline), the schedule follows.
    let mut rows: Vec<Vec<String>> = Vec::new();
    if search.goal == Goal::Slope && p.get("max_slope").is_some() && q.get("max_slope").is_some() {
        rows.push(vec![
            "steepest slope (bisection)".into(),
            both(p, q, "max_slope", 2),
        ]);
    }
    let sweep_row = vec!["slope sweep".into(), slopes];
    if search.goal == Goal::Slope {
        rows.push(sweep_row.clone());
    }
    rows.push(vec!["level speed".into(), both(p, q, "speed", 2)]);
    rows.push(vec!["level stride".into(), both(p, q, "level_stride", 1)]);
    if search.goal == Goal::Speed {
        rows.push(sweep_row);
    }
    rows.extend(
        [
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
        .map(|&(label, name, d)| vec![label.into(), both(s, ps, name, d)]),
    );
    rows.push(vec![
        "evaluations".into(),
        format!(
            "{} ({} failed), {} each",
            opt.evaluations,
            opt.get_extra("failed_evaluations")
                .map_or(0, |v| v.as_u64().unwrap_or(0)),
            cycles(search.limits.cycles)
        ),
    ]);
    rows.push(vec!["active limits".into(), opt.active_limits.join(", ")]);
    rows.push(vec!["parameters".into(), opt.params_source.clone()]);
    let mut warnings = opt.warnings.clone();
    warnings.push(discrepancy(&search.sweeps.1));
    let what = match search.goal {
        Goal::Speed => "fastest level roll within the limits",
        Goal::Slope => "steepest slope that still rolls within the limits",
    };
    optimum_page(problem, what, rows, &warnings, figures, opt.elapsed_s, dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(s: f64, mm: f64, rolled: bool) -> SweepPoint {
        SweepPoint {
            slope_deg: s,
            stride_mm: mm,
            turn_deg: -120.0,
            rolled,
        }
    }

    #[test]
    fn discrepancy_sentence_carries_the_numbers() {
        let sweep = [
            pt(0.0, 106.2, true),
            pt(8.0, 23.1, true),
            pt(12.0, 20.0, true),
            pt(13.0, -5.0, false),
        ];
        let s = discrepancy(&sweep);
        for needle in [
            "106.2 mm",
            "23.1 mm on 8°",
            "65 mm",
            "rolls at every slope ≤ 12°, at none from 13°",
            "rolls up to 8°, 9° fails",
        ] {
            assert!(s.contains(needle), "{needle}: {s}");
        }
    }

    #[test]
    fn the_steepest_slope_is_read_from_the_sweep() {
        let sweep: Vec<SweepPoint> = [true, true, true, false, true, false, true, false]
            .iter()
            .enumerate()
            .map(|(k, &r)| pt(2.0 * k as f64, if r { 10.0 } else { -500.0 }, r))
            .collect();
        assert_eq!(
            steepest_sentence(&sweep),
            "rolls at every slope ≤ 4°, isolated successes up to 12°"
        );
        assert_eq!(
            steepest_sentence(&[pt(0.0, 1.0, true), pt(0.5, 1.0, true)]),
            "rolls at every slope of the sweep, up to its end at 0.5°"
        );
        assert_eq!(
            steepest_sentence(&[pt(0.0, -1.0, false), pt(1.0, 3.0, true)]),
            "does not roll on level ground; isolated successes up to 1°"
        );
        assert_eq!(
            steepest_sentence(&[pt(0.0, -1.0, false)]),
            "does not roll at any slope of the sweep"
        );
    }

    /// Every y a chart's series draws (spans excluded: they carry no data).
    fn drawn_ys(c: &Chart) -> Vec<f64> {
        c.series
            .iter()
            .flat_map(|s| match &s.kind {
                SeriesKind::Line { y, .. } | SeriesKind::Symbols { y, .. } => y.clone(),
                SeriesKind::Points { y, .. } | SeriesKind::Polygon { y, .. } => y.clone(),
                _ => Vec::new(),
            })
            .filter(|y| y.is_finite())
            .collect()
    }

    #[test]
    fn failed_slopes_are_crosses_in_the_strip_and_no_stride_is_negative() {
        let best = [
            pt(0.0, 140.0, true),
            pt(1.0, -530.0, false),
            pt(2.0, -520.0, false),
        ];
        let paper = [
            pt(0.0, 105.0, true),
            pt(1.0, 80.0, true),
            pt(2.0, -510.0, false),
        ];
        let c = sweep_chart(&best, &paper, false, (1.0, 2.0));
        assert!(drawn_ys(&c).iter().all(|&y| y >= 0.0), "{:?}", drawn_ys(&c));
        assert_eq!(c.y_range.map(|r| r.0), Some(0.0));
        let strip = c
            .series
            .iter()
            .find_map(|s| match s.kind {
                SeriesKind::Span {
                    axis: Axis::Y, to, ..
                } => Some(to),
                _ => None,
            })
            .unwrap();
        let crosses: Vec<(&str, &Vec<f64>)> = c
            .series
            .iter()
            .filter_map(|s| match &s.kind {
                SeriesKind::Symbols {
                    y,
                    shape: Shape::Cross,
                    ..
                } => Some((s.label.as_str(), y)),
                _ => None,
            })
            .collect();
        // The optimum's two failures, the paper schedule's one, the paper's measured 9°.
        let n: Vec<usize> = crosses.iter().map(|c| c.1.len()).collect();
        assert_eq!(n, [2, 1, 1], "{crosses:?}");
        assert!(crosses
            .iter()
            .flat_map(|c| c.1)
            .all(|&y| y > 0.0 && y < strip));
        // Measured and modelled paper values are separate series.
        let labels: Vec<&str> = c.series.iter().map(|s| s.label.as_str()).collect();
        assert!(labels.iter().any(|l| l.starts_with("paper (measured")));
        assert!(labels.contains(&"paper's schedule (this model): rolls"));
        let note = c.note.clone().unwrap();
        assert!(note.contains("Optimum (this model): rolls at every slope ≤ 0°, at none from 1°"));
        let svg = chart_svg(&c, W, 600).unwrap();
        roxmltree::Document::parse(&svg).unwrap();
    }

    #[test]
    fn snapshots_share_one_scale_and_are_titled_by_time() {
        let tri = |x: f64, h: f64| vec![[x - 100.0, 0.0], [x + 100.0, 0.0], [x, h]];
        let shots: Vec<Snapshot> = (0..6)
            .map(|k| {
                let x = 20.0 * k as f64;
                Snapshot {
                    t: k as f64,
                    profile: tri(x, 120.0 + 10.0 * k as f64),
                    com: [x, 50.0],
                    pressures: [0.06e6, 0.2e6, 0.0],
                }
            })
            .collect();
        let t: Vec<f64> = (0..=500).map(|k| f64::from(k) / 100.0).collect();
        let run = Trajectory {
            x: t.iter().map(|t| 0.02 * t).collect(),
            y: vec![0.05; t.len()],
            phi: vec![0.0; t.len()],
            pressures: vec![[0.0; 3]; t.len()],
            cycles: Vec::new(),
            max_penetration: 0.0,
            steps: 0,
            t,
        };
        let panels = snapshot_panels(&shots, &run);
        assert_eq!(panels.len(), 6);
        for c in &panels {
            assert_eq!(
                (c.x_range, c.y_range),
                (panels[0].x_range, panels[0].y_range)
            );
            assert!(c.equal_aspect);
            assert!(
                c.series.iter().all(|s| s.label.is_empty()),
                "no legend entries"
            );
        }
        assert_eq!(panels[2].title, "t = 2.00 s: edge 2 bent");
        let svg = snapshots(&shots, &run, 0.1, "optimum").unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        // Same ranges on plot areas of the same pixel size: the same scale in every panel.
        let rects: Vec<(Option<&str>, Option<&str>)> = doc
            .descendants()
            .filter(|n| n.has_tag_name("clipPath"))
            .filter_map(|n| n.children().find(|c| c.has_tag_name("rect")))
            .map(|r| (r.attribute("width"), r.attribute("height")))
            .collect();
        assert_eq!(rects.len(), 6);
        assert!(rects.iter().all(|r| *r == rects[0]), "{rects:?}");
        let texts: Vec<&str> = doc.descendants().filter_map(|n| n.text()).collect();
        assert!(
            texts.iter().any(|t| t.contains("on a 5.7° slope")),
            "{texts:?}"
        );
        assert!(
            !texts.iter().any(|t| t.trim() == "1"),
            "no bare numbers as labels"
        );
    }
}
