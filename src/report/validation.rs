//! The report of `sorofit validate`: a table of each parameter's coverage by interval method
//! with its binomial interval and the verdict, and the classic coverage figure of a simulation
//! study, one panel per parameter: every converged refit's reported 95 % interval, sorted by
//! its estimate, those that miss the truth drawn in another colour, the truth a line across.
//! A lab sees at a glance whether the misses are a few at the tails (as they should be) or a
//! run of too-narrow intervals.

use std::path::Path;

use super::basic::{chart, series, write_svg, H, W};
use super::parts::sig;
use super::{chart_svg, panel_grid, PageTable, SeriesKind, Summary};
use crate::error::Result;
use crate::validate::{Coverage, Validation, METHODS};

/// Panels per row of the coverage figure, and each panel's size (pixels).
const COLS: usize = 2;
const PANEL: (u32, u32) = (W / 2 + 100, H * 3 / 4);

/// Writes the validation's figure, page and index summary into `dir`.
///
/// # Errors
/// Chart errors; [`crate::Error::Io`].
pub fn write(v: &Validation, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| crate::Error::io(dir, &e))?;
    let mut figures = Vec::new();
    let panels: Vec<String> = v
        .truth
        .keys()
        .map(|name| panel(v, name))
        .collect::<Result<_>>()?;
    if !panels.is_empty() {
        let svg = panel_grid(&panels, COLS, PANEL.0, PANEL.1)?;
        write_svg(dir, "intervals.svg", &svg, &mut figures)?;
    }
    summary(v, figures).write(dir)
}

/// The coverage of `method` for `name`, if measured.
fn coverage(v: &Validation, name: &str, method: &str) -> Option<Coverage> {
    serde_json::from_value(v.coverage_detail.get(name)?.get(method)?.clone()).ok()
}

/// `94.5 % (189/200; 91–97 %)`.
fn shown(c: &Coverage) -> String {
    format!(
        "{:.1} % ({}/{}; {:.0}–{:.0} %)",
        100.0 * c.fraction,
        c.covered,
        c.of,
        100.0 * c.interval[0],
        100.0 * c.interval[1]
    )
}

/// One parameter's panel: the converged refits' reported intervals sorted by estimate.
fn panel(v: &Validation, name: &str) -> Result<String> {
    let truth = v
        .truth
        .get(name)
        .and_then(|t| t.get("value"))
        .and_then(serde_json::Value::as_f64)
        .unwrap_or(f64::NAN);
    let unit = v
        .truth
        .get(name)
        .and_then(|t| t.get("unit"))
        .and_then(serde_json::Value::as_str)
        .unwrap_or("");
    let mut rows: Vec<(f64, [f64; 2])> = v
        .refits
        .iter()
        .filter(|r| r.converged == Some(true))
        .filter_map(|r| {
            let p = r.params.get(name)?;
            let value = p.get("value")?.as_f64()?;
            let iv = serde_json::from_value(p.get("intervals")?.get("ci95")?.clone()).ok()?;
            Some((value, iv))
        })
        .collect();
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut hit, mut miss) = (Vec::new(), Vec::new());
    for (i, (_, [a, b])) in rows.iter().enumerate() {
        let x = (i + 1) as f64;
        let seg = ((x, *a), (x, *b));
        if *a <= truth && truth <= *b {
            hit.push(seg);
        } else {
            miss.push(seg);
        }
    }
    let y = if unit.is_empty() || unit == "–" {
        name.to_string()
    } else {
        format!("{name} [{unit}]")
    };
    let mut c = chart(name, "refit, sorted by its estimate", &y);
    let n = rows.len() as f64;
    c.series.push(series(
        format!("holds the truth ({})", hit.len()),
        0,
        SeriesKind::Segments { pairs: hit },
    ));
    c.series.push(series(
        format!("misses it ({})", miss.len()),
        1,
        SeriesKind::Segments { pairs: miss },
    ));
    // The estimates as one line (sorted, so it rises): a marker per refit would be most of the
    // figure's bytes and hide the intervals' ends.
    c.series.push(series(
        format!("estimate ({} refits, sorted)", rows.len()),
        7,
        SeriesKind::Line {
            x: (1..=rows.len()).map(|i| i as f64).collect(),
            y: rows.iter().map(|r| r.0).collect(),
            dashed: false,
        },
    ));
    c.series.push(series(
        format!("truth {}", sig(truth)),
        2,
        SeriesKind::Line {
            x: vec![0.5, n + 0.5],
            y: vec![truth, truth],
            dashed: true,
        },
    ));
    c.note =
        coverage(v, name, "ci95").map(|cv| format!("reported 95 % interval covers {}", shown(&cv)));
    chart_svg(&c, PANEL.0, PANEL.1)
}

/// The page: the coverage table and the verdicts.
fn summary(v: &Validation, figures: Vec<String>) -> Summary {
    let measured: Vec<&str> = METHODS
        .into_iter()
        .filter(|m| v.truth.keys().any(|n| coverage(v, n, m).is_some()))
        .collect();
    let mut header = vec!["parameter".to_string(), "truth".into()];
    header.extend(measured.iter().map(|m| match *m {
        "ci95" => "reported ci95".to_string(),
        m => m.to_string(),
    }));
    header.push("ci95 from".into());
    let rows: Vec<Vec<String>> = v
        .truth
        .iter()
        .map(|(name, t)| {
            let value = t.get("value").and_then(serde_json::Value::as_f64);
            let unit = t
                .get("unit")
                .and_then(serde_json::Value::as_str)
                .unwrap_or("");
            let mut row = vec![
                name.clone(),
                value.map_or(String::new(), |x| super::parts::with_unit(&sig(x), unit)),
            ];
            row.extend(
                measured
                    .iter()
                    .map(|m| coverage(v, name, m).map_or("–".into(), |c| shown(&c))),
            );
            let from = v
                .ci95_methods
                .get(name)
                .and_then(serde_json::Value::as_object)
                .map(|m| {
                    m.iter()
                        .map(|(k, n)| format!("{k} {n}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                })
                .unwrap_or_default();
            row.push(from);
            row
        })
        .collect();
    let used = v.replicates - v.failed - v.not_converged;
    let status = if v.under_covers() {
        "under-covers"
    } else {
        "intervals hold"
    };
    let table = PageTable {
        title: "Coverage of the 95 % intervals (fraction of refits holding the truth)".into(),
        header: header.clone(),
        rows: rows.clone(),
        notes: vec![
            format!(
                "{} replicates drawn from the fitted model with its fitted noise, seed {}; \
                 {used} converged refits count, {} failed and {} did not converge. In \
                 brackets: the count and the Clopper–Pearson 95 % interval of the coverage.",
                v.replicates, v.seed, v.failed, v.not_converged
            ),
            "The truth is the nominal fit's value: the replicates were drawn from it.".into(),
        ]
        .into_iter()
        .chain(
            v.verdicts
                .values()
                .filter_map(|s| s.as_str())
                .map(|s| format!("{s}.")),
        )
        .collect(),
    };
    Summary {
        name: format!("{}_validation", v.name),
        model: v.model.clone(),
        job: "validate".into(),
        header,
        rows,
        figures,
        warnings: v
            .verdicts
            .values()
            .filter_map(|s| s.as_str())
            .filter(|s| s.contains("under-covers"))
            .map(String::from)
            .collect(),
        status: status.into(),
        n: None,
        goodness: String::new(),
        // One line for the overview: each parameter's reported-interval coverage; the
        // sentences are on the page.
        headline: format!(
            "ci95 coverage over {used} refits: {}",
            v.truth
                .keys()
                .filter_map(
                    |n| coverage(v, n, "ci95").map(|c| format!("{n} {:.1} %", 100.0 * c.fraction))
                )
                .collect::<Vec<_>>()
                .join(", ")
        ),
        tables: vec![table],
        provenance: vec![
            ["experiment".into(), v.provenance.config_sha256.clone()],
            [
                "command".into(),
                format!(
                    "sorofit validate EXPERIMENT.toml --replicates {} --seed {}",
                    v.replicates, v.seed
                ),
            ],
            ["sorofit".into(), v.provenance.sorofit_version.clone()],
        ],
        elapsed_s: Some(v.elapsed_s),
        // The replicates are synthetic by construction; the banner names what the nominal fit
        // itself was fitted to, when that is synthetic too.
        synthetic: v
            .provenance
            .datasets
            .iter()
            .filter_map(|d| Some(format!("{}: {}", d.path, d.synthetic.as_ref()?)))
            .collect(),
    }
}
