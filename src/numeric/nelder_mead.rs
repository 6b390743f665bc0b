//! Bounded Nelder–Mead in box-normalised coordinates: the rolling contact fit, the three-variable
//! schedule search and the rolling-schedule optimiser all minimise over the unit box `[0, 1]ⁿ`
//! (each caller maps it onto its own bounds), with one [`Counter`] of evaluations per search.
//!
//! # Box handling
//! The objective is only ever evaluated inside the box: a vertex outside is clamped onto it, and
//! the step outside is charged `outside_weight · Σ|u − clamp(u)|` on top of the clamped point's
//! cost, so the simplex is pulled back without the objective seeing an unphysical point.
//!
//! # Start and stop
//! The initial simplex is the start plus one vertex per coordinate, moved by `step` towards the
//! box's centre (so every vertex starts inside). The run stops when the standard deviation of the
//! vertices' costs falls below `sd_tolerance` (converged) or after `max_iters` iterations. With
//! a `budget`, calls past it cost a constant and evaluate nothing, so an expensive objective
//! runs at most that often whatever the simplex does; the caller keeps the best point it saw.
//!
//! Written around argmin's `NelderMead` rather than replacing it: argmin has no bounds, no
//! failure policy and no evaluation budget, and the callers' seeded outputs depend on argmin's
//! exact moves, so those are kept and only the box, the failures and the counting are added here.

use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use argmin::core::{CostFunction, Executor, TerminationReason, TerminationStatus};
use argmin::solver::neldermead::NelderMead;

use crate::error::{Error, Result};

/// A cost at a point of the unit box (the point is always inside it); an `Err` is a failed
/// evaluation.
pub type Cost<'a> = dyn Fn(&[f64]) -> Result<f64> + Sync + 'a;

/// Evaluations of one search, counted over every run and over the caller's own evaluations (a
/// design, a grid, a profile), from any thread.
pub struct Counter<'a> {
    evaluations: AtomicUsize,
    failed: AtomicUsize,
    first_failure: Mutex<Option<String>>,
    started: Option<&'a (dyn Fn(usize) + Sync)>,
}

impl Default for Counter<'_> {
    fn default() -> Self {
        Counter::new()
    }
}

impl<'a> Counter<'a> {
    /// A counter at zero.
    pub fn new() -> Self {
        Counter {
            evaluations: AtomicUsize::new(0),
            failed: AtomicUsize::new(0),
            first_failure: Mutex::new(None),
            started: None,
        }
    }

    /// A counter that calls `progress` with the number of evaluations started so far as each
    /// one starts.
    pub fn with_progress(progress: &'a (dyn Fn(usize) + Sync)) -> Self {
        Counter {
            started: Some(progress),
            ..Counter::new()
        }
    }

    /// Runs `f` as one counted evaluation; an `Err` is also counted as a failure, and the first
    /// failure's message is kept.
    ///
    /// # Errors
    /// The error of `f`.
    pub fn evaluate<T>(&self, f: impl FnOnce() -> Result<T>) -> Result<T> {
        let n = self.evaluations.fetch_add(1, Ordering::Relaxed) + 1;
        if let Some(progress) = self.started {
            progress(n);
        }
        let r = f();
        if let Err(e) = &r {
            self.failed.fetch_add(1, Ordering::Relaxed);
            if let Ok(mut first) = self.first_failure.lock() {
                first.get_or_insert_with(|| e.to_string());
            }
        }
        r
    }

    /// Evaluations so far.
    pub fn evaluations(&self) -> usize {
        self.evaluations.load(Ordering::Relaxed)
    }

    /// Failed evaluations so far.
    pub fn failed(&self) -> usize {
        self.failed.load(Ordering::Relaxed)
    }

    /// The message of the first failure recorded, if any.
    pub fn first_failure(&self) -> Option<String> {
        self.first_failure.lock().ok().and_then(|f| f.clone())
    }
}

/// What a failed evaluation costs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Failure {
    /// The run stops with the error.
    Abort,
    /// The point costs this much plus its outside charge, as a successful one would.
    Charge(f64),
    /// The point costs exactly this much; its step outside is not charged.
    Flat(f64),
}

/// The options of one run. Each caller's values are its own; none is a default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Offset of each further initial vertex along its coordinate, towards the box's centre.
    pub step: f64,
    /// Convergence: standard deviation of the vertices' costs.
    pub sd_tolerance: f64,
    /// Most iterations.
    pub max_iters: u64,
    /// Cost per unit of L1 distance outside the box.
    pub outside_weight: f64,
    /// What a failed evaluation costs.
    pub failure: Failure,
    /// Most evaluations of this run, and the cost of every call past them (not evaluated, not
    /// counted).
    pub budget: Option<(usize, f64)>,
}

/// The end of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The best vertex, clamped into the box (`None` when argmin reports none).
    pub best: Option<Vec<f64>>,
    /// Its cost, outside charge included.
    pub cost: f64,
    /// The run converged by `sd_tolerance`.
    pub converged: bool,
    /// Why the run stopped, in argmin's words.
    pub reason: String,
}

/// `u` clamped into the unit box and its L1 distance outside it.
fn into_box(u: &[f64]) -> (Vec<f64>, f64) {
    let outside: f64 = u.iter().map(|v| (v - v.clamp(0.0, 1.0)).abs()).sum();
    (u.iter().map(|v| v.clamp(0.0, 1.0)).collect(), outside)
}

/// The cost the driver sees at `u` (inside or outside the box), as one evaluation counted by
/// `counter`, without a budget: `f` at `u` clamped into the box, plus the outside charge, a
/// failure costing what `options.failure` says.
///
/// # Errors
/// The error of `f` under [`Failure::Abort`].
pub fn cost(f: &Cost, counter: &Counter, options: &Options, u: &[f64]) -> Result<f64> {
    let (inside, outside) = into_box(u);
    match counter.evaluate(|| f(&inside)) {
        Ok(c) => Ok(c + options.outside_weight * outside),
        Err(e) => match options.failure {
            Failure::Abort => Err(e),
            Failure::Charge(c) => Ok(c + options.outside_weight * outside),
            Failure::Flat(c) => Ok(c),
        },
    }
}

/// One run as argmin sees it.
struct Run<'a> {
    f: &'a Cost<'a>,
    counter: &'a Counter<'a>,
    options: &'a Options,
    /// Calls so far, over budget or not.
    calls: Cell<usize>,
}

impl CostFunction for Run<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, u: &Vec<f64>) -> std::result::Result<f64, argmin::core::Error> {
        let n = self.calls.get();
        self.calls.set(n + 1);
        if let Some((most, over)) = self.options.budget {
            if n >= most {
                return Ok(over);
            }
        }
        cost(self.f, self.counter, self.options, u)
            .map_err(|e| argmin::core::Error::msg(e.to_string()))
    }
}

/// Minimises `f` over the unit box from `start` (inside it), counting every evaluation in
/// `counter`.
///
/// # Errors
/// [`Error::Invalid`] when argmin rejects the options or the run fails (under
/// [`Failure::Abort`], by a failed evaluation).
pub fn minimise(f: &Cost, counter: &Counter, start: &[f64], options: &Options) -> Result<Outcome> {
    let mut simplex = vec![start.to_vec()];
    for k in 0..start.len() {
        let mut p = start.to_vec();
        p[k] = if p[k] > 0.5 {
            p[k] - options.step
        } else {
            p[k] + options.step
        };
        simplex.push(p);
    }
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(options.sd_tolerance)
        .map_err(|e| Error::Invalid(e.to_string()))?;
    let run = Run {
        f,
        counter,
        options,
        calls: Cell::new(0),
    };
    let res = Executor::new(run, solver)
        .configure(|s| s.max_iters(options.max_iters))
        .run()
        .map_err(|e| Error::Invalid(format!("Nelder–Mead failed: {e}")))?;
    let status = &res.state.termination_status;
    Ok(Outcome {
        best: res.state.best_param.as_deref().map(|u| into_box(u).0),
        cost: res.state.best_cost,
        converged: matches!(
            status,
            TerminationStatus::Terminated(TerminationReason::SolverConverged)
        ),
        reason: status.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options(failure: Failure, budget: Option<(usize, f64)>) -> Options {
        Options {
            step: 0.1,
            sd_tolerance: 1e-12,
            max_iters: 500,
            outside_weight: 10.0,
            failure,
            budget,
        }
    }

    #[test]
    fn finds_a_known_minimum_inside_the_box() {
        let f = |u: &[f64]| Ok((u[0] - 0.3).powi(2) + 2.0 * (u[1] - 0.7).powi(2));
        let counter = Counter::new();
        let o = minimise(&f, &counter, &[0.9, 0.1], &options(Failure::Abort, None)).unwrap();
        let best = o.best.unwrap();
        assert!(
            (best[0] - 0.3).abs() < 1e-4 && (best[1] - 0.7).abs() < 1e-4,
            "{best:?}"
        );
        assert!(o.converged, "{}", o.reason);
        assert!(o.cost < 1e-8);
    }

    #[test]
    fn bounds_are_respected_and_the_minimum_on_a_face_is_found() {
        // The unconstrained minimum (1.4, 0.5) is outside: the best is on the face u₀ = 1, and f
        // is never called outside the box.
        let seen = Mutex::new(Vec::new());
        let f = |u: &[f64]| {
            seen.lock().unwrap().push(u.to_vec());
            Ok((u[0] - 1.4).powi(2) + (u[1] - 0.5).powi(2))
        };
        let counter = Counter::new();
        let o = minimise(&f, &counter, &[0.5, 0.5], &options(Failure::Abort, None)).unwrap();
        let best = o.best.unwrap();
        assert!(
            (best[0] - 1.0).abs() < 1e-4 && (best[1] - 0.5).abs() < 1e-3,
            "{best:?}"
        );
        let seen = seen.into_inner().unwrap();
        assert!(seen.iter().flatten().all(|v| (0.0..=1.0).contains(v)));
        // The counter counts every call of f.
        assert_eq!(counter.evaluations(), seen.len());
        assert_eq!(counter.failed(), 0);
    }

    #[test]
    fn the_outside_charge_is_added_to_the_clamped_cost() {
        let f = |u: &[f64]| Ok(u[0]);
        let counter = Counter::new();
        let o = options(Failure::Flat(7.0), None);
        assert_eq!(cost(&f, &counter, &o, &[1.5]).unwrap(), 1.0 + 10.0 * 0.5);
        assert_eq!(cost(&f, &counter, &o, &[-0.25]).unwrap(), 10.0 * 0.25);
        assert_eq!(counter.evaluations(), 2);
    }

    #[test]
    fn failures_are_counted_and_priced_by_the_policy() {
        let f = |u: &[f64]| -> Result<f64> { Err(Error::Invalid(format!("no at {}", u[0]))) };
        let counter = Counter::new();
        let at = [1.5];
        let charge = cost(&f, &counter, &options(Failure::Charge(7.0), None), &at).unwrap();
        assert_eq!(charge, 7.0 + 10.0 * 0.5);
        let flat = cost(&f, &counter, &options(Failure::Flat(7.0), None), &at).unwrap();
        assert_eq!(flat, 7.0);
        assert!(cost(&f, &counter, &options(Failure::Abort, None), &at).is_err());
        assert_eq!((counter.evaluations(), counter.failed()), (3, 3));
        assert_eq!(counter.first_failure().as_deref(), Some("no at 1"));
        // Aborting inside a run is an error of the run.
        let g = |u: &[f64]| -> Result<f64> {
            if u[0] < 0.2 {
                Err(Error::Invalid("too small".into()))
            } else {
                Ok(u[0])
            }
        };
        let e = minimise(&g, &Counter::new(), &[0.5], &options(Failure::Abort, None));
        assert!(e.unwrap_err().to_string().contains("too small"));
    }

    #[test]
    fn a_budget_stops_evaluating() {
        let f = |u: &[f64]| Ok((u[0] - 0.3).powi(2) + (u[1] - 0.6).powi(2));
        let counter = Counter::new();
        let o = options(Failure::Abort, Some((5, 1e6)));
        minimise(&f, &counter, &[0.9, 0.9], &o).unwrap();
        assert_eq!(counter.evaluations(), 5);
    }

    #[test]
    fn progress_reports_each_start() {
        let last = AtomicUsize::new(0);
        let p = |n: usize| last.store(n, Ordering::Relaxed);
        let counter = Counter::with_progress(&p);
        for _ in 0..3 {
            counter.evaluate(|| Ok(())).unwrap();
        }
        assert_eq!(last.load(Ordering::Relaxed), 3);
    }
}
