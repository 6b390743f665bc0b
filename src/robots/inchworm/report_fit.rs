//! The inchworm's fit report: fit against data with confidence bands, residuals, the parameter
//! table and foot positions over two periods. It only draws: the curves, bands, predictions and
//! the feet come from the fit stage ([`figures`](super::figures), which says what the bands
//! mean).

use std::path::Path;

use crate::data::Data;
use crate::error::Result;
use crate::experiment::Experiment;
use crate::fit::{Block, FitOutcome};
use crate::report::parts::{
    chart, data_word, finish_fit_report, residual_figures, series, write_svg, H, W,
};
use crate::report::{chart_svg, SeriesKind};
use crate::robots::inchworm::figures::{BlockCurves, Feet, Figures};

/// Writes the fit report of an inchworm experiment into `dir`: `blocks` are the fitted data,
/// `fig` what the fit stage computed of the model.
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
    let result = &outcome.result;
    let params = &outcome.params;
    let mut figures = Vec::new();

    for (bi, (b, curves)) in blocks.iter().zip(&fig.curves).enumerate() {
        match (&b.dataset.data, curves) {
            (Data::ForceSpan(fs), BlockCurves::ForceSpan(curve)) => {
                let mut c = chart("Pull test: force against span", "span [mm]", "force [mN]");
                let mut trials: Vec<&String> = fs.trial.iter().collect();
                trials.sort();
                trials.dedup();
                for (ti, tr) in trials.iter().enumerate() {
                    let (x, y): (Vec<f64>, Vec<f64>) = fs
                        .span
                        .iter()
                        .zip(&fs.force)
                        .zip(&fs.trial)
                        .filter(|(_, l)| l == tr)
                        .map(|((s, f), _)| (s * 1e3, f * 1e3))
                        .unzip();
                    let label = if tr.is_empty() {
                        data_word(&b.dataset).to_string()
                    } else {
                        format!("{}, trial {tr}", data_word(&b.dataset))
                    };
                    c.series
                        .push(series(label, ti, SeriesKind::Points { x, y, yerr: None }));
                }
                let (v, hw) = (&curve.y, &curve.half_width);
                let xmm: Vec<f64> = curve.x.iter().map(|s| s * 1e3).collect();
                c.series.push(series(
                    "95 % band",
                    7,
                    SeriesKind::Band {
                        x: xmm.clone(),
                        lo: v.iter().zip(hw).map(|(v, h)| (v - h) * 1e3).collect(),
                        hi: v.iter().zip(hw).map(|(v, h)| (v + h) * 1e3).collect(),
                    },
                ));
                c.series.push(series(
                    format!(
                        "fit: k = {:.3} N/m, rest span = {:.2} mm",
                        params.get("k")?,
                        params.get("rest_span")? * 1e3
                    ),
                    7,
                    SeriesKind::Line {
                        x: xmm,
                        y: v.iter().map(|v| v * 1e3).collect(),
                        dashed: false,
                    },
                ));
                write_svg(
                    dir,
                    &format!("force_span_{bi}.svg"),
                    &chart_svg(&c, W, H)?,
                    &mut figures,
                )?;
            }
            (Data::SpeedSweep(sw), BlockCurves::SpeedSweep(per_volt)) => {
                let mut c = chart(
                    "Speed against drive frequency, one curve per voltage",
                    "frequency [Hz]",
                    "speed [mm/s]",
                );
                c.note = Some(
                    "Known discrepancy (docs/models.md §1): the paper reports speed vanishing \
                     above resonance at every voltage; this model falls to about half its peak at \
                     40 Hz for 8 and 9 kV."
                        .into(),
                );
                for (vi, (v, curve)) in per_volt.iter().enumerate() {
                    let sel: Vec<usize> = (0..sw.amplitude.len())
                        .filter(|&i| sw.amplitude[i] == *v)
                        .collect();
                    let yerr = sw
                        .speed_std
                        .as_ref()
                        .map(|sd| sel.iter().map(|&i| sd[i] * 1e3).collect());
                    c.series.push(series(
                        format!("{}, {:.1} kV", data_word(&b.dataset), v / 1e3),
                        vi,
                        SeriesKind::Points {
                            x: sel.iter().map(|&i| sw.frequency[i]).collect(),
                            y: sel.iter().map(|&i| sw.speed[i] * 1e3).collect(),
                            yerr,
                        },
                    ));
                    let (m, hw) = (&curve.y, &curve.half_width);
                    c.series.push(series(
                        "",
                        vi,
                        SeriesKind::Band {
                            x: curve.x.clone(),
                            lo: m.iter().zip(hw).map(|(m, h)| (m - h) * 1e3).collect(),
                            hi: m.iter().zip(hw).map(|(m, h)| (m + h) * 1e3).collect(),
                        },
                    ));
                    c.series.push(series(
                        format!("fit ± 95 %, {:.1} kV", v / 1e3),
                        vi,
                        SeriesKind::Line {
                            x: curve.x.clone(),
                            y: m.iter().map(|m| m * 1e3).collect(),
                            dashed: false,
                        },
                    ));
                }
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
    let resid = residual_figures(blocks, &fig.predictions, &outcome.block_sigma);
    write_svg(dir, "feet.svg", &feet_chart(&fig.feet)?, &mut figures)?;
    finish_fit_report(exp, result, &resid, figures, dir)
}

/// Foot positions over two periods in the periodic steady state.
fn feet_chart(feet: &Feet) -> Result<String> {
    let tt: Vec<f64> = feet.t.iter().map(|t| t * 1e3).collect();
    let mut c = chart(
        &format!(
            "Foot positions over two periods at {:.1} kV, {:.1} Hz (fitted parameters)",
            feet.volts / 1e3,
            feet.frequency
        ),
        "time in the window [ms]",
        "position from the hind foot at the window start [mm]",
    );
    c.series.push(series(
        "front foot",
        0,
        SeriesKind::Line {
            x: tt.clone(),
            y: feet.front.iter().map(|x| x * 1e3).collect(),
            dashed: false,
        },
    ));
    c.series.push(series(
        "hind feet",
        1,
        SeriesKind::Line {
            x: tt,
            y: feet.hind.iter().map(|x| x * 1e3).collect(),
            dashed: false,
        },
    ));
    c.note = Some(format!(
        "Voltage on for the first {:.0} % of each {:.1} ms period; mean speed {:.1} mm/s.",
        feet.duty * 100.0,
        feet.period * 1e3,
        feet.mean_speed * 1e3
    ));
    chart_svg(&c, W, H)
}
