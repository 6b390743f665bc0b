//! Command schedules: what a lab's controller commanded each actuator, against time.
//!
//! A schedule is `t [s]` plus one column per actuator, named by a letter prefix and the
//! actuator's number, with a unit: `p1 [kPa]`, `p2 [kPa]` for pressures, `v1 [kV]` for voltages.
//! Between rows the controller either held the last command (valves, relays, a DAC updated at
//! the row times) or ramped linearly to the next (a proportional regulator tracking a
//! setpoint). The file says which in a directive comment, which is required whenever command
//! columns are present, because the two readings of the same rows give different motions:
//!
//! ```text
//! # interpolate: hold
//! t [s],p1 [kPa],p2 [kPa]
//! 0,30,0
//! 1.5,0,30
//! ```
//!
//! After the last row the last command holds. The same columns may ride along in a com-track
//! (the commands logged beside the filmed positions); the track's loader then attaches each
//! trial's commands to it, so a fit simulates each trial with what it was actually sent.
//!
//! Which columns a robot needs, and which interpolations its model can follow exactly, is the
//! robot's business ([`Commands::require`]); this module only reads and evaluates.

use std::fmt;
use std::path::{Path, PathBuf};

use super::table::{echo, Table, TIME};
use super::LoadOptions;
use crate::error::{Error, Result};
use crate::units::{parse_unit, Dimension};

/// How a schedule's commands run between its rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    /// Each row's command holds until the next row (a step at every row).
    Hold,
    /// The command ramps linearly from each row to the next.
    Linear,
}

impl fmt::Display for Interpolation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Interpolation::Hold => "hold",
            Interpolation::Linear => "linear",
        })
    }
}

/// One actuator's commands.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    /// The column's name, lower-case (`p1`).
    pub name: String,
    /// What its unit measures.
    pub dimension: Dimension,
    /// The unit as written (`kPa`), for messages and plots.
    pub unit: String,
    /// 1-based field of the column in its file.
    pub field: usize,
    /// The commands (SI), one per row.
    pub values: Vec<f64>,
}

/// A checked command schedule (SI).
#[derive(Debug, Clone, PartialEq)]
pub struct Commands {
    /// The file it came from.
    pub path: PathBuf,
    /// How commands run between rows.
    pub interpolation: Interpolation,
    /// The line of the `# interpolate:` directive.
    pub directive_line: usize,
    /// The header's line.
    pub header_line: usize,
    /// Row times (s), strictly increasing.
    pub t: Vec<f64>,
    /// 1-based file line of each row.
    pub lines: Vec<usize>,
    /// The actuators' commands, in header order.
    pub channels: Vec<Channel>,
}

/// Whether a column name is an actuator command's: a letter prefix and a number (`p1`, `v12`).
fn is_command_name(key: &str) -> bool {
    let digits = key.trim_start_matches(|c: char| c.is_ascii_lowercase());
    digits.len() < key.len() && !digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit())
}

/// The dimensions an actuator command may have.
const COMMAND_DIMENSIONS: [Dimension; 2] = [Dimension::Pressure, Dimension::Voltage];

/// The `# interpolate: …` directive of `table`, if any.
///
/// # Errors
/// [`Error::Csv`] at the directive for a value other than `hold` or `linear`, or a second one.
fn directive(table: &Table) -> Result<Option<(Interpolation, usize)>> {
    let mut found: Option<(Interpolation, usize)> = None;
    for (line, text) in &table.comments {
        let Some((key, value)) = text.split_once(':') else {
            continue;
        };
        if !key.trim().eq_ignore_ascii_case("interpolate") {
            continue;
        }
        let how = match value.trim().to_lowercase().as_str() {
            "hold" => Interpolation::Hold,
            "linear" => Interpolation::Linear,
            other => {
                return Err(table.err(
                    *line,
                    0,
                    format!(
                        "`# interpolate: {}`: expected `hold` (each command holds until the \
                         next row) or `linear` (ramps from row to row)",
                        echo(other)
                    ),
                ))
            }
        };
        if let Some((_, first)) = found {
            return Err(table.err(
                *line,
                0,
                format!("a second `# interpolate:` directive (the first is at line {first})"),
            ));
        }
        found = Some((how, *line));
    }
    Ok(found)
}

/// The command columns of `table`: every column named like `p1` whose unit is a pressure or a
/// voltage. With `all`, every column not in `other` must be one (a schedule file); otherwise
/// other columns are left alone (a com-track's extra columns).
///
/// # Errors
/// [`Error::Csv`] at the header cell for a command column without a unit or with a unit of
/// another dimension, or (with `all`) a column that is not a command.
pub(crate) fn channels(table: &Table, other: &[&str], all: bool) -> Result<Vec<Channel>> {
    let mut out = Vec::new();
    let hint = "a command column is named by a letter and the actuator's number, with a \
                pressure or voltage unit: `p1 [kPa]`, `v1 [kV]`";
    for (index, key, raw, unit) in table.header() {
        if key.is_empty() || other.contains(&key) {
            continue;
        }
        let at = |message: String| table.err(table.header_line, index + 1, message);
        let unit = unit.and_then(|u| parse_unit(u).map(|p| (u, p)));
        let command = is_command_name(key);
        match (command, unit) {
            (true, Some((symbol, u))) if COMMAND_DIMENSIONS.contains(&u.dimension) => {
                out.push(Channel {
                    name: key.to_string(),
                    dimension: u.dimension,
                    unit: symbol.to_string(),
                    field: index + 1,
                    values: table.values(index, key, Some(u), false)?,
                });
            }
            _ if !all => {}
            (true, None) => {
                return Err(at(format!(
                    "command column `{}` has no known unit: {hint}",
                    echo(raw)
                )))
            }
            (true, Some((symbol, u))) => {
                return Err(at(format!(
                    "command column `{}`: unit `{}` is {}, expected a pressure or a voltage",
                    echo(raw),
                    echo(symbol),
                    u.dimension.with_article()
                )))
            }
            (false, _) => {
                return Err(at(format!(
                    "unexpected column `{}`: a schedule holds `t [s]` and the commands; {hint}",
                    echo(raw)
                )))
            }
        }
    }
    Ok(out)
}

impl Commands {
    /// Reads a schedule file (module doc): `t` and at least one command column, times strictly
    /// increasing from 0, and the `# interpolate:` directive.
    ///
    /// # Errors
    /// [`Error::Io`] when it cannot be read; [`Error::Csv`] naming the line and field for
    /// anything wrong in it.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
        let table = Table::read(path, &bytes, &LoadOptions::default())?;
        let tf = table.require(TIME)?;
        let t = table.numbers(&tf)?;
        let channels = channels(&table, &["t"], true)?;
        if channels.is_empty() {
            return Err(table.missing(
                "`t [s]` and one command column per actuator, e.g. `p1 [kPa]` or `v1 [kV]`",
            ));
        }
        let lines = table.lines();
        if t[0] != 0.0 {
            return Err(table.err(
                lines[0],
                tf.index + 1,
                format!(
                    "the first row is at t = {} s: a schedule starts at t = 0, the start of the \
                     run (shift its times)",
                    t[0]
                ),
            ));
        }
        for i in 1..t.len() {
            if t[i] <= t[i - 1] {
                return Err(table.err(
                    lines[i],
                    tf.index + 1,
                    format!(
                        "time not strictly increasing: t = {} s here is not after t = {} s at \
                         line {}",
                        t[i],
                        t[i - 1],
                        lines[i - 1]
                    ),
                ));
            }
        }
        Self::assemble(&table, t, lines, channels)
    }

    /// A schedule from checked rows of `table`, with its directive.
    ///
    /// # Errors
    /// [`Error::Csv`] at the header when the directive is missing, or at a bad directive.
    pub(crate) fn assemble(
        table: &Table,
        t: Vec<f64>,
        lines: Vec<usize>,
        channels: Vec<Channel>,
    ) -> Result<Self> {
        let Some((interpolation, directive_line)) = directive(table)? else {
            return Err(table.err(
                table.header_line,
                0,
                "command columns need a line `# interpolate: hold` (each command holds until \
                 the next row) or `# interpolate: linear` (ramps from row to row) before the \
                 header: the two give different motions"
                    .to_string(),
            ));
        };
        Ok(Commands {
            path: table.path.clone(),
            interpolation,
            directive_line,
            header_line: table.header_line,
            t,
            lines,
            channels,
        })
    }

    /// The rows `rows` (indices into this schedule) as a schedule of their own, times shifted
    /// to start at 0: one trial's commands from a com-track.
    pub(crate) fn subset(&self, rows: &[usize]) -> Self {
        let t0 = rows.first().map_or(0.0, |&i| self.t[i]);
        Commands {
            t: rows.iter().map(|&i| self.t[i] - t0).collect(),
            lines: rows.iter().map(|&i| self.lines[i]).collect(),
            channels: self
                .channels
                .iter()
                .map(|c| Channel {
                    values: rows.iter().map(|&i| c.values[i]).collect(),
                    ..c.clone()
                })
                .collect(),
            ..self.clone()
        }
    }

    /// The time of the last row (s).
    pub fn end(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    /// The commands the robot `robot` takes, in the order of `wanted` (name, dimension): every
    /// one must be there, no other may be (a command for an actuator the robot does not have
    /// would silently be ignored), and the file's interpolation must be one `supported` (with
    /// `why` saying why others are not).
    ///
    /// # Errors
    /// [`Error::Csv`] naming the header field or the directive line.
    pub fn require(
        &self,
        robot: &str,
        wanted: &[(String, Dimension)],
        supported: &[Interpolation],
        why: &str,
    ) -> Result<Vec<&Channel>> {
        let err = |line: usize, field: usize, message: String| Error::Csv {
            path: self.path.clone(),
            line,
            column: field,
            message,
        };
        let names: Vec<&str> = wanted.iter().map(|(n, _)| n.as_str()).collect();
        let expected = format!(
            "the {robot} takes {} ({})",
            names.join(", "),
            wanted
                .first()
                .map_or("–".to_string(), |(_, d)| d.with_article())
        );
        if !supported.contains(&self.interpolation) {
            return Err(err(
                self.directive_line,
                0,
                format!(
                    "`# interpolate: {}`: the {robot} follows only {}: {why}",
                    self.interpolation,
                    supported
                        .iter()
                        .map(|i| format!("`{i}`"))
                        .collect::<Vec<_>>()
                        .join(" or ")
                ),
            ));
        }
        if let Some(extra) = self
            .channels
            .iter()
            .find(|c| !names.contains(&c.name.as_str()))
        {
            return Err(err(
                self.header_line,
                extra.field,
                format!("column `{}` commands no actuator: {expected}", extra.name),
            ));
        }
        wanted
            .iter()
            .map(|(name, dim)| {
                let c = self
                    .channels
                    .iter()
                    .find(|c| &c.name == name)
                    .ok_or_else(|| {
                        err(
                            self.header_line,
                            0,
                            format!("missing command column `{name}`: {expected}"),
                        )
                    })?;
                if c.dimension != *dim {
                    return Err(err(
                        self.header_line,
                        c.field,
                        format!(
                            "column `{name} [{}]` is {}: expected {}",
                            c.unit,
                            c.dimension.with_article(),
                            dim.with_article()
                        ),
                    ));
                }
                Ok(c)
            })
            .collect()
    }

    /// The interval of row times holding `t`: the index `i` of the last row at or before `t`
    /// (0 before the first).
    fn row_at(&self, t: f64) -> usize {
        self.t.partition_point(|&ti| ti <= t).saturating_sub(1)
    }

    /// Channel `c`'s command at time `t` (SI) and its rate there (SI per second): the row's
    /// value and 0 when holding; on a linear ramp the interpolated value and the ramp's slope.
    /// Before the first row and after the last the end values hold.
    pub fn at(&self, c: &Channel, t: f64) -> (f64, f64) {
        let i = self.row_at(t);
        let v = &c.values;
        if self.interpolation == Interpolation::Hold || i + 1 >= v.len() || t < self.t[0] {
            return (v[i], 0.0);
        }
        let slope = (v[i + 1] - v[i]) / (self.t[i + 1] - self.t[i]);
        (v[i] + slope * (t - self.t[i]), slope)
    }

    /// The times in (0, `end`) where channel `c`'s command changes form: every row time, and on
    /// linear ramps the times it crosses zero (where a two-chamber actuator hands over).
    pub fn breaks(&self, c: &Channel, end: f64) -> Vec<f64> {
        let mut out: Vec<f64> = self
            .t
            .iter()
            .copied()
            .filter(|&t| t > 0.0 && t < end)
            .collect();
        if self.interpolation == Interpolation::Linear {
            for i in 0..self.t.len().saturating_sub(1) {
                let (a, b) = (c.values[i], c.values[i + 1]);
                if a * b < 0.0 {
                    let t = self.t[i] + (self.t[i + 1] - self.t[i]) * a / (a - b);
                    if t > 0.0 && t < end {
                        out.push(t);
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(text: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("schedule.csv");
        std::fs::write(&p, text).unwrap();
        (dir, p)
    }

    fn read(text: &str) -> Result<Commands> {
        let (_d, p) = write(text);
        Commands::read(&p)
    }

    fn csv_at(e: &Error) -> (usize, usize, String) {
        match e {
            Error::Csv {
                line,
                column,
                message,
                ..
            } => (*line, *column, message.clone()),
            other => panic!("not a CSV error: {other}"),
        }
    }

    #[test]
    fn hold_and_linear_evaluate_as_written() {
        let hold = read("# interpolate: hold\nt [s],p1 [kPa],p2 [psi]\n0,10,0\n2,-20,1\n").unwrap();
        assert_eq!(hold.interpolation, Interpolation::Hold);
        assert_eq!(hold.directive_line, 1);
        let (p1, p2) = (&hold.channels[0], &hold.channels[1]);
        assert_eq!(
            (p1.name.as_str(), p1.unit.as_str(), p1.field),
            ("p1", "kPa", 2)
        );
        assert_eq!(hold.at(p1, 1.999), (10e3, 0.0));
        assert_eq!(hold.at(p1, 2.0), (-20e3, 0.0));
        assert_eq!(hold.at(p1, 50.0), (-20e3, 0.0));
        assert!((hold.at(p2, 3.0).0 - 6894.757).abs() < 1e-3);
        assert_eq!(hold.breaks(p1, 10.0), vec![2.0]);
        let lin = read("#interpolate:LINEAR\nt [ms];p1 [kPa]\n0;10\n2000;-30\n").unwrap();
        let c = &lin.channels[0];
        let (v, s) = lin.at(c, 1.0);
        assert!(
            (v + 10e3).abs() < 1e-9 && (s + 20e3).abs() < 1e-9,
            "{v} {s}"
        );
        assert_eq!(lin.at(c, 3.0), (-30e3, 0.0));
        // The ramp crosses zero a quarter of the way along.
        assert_eq!(lin.breaks(c, 10.0), vec![2.0, 0.5]);
        assert_eq!(lin.breaks(c, 1.0), vec![0.5]);
    }

    #[test]
    fn defects_name_line_and_field() {
        let no_directive = read("t [s],p1 [kPa]\n0,1\n").unwrap_err();
        let (line, _, msg) = csv_at(&no_directive);
        assert_eq!(line, 1);
        assert!(msg.contains("# interpolate: hold"), "{msg}");
        let bad = read("# interpolate: cubic\nt [s],p1 [kPa]\n0,1\n").unwrap_err();
        assert!(csv_at(&bad).2.contains("interpolate: cubic`"), "{bad}");
        let twice = read("# interpolate: hold\n# interpolate: linear\nt [s],p1 [kPa]\n0,1\n");
        assert_eq!(csv_at(&twice.unwrap_err()).0, 2);
        let late = read("# interpolate: hold\nt [s],p1 [kPa]\n0.5,1\n").unwrap_err();
        assert_eq!(csv_at(&late).0, 3);
        let back = read("# interpolate: hold\nt [s],p1 [kPa]\n0,1\n2,1\n1,1\n").unwrap_err();
        let (line, field, msg) = csv_at(&back);
        assert_eq!((line, field), (5, 1), "{msg}");
        let stray = read("# interpolate: hold\nt [s],p1 [kPa],note\n0,1,a\n").unwrap_err();
        let (line, field, msg) = csv_at(&stray);
        assert_eq!((line, field), (2, 3));
        assert!(msg.contains("unexpected column `note`"), "{msg}");
        let unit = read("# interpolate: hold\nt [s],p1 [mm]\n0,1\n").unwrap_err();
        assert!(csv_at(&unit).2.contains("a length"), "{unit}");
        let none = read("# interpolate: hold\nt [s]\n0\n").unwrap_err();
        assert!(csv_at(&none).2.contains("command column"), "{none}");
        let cell = read("# interpolate: hold\nt [s],p1 [kPa]\n0,x\n").unwrap_err();
        let (line, field, _) = csv_at(&cell);
        assert_eq!((line, field), (3, 2));
    }

    #[test]
    fn require_checks_names_dimensions_and_interpolation() {
        let c = read("# interpolate: linear\nt [s],p1 [kPa],p2 [kPa]\n0,1,2\n1,3,4\n").unwrap();
        let p = |n: &str| (n.to_string(), Dimension::Pressure);
        let both = [Interpolation::Hold, Interpolation::Linear];
        let got = c.require("snake", &[p("p2"), p("p1")], &both, "").unwrap();
        assert_eq!(got[0].name, "p2");
        let missing = c.require("snake", &[p("p1"), p("p2"), p("p3")], &both, "");
        assert!(csv_at(&missing.unwrap_err())
            .2
            .contains("missing command column `p3`"));
        let extra = c.require("snake", &[p("p1")], &both, "").unwrap_err();
        assert_eq!(csv_at(&extra).1, 3);
        let volts = [
            ("p1".to_string(), Dimension::Voltage),
            ("p2".to_string(), Dimension::Voltage),
        ];
        assert!(csv_at(&c.require("x", &volts, &both, "").unwrap_err())
            .2
            .contains("a voltage"));
        let hold = c.require(
            "inchworm",
            &[p("p1"), p("p2")],
            &[Interpolation::Hold],
            "because",
        );
        let (line, _, msg) = csv_at(&hold.unwrap_err());
        assert_eq!(line, 1);
        assert!(msg.contains("`hold`") && msg.contains("because"), "{msg}");
    }

    #[test]
    fn command_names() {
        for ok in ["p1", "v12", "pa3"] {
            assert!(is_command_name(ok), "{ok}");
        }
        for no in ["p", "1", "x_1", "p1a", "t", ""] {
            assert!(!is_command_name(no), "{no}");
        }
    }
}
