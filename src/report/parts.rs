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

/// What a figure calls a dataset's points: `synthetic (seed N)` when the file says it is
/// synthetic, else `measured`.
pub fn data_word(ds: &crate::data::Dataset) -> &str {
    ds.synthetic.as_deref().unwrap_or("measured")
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

/// The optimum's marker on a speed-against-frequency chart: speed (± its standard error) at the
/// optimum's frequency, labelled with `decimals` digits of speed and of frequency.
pub fn optimum_marker(
    speed: &crate::optimise::Quantity,
    frequency: f64,
    decimals: [usize; 2],
    color: usize,
) -> Series {
    let [ds, df] = decimals;
    series(
        "",
        color,
        SeriesKind::Marker {
            x: frequency,
            y: speed.value,
            text: format!(
                "{:.ds$}{} mm/s at {frequency:.df$} Hz",
                speed.value,
                speed
                    .stderr
                    .map_or(String::new(), |e| format!(" ± {e:.ds$}")),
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
    elapsed_s: f64,
    dir: &Path,
) -> Result<()> {
    let table = Table {
        title: format!("{}: {what}", problem.name),
        header: vec!["quantity".into(), "value".into()],
        rows,
        notes: warnings.to_vec(),
    };
    write_svg(dir, "optimum.svg", &super::table_svg(&table), &mut figures)?;
    let headline = table
        .rows
        .iter()
        .take(3)
        .map(|r| r.join(" "))
        .collect::<Vec<_>>()
        .join("; ");
    let mut provenance = vec![
        [
            "problem".to_string(),
            format!(
                "{} (sha256 {})",
                problem.path.display(),
                short(&problem.sha256)
            ),
        ],
        ["sorofit".into(), env!("CARGO_PKG_VERSION").into()],
    ];
    if let Some((path, fit)) = &problem.fit {
        provenance.push(["fit".into(), format!("{path} ({})", fit.name)]);
    }
    provenance.push([
        "reproduce".into(),
        format!("sorofit optimise {}", problem.path.display()),
    ]);
    Summary {
        name: problem.name.clone(),
        model: problem.model.to_string(),
        job: "optimise".into(),
        header: table.header,
        rows: table.rows,
        figures,
        warnings: warnings.to_vec(),
        status: "optimum".into(),
        n: None,
        goodness: String::new(),
        headline,
        tables: Vec::new(),
        provenance,
        elapsed_s: Some(elapsed_s),
        synthetic: problem
            .fit
            .as_ref()
            .map_or(Vec::new(), |(_, fit)| synthetic_datasets(fit)),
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
    fit_summary(exp, result, figures).write(dir)
}

/// The index entry of a fit: fitted parameters with units and intervals, and the fit's quality.
pub fn fit_summary(exp: &Experiment, result: &FitResult, figures: Vec<String>) -> Summary {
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
    let headline = result
        .params
        .keys()
        .filter_map(|k| result.param(k).filter(|p| p.vary).map(|p| (k, p)))
        .take(3)
        .map(|(k, p)| format!("{k} {}", with_unit(&rounded(p.value, p.stderr), &p.unit)))
        .collect::<Vec<_>>()
        .join(", ");
    let p = &result.provenance;
    let mut provenance: Vec<[String; 2]> = p
        .datasets
        .iter()
        .map(|d| {
            [
                "dataset".to_string(),
                format!(
                    "{} ({} rows, sha256 {}){}",
                    d.path,
                    d.rows,
                    short(&d.sha256),
                    d.synthetic
                        .as_ref()
                        .map_or(String::new(), |s| format!(", {s}"))
                ),
            ]
        })
        .collect();
    provenance.extend([
        [
            "experiment".to_string(),
            format!(
                "{} (sha256 {})",
                exp.path.display(),
                short(&p.config_sha256)
            ),
        ],
        ["seed".into(), p.seed.to_string()],
        ["sorofit".into(), p.sorofit_version.clone()],
        [
            "reproduce".into(),
            format!("sorofit fit {}", exp.path.display()),
        ],
    ]);
    Summary {
        name: exp.name.clone(),
        model: exp.model.to_string(),
        job: "fit".into(),
        header: vec!["parameter".into(), "value".into(), "95 % interval".into()],
        rows,
        figures,
        warnings: result.warnings.clone(),
        status: if result.converged {
            "converged".into()
        } else {
            "not converged".into()
        },
        n: Some(result.n_data),
        goodness: format!("RMS normalised residual {:.3}", result.rmse),
        headline,
        tables: vec![page_params(result)],
        provenance,
        elapsed_s: Some(result.elapsed_s),
        synthetic: synthetic_datasets(result),
    }
}

/// `PATH: synthetic (seed N)` for each synthetic dataset of `result`.
fn synthetic_datasets(result: &FitResult) -> Vec<String> {
    result
        .provenance
        .datasets
        .iter()
        .filter_map(|d| Some(format!("{}: {}", d.path, d.synthetic.as_ref()?)))
        .collect()
}

/// The first 12 hex digits of a SHA-256, enough to tell files apart on a page.
fn short(sha: &str) -> &str {
    sha.get(..12).unwrap_or(sha)
}

/// `value` with `unit`, none for a dimensionless one (a "–" would read as missing).
fn with_unit(value: &str, unit: &str) -> String {
    if unit.is_empty() || unit == "–" {
        value.to_string()
    } else {
        format!("{value} {unit}")
    }
}

/// `v` to the precision its standard error supports: two significant digits of the error (five
/// of the value without one).
fn rounded(v: f64, stderr: Option<f64>) -> String {
    match stderr {
        Some(e) if e > 0.0 && e.is_finite() && v.is_finite() => {
            let decimals = (1.0 - e.log10().floor()).max(0.0) as usize;
            if decimals > 12 || v.abs() >= 1e9 {
                sig(v)
            } else {
                format!("{v:.decimals$}")
            }
        }
        _ => sig(v),
    }
}

/// The fit's parameters for its page: the fitted ones with value, unit, standard error and
/// intervals at the precision the error supports; the fixed ones collapsed into one note.
fn page_params(result: &FitResult) -> super::PageTable {
    let mut rows = Vec::new();
    let mut fixed = Vec::new();
    for k in result.params.keys() {
        let Some(p) = result.param(k) else {
            continue;
        };
        if !p.vary {
            fixed.push(format!(
                "{k} = {}",
                with_unit(&p.value.to_string(), &p.unit)
            ));
            continue;
        }
        let r = |x: f64| rounded(x, p.stderr);
        let interval = |iv: Option<[f64; 2]>| {
            iv.map_or("–".into(), |[a, b]| format!("[{}, {}]", r(a), r(b)))
        };
        let other = match (result.profile_interval(k), result.indifference(k)) {
            (Some(iv), _) => format!(
                "profile [{}{}, {}{}]",
                if iv.flat_below { "≤ " } else { "" },
                r(iv.lower),
                if iv.flat_above { "≥ " } else { "" },
                r(iv.upper)
            ),
            (None, Some(iv)) => format!("indifference {}", interval(Some(iv))),
            (None, None) => String::new(),
        };
        rows.push(vec![
            k.clone(),
            r(p.value),
            if p.unit == "–" {
                String::new()
            } else {
                p.unit.clone()
            },
            p.stderr.map_or("–".into(), |e| rounded(e, Some(e))),
            interval(p.ci95),
            other,
        ]);
    }
    let mut notes = Vec::new();
    if !fixed.is_empty() {
        notes.push(format!(
            "Held fixed at the experiment file's values (the model's defaults unless it sets \
             them): {}.",
            fixed.join(", ")
        ));
    }
    super::PageTable {
        title: "Fitted parameters".into(),
        header: [
            "parameter",
            "value",
            "unit",
            "std. error",
            "95 % interval",
            "other interval",
        ]
        .map(String::from)
        .to_vec(),
        rows,
        notes,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn values_are_rounded_to_what_their_error_supports() {
        // Two significant digits of the error fix the decimals of the value.
        assert_eq!(super::rounded(0.0897721, Some(1.0234e-3)), "0.0898");
        assert_eq!(super::rounded(1.09843, Some(7.1075e-3)), "1.0984");
        assert_eq!(super::rounded(1234.5, Some(25.0)), "1234");
        assert_eq!(super::rounded(1.0234e-3, Some(1.0234e-3)), "0.0010");
        // Without an error, five significant digits.
        assert_eq!(super::rounded(35.0, None), "35.000");
        assert_eq!(super::with_unit("0.6", "–"), "0.6");
        assert_eq!(super::with_unit("0.8", "s"), "0.8 s");
    }

    #[test]
    fn five_significant_digits() {
        assert_eq!(super::sig(0.00197704), "0.0019770");
        assert_eq!(super::sig(22.00369), "22.004");
        assert_eq!(super::sig(35.0), "35.000");
        assert_eq!(super::sig(2.5e-6), "2.5000e-6");
    }

    #[test]
    fn the_page_table_gives_the_profile_interval_at_the_errors_precision() {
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
        let plain = super::page_params(&fit(&param("")));
        assert_eq!(plain.rows[0][5], "");
        let flat = r#", "profile_interval": {"lower": 0.05, "upper": 1.0,
                      "flat_below": false, "flat_above": true}"#;
        let t = super::page_params(&fit(&param(flat)));
        assert_eq!(t.header[5], "other interval");
        // Rounded to the precision the standard error 0.01 supports.
        assert_eq!(t.rows[0][1], "0.100");
        assert_eq!(t.rows[0][5], "profile [0.050, ≥ 1.000]");
        assert_eq!(t.rows[1][5], "");
        assert_eq!(t.rows[0][2], "kg");
    }
}
