//! The inchworm's fit report: fit against data with confidence bands, residuals, the parameter
//! table and foot positions over two periods.
//!
//! Confidence bands are pointwise 95 % bands of the model curve, ±t·se with se from the fit's
//! covariance by the delta method ([`crate::fit::propagate`]); they show where the parameters'
//! uncertainty leaves the prediction, not where new measurements will fall.

use std::path::Path;

use crate::data::Data;
use crate::error::Result;
use crate::experiment::Experiment;
use crate::fit::{FitOutcome, Objective};
use crate::params::ParamSet;
use crate::report::parts::{
    band, chart, finish_fit_report, residual_chart, series, t975, write_svg, H, W,
};
use crate::report::{chart_svg, SeriesKind};
use crate::robots::inchworm::fit::InchwormObjective;
use crate::robots::inchworm::model::{Drive, Inchworm};

/// Writes the fit report of an inchworm experiment into `dir`.
///
/// # Errors
/// Model errors while drawing curves, [`crate::Error::Io`] for the files.
pub fn fit_report(
    exp: &Experiment,
    obj: &InchwormObjective,
    outcome: &FitOutcome,
    dir: &Path,
) -> Result<()> {
    let result = &outcome.result;
    let params = &outcome.params;
    let cov = result.covariance_si(params);
    let t = t975(result);
    let mut figures = Vec::new();
    let pred = obj
        .predictions(params)
        .map_err(|e| crate::Error::Invalid(e.to_string()))?;

    for (bi, b) in obj.blocks().iter().enumerate() {
        match &b.dataset.data {
            Data::ForceSpan(fs) => {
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
                        "measured".to_string()
                    } else {
                        format!("measured, trial {tr}")
                    };
                    c.series
                        .push(series(label, ti, SeriesKind::Points { x, y, yerr: None }));
                }
                let (lo, hi) = fs
                    .span
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| {
                        (a.min(*s), b.max(*s))
                    });
                let xs: Vec<f64> = (0..=40).map(|i| lo + (hi - lo) * i as f64 / 40.0).collect();
                let (v, hw) = band(params, cov.as_ref(), t, &xs, &|q, s| {
                    let m = Inchworm::from_params(q)?;
                    Ok(m.k * (s - m.rest_span))
                })?;
                let xmm: Vec<f64> = xs.iter().map(|s| s * 1e3).collect();
                c.series.push(series(
                    "95 % band",
                    7,
                    SeriesKind::Band {
                        x: xmm.clone(),
                        lo: v.iter().zip(&hw).map(|(v, h)| (v - h) * 1e3).collect(),
                        hi: v.iter().zip(&hw).map(|(v, h)| (v + h) * 1e3).collect(),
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
            Data::SpeedSweep(sw) => {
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
                let mut volts: Vec<f64> = sw.amplitude.clone();
                volts.sort_by(f64::total_cmp);
                volts.dedup();
                let fmax = sw.frequency.iter().fold(0.0f64, |a, b| a.max(*b));
                let fmin = sw.frequency.iter().fold(f64::INFINITY, |a, b| a.min(*b));
                let xs: Vec<f64> = (0..=60)
                    .map(|i| fmin + (fmax - fmin) * i as f64 / 60.0)
                    .collect();
                for (vi, v) in volts.iter().enumerate() {
                    let sel: Vec<usize> = (0..sw.amplitude.len())
                        .filter(|&i| sw.amplitude[i] == *v)
                        .collect();
                    let yerr = sw
                        .speed_std
                        .as_ref()
                        .map(|sd| sel.iter().map(|&i| sd[i] * 1e3).collect());
                    c.series.push(series(
                        format!("measured, {:.1} kV", v / 1e3),
                        vi,
                        SeriesKind::Points {
                            x: sel.iter().map(|&i| sw.frequency[i]).collect(),
                            y: sel.iter().map(|&i| sw.speed[i] * 1e3).collect(),
                            yerr,
                        },
                    ));
                    let duty = b.spec.get("duty").unwrap_or(0.5);
                    let (m, hw) = band(params, cov.as_ref(), t, &xs, &|q, f| {
                        Inchworm::from_params(q)?.steady_speed(&Drive::new(*v, f, duty)?)
                    })?;
                    c.series.push(series(
                        "",
                        vi,
                        SeriesKind::Band {
                            x: xs.clone(),
                            lo: m.iter().zip(&hw).map(|(m, h)| (m - h) * 1e3).collect(),
                            hi: m.iter().zip(&hw).map(|(m, h)| (m + h) * 1e3).collect(),
                        },
                    ));
                    c.series.push(series(
                        format!("fit ± 95 %, {:.1} kV", v / 1e3),
                        vi,
                        SeriesKind::Line {
                            x: xs.clone(),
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
    let resid = residual_chart(obj.blocks(), &pred, &outcome.block_sigma);
    write_svg(
        dir,
        "feet.svg",
        &feet_chart(params, 9e3, 16.0, 0.5)?,
        &mut figures,
    )?;
    finish_fit_report(exp, result, &resid, figures, dir)
}

/// Foot positions over two periods in the periodic steady state.
fn feet_chart(params: &ParamSet, volts: f64, freq: f64, duty: f64) -> Result<String> {
    let model = Inchworm::from_params(params)?;
    let drive = Drive::new(volts, freq, duty)?;
    let period = 1.0 / freq;
    // Two periods after 40 of transient (2.5 s at 16 Hz): well into the periodic state.
    let skip = 40.0 * period;
    let run = model.simulate(&drive, skip + 2.0 * period, period / 200.0)?;
    let keep: Vec<usize> = (0..run.t.len()).filter(|&i| run.t[i] >= skip).collect();
    let t0 = keep.first().map_or(0.0, |&i| run.t[i]);
    let x0 = keep.first().map_or(0.0, |&i| run.x_hind[i]);
    let tt: Vec<f64> = keep.iter().map(|&i| (run.t[i] - t0) * 1e3).collect();
    let mut c = chart(
        &format!(
            "Foot positions over two periods at {:.1} kV, {:.1} Hz (fitted parameters)",
            volts / 1e3,
            freq
        ),
        "time in the window [ms]",
        "position from the hind foot at the window start [mm]",
    );
    c.series.push(series(
        "front foot",
        0,
        SeriesKind::Line {
            x: tt.clone(),
            y: keep.iter().map(|&i| (run.x_front[i] - x0) * 1e3).collect(),
            dashed: false,
        },
    ));
    c.series.push(series(
        "hind feet",
        1,
        SeriesKind::Line {
            x: tt.clone(),
            y: keep.iter().map(|&i| (run.x_hind[i] - x0) * 1e3).collect(),
            dashed: false,
        },
    ));
    c.note = Some(format!(
        "Voltage on for the first {:.0} % of each {:.1} ms period; mean speed {:.1} mm/s.",
        duty * 100.0,
        period * 1e3,
        run.mean_speed * 1e3
    ));
    chart_svg(&c, W, H)
}
