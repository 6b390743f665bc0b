//! What the rolling optimiser writes: the JSON answer with units, what the report needs besides
//! it, and the best schedule as a CSV that `--schedule` reads back exactly.

use serde::{Deserialize, Serialize};

use super::sweep::{sweep_max_slope, SweepPoint};
use super::{Evaluation, Goal, Limits, Vars};
use crate::optimise::OptProvenance;
use crate::optimise::Quantity;
use crate::robots::rolling::model::schedule::{RampShape, Schedule};
use crate::robots::rolling::model::simulate::{Prepared, Trajectory};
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

/// The schedule variables with units, as written to JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScheduleOut {
    /// Phase 1: stiffen edge 1.
    pub stiffen: Quantity,
    /// Phase 2: bend edge 2.
    pub bend: Quantity,
    /// Phase 3: hold.
    pub hold: Quantity,
    /// Phase 4: release edge 2.
    pub release_bend: Quantity,
    /// Phase 5: release edge 1.
    pub release_stiffen: Quantity,
    /// Pressure of edge 1.
    pub p1: Quantity,
    /// Pressure of edge 2.
    pub p2: Quantity,
    /// Cycle duration.
    pub period: Quantity,
}

impl ScheduleOut {
    pub(super) fn new(v: &Vars) -> Self {
        let s = |x: f64| Quantity::new(x, "s");
        let mpa = |x: f64| Quantity::new(x / 1e6, "MPa");
        let d = v.durations;
        ScheduleOut {
            stiffen: s(d[0]),
            bend: s(d[1]),
            hold: s(d[2]),
            release_bend: s(d[3]),
            release_stiffen: s(d[4]),
            p1: mpa(v.p1),
            p2: mpa(v.p2),
            period: s(v.period()),
        }
    }
}

/// A schedule's simulated performance with units, as written to JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Performance {
    /// The objective's value (mm/s or °).
    pub objective: Quantity,
    /// Mean level speed (0 or negative when it does not roll).
    pub speed: Quantity,
    /// First cycle's level stride.
    pub level_stride: Quantity,
    /// Whether every cycle rolled on level ground.
    pub rolled: bool,
    /// Largest slope that rolls, by bisection (objective `slope` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_slope: Option<Quantity>,
    /// Stride on that slope.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stride_at_max_slope: Option<Quantity>,
    /// Largest slope of the sweep up to which every slope rolled.
    pub sweep_max_slope: Option<Quantity>,
    /// The slope sweep.
    pub sweep: Vec<SweepPoint>,
}

impl Performance {
    pub(super) fn new(goal: Goal, e: &Evaluation, sweep: Vec<SweepPoint>) -> Self {
        Performance {
            objective: Quantity::new(
                e.value,
                match goal {
                    Goal::Speed => "mm/s",
                    Goal::Slope => "deg",
                },
            ),
            speed: Quantity::new(e.speed * 1e3, "mm/s"),
            level_stride: Quantity::new(e.stride * 1e3, "mm"),
            rolled: e.rolled,
            max_slope: e.max_slope.map(|s| Quantity::new(s.to_degrees(), "deg")),
            stride_at_max_slope: e.stride_at_max_slope.map(|s| Quantity::new(s * 1e3, "mm")),
            sweep_max_slope: sweep_max_slope(&sweep).map(|s| Quantity::new(s, "deg")),
            sweep,
        }
    }
}

/// The paper's reported numbers, with units, for comparison in the JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PaperReported {
    /// Level stride per 5-s cycle (simulation).
    pub level_stride: Quantity,
    /// Stride on 8°.
    pub stride_8deg: Quantity,
    /// Maximum slope (9° fails).
    pub max_slope: Quantity,
}

/// The optimiser's answer, as written to JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RollingOptimum {
    /// Problem name.
    pub name: String,
    /// Model name.
    pub model: String,
    /// What was maximised (`speed` or `slope`).
    pub objective: String,
    /// The best schedule found.
    pub schedule: ScheduleOut,
    /// File name (beside this JSON) of the best schedule in `--schedule` format.
    pub schedule_csv: String,
    /// The best schedule's performance.
    pub predicted: Performance,
    /// The paper schedule, for comparison.
    pub paper_schedule: ScheduleOut,
    /// The paper schedule's performance in this model.
    pub paper: Performance,
    /// What the paper reports for its schedule.
    pub paper_reported: PaperReported,
    /// Cycles simulated per evaluation.
    pub cycles: usize,
    /// Variables at a bound of the box.
    pub active_limits: Vec<String>,
    /// Where the parameters came from.
    pub params_source: String,
    /// Simulations run by the search.
    pub evaluations: usize,
    /// Of those, evaluations that failed and were scored infeasible.
    pub failed_evaluations: usize,
    /// What the reader should doubt.
    pub warnings: Vec<String>,
    /// SHA-256 of the problem file and sorofit's version.
    pub provenance: OptProvenance,
    /// Wall time.
    pub elapsed_s: f64,
}

/// What the report needs besides the JSON.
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
    /// The best schedule, prepared (`limits.cycles` cycles).
    pub optimum: Prepared,
    /// The paper schedule, prepared.
    pub paper: Prepared,
    /// Level runs of the optimum and of the paper schedule, sampled at 120 Hz.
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
