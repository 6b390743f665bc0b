//! Pressure schedules for the three edges of the rolling robot.
//!
//! A schedule is a sequence of phases. Each phase has a duration and a target pressure per edge;
//! during the phase every edge moves from the previous phase's target (0 before the first
//! phase) to its own target along a ramp, and holds it once the ramp is over. After the last
//! phase the last targets are held; before t = 0 all pressures are 0.
//!
//! Ramps: a C¹ cosine `w(u) = (1 − cos πu)/2` (the default: zero slope at both ends, so the
//! shape velocity the rolling stage sees is continuous) or linear `w(u) = u`, with
//! `u = (t − t_start)/T_ramp` clipped to [0, 1]. `T_ramp` is the whole phase by default, or a
//! given ramp time (capped at the phase's duration). Cosine ramps over each whole phase
//! reproduce the paper's level stride; 0.3-s ramps tip the robot early (docs/models.md §3.3).
//!
//! # File formats (`--schedule FILE`)
//! A command schedule shared with the other robots ([`crate::data::Commands`]: `t [s]`, `p1`,
//! `p2`, `p3` pressures, `# interpolate: linear`) is read as phases that ramp linearly from row
//! to row ([`Schedule::from_commands`]). The rolling robot's own phase format:
//!
//! Comma-separated text, one phase per line, after one header line. `#` starts a comment line;
//! blank lines are ignored.
//!
//! ```text
//! # paper §4.2 schedule
//! duration [s], p1 [MPa], p2 [MPa], p3 [MPa], ramp, ramp_time [s]
//! 1, 0.06, 0,   0, cosine,
//! 1, 0.06, 0.2, 0, linear, 0.3
//! ```
//!
//! Columns are found by name (case-insensitive, any order): `duration` (time: s, ms), `p1`, `p2`,
//! `p3` (pressure: Pa, kPa, MPa, bar, psi), optional `ramp` (`cosine` or `linear`, empty =
//! cosine) and optional `ramp_time` (time, empty = the whole phase). Units in brackets are
//! required on the numeric columns. Every error is an [`Error::Csv`] naming the file, line and
//! column. The file is split by hand, not with the `csv` crate: the format has no quoting, and
//! splitting lines directly keeps every line number exact.

use std::path::Path;

use crate::data::{Commands, Interpolation};
use crate::error::{Error, Result};
use crate::units::{parse_unit, split_header, Dimension};

/// Default upper pressure limit (Pa): the actuators' 0.2 MPa rating.
pub const DEFAULT_LIMIT: f64 = 0.2e6;

/// How a phase moves from the previous targets to its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RampShape {
    /// `w(u) = (1 − cos πu)/2`: C¹, zero slope at both ends.
    #[default]
    Cosine,
    /// `w(u) = u`.
    Linear,
}

/// A ramp: its shape and its time (s); `None` ramps over the whole phase.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ramp {
    /// Shape of the ramp.
    pub shape: RampShape,
    /// Ramp time (s), capped at the phase duration; `None` = the whole phase.
    pub time: Option<f64>,
}

/// One phase of a schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phase {
    /// Duration (s), > 0.
    pub duration: f64,
    /// Target pressure of edges 1, 2, 3 (Pa).
    pub targets: [f64; 3],
    /// How the pressures move to the targets.
    pub ramp: Ramp,
}

impl Phase {
    /// A phase with the default ramp (cosine over the whole phase).
    pub fn new(duration: f64, targets: [f64; 3]) -> Self {
        Phase {
            duration,
            targets,
            ramp: Ramp::default(),
        }
    }
}

/// A checked sequence of phases.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    phases: Vec<Phase>,
}

impl Schedule {
    /// A schedule whose pressures must lie in [0, [`DEFAULT_LIMIT`]].
    ///
    /// # Errors
    /// As [`Schedule::with_limit`].
    pub fn new(phases: Vec<Phase>) -> Result<Self> {
        Self::with_limit(phases, DEFAULT_LIMIT)
    }

    /// A schedule whose pressures must lie in [0, `limit`] (Pa).
    ///
    /// # Errors
    /// [`Error::Invalid`] for no phases, a duration that is not finite and > 0, a target outside
    /// [0, limit], a ramp time that is not finite and > 0, or a limit that is not finite and > 0.
    pub fn with_limit(phases: Vec<Phase>, limit: f64) -> Result<Self> {
        if !(limit.is_finite() && limit > 0.0) {
            return Err(Error::Invalid(format!(
                "schedule: pressure limit must be finite and > 0 Pa, got {limit}"
            )));
        }
        if phases.is_empty() {
            return Err(Error::Invalid("schedule: no phases".to_string()));
        }
        for (k, ph) in phases.iter().enumerate() {
            check_phase(ph, limit)
                .map_err(|m| Error::Invalid(format!("schedule phase {}: {m}", k + 1)))?;
        }
        Ok(Schedule { phases })
    }

    /// The paper's schedule (§4.2, Fig. 9; docs/models.md §3.3), cosine ramps over each whole 1-s
    /// phase: 0–1 s edge 1 → 0.06 MPa; 1–2 s edge 2 → 0.2 MPa; 2–3 s hold; 3–4 s release edge 2;
    /// 4–5 s release edge 1.
    pub fn paper() -> Self {
        let (a, b) = (0.06e6, 0.2e6);
        Schedule {
            phases: vec![
                Phase::new(1.0, [a, 0.0, 0.0]),
                Phase::new(1.0, [a, b, 0.0]),
                Phase::new(1.0, [a, b, 0.0]),
                Phase::new(1.0, [a, 0.0, 0.0]),
                Phase::new(1.0, [0.0, 0.0, 0.0]),
            ],
        }
    }

    /// The phases, in order.
    pub fn phases(&self) -> &[Phase] {
        &self.phases
    }

    /// Total duration (s).
    pub fn duration(&self) -> f64 {
        self.phases.iter().map(|p| p.duration).sum()
    }

    /// The start time of every phase and the end of the last (s): `phases().len() + 1` values.
    pub fn boundaries(&self) -> Vec<f64> {
        let mut t = vec![0.0];
        let mut acc = 0.0;
        for p in &self.phases {
            acc += p.duration;
            t.push(acc);
        }
        t
    }

    /// Edge pressures at time `t` (Pa): 0 before 0, the last targets after the end.
    pub fn pressures(&self, t: f64) -> [f64; 3] {
        let (k, w) = self.phase_at(t);
        let from = self.start_of(k);
        let to = self.phases[k].targets;
        [0, 1, 2].map(|i| from[i] + (to[i] - from[i]) * w)
    }

    /// The phase at time `t` (s) and how far its ramp has gone, `w ∈ [0, 1]`: the pressures are
    /// `start + (targets − start)·w` with `start` = [`Schedule::start_of`]. Before 0 the first
    /// phase at w = 0; after the end the last at w = 1. Each phase moves the pressures along one
    /// straight segment, so the quasi-static shape depends on w alone, not on the ramp's timing.
    pub fn phase_at(&self, t: f64) -> (usize, f64) {
        if t.is_nan() || t <= 0.0 {
            return (0, 0.0);
        }
        let mut t0 = 0.0;
        for (k, ph) in self.phases.iter().enumerate() {
            if t < t0 + ph.duration {
                let ramp_time = ph.ramp.time.map_or(ph.duration, |r| r.min(ph.duration));
                let u = ((t - t0) / ramp_time).clamp(0.0, 1.0);
                let w = match ph.ramp.shape {
                    RampShape::Cosine => 0.5 * (1.0 - (std::f64::consts::PI * u).cos()),
                    RampShape::Linear => u,
                };
                return (k, w);
            }
            t0 += ph.duration;
        }
        (self.phases.len() - 1, 1.0)
    }

    /// The pressures phase `k` starts from (Pa): the previous phase's targets, 0 for the first.
    pub fn start_of(&self, k: usize) -> [f64; 3] {
        if k == 0 {
            [0.0; 3]
        } else {
            self.phases[k - 1].targets
        }
    }

    /// Reads a schedule file (format in the module doc), pressures limited to [`DEFAULT_LIMIT`].
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be read; [`Error::Csv`] with file, line and column for
    /// any defect in it.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, &e))?;
        // A `t` column marks the command-schedule format shared by every robot.
        let header = text
            .lines()
            .find(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let timed = header.is_some_and(|h| {
            h.split([',', ';', '\t'])
                .any(|c| split_header(c).0.eq_ignore_ascii_case("t"))
        });
        if timed {
            return Self::from_commands(&Commands::read(path)?);
        }
        Self::parse(path, &text, DEFAULT_LIMIT)
    }

    /// The schedule of a command schedule (`t [s]`, `p1`–`p3` pressures, `# interpolate:
    /// linear`): each row after the first ends a phase that ramps linearly from the previous
    /// row's pressures to its own. The first row must be at 0 on every edge (the robot starts
    /// unpressurised), and held steps are refused: a step of pressure would move the
    /// quasi-static shape in no time, which the rolling stage cannot follow.
    ///
    /// # Errors
    /// [`Error::Csv`] naming the line and field for missing or extra columns, a hold
    /// directive, a first row that is not 0, a pressure outside [0, [`DEFAULT_LIMIT`]] or a
    /// schedule of one row.
    pub fn from_commands(c: &Commands) -> Result<Self> {
        let wanted: Vec<(String, Dimension)> = (1..=3)
            .map(|k| (format!("p{k}"), Dimension::Pressure))
            .collect();
        let edges = c.require(
            "rolling robot",
            &wanted,
            &[Interpolation::Linear],
            "a held step of pressure would move its quasi-static shape in no time, which the \
             rolling stage cannot follow; write the ramps as rows",
        )?;
        let err = |line: usize, field: usize, message: String| Error::Csv {
            path: c.path.clone(),
            line,
            column: field,
            message,
        };
        if c.t.len() < 2 {
            return Err(err(
                c.lines[0],
                0,
                "one row: a rolling schedule needs a second row to ramp to".to_string(),
            ));
        }
        for e in &edges {
            if e.values[0] != 0.0 {
                return Err(err(
                    c.lines[0],
                    e.field,
                    format!(
                        "`{}` starts at {} Pa: the rolling robot starts unpressurised, so the \
                         first row must be 0 on every edge (ramp up in the next rows)",
                        e.name, e.values[0]
                    ),
                ));
            }
            if let Some(i) = e
                .values
                .iter()
                .position(|v| !(0.0..=DEFAULT_LIMIT).contains(v))
            {
                return Err(err(
                    c.lines[i],
                    e.field,
                    format!(
                        "`{}` = {} MPa: expected 0 to {} MPa (the actuators' rating)",
                        e.name,
                        e.values[i] / 1e6,
                        DEFAULT_LIMIT / 1e6
                    ),
                ));
            }
        }
        let phases = (1..c.t.len())
            .map(|i| Phase {
                duration: c.t[i] - c.t[i - 1],
                targets: [0, 1, 2].map(|k| edges[k].values[i]),
                ramp: Ramp {
                    shape: RampShape::Linear,
                    time: None,
                },
            })
            .collect();
        Self::new(phases)
    }

    /// Parses schedule text read from `path` (used in error messages), pressures limited to
    /// [0, `limit`] Pa.
    ///
    /// # Errors
    /// [`Error::Csv`] with file, line and column for any defect; [`Error::Invalid`] for a bad
    /// `limit`.
    pub fn parse(path: &Path, text: &str, limit: f64) -> Result<Self> {
        let err = |line: usize, column: usize, message: String| Error::Csv {
            path: path.to_path_buf(),
            line,
            column,
            message,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(k, l)| (k + 1, l))
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let (header_line, header) = lines
            .next()
            .ok_or_else(|| err(1, 0, "empty schedule: expected a header line".to_string()))?;
        let cols = Columns::from_header(header)
            .map_err(|(column, message)| err(header_line, column, message))?;
        let mut phases = Vec::new();
        for (line, row) in lines {
            let ph = cols
                .phase(row, limit)
                .map_err(|(column, message)| err(line, column, message))?;
            phases.push(ph);
        }
        if phases.is_empty() {
            return Err(err(
                header_line,
                0,
                "no phases after the header".to_string(),
            ));
        }
        Self::with_limit(phases, limit)
    }
}

fn check_phase(ph: &Phase, limit: f64) -> std::result::Result<(), String> {
    if !(ph.duration.is_finite() && ph.duration > 0.0) {
        return Err(format!(
            "duration must be finite and > 0 s, got {}",
            ph.duration
        ));
    }
    for (i, &p) in ph.targets.iter().enumerate() {
        if !(p >= 0.0 && p <= limit) {
            return Err(format!(
                "pressure of edge {} = {} MPa is outside [0, {}] MPa",
                i + 1,
                p / 1e6,
                limit / 1e6
            ));
        }
    }
    if let Some(r) = ph.ramp.time {
        if !(r.is_finite() && r > 0.0) {
            return Err(format!("ramp time must be finite and > 0 s, got {r}"));
        }
    }
    Ok(())
}

/// A numeric column: its 0-based field index and its factor to SI.
#[derive(Debug, Clone, Copy)]
struct NumCol {
    index: usize,
    to_si: f64,
}

/// Where the columns of a schedule file are.
struct Columns {
    width: usize,
    duration: NumCol,
    pressure: [NumCol; 3],
    ramp: Option<usize>,
    ramp_time: Option<NumCol>,
}

/// An error inside a line: (1-based column, message).
type CellError = (usize, String);

impl Columns {
    fn from_header(header: &str) -> std::result::Result<Self, CellError> {
        let cells: Vec<(String, Option<String>)> = header.split(',').map(split_header).collect();
        let find = |name: &str| -> std::result::Result<Option<usize>, CellError> {
            let mut hits = cells
                .iter()
                .enumerate()
                .filter(|(_, (n, _))| n.eq_ignore_ascii_case(name))
                .map(|(k, _)| k);
            let first = hits.next();
            if let Some(second) = hits.next() {
                return Err((second + 1, format!("column `{name}` appears twice")));
            }
            Ok(first)
        };
        let numeric = |name: &str, dim: Dimension, required: bool| {
            let Some(index) = find(name)? else {
                return if required {
                    Err((
                        0,
                        format!("missing column `{name}` (header: `{}`)", header.trim()),
                    ))
                } else {
                    Ok(None)
                };
            };
            let unit = cells[index].1.as_deref().ok_or_else(|| {
                (
                    index + 1,
                    format!(
                        "column `{name}` needs a unit in brackets, e.g. `{name} [{}]`",
                        dim.si_symbol()
                    ),
                )
            })?;
            match parse_unit(unit) {
                Some(u) if u.dimension == dim => Ok(Some(NumCol {
                    index,
                    to_si: u.to_si,
                })),
                _ => Err((
                    index + 1,
                    format!(
                        "column `{name}`: unit `{unit}` is not {} (expected one of {})",
                        dim.with_article(),
                        dim.symbols()
                    ),
                )),
            }
        };
        let required = |name: &str, dim| {
            numeric(name, dim, true)?.ok_or_else(|| (0, format!("missing column `{name}`")))
        };
        Ok(Columns {
            width: cells.len(),
            duration: required("duration", Dimension::Time)?,
            pressure: [
                required("p1", Dimension::Pressure)?,
                required("p2", Dimension::Pressure)?,
                required("p3", Dimension::Pressure)?,
            ],
            ramp: find("ramp")?,
            ramp_time: numeric("ramp_time", Dimension::Time, false)?,
        })
    }

    fn phase(&self, row: &str, limit: f64) -> std::result::Result<Phase, CellError> {
        let fields: Vec<&str> = row.split(',').map(str::trim).collect();
        if fields.len() != self.width {
            return Err((
                0,
                format!(
                    "expected {} fields like the header, found {}",
                    self.width,
                    fields.len()
                ),
            ));
        }
        let number = |c: NumCol, what: &str| -> std::result::Result<f64, CellError> {
            let cell = fields.get(c.index).copied().unwrap_or("");
            cell.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .map(|v| v * c.to_si)
                .ok_or_else(|| {
                    (
                        c.index + 1,
                        format!("{what}: expected a number, found `{cell}`"),
                    )
                })
        };
        let duration = number(self.duration, "duration")?;
        if duration <= 0.0 {
            return Err((
                self.duration.index + 1,
                format!("duration must be > 0 s, got {duration}"),
            ));
        }
        let mut targets = [0.0; 3];
        for (i, c) in self.pressure.iter().enumerate() {
            let p = number(*c, &format!("p{}", i + 1))?;
            if !(p >= 0.0 && p <= limit) {
                return Err((
                    c.index + 1,
                    format!(
                        "p{} = {} MPa is outside [0, {}] MPa",
                        i + 1,
                        p / 1e6,
                        limit / 1e6
                    ),
                ));
            }
            targets[i] = p;
        }
        let shape = match self.ramp.map(|k| fields.get(k).copied().unwrap_or("")) {
            None | Some("") => RampShape::Cosine,
            Some(s) if s.eq_ignore_ascii_case("cosine") => RampShape::Cosine,
            Some(s) if s.eq_ignore_ascii_case("linear") => RampShape::Linear,
            Some(s) => {
                let col = self.ramp.map_or(0, |k| k + 1);
                return Err((
                    col,
                    format!("ramp: expected `cosine` or `linear`, found `{s}`"),
                ));
            }
        };
        let time = match self.ramp_time {
            Some(c) if fields.get(c.index).is_some_and(|s| !s.is_empty()) => {
                let r = number(c, "ramp_time")?;
                if r <= 0.0 {
                    return Err((c.index + 1, format!("ramp_time must be > 0 s, got {r}")));
                }
                Some(r)
            }
            _ => None,
        };
        Ok(Phase {
            duration,
            targets,
            ramp: Ramp { shape, time },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_schedule_values() {
        let s = Schedule::paper();
        assert_eq!(s.duration(), 5.0);
        assert_eq!(s.pressures(-1.0), [0.0; 3]);
        assert_eq!(s.pressures(0.0), [0.0; 3]);
        // Cosine ramp at mid-phase is exactly half-way; at a quarter (1 − cos(π/4))/2.
        let p = s.pressures(0.5);
        assert!((p[0] - 0.03e6).abs() < 1e-9 && p[1] == 0.0 && p[2] == 0.0);
        let q = (1.0 - (std::f64::consts::PI / 4.0).cos()) / 2.0;
        assert!((s.pressures(1.25)[1] - 0.2e6 * q).abs() < 1e-9);
        assert!((s.pressures(1.25)[0] - 0.06e6).abs() < 1e-9);
        let hold = s.pressures(2.5);
        assert!((hold[0] - 0.06e6).abs() < 1e-9 && (hold[1] - 0.2e6).abs() < 1e-9);
        assert!((s.pressures(3.5)[1] - 0.1e6).abs() < 1e-9);
        assert!((s.pressures(4.5)[0] - 0.03e6).abs() < 1e-9);
        assert_eq!(s.pressures(5.0), [0.0; 3]);
        assert_eq!(s.pressures(9.0), [0.0; 3]);
        assert_eq!(s.boundaries(), vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
    }

    #[test]
    fn cosine_ramp_is_c1_at_phase_boundaries() {
        let s = Schedule::paper();
        let h = 1e-6;
        for &t in &[1.0, 2.0, 3.0, 4.0] {
            for i in 0..3 {
                let left = (s.pressures(t)[i] - s.pressures(t - h)[i]) / h;
                let right = (s.pressures(t + h)[i] - s.pressures(t)[i]) / h;
                // Slopes near the ends are O(h)·π²/2·ΔP: 0.2 MPa gives ~1 Pa/s here.
                assert!(
                    left.abs() < 2.0 && right.abs() < 2.0,
                    "t = {t}, edge {i}: {left} {right}"
                );
            }
        }
    }

    #[test]
    fn linear_ramp_with_ramp_time() {
        let ph = Phase {
            duration: 1.0,
            targets: [0.1e6, 0.0, 0.0],
            ramp: Ramp {
                shape: RampShape::Linear,
                time: Some(0.25),
            },
        };
        let s = Schedule::new(vec![ph]).unwrap();
        assert!((s.pressures(0.1)[0] - 0.04e6).abs() < 1e-9);
        assert!((s.pressures(0.3)[0] - 0.1e6).abs() < 1e-9);
        // A ramp time longer than the phase is capped at the phase.
        let mut long = ph;
        long.ramp.time = Some(4.0);
        let s = Schedule::new(vec![long]).unwrap();
        assert!((s.pressures(0.5)[0] - 0.05e6).abs() < 1e-9);
    }

    #[test]
    fn validation() {
        assert!(Schedule::new(vec![]).is_err());
        assert!(Schedule::new(vec![Phase::new(0.0, [0.0; 3])]).is_err());
        assert!(Schedule::new(vec![Phase::new(f64::NAN, [0.0; 3])]).is_err());
        assert!(Schedule::new(vec![Phase::new(1.0, [0.21e6, 0.0, 0.0])]).is_err());
        assert!(Schedule::new(vec![Phase::new(1.0, [-1.0, 0.0, 0.0])]).is_err());
        assert!(Schedule::with_limit(vec![Phase::new(1.0, [0.3e6, 0.0, 0.0])], 0.5e6).is_ok());
        let mut ph = Phase::new(1.0, [0.0; 3]);
        ph.ramp.time = Some(0.0);
        assert!(Schedule::new(vec![ph]).is_err());
    }

    #[test]
    fn parse_file_format() {
        let text = "# paper schedule\n\
                    Duration [ms], p1 [MPa], p2 [kPa], p3 [MPa], ramp, ramp_time [s]\n\
                    \n\
                    1000, 0.06, 0, 0, cosine,\n\
                    # comment between rows\n\
                    1000, 0.06, 200, 0, linear, 0.3\n";
        let s = Schedule::parse(Path::new("s.csv"), text, DEFAULT_LIMIT).unwrap();
        assert_eq!(s.phases().len(), 2);
        assert_eq!(s.phases()[0], Phase::new(1.0, [0.06e6, 0.0, 0.0]));
        let p = s.phases()[1];
        assert!((p.targets[1] - 0.2e6).abs() < 1e-9);
        assert_eq!(
            p.ramp,
            Ramp {
                shape: RampShape::Linear,
                time: Some(0.3)
            }
        );
        // Minimal columns, different order.
        let s = Schedule::parse(
            Path::new("s.csv"),
            "p3 [Pa],p2 [Pa],p1 [Pa],duration [s]\n0,0,1000,2\n",
            1e6,
        )
        .unwrap();
        assert_eq!(s.phases()[0], Phase::new(2.0, [1000.0, 0.0, 0.0]));
    }

    fn parse_err(text: &str) -> (usize, usize, String) {
        match Schedule::parse(Path::new("dir/s.csv"), text, DEFAULT_LIMIT) {
            Err(Error::Csv {
                path,
                line,
                column,
                message,
            }) => {
                assert_eq!(path, Path::new("dir/s.csv"));
                (line, column, message)
            }
            other => panic!("expected a CSV error, got {other:?}"),
        }
    }

    #[test]
    fn parse_errors_name_line_and_column() {
        let h = "duration [s], p1 [MPa], p2 [MPa], p3 [MPa]\n";
        let (l, c, m) = parse_err(&format!("# c\n{h}1, 0.06, 0, 0\n1, 0.3, 0, 0\n"));
        assert_eq!((l, c), (4, 2), "{m}");
        assert!(m.contains("0.3"), "{m}");
        let (l, c, _) = parse_err(&format!("{h}1, 0.06, x, 0\n"));
        assert_eq!((l, c), (2, 3));
        let (l, c, _) = parse_err(&format!("{h}1, 0.06, 0\n"));
        assert_eq!((l, c), (2, 0));
        let (l, c, _) = parse_err(&format!("{h}0, 0.06, 0, 0\n"));
        assert_eq!((l, c), (2, 1));
        let (l, c, m) = parse_err("duration [s], p1 [MPa], p2 [MPa]\n1, 0, 0\n");
        assert_eq!((l, c), (1, 0));
        assert!(m.contains("p3"), "{m}");
        let (l, c, _) = parse_err("duration [mm], p1 [MPa], p2 [MPa], p3 [MPa]\n1,0,0,0\n");
        assert_eq!((l, c), (1, 1));
        let (l, c, _) = parse_err("duration, p1 [MPa], p2 [MPa], p3 [MPa]\n1,0,0,0\n");
        assert_eq!((l, c), (1, 1));
        let (l, c, _) = parse_err(h);
        assert_eq!((l, c), (1, 0));
        let (l, c, _) =
            parse_err("duration [s], p1 [MPa], p2 [MPa], p3 [MPa], ramp\n1,0,0,0,square\n");
        assert_eq!((l, c), (2, 5));
        let (l, _, _) = parse_err("\n# only a comment\n");
        assert_eq!(l, 1);
    }

    #[test]
    fn read_missing_file_is_io_error() {
        let e = Schedule::read(Path::new("/nonexistent/schedule.csv")).unwrap_err();
        assert!(matches!(e, Error::Io { .. }));
    }
}
