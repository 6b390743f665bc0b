//! The crawler's reports, drawn with sorofit's public figure and table builders
//! ([`sorofit::report`]: charts, heatmaps, tables) and registered in the report folder's index
//! through a `summary.json` ([`Summary`]), as the built-in robots' are.
//!
//! Fit: speed against frequency per pressure with the fitted curve and its pointwise 95 % band,
//! the pull test, normalised residuals and the parameter table, drawn from what the fit stage
//! computed ([`crate::figures`]). Optimum: the speed map over pressure and frequency and the
//! answer's table, with speed against frequency through the optimum; the quasi-static ceiling
//! is a boundary on the map and a shaded range on the slice.

use std::path::Path;

use sorofit::data::Data;
use sorofit::error::{Error, Result};
use sorofit::experiment::Experiment;
use sorofit::fit::{Block, FitOutcome};
use sorofit::optimise::Problem;
use sorofit::report::parts::{self, chart, residual_figures, series, write_svg, H, W};
use sorofit::report::{chart_svg, heatmap_svg, Heatmap, SeriesKind};

use crate::figures::{BlockFigure, Figures};
use crate::robot::{CrawlerOptimum, Search};

/// Writes the fit report of a crawler experiment into `dir`: `blocks` are the fitted data, `fig`
/// what the fit stage computed of the model.
///
/// # Errors
/// Chart errors, [`Error::Io`] for the files.
pub fn fit_report(
    exp: &Experiment,
    blocks: &[Block],
    outcome: &FitOutcome,
    fig: &Figures,
    dir: &Path,
) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, &e))?;
    let result = &outcome.result;
    let mut figures = Vec::new();
    for (bi, (b, bf)) in blocks.iter().zip(&fig.blocks).enumerate() {
        match (&b.dataset.data, bf) {
            (
                Data::SpeedSweep(sw),
                BlockFigure::SpeedSweep {
                    curves,
                    friction_loss,
                },
            ) => {
                let mut c = chart(
                    "Speed against drive frequency, one curve per pressure",
                    "frequency [Hz]",
                    "speed [mm/s]",
                );
                for (pi, (p, curve)) in curves.iter().enumerate() {
                    let sel: Vec<usize> = (0..sw.amplitude.len())
                        .filter(|&i| sw.amplitude[i] == *p)
                        .collect();
                    c.series.push(series(
                        format!("{}, {:.0} kPa", parts::data_word(&b.dataset), p / 1e3),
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
                    let (m, hw) = (&curve.y, &curve.half_width);
                    c.series.push(series(
                        "",
                        pi,
                        SeriesKind::Band {
                            x: curve.x.clone(),
                            lo: m.iter().zip(hw).map(|(m, h)| (m - h) * 1e3).collect(),
                            hi: m.iter().zip(hw).map(|(m, h)| (m + h) * 1e3).collect(),
                        },
                    ));
                    c.series.push(series(
                        format!("fit ± 95 %, {:.0} kPa", p / 1e3),
                        pi,
                        SeriesKind::Line {
                            x: curve.x.clone(),
                            y: m.iter().map(|m| m * 1e3).collect(),
                            dashed: false,
                        },
                    ));
                }
                c.note = Some(format!(
                    "Closed form v = f·max(0, Δe − (F_f + F_h)/k); the feet's friction takes \
                     {:.2} mm out of every cycle.",
                    friction_loss * 1e3
                ));
                let svg = chart_svg(&c, W, H)?;
                write_svg(dir, &format!("speed_sweep_{bi}.svg"), &svg, &mut figures)?;
            }
            (
                Data::ForceSpan(fs),
                BlockFigure::ForceSpan {
                    k,
                    rest_span,
                    span,
                    force,
                },
            ) => {
                let mut c = chart("Pull test: force against span", "span [mm]", "force [mN]");
                c.series.push(series(
                    parts::data_word(&b.dataset),
                    0,
                    SeriesKind::Points {
                        x: fs.span.iter().map(|s| s * 1e3).collect(),
                        y: fs.force.iter().map(|f| f * 1e3).collect(),
                        yerr: None,
                    },
                ));
                c.series.push(series(
                    format!(
                        "fit: k = {:.1} N/m, rest span = {:.2} mm",
                        k,
                        rest_span * 1e3
                    ),
                    1,
                    SeriesKind::Line {
                        x: span.iter().map(|s| s * 1e3).collect(),
                        y: force.iter().map(|f| f * 1e3).collect(),
                        dashed: false,
                    },
                ));
                let svg = chart_svg(&c, W, H)?;
                write_svg(dir, &format!("force_span_{bi}.svg"), &svg, &mut figures)?;
            }
            _ => {}
        }
    }
    let resid = residual_figures(blocks, &fig.predictions, &outcome.block_sigma);
    parts::finish_fit_report(exp, result, &resid, figures, dir)
}

/// Writes the report of a crawler drive optimisation into `dir`.
///
/// # Errors
/// [`Error::Io`] for the files.
pub fn optimum_report(
    problem: &Problem,
    opt: &CrawlerOptimum,
    search: &Search,
    dir: &Path,
) -> Result<()> {
    use sorofit::report::{Axis, MapConstraint, MapMarker};
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, &e))?;
    let mut figures = Vec::new();
    let (ps, fs, map) = &search.grid;
    let best = &search.best;
    let ceiling = opt.quasi_static_max_hz;
    let limit = format!("frequency ≤ {ceiling:.2} Hz (quasi-static)");
    let speed = &opt.predicted.speed;
    let mut hm = Heatmap {
        title: format!(
            "Steady speed over the search grid at duty {:.2}",
            search.map_duty
        ),
        x_label: "frequency [Hz]".into(),
        y_label: "pressure [kPa]".into(),
        z_label: "speed [mm/s]".into(),
        x: fs.clone(),
        y: ps.iter().map(|p| p / 1e3).collect(),
        z: map
            .iter()
            .map(|row| row.iter().map(|s| s * 1e3).collect())
            .collect(),
        // The quasi-static model holds below a third of the natural frequency: the search's
        // one limit beyond its box, in Hz over it.
        constraints: vec![MapConstraint {
            label: limit.clone(),
            margin: ps
                .iter()
                .map(|_| fs.iter().map(|f| f - ceiling).collect())
                .collect(),
        }],
        marker: Some(MapMarker {
            x: best.frequency,
            y: best.pressure / 1e3,
            z: speed.value,
            text: format!("optimum {:.2} mm/s", speed.value),
        }),
        note: None,
    };
    hm.note = Some(format!(
        "Ringed cross: the optimum, {:.2} mm/s at {:.3} Hz and {:.2} kPa, refined by \
         Nelder–Mead from the best grid nodes, so it lies off the grid. {} The map is the \
         grid's duty {:.2} nearest the optimum's {:.3}.",
        speed.value,
        best.frequency,
        best.pressure / 1e3,
        hm.marker_note(["Hz", "kPa", "mm/s"], [3, 2, 2]),
        search.map_duty,
        best.duty
    ));
    write_svg(dir, "speed_map.svg", &heatmap_svg(&hm, W, H)?, &mut figures)?;

    let mut c = chart(
        "Speed against frequency at the optimum's pressure and duty",
        "frequency [Hz]",
        "speed [mm/s]",
    );
    c.series = vec![
        series(
            format!("excluded: frequency > {ceiling:.2} Hz (quasi-static ceiling)"),
            7,
            SeriesKind::Span {
                axis: Axis::X,
                from: ceiling,
                to: f64::INFINITY,
            },
        ),
        series(
            format!("{:.2} kPa, duty {:.3}", best.pressure / 1e3, best.duty),
            0,
            SeriesKind::Line {
                x: search.line.clone(),
                y: search.at_optimum.iter().map(|v| v * 1e3).collect(),
                dashed: false,
            },
        ),
        parts::optimum_marker(speed, best.frequency, [2, 2], 1),
    ];
    c.note = Some(format!(
        "The quasi-static ceiling is a third of the body's natural frequency {:.2} Hz.",
        search.model.natural_frequency()
    ));
    write_svg(
        dir,
        "speed_at_optimum.svg",
        &chart_svg(&c, W, H)?,
        &mut figures,
    )?;
    let s = &opt.schedule;
    let v = speed;
    let rows = vec![
        vec!["pressure".into(), format!("{:.2} kPa", s.pressure.value)],
        vec!["frequency".into(), format!("{:.3} Hz", s.frequency.value)],
        vec!["duty".into(), format!("{:.3}", s.duty.value)],
        vec![
            "speed".into(),
            format!(
                "{:.2}{} mm/s",
                v.value,
                v.stderr
                    .map_or(String::new(), |e| format!(" ± {e:.2} (1 s.e.)"))
            ),
        ],
        vec![
            "stride".into(),
            format!("{:.3} mm a cycle", opt.predicted.stride.value),
        ],
        vec![
            "quasi-static ceiling".into(),
            format!(
                "{:.2} Hz (natural frequency {:.2} Hz / 3)",
                opt.quasi_static_max_hz,
                search.model.natural_frequency()
            ),
        ],
        vec![
            "active limits".into(),
            match opt.active_limits.join(", ") {
                none if none.is_empty() => "none".to_string(),
                names => names,
            },
        ],
        vec!["parameters".into(), opt.params_source.clone()],
    ];
    parts::optimum_page(
        problem,
        "fastest drive within the limits",
        rows,
        &opt.warnings,
        figures,
        opt.elapsed_s,
        dir,
    )
}
