//! The inchworm's reports: fit against data with confidence bands, residuals, the parameter
//! table, foot positions over two periods, and the optimised drive.
//!
//! Confidence bands are pointwise 95 % bands of the model curve, ±t·se with se from the fit's
//! covariance by the delta method ([`fit::propagate`]); they show where the parameters' uncertainty
//! leaves the prediction, not where new measurements will fall.

use std::path::Path;

use rayon::prelude::*;

use super::{
    chart_svg, heatmap_svg, table_svg, Chart, Heatmap, Series, SeriesKind, Summary, Table,
};
use crate::data::Data;
use crate::error::Result;
use crate::experiment::Experiment;
use crate::fit::inchworm::InchwormObjective;
use crate::fit::{self, FitOutcome, FitResult, Objective};
use crate::io::write_atomic;
use crate::models::inchworm::{Drive, Inchworm};
use crate::optimise::inchworm::{InchwormOptimum, Search};
use crate::optimise::Problem;
use crate::params::ParamSet;

const W: u32 = 760;
const H: u32 = 480;

fn write_svg(dir: &Path, name: &str, svg: &str, figures: &mut Vec<String>) -> Result<()> {
    write_atomic(&dir.join(name), svg.as_bytes())?;
    figures.push(name.to_string());
    Ok(())
}

fn chart(title: &str, x: &str, y: &str) -> Chart {
    Chart {
        title: title.to_string(),
        x_label: x.to_string(),
        y_label: y.to_string(),
        series: Vec::new(),
        x_range: None,
        y_range: None,
        equal_aspect: false,
        note: None,
    }
}

fn series(label: impl Into<String>, color: usize, kind: SeriesKind) -> Series {
    Series {
        label: label.into(),
        color,
        kind,
    }
}

/// Student-t 97.5 % quantile for the fit's degrees of freedom (1.96 when unknown).
fn t975(result: &FitResult) -> f64 {
    let dof = result.n_data.saturating_sub(result.n_free);
    statrs::distribution::StudentsT::new(0.0, 1.0, dof.max(1) as f64)
        .map(|t| statrs::distribution::ContinuousCDF::inverse_cdf(&t, 0.975))
        .unwrap_or(1.96)
}

/// A prediction and its pointwise 95 % half-width along `xs`.
fn band(
    params: &ParamSet,
    cov: Option<&(Vec<String>, nalgebra::DMatrix<f64>)>,
    t: f64,
    xs: &[f64],
    f: &(dyn Fn(&ParamSet, f64) -> Result<f64> + Sync),
) -> Result<(Vec<f64>, Vec<f64>)> {
    let pts: Vec<(f64, f64)> = xs
        .par_iter()
        .map(|&x| match cov {
            Some((names, c)) => fit::propagate(params, names, c, &|q| f(q, x)),
            None => f(params, x).map(|v| (v, 0.0)),
        })
        .collect::<Result<_>>()?;
    Ok(pts.into_iter().map(|(v, se)| (v, t * se)).unzip())
}

/// `v` to five significant digits, in scientific notation outside 1e-3..1e5.
fn sig(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !a.is_finite() {
        format!("{v}")
    } else if (1e-3..1e5).contains(&a) {
        let decimals = (4 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.4e}")
    }
}

fn param_table(result: &FitResult) -> Table {
    let rows = result
        .params
        .keys()
        .filter_map(|k| result.param(k).map(|p| (k, p)))
        .map(|(k, p)| {
            vec![
                k.clone(),
                sig(p.value),
                p.unit.clone(),
                p.stderr.map_or("–".into(), |s| format!("{s:.2e}")),
                p.ci95
                    .map_or("–".into(), |[a, b]| format!("[{}, {}]", sig(a), sig(b))),
                if p.vary { "fitted" } else { "fixed" }.to_string(),
            ]
        })
        .collect();
    Table {
        title: format!(
            "{}: {} data, {} free, cost {:.4}, RMS normalised residual {:.3} ({})",
            result.name, result.n_data, result.n_free, result.cost, result.rmse, result.termination
        ),
        header: [
            "parameter",
            "value",
            "unit",
            "std. error",
            "95 % interval",
            "",
        ]
        .map(String::from)
        .to_vec(),
        rows,
        notes: result.warnings.clone(),
    }
}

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

    let mut resid = chart(
        "Normalised residuals (model − data) / σ",
        "data point",
        "residual [σ]",
    );
    let mut offset = 0usize;
    for (bi, (b, pr)) in obj.blocks().iter().zip(&pred).enumerate() {
        let scale = outcome.block_sigma.get(bi).copied().unwrap_or(1.0);
        let r: Vec<f64> = pr
            .iter()
            .zip(&b.observed)
            .zip(&b.point_sigma)
            .map(|((p, o), s)| (p - o) / (s * scale))
            .collect();
        let idx: Vec<f64> = (0..r.len()).map(|i| (offset + i + 1) as f64).collect();
        offset += r.len();
        resid.series.push(series(
            format!("{} ({})", b.spec.path_as_written, b.spec.kind),
            bi,
            SeriesKind::Points {
                x: idx,
                y: r,
                yerr: None,
            },
        ));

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
                    "Known discrepancy (MODELS.md §1): the paper reports speed vanishing above \
                     resonance at every voltage; this model falls to about half its peak at 40 Hz \
                     for 8 and 9 kV."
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
                    let duty = b.spec.duty;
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
    write_svg(
        dir,
        "residuals.svg",
        &chart_svg(&resid, W, H)?,
        &mut figures,
    )?;
    write_svg(
        dir,
        "params.svg",
        &table_svg(&param_table(result)),
        &mut figures,
    )?;
    write_svg(
        dir,
        "feet.svg",
        &feet_chart(params, 9e3, 16.0, 0.5)?,
        &mut figures,
    )?;

    let mut rows: Vec<Vec<String>> = result
        .params
        .keys()
        .filter_map(|k| result.param(k).filter(|p| p.vary).map(|p| (k, p)))
        .map(|(k, p)| {
            vec![
                k.clone(),
                format!("{:.5} {}", p.value, p.unit),
                p.ci95
                    .map_or("–".into(), |[a, b]| format!("[{a:.5}, {b:.5}]")),
            ]
        })
        .collect();
    rows.push(vec![
        "fit".into(),
        format!(
            "{} data, RMS normalised residual {:.3}",
            result.n_data, result.rmse
        ),
        result.termination.clone(),
    ]);
    Summary {
        name: exp.name.clone(),
        model: exp.model.to_string(),
        job: "fit".into(),
        header: vec!["parameter".into(), "value".into(), "95 % interval".into()],
        rows,
        figures,
        warnings: result.warnings.clone(),
    }
    .write(dir)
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

/// Writes the report of an inchworm drive optimisation into `dir`.
///
/// # Errors
/// Model errors while drawing curves, [`crate::Error::Io`] for the files.
pub fn optimum_report(
    problem: &Problem,
    opt: &InchwormOptimum,
    search: &Search,
    dir: &Path,
) -> Result<()> {
    let mut figures = Vec::new();
    let (vs, fs, map) = &search.grid;
    let best = &search.best;
    let hm = Heatmap {
        title: format!(
            "Steady speed over the search grid at duty {:.2} (blank: over the power cap)",
            best.duty
        ),
        x_label: "frequency [Hz]".into(),
        y_label: "voltage [kV]".into(),
        z_label: "speed [mm/s]".into(),
        x: fs.clone(),
        y: vs.iter().map(|v| v / 1e3).collect(),
        z: map
            .iter()
            .map(|row| row.iter().map(|s| s * 1e3).collect())
            .collect(),
        marker: Some((
            best.frequency,
            best.voltage / 1e3,
            format!("optimum {:.1} mm/s", opt.predicted.speed.value),
        )),
    };
    write_svg(dir, "speed_map.svg", &heatmap_svg(&hm, W, H)?, &mut figures)?;

    let mut c = chart(
        "Speed against frequency at the optimum's voltage and duty",
        "frequency [Hz]",
        "speed [mm/s]",
    );
    let (flo, fhi) = search.limits.frequency;
    let xs: Vec<f64> = (0..=80)
        .map(|i| flo + (fhi - flo) * i as f64 / 80.0)
        .collect();
    let curve = |v: f64| -> Result<Vec<f64>> {
        xs.par_iter()
            .map(|&f| {
                search
                    .model
                    .steady_speed(&Drive::new(v, f, best.duty)?)
                    .map(|s| s * 1e3)
            })
            .collect()
    };
    c.series.push(series(
        format!("{:.2} kV (optimum)", best.voltage / 1e3),
        0,
        SeriesKind::Line {
            x: xs.clone(),
            y: curve(best.voltage)?,
            dashed: false,
        },
    ));
    let vmax = search.limits.voltage.1;
    if (vmax - best.voltage).abs() > 1.0 {
        c.series.push(series(
            format!("{:.2} kV (supply limit)", vmax / 1e3),
            1,
            SeriesKind::Line {
                x: xs.clone(),
                y: curve(vmax)?,
                dashed: true,
            },
        ));
    }
    if let Some(pm) = search.limits.power_max {
        c.note = Some(format!(
            "Power cap {:.1} mW (P = C·V²·f, C = {:.1} pF): at {:.2} kV it allows up to {:.1} Hz.",
            pm * 1e3,
            search.model.capacitance * 1e12,
            best.voltage / 1e3,
            pm / (search.model.capacitance * best.voltage * best.voltage)
        ));
    }
    c.series.push(series(
        "",
        2,
        SeriesKind::Marker {
            x: best.frequency,
            y: opt.predicted.speed.value,
            text: format!(
                "{:.1}{} mm/s at {:.2} Hz",
                opt.predicted.speed.value,
                opt.predicted
                    .speed
                    .stderr
                    .map_or(String::new(), |e| format!(" ± {e:.1}")),
                best.frequency
            ),
        },
    ));
    write_svg(
        dir,
        "speed_at_optimum.svg",
        &chart_svg(&c, W, H)?,
        &mut figures,
    )?;

    let s = &opt.schedule;
    let p = &opt.predicted;
    let rows = vec![
        vec!["voltage".into(), format!("{:.3} kV", s.voltage.value)],
        vec!["frequency".into(), format!("{:.3} Hz", s.frequency.value)],
        vec!["duty".into(), format!("{:.3}", s.duty.value)],
        vec![
            "speed".into(),
            format!(
                "{:.1}{} mm/s",
                p.speed.value,
                p.speed
                    .stderr
                    .map_or(String::new(), |e| format!(" ± {e:.1} (1 s.e.)"))
            ),
        ],
        vec!["power".into(), format!("{:.1} mW", p.power.value)],
        vec![
            "energy per cycle".into(),
            format!("{:.2} mJ", p.energy_per_cycle.value),
        ],
        vec!["active limits".into(), opt.active_limits.join(", ")],
        vec!["parameters".into(), opt.params_source.clone()],
    ];
    let table = Table {
        title: format!("{}: fastest drive within the limits", problem.name),
        header: vec!["quantity".into(), "value".into()],
        rows: rows.clone(),
        notes: opt.warnings.clone(),
    };
    write_svg(dir, "optimum.svg", &table_svg(&table), &mut figures)?;
    Summary {
        name: problem.name.clone(),
        model: problem.model.to_string(),
        job: "optimise".into(),
        header: table.header,
        rows,
        figures,
        warnings: opt.warnings.clone(),
    }
    .write(dir)
}

#[cfg(test)]
mod tests {
    #[test]
    fn five_significant_digits() {
        assert_eq!(super::sig(0.00197704), "0.0019770");
        assert_eq!(super::sig(22.00369), "22.004");
        assert_eq!(super::sig(35.0), "35.000");
        assert_eq!(super::sig(2.5e-6), "2.5000e-6");
    }
}
