//! What the rolling optimiser writes: the JSON answer with units, what the report needs besides
//! it, and the best schedule as a CSV that `--schedule` reads back exactly.

use serde_json::Value;

use super::snapshots::{PressureCurve, Snapshot};
use super::sweep::{sweep_max_slope, SweepPoint};
use super::{Evaluation, Goal, Limits, Vars, PHASES};
use crate::error::{Error, Result};
use crate::optimise::{Named, Quantity};
use crate::robots::rolling::model::schedule::{RampShape, Schedule};
use crate::robots::rolling::model::simulate::Trajectory;
use crate::robots::rolling::model::Rolling;

/// The file name of problem `name`'s best schedule, written beside its JSON.
pub fn schedule_csv_name(name: &str) -> String {
    format!("{name}_schedule.csv")
}

/// A schedule as text in the format [`Schedule::read`] accepts (module doc of
/// [`crate::robots::rolling::model::schedule`]), pressures in Pa so that reading it back is exact.
pub fn schedule_csv(s: &Schedule, comment: &str) -> String {
    let mut out = String::new();
    for line in comment.lines() {
        out.push_str(&format!("# {line}\n"));
    }
    out.push_str("duration [s], p1 [Pa], p2 [Pa], p3 [Pa], ramp, ramp_time [s]\n");
    for ph in s.phases() {
        let ramp = match ph.ramp.shape {
            RampShape::Cosine => "cosine",
            RampShape::Linear => "linear",
        };
        let time = ph.ramp.time.map_or(String::new(), |t| format!("{t:?}"));
        out.push_str(&format!(
            "{:?}, {:?}, {:?}, {:?}, {ramp}, {time}\n",
            ph.duration, ph.targets[0], ph.targets[1], ph.targets[2]
        ));
    }
    out
}

/// The schedule variables with units, named as the JSON writes them: the five durations, the
/// two pressures and the cycle's duration.
pub(super) fn schedule_named(v: &Vars) -> Named {
    let s = |x: f64| Quantity::new(x, "s");
    let mpa = |x: f64| Quantity::new(x / 1e6, "MPa");
    let mut n = Named::new();
    for (name, d) in PHASES.iter().zip(v.durations) {
        n = n.with(name, s(d));
    }
    n.with("p1", mpa(v.p1))
        .with("p2", mpa(v.p2))
        .with("period", s(v.period()))
}

/// A schedule's simulated performance with units, named as the JSON writes them: the
/// objective's value (mm/s or °), mean level speed (0 or negative when it does not roll), first
/// cycle's level stride, whether every cycle rolled, for `slope` the largest slope that rolls by
/// bisection and the stride there, the largest slope of the sweep up to which every slope rolled
/// (null when level fails) and the sweep.
///
/// # Errors
/// Serialisation errors.
pub(super) fn performance(goal: Goal, e: &Evaluation, sweep: &[SweepPoint]) -> Result<Named> {
    let unit = match goal {
        Goal::Speed => "mm/s",
        Goal::Slope => "deg",
    };
    let mut n = Named::new()
        .with("objective", Quantity::new(e.value, unit))
        .with("speed", Quantity::new(e.speed * 1e3, "mm/s"))
        .with("level_stride", Quantity::new(e.stride * 1e3, "mm"))
        .with_json("rolled", Value::Bool(e.rolled));
    if let Some(s) = e.max_slope {
        n = n.with("max_slope", Quantity::new(s.to_degrees(), "deg"));
    }
    if let Some(s) = e.stride_at_max_slope {
        n = n.with("stride_at_max_slope", Quantity::new(s * 1e3, "mm"));
    }
    n = match sweep_max_slope(sweep) {
        Some(s) => n.with("sweep_max_slope", Quantity::new(s, "deg")),
        None => n.with_json("sweep_max_slope", Value::Null),
    };
    let sweep = serde_json::to_value(sweep).map_err(|e| Error::Invalid(e.to_string()))?;
    Ok(n.with_json("sweep", sweep))
}

/// What the report draws besides the JSON, computed by the optimisation.
#[derive(Debug, Clone)]
pub struct RollingSearch {
    /// The model.
    pub model: Rolling,
    /// The limits.
    pub limits: Limits,
    /// The objective.
    pub goal: Goal,
    /// The best schedule's variables.
    pub best: Vars,
    /// The shapes at the phase boundaries along `tracks`: optimum, paper schedule.
    pub snapshots: (Vec<Snapshot>, Vec<Snapshot>),
    /// The pressures over one cycle: optimum, paper schedule.
    pub pressures: (PressureCurve, PressureCurve),
    /// The paper schedule's variables, named as in the JSON.
    pub paper_schedule: Named,
    /// The paper schedule's performance in this model, named as in the JSON.
    pub paper_predicted: Named,
    /// The slope sweeps of the optimum and of the paper schedule.
    pub sweeps: (Vec<SweepPoint>, Vec<SweepPoint>),
    /// The slope of the drawn runs (rad): the optimum's steepest slope for [`Goal::Slope`], 0
    /// (level ground) for [`Goal::Speed`].
    pub track_slope: f64,
    /// Runs of the optimum and of the paper schedule on `track_slope`, sampled at 120 Hz (the
    /// snapshots are placed along them).
    pub tracks: (Trajectory, Trajectory),
    /// The design points with their objective values.
    pub design: Vec<(Vars, f64)>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robots::rolling::model::schedule::DEFAULT_LIMIT;
    use std::path::Path;

    #[test]
    fn schedule_csv_reads_back_exactly() {
        let v = Vars {
            durations: [0.3333333333333333, 1.1, 0.7000000000000001, 2.0, 0.45],
            p1: 61234.56789,
            p2: 0.2e6,
        };
        let s = v.schedule().unwrap();
        let text = schedule_csv(&s, "test\nsecond line");
        let back = Schedule::parse(Path::new("x.csv"), &text, DEFAULT_LIMIT).unwrap();
        assert_eq!(back, s);
    }
}
