//! Pieces every model's report is built from: chart and series constructors, the parameter
//! table, the residual figures, and the index summary of a fit.

use std::path::Path;

use super::known::Known;
use super::residuals::Residuals;
use super::{Series, SeriesKind, Summary, Table};
use crate::error::Result;
use crate::experiment::Experiment;
use crate::fit::{Block, FitResult, IntervalMethod};

pub use super::basic::{chart, series, write_svg, H, W};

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

/// The residual figures of least-squares `blocks` (predictions `pred`, block noise scales
/// `block_sigma`): normalised residuals against each dataset's independent variable, their QQ
/// plot and the tracks' autocorrelation, or the Fréchet distances against their noise floors
/// ([`Residuals::of_blocks`]).
pub fn residual_figures(blocks: &[Block], pred: &[Vec<f64>], block_sigma: &[f64]) -> Residuals {
    Residuals::of_blocks(blocks, pred, block_sigma)
}

/// The end of every fit report: the residual figures, the parameter table, and the index
/// summary.
///
/// # Errors
/// Chart errors; [`crate::Error::Io`].
pub fn finish_fit_report(
    exp: &Experiment,
    result: &FitResult,
    residuals: &Residuals,
    mut figures: Vec<String>,
    dir: &Path,
) -> Result<()> {
    residuals.write(dir, &mut figures)?;
    fit_summary(exp, result, residuals, figures).write(dir)
}

/// The index entry of a fit: fitted parameters with units and intervals (a Fréchet fit's
/// indifference ranges where it has no confidence interval), and the fit's quality in the
/// measure that fits its objective ([`Residuals::goodness`]).
pub fn fit_summary(
    exp: &Experiment,
    result: &FitResult,
    residuals: &Residuals,
    figures: Vec<String>,
) -> Summary {
    let goodness = residuals.goodness(result.rmse);
    let mut rows: Vec<Vec<String>> = result
        .params
        .keys()
        .filter_map(|k| result.param(k).filter(|p| p.vary).map(|p| (k, p)))
        .map(|(k, p)| {
            let interval = |[a, b]: [f64; 2]| format!("[{}, {}]", sig(a), sig(b));
            vec![
                k.clone(),
                with_unit(&sig(p.value), &p.unit),
                match (p.ci95, result.indifference(k)) {
                    (Some(ci), _) => interval(ci),
                    (None, Some(iv)) => format!("indifference {}", interval(iv)),
                    (None, None) => "–".into(),
                },
            ]
        })
        .collect();
    rows.push(vec![
        "fit".into(),
        match residuals.tracks_only() {
            Some(k) => format!("{k} tracks, {goodness}"),
            None => format!("{} data, {goodness}", result.n_data),
        },
        result.termination.clone(),
    ]);
    let headline = result
        .params
        .keys()
        .filter_map(|k| result.param(k).filter(|p| p.vary).map(|p| (k, p)))
        .take(3)
        .map(|(k, p)| {
            let shown = rounded(p.value, error_scale(result, k, &p));
            format!("{k} {}", with_unit(&shown, &p.unit))
        })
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
        goodness,
        headline,
        tables: vec![page_params(result, &Known::of(exp, result))],
        provenance,
        elapsed_s: Some(result.elapsed_s),
        synthetic: synthetic_datasets(result),
    }
}

/// The synthetic datasets of `result`, grouped by folder and label: `a.csv: synthetic (seed N)`
/// for one file, `10 files in DIR/: synthetic (seed N)` for several (the page's provenance
/// lists each file).
fn synthetic_datasets(result: &FitResult) -> Vec<String> {
    let mut groups: Vec<(String, &str, Vec<&str>)> = Vec::new();
    for d in &result.provenance.datasets {
        let Some(label) = d.synthetic.as_deref() else {
            continue;
        };
        let (dir, file) = d.path.rsplit_once('/').unwrap_or(("", &d.path));
        match groups.iter_mut().find(|g| g.0 == dir && g.1 == label) {
            Some(g) if !g.2.contains(&file) => g.2.push(file),
            Some(_) => {}
            None => groups.push((dir.to_string(), label, vec![file])),
        }
    }
    groups
        .into_iter()
        .map(|(dir, label, files)| match files.as_slice() {
            [one] if dir.is_empty() => format!("{one}: {label}"),
            [one] => format!("{dir}/{one}: {label}"),
            many => format!("{} files in {dir}/: {label}", many.len()),
        })
        .collect()
}

/// The first 12 hex digits of a SHA-256, enough to tell files apart on a page.
fn short(sha: &str) -> &str {
    sha.get(..12).unwrap_or(sha)
}

/// `value` with `unit`, none for a dimensionless one (a "–" would read as missing).
pub(crate) fn with_unit(value: &str, unit: &str) -> String {
    if unit.is_empty() || unit == "–" {
        value.to_string()
    } else {
        format!("{value} {unit}")
    }
}

/// The error a value of parameter `k` is rounded to: its standard error, or without one an
/// indifference range's quarter width (a 95 % range spans about four of them), so a Fréchet
/// fit's digits match what it can support.
fn error_scale(result: &FitResult, k: &str, p: &crate::fit::ParamResult) -> Option<f64> {
    p.stderr
        .or(result.indifference(k).map(|[a, b]| (b - a) / 4.0))
}

/// `v` with at most six significant digits and no trailing zeros, for values that have no error
/// to round to (π/2 reads 1.5708).
fn plain(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return v.to_string();
    }
    let magnitude = v.abs().log10().floor();
    if !(-5.0..6.0).contains(&magnitude) {
        return format!("{v:e}");
    }
    let decimals = (5.0 - magnitude).max(0.0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// `v` to the precision its standard error supports: two significant digits of the error (five
/// of the value without one).
fn rounded(v: f64, stderr: Option<f64>) -> String {
    match stderr {
        Some(e) if e > 0.0 && e.is_finite() && v.is_finite() => {
            let decimals = (1.0 - e.log10().floor()).max(0.0) as usize;
            if v != 0.0 && v.abs() < 1e-3 && e < 1e-3 {
                // Small values in scientific notation (0.000001 would hide 1.03e-6's digits),
                // with as many digits as the error supports and at least one.
                let digits = (v.abs().log10().floor() - e.log10().floor() + 1.0).max(0.0) as usize;
                format!("{v:.digits$e}")
            } else if decimals > 12 || v.abs() >= 1e9 {
                sig(v)
            } else {
                format!("{v:.decimals$}")
            }
        }
        _ => sig(v),
    }
}

/// `name`'s identifiability verdict in words (`correlated with beta`, `flat profile`).
fn identifiability(result: &FitResult, name: &str) -> String {
    let Some(v) = result
        .identifiability
        .get(name)
        .and_then(|v| serde_json::from_value::<crate::fit::Identifiability>(v.clone()).ok())
    else {
        return String::new();
    };
    use crate::fit::Verdict;
    match v.verdict {
        Verdict::Determined => "determined".into(),
        Verdict::Correlated => format!("correlated with {}", v.with.join(", ")),
        Verdict::FlatProfile => "flat profile (not identifiable)".into(),
        Verdict::AtBound => "at a bound".into(),
        Verdict::Gating => "gating (scan)".into(),
        Verdict::NoEffect => "no effect (not identifiable)".into(),
    }
}

/// The fit's parameters for its page: the fitted ones with value, unit, standard error and
/// intervals at the precision the error supports, and the true value when the data are synthetic
/// with a known truth; the fixed ones collapsed into notes that say where each value came from.
fn page_params(result: &FitResult, known: &Known) -> super::PageTable {
    let mut rows = Vec::new();
    let mut fixed = Vec::new();
    let mut inside = 0;
    let mut no_stderr = false;
    for k in result.params.keys() {
        let Some(p) = result.param(k) else {
            continue;
        };
        if !p.vary {
            let shown = format!("{k} = {}", with_unit(&plain(p.value), &p.unit));
            fixed.push((k.clone(), p.value, p.unit.clone(), shown));
            continue;
        }
        let scale = error_scale(result, k, &p);
        let r = |x: f64| rounded(x, scale);
        let interval = |[a, b]: [f64; 2]| format!("[{}, {}]", r(a), r(b));
        // A cost-based (Fréchet) fit has no covariance: its interval is the indifference range.
        let indifference = result.indifference(k).filter(|_| p.ci95.is_none());
        let interval_cell = match (p.ci95, indifference) {
            (Some(iv), _) => interval(iv),
            (None, Some(iv)) => format!("indifference {}", interval(iv)),
            (None, None) => "not computed".into(),
        };
        // The other interval beside the reported one: the linearised one where the profile
        // is reported, the profile where it was computed but is not.
        let profile = result.profile_interval(k).map(|iv| {
            format!(
                "profile [{}{}, {}{}]",
                if iv.flat_below { "≤ " } else { "" },
                r(iv.lower),
                if iv.flat_above { "≥ " } else { "" },
                r(iv.upper)
            )
        });
        let other = match (result.ci95_method(k), profile) {
            (Some(IntervalMethod::Profile), _) => result
                .covariance_interval(k)
                .map_or(String::new(), |iv| format!("linearised {}", interval(iv))),
            (_, Some(p)) => p,
            (_, None) => String::new(),
        };
        no_stderr |= p.stderr.is_none();
        let mut row = vec![k.clone(), r(p.value)];
        if known.has_truth() {
            // The truth with a verdict against the interval the fit reports.
            let truth = known.true_value(k, &p.unit);
            let reported = p.ci95.or(result.indifference(k));
            row.push(match (truth, reported) {
                (Some(t), Some([a, b])) if (a..=b).contains(&t) => {
                    inside += 1;
                    format!("{t} (inside)")
                }
                (Some(t), Some(_)) => format!("{t} (outside)"),
                (Some(t), None) => t.to_string(),
                (None, _) => String::new(),
            });
        }
        row.extend([
            if p.unit == "–" {
                String::new()
            } else {
                p.unit.clone()
            },
            p.stderr.map_or(String::new(), |e| rounded(e, Some(e))),
            interval_cell,
            other,
        ]);
        if !result.identifiability.is_empty() {
            row.push(identifiability(result, k));
        }
        rows.push(row);
    }
    let mut notes = Vec::new();
    if no_stderr {
        notes.push(
            "A blank standard error: the fit has no covariance for that parameter (a gating \
             parameter's interval is read off its profile scan; a Fréchet fit has none, its \
             interval is the indifference range, the values whose distance stays within the \
             noise floor)."
                .to_string(),
        );
    }
    if known.has_truth() {
        notes.push(format!(
            "True values are those the synthetic data were generated with (their truth.json); \
             {inside} of {} fall inside the fit's reported interval.",
            rows.len()
        ));
    }
    notes.extend(known.fixed_notes(&fixed));
    if let Some(c) = result.condition_number {
        notes.push(format!(
            "Condition number of JᵀJ, its columns scaled to unit norm: {}{}.",
            sig(c),
            if c > 1e8 {
                " (ill-conditioned: the data barely tell some combination of parameters apart)"
            } else {
                ""
            }
        ));
    }
    let mut header = vec!["parameter", "value"];
    if known.has_truth() {
        header.push("true value");
    }
    header.extend(["unit", "std. error", "95 % interval", "other interval"]);
    if !result.identifiability.is_empty() {
        header.push("identifiability");
    }
    super::PageTable {
        title: "Fitted parameters".into(),
        header: header.into_iter().map(String::from).collect(),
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
        // Small values keep their digits: scientific, to the error's precision.
        assert_eq!(super::rounded(1.0323e-6, Some(2.5e-5)), "1e-6");
        assert_eq!(super::rounded(1.0e-4, Some(2.5e-5)), "1.00e-4");
        assert_eq!(super::rounded(5.37e-6, Some(2.1e-7)), "5.37e-6");
        // Without an error, five significant digits.
        assert_eq!(super::rounded(35.0, None), "35.000");
        assert_eq!(super::with_unit("0.6", "–"), "0.6");
        assert_eq!(super::plain(std::f64::consts::FRAC_PI_2), "1.5708");
        assert_eq!(super::plain(0.00002), "0.00002");
        assert_eq!(super::plain(55.0), "55");
        assert_eq!(super::plain(2.5e-6), "2.5e-6");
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
        let plain = super::page_params(&fit(&param("")), &Default::default());
        assert_eq!(plain.rows[0][5], "");
        let flat = r#", "profile_interval": {"lower": 0.05, "upper": 1.0,
                      "flat_below": false, "flat_above": true}"#;
        let t = super::page_params(&fit(&param(flat)), &Default::default());
        assert_eq!(t.header[5], "other interval");
        // Rounded to the precision the standard error 0.01 supports.
        assert_eq!(t.rows[0][1], "0.100");
        assert_eq!(t.rows[0][5], "profile [0.050, ≥ 1.000]");
        assert_eq!(t.rows[1][5], "");
        assert_eq!(t.rows[0][2], "kg");
        // With a known truth: a "true value" column with its verdict, and a note counting them.
        let known =
            crate::report::known::tests::known(&[("m", 0.11, "kg"), ("Ut", 0.5, "kg")], &[]);
        let t = super::page_params(&fit(&param("")), &known);
        assert_eq!(t.header[2], "true value");
        assert_eq!(t.rows[0][2], "0.11 (inside)");
        assert_eq!(t.rows[1][2], "0.5 (outside)");
        assert!(t.notes[0].contains("1 of 2 fall inside"), "{:?}", t.notes);
        // A Fréchet fit: no standard error, its indifference range in the interval column.
        let frechet = param("").replace(
            r#""stderr": 0.01, "ci95": [0.08, 0.12]"#,
            r#""stderr": null, "ci95": null, "indifference": [0.05, 0.2]"#,
        );
        let t = super::page_params(&fit(&frechet), &Default::default());
        assert_eq!(t.rows[0][3], "");
        assert_eq!(t.rows[0][4], "indifference [0.050, 0.200]");
        assert_eq!(t.rows[0][1], "0.100");
        assert!(
            t.notes[0].starts_with("A blank standard error"),
            "{:?}",
            t.notes
        );
    }
}
