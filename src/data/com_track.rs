//! Centre-of-mass tracks: planar position (and optionally heading) of a robot against time.
//!
//! Rows of several trials may be interleaved in the file; they are grouped by label in the order
//! each label first appears, keeping file order within a trial. Time must strictly increase within
//! a trial, because every consumer (interpolation, velocity, Fréchet distance against a simulated
//! path) assumes a parametrised curve; and a trial needs two samples at least, since no velocity
//! (nor any path to compare) can be had from one.

use super::commands::{self, Commands};
use super::free_bending::TRIAL;
use super::table::{echo, ColKind, ColSpec, Table, TIME as T};
use super::Column;
use crate::error::Result;
use crate::units::Dimension;

const X: ColSpec = ColSpec {
    name: "x",
    kind: ColKind::Quantity(Dimension::Length),
};
const Y: ColSpec = ColSpec {
    name: "y",
    kind: ColKind::Quantity(Dimension::Length),
};
const THETA: ColSpec = ColSpec {
    name: "theta",
    kind: ColKind::Quantity(Dimension::Angle),
};

/// All trials of a centre-of-mass track file.
#[derive(Debug, Clone, PartialEq)]
pub struct ComTrack {
    /// The trials in order of first appearance (one trial labelled `""` without a `trial` column).
    pub trials: Vec<ComTrial>,
}

/// One trial of a centre-of-mass track (SI: s, m, rad).
#[derive(Debug, Clone, PartialEq)]
pub struct ComTrial {
    /// The trial label (`""` without a `trial` column).
    pub label: String,
    /// Time (s), strictly increasing.
    pub t: Vec<f64>,
    /// Position along x (m).
    pub x: Vec<f64>,
    /// Position along y (m).
    pub y: Vec<f64>,
    /// Heading (rad), when the file has a `theta` column.
    pub theta: Option<Vec<f64>>,
    /// 1-based file line of each sample.
    pub lines: Vec<usize>,
    /// The commands logged beside the samples (command columns such as `p1 [kPa]`, see
    /// [`Commands`]), times from the trial's first sample; `None` when the file has none.
    pub commands: Option<Commands>,
}

impl ComTrack {
    /// Reads the com-track columns of `table` and splits them into trials.
    ///
    /// # Errors
    /// [`crate::Error::Csv`] for a missing column, a bad unit or cell, an empty `trial` cell, a
    /// time that does not increase within its trial (naming both times as written), or a trial of
    /// one row.
    pub(crate) fn from_table(table: &Table) -> Result<(Self, Vec<Column>)> {
        let tf = table.require(T)?;
        let xf = table.require(X)?;
        let yf = table.require(Y)?;
        let thf = table.find(THETA)?;
        let trialf = table.find(TRIAL)?;
        let t = table.numbers(&tf)?;
        let x = table.numbers(&xf)?;
        let y = table.numbers(&yf)?;
        let theta = thf.as_ref().map(|f| table.numbers(f)).transpose()?;
        let labels = table.labels(trialf.as_ref())?;

        let mut trials: Vec<ComTrial> = Vec::new();
        // Index of the row that last extended each trial, to name the previous time on error.
        let mut last_row: Vec<usize> = Vec::new();
        // Each trial's rows, to hand it its own commands.
        let mut rows_of: Vec<Vec<usize>> = Vec::new();
        for (i, label) in labels.iter().enumerate() {
            let k = match trials.iter().position(|tr| &tr.label == label) {
                Some(k) => k,
                None => {
                    trials.push(ComTrial {
                        label: label.clone(),
                        t: Vec::new(),
                        x: Vec::new(),
                        y: Vec::new(),
                        theta: theta.as_ref().map(|_| Vec::new()),
                        lines: Vec::new(),
                        commands: None,
                    });
                    rows_of.push(Vec::new());
                    last_row.push(i);
                    trials.len() - 1
                }
            };
            let (row, prev) = (&table.rows[i], &table.rows[last_row[k]]);
            if let Some(&t_prev) = trials[k].t.last() {
                if t[i] <= t_prev {
                    let unit = tf.unit.map_or("", |u| u.symbol);
                    let which = if label.is_empty() {
                        String::new()
                    } else {
                        format!(" in trial `{}`", echo(label))
                    };
                    return Err(table.err(
                        row.line,
                        tf.index + 1,
                        format!(
                            "time not strictly increasing{which}: t = {} {unit} here is not after \
                             t = {} {unit} at line {}",
                            echo(table.cell(row, &tf)),
                            echo(table.cell(prev, &tf)),
                            prev.line
                        ),
                    ));
                }
            }
            last_row[k] = i;
            rows_of[k].push(i);
            let tr = &mut trials[k];
            tr.t.push(t[i]);
            tr.x.push(x[i]);
            tr.y.push(y[i]);
            if let (Some(dst), Some(src)) = (tr.theta.as_mut(), theta.as_ref()) {
                dst.push(src[i]);
            }
            tr.lines.push(row.line);
        }

        if let Some(tr) = trials.iter().find(|tr| tr.t.len() < 2) {
            let which = if tr.label.is_empty() {
                "the track".to_string()
            } else {
                format!("trial `{}`", echo(&tr.label))
            };
            return Err(table.err(
                tr.lines.first().copied().unwrap_or(table.header_line),
                0,
                format!(
                    "{which} has one row: a com-track trial needs at least 2 samples (no \
                     velocity can be had from one)"
                ),
            ));
        }
        let mut columns = vec![
            table.column(&tf, &t),
            table.column(&xf, &x),
            table.column(&yf, &y),
        ];
        if let (Some(f), Some(v)) = (thf.as_ref(), theta.as_ref()) {
            columns.push(table.column(f, v));
        }
        let channels = commands::channels(table, &["t", "x", "y", "theta", "trial"], false)?;
        if !channels.is_empty() {
            let all = Commands::assemble(table, t, table.lines(), channels)?;
            for (tr, rows) in trials.iter_mut().zip(&rows_of) {
                tr.commands = Some(all.subset(rows));
            }
            for ch in &all.channels {
                columns.push(Column {
                    name: format!("{} ({})", ch.name, all.interpolation),
                    unit: ch.unit.clone(),
                    min: ch.values.iter().copied().fold(f64::INFINITY, f64::min),
                    max: ch.values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                    si_unit: ch.dimension.si_symbol(),
                });
            }
        }
        Ok((ComTrack { trials }, columns))
    }
}
