//! Each report folder's `summary.json`, and `reports/index.html` built from all of them.
//!
//! Writing a summary beside every report and rebuilding the index by scanning the folder lets
//! `sorofit fit` (one experiment) and `sorofit all` (every experiment) keep one index that links
//! everything, without either knowing what the other wrote.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{index_html, IndexEntry};
use crate::error::{Error, Result};
use crate::io::write_atomic;

/// What the index shows of one report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Experiment or problem name (= the folder name).
    pub name: String,
    /// Model.
    pub model: String,
    /// `fit` or `optimise`.
    pub job: String,
    /// Header of the summary table.
    pub header: Vec<String>,
    /// Rows of the summary table (values with units).
    pub rows: Vec<Vec<String>>,
    /// SVG files in the folder, in reading order.
    pub figures: Vec<String>,
    /// Warnings to show.
    pub warnings: Vec<String>,
    /// The overview's columns: the run's outcome (`converged`, `not converged`, `optimum`).
    #[serde(default)]
    pub status: String,
    /// Data points fitted (fits only).
    #[serde(default)]
    pub n: Option<usize>,
    /// The goodness measure that fits the objective, with its name.
    #[serde(default)]
    pub goodness: String,
    /// The headline result, one line.
    #[serde(default)]
    pub headline: String,
    /// Tables of the run's own page (a fit's parameters), each title, header and rows.
    #[serde(default)]
    pub tables: Vec<PageTable>,
    /// Where the run came from, label and value (datasets with hashes, seed, version, the
    /// command that reproduces it).
    #[serde(default)]
    pub provenance: Vec<[String; 2]>,
    /// How long the run took (s), for the page's run-info line (never in a figure, where it
    /// would make every re-run a diff).
    #[serde(default)]
    pub elapsed_s: Option<f64>,
    /// The synthetic datasets behind the run (directly, or through the fit an optimisation
    /// uses), each `PATH: synthetic (seed N)`: the page says so in a banner.
    #[serde(default)]
    pub synthetic: Vec<String>,
}

/// A table of a run's page.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PageTable {
    /// Caption.
    pub title: String,
    /// Column headings.
    pub header: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<String>>,
    /// Lines below the table (which parameters were held fixed, and at what).
    pub notes: Vec<String>,
}

impl Summary {
    /// Writes `summary.json` and the run's own page `index.html` into `dir`.
    ///
    /// # Errors
    /// [`Error::Io`], also when `dir` holds an `index.html` sorofit did not write.
    pub fn write(&self, dir: &Path) -> Result<()> {
        super::check_index(dir)?;
        let text = serde_json::to_string_pretty(self).map_err(|e| Error::Invalid(e.to_string()))?;
        write_atomic(&dir.join("summary.json"), text.as_bytes())?;
        write_atomic(
            &dir.join("index.html"),
            super::html::run_page(self, super::html::ModelDoc::find(dir, &self.model).as_ref())
                .as_bytes(),
        )
    }

    /// The warnings, each said once (in first-seen order). A pair's "`a` and `b` are
    /// strongly correlated" is dropped where "`a` is confounded with `b`" (or the reverse) is
    /// also said: that one states the same correlation and what it does to the interval.
    pub fn distinct_warnings(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for w in &self.warnings {
            if out.contains(w) {
                continue;
            }
            let subsumed = w
                .strip_prefix('`')
                .and_then(|r| r.split_once("` and `"))
                .and_then(|(a, r)| Some((a, r.split_once("` are strongly correlated")?.0)))
                .is_some_and(|(a, b)| {
                    self.warnings.iter().any(|o| {
                        o.starts_with(&format!("`{a}` is confounded with `{b}`"))
                            || o.starts_with(&format!("`{b}` is confounded with `{a}`"))
                    })
                });
            if !subsumed {
                out.push(w.clone());
            }
        }
        out
    }
}

/// Rebuilds `index.html` in `reports` from every `*/summary.json` below it.
///
/// # Errors
/// [`Error::Io`] when the folder cannot be read or the index written, or when an `index.html`
/// that sorofit did not write is there ([`super::check_index`]). A malformed summary is
/// skipped with a note in the index rather than failing the whole run.
pub fn write_index(reports: &Path) -> Result<()> {
    super::check_index(reports)?;
    let mut dirs: Vec<_> = std::fs::read_dir(reports)
        .map_err(|e| Error::io(reports, &e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("summary.json").is_file())
        .collect();
    dirs.sort();
    let mut entries = Vec::new();
    let mut skipped = Vec::new();
    for d in dirs {
        let folder = d
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        let parsed = std::fs::read_to_string(d.join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<Summary>(&t).ok());
        match parsed {
            Some(s) => entries.push(IndexEntry {
                dir: format!("{folder}/"),
                summary: s,
            }),
            None => skipped.push(folder),
        }
    }
    let footer = if skipped.is_empty() {
        format!("sorofit {}", env!("CARGO_PKG_VERSION"))
    } else {
        format!(
            "sorofit {}; unreadable summaries skipped: {}",
            env!("CARGO_PKG_VERSION"),
            skipped.join(", ")
        )
    };
    let html = index_html("sorofit reports", &entries, &footer);
    write_atomic(&reports.join("index.html"), html.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_confounded_pair_is_said_once() {
        let s = Summary {
            name: "x".into(),
            model: "m".into(),
            job: "fit".into(),
            header: vec![],
            rows: vec![],
            figures: vec![],
            warnings: [
                "`a` and `b` are strongly correlated (r = 0.99): …",
                "`a` is confounded with `b` (r = 0.99): its interval …",
                "`c` and `d` are strongly correlated (r = 0.98): …",
                "`a` is confounded with `b` (r = 0.99): its interval …",
            ]
            .map(String::from)
            .to_vec(),
            status: String::new(),
            n: None,
            goodness: String::new(),
            headline: String::new(),
            tables: vec![],
            provenance: vec![],
            elapsed_s: None,
            synthetic: vec![],
        };
        assert_eq!(
            s.distinct_warnings(),
            [
                "`a` is confounded with `b` (r = 0.99): its interval …",
                "`c` and `d` are strongly correlated (r = 0.98): …"
            ]
        );
    }
}
