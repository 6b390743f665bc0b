//! The least-squares solve (steps 2 and 4–6 of [`super`]'s doc): the solver passes with the
//! blocks reweighted between them ([`passes`]), the profile search over the gating parameters
//! around bounded Levenberg–Marquardt ([`solve`]), the seeded multistart ([`best_start`]), and the
//! secant Jacobian the covariance is built on ([`linearise`]).
//!
//! Written here rather than taken from a crate because the gating parameters make the problem
//! only piecewise smooth: no least-squares crate profiles some parameters while it solves for the
//! others, or checks its Jacobian against a wider secant.

use nalgebra::DMatrix;

use super::lsq::{self, EvalError, LmOptions, Residuals};
use super::weighted::{rescale, weights, Counted};
use super::SigmaSource;
use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::numeric::stats::chi2_sf;

/// Runs the solver passes of `exp` on `counted`: one when every block's noise is known, else
/// two, the blocks of estimated noise rescaled in `scales` (and `counted` reweighted) by their
/// RMS residuals after the first. Only the first pass searches from several starts (`starts`,
/// default 8 when there are `gating` parameters, else 1), and every pass but the last profiles
/// the gating parameters on a coarse grid. With every noise known and a cost far in its χ² tail,
/// the first pass's scan is searched again from more starts with wider difference steps (the
/// rescue below). Returns the last pass's solution and the evaluations and failed evaluations of
/// all passes.
///
/// # Errors
/// [`Error::Invalid`] naming the experiment file when the model cannot be evaluated at the
/// initial (or first-pass) values.
pub(super) fn passes(
    exp: &Experiment,
    counted: &mut Counted<'_>,
    scales: &mut [f64],
    bounds: (&[f64], &[f64]),
    gating: &[usize],
    opts: &LmOptions,
) -> Result<(Solved, usize, usize)> {
    let blocks = counted.inner.objective.blocks();
    let mut total_evals = 0;
    let mut failed = 0;
    let passes = if blocks.iter().any(|b| b.source == SigmaSource::Estimated) {
        2
    } else {
        1
    };
    let mut report = None;
    let mut x0 = counted.inner.base.free_values();
    for pass in 0..passes {
        // Every pass but the last profiles the gating parameters on a coarse grid: it only has
        // to get the weights right, the last one gives the answer and the intervals.
        let points = if pass + 1 < passes {
            exp.fit.profile_points / 2 + 1
        } else {
            exp.fit.profile_points
        };
        // Only the first pass searches from several starts; a reweighting pass starts at its answer.
        let starts = if pass == 0 {
            exp.fit
                .starts
                .unwrap_or(if gating.is_empty() { 1 } else { 8 })
        } else {
            1
        };
        let (x_start, refined) = if starts > 1 {
            let (refined, e) = best_start(&*counted, &x0, bounds, gating, opts, starts, exp.seed);
            total_evals += e;
            (
                refined.first().cloned().unwrap_or_else(|| x0.clone()),
                refined,
            )
        } else {
            (x0.clone(), Vec::new())
        };
        // Each profile point is also fitted from the given values: the multistart's best point
        // was best with the gating parameters at its own random values, and from there a pinned
        // fit can settle in a local minimum of the others at the right gating value (a damping
        // 20 % low, RMS 1.27 where the given start reaches 1.05).
        let also = if pass == 0 && starts > 1 {
            vec![x0.clone()]
        } else {
            Vec::new()
        };
        let cannot = |e: EvalError| {
            Error::Invalid(format!(
                "{}: the model cannot be evaluated at the {} values: {e}",
                exp.path.display(),
                if pass == 0 { "initial" } else { "first-pass" }
            ))
        };
        let mut r =
            solve(&*counted, &x_start, &also, bounds, gating, opts, points).map_err(cannot)?;
        // With every block's noise known the cost is χ² on n − p degrees of freedom; one far in
        // its tail (p < 0.001) is a local minimum far more often than bad luck. The scan is then
        // searched again from the best refined starts too, with finite-difference steps of 1e-4
        // and 1e-2 of each value: on a stick–slip surface a √ε step sees one smooth piece, and
        // which wider step follows the trend into the right basin varies, so both are tried and
        // the best kept (a coverage replicate stuck at cost 136 where its truth scores 110 was
        // freed by either).
        let dof = counted.len().saturating_sub(x0.len()) as f64;
        let improbable = chi2_sf(r.cost, dof).is_some_and(|p| p < LOCAL_MINIMUM_P);
        if passes == 1 && starts > 1 && improbable {
            let mut wider = also.clone();
            wider.extend(refined.iter().skip(1).take(RESCUE_STARTS).cloned());
            for step in RESCUE_STEPS {
                let o = LmOptions {
                    rel_step: Some(step),
                    ..opts.clone()
                };
                let mut again = solve(&*counted, &x_start, &wider, bounds, gating, &o, points)
                    .map_err(cannot)?;
                // The loser's evaluations are spent; the winner's are counted below.
                if again.cost < r.cost {
                    std::mem::swap(&mut r, &mut again);
                }
                total_evals += again.evaluations;
                failed += again.failed_evaluations;
            }
        }
        total_evals += r.evaluations;
        failed += r.failed_evaluations;
        x0 = r.x.clone();
        if pass + 1 < passes {
            // Rescale each estimated block by its own RMS residual (in SI), then refit.
            rescale(blocks, scales, &r.residuals);
            counted.inner.weights = weights(blocks, scales);
        }
        report = Some(r);
    }
    let report = report.ok_or_else(|| Error::Invalid("no solver pass ran".into()))?;
    Ok((report, total_evals, failed))
}

/// The χ² upper-tail probability of a fit's cost below which, with every noise scale known, the
/// scan is searched again from every refined start.
const LOCAL_MINIMUM_P: f64 = 1e-3;
/// Refined starts beyond the best that the rescue of an improbable cost also scans from.
const RESCUE_STARTS: usize = 3;
/// Finite-difference steps (relative to each value) the rescue's scans take.
const RESCUE_STEPS: [f64; 2] = [1e-4, 1e-2];

/// A solved fit with the Jacobian the covariance is built on (step 6 of [`super`]'s doc).
pub(super) struct Linearised {
    /// The fit, its Jacobian now the 0.1 % secant one.
    pub(super) solved: Solved,
    /// Columns (indices into `solved.smooth`) where the secant and the solver's Jacobian
    /// disagree by more than a factor of 2.
    pub(super) rough: Vec<usize>,
    /// Smooth parameters (indices into the free parameters) whose column is exactly zero.
    pub(super) flat: Vec<usize>,
    /// The smooth parameters that are not flat: those the covariance is of.
    pub(super) keep: Vec<usize>,
    /// The Jacobian columns of `keep`, in that order.
    pub(super) jacobian: DMatrix<f64>,
    /// Residual evaluations the secant took.
    pub(super) evaluations: usize,
}

/// Replaces `solved`'s Jacobian by the secant one over 0.1 % of each value
/// ([`secant_jacobian`]) and leaves out the parameters whose column is exactly zero.
pub(super) fn linearise(f: &dyn Residuals, solved: Solved, bounds: (&[f64], &[f64])) -> Linearised {
    // The covariance is built on a secant Jacobian over 0.1 % of each value rather than the
    // solver's (√ε steps): the models are only piecewise smooth, and an infinitesimal step that
    // straddles a switch (a foot that now breaks loose at one sweep point) reports a jump as an
    // enormous slope, hence an absurdly small standard error. Where the two disagree the reader
    // is told.
    let (jac, rough) = secant_jacobian(
        f,
        &solved.x,
        &solved.smooth,
        bounds,
        &solved.residuals,
        &solved.jacobian,
    );
    let evaluations = 2 * solved.smooth.len();
    let solved = Solved {
        jacobian: jac,
        ..solved
    };
    // A smooth parameter whose Jacobian column is exactly zero does not move the residuals at
    // all near the optimum. Leaving it in would make JᵀJ singular and deny every other parameter
    // its interval; it is decoupled, so the covariance of the rest is exact without it.
    let flat: Vec<usize> = flat_columns(&solved.jacobian)
        .into_iter()
        .map(|c| solved.smooth[c])
        .collect();
    let keep: Vec<usize> = solved
        .smooth
        .iter()
        .copied()
        .filter(|j| !flat.contains(j))
        .collect();
    let cols: Vec<usize> = keep
        .iter()
        .filter_map(|j| solved.smooth.iter().position(|s| s == j))
        .collect();
    let jacobian = solved.jacobian.select_columns(cols.iter());
    Linearised {
        solved,
        rough,
        flat,
        keep,
        jacobian,
        evaluations,
    }
}

/// The residuals with some free parameters pinned: the reduced problem least squares sees while
/// the gating parameters are searched by their profiles.
struct Pinned<'a> {
    f: &'a dyn Residuals,
    /// (index in the full vector, value), ascending by index.
    fixed: Vec<(usize, f64)>,
    dim: usize,
}

impl Pinned<'_> {
    fn full(&self, reduced: &[f64]) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.dim);
        let mut it = reduced.iter();
        let mut fixed = self.fixed.iter().peekable();
        for i in 0..self.dim {
            match fixed.peek() {
                Some((j, v)) if *j == i => {
                    out.push(*v);
                    fixed.next();
                }
                _ => out.push(it.next().copied().unwrap_or(f64::NAN)),
            }
        }
        out
    }
    fn reduce(&self, full: &[f64]) -> Vec<f64> {
        (0..self.dim)
            .filter(|i| !self.fixed.iter().any(|(j, _)| j == i))
            .map(|i| full[i])
            .collect()
    }
}

impl Residuals for Pinned<'_> {
    fn len(&self) -> usize {
        self.f.len()
    }
    fn eval(&self, x: &[f64], out: &mut [f64]) -> std::result::Result<(), EvalError> {
        self.f.eval(&self.full(x), out)
    }
    fn jacobian(&self, x: &[f64]) -> Option<std::result::Result<DMatrix<f64>, EvalError>> {
        let kept: Vec<usize> = (0..self.dim)
            .filter(|i| !self.fixed.iter().any(|(j, _)| j == i))
            .collect();
        Some(
            self.f
                .jacobian(&self.full(x))?
                .map(|j| j.select_columns(kept.iter())),
        )
    }
}

/// One point of a profile: the pinned value, the least cost over the other parameters, and the
/// full parameter vector that reaches it.
#[derive(Debug, Clone)]
pub(super) struct ProfilePoint {
    pub(super) value: f64,
    pub(super) cost: f64,
    pub(super) x: Vec<f64>,
}

/// A solved fit in the full free-parameter space.
pub(super) struct Solved {
    /// All free parameters (SI).
    pub(super) x: Vec<f64>,
    /// Weighted residuals at `x`.
    pub(super) residuals: Vec<f64>,
    /// Jacobian columns of the smooth parameters, in the order of `smooth`.
    pub(super) jacobian: DMatrix<f64>,
    /// Indices (into the free parameters) that least squares varied.
    pub(super) smooth: Vec<usize>,
    /// Σ r² at `x`.
    pub(super) cost: f64,
    /// Why the last least-squares run stopped.
    pub(super) termination: lsq::Termination,
    /// Residual evaluations, the profiles' included, and how many of them failed.
    pub(super) evaluations: usize,
    pub(super) failed_evaluations: usize,
    /// Profiles of the gating parameters, by index.
    pub(super) profiles: Vec<(usize, Vec<ProfilePoint>)>,
}

/// Least squares over the smooth parameters with the `fixed` ones pinned, from `x` (full).
pub(super) fn pinned_fit(
    f: &dyn Residuals,
    x: &[f64],
    fixed: Vec<(usize, f64)>,
    (lower, upper): (&[f64], &[f64]),
    opts: &LmOptions,
) -> std::result::Result<(Vec<f64>, lsq::LsqReport), EvalError> {
    let pinned = Pinned {
        f,
        fixed,
        dim: x.len(),
    };
    let r = lsq::minimise(
        &pinned,
        &pinned.reduce(x),
        &pinned.reduce(lower),
        &pinned.reduce(upper),
        opts,
    )?;
    Ok((pinned.full(&r.x), r))
}

/// Fits the free parameters: bounded least squares over the smooth ones, and a profile search
/// over each *gating* one — a parameter the residuals are piecewise constant in, such as the
/// inchworm's static friction ratio, which only decides whether a foot breaks loose at a voltage
/// switch. A local method can neither move such a parameter (its finite differences are zero, or
/// spurious where a step straddles a switch) nor bound it; its profile — the least cost with it
/// pinned at each of `points` values across its bounds and the smooth parameters re-fitted — sees
/// across the steps, gives the best value at the scan's resolution, and gives its interval
/// (profile intervals: Venzon & Moolgavkar 1988). Several gating parameters are profiled in turn,
/// twice round. Each point is fitted from `x0` and from each of `also_from`, and keeps the
/// lowest cost.
pub(super) fn solve(
    f: &dyn Residuals,
    x0: &[f64],
    also_from: &[Vec<f64>],
    bounds: (&[f64], &[f64]),
    gating: &[usize],
    opts: &LmOptions,
    points: usize,
) -> std::result::Result<Solved, EvalError> {
    use rayon::prelude::*;
    let (lower, upper) = bounds;
    let mut x = x0.to_vec();
    let mut evals = 0;
    let mut failed = 0;
    let mut profiles: Vec<(usize, Vec<ProfilePoint>)> = Vec::new();
    let rounds = if gating.len() > 1 { 2 } else { 1 };
    for _ in 0..rounds {
        for &g in gating {
            let (lo, hi) = (lower[g], upper[g]);
            if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                continue;
            }
            let log = lo > 0.0 && hi / lo > 10.0;
            let n = points.max(2);
            let runs: Vec<(Option<ProfilePoint>, usize, usize)> = (0..n)
                .into_par_iter()
                .map(|i| {
                    let u = i as f64 / (n - 1) as f64;
                    let value = if log {
                        (lo.ln() + u * (hi.ln() - lo.ln())).exp()
                    } else {
                        lo + u * (hi - lo)
                    };
                    let fixed: Vec<(usize, f64)> = gating
                        .iter()
                        .map(|&k| (k, if k == g { value } else { x[k] }))
                        .collect();
                    let mut best: Option<ProfilePoint> = None;
                    let (mut evals, mut failed) = (0, 0);
                    for from in std::iter::once(&x).chain(also_from) {
                        match pinned_fit(f, from, fixed.clone(), bounds, opts) {
                            Ok((full, r)) => {
                                evals += r.evaluations;
                                failed += r.failed_evaluations;
                                // Ties keep the first start, so the answer is the same
                                // whichever finishes first.
                                if best.as_ref().is_none_or(|b| r.cost < b.cost) {
                                    best = Some(ProfilePoint {
                                        value,
                                        cost: r.cost,
                                        x: full,
                                    });
                                }
                            }
                            Err(_) => {
                                evals += 1;
                                failed += 1;
                            }
                        }
                    }
                    (best, evals, failed)
                })
                .collect();
            evals += runs.iter().map(|r| r.1).sum::<usize>();
            failed += runs.iter().map(|r| r.2).sum::<usize>();
            let prof: Vec<ProfilePoint> = runs.into_iter().filter_map(|r| r.0).collect();
            // Ties keep the lower value, so the answer does not depend on thread timing.
            if let Some(best) = prof.iter().min_by(|a, b| a.cost.total_cmp(&b.cost)) {
                x = best.x.clone();
            }
            profiles.retain(|(k, _)| *k != g);
            profiles.push((g, prof));
        }
    }
    let fixed: Vec<(usize, f64)> = gating.iter().map(|&k| (k, x[k])).collect();
    let smooth: Vec<usize> = (0..x.len()).filter(|i| !gating.contains(i)).collect();
    if smooth.is_empty() {
        let mut r = vec![0.0; f.len()];
        f.eval(&x, &mut r)?;
        let cost = r.iter().map(|v| v * v).sum();
        return Ok(Solved {
            x,
            residuals: r,
            jacobian: DMatrix::zeros(f.len(), 0),
            smooth,
            cost,
            termination: lsq::Termination::Xtol,
            evaluations: evals + 1,
            failed_evaluations: failed,
            profiles,
        });
    }
    let (x, r) = pinned_fit(f, &x, fixed, bounds, opts)?;
    Ok(Solved {
        x,
        residuals: r.residuals,
        jacobian: r.jacobian,
        smooth,
        cost: r.cost,
        termination: r.termination,
        evaluations: evals + r.evaluations,
        failed_evaluations: failed + r.failed_evaluations,
        profiles,
    })
}

/// The best of `n` starting points after least squares with the gating parameters pinned: `x0`
/// and `n − 1` points from `StdRng(seed)`, each smooth parameter log-uniform within a factor of 3
/// of its given value (uniform within ±50 % of the bound range when the value is 0 or negative)
/// and each gating parameter uniform in its bounds, all clamped to the bounds. The starts are
/// refined in parallel. Returns the refined points, best first (ties keep the earlier start, so
/// thread timing cannot change the answer; empty when nothing could be evaluated), and the
/// evaluations.
fn best_start(
    f: &dyn Residuals,
    x0: &[f64],
    bounds: (&[f64], &[f64]),
    gating: &[usize],
    opts: &LmOptions,
    n: usize,
    seed: u64,
) -> (Vec<Vec<f64>>, usize) {
    use rand::{Rng, SeedableRng};
    use rayon::prelude::*;
    let (lower, upper) = bounds;
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut starts = vec![x0.to_vec()];
    for _ in 1..n {
        starts.push(
            (0..x0.len())
                .map(|j| {
                    let u: f64 = rng.random();
                    let (lo, hi) = (lower[j], upper[j]);
                    let v = if gating.contains(&j) && lo.is_finite() && hi.is_finite() {
                        lo + u * (hi - lo)
                    } else if x0[j] > 0.0 {
                        x0[j] * 3f64.powf(2.0 * u - 1.0)
                    } else if (hi - lo).is_finite() {
                        x0[j] + (u - 0.5) * (hi - lo)
                    } else {
                        x0[j] + (u - 0.5)
                    };
                    v.clamp(lo, hi)
                })
                .collect(),
        );
    }
    let runs: Vec<Option<(Vec<f64>, f64, usize)>> = starts
        .par_iter()
        .map(|x| {
            let fixed = gating.iter().map(|&k| (k, x[k])).collect();
            pinned_fit(f, x, fixed, bounds, opts)
                .ok()
                .map(|(full, r)| (full, r.cost, r.evaluations))
        })
        .collect();
    let evals = runs.iter().flatten().map(|r| r.2).sum();
    // Sorted by cost, ties in start order (a stable sort), so thread timing cannot reorder them.
    let mut refined: Vec<(Vec<f64>, f64)> =
        runs.into_iter().flatten().map(|r| (r.0, r.1)).collect();
    refined.sort_by(|a, b| a.1.total_cmp(&b.1));
    (refined.into_iter().map(|r| r.0).collect(), evals)
}

/// Central secant derivatives of `f` over 0.1 % of each smooth parameter's value (or of its
/// bound range when the value is 0), one-sided inside the bounds, evaluated in parallel. Returns
/// the Jacobian and the columns (indices into `smooth`) where it differs from `fine` by more than
/// a factor of 2 in norm.
fn secant_jacobian(
    f: &dyn Residuals,
    x: &[f64],
    smooth: &[usize],
    (lower, upper): (&[f64], &[f64]),
    r0: &[f64],
    fine: &DMatrix<f64>,
) -> (DMatrix<f64>, Vec<usize>) {
    use rayon::prelude::*;
    let n = f.len();
    let cols: Vec<Option<Vec<f64>>> = smooth
        .par_iter()
        .map(|&j| {
            let range = upper[j] - lower[j];
            let h = if x[j] != 0.0 {
                1e-3 * x[j].abs()
            } else if range.is_finite() {
                1e-3 * range
            } else {
                1e-6
            };
            let (a, b) = ((x[j] - h).max(lower[j]), (x[j] + h).min(upper[j]));
            if b <= a {
                return None;
            }
            let at = |v: f64| -> Option<Vec<f64>> {
                if v == x[j] {
                    return Some(r0.to_vec());
                }
                let mut y = x.to_vec();
                y[j] = v;
                let mut r = vec![0.0; n];
                f.eval(&y, &mut r).ok().map(|()| r)
            };
            let (ra, rb) = (at(a)?, at(b)?);
            Some(ra.iter().zip(&rb).map(|(p, q)| (q - p) / (b - a)).collect())
        })
        .collect();
    let mut jac = fine.clone();
    let mut rough = Vec::new();
    for (c, col) in cols.into_iter().enumerate() {
        if let Some(col) = col {
            let secant = nalgebra::DVector::from_vec(col);
            let (ns, nf) = (secant.norm(), fine.column(c).norm());
            if ns > 2.0 * nf || nf > 2.0 * ns {
                rough.push(c);
            }
            jac.set_column(c, &secant);
        }
    }
    (jac, rough)
}

/// Indices of the Jacobian's all-zero columns: parameters the residuals do not move with at all.
fn flat_columns(jac: &DMatrix<f64>) -> Vec<usize> {
    (0..jac.ncols())
        .filter(|&j| jac.column(j).iter().all(|v| *v == 0.0))
        .collect()
}
