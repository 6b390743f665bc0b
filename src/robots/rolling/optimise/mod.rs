//! The rolling robot's pressure schedule: phase durations and pressures for (a) the fastest
//! level roll and (b) the steepest slope on which the cycle still rolls.
//!
//! # Variables
//! The paper's schedule structure (§4.2, Fig. 9) with its order kept by construction: five phases
//! — stiffen edge 1 to `p1`; bend edge 2 to `p2`; hold; release edge 2; release edge 1 — each a
//! cosine ramp over the whole phase ([`Schedule::paper`]'s ramps), so the variables are the five
//! durations and the two pressures ([`Vars`]). The cycle ends at zero pressure, so it can be
//! repeated ([`Prepared`]).
//!
//! # Objectives
//! - `speed`: mean level speed = Σ stride / (cycles · cycle duration) when every cycle rolls. A
//!   schedule that does not roll earns no speed: it scores `min(stride, 0)/duration`, so going
//!   backwards is worse than rocking in place. (Scoring a non-rolling cycle by its raw stride
//!   would reward a robot that tipped over half-way: such a cycle can advance the CoM by 95 mm
//!   without a −120° turn.)
//! - `slope`: the largest slope (°) on which every cycle still rolls, by bisection on
//!   [0, `slope_max`] to `slope_resolution` with the deformation table reused across slopes
//!   (only the rolling stage depends on the slope). Bisection assumes one roll/no-roll boundary;
//!   near the roll-over point the outcome is sensitive (chaotic rocking, docs/models.md §3), so the
//!   answer is a boundary, not a guarantee that every smaller slope rolls — the report's slope
//!   sweep shows that. Ties (the bisection's answers are quantised) are broken by the stride at
//!   that slope: + 0.01°·stride/L. A schedule that does not roll on level ground scores
//!   −1° + min(stride, 0)/L.
//!
//! # Search
//! Each evaluation solves a new deformation table (≈ 1–2 s) and then one or more rolls, so the
//! budget is a few dozen evaluations, spent as: a Latin-hypercube design (seeded, in parallel
//! with rayon) plus the paper schedule, then the shared bounded Nelder–Mead
//! ([`crate::numeric::nelder_mead`]) in box-normalised coordinates from the best `refine_starts` points, the chains run in parallel, each limited to
//! `refine_evaluations` evaluations. [`crate::optimise::search::maximise`] does not fit: it grids three
//! variables, and a grid over seven would cost thousands of tables. A chain past its budget stops
//! simulating (its cost function returns a large constant) and its best evaluated point is kept,
//! whatever state Nelder–Mead ends in. An evaluation that fails (the rolling stage does not
//! integrate, or a cycle cannot be chained) is counted and scored as infeasible; only a failure
//! of the paper schedule is an error.
//!
//! # Limits (`[limits]`, in the units shown)
//! | key | unit | default | meaning |
//! |---|---|---|---|
//! | stiffen, bend, hold, release_bend, release_stiffen | s | [0.3, 2] | phase duration range |
//! | p1, p2 | MPa | [0, 0.2] | pressure range (0.2 MPa, the valves' limit, is the most allowed) |
//! | cycles | – | 1 | cycles simulated per evaluation (each must roll) |
//! | slope_max | ° | 16 | upper end of the bisection |
//! | slope_resolution | ° | 0.25 | bisection stops when the bracket is this narrow |
//! | sweep_step, sweep_max | ° | 1, 16 | the reported slope sweep |
//! | design_points | – | 16 | Latin-hypercube points |
//! | refine_starts | – | 2 | Nelder–Mead chains |
//! | refine_evaluations | – | 20 | evaluations per chain |
//! | seed | – | 1 | design seed |
//!
//! # Layout
//! [`Limits`] reads the box and budget (`limits`), [`evaluate`] simulates one schedule
//! (`evaluate`), [`search`] spends the budget (`search`), [`slope_sweep`] is the reported sweep
//! (`sweep`) and the JSON and the schedule CSV are written from `output`; [`optimise`] here runs
//! them in order.

mod evaluate;
mod limits;
mod output;
mod search;
mod snapshots;
mod sweep;

use crate::error::{Error, Result};
use crate::optimise::search::{Point, Space};
use crate::optimise::shard::{Design, Evaluated};
use crate::optimise::{After, Named, OptResult, Problem, Quantity};
use crate::robots::rolling::model::schedule::{Phase, Schedule};
use crate::robots::rolling::model::simulate::{contact, Prepared, Setup};
use crate::robots::rolling::model::Rolling;

use evaluate::evaluate_prepared;
pub use evaluate::{bisect_max, evaluate, Evaluation};
pub use limits::Limits;
use output::{performance, schedule_named};
pub use output::{schedule_csv, schedule_csv_name, RollingSearch};
pub use search::{search, search_from, Found};
pub use snapshots::{pressure_curve, snapshots, world_profile, PressureCurve, Snapshot};
pub use sweep::{slope_sweep, sweep_max_slope, SweepPoint};

/// Names of the five phase durations, in schedule order.
pub const PHASES: [&str; 5] = ["stiffen", "bend", "hold", "release_bend", "release_stiffen"];

/// The seven search variables, as the box and the JSON name them: the phase durations, then
/// the pressures of edges 1 and 2.
pub const VARIABLES: [&str; 7] = [
    PHASES[0], PHASES[1], PHASES[2], PHASES[3], PHASES[4], "p1", "p2",
];

/// The paper's reported numbers (§4.2): level stride (m), stride on 8° (m), maximum slope (rad).
pub const PAPER_REPORTED: (f64, f64, f64) = (0.106, 0.065, 8.0 * std::f64::consts::PI / 180.0);

/// The schedule variables (SI): five phase durations (s) and the two pressures (Pa).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vars {
    /// Durations of stiffen, bend, hold, release-bend, release-stiffen (s).
    pub durations: [f64; 5],
    /// Pressure of edge 1, the stiffened edge (Pa).
    pub p1: f64,
    /// Pressure of edge 2, the bent bottom edge (Pa).
    pub p2: f64,
}

impl Vars {
    /// The paper's schedule: 1-s phases, 0.06 and 0.2 MPa ([`Schedule::paper`]).
    pub fn paper() -> Vars {
        Vars {
            durations: [1.0; 5],
            p1: 0.06e6,
            p2: 0.2e6,
        }
    }

    /// The five-phase schedule of these variables (cosine ramps over each whole phase).
    ///
    /// # Errors
    /// [`Error::Invalid`] for a duration that is not finite and > 0 or a pressure outside
    /// [0, 0.2] MPa.
    pub fn schedule(&self) -> Result<Schedule> {
        let [a, b, c, d, e] = self.durations;
        let (p1, p2) = (self.p1, self.p2);
        Schedule::new(vec![
            Phase::new(a, [p1, 0.0, 0.0]),
            Phase::new(b, [p1, p2, 0.0]),
            Phase::new(c, [p1, p2, 0.0]),
            Phase::new(d, [p1, 0.0, 0.0]),
            Phase::new(e, [0.0, 0.0, 0.0]),
        ])
    }

    /// Cycle duration (s).
    pub fn period(&self) -> f64 {
        self.durations.iter().sum()
    }

    /// These variables as a point of `space` (a box over [`VARIABLES`]).
    ///
    /// # Errors
    /// [`Error::Invalid`] when the box lacks one of them.
    pub fn point(&self, space: &Space) -> Result<Point> {
        let mut x = space.lower();
        for (name, d) in PHASES.iter().zip(self.durations) {
            x.set(name, d)?;
        }
        x.set("p1", self.p1)?;
        x.set("p2", self.p2)?;
        Ok(x)
    }

    /// The variables at `x`, read by name.
    ///
    /// # Errors
    /// [`Error::Invalid`] when `x` lacks one of them.
    pub fn from_point(x: &Point) -> Result<Vars> {
        let mut durations = [0.0; 5];
        for (d, name) in durations.iter_mut().zip(PHASES) {
            *d = x.get(name)?;
        }
        Ok(Vars {
            durations,
            p1: x.get("p1")?,
            p2: x.get("p2")?,
        })
    }
}

/// What is maximised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Goal {
    /// Mean level speed (mm/s).
    Speed,
    /// Largest slope that still rolls (°).
    Slope,
}

/// The objective of `problem`.
///
/// # Errors
/// [`Error::Config`] for one the robot does not have.
fn goal(problem: &Problem) -> Result<Goal> {
    match problem.objective.as_str() {
        "speed" => Ok(Goal::Speed),
        "slope" => Ok(Goal::Slope),
        other => Err(Error::Config {
            path: problem.path.clone(),
            key: "objective".into(),
            message: format!("`{other}`: expected `speed` or `slope` for model rolling"),
        }),
    }
}

/// The design of `problem` ([`search::design`]): the paper schedule, clamped into the box, then
/// the Latin hypercube.
///
/// # Errors
/// Limit errors.
fn problem_design(problem: &Problem) -> Result<(Limits, Vec<Vars>)> {
    let limits = Limits::from_problem(problem)?;
    let points = search::design(&limits, Some(Vars::paper()))?;
    Ok((limits, points))
}

/// The points of `problem`'s design.
///
/// # Errors
/// Limit errors.
pub fn design_size(problem: &Problem) -> Result<usize> {
    Ok(problem_design(problem)?.1.len())
}

/// The design points `indices` of `problem`, evaluated ([`Evaluation::record`]; `None` where
/// the evaluation failed, which the search scores infeasible).
///
/// # Errors
/// Objective, limit and model errors; [`Error::Invalid`] for an index outside the design.
pub fn evaluate_design(
    problem: &Problem,
    indices: &[usize],
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<Evaluated>> {
    let goal = goal(problem)?;
    let (limits, points) = problem_design(problem)?;
    let model = Rolling::from_params(&problem.params)?;
    let chosen = indices
        .iter()
        .map(|&k| {
            points
                .get(k)
                .copied()
                .ok_or_else(|| Error::Invalid(format!("design point {k} of {}", points.len())))
        })
        .collect::<Result<Vec<Vars>>>()?;
    Ok(
        search::evaluate_design(&model, &limits, goal, &chosen, progress)
            .into_iter()
            .map(|e| e.map(|e| e.record()))
            .collect(),
    )
}

/// Finds the best schedule for `problem` (objective `speed` or `slope`) from its evaluated
/// design ([`evaluate_design`]).
///
/// # Errors
/// [`Error::Config`] for a bad objective or limits; model errors; any failure of the paper
/// schedule's evaluation; [`Error::Invalid`] for a design that is not `problem`'s.
pub fn optimise_from(
    problem: &Problem,
    design: &Design,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(OptResult, RollingSearch)> {
    let started = std::time::Instant::now();
    let goal = goal(problem)?;
    let (limits, points) = problem_design(problem)?;
    if design.points.len() != points.len() {
        return Err(Error::Invalid(format!(
            "the design has {} points, the problem's {}",
            design.points.len(),
            points.len()
        )));
    }
    let scored = points
        .into_iter()
        .zip(&design.points)
        .map(|(v, r)| Ok((v, r.as_deref().map(Evaluation::from_record).transpose()?)))
        .collect::<Result<Vec<_>>>()?;
    let model = Rolling::from_params(&problem.params)?;
    let paper_vars = Vars::paper();
    let paper_prep = Prepared::new(&model, &paper_vars.schedule()?, limits.cycles)?;
    let paper_eval = evaluate_prepared(&model, &paper_prep, &limits, goal)?;
    let found = search_from(&model, &limits, goal, scored, progress)?;
    let best = found.best;
    let best_prep = Prepared::new(&model, &best.schedule()?, limits.cycles)?;
    let c = contact(&model);
    // The report draws the steepest schedule on the slope it was optimised for (the
    // bisection's answer) and the fastest on level ground; only these drawn runs see it, every
    // reported number comes from the evaluations and sweeps.
    let track_slope = match goal {
        Goal::Slope => found.eval.max_slope.unwrap_or(0.0),
        Goal::Speed => 0.0,
    };
    let fine = Setup {
        sample_dt: 1.0 / 120.0,
        slope: track_slope,
        ..Setup::default()
    };
    let ((sweep_best, sweep_paper), (track_best, track_paper)) = rayon::join(
        || {
            rayon::join(
                || slope_sweep(&best_prep, &c, limits.sweep_step, limits.sweep_max),
                || slope_sweep(&paper_prep, &c, limits.sweep_step, limits.sweep_max),
            )
        },
        || rayon::join(|| best_prep.run(&c, &fine), || paper_prep.run(&c, &fine)),
    );
    let (sweep_best, sweep_paper) = (sweep_best?, sweep_paper?);
    // A run that does not integrate on the slope (the paper schedule need not climb the
    // optimum's slope) leaves the figures on level ground rather than failing the optimisation.
    let (tracks, track_slope) = match (track_best, track_paper) {
        (Ok(a), Ok(b)) => ((a, b), track_slope),
        (Err(e), _) | (_, Err(e)) if track_slope == 0.0 => return Err(e),
        _ => {
            let level = Setup { slope: 0.0, ..fine };
            (
                (best_prep.run(&c, &level)?, paper_prep.run(&c, &level)?),
                0.0,
            )
        }
    };

    let mut active = Vec::new();
    let space = limits.space();
    let x = best.point(&space)?;
    for v in space.vars() {
        let (span, xi) = (v.hi - v.lo, x.get(v.name)?);
        let near = |b: f64| (xi - b).abs() <= 1e-3 * span;
        if span > 0.0 && (near(v.lo) || near(v.hi)) {
            active.push(v.name.to_string());
        }
    }
    let mut warnings = Vec::new();
    let params_source = match &problem.fit {
        Some((rel, _)) => {
            warnings.push(
                "no uncertainty propagated: each parameter perturbation needs a new \
                 deformation table per schedule"
                    .into(),
            );
            rel.clone()
        }
        None => {
            warnings.push("parameters are the model defaults, not a fit: no uncertainty".into());
            "defaults".into()
        }
    };
    if !found.eval.rolled {
        warnings.push("the best schedule found does not roll on level ground".into());
    }
    if let Some(s) = found.eval.max_slope {
        if s >= limits.slope_max - 2.0 * limits.slope_resolution {
            warnings.push(format!(
                "the maximum slope {:.2}° is at the bisection's upper end slope_max = {:.2}°",
                s.to_degrees(),
                limits.slope_max.to_degrees()
            ));
        }
    }
    if found.failed > 0 {
        warnings.push(format!(
            "{} of {} evaluations failed and were scored infeasible",
            found.failed, found.evaluations
        ));
    }
    if let (Some(a), Some(b)) = (found.eval.max_slope, paper_eval.max_slope) {
        if (a - b).abs() < limits.slope_resolution {
            warnings.push(format!(
                "the optimum's maximum slope {:.2}° equals the paper schedule's {:.2}° within \
                 the bisection's resolution: it wins only on the stride tie-break",
                a.to_degrees(),
                b.to_degrees()
            ));
        }
    }
    let gap = |sweep: &[SweepPoint]| {
        let first_fail = sweep.iter().position(|p| !p.rolled)?;
        sweep[first_fail..]
            .iter()
            .find(|p| p.rolled)
            .map(|p| (sweep[first_fail].slope_deg, p.slope_deg))
    };
    for (what, sweep) in [("optimum", &sweep_best), ("paper schedule", &sweep_paper)] {
        if let Some((fail, again)) = gap(sweep) {
            warnings.push(format!(
                "{what}: the sweep fails at {fail:.0}° but rolls again at {again:.0}°: the \
                 roll/no-roll outcome near roll-over is not monotone in the slope (sensitive \
                 rocking), so single maximum slopes are fragile"
            ));
        }
    }
    if found.eval.value <= paper_eval.value {
        warnings.push("the search found nothing better than the paper schedule".into());
    }
    let (r_level, r_8, r_max) = PAPER_REPORTED;
    let paper_schedule = schedule_named(&paper_vars);
    let paper = performance(goal, &paper_eval, &sweep_paper)?;
    let mut out = OptResult::new(
        problem,
        schedule_named(&best),
        performance(goal, &found.eval, &sweep_best)?,
    );
    let json = |v: &Named| serde_json::to_value(v).map_err(|e| Error::Invalid(e.to_string()));
    out.extra(
        After::Schedule,
        "schedule_csv",
        schedule_csv_name(&problem.name).into(),
    );
    out.extra(After::Predicted, "paper_schedule", json(&paper_schedule)?);
    out.extra(After::Predicted, "paper", json(&paper)?);
    let reported = Named::new()
        .with("level_stride", Quantity::new(r_level * 1e3, "mm"))
        .with("stride_8deg", Quantity::new(r_8 * 1e3, "mm"))
        .with("max_slope", Quantity::new(r_max.to_degrees(), "deg"));
    out.extra(After::Predicted, "paper_reported", json(&reported)?);
    out.extra(After::Predicted, "cycles", limits.cycles.into());
    out.extra(
        After::Evaluations,
        "failed_evaluations",
        found.failed.into(),
    );
    out.active_limits = active;
    out.params_source = params_source;
    out.evaluations = found.evaluations;
    out.warnings = warnings;
    out.elapsed_s = design.elapsed_s + started.elapsed().as_secs_f64();
    let shots = (
        snapshots(&best_prep, &tracks.0),
        snapshots(&paper_prep, &tracks.1),
    );
    let pressures = (pressure_curve(&best_prep), pressure_curve(&paper_prep));
    Ok((
        out,
        RollingSearch {
            model,
            limits,
            goal,
            best,
            snapshots: shots,
            pressures,
            paper_schedule,
            paper_predicted: paper,
            sweeps: (sweep_best, sweep_paper),
            track_slope,
            tracks,
            design: found.design,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vars_build_the_paper_schedule() {
        assert_eq!(Vars::paper().schedule().unwrap(), Schedule::paper());
        assert_eq!(Vars::paper().period(), 5.0);
        let over = Vars {
            p2: 0.25e6,
            ..Vars::paper()
        };
        assert!(over.schedule().is_err());
    }
}
