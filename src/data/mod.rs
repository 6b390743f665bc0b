//! CSV loaders for the four kinds of lab measurement sorofit fits to.
//!
//! A file is a header of `name [unit]` cells and rows of numbers, with `#` comment lines anywhere
//! (`#` as the first character of the line, as in the citation blocks of `datasets/`)
//! and blank lines ignored, including rows whose every field is empty (spreadsheet padding). The
//! delimiter (`,`, `;` or tab) is taken from the header line, or from an Excel `sep=;` first
//! line; with [`LoadOptions::decimal_comma`] numbers are written `1,5` as in European spreadsheet
//! exports. Every value is converted to SI on load
//! ([`crate::units`]), and the parsed [`Dataset`] remembers each row's true file line, so later
//! checks (a fit that needs more points, a trial too short) can point at the file.
//!
//! Why hand-written validation on top of the `csv` crate: serde deserialisation into row structs
//! cannot express "this column's unit decides its scale", case-insensitive names in any order, or
//! errors that name the line, the field and both offending values. `csv` does the quoting and
//! splitting; the private `table` module does the rest once for all kinds; one module per kind reads its columns.
//!
//! | kind | required columns | optional |
//! |---|---|---|
//! | `com-track` | `t` (time), `x`, `y` (length) | `trial` (label), `theta` (angle), commands (`p1 [kPa]`, `v1 [kV]`: [`Commands`]) |
//! | `force-span` | `span` (length), `force` (force) | `trial` |
//! | `free-bending` | `pressure` (pressure), `curvature` (curvature) | `trial` |
//! | `speed-sweep` | `frequency`, `speed` (velocity), one of `voltage` / `pressure` | `speed_std` (velocity), `n` (count) |
//!
//! [`Dataset::residual_layout`] places a least-squares block's residuals along its file's
//! independent variable, for the reports' residual figures.
//!
//! Columns are matched case-insensitively after trimming; extra columns are allowed and never
//! parsed. Every error is an [`Error::Csv`] with a 1-based line and field (0 for the whole line).

mod com_track;
mod commands;
mod force_span;
mod free_bending;
mod replicate;
mod residual_layout;
mod speed_sweep;
mod table;
mod truth;

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

pub use com_track::{ComTrack, ComTrial};
pub use commands::{Channel, Commands, Interpolation};
pub use force_span::ForceSpan;
pub use free_bending::FreeBending;
pub use residual_layout::{ResidualLayout, Sequence};
pub use speed_sweep::SpeedSweep;
pub use truth::{TrueValue, Truth, TRUTH_FILE};

use crate::error::{Error, Result};
use crate::units::parse_unit;
use table::Table;

/// How to read numbers in a file.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LoadOptions {
    /// Numbers use `,` as the decimal separator (then fields must be `;`- or tab-separated).
    pub decimal_comma: bool,
}

/// The kind of measurement a file holds, which decides its columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    /// Centre-of-mass track: `t`, `x`, `y` (+ `trial`, `theta`).
    ComTrack,
    /// Force against span: `span`, `force` (+ `trial`).
    ForceSpan,
    /// Free bending: `pressure`, `curvature` (+ `trial`).
    FreeBending,
    /// Speed against frequency: `frequency`, `speed`, `voltage` or `pressure` (+ `speed_std`, `n`).
    SpeedSweep,
}

impl Kind {
    /// All kinds, in the order help texts list them.
    pub const ALL: [Kind; 4] = [
        Kind::ComTrack,
        Kind::ForceSpan,
        Kind::FreeBending,
        Kind::SpeedSweep,
    ];

    /// The name used on the command line and in experiment files.
    pub fn name(self) -> &'static str {
        match self {
            Kind::ComTrack => "com-track",
            Kind::ForceSpan => "force-span",
            Kind::FreeBending => "free-bending",
            Kind::SpeedSweep => "speed-sweep",
        }
    }
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Kind {
    type Err = Error;

    /// Parses exactly `com-track`, `force-span`, `free-bending` or `speed-sweep`.
    fn from_str(s: &str) -> Result<Self> {
        Kind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "unknown data kind `{s}`: expected one of com-track, force-span, \
                     free-bending, speed-sweep"
                ))
            })
    }
}

/// Which quantity drives a speed sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Amplitude {
    /// A `voltage` column (V).
    Voltage,
    /// A `pressure` column (Pa).
    Pressure,
}

/// A column the loader used, with its unit and range, for `sorofit check`.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Canonical (lower-case) column name, e.g. `"pressure"`.
    pub name: String,
    /// The unit as written in the header, `""` when none.
    pub unit: String,
    /// Smallest value (SI).
    pub min: f64,
    /// Largest value (SI).
    pub max: f64,
    /// The SI unit of `min` and `max` (`""` for counts).
    pub si_unit: &'static str,
}

/// A loaded, validated data file. All values are SI.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// The file it was read from.
    pub path: PathBuf,
    /// What it holds.
    pub kind: Kind,
    /// Number of data rows.
    pub rows: usize,
    /// SHA-256 of the file's bytes, lower-case hex, so a fit can record exactly what it saw.
    pub sha256: String,
    /// The columns used, with ranges.
    pub columns: Vec<Column>,
    /// The values.
    pub data: Data,
    /// What the loader doubts but does not refuse (a row repeated exactly), each naming the file
    /// and line; `sorofit check` prints them in its summary.
    pub warnings: Vec<String>,
    /// `synthetic (seed N)` when the file says it is synthetic (a `# SYNTHETIC …` comment, as
    /// `sorofit synth` writes), so no report calls it measured.
    pub synthetic: Option<String>,
}

/// How a file's comments label it: `synthetic (seed N)` for a `# SYNTHETIC …` line (the seed
/// read from its `--seed N`), else `None`.
fn synthetic_label(comments: &[(usize, String)]) -> Option<String> {
    let line = comments
        .iter()
        .map(|(_, c)| c)
        .find(|c| c.starts_with("SYNTHETIC"))?;
    let seed = line
        .split_once("--seed ")
        .and_then(|(_, r)| r.split(|c: char| !c.is_ascii_digit()).next())
        .filter(|s| !s.is_empty());
    Some(match seed {
        Some(n) => format!("synthetic (seed {n})"),
        None => "synthetic".to_string(),
    })
}

/// The values of a [`Dataset`], by kind.
#[derive(Debug, Clone, PartialEq)]
pub enum Data {
    /// See [`ComTrack`].
    ComTrack(ComTrack),
    /// See [`ForceSpan`].
    ForceSpan(ForceSpan),
    /// See [`FreeBending`].
    FreeBending(FreeBending),
    /// See [`SpeedSweep`].
    SpeedSweep(SpeedSweep),
}

/// Reads and validates the file at `path` as `kind`.
///
/// # Errors
/// [`Error::Io`] when the file cannot be read; [`Error::Csv`] (line, field, what was found and
/// what was expected) for anything wrong in it: see [`load_bytes`].
pub fn load(path: &Path, kind: Kind, opts: &LoadOptions) -> Result<Dataset> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    load_bytes(path, &bytes, kind, opts)
}

/// Parses `bytes` as the contents of a file at `path` (used in messages) holding `kind`.
///
/// # Errors
/// [`Error::Csv`] for: no header (empty or only comments), a header without data rows, a
/// missing, duplicate or badly united column, a ragged row, a non-numeric, NaN or infinite cell,
/// invalid UTF-8, decimal_comma with a `,` delimiter, an empty `trial` cell, and the per-kind
/// checks (time not strictly increasing within a com-track trial, a com-track trial of one row, a
/// speed-sweep frequency ≤ 0 or negative amplitude, negative `speed_std`, `n` not a positive
/// integer, both or neither amplitude column in a speed sweep). These are every check on the
/// values that does not depend on the model, so `sorofit check` finds what `fit` would refuse.
/// Rows repeated exactly are not refused but listed in [`Dataset::warnings`].
pub fn load_bytes(path: &Path, bytes: &[u8], kind: Kind, opts: &LoadOptions) -> Result<Dataset> {
    let table = Table::read(path, bytes, opts)?;
    let (data, columns) = match kind {
        Kind::ComTrack => {
            let (d, c) = ComTrack::from_table(&table)?;
            (Data::ComTrack(d), c)
        }
        Kind::ForceSpan => {
            let (d, c) = ForceSpan::from_table(&table)?;
            (Data::ForceSpan(d), c)
        }
        Kind::FreeBending => {
            let (d, c) = FreeBending::from_table(&table)?;
            (Data::FreeBending(d), c)
        }
        Kind::SpeedSweep => {
            let (d, c) = SpeedSweep::from_table(&table)?;
            (Data::SpeedSweep(d), c)
        }
    };
    Ok(Dataset {
        path: path.to_path_buf(),
        kind,
        rows: table.rows.len(),
        sha256: crate::io::sha256_hex(bytes),
        columns,
        data,
        warnings: table.duplicate_rows(5),
        synthetic: synthetic_label(&table.comments),
    })
}

/// Formats `x` with six significant digits and no trailing zeros, for summaries.
fn fmt_num(x: f64) -> String {
    fn trim(s: &str) -> &str {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.')
        } else {
            s
        }
    }
    if x == 0.0 || !x.is_finite() {
        return format!("{}", if x == 0.0 { 0.0 } else { x });
    }
    let mag = x.abs().log10().floor();
    if (-4.0..6.0).contains(&mag) {
        // In range, so the cast is exact and non-negative.
        let decimals = (5.0 - mag).max(0.0) as usize;
        trim(&format!("{x:.decimals$}")).to_string()
    } else {
        let s = format!("{x:.5e}");
        match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", trim(m)),
            None => s,
        }
    }
}

impl Dataset {
    /// The data lines of every row, in file order per trial.
    fn all_lines(&self) -> impl Iterator<Item = usize> + '_ {
        let lines: Box<dyn Iterator<Item = &usize>> = match &self.data {
            Data::ComTrack(d) => Box::new(d.trials.iter().flat_map(|t| t.lines.iter())),
            Data::ForceSpan(d) => Box::new(d.lines.iter()),
            Data::FreeBending(d) => Box::new(d.lines.iter()),
            Data::SpeedSweep(d) => Box::new(d.lines.iter()),
        };
        lines.copied()
    }

    /// Each trial's label and number of rows, in order of first appearance (one trial `""`
    /// without a `trial` column; a speed sweep has no trials and counts as one).
    pub fn trial_rows(&self) -> Vec<(String, usize)> {
        fn count(labels: &[String]) -> Vec<(String, usize)> {
            let mut out: Vec<(String, usize)> = Vec::new();
            for l in labels {
                match out.iter_mut().find(|(seen, _)| seen == l) {
                    Some((_, n)) => *n += 1,
                    None => out.push((l.clone(), 1)),
                }
            }
            out
        }
        match &self.data {
            Data::ComTrack(d) => d
                .trials
                .iter()
                .map(|t| (t.label.clone(), t.t.len()))
                .collect(),
            Data::ForceSpan(d) => count(&d.trial),
            Data::FreeBending(d) => count(&d.trial),
            Data::SpeedSweep(_) => vec![(String::new(), self.rows)],
        }
    }

    /// The number of trials: distinct `trial` labels (1 without a `trial` column, and for a speed
    /// sweep, which has none).
    pub fn trials(&self) -> usize {
        self.trial_rows().len()
    }

    /// Checks that the file has at least `n` data rows for `purpose` (e.g. "a 3-parameter fit").
    ///
    /// # Errors
    /// [`Error::Csv`] at the last data line when there are fewer rows.
    pub fn require_rows(&self, n: usize, purpose: &str) -> Result<()> {
        if self.rows >= n {
            return Ok(());
        }
        Err(Error::Csv {
            path: self.path.clone(),
            line: self.all_lines().max().unwrap_or(1),
            column: 0,
            message: format!(
                "{purpose} needs at least {n} data rows, found {} (the file ends here)",
                self.rows
            ),
        })
    }

    /// A human-readable summary for `sorofit check`: kind, rows, trials, each column with its
    /// unit and range in the file's unit, and the loader's warnings.
    pub fn summary(&self) -> String {
        let n_trials = self.trials();
        let mut out = format!(
            "{}: {}, {} row{}, {} trial{}",
            self.path.display(),
            self.kind,
            self.rows,
            if self.rows == 1 { "" } else { "s" },
            n_trials,
            if n_trials == 1 { "" } else { "s" },
        );
        if let Data::SpeedSweep(d) = &self.data {
            out.push_str(match d.amplitude_kind {
                Amplitude::Voltage => ", amplitude: voltage",
                Amplitude::Pressure => ", amplitude: pressure",
            });
        }
        out.push('\n');
        let trials = self.trial_rows();
        if trials.iter().any(|(label, _)| !label.is_empty()) {
            let list: Vec<String> = trials
                .iter()
                .map(|(label, n)| format!("`{label}` ({n})"))
                .collect();
            out.push_str(&format!("  trials (rows): {}\n", list.join(", ")));
        }
        for c in &self.columns {
            let back = |si: f64| parse_unit(&c.unit).map_or(si, |u| u.from_si(si));
            let label = if c.unit.is_empty() {
                c.name.clone()
            } else {
                format!("{} [{}]", c.name, c.unit)
            };
            out.push_str(&format!(
                "  {label:<20} {} .. {}\n",
                fmt_num(back(c.min)),
                fmt_num(back(c.max))
            ));
        }
        for w in &self.warnings {
            out.push_str(&format!("  warning: {w}\n"));
        }
        out
    }
}

#[cfg(test)]
mod tests;
