//! The snake's fit report: measured and fitted CoM paths, the body at a few instants, speed
//! against frequency with the sweep's data, residuals and the parameter table.

use std::path::Path;

use rayon::prelude::*;

use crate::data::Data;
use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::fit::{FitOutcome, Objective};
use crate::report::parts::{chart, finish_fit_report, residual_chart, series, write_svg, H, W};
use crate::report::{chart_svg, SeriesKind};
use crate::robots::snake::fit::SnakeObjective;
use crate::robots::snake::model::{Gait, Snake, SnakeRun, PSI};

/// Writes the fit report of a snake experiment into `dir`.
///
/// # Errors
/// Model errors while drawing curves, [`Error::Io`] for the files.
pub fn fit_report(
    exp: &Experiment,
    obj: &SnakeObjective,
    outcome: &FitOutcome,
    dir: &Path,
) -> Result<()> {
    let params = &outcome.params;
    let model = Snake::from_params(params)?;
    let pred = obj
        .predictions(params)
        .map_err(|e| Error::Invalid(e.to_string()))?;
    let mut figures = Vec::new();

    let mut paths = chart(
        "CoM paths of each gait's first trial: measured (points) and fitted (lines)",
        "x displacement [mm]",
        "y displacement [mm]",
    );
    let mut first_gait: Option<Gait> = None;
    // (frequency, pressure, measured speed, fitted speed) of each track, m/s.
    let mut track_speeds: Vec<(f64, f64, f64, f64)> = Vec::new();
    for (bi, b) in obj.blocks().iter().enumerate() {
        match (&b.dataset.data, obj.track_gait(bi)) {
            (Data::ComTrack(ct), Some(g)) => {
                first_gait.get_or_insert(*g);
                let Some((meas, sim)) = obj.track_paths(params, bi)? else {
                    continue;
                };
                // Mean speed of the first trial: its displacement over its duration, as in the
                // paper's protocol (and `Snake::mean_speed`).
                let dur = ct
                    .trials
                    .first()
                    .and_then(|t| Some(t.t.last()? - t.t.first()?))
                    .unwrap_or(0.0);
                let speed = |v: &[[f64; 2]]| match (v.first(), v.last()) {
                    (Some(a), Some(b)) if dur > 0.0 => (b[0] - a[0]).hypot(b[1] - a[1]) / dur,
                    _ => f64::NAN,
                };
                // Paths are in mm; speeds are kept in m/s like the rest.
                track_speeds.push((
                    g.frequency,
                    g.pressure,
                    speed(&meas) * 1e-3,
                    speed(&sim) * 1e-3,
                ));
                let label = format!("{:.2} psi, {:.3} Hz", g.pressure / PSI, g.frequency);
                let every = (meas.len() / 40).max(1);
                paths.series.push(series(
                    format!("measured {label}"),
                    bi,
                    SeriesKind::Points {
                        x: meas.iter().step_by(every).map(|p| p[0]).collect(),
                        y: meas.iter().step_by(every).map(|p| p[1]).collect(),
                        yerr: None,
                    },
                ));
                paths.series.push(series(
                    "",
                    bi,
                    SeriesKind::Line {
                        x: sim.iter().map(|p| p[0]).collect(),
                        y: sim.iter().map(|p| p[1]).collect(),
                        dashed: false,
                    },
                ));
            }
            (Data::SpeedSweep(sw), _) => {
                let duration = obj.sweep_duration(bi).unwrap_or(12.0);
                let mut c = chart(
                    &format!("Mean CoM speed over {duration} s runs against frequency"),
                    "frequency [Hz]",
                    "speed [mm/s]",
                );
                let mut press: Vec<f64> = sw.amplitude.clone();
                press.sort_by(f64::total_cmp);
                press.dedup();
                let lag = b
                    .spec
                    .get("phase_lag")
                    .map_or_else(|| params.get("phase_lag"), Ok)?;
                let (fmin, fmax) = sw
                    .frequency
                    .iter()
                    .fold((f64::INFINITY, 0.0f64), |(a, b), f| (a.min(*f), b.max(*f)));
                let fs: Vec<f64> = (0..=16)
                    .map(|i| fmin + (fmax - fmin) * f64::from(i) / 16.0)
                    .collect();
                for (pi, p) in press.iter().enumerate() {
                    let sel: Vec<usize> = (0..sw.amplitude.len())
                        .filter(|&i| sw.amplitude[i] == *p)
                        .collect();
                    c.series.push(series(
                        format!("measured, {:.2} psi", p / PSI),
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
                    let curve = fs
                        .par_iter()
                        .map(|f| {
                            model
                                .mean_speed(&Gait::new(*p, *f, lag)?, duration)
                                .map(|v| v * 1e3)
                        })
                        .collect::<Result<Vec<f64>>>()?;
                    c.series.push(series(
                        format!("fit, {:.2} psi", p / PSI),
                        pi,
                        SeriesKind::Line {
                            x: fs.clone(),
                            y: curve,
                            dashed: false,
                        },
                    ));
                }
                c.note = Some(
                    "The optimum frequency scales as ≈ 0.2/tau_a (docs/models.md §2).".to_string(),
                );
                write_svg(
                    dir,
                    &format!("speed_sweep_{bi}.svg"),
                    &chart_svg(&c, W, H)?,
                    &mut figures,
                )?;
            }
            _ => {}
        }
    }
    if !paths.series.is_empty() {
        paths.note = Some(
            "Displacements from each track's first frame; the fitted path is translated onto the \
             measured one by least squares; y is exaggerated against x (not to scale)."
                .into(),
        );
        write_svg(
            dir,
            "com_paths.svg",
            &chart_svg(&paths, W, H)?,
            &mut figures,
        )?;
    }
    if !track_speeds.is_empty() {
        let mut c = chart(
            "Mean CoM speed of each track against pressure, one series per frequency",
            "pressure [psi]",
            "speed [mm/s]",
        );
        let mut freqs: Vec<f64> = track_speeds.iter().map(|t| t.0).collect();
        freqs.sort_by(f64::total_cmp);
        freqs.dedup();
        for (fi, f) in freqs.iter().enumerate() {
            let mut pts: Vec<&(f64, f64, f64, f64)> =
                track_speeds.iter().filter(|t| t.0 == *f).collect();
            pts.sort_by(|a, b| a.1.total_cmp(&b.1));
            let x: Vec<f64> = pts.iter().map(|t| t.1 / PSI).collect();
            c.series.push(series(
                format!("measured, {f:.3} Hz"),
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
            "Displacement of the first trial over its duration (the paper's protocol).".into(),
        );
        write_svg(
            dir,
            "speed_vs_pressure.svg",
            &chart_svg(&c, W, H)?,
            &mut figures,
        )?;
    }
    if let Some(g) = first_gait {
        write_svg(dir, "body.svg", &body_chart(&model, &g)?, &mut figures)?;
    }
    let resid = residual_chart(obj.blocks(), &pred, &outcome.block_sigma);
    finish_fit_report(exp, &outcome.result, &resid, figures, dir)
}

/// The body (link centres joined tail to head) at five instants over the first 12 s, to scale.
pub(super) fn body_chart(model: &Snake, gait: &Gait) -> Result<String> {
    body_figure(&model.simulate(gait, 12.0, 3.0)?, gait)
}

/// [`body_chart`] of a run already simulated (12 s, sampled every 3 s).
pub(super) fn body_figure(run: &SnakeRun, gait: &Gait) -> Result<String> {
    let mut c = chart(
        &format!(
            "Body every 3 s at {:.2} psi, {:.3} Hz (fitted parameters)",
            gait.pressure / PSI,
            gait.frequency
        ),
        "x [mm]",
        "y [mm]",
    );
    c.equal_aspect = true;
    for (i, (t, links)) in run.t.iter().zip(&run.links).enumerate() {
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
