//! How the rolling optimiser spends its budget: a seeded Latin-hypercube design evaluated in
//! parallel, then bounded Nelder–Mead chains from the best points (module doc of
//! [`super`], Search).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

use rand::rngs::StdRng;
use rand::SeedableRng;
use rayon::prelude::*;

use super::{evaluate, Evaluation, Goal, Limits, Vars};
use crate::error::{Error, Result};
use crate::numeric::design::{latin_hypercube, Draws};
use crate::numeric::nelder_mead::{minimise, Counter, Failure, Options};
use crate::robots::rolling::model::Rolling;

/// The outcome of [`search`].
#[derive(Debug, Clone)]
pub struct Found {
    /// The best schedule evaluated.
    pub best: Vars,
    /// Its evaluation.
    pub eval: Evaluation,
    /// Evaluations that ran a simulation.
    pub evaluations: usize,
    /// Evaluations that failed (scored infeasible).
    pub failed: usize,
    /// Every design point with its objective (NaN where the evaluation failed).
    pub design: Vec<(Vars, f64)>,
}

/// Shared bookkeeping of one search.
struct Evaluator<'a> {
    model: &'a Rolling,
    limits: &'a Limits,
    goal: Goal,
    counter: Counter<'a>,
    progress: &'a (dyn Fn(u64) + Sync),
    done: AtomicU64,
}

impl Evaluator<'_> {
    /// Simulates `v` and reports progress; the caller counts it (through `counter`).
    fn run(&self, v: &Vars) -> Result<Evaluation> {
        let r = evaluate(self.model, self.limits, self.goal, v);
        (self.progress)(self.done.fetch_add(1, Ordering::Relaxed) + 1);
        r
    }

    /// Evaluates `v` as one counted evaluation; a failed trial is `None` (counted as failed).
    fn eval(&self, v: &Vars) -> Option<Evaluation> {
        self.counter.evaluate(|| self.run(v)).ok()
    }
}

/// Cost of a failed or over-budget trial: worse than any real objective value.
const WORST: f64 = 1e6;

/// Latin-hypercube design of `n` points in the box (seeded; fixed variables stay at `lo`).
fn latin(limits: &Limits, n: usize) -> Result<Vec<Vars>> {
    let mut rng = StdRng::seed_from_u64(limits.seed);
    let space = limits.space();
    latin_hypercube(n, space.vars().len(), Draws::OffsetsFirst, &mut rng)
        .into_iter()
        .map(|u| Vars::from_point(&space.at_unit(&u)))
        .collect()
}

/// The design the search evaluates first: `start` (clamped into the box) if given, then the
/// Latin hypercube of `limits.design_points` points. The order is the design's flattened index
/// that `sorofit sweep` shards.
///
/// # Errors
/// Errors building a schedule's variables.
pub fn design(limits: &Limits, start: Option<Vars>) -> Result<Vec<Vars>> {
    let mut points = latin(limits, limits.design_points)?;
    if let Some(s) = start {
        points.insert(0, limits.clamp(s)?);
    }
    Ok(points)
}

/// Evaluates the design `points` in parallel, `None` where an evaluation failed. `progress`
/// is called with the number done so far.
pub fn evaluate_design(
    model: &Rolling,
    limits: &Limits,
    goal: Goal,
    points: &[Vars],
    progress: &(dyn Fn(u64) + Sync),
) -> Vec<Option<Evaluation>> {
    let ev = Evaluator {
        model,
        limits,
        goal,
        counter: Counter::new(),
        progress,
        done: AtomicU64::new(0),
    };
    points.par_iter().map(|v| ev.eval(v)).collect()
}

/// Maximises `goal` for `model` within `limits`: the design (plus `start`, clamped into the box),
/// then Nelder–Mead chains from the best points ([`design`], [`evaluate_design`],
/// [`search_from`]). `progress` is called with the number of evaluations so far.
///
/// # Errors
/// [`Error::Invalid`] when no evaluation succeeds.
pub fn search(
    model: &Rolling,
    limits: &Limits,
    goal: Goal,
    start: Option<Vars>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Found> {
    let points = design(limits, start)?;
    let evals = evaluate_design(model, limits, goal, &points, progress);
    let n = points.len() as u64;
    let scored = points.into_iter().zip(evals).collect();
    search_from(model, limits, goal, scored, &|k| progress(n + k))
}

/// [`search`] from its evaluated design `scored` (every point in the design's order, `None`
/// where the evaluation failed): Nelder–Mead chains from the best points. The answer's counts
/// include the design's.
///
/// # Errors
/// [`Error::Invalid`] when no evaluation succeeds.
pub fn search_from(
    model: &Rolling,
    limits: &Limits,
    goal: Goal,
    scored: Vec<(Vars, Option<Evaluation>)>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Found> {
    let ev = Evaluator {
        model,
        limits,
        goal,
        counter: Counter::new(),
        progress,
        done: AtomicU64::new(0),
    };
    let mut ranked: Vec<(Vars, Evaluation)> = scored
        .iter()
        .filter_map(|(v, e)| e.map(|e| (*v, e)))
        .collect();
    ranked.sort_by(|a, b| b.1.value.total_cmp(&a.1.value));
    let free = limits.space().free();
    let starts: Vec<(Vars, Evaluation)> =
        ranked.iter().take(limits.refine_starts).copied().collect();
    let refined = if free.is_empty() || limits.refine_evaluations == 0 {
        Vec::new()
    } else {
        starts
            .par_iter()
            .map(|(v, e)| refine(&ev, &free, *v, *e))
            .collect::<Result<Vec<_>>>()?
    };
    let evaluations = scored.len() + ev.counter.evaluations();
    let failed = scored.iter().filter(|(_, e)| e.is_none()).count() + ev.counter.failed();
    let best = ranked
        .iter()
        .chain(&refined)
        .copied()
        .max_by(|a, b| a.1.value.total_cmp(&b.1.value))
        .ok_or_else(|| {
            Error::Invalid(format!(
                "rolling optimisation: all {evaluations} evaluations failed"
            ))
        })?;
    Ok(Found {
        best: best.0,
        eval: best.1,
        evaluations,
        failed,
        design: scored
            .into_iter()
            .map(|(v, e)| (v, e.map_or(f64::NAN, |e| e.value)))
            .collect(),
    })
}

/// One Nelder–Mead chain from `x0` (already evaluated as `e0`) in box-normalised coordinates
/// over the free variables; returns the best point it evaluated.
fn refine(ev: &Evaluator, free: &[usize], x0: Vars, e0: Evaluation) -> Result<(Vars, Evaluation)> {
    let space = ev.limits.space();
    let vars = space.vars();
    let base = x0.point(&space)?;
    let best = Mutex::new((x0, e0));
    let at = |u: &[f64]| -> Result<Vars> {
        let mut x = base.clone();
        for (k, &i) in free.iter().enumerate() {
            let v = vars[i];
            x.set(v.name, v.lo + (v.hi - v.lo) * u[k])?;
        }
        Vars::from_point(&x)
    };
    let cost = |u: &[f64]| -> Result<f64> {
        let v = at(u)?;
        let e = ev.run(&v)?;
        if let Ok(mut b) = best.lock() {
            if e.value > b.1.value {
                *b = (v, e);
            }
        }
        Ok(-e.value)
    };
    let x = base.values();
    let u0: Vec<f64> = free
        .iter()
        .map(|&i| (x[i] - vars[i].lo) / (vars[i].hi - vars[i].lo))
        .collect();
    let l = ev.limits;
    let options = Options {
        // Steps of 15 % of each range: the objective is rough on smaller scales (the roll-over
        // is sensitive), and the budget allows only a few simplex moves.
        step: 0.15,
        sd_tolerance: 1e-6,
        max_iters: 4 * l.refine_evaluations as u64 + 10,
        // A step outside the box costs 100 objective units per unit of normalised distance.
        outside_weight: 100.0,
        failure: Failure::Flat(WORST),
        budget: Some((l.refine_evaluations, WORST)),
    };
    // The chain ends by its evaluation budget (over-budget costs are constant), by the tolerance
    // or by the iteration limit; its outcome is the best point it evaluated whichever it is, so
    // the run's own answer is not needed.
    let _ = minimise(&cost, &ev.counter, &u0, &options);
    best.into_inner()
        .map_err(|_| Error::Invalid("rolling optimisation: a refinement chain panicked".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn design_is_a_latin_hypercube_inside_the_box() {
        let l = Limits::default();
        let space = l.space();
        let pts = latin(&l, 10).unwrap();
        assert_eq!(pts.len(), 10);
        for v in space.vars() {
            let mut strata: Vec<usize> = pts
                .iter()
                .map(|p| {
                    let x = p.point(&space).unwrap().get(v.name).unwrap();
                    assert!(x >= v.lo && x <= v.hi);
                    ((x - v.lo) / (v.hi - v.lo) * 10.0).floor() as usize
                })
                .collect();
            strata.sort_unstable();
            assert_eq!(strata, (0..10).collect::<Vec<_>>(), "variable {}", v.name);
        }
        assert_eq!(latin(&l, 10).unwrap(), pts, "seeded");
    }
}
