//! Pieces every model's report is built from: chart and series constructors, the parameter
//! table, the residual chart, and the index summary of a fit.

use std::path::Path;

use super::{Chart, Series, SeriesKind, Summary, Table};
use crate::error::Result;
use crate::experiment::Experiment;
use crate::fit::{Block, FitResult};
use crate::io::write_atomic;

/// Figure width (pixels) of every report's charts.
pub const W: u32 = 760;
/// Figure height (pixels).
pub const H: u32 = 480;

/// Writes `svg` as `name` into `dir` (atomically) and lists it among the page's `figures`.
///
/// # Errors
/// [`crate::Error::Io`].
pub fn write_svg(dir: &Path, name: &str, svg: &str, figures: &mut Vec<String>) -> Result<()> {
    write_atomic(&dir.join(name), svg.as_bytes())?;
    figures.push(name.to_string());
    Ok(())
}

/// An empty chart with its title and axis labels.
pub fn chart(title: &str, x: &str, y: &str) -> Chart {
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

/// A series of `kind`, labelled, in palette colour `color`.
pub fn series(label: impl Into<String>, color: usize, kind: SeriesKind) -> Series {
    Series {
        label: label.into(),
        color,
        kind,
    }
}

/// `v` to five significant digits, in scientific notation outside 1e-3..1e5.
pub fn sig(v: f64) -> String {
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

/// The parameter table; a "profile 95 %" column appears when the fit profiled a confounded
/// parameter (`≤`/`≥` marks a flat end: the profile reached the bound without leaving the
/// threshold).
fn param_table(result: &FitResult) -> Table {
    let profiled = result
        .params
        .keys()
        .any(|k| result.profile_interval(k).is_some());
    let rows = result
        .params
        .keys()
        .filter_map(|k| result.param(k).map(|p| (k, p)))
        .map(|(k, p)| {
            let mut row = vec![
                k.clone(),
                sig(p.value),
                p.unit.clone(),
                p.stderr.map_or("–".into(), |s| format!("{s:.2e}")),
                p.ci95
                    .map_or("–".into(), |[a, b]| format!("[{}, {}]", sig(a), sig(b))),
            ];
            if profiled {
                row.push(result.profile_interval(k).map_or("–".into(), |iv| {
                    format!(
                        "[{}{}, {}{}]",
                        if iv.flat_below { "≤ " } else { "" },
                        sig(iv.lower),
                        if iv.flat_above { "≥ " } else { "" },
                        sig(iv.upper)
                    )
                }));
            }
            row.push(if p.vary { "fitted" } else { "fixed" }.to_string());
            row
        })
        .collect();
    let mut header: Vec<String> = ["parameter", "value", "unit", "std. error", "95 % interval"]
        .map(String::from)
        .to_vec();
    if profiled {
        header.push("profile 95 %".into());
    }
    header.push(String::new());
    Table {
        title: format!(
            "{}: {} data, {} free, cost {:.4}, RMS normalised residual {:.3} ({})",
            result.name, result.n_data, result.n_free, result.cost, result.rmse, result.termination
        ),
        header,
        rows,
        notes: result.warnings.clone(),
    }
}

/// The optimum's marker on a speed-against-frequency chart: speed (± its standard error) at the
/// optimum's frequency, labelled with `decimals` digits of frequency.
pub fn optimum_marker(
    speed: &crate::optimise::Quantity,
    frequency: f64,
    decimals: usize,
    color: usize,
) -> Series {
    series(
        "",
        color,
        SeriesKind::Marker {
            x: frequency,
            y: speed.value,
            text: format!(
                "{:.1}{} mm/s at {frequency:.decimals$} Hz",
                speed.value,
                speed.stderr.map_or(String::new(), |e| format!(" ± {e:.1}")),
            ),
        },
    )
}

/// The answer of an optimisation as a table (`optimum.svg`) and its index summary.
///
/// # Errors
/// [`crate::Error::Io`].
pub fn optimum_page(
    problem: &crate::optimise::Problem,
    what: &str,
    rows: Vec<Vec<String>>,
    warnings: &[String],
    mut figures: Vec<String>,
    dir: &Path,
) -> Result<()> {
    let table = Table {
        title: format!("{}: {what}", problem.name),
        header: vec!["quantity".into(), "value".into()],
        rows,
        notes: warnings.to_vec(),
    };
    write_svg(dir, "optimum.svg", &super::table_svg(&table), &mut figures)?;
    Summary {
        name: problem.name.clone(),
        model: problem.model.to_string(),
        job: "optimise".into(),
        header: table.header,
        rows: table.rows,
        figures,
        warnings: warnings.to_vec(),
    }
    .write(dir)
}

/// Normalised residuals `(model − data)/σ` of every block against the data point's index.
pub fn residual_chart(blocks: &[Block], pred: &[Vec<f64>], block_sigma: &[f64]) -> Chart {
    let mut c = chart(
        "Normalised residuals (model − data) / σ",
        "data point",
        "residual [σ]",
    );
    let mut offset = 0usize;
    for (bi, (b, pr)) in blocks.iter().zip(pred).enumerate() {
        let scale = block_sigma.get(bi).copied().unwrap_or(1.0);
        let r: Vec<f64> = pr
            .iter()
            .zip(&b.observed)
            .zip(&b.point_sigma)
            .map(|((p, o), s)| (p - o) / (s * scale))
            .collect();
        let idx: Vec<f64> = (0..r.len()).map(|i| (offset + i + 1) as f64).collect();
        offset += r.len();
        c.series.push(series(
            format!("{} ({})", b.spec.path_as_written, b.spec.kind),
            bi,
            SeriesKind::Points {
                x: idx,
                y: r,
                yerr: None,
            },
        ));
    }
    c
}

/// The end of every fit report: the residual chart, the parameter table, and the index summary.
///
/// # Errors
/// Chart errors; [`crate::Error::Io`].
pub fn finish_fit_report(
    exp: &Experiment,
    result: &FitResult,
    residuals: &Chart,
    mut figures: Vec<String>,
    dir: &Path,
) -> Result<()> {
    write_svg(
        dir,
        "residuals.svg",
        &super::chart_svg(residuals, W, H)?,
        &mut figures,
    )?;
    write_svg(
        dir,
        "params.svg",
        &super::table_svg(&param_table(result)),
        &mut figures,
    )?;
    fit_summary(exp, result, figures).write(dir)
}

/// The index entry of a fit: fitted parameters with units and intervals, and the fit's quality.
fn fit_summary(exp: &Experiment, result: &FitResult, figures: Vec<String>) -> Summary {
    let mut rows: Vec<Vec<String>> = result
        .params
        .keys()
        .filter_map(|k| result.param(k).filter(|p| p.vary).map(|p| (k, p)))
        .map(|(k, p)| {
            vec![
                k.clone(),
                format!("{} {}", sig(p.value), p.unit),
                p.ci95
                    .map_or("–".into(), |[a, b]| format!("[{}, {}]", sig(a), sig(b))),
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

    #[test]
    fn profile_column_appears_only_with_a_profiled_parameter() {
        let param = |extra: &str| {
            format!(
                r#"{{"value": 0.1, "unit": "kg", "stderr": 0.01, "ci95": [0.08, 0.12],
                    "vary": true, "initial": 0.1, "min": 0.01, "max": 1.0{extra}}}"#
            )
        };
        let fit = |m: &str| -> crate::fit::FitResult {
            serde_json::from_str(&format!(
                r#"{{"model": "snake", "name": "t", "params": {{"m": {m}, "Ut": {}}},
                    "cost": 1.0, "rmse": 1.0, "n_data": 10, "n_free": 2, "termination": "x",
                    "converged": true, "evaluations": 1, "failed_evaluations": 0,
                    "warnings": [], "correlation": null, "covariance": null, "datasets": [],
                    "provenance": {{"sorofit_version": "0", "config_sha256": "", "datasets": [],
                    "seed": 0}}, "elapsed_s": 0.0}}"#,
                param("")
            ))
            .unwrap()
        };
        let plain = super::param_table(&fit(&param("")));
        assert_eq!(plain.header.len(), 6);
        let flat = r#", "profile_interval": {"lower": 0.05, "upper": 1.0,
                      "flat_below": false, "flat_above": true}"#;
        let t = super::param_table(&fit(&param(flat)));
        assert_eq!(t.header[5], "profile 95 %");
        assert_eq!(t.rows[0][5], "[0.050000, ≥ 1.0000]");
        assert_eq!(t.rows[1][5], "–");
        assert_eq!(t.rows[0][6], "fitted");
    }
}
