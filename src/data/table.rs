//! The shared part of every loader: syntax, header, units, numbers, and line numbers.
//!
//! The `csv` crate does the quoting and splitting. Two things it does not do are done here:
//! it reports a record's position as the end of the previous record, i.e. before any comment or
//! blank lines it skipped, so the true line of each record is recovered by re-scanning those
//! skipped bytes with the same rules; and it does not sniff the delimiter, which is taken from the
//! header line (tab, else `;`, else `,`).

use std::path::{Path, PathBuf};

use csv::StringRecord;

use super::{Column, LoadOptions};
use crate::error::{Error, Result};
use crate::units::{did_you_mean, parse_unit, split_header, Dimension, Unit};

/// The longest cell echoed in a message, in characters: a whole pasted paragraph in one cell
/// must not bury the line and column.
const ECHO_MAX: usize = 80;

/// `cell` for an error message, cut to [`ECHO_MAX`] characters with `…`.
pub(crate) fn echo(cell: &str) -> String {
    match cell.char_indices().nth(ECHO_MAX) {
        Some((at, _)) => format!("{}…", &cell[..at]),
        None => cell.to_string(),
    }
}

/// The delimiter an Excel `sep=X` line declares (the line trimmed, `X` one character), if it is
/// one.
fn excel_sep(line: &str) -> Option<u8> {
    let rest = line.trim_end_matches(['\r', '\n']).strip_prefix("sep=")?;
    match rest.as_bytes() {
        [b] if matches!(b, b',' | b';' | b'\t' | b'|') => Some(*b),
        _ => None,
    }
}

/// What a column holds, which decides how its header unit is checked.
#[derive(Debug, Clone, Copy)]
pub(crate) enum ColKind {
    /// A physical quantity: a unit of this dimension is required.
    Quantity(Dimension),
    /// A free-text label (`trial`): no unit.
    Label,
    /// A positive integer count (`n`): no unit.
    Count,
}

/// A column a data kind reads, by its canonical (lower-case) name.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ColSpec {
    pub name: &'static str,
    pub kind: ColKind,
}

impl ColSpec {
    /// What the column should look like, for "missing column" messages.
    fn expected(&self) -> String {
        match self.kind {
            ColKind::Quantity(d) => format!(
                "`{} [unit]` with {} unit ({})",
                self.name,
                d.with_article(),
                d.symbols()
            ),
            ColKind::Label => format!("`{}` (a label, no unit)", self.name),
            ColKind::Count => format!("`{}` (a positive integer, no unit)", self.name),
        }
    }
}

/// The time column `t` of com-tracks and command schedules.
pub(crate) const TIME: ColSpec = ColSpec {
    name: "t",
    kind: ColKind::Quantity(Dimension::Time),
};

/// A column found in the header and checked against its [`ColSpec`].
#[derive(Debug, Clone)]
pub(crate) struct Found {
    pub spec: ColSpec,
    /// 0-based field index.
    pub index: usize,
    /// The unit, for quantities.
    pub unit: Option<Unit>,
}

/// One header cell.
#[derive(Debug)]
struct HeaderCell {
    raw: String,
    /// Lower-case, trimmed name without the unit.
    key: String,
    unit: Option<String>,
}

/// One data record with its true 1-based line number.
#[derive(Debug)]
pub(crate) struct Row {
    pub line: usize,
    pub cells: StringRecord,
}

/// A syntactically valid CSV file: header plus at least one data row of the header's width.
#[derive(Debug)]
pub(crate) struct Table {
    pub path: PathBuf,
    decimal_comma: bool,
    pub header_line: usize,
    header: Vec<HeaderCell>,
    pub rows: Vec<Row>,
    /// Every `#` comment line, 1-based line and text after the `#`, for directives such as a
    /// command schedule's `# interpolate: hold`.
    pub comments: Vec<(usize, String)>,
}

/// The 1-based line of byte offset `at` in `bytes`.
fn line_of(bytes: &[u8], at: usize) -> usize {
    1 + bytes[..at.min(bytes.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// Skips what the csv reader skips before a record (lines starting with `#`, empty lines) from
/// byte `at`, returning how many line breaks were passed.
fn skipped_lines(bytes: &[u8], mut at: usize) -> usize {
    let mut lines = 0;
    while let Some(&b) = bytes.get(at) {
        match b {
            b'#' => match bytes[at..].iter().position(|&c| c == b'\n') {
                Some(nl) => {
                    at += nl + 1;
                    lines += 1;
                }
                None => break,
            },
            b'\n' => {
                at += 1;
                lines += 1;
            }
            b'\r' => at += 1,
            _ => break,
        }
    }
    lines
}

/// The delimiter of a header line: tab, else `;`, else `,`.
fn sniff_delimiter(line: &str) -> u8 {
    if line.contains('\t') {
        b'\t'
    } else if line.contains(';') {
        b';'
    } else {
        b','
    }
}

/// Parses one numeric cell (already trimmed) into a finite `f64`, or says what is wrong with it.
pub(crate) fn parse_number(cell: &str, decimal_comma: bool) -> std::result::Result<f64, String> {
    if cell.is_empty() {
        return Err("empty cell, expected a number".to_string());
    }
    let shown = echo(cell);
    let text = if decimal_comma {
        if cell.contains('.') {
            return Err(format!(
                "`{shown}` contains `.` but decimal_comma is set: expected `,` as the decimal \
                 separator and no thousands separator"
            ));
        }
        cell.replace(',', ".")
    } else {
        cell.to_string()
    };
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("`{shown}` is not a finite number (NaN and infinities are not data)")),
        Err(_) if !decimal_comma && cell.contains(',') && cell.replace(',', ".").parse::<f64>().is_ok() => {
            Err(format!(
                "`{shown}` is not a number; if the file uses a decimal comma, load it with decimal_comma"
            ))
        }
        Err(_) => Err(format!("`{shown}` is not a number")),
    }
}

impl Table {
    /// Splits `bytes` into a checked header and data rows.
    ///
    /// # Errors
    /// [`Error::Csv`] for invalid UTF-8, an empty file, a header without data rows, a duplicate
    /// column, a ragged row, or a `,`-delimited file read with decimal_comma.
    pub fn read(path: &Path, bytes: &[u8], opts: &LoadOptions) -> Result<Self> {
        let err = |line: usize, column: usize, message: String| Error::Csv {
            path: path.to_path_buf(),
            line,
            column,
            message,
        };
        let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
        let text = std::str::from_utf8(bytes).map_err(|e| {
            err(
                line_of(bytes, e.valid_up_to()),
                0,
                "invalid UTF-8: expected a text file (save the CSV as UTF-8)".to_string(),
            )
        })?;
        let header_text = text
            .lines()
            .find(|l| !l.starts_with('#') && !l.trim().is_empty());
        let Some(header_text) = header_text else {
            return Err(err(
                line_of(bytes, bytes.len()),
                0,
                "no header: the file is empty or has only comments and blank lines; expected a \
                 header line such as `pressure [kPa],curvature [1/m]`"
                    .to_string(),
            ));
        };
        // Excel writes `sep=;` as the first line of a CSV saved for another locale: it sets the
        // delimiter and is not the header.
        let sep = excel_sep(header_text);
        let sep_line = sep.and_then(|_| {
            text.lines()
                .position(|l| !l.starts_with('#') && !l.trim().is_empty())
                .map(|i| i + 1)
        });
        let delimiter = match sep {
            Some(d) => d,
            None => sniff_delimiter(header_text),
        };
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .comment(Some(b'#'))
            .delimiter(delimiter)
            .trim(csv::Trim::All)
            .from_reader(bytes);

        let mut header: Option<(usize, Vec<HeaderCell>)> = None;
        let mut rows = Vec::new();
        let mut record = StringRecord::new();
        loop {
            let more = reader.read_record(&mut record).map_err(|e| {
                let line = e
                    .position()
                    .map_or(0, |p| usize::try_from(p.line()).unwrap_or(usize::MAX));
                err(line.max(1), 0, format!("unreadable CSV: {e}"))
            })?;
            if !more {
                break;
            }
            if record.iter().all(str::is_empty) {
                continue;
            }
            let line = match record.position() {
                Some(p) => {
                    let start = usize::try_from(p.byte()).unwrap_or(usize::MAX);
                    usize::try_from(p.line()).unwrap_or(usize::MAX) + skipped_lines(bytes, start)
                }
                None => 0,
            };
            if header.is_none() && Some(line) == sep_line {
                continue;
            }
            match &header {
                None => {
                    if opts.decimal_comma && delimiter == b',' {
                        return Err(err(
                            line,
                            0,
                            "decimal_comma is set but the header is `,`-delimited: a decimal-comma \
                             file must separate fields with `;` or tab"
                                .to_string(),
                        ));
                    }
                    header = Some((line, Self::header_cells(&record, line, &err)?));
                }
                Some((_, cells)) => {
                    if record.len() != cells.len() {
                        return Err(err(
                            line,
                            0,
                            format!(
                                "ragged row: found {} fields, expected {} (as in the header)",
                                record.len(),
                                cells.len()
                            ),
                        ));
                    }
                    rows.push(Row {
                        line,
                        cells: record.clone(),
                    });
                }
            }
        }
        let Some((header_line, header)) = header else {
            return Err(err(
                line_of(bytes, bytes.len()),
                0,
                "no header: the file has only comments and blank lines".to_string(),
            ));
        };
        if rows.is_empty() {
            return Err(err(
                header_line,
                0,
                "header only: expected at least one data row after the header".to_string(),
            ));
        }
        let comments = text
            .lines()
            .enumerate()
            .filter_map(|(i, l)| l.strip_prefix('#').map(|c| (i + 1, c.trim().to_string())))
            .collect();
        Ok(Table {
            path: path.to_path_buf(),
            decimal_comma: opts.decimal_comma,
            header_line,
            header,
            rows,
            comments,
        })
    }

    /// Splits the header record into cells and rejects duplicate names.
    fn header_cells(
        record: &StringRecord,
        line: usize,
        err: &impl Fn(usize, usize, String) -> Error,
    ) -> Result<Vec<HeaderCell>> {
        let mut cells: Vec<HeaderCell> = Vec::with_capacity(record.len());
        for (i, raw) in record.iter().enumerate() {
            let (name, unit) = split_header(raw);
            let key = name.to_lowercase();
            // Unnamed columns (a trailing delimiter from a spreadsheet) are extra columns, never
            // read, so several of them are no ambiguity.
            if !key.is_empty() {
                if let Some(j) = cells.iter().position(|c| c.key == key) {
                    return Err(err(
                        line,
                        i + 1,
                        format!(
                            "duplicate column `{}`: fields {} (`{}`) and {} (`{}`); expected \
                             each column once",
                            echo(&name),
                            j + 1,
                            echo(&cells[j].raw),
                            i + 1,
                            echo(raw)
                        ),
                    ));
                }
            }
            cells.push(HeaderCell {
                raw: raw.to_string(),
                key,
                unit,
            });
        }
        Ok(cells)
    }

    /// An [`Error::Csv`] in this table's file.
    pub fn err(&self, line: usize, column: usize, message: String) -> Error {
        Error::Csv {
            path: self.path.clone(),
            line,
            column,
            message,
        }
    }

    /// The header as found, for "missing column" messages.
    fn found_columns(&self) -> String {
        self.header
            .iter()
            .map(|c| format!("`{}`", echo(&c.raw)))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Finds `spec` in the header (case-insensitive) and checks its unit.
    ///
    /// # Errors
    /// [`Error::Csv`] at the header cell when the unit is missing, unknown, of the wrong
    /// dimension, or given for a column that takes none.
    pub fn find(&self, spec: ColSpec) -> Result<Option<Found>> {
        let Some(index) = self.header.iter().position(|c| c.key == spec.name) else {
            return Ok(None);
        };
        let cell = &self.header[index];
        let err = |message: String| self.err(self.header_line, index + 1, message);
        let name = spec.name;
        let unit = match (spec.kind, cell.unit.as_deref()) {
            (ColKind::Quantity(d), None) => {
                return Err(err(format!(
                    "column `{name}` has no unit: expected {} unit in brackets, e.g. `{name} [{}]` \
                     ({})",
                    d.with_article(),
                    d.si_symbol(),
                    d.symbols()
                )))
            }
            (ColKind::Quantity(d), Some(symbol)) => match parse_unit(symbol) {
                Some(u) if u.dimension == d => Some(u),
                Some(u) => {
                    return Err(err(format!(
                        "column `{name}`: unit `{}` is {}, expected {} ({})",
                        echo(symbol),
                        u.dimension.with_article(),
                        d.with_article(),
                        d.symbols()
                    )))
                }
                None => {
                    return Err(err(format!(
                        "column `{name}`: unknown unit `{}`, expected {} ({}){}",
                        echo(symbol),
                        d.with_article(),
                        d.symbols(),
                        did_you_mean(symbol, d)
                    )))
                }
            },
            (ColKind::Label | ColKind::Count, Some(symbol)) => {
                return Err(err(format!(
                    "column `{name}` takes no unit, found `[{}]`; expected just `{name}`",
                    echo(symbol)
                )))
            }
            (ColKind::Label | ColKind::Count, None) => None,
        };
        Ok(Some(Found { spec, index, unit }))
    }

    /// Like [`Table::find`] but the column must be there.
    ///
    /// # Errors
    /// As [`Table::find`], and [`Error::Csv`] at the header line listing the columns found when
    /// it is missing.
    pub fn require(&self, spec: ColSpec) -> Result<Found> {
        self.find(spec)?
            .ok_or_else(|| self.missing(&spec.expected()))
    }

    /// The error for a missing column described by `expected`.
    pub fn missing(&self, expected: &str) -> Error {
        self.err(
            self.header_line,
            0,
            format!(
                "missing column: expected {expected}; found columns {}",
                self.found_columns()
            ),
        )
    }

    /// The trimmed cell of `row` in column `f`.
    pub fn cell<'r>(&self, row: &'r Row, f: &Found) -> &'r str {
        // Every row has the header's width (checked in `read`), so the index is in range.
        row.cells.get(f.index).unwrap_or("")
    }

    /// The values of a numeric column in SI, one per row.
    ///
    /// # Errors
    /// [`Error::Csv`] at the cell for an empty, non-numeric or non-finite cell, and for a count
    /// that is not a positive integer.
    pub fn numbers(&self, f: &Found) -> Result<Vec<f64>> {
        self.values(
            f.index,
            f.spec.name,
            f.unit,
            matches!(f.spec.kind, ColKind::Count),
        )
    }

    /// The values of field `index` (named `name` in messages) in SI by `unit`, one per row;
    /// `count` requires positive integers.
    ///
    /// # Errors
    /// As [`Table::numbers`].
    pub fn values(
        &self,
        index: usize,
        name: &str,
        unit: Option<Unit>,
        count: bool,
    ) -> Result<Vec<f64>> {
        self.rows
            .iter()
            .map(|row| {
                let cell = row.cells.get(index).unwrap_or("");
                let here = |message: String| {
                    self.err(row.line, index + 1, format!("column `{name}`: {message}"))
                };
                let v = parse_number(cell, self.decimal_comma).map_err(here)?;
                if count && !(v >= 1.0 && v.fract() == 0.0) {
                    return Err(here(format!(
                        "`{}` is not a positive integer (the number of runs averaged)",
                        echo(cell)
                    )));
                }
                Ok(unit.map_or(v, |u| u.si(v)))
            })
            .collect()
    }

    /// Every header cell: 0-based field index, lower-case name, the cell as written and its unit
    /// symbol, for columns found by pattern rather than by name (a schedule's `p1`, `v2`).
    pub fn header(&self) -> impl Iterator<Item = (usize, &str, &str, Option<&str>)> {
        self.header
            .iter()
            .enumerate()
            .map(|(i, c)| (i, c.key.as_str(), c.raw.as_str(), c.unit.as_deref()))
    }

    /// The labels of a label column, one per row; all `""` when the column is absent.
    ///
    /// # Errors
    /// [`Error::Csv`] at an empty cell of a column that is there: a row without a label would
    /// silently form a trial of its own (or, in a com-track, break another trial's time order).
    pub fn labels(&self, f: Option<&Found>) -> Result<Vec<String>> {
        let Some(f) = f else {
            return Ok(vec![String::new(); self.rows.len()]);
        };
        self.rows
            .iter()
            .map(|row| match self.cell(row, f) {
                "" => Err(self.err(
                    row.line,
                    f.index + 1,
                    format!(
                        "column `{}`: empty cell, expected the row's trial label",
                        f.spec.name
                    ),
                )),
                label => Ok(label.to_string()),
            })
            .collect()
    }

    /// Checks every value of column `f` with `ok`.
    ///
    /// # Errors
    /// [`Error::Csv`] at the first cell that fails, echoing it and saying it is not `expected`.
    pub fn require_values(
        &self,
        f: &Found,
        values: &[f64],
        ok: impl Fn(f64) -> bool,
        expected: &str,
    ) -> Result<()> {
        match self.rows.iter().zip(values).find(|(_, v)| !ok(**v)) {
            Some((row, _)) => Err(self.err(
                row.line,
                f.index + 1,
                format!(
                    "column `{}`: `{}`: expected {expected}",
                    f.spec.name,
                    echo(self.cell(row, f))
                ),
            )),
            None => Ok(()),
        }
    }

    /// Warnings for rows that repeat an earlier row exactly (every cell as written), which a fit
    /// would count twice: a paste done twice more often than a real repeat. At most `max` are
    /// listed, then a count of the rest.
    pub fn duplicate_rows(&self, max: usize) -> Vec<String> {
        let mut first: std::collections::HashMap<Vec<&str>, usize> =
            std::collections::HashMap::new();
        let mut repeats: Vec<(usize, usize)> = Vec::new();
        for row in &self.rows {
            let key: Vec<&str> = row.cells.iter().collect();
            match first.get(&key) {
                Some(&line) => repeats.push((row.line, line)),
                None => {
                    first.insert(key, row.line);
                }
            }
        }
        let mut out: Vec<String> = repeats
            .iter()
            .take(max)
            .map(|(line, orig)| {
                format!(
                    "{}:{line}:0: row repeats line {orig} exactly; a fit counts it twice \
                     (delete it if it was pasted twice)",
                    self.path.display()
                )
            })
            .collect();
        if repeats.len() > max {
            out.push(format!(
                "{}: {} more rows repeat an earlier row exactly",
                self.path.display(),
                repeats.len() - max
            ));
        }
        out
    }

    /// The 1-based line of every data row.
    pub fn lines(&self) -> Vec<usize> {
        self.rows.iter().map(|r| r.line).collect()
    }

    /// The [`Column`] summary (unit as written, SI range) of a numeric column.
    pub fn column(&self, f: &Found, values: &[f64]) -> Column {
        let min = values.iter().copied().fold(f64::INFINITY, f64::min);
        let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Column {
            name: f.spec.name.to_string(),
            unit: self.header[f.index].unit.clone().unwrap_or_default(),
            min,
            max,
            si_unit: f.unit.map_or("", |u| u.dimension.si_symbol()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_parse_or_say_why() {
        assert_eq!(parse_number("1.5", false), Ok(1.5));
        assert_eq!(parse_number("-2e-3", false), Ok(-0.002));
        assert_eq!(parse_number("1,5", true), Ok(1.5));
        assert_eq!(parse_number("-0,25", true), Ok(-0.25));
        assert!(parse_number("1.5", true)
            .unwrap_err()
            .contains("decimal_comma"));
        assert!(parse_number("1,5", false)
            .unwrap_err()
            .contains("decimal_comma"));
        assert!(parse_number("abc", false).unwrap_err().contains("`abc`"));
        assert!(parse_number("", false).unwrap_err().contains("empty"));
        for bad in ["NaN", "nan", "inf", "-inf", "infinity", "1e999"] {
            assert!(
                parse_number(bad, false).unwrap_err().contains("finite"),
                "{bad}"
            );
        }
    }

    #[test]
    fn echoed_cells_are_cut_to_80_characters() {
        assert_eq!(echo("abc"), "abc");
        let long = "é".repeat(200);
        let e = echo(&long);
        assert_eq!(e.chars().count(), ECHO_MAX + 1);
        assert!(e.ends_with('…'));
        assert_eq!(echo(&"x".repeat(ECHO_MAX)), "x".repeat(ECHO_MAX));
        let msg = parse_number(&"z".repeat(500), false).unwrap_err();
        assert!(msg.len() < 120, "{msg}");
    }

    #[test]
    fn excel_sep_lines() {
        assert_eq!(excel_sep("sep=;"), Some(b';'));
        assert_eq!(excel_sep("sep=,\r"), Some(b','));
        assert_eq!(excel_sep("sep=\t"), Some(b'\t'));
        assert_eq!(excel_sep("sep=;;"), None);
        assert_eq!(excel_sep("separation [mm]"), None);
    }

    #[test]
    fn delimiter_comes_from_the_header() {
        assert_eq!(sniff_delimiter("a [s],b [m]"), b',');
        assert_eq!(sniff_delimiter("a [s];b [m]"), b';');
        assert_eq!(sniff_delimiter("a [s]\tb [m]"), b'\t');
    }

    #[test]
    fn skipped_lines_follow_the_csv_rules() {
        assert_eq!(skipped_lines(b"# a\n\n# b\r\n\r\nx,y\n", 0), 4);
        assert_eq!(skipped_lines(b"x,y\n", 0), 0);
        assert_eq!(skipped_lines(b"# only", 0), 0);
    }
}
