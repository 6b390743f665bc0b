//! The snake's fit report: each trial's measured and fitted CoM path in a grid of small panels,
//! the body at a few instants, speed against frequency with the sweep's data, speed against
//! pressure, residuals and the parameter table. It only draws: the fitted paths, speeds, curves,
//! couplings and the body come from the fit stage ([`figures`](super::figures)).
//!
//! Why the tracks are small multiples: nine paths overlaid in one plot repeat the palette's
//! colours and hide one another; one panel a trial, on shared axes, keeps each readable and the
//! trials comparable. A path alone does not say which way it was travelled, so each panel marks
//! its start (ring) and end (triangle), shows the direction of time with arrows, and draws the
//! fitted body at the end with its head marked.

use std::path::Path;

use crate::data::Data;
use crate::error::Result;
use crate::experiment::Experiment;
use crate::fit::{Block, FitOutcome};
use crate::report::parts::{
    chart, data_word, finish_fit_report, residual_figures, series, write_svg, H, W,
};
use crate::report::{
    chart_svg, escape_xml, palette, panel_grid, text_width, Series, SeriesKind, Shape, FONT,
};
use crate::robots::snake::figures::{
    BlockFigure, Body, Coupling, Figures, Sweep, Track, TrialFigure,
};
use crate::robots::snake::model::PSI;

/// Size of one panel of the track grid (pixels): three fit the page's width.
const PANEL_W: u32 = 400;
/// Height of one panel.
const PANEL_H: u32 = 300;
/// Measured samples drawn per trial at most (a panel is too small for more to be told apart).
const MARKERS: usize = 40;
/// Fitted-path vertices drawn per trial at most (a line needs no more points than pixels).
const LINE_POINTS: usize = 200;

/// Palette indices of the track panels: distinct, and the coupling's longest pair (bluish green)
/// contrasts with both the data (blue) and the model (vermillion); the coupled pairs are thin
/// and translucent black, so grey.
const DATA: usize = 0;
const MODEL: usize = 1;
const LONGEST: usize = 2;
const BODY: usize = 4;
const COUPLING: usize = 7;
const MARK: usize = 7;

/// Writes the fit report of a snake experiment into `dir`: `blocks` are the fitted data, `fig`
/// what the fit stage computed of the model.
///
/// # Errors
/// Chart errors, [`crate::Error::Io`] for the files.
pub fn fit_report(
    exp: &Experiment,
    blocks: &[Block],
    outcome: &FitOutcome,
    fig: &Figures,
    dir: &Path,
) -> Result<()> {
    let mut figures = Vec::new();
    let tracks: Vec<&Track> = fig
        .blocks
        .iter()
        .filter_map(|f| match f {
            BlockFigure::Track(t) => Some(t),
            _ => None,
        })
        .collect();
    if !tracks.is_empty() {
        write_svg(
            dir,
            "com_paths.svg",
            &tracks_figure(&tracks, tracks_word(blocks))?,
            &mut figures,
        )?;
        let trials: Vec<&TrialFigure> = tracks.iter().flat_map(|t| &t.trials).collect();
        if let Some(svg) = coupling_figure(&trials, tracks_word(blocks))? {
            write_svg(dir, "frechet_coupling.svg", &svg, &mut figures)?;
        }
    }
    let tau_a = outcome.params.get("tau_a").ok();
    for (bi, (b, bf)) in blocks.iter().zip(&fig.blocks).enumerate() {
        if let (Data::SpeedSweep(sw), BlockFigure::Sweep(fitted)) = (&b.dataset.data, bf) {
            let mut c = chart(
                &format!(
                    "Mean CoM speed over {} s runs against frequency",
                    fitted.duration
                ),
                "frequency [Hz]",
                "speed [mm/s]",
            );
            for (pi, (p, curve)) in fitted.speed.iter().enumerate() {
                let sel: Vec<usize> = (0..sw.amplitude.len())
                    .filter(|&i| sw.amplitude[i] == *p)
                    .collect();
                c.series.push(series(
                    format!("{}, {:.2} psi", data_word(&b.dataset), p / PSI),
                    pi,
                    SeriesKind::Points {
                        x: sel.iter().map(|&i| sw.frequency[i]).collect(),
                        y: sel.iter().map(|&i| sw.speed[i] * 1e3).collect(),
                        yerr: sw
                            .speed_std
                            .as_ref()
                            .map(|sd| sel.iter().map(|&i| sd[i] * 1e3).collect()),
                    },
                ));
                c.series.push(series(
                    format!("fit, {:.2} psi", p / PSI),
                    pi,
                    SeriesKind::Line {
                        x: fitted.frequency.clone(),
                        y: curve.iter().map(|v| v * 1e3).collect(),
                        dashed: false,
                    },
                ));
            }
            c.note = Some(sweep_note(fitted, tau_a));
            write_svg(
                dir,
                &format!("speed_sweep_{bi}.svg"),
                &chart_svg(&c, W, H)?,
                &mut figures,
            )?;
        }
    }
    // (frequency, pressure, measured speed, fitted speed) of each gait-driven track, m/s.
    let track_speeds: Vec<(f64, f64, f64, f64)> = tracks
        .iter()
        .filter_map(|t| {
            let (pressure, frequency) = t.gait?;
            Some((frequency, pressure, t.measured_speed, t.fitted_speed))
        })
        .collect();
    if !track_speeds.is_empty() {
        let mut c = chart(
            "Mean CoM speed of each track against pressure, one series per frequency",
            "pressure [psi]",
            "speed [mm/s]",
        );
        let mut freqs: Vec<f64> = track_speeds.iter().map(|t| t.0).collect();
        freqs.sort_by(f64::total_cmp);
        freqs.dedup();
        let word = tracks_word(blocks);
        for (fi, f) in freqs.iter().enumerate() {
            let mut pts: Vec<&(f64, f64, f64, f64)> =
                track_speeds.iter().filter(|t| t.0 == *f).collect();
            pts.sort_by(|a, b| a.1.total_cmp(&b.1));
            let x: Vec<f64> = pts.iter().map(|t| t.1 / PSI).collect();
            c.series.push(series(
                format!("{word}, {f:.3} Hz"),
                fi,
                SeriesKind::Points {
                    x: x.clone(),
                    y: pts.iter().map(|t| t.2 * 1e3).collect(),
                    yerr: None,
                },
            ));
            c.series.push(series(
                format!("fitted, {f:.3} Hz"),
                fi,
                SeriesKind::Line {
                    x,
                    y: pts.iter().map(|t| t.3 * 1e3).collect(),
                    dashed: true,
                },
            ));
        }
        c.note = Some(
            "Displacement of each track's first trial over its duration (the paper's protocol); \
             the dashed lines join the fitted model's speeds at the tracks' pressures."
                .into(),
        );
        write_svg(
            dir,
            "speed_vs_pressure.svg",
            &chart_svg(&c, W, H)?,
            &mut figures,
        )?;
    }
    if let Some(body) = &fig.body {
        write_svg(dir, "body.svg", &body_chart(body)?, &mut figures)?;
    }
    let resid = residual_figures(blocks, &fig.predictions, &outcome.block_sigma);
    finish_fit_report(exp, &outcome.result, &resid, figures, dir)
}

/// What the tracks' points are called: synthetic when every track file says so.
fn tracks_word(blocks: &[Block]) -> &str {
    let mut words = blocks
        .iter()
        .filter(|b| matches!(b.dataset.data, Data::ComTrack(_)))
        .map(|b| data_word(&b.dataset));
    let first = words.next().unwrap_or("measured");
    if words.all(|w| w == first) {
        first
    } else {
        "measured and synthetic"
    }
}

/// The sweep's caption, from the plotted curves: where each fitted curve peaks, and that
/// frequency against the fitted actuator time constant `tau_a` (s).
fn sweep_note(sweep: &Sweep, tau_a: Option<f64>) -> String {
    let step = match sweep.frequency.as_slice() {
        [a, b, ..] => format!("every {} Hz", trim_number(b - a)),
        _ => "at one frequency".to_string(),
    };
    let peaks: Vec<String> = sweep
        .speed
        .iter()
        .filter_map(|(p, curve)| {
            let (i, v) = curve
                .iter()
                .enumerate()
                .filter(|(_, v)| v.is_finite())
                .max_by(|a, b| a.1.total_cmp(b.1))?;
            let f = *sweep.frequency.get(i)?;
            let product = tau_a.map_or(String::new(), |t| format!(", f·tau_a = {:.2}", f * t));
            Some(format!(
                "at {:.2} psi it peaks at {:.1} mm/s at {f:.3} Hz{product}",
                p / PSI,
                v * 1e3
            ))
        })
        .collect();
    let tau = tau_a.map_or(String::new(), |t| format!(" (fitted tau_a = {t:.3} s)"));
    format!(
        "The fitted model is evaluated {step} and joined by straight lines; {}{tau}.",
        peaks.join("; ")
    )
}

/// `v` with at most four decimals and no trailing zeros (a grid step such as 0.025).
fn trim_number(v: f64) -> String {
    let s = format!("{v:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Every trial of `tracks` in a grid of panels on shared axes, with one legend and caption.
fn tracks_figure(tracks: &[&Track], word: &str) -> Result<String> {
    let trials: Vec<&TrialFigure> = tracks.iter().flat_map(|t| &t.trials).collect();
    let frechet = trials.iter().any(|t| t.coupling.is_some());
    // One sampling of the measured markers for every panel, so that they read alike.
    let every = trials
        .iter()
        .map(|t| t.paths.measured.len().div_ceil(MARKERS))
        .max()
        .unwrap_or(1)
        .max(1);
    let (x_range, y_range) = shared_ranges(&trials);
    let mut panels = Vec::new();
    for t in &trials {
        panels.push(chart_svg(
            &trial_chart(t, every, x_range, y_range),
            PANEL_W,
            PANEL_H,
        )?);
    }
    let cols = trials.len().min(3);
    let grid = panel_grid(&panels, cols, PANEL_W, PANEL_H)?;
    let width = f64::from(PANEL_W) * cols as f64;
    let height = f64::from(PANEL_H) * trials.len().div_ceil(cols) as f64;
    let mut legend = vec![
        (Sample::Disc(DATA), format!("{word}, one sample in {every}")),
        (Sample::Line(MODEL), "fitted model".to_string()),
        (Sample::Ring(MARK), "start".to_string()),
        (Sample::Triangle(MARK), "end".to_string()),
        (Sample::Arrow(MARK), "direction of time".to_string()),
        (
            Sample::Body(BODY),
            "fitted body at the end (link centres), ◆ its head".to_string(),
        ),
    ];
    if frechet {
        legend.push((
            Sample::Line(LONGEST),
            "longest pair of the Fréchet coupling (its length in each panel)".into(),
        ));
    }
    let mut note = String::from(
        "One panel per trial, all on the same axes; y is stretched against x (not to scale). \
         Displacements from each trial's first frame; the fitted path is translated onto the \
         measured one by least squares.",
    );
    if frechet {
        note.push_str(
            " The fit compares each trial by its discrete Fréchet distance, the length of the \
             longest pair of the optimal coupling of the two paths, divided by the measured \
             path's bounding-box diagonal (in each panel's legend); the next figure shows the \
             coupling to scale.",
        );
    }
    let logged: Vec<&str> = trials
        .iter()
        .filter(|t| t.drive.starts_with("logged"))
        .map(|t| t.label.as_str())
        .collect();
    if !logged.is_empty() {
        note.push_str(&format!(
            " Logged trials ({}): peak and frequency are read from the commands each trial was \
             sent (the frequency from their zero crossings).",
            logged.join(", ")
        ));
    }
    let title = format!("CoM path of every trial, {word}: data as markers, fitted model as lines");
    Ok(framed(&title, &grid, width, height, &legend, &note))
}

/// Axis ranges (mm) holding every panel's paths, bodies and couplings, with a 5 % margin.
fn shared_ranges(trials: &[&TrialFigure]) -> ((f64, f64), (f64, f64)) {
    let pts = trials.iter().flat_map(|t| {
        let p = &t.paths;
        p.measured.iter().chain(&p.fitted).chain(&p.body_end)
    });
    let (lo, hi) = pts.filter(|p| p[0].is_finite() && p[1].is_finite()).fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    );
    if lo[0] > hi[0] {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    let pad = |a: f64, b: f64| {
        let m = 0.05 * (b - a).max(1.0);
        (a - m, b + m)
    };
    (pad(lo[0], hi[0]), pad(lo[1], hi[1]))
}

/// One trial's panel: markers every `every` samples, the fitted path, start and end, arrows
/// along the fitted path, the fitted body at the end and, for a Fréchet fit, the coupling.
fn trial_chart(
    t: &TrialFigure,
    every: usize,
    x_range: (f64, f64),
    y_range: (f64, f64),
) -> crate::report::Chart {
    let (meas, fit) = (&t.paths.measured, &t.paths.fitted);
    let mut c = chart(&t.drive, "x [mm]", "y [mm]");
    c.x_range = Some(x_range);
    c.y_range = Some(y_range);
    let (mx, my) = sampled(meas, every);
    c.series.push(series(
        "",
        DATA,
        SeriesKind::Points {
            x: mx,
            y: my,
            yerr: None,
        },
    ));
    let body = &t.paths.body_end;
    c.series.push(series(
        "",
        BODY,
        SeriesKind::Line {
            x: body.iter().map(|p| p[0]).collect(),
            y: body.iter().map(|p| p[1]).collect(),
            dashed: false,
        },
    ));
    let (fx, fy) = sampled(fit, fit.len().div_ceil(LINE_POINTS).max(1));
    c.series.push(series(
        "",
        MODEL,
        SeriesKind::Line {
            x: fx,
            y: fy,
            dashed: false,
        },
    ));
    if let Some(cp) = &t.coupling {
        c.series.extend(longest_pair(cp));
    }
    c.series.push(series(
        "",
        MARK,
        SeriesKind::Arrows {
            pairs: time_arrows(fit, x_range, y_range),
        },
    ));
    let end_marks = [
        (meas.first(), Shape::Ring),
        (meas.last(), Shape::Triangle),
        (body.last(), Shape::Diamond),
    ];
    for (at, shape) in end_marks {
        if let Some(p) = at {
            let color = if shape == Shape::Diamond { BODY } else { MARK };
            c.series.push(series(
                "",
                color,
                SeriesKind::Symbols {
                    x: vec![p[0]],
                    y: vec![p[1]],
                    shape,
                },
            ));
        }
    }
    c
}

/// A coupling's longest pair: a line with a square at each end (so that it is found even where
/// it is a few pixels long), its length in the legend.
fn longest_pair(cp: &Coupling) -> [Series; 2] {
    let (a, b) = cp.longest;
    [
        series(
            format!(
                "longest coupled pair {:.2} mm ({:.2} % of the diagonal)",
                cp.distance,
                cp.normalised * 100.0
            ),
            LONGEST,
            SeriesKind::Line {
                x: vec![a[0], b[0]],
                y: vec![a[1], b[1]],
                dashed: false,
            },
        ),
        series(
            "",
            LONGEST,
            SeriesKind::Symbols {
                x: vec![a[0], b[0]],
                y: vec![a[1], b[1]],
                shape: Shape::Square,
            },
        ),
    ]
}

/// Each trial's Fréchet coupling around its longest pair, to scale: at the scale of a whole
/// track the coupled pairs are a few pixels long, so the coupling is shown where it matters.
fn coupling_figure(trials: &[&TrialFigure], word: &str) -> Result<Option<String>> {
    let mut panels = Vec::new();
    for t in trials {
        let Some(cp) = &t.coupling else {
            continue;
        };
        panels.push(chart_svg(&coupling_chart(t, cp), PANEL_W, PANEL_H)?);
    }
    if panels.is_empty() {
        return Ok(None);
    }
    let cols = panels.len().min(3);
    let rows = panels.len().div_ceil(cols);
    let grid = panel_grid(&panels, cols, PANEL_W, PANEL_H)?;
    let legend = [
        (Sample::Disc(DATA), format!("{word}, every sample")),
        (Sample::Line(MODEL), "fitted model".to_string()),
        (Sample::Thin(COUPLING), "coupled pairs".to_string()),
        (
            Sample::Line(LONGEST),
            "longest coupled pair (its length in each panel)".to_string(),
        ),
    ];
    let note = format!(
        "The optimal discrete Fréchet coupling of each trial's fitted path with its measured \
         one, in a window around its longest pair; x and y to the same scale. The longest pair's \
         length is the trial's Fréchet distance; the fit minimises it divided by the measured \
         path's bounding-box diagonal. Each window spans at least {} mm, and four times the \
         longest pair.",
        trim_number(2.0 * ZOOM_MIN)
    );
    Ok(Some(framed(
        "Fréchet coupling of every trial, around its longest pair (to scale)",
        &grid,
        f64::from(PANEL_W) * cols as f64,
        f64::from(PANEL_H) * rows as f64,
        &legend,
        &note,
    )))
}

/// Half the width of a coupling window at least (mm).
const ZOOM_MIN: f64 = 10.0;

/// One trial's coupling in a window around its longest pair: every measured sample and fitted
/// vertex and every coupled pair inside it.
fn coupling_chart(t: &TrialFigure, cp: &Coupling) -> crate::report::Chart {
    let (meas, fit) = (&t.paths.measured, &t.paths.fitted);
    let (a, b) = cp.longest;
    let centre = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
    let half = (2.0 * cp.distance).max(ZOOM_MIN);
    let aspect = f64::from(PANEL_H) / f64::from(PANEL_W);
    let mut c = chart(&t.drive, "x [mm]", "y [mm]");
    c.x_range = Some((centre[0] - half, centre[0] + half));
    c.y_range = Some((centre[1] - half * aspect, centre[1] + half * aspect));
    c.equal_aspect = true;
    // Points well outside the window are left out (the SVG would carry them, clipped), and a
    // line is broken there; the margin lets lines run on to the window's edge.
    let near = |p: &[f64; 2]| {
        (p[0] - centre[0]).abs() <= 1.4 * half && (p[1] - centre[1]).abs() <= 1.4 * half
    };
    let masked = |pts: &[[f64; 2]]| -> (Vec<f64>, Vec<f64>) {
        pts.iter()
            .map(|p| {
                if near(p) {
                    (p[0], p[1])
                } else {
                    (f64::NAN, f64::NAN)
                }
            })
            .unzip()
    };
    c.series.push(series(
        "",
        COUPLING,
        SeriesKind::Segments {
            pairs: cp
                .pairs
                .iter()
                .filter_map(|&(i, j)| Some((fit.get(i)?, meas.get(j)?)))
                .filter(|(p, q)| near(p) || near(q))
                .map(|(p, q)| (pair(p), pair(q)))
                .collect(),
        },
    ));
    let (mx, my) = masked(meas);
    let keep: Vec<usize> = (0..mx.len()).filter(|&i| mx[i].is_finite()).collect();
    c.series.push(series(
        "",
        DATA,
        SeriesKind::Points {
            x: keep.iter().map(|&i| mx[i]).collect(),
            y: keep.iter().map(|&i| my[i]).collect(),
            yerr: None,
        },
    ));
    let (fx, fy) = masked(fit);
    c.series.push(series(
        "",
        MODEL,
        SeriesKind::Line {
            x: fx,
            y: fy,
            dashed: false,
        },
    ));
    c.series.extend(longest_pair(cp));
    c
}

/// `p` as a tuple.
fn pair(p: &[f64; 2]) -> (f64, f64) {
    (p[0], p[1])
}

/// Every `every`-th point of `pts` and the last, as x and y.
fn sampled(pts: &[[f64; 2]], every: usize) -> (Vec<f64>, Vec<f64>) {
    let mut keep: Vec<&[f64; 2]> = pts.iter().step_by(every).collect();
    if pts.len() > 1 && (pts.len() - 1) % every != 0 {
        keep.extend(pts.last());
    }
    keep.iter().map(|p| (p[0], p[1])).unzip()
}

/// Three arrows along `path`, at a quarter, half and three quarters of its samples, each from a
/// sample to the first later one about 18 px away in a panel of the given ranges (so that the
/// arrowhead sits on a visible shaft at any speed).
fn time_arrows(
    path: &[[f64; 2]],
    x_range: (f64, f64),
    y_range: (f64, f64),
) -> Vec<((f64, f64), (f64, f64))> {
    // The plot area of a panel, roughly: its size less the axes, title and legend.
    let sx = (f64::from(PANEL_W) - 90.0) / (x_range.1 - x_range.0);
    let sy = (f64::from(PANEL_H) - 100.0) / (y_range.1 - y_range.0);
    let n = path.len();
    [1, 2, 3]
        .iter()
        .filter_map(|q| {
            let i = q * n / 4;
            let a = path.get(i)?;
            let b = path[i..]
                .iter()
                .find(|b| ((b[0] - a[0]) * sx).hypot((b[1] - a[1]) * sy) >= 18.0)?;
            Some((pair(a), pair(b)))
        })
        .collect()
}

/// A legend sample of the track grid, drawn by hand like the chart's own (palette index).
#[derive(Debug, Clone, Copy)]
enum Sample {
    Disc(usize),
    Line(usize),
    Thin(usize),
    Ring(usize),
    Triangle(usize),
    Arrow(usize),
    Body(usize),
}

/// Font sizes (pixels) of the grid's title, legend and caption.
const GRID_TITLE_PX: f64 = 17.0;
const GRID_LEGEND_PX: f64 = 13.0;
const GRID_NOTE_PX: f64 = 12.5;

/// `grid` (`width` × `height` pixels, from [`panel_grid`]) under `title`, above one legend
/// strip and a caption: panels share their legend rather than each repeating it.
fn framed(
    title: &str,
    grid: &str,
    width: f64,
    height: f64,
    legend: &[(Sample, String)],
    note: &str,
) -> String {
    let top = GRID_TITLE_PX * 2.4;
    let margin = 12.0;
    let usable = width - 2.0 * margin;
    // Legend entries packed into rows, as the charts pack theirs.
    let mut rows: Vec<Vec<(f64, &(Sample, String))>> = vec![Vec::new()];
    let mut used = 0.0;
    for e in legend {
        let w = 34.0 + text_width(&e.1, GRID_LEGEND_PX) + 22.0;
        if used + w > usable && !rows.last().is_some_and(Vec::is_empty) {
            rows.push(Vec::new());
            used = 0.0;
        }
        if let Some(row) = rows.last_mut() {
            row.push((margin + used, e));
        }
        used += w;
    }
    let note_lines = wrap(note, usable, GRID_NOTE_PX);
    let row_h = 22.0;
    let legend_top = top + height + 8.0;
    let note_top = legend_top + rows.len() as f64 * row_h + 6.0;
    let total_h = note_top + note_lines.len() as f64 * GRID_NOTE_PX * 1.4 + 10.0;
    let mut out = format!(
        "<svg width=\"{width}\" height=\"{total_h:.0}\" viewBox=\"0 0 {width} {total_h:.0}\" \
         xmlns=\"http://www.w3.org/2000/svg\">\n<rect width=\"{width}\" height=\"{total_h:.0}\" \
         fill=\"white\"/>\n<text x=\"{:.0}\" y=\"{:.0}\" text-anchor=\"middle\" \
         dominant-baseline=\"middle\" font-family=\"{FONT}\" font-size=\"{GRID_TITLE_PX}\">{}</text>\n",
        width / 2.0,
        top / 2.0,
        escape_xml(title)
    );
    let body_start = grid.find('>').map_or(0, |i| i + 1);
    let body_end = grid.rfind("</svg>").unwrap_or(grid.len());
    out.push_str(&format!(
        "<g class=\"panels\" transform=\"translate(0 {top:.0})\">{}</g>\n",
        grid.get(body_start..body_end).unwrap_or_default()
    ));
    for (r, row) in rows.iter().enumerate() {
        let y = legend_top + (r as f64 + 0.5) * row_h;
        for (x, (sample, text)) in row {
            out.push_str(&sample_svg(*sample, *x, y));
            out.push_str(&format!(
                "<text class=\"legend\" x=\"{:.0}\" y=\"{y:.0}\" dominant-baseline=\"middle\" \
                 font-family=\"{FONT}\" font-size=\"{GRID_LEGEND_PX}\">{}</text>\n",
                x + 36.0,
                escape_xml(text)
            ));
        }
    }
    for (k, line) in note_lines.iter().enumerate() {
        out.push_str(&format!(
            "<text class=\"note\" x=\"{margin}\" y=\"{:.0}\" dominant-baseline=\"middle\" \
             font-family=\"{FONT}\" font-size=\"{GRID_NOTE_PX}\" fill=\"#464646\">{}</text>\n",
            note_top + (k as f64 + 0.5) * GRID_NOTE_PX * 1.4,
            escape_xml(line)
        ));
    }
    out.push_str("</svg>\n");
    out
}

/// A legend sample 28 px wide whose left-middle is `(x, y)`.
fn sample_svg(sample: Sample, x: f64, y: f64) -> String {
    let hex = |i: usize| {
        let c = palette(i);
        format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
    };
    let (cx, x2) = (x + 14.0, x + 28.0);
    match sample {
        Sample::Disc(c) => format!("<circle cx=\"{cx}\" cy=\"{y}\" r=\"3\" fill=\"{}\"/>\n", hex(c)),
        Sample::Line(c) => format!(
            "<line x1=\"{x}\" y1=\"{y}\" x2=\"{x2}\" y2=\"{y}\" stroke=\"{}\" stroke-width=\"2\"/>\n",
            hex(c)
        ),
        Sample::Thin(c) => format!(
            "<line x1=\"{x}\" y1=\"{}\" x2=\"{x2}\" y2=\"{}\" stroke=\"{}\" stroke-opacity=\"0.6\" \
             stroke-width=\"1\"/>\n",
            y + 5.0,
            y - 5.0,
            hex(c)
        ),
        Sample::Ring(c) => format!(
            "<circle cx=\"{cx}\" cy=\"{y}\" r=\"5\" fill=\"none\" stroke=\"{}\" stroke-width=\"2\"/>\n",
            hex(c)
        ),
        Sample::Triangle(c) => format!(
            "<polygon points=\"{cx},{} {},{} {},{}\" fill=\"{}\"/>\n",
            y - 5.0,
            cx + 5.0,
            y + 4.0,
            cx - 5.0,
            y + 4.0,
            hex(c)
        ),
        Sample::Arrow(c) => format!(
            "<line x1=\"{x}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"{h}\" stroke-width=\"2\"/>\
             <polygon points=\"{x2},{y} {},{} {},{}\" fill=\"{h}\"/>\n",
            x2 - 6.0,
            x2 - 8.0,
            y - 4.0,
            x2 - 8.0,
            y + 4.0,
            h = hex(c)
        ),
        Sample::Body(c) => format!(
            "<line x1=\"{x}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"{h}\" stroke-width=\"2\"/>\
             <polygon points=\"{},{y} {x2},{} {},{y} {x2},{}\" fill=\"{h}\"/>\n",
            x2 - 4.0,
            x2 - 5.0,
            y - 5.0,
            x2 + 5.0,
            y + 5.0,
            h = hex(c)
        ),
    }
}

/// `text` broken at spaces into lines of at most `usable` estimated pixels.
fn wrap(text: &str, usable: f64, px: f64) -> Vec<String> {
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        let candidate = if line.is_empty() {
            word.to_string()
        } else {
            format!("{line} {word}")
        };
        if text_width(&candidate, px) > usable && !line.is_empty() {
            lines.push(std::mem::replace(&mut line, word.to_string()));
        } else {
            line = candidate;
        }
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

/// The body (link centres joined tail to head) at the instants of `body`, to scale.
pub(super) fn body_chart(body: &Body) -> Result<String> {
    let mut c = chart(
        &format!(
            "Body every 3 s at {:.2} psi, {:.3} Hz (fitted parameters)",
            body.pressure / PSI,
            body.frequency
        ),
        "x [mm]",
        "y [mm]",
    );
    c.equal_aspect = true;
    for (i, (t, links)) in body.t.iter().zip(&body.links).enumerate() {
        c.series.push(series(
            format!("t = {t:.0} s"),
            i,
            SeriesKind::Line {
                x: links.iter().map(|l| l[0] * 1e3).collect(),
                y: links.iter().map(|l| l[1] * 1e3).collect(),
                dashed: false,
            },
        ));
    }
    c.note = Some("Polylines through the link centres, tail first; the head leads in +x.".into());
    chart_svg(&c, W, H)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robots::snake::figures::TrialFigure;
    use crate::robots::snake::fit::TrialPaths;

    /// A trial moving along +x with a wiggle, its fitted path 1 mm off in y.
    fn trial(drive: &str, coupling: bool) -> TrialFigure {
        let measured: Vec<[f64; 2]> = (0..=360)
            .map(|i| {
                let x = f64::from(i) * 0.8;
                [x, 3.0 * (x / 40.0).sin()]
            })
            .collect();
        let fitted: Vec<[f64; 2]> = measured.iter().map(|p| [p[0], p[1] + 1.0]).collect();
        let end = measured[360];
        let body_end = (0..5)
            .map(|k| [end[0] - 110.0 + 55.0 * f64::from(k), end[1]])
            .collect();
        let coupling = coupling.then(|| Coupling {
            distance: 1.0,
            normalised: 1.0 / 290.0,
            longest: (fitted[100], measured[100]),
            pairs: (0..=360).map(|i| (i, i)).collect(),
        });
        TrialFigure {
            drive: drive.into(),
            label: String::new(),
            paths: TrialPaths {
                measured,
                fitted,
                body_end,
            },
            coupling,
        }
    }

    fn track(trials: Vec<TrialFigure>) -> Track {
        Track {
            gait: Some((3.5 * PSI, 0.25)),
            trials,
            measured_speed: 0.02,
            fitted_speed: 0.02,
        }
    }

    /// The nested panel documents of a framed grid.
    fn panels<'a>(doc: &'a roxmltree::Document) -> Vec<roxmltree::Node<'a, 'a>> {
        let g = doc
            .descendants()
            .find(|n| n.attribute("class") == Some("panels"))
            .expect("a panel group");
        g.children().filter(|n| n.has_tag_name("svg")).collect()
    }

    fn texts<'a>(node: roxmltree::Node<'a, 'a>) -> Vec<&'a str> {
        node.descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text())
            .map(str::trim)
            .collect()
    }

    /// Whether `points` is the chart's up-pointing triangle: (x, y−5), (x+5, y+4), (x−5, y+4).
    fn is_triangle(points: &str) -> bool {
        let p: Vec<f64> = points
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .map(|s| s.parse().unwrap())
            .collect();
        p.len() == 6 && p[2] - p[0] == 5.0 && p[3] - p[1] == 9.0 && p[4] - p[0] == -5.0
    }

    #[test]
    fn one_panel_per_trial_with_start_end_head_and_arrows() {
        let drives = [
            "3.50 psi, 0.167 Hz",
            "3.50 psi, 0.250 Hz",
            "4.50 psi, 0.167 Hz",
            "4.50 psi, 0.250 Hz",
            "5.00 psi, 0.333 Hz",
        ];
        let tracks: Vec<Track> = drives
            .iter()
            .map(|d| track(vec![trial(d, false)]))
            .collect();
        let refs: Vec<&Track> = tracks.iter().collect();
        let svg = tracks_figure(&refs, "synthetic (seed 5)").unwrap();
        assert!(svg.len() < 200_000, "{} bytes", svg.len());
        let doc = roxmltree::Document::parse(&svg).unwrap();
        assert!(doc.root_element().attribute("viewBox").is_some());
        let panels = panels(&doc);
        assert_eq!(panels.len(), drives.len());
        for (panel, drive) in panels.iter().zip(drives) {
            assert!(texts(*panel).contains(&drive), "{drive}");
            let ring = panel.descendants().filter(|n| {
                n.has_tag_name("circle")
                    && n.attribute("r") == Some("5")
                    && n.attribute("fill") == Some("none")
                    && n.attribute("stroke") == Some("#000000")
            });
            assert_eq!(ring.count(), 1, "start ring of {drive}");
            let polygons: Vec<_> = panel
                .descendants()
                .filter(|n| n.has_tag_name("polygon"))
                .collect();
            let black = |n: &roxmltree::Node| n.attribute("fill") == Some("#000000");
            let triangles = polygons
                .iter()
                .filter(|n| black(n) && is_triangle(n.attribute("points").unwrap()));
            assert_eq!(triangles.count(), 1, "end triangle of {drive}");
            // Three arrowheads besides the end triangle, and the head's diamond.
            assert_eq!(polygons.iter().filter(|n| black(n)).count(), 4);
            assert!(polygons
                .iter()
                .any(|n| n.attribute("fill") == Some("#CC79A7")));
        }
        let legend = texts(doc.root_element());
        for entry in ["start", "end", "direction of time", "fitted model"] {
            assert!(legend.contains(&entry), "{entry}");
        }
        assert!(legend.iter().any(|t| t.contains("same axes")));
        // No coupling without a Fréchet fit.
        assert!(!svg.contains("coupled"));
    }

    #[test]
    fn panels_share_their_axes() {
        let mut far = trial("b", false);
        for p in &mut far.paths.measured {
            p[1] -= 30.0;
        }
        let (a, b) = (trial("a", false), far);
        let (x, y) = shared_ranges(&[&a, &b]);
        assert!(y.0 < -30.0 && y.1 > 4.0, "{y:?}");
        assert!(x.0 < 0.0 && x.1 > 400.0, "{x:?}");
        let svg = tracks_figure(&[&track(vec![a, b])], "measured").unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let ticks: Vec<Vec<&str>> = panels(&doc)
            .iter()
            .map(|p| texts(*p).into_iter().filter(|t| t.len() > 1).collect())
            .collect();
        assert_eq!(ticks[0], ticks[1], "same tick labels");
    }

    #[test]
    fn the_longest_coupled_pair_is_drawn_and_its_length_given() {
        let tracks = [track(vec![trial("3.50 psi, 0.250 Hz", true)])];
        let refs: Vec<&Track> = tracks.iter().collect();
        let svg = tracks_figure(&refs, "measured").unwrap();
        assert!(svg.contains("longest coupled pair 1.00 mm (0.34 % of the diagonal)"));
        let trials: Vec<&TrialFigure> = tracks.iter().flat_map(|t| &t.trials).collect();
        let zoom = coupling_figure(&trials, "measured").unwrap().unwrap();
        assert!(zoom.len() < 200_000);
        let doc = roxmltree::Document::parse(&zoom).unwrap();
        let panels = panels(&doc);
        assert_eq!(panels.len(), 1);
        // The pair's ends are squares in the pair's colour (bluish green), in both figures.
        let squares = |node: roxmltree::Node| {
            node.descendants()
                .filter(|n| n.has_tag_name("rect") && n.attribute("fill") == Some("#009E73"))
                .count()
        };
        assert_eq!(squares(panels[0]), 2);
        assert!(texts(doc.root_element())
            .iter()
            .any(|t| t.contains("longest coupled pair 1.00 mm")));
        // Without couplings there is no zoom figure.
        let plain = [trial("a", false)];
        assert!(coupling_figure(&[&plain[0]], "measured").unwrap().is_none());
    }

    #[test]
    fn the_sweep_caption_comes_from_the_curve() {
        let sweep = Sweep {
            duration: 12.0,
            frequency: vec![0.1, 0.2, 0.3, 0.4],
            speed: vec![(4.5 * PSI, vec![0.010, 0.025, 0.022, 0.015])],
        };
        let note = sweep_note(&sweep, Some(0.8));
        assert!(
            note.contains("at 4.50 psi it peaks at 25.0 mm/s at 0.200 Hz, f·tau_a = 0.16"),
            "{note}"
        );
        assert!(note.contains("every 0.1 Hz"), "{note}");
        assert!(!note.contains('§'));
    }

    #[test]
    fn captions_wrap_within_the_width() {
        let lines = wrap("aaaa bbbb cccc", text_width("aaaa bbbb", 10.0), 10.0);
        assert_eq!(lines, ["aaaa bbbb", "cccc"]);
        assert_eq!(trim_number(0.025000000001), "0.025");
    }
}
