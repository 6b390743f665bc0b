//! The snake's fit report: measured and fitted CoM paths, the body at a few instants, speed
//! against frequency with the sweep's data, residuals and the parameter table. It only draws:
//! the fitted paths, speeds, curves and the body come from the fit stage
//! ([`figures`](super::figures)).

use std::path::Path;

use crate::data::Data;
use crate::error::Result;
use crate::experiment::Experiment;
use crate::fit::{Block, FitOutcome};
use crate::report::parts::{
    chart, data_word, finish_fit_report, residual_figures, series, write_svg, H, W,
};
use crate::report::{chart_svg, SeriesKind};
use crate::robots::snake::figures::{BlockFigure, Body, Figures};
use crate::robots::snake::model::PSI;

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

    let mut paths = chart(
        "CoM paths of each gait's first trial: measured (points) and fitted (lines)",
        "x displacement [mm]",
        "y displacement [mm]",
    );
    // (frequency, pressure, measured speed, fitted speed) of each track, m/s.
    let mut track_speeds: Vec<(f64, f64, f64, f64)> = Vec::new();
    for (bi, (b, bf)) in blocks.iter().zip(&fig.blocks).enumerate() {
        match (&b.dataset.data, bf) {
            (Data::ComTrack(_), BlockFigure::Track(tr)) => {
                let (meas, sim) = (&tr.measured, &tr.fitted);
                if let Some((pressure, frequency)) = tr.gait {
                    track_speeds.push((frequency, pressure, tr.measured_speed, tr.fitted_speed));
                }
                let label = &tr.label;
                let every = (meas.len() / 40).max(1);
                paths.series.push(series(
                    format!("{} {label}", data_word(&b.dataset)),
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
            (Data::SpeedSweep(sw), BlockFigure::Sweep(fitted)) => {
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
        // The tracks' word: synthetic when every track file says so.
        let mut words = blocks
            .iter()
            .filter(|b| matches!(b.dataset.data, Data::ComTrack(_)))
            .map(|b| data_word(&b.dataset));
        let first = words.next().unwrap_or("measured");
        let tracks_word = if words.all(|w| w == first) {
            first
        } else {
            "measured and synthetic"
        };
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
                format!("{}, {f:.3} Hz", tracks_word),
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
    if let Some(body) = &fig.body {
        write_svg(dir, "body.svg", &body_chart(body)?, &mut figures)?;
    }
    let resid = residual_figures(blocks, &fig.predictions, &outcome.block_sigma);
    finish_fit_report(exp, &outcome.result, &resid, figures, dir)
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
