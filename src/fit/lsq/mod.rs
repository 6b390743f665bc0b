//! Bounded nonlinear least squares: a trust-region Levenberg–Marquardt with box bounds.
//!
//! Minimises `Σ rᵢ(x)²` subject to `lower ≤ x ≤ upper` for a residual function that is only
//! available as values (a model integration), so the Jacobian is taken by finite differences.
//!
//! # Formulation
//! The outer loop is MINPACK's `lmder` (Moré 1978, "The Levenberg–Marquardt algorithm:
//! implementation and theory", LNM 630): at the current point `x` with residuals `r` and
//! Jacobian `J`, the step `s` minimises the linear model `‖r + J s‖²` inside the scaled trust
//! region `‖D s‖ ≤ Δ`; the ratio `ρ` of actual to predicted reduction decides whether the step is
//! taken and how `Δ` changes (shrink for `ρ < 0.25` with Moré's quadratic-interpolation factor,
//! grow for `ρ > 0.75`). Moré's choices kept here:
//! - Scaling `D = diag(dⱼ)`, `dⱼ` the largest Jacobian column norm seen so far (MINPACK
//!   `mode = 1`). This makes the iteration invariant to the units of each parameter, which matters
//!   for model parameters such as 2e-3 m next to 25 N/m.
//! - The convergence tests on relative reduction (`ftol`), step size relative to `‖D x‖`
//!   (`xtol`), and the cosine between `r` and each Jacobian column (`gtol`).
//!
//! The subproblem is solved through the SVD of `J D⁻¹` rather than MINPACK's QR and `lmpar`:
//! with `J D⁻¹ = U Σ Vᵀ` and `β = Uᵀ r`, the scaled step is `z(λ) = −V diag(σᵢβᵢ/(σᵢ² + λ))`
//! and `λ ≥ 0` solves `‖z(λ)‖ = Δ` by a safeguarded Newton iteration on `1/Δ − 1/‖z(λ)‖`
//! (Moré 1978 §5; Nocedal & Wright 2006, ch. 4.3 and 10.3). The problems here have few
//! parameters and expensive residuals, so an SVD per trial step costs nothing, and it handles a
//! rank-deficient `J` (a pseudo-inverse with a relative threshold) without special cases.
//!
//! # Bounds
//! Bounds are handled by projection with an active set, not by a variable transform, so the
//! returned Jacobian (and any covariance built from it) is of the parameters themselves. At each
//! iteration a parameter at a bound whose steepest-descent direction points out of the box is
//! *active*: it is held fixed while the step is computed for the free ones. The trial point is
//! the projection of `x + s` onto the box, and the predicted reduction is evaluated for the step
//! actually taken, so a clipped step is judged honestly. Because `D` is diagonal, a short enough
//! projected step is a descent direction, so shrinking `Δ` always ends a run of rejections. The
//! gradient test (`gtol`) ignores active parameters (first-order conditions for a box).
//! [`LsqReport::at_bound`] says which parameters end exactly at a bound.
//!
//! # Finite differences
//! Residuals that supply their own Jacobian ([`Residuals::jacobian`]) are differentiated by it,
//! one evaluation per Jacobian; for the others, forward differences by default, central on
//! request; the step for parameter `j` is
//! `hⱼ = √ε · max(|xⱼ|, typⱼ)` (`∛ε` for central), with `typⱼ` one hundredth of `|x0ⱼ|` (or of
//! the bound width when `x0ⱼ = 0`, else 1) so a parameter passing through zero keeps a sensible
//! step. A step that would leave the box is taken on the other side; one whose evaluation fails
//! is retried on the other side and then with a step 100 times smaller. Columns are evaluated in
//! parallel with rayon; each column is its own computation and they are assembled in index order,
//! so the result does not depend on thread scheduling.
//!
//! # Failed evaluations
//! A residual evaluation may fail at a trial point (an ODE that blows up) or return a non-finite
//! value: it is counted in [`LsqReport::failed_evaluations`] and treated as a rejected step
//! (`Δ` shrinks to a quarter of the step). Only a failure at `x0` is an error.
//!
//! # Why hand-written
//! The `levenberg-marquardt` crate (0.15) is a MINPACK port without bounds or a finite-difference
//! Jacobian and would need its internals to add an active set; argmin 0.11 has no
//! Levenberg–Marquardt and no bounds in its gradient solvers.
//!
//! # Layout
//! This file holds the interface, the outer iteration ([`minimise`]) and its bookkeeping;
//! `jacobian` takes the finite-difference Jacobian and `step` solves the trust-region
//! subproblem (the SVD and Moré's λ iteration).

mod jacobian;
mod step;

use std::fmt;

use nalgebra::{DMatrix, DVector};

use jacobian::FiniteDiff;
use step::trust_region_step;

/// A residual evaluation that failed at one point (message says why).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EvalError(pub String);

impl fmt::Display for EvalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for EvalError {}

/// A vector of residuals `r(x)` whose sum of squares is minimised.
///
/// `Sync` because Jacobian columns are evaluated from several threads at once; `eval` must be a
/// pure function of `x` for the fit to be reproducible.
pub trait Residuals: Sync {
    /// Number of residuals; fixed for the lifetime of the object.
    fn len(&self) -> usize;

    /// Whether there are no residuals (a fit then has nothing to match).
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Writes `r(x)` into `out` (of length [`Residuals::len`]).
    ///
    /// # Errors
    /// [`EvalError`] when the residuals cannot be computed at `x` (e.g. the model integration
    /// failed); the fitter rejects that point.
    fn eval(&self, x: &[f64], out: &mut [f64]) -> Result<(), EvalError>;

    /// The Jacobian ∂r/∂x at `x` (`len × x.len()`), for residuals that can differentiate
    /// themselves (a simulation with forward sensitivities); `None`, the default, has the solver
    /// take finite differences. A capability in the argmin style: the solver asks, and falls
    /// back to differences when the answer is `None`, an error, or not finite.
    fn jacobian(&self, _x: &[f64]) -> Option<Result<DMatrix<f64>, EvalError>> {
        None
    }
}

/// Stopping rules and difference scheme for [`minimise`].
#[derive(Debug, Clone, PartialEq)]
pub struct LmOptions {
    /// Budget of residual evaluations (including Jacobian columns); checked before each trial step.
    pub max_evals: usize,
    /// Stop when actual and predicted relative reductions of `Σ r²` are both below this.
    pub ftol: f64,
    /// Stop when the step (or trust region) is below `xtol · ‖D x‖` in the scaled norm.
    pub xtol: f64,
    /// Stop when every free Jacobian column makes a cosine below this with `r`.
    pub gtol: f64,
    /// Central differences (2 evaluations per column, more accurate) instead of forward ones.
    pub central_diff: bool,
    /// Forward-difference step relative to each value, when wider than the default √ε: for a
    /// residual that is only piecewise smooth (a stick–slip switch at some data points), a
    /// derivative over √ε sees one smooth piece, while one over a wider step follows the trend
    /// across the pieces that the solver has to descend.
    pub rel_step: Option<f64>,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            max_evals: 2000,
            ftol: 1e-10,
            xtol: 1e-10,
            gtol: 1e-10,
            central_diff: false,
            rel_step: None,
        }
    }
}

/// Why [`minimise`] stopped.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Termination {
    /// Relative reduction of the cost (actual and predicted) fell below `ftol`.
    Ftol,
    /// The step fell below `xtol` relative to the scaled parameter norm.
    Xtol,
    /// The residual is orthogonal to every free Jacobian column to within `gtol`.
    Gtol,
    /// The residuals are exactly zero.
    ZeroResidual,
    /// The evaluation budget `max_evals` ran out first.
    MaxEvals,
    /// No further reduction possible at machine precision (trust region or reductions below ε),
    /// while the tolerances asked for more.
    Stalled,
    /// The Jacobian column of this parameter could not be evaluated at the current point on
    /// either side; its column in the report is zero.
    JacobianFailed {
        /// Index of the parameter.
        param: usize,
    },
}

impl Termination {
    /// Whether this is a convergence criterion (as opposed to running out of budget or progress).
    pub fn converged(&self) -> bool {
        matches!(
            self,
            Termination::Ftol | Termination::Xtol | Termination::Gtol | Termination::ZeroResidual
        )
    }
}

impl fmt::Display for Termination {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Termination::Ftol => {
                f.write_str("converged: relative reduction of the cost below ftol")
            }
            Termination::Xtol => f.write_str("converged: relative step size below xtol"),
            Termination::Gtol => {
                f.write_str("converged: residuals orthogonal to the Jacobian within gtol")
            }
            Termination::ZeroResidual => f.write_str("converged: residuals are exactly zero"),
            Termination::MaxEvals => {
                f.write_str("not converged: evaluation budget (max_evals) exhausted")
            }
            Termination::Stalled => {
                f.write_str("not converged: no further progress possible at machine precision")
            }
            Termination::JacobianFailed { param } => write!(
                f,
                "not converged: Jacobian column of parameter {param} could not be evaluated"
            ),
        }
    }
}

/// Which bound a parameter sits on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoundSide {
    /// `x == lower`.
    Lower,
    /// `x == upper`.
    Upper,
}

/// Result of [`minimise`]: the final point and everything needed to judge it.
#[derive(Debug, Clone)]
pub struct LsqReport {
    /// Final parameters.
    pub x: Vec<f64>,
    /// Residuals at `x`.
    pub residuals: Vec<f64>,
    /// Finite-difference Jacobian at `x`, `n × p`.
    pub jacobian: DMatrix<f64>,
    /// `Σ r²` at `x`.
    pub cost: f64,
    /// Residual evaluations made, including Jacobian columns and failed ones.
    pub evaluations: usize,
    /// Accepted steps.
    pub iterations: usize,
    /// Evaluations that failed or returned non-finite values.
    pub failed_evaluations: usize,
    /// Why the iteration stopped.
    pub termination: Termination,
    /// For each parameter, the bound it ends exactly on, if any.
    pub at_bound: Vec<Option<BoundSide>>,
}

/// Steps with `ρ` below this are rejected (MINPACK's 1e-4).
const ACCEPT_RATIO: f64 = 1e-4;
/// Initial trust region as a multiple of `‖D x0‖` (MINPACK's `factor`).
const INITIAL_FACTOR: f64 = 100.0;

/// Minimises `Σ r(x)²` over the box `lower ≤ x ≤ upper`, starting from `x0`.
///
/// Bounds may be infinite; `lower[j] == upper[j]` fixes parameter `j`. The evaluation budget is
/// checked before each trial step, and the Jacobian at the final point is always computed, so
/// `evaluations` may exceed `max_evals` by one Jacobian (`p`, or `2p` central). With no
/// parameters (`p = 0`) the residuals at `x0` are returned with [`Termination::Gtol`].
///
/// # Errors
/// [`EvalError`] if the lengths of `x0`, `lower`, `upper` differ, a bound or `x0` is NaN,
/// `lower > upper`, `x0` lies outside the box, there are no residuals, an option is invalid, or
/// the residuals (or a whole Jacobian column) cannot be evaluated at `x0`.
pub fn minimise(
    f: &dyn Residuals,
    x0: &[f64],
    lower: &[f64],
    upper: &[f64],
    opts: &LmOptions,
) -> Result<LsqReport, EvalError> {
    check_input(f, x0, lower, upper, opts)?;
    let p = x0.len();
    let n = f.len();
    let typ: Vec<f64> = (0..p)
        .map(|j| typical_scale(x0[j], lower[j], upper[j]))
        .collect();
    let fd = FiniteDiff {
        f,
        lower,
        upper,
        typ: &typ,
        central: opts.central_diff,
        rel_step: opts.rel_step,
    };
    let mut counts = Counts::default();

    let mut x = x0.to_vec();
    counts.evaluations += 1;
    let mut r = eval_checked(f, &x, n)
        .map_err(|e| EvalError(format!("residuals cannot be evaluated at x0: {e}")))?;
    let mut cost = r.norm_squared();
    let jac0 = fd.jacobian(&x, &r, &mut counts);
    let mut jac = match jac0 {
        Ok(j) => j,
        Err((_, param)) => {
            return Err(EvalError(format!(
                "Jacobian column of parameter {param} cannot be evaluated at x0 on either side"
            )))
        }
    };
    if p == 0 {
        return Ok(report(
            x,
            r,
            jac,
            lower,
            upper,
            counts,
            0,
            Termination::Gtol,
        ));
    }

    let mut diag = vec![0.0; p];
    let mut delta = 0.0;
    let mut iterations = 0;
    let mut first = true;

    let termination = 'outer: loop {
        if cost == 0.0 {
            break Termination::ZeroResidual;
        }
        let g = jac.tr_mul(&r);
        let col_norms: Vec<f64> = jac.column_iter().map(|c| c.norm()).collect();
        let free: Vec<bool> = (0..p)
            .map(|j| {
                let fixed = lower[j] == upper[j];
                let out_low = x[j] <= lower[j] && g[j] > 0.0;
                let out_high = x[j] >= upper[j] && g[j] < 0.0;
                !(fixed || out_low || out_high)
            })
            .collect();
        let fnorm = cost.sqrt();
        let gnorm = (0..p)
            .filter(|&j| free[j] && col_norms[j] > 0.0)
            .map(|j| (g[j] / (col_norms[j] * fnorm)).abs())
            .fold(0.0, f64::max);
        if gnorm <= opts.gtol {
            break Termination::Gtol;
        }
        for j in 0..p {
            let c = if col_norms[j] > 0.0 {
                col_norms[j]
            } else {
                1.0
            };
            diag[j] = if first { c } else { diag[j].max(c) };
        }
        if first {
            let xnorm = scaled_norm(&diag, &x);
            delta = if xnorm > 0.0 {
                INITIAL_FACTOR * xnorm
            } else {
                INITIAL_FACTOR
            };
        }

        // Inner loop: trial steps from the same x until one is accepted or a test stops.
        loop {
            if counts.evaluations >= opts.max_evals {
                break 'outer Termination::MaxEvals;
            }
            let Some(step) = trust_region_step(&jac, &r, &free, &diag, delta) else {
                break 'outer Termination::Stalled;
            };
            let trial: Vec<f64> = (0..p)
                .map(|j| (x[j] + step[j]).clamp(lower[j], upper[j]))
                .collect();
            let s = DVector::from_iterator(p, (0..p).map(|j| trial[j] - x[j]));
            let pnorm = scaled_norm(&diag, s.as_slice());
            if pnorm == 0.0 {
                break 'outer Termination::Stalled;
            }
            if first {
                delta = delta.min(pnorm);
            }
            counts.evaluations += 1;
            let outcome = eval_checked(f, &trial, n);

            let mut accepted = false;
            let mut small_reduction = None;
            match outcome {
                Err(_) => {
                    counts.failed_evaluations += 1;
                    delta = 0.25 * delta.min(pnorm);
                }
                Ok(r_trial) => {
                    let cost_trial = r_trial.norm_squared();
                    let actred = if cost_trial < 100.0 * cost {
                        1.0 - cost_trial / cost
                    } else {
                        -1.0
                    };
                    let js = &jac * &s;
                    let gs = g.dot(&s);
                    // Predicted reduction of the linear model for the step actually taken:
                    // ‖r‖² − ‖r + J s‖² = −(2 gᵀs + ‖J s‖²).
                    let prered = -(2.0 * gs + js.norm_squared()) / cost;
                    let dirder = gs / cost;
                    let ratio = if prered > 0.0 { actred / prered } else { 0.0 };
                    if ratio <= 0.25 {
                        let mut temp = if actred >= 0.0 {
                            0.5
                        } else {
                            0.5 * dirder / (dirder + 0.5 * actred)
                        };
                        if cost_trial >= 100.0 * cost || temp.is_nan() || temp < 0.1 {
                            temp = 0.1;
                        }
                        delta = temp * delta.min(10.0 * pnorm);
                    } else if ratio >= 0.75 {
                        delta = delta.max(2.0 * pnorm);
                    }
                    if ratio >= ACCEPT_RATIO {
                        accepted = true;
                        x = trial;
                        r = r_trial;
                        cost = cost_trial;
                        iterations += 1;
                    }
                    small_reduction = Some((actred.abs(), prered, ratio));
                }
            }
            first = false;
            let xnorm = scaled_norm(&diag, &x);
            let ftol_met = small_reduction
                .is_some_and(|(a, p, rho)| a <= opts.ftol && p <= opts.ftol && rho <= 2.0);
            let eps_met = small_reduction
                .is_some_and(|(a, p, rho)| a <= f64::EPSILON && p <= f64::EPSILON && rho <= 2.0);
            let stop = if ftol_met {
                Some(Termination::Ftol)
            } else if delta <= opts.xtol * xnorm || (accepted && pnorm <= opts.xtol * xnorm) {
                Some(Termination::Xtol)
            } else if eps_met || delta <= f64::EPSILON * xnorm {
                Some(Termination::Stalled)
            } else {
                None
            };
            if let Some(t) = stop {
                if accepted {
                    // The Jacobian in the report must be the one at the final x.
                    return finish(&fd, x, r, lower, upper, counts, iterations, t);
                }
                break 'outer t;
            }
            if accepted {
                break;
            }
        }

        match fd.jacobian(&x, &r, &mut counts) {
            Ok(j) => jac = j,
            Err((j, param)) => {
                return Ok(report(
                    x,
                    r,
                    j,
                    lower,
                    upper,
                    counts,
                    iterations,
                    Termination::JacobianFailed { param },
                ));
            }
        }
    };
    Ok(report(
        x,
        r,
        jac,
        lower,
        upper,
        counts,
        iterations,
        termination,
    ))
}

/// Evaluation counters shared by the iteration and the Jacobian.
#[derive(Debug, Default, Clone, Copy)]
struct Counts {
    evaluations: usize,
    failed_evaluations: usize,
}

#[allow(clippy::too_many_arguments)]
fn finish(
    fd: &FiniteDiff<'_>,
    x: Vec<f64>,
    r: DVector<f64>,
    lower: &[f64],
    upper: &[f64],
    mut counts: Counts,
    iterations: usize,
    termination: Termination,
) -> Result<LsqReport, EvalError> {
    let (jac, termination) = match fd.jacobian(&x, &r, &mut counts) {
        Ok(j) => (j, termination),
        Err((j, param)) => (j, Termination::JacobianFailed { param }),
    };
    Ok(report(
        x,
        r,
        jac,
        lower,
        upper,
        counts,
        iterations,
        termination,
    ))
}

#[allow(clippy::too_many_arguments)]
fn report(
    x: Vec<f64>,
    r: DVector<f64>,
    jacobian: DMatrix<f64>,
    lower: &[f64],
    upper: &[f64],
    counts: Counts,
    iterations: usize,
    termination: Termination,
) -> LsqReport {
    let at_bound = x
        .iter()
        .zip(lower.iter().zip(upper))
        .map(|(&xj, (&l, &u))| {
            if xj == l {
                Some(BoundSide::Lower)
            } else if xj == u {
                Some(BoundSide::Upper)
            } else {
                None
            }
        })
        .collect();
    let cost = r.norm_squared();
    LsqReport {
        x,
        residuals: r.as_slice().to_vec(),
        jacobian,
        cost,
        evaluations: counts.evaluations,
        iterations,
        failed_evaluations: counts.failed_evaluations,
        termination,
        at_bound,
    }
}

fn check_input(
    f: &dyn Residuals,
    x0: &[f64],
    lower: &[f64],
    upper: &[f64],
    opts: &LmOptions,
) -> Result<(), EvalError> {
    let p = x0.len();
    if lower.len() != p || upper.len() != p {
        return Err(EvalError(format!(
            "length mismatch: x0 has {p} parameters, lower {}, upper {}",
            lower.len(),
            upper.len()
        )));
    }
    if f.is_empty() {
        return Err(EvalError("the residual function has no residuals".into()));
    }
    for j in 0..p {
        let (x, l, u) = (x0[j], lower[j], upper[j]);
        if l.is_nan() || u.is_nan() || l > u || l == f64::INFINITY || u == f64::NEG_INFINITY {
            return Err(EvalError(format!(
                "parameter {j}: invalid bounds [{l}, {u}]"
            )));
        }
        if !x.is_finite() || x < l || x > u {
            return Err(EvalError(format!(
                "parameter {j}: x0 = {x} is outside its bounds [{l}, {u}]"
            )));
        }
    }
    let tols = [
        ("ftol", opts.ftol),
        ("xtol", opts.xtol),
        ("gtol", opts.gtol),
    ];
    for (name, v) in tols {
        if !(v.is_finite() && v >= 0.0) {
            return Err(EvalError(format!(
                "option {name} = {v} must be finite and >= 0"
            )));
        }
    }
    if opts.max_evals == 0 {
        return Err(EvalError("option max_evals must be at least 1".into()));
    }
    Ok(())
}

/// The scale below which a parameter's difference step does not shrink (see module docs).
fn typical_scale(x0: f64, lower: f64, upper: f64) -> f64 {
    let width = upper - lower;
    if x0 != 0.0 {
        1e-2 * x0.abs()
    } else if width.is_finite() && width > 0.0 {
        1e-2 * width
    } else {
        1.0
    }
}

fn scaled_norm(diag: &[f64], v: &[f64]) -> f64 {
    diag.iter()
        .zip(v)
        .map(|(d, x)| (d * x) * (d * x))
        .sum::<f64>()
        .sqrt()
}

/// Evaluates the residuals, turning non-finite values into a failure.
fn eval_checked(f: &dyn Residuals, x: &[f64], n: usize) -> Result<DVector<f64>, EvalError> {
    let mut out = vec![0.0; n];
    f.eval(x, &mut out)?;
    if let Some(i) = out.iter().position(|v| !v.is_finite()) {
        return Err(EvalError(format!(
            "residual {i} is not finite ({})",
            out[i]
        )));
    }
    Ok(DVector::from_vec(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Residuals `model(x, t_i) − y_i` for a closure model over tabulated data.
    struct Curve<F: Fn(&[f64], f64) -> f64 + Sync> {
        t: Vec<f64>,
        y: Vec<f64>,
        model: F,
    }

    impl<F: Fn(&[f64], f64) -> f64 + Sync> Residuals for Curve<F> {
        fn len(&self) -> usize {
            self.t.len()
        }
        fn eval(&self, x: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
            for ((o, &t), &y) in out.iter_mut().zip(&self.t).zip(&self.y) {
                *o = (self.model)(x, t) - y;
            }
            Ok(())
        }
    }

    /// Residuals given directly as a function of x.
    struct Direct<F: Fn(&[f64]) -> Result<Vec<f64>, EvalError> + Sync> {
        n: usize,
        f: F,
    }

    impl<F: Fn(&[f64]) -> Result<Vec<f64>, EvalError> + Sync> Residuals for Direct<F> {
        fn len(&self) -> usize {
            self.n
        }
        fn eval(&self, x: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
            let v = (self.f)(x)?;
            out.copy_from_slice(&v);
            Ok(())
        }
    }

    const INF: f64 = f64::INFINITY;

    fn free(p: usize) -> (Vec<f64>, Vec<f64>) {
        (vec![-INF; p], vec![INF; p])
    }

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    fn rosenbrock() -> Direct<impl Fn(&[f64]) -> Result<Vec<f64>, EvalError> + Sync> {
        Direct {
            n: 2,
            f: |x: &[f64]| Ok(vec![10.0 * (x[1] - x[0] * x[0]), 1.0 - x[0]]),
        }
    }

    #[test]
    fn linear_model_matches_normal_equations() {
        let t: Vec<f64> = (0..12).map(|i| i as f64 * 0.5).collect();
        let y: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(i, &t)| {
                1.5 + 0.8 * t + if i % 2 == 0 { 0.13 } else { -0.11 } * (i as f64).sqrt()
            })
            .collect();
        let n = t.len() as f64;
        let (st, sy) = (t.iter().sum::<f64>(), y.iter().sum::<f64>());
        let stt = t.iter().map(|v| v * v).sum::<f64>();
        let sty = t.iter().zip(&y).map(|(a, b)| a * b).sum::<f64>();
        let b = (n * sty - st * sy) / (n * stt - st * st);
        let a = (sy - b * st) / n;
        let curve = Curve {
            t: t.clone(),
            y,
            model: |x: &[f64], t| x[0] + x[1] * t,
        };
        let (lo, hi) = free(2);
        let rep = minimise(&curve, &[0.0, 0.0], &lo, &hi, &LmOptions::default()).unwrap();
        assert!(rep.termination.converged(), "{}", rep.termination);
        // Forward differences of residuals ~6 with h ~ 1.5e-8 carry ~1e-7 relative error in J,
        // and with a nonzero residual that error moves the fixed point Jᵀr = 0 by ~1e-8.
        assert!((rep.x[0] - a).abs() < 1e-7, "{} vs {a}", rep.x[0]);
        assert!((rep.x[1] - b).abs() < 1e-7, "{} vs {b}", rep.x[1]);
        // The Jacobian of a linear model is [1, t_i] exactly (up to difference rounding).
        for (i, &ti) in t.iter().enumerate() {
            assert!((rep.jacobian[(i, 0)] - 1.0).abs() < 1e-6);
            assert!((rep.jacobian[(i, 1)] - ti).abs() < 1e-6);
        }
        // Central differences (h ~ 6e-6) are accurate to ~1e-10.
        let central = LmOptions {
            central_diff: true,
            ..LmOptions::default()
        };
        let rep_c = minimise(&curve, &[0.0, 0.0], &lo, &hi, &central).unwrap();
        assert!((rep_c.x[0] - a).abs() < 1e-9, "{} vs {a}", rep_c.x[0]);
        assert!((rep_c.x[1] - b).abs() < 1e-9, "{} vs {b}", rep_c.x[1]);
        assert_eq!(rep.at_bound, vec![None, None]);
    }

    /// Rosenbrock with its own Jacobian, right, wrong in shape, or failing.
    struct Analytic(Option<bool>);

    impl Residuals for Analytic {
        fn len(&self) -> usize {
            2
        }
        fn eval(&self, x: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
            out.copy_from_slice(&[10.0 * (x[1] - x[0] * x[0]), 1.0 - x[0]]);
            Ok(())
        }
        fn jacobian(&self, x: &[f64]) -> Option<Result<DMatrix<f64>, EvalError>> {
            Some(match self.0? {
                true => Ok(DMatrix::from_row_slice(
                    2,
                    2,
                    &[-20.0 * x[0], 10.0, -1.0, 0.0],
                )),
                false => Err(EvalError("no Jacobian here".into())),
            })
        }
    }

    #[test]
    fn a_supplied_jacobian_replaces_the_differences_and_a_failing_one_falls_back() {
        let (lo, hi) = free(2);
        let x0 = [-1.2, 1.0];
        let opts = LmOptions::default();
        let exact = minimise(&Analytic(Some(true)), &x0, &lo, &hi, &opts).unwrap();
        let differenced = minimise(&Analytic(None), &x0, &lo, &hi, &opts).unwrap();
        let failing = minimise(&Analytic(Some(false)), &x0, &lo, &hi, &opts).unwrap();
        for rep in [&exact, &differenced, &failing] {
            assert!(rep.termination.converged(), "{}", rep.termination);
            assert!((rep.x[0] - 1.0).abs() < 1e-8 && (rep.x[1] - 1.0).abs() < 1e-8);
        }
        // At the solution the supplied Jacobian is returned as it is, not a difference.
        assert_eq!(exact.jacobian[(0, 0)], -20.0 * exact.x[0]);
        assert_eq!(exact.failed_evaluations, 0);
        // One evaluation a Jacobian instead of two.
        assert!(exact.evaluations < differenced.evaluations);
        // A failing one is counted, then differenced: one more evaluation per Jacobian.
        assert!(failing.failed_evaluations > 0);
        assert_eq!(
            failing.evaluations,
            differenced.evaluations + failing.failed_evaluations
        );
    }

    #[test]
    fn exponential_decay_recovered_exactly() {
        let t: Vec<f64> = (0..20).map(|i| i as f64 * 0.25).collect();
        let y: Vec<f64> = t.iter().map(|&t| 3.0 * (-0.7 * t).exp()).collect();
        let curve = Curve {
            t,
            y,
            model: |x: &[f64], t: f64| x[0] * (-x[1] * t).exp(),
        };
        let (lo, hi) = free(2);
        let rep = minimise(&curve, &[1.0, 0.1], &lo, &hi, &LmOptions::default()).unwrap();
        assert!(rep.termination.converged(), "{}", rep.termination);
        assert!(rel(rep.x[0], 3.0) < 1e-9, "{:?}", rep.x);
        assert!(rel(rep.x[1], 0.7) < 1e-9, "{:?}", rep.x);
        assert!(rep.cost < 1e-20, "{}", rep.cost);
        assert_eq!(rep.failed_evaluations, 0);
    }

    #[test]
    fn rosenbrock_from_standard_start() {
        let (lo, hi) = free(2);
        let rep = minimise(&rosenbrock(), &[-1.2, 1.0], &lo, &hi, &LmOptions::default()).unwrap();
        assert!(rep.termination.converged(), "{}", rep.termination);
        assert!(
            (rep.x[0] - 1.0).abs() < 1e-8 && (rep.x[1] - 1.0).abs() < 1e-8,
            "{:?}",
            rep.x
        );
        // Evaluations count every residual call: the Jacobians alone cost 2 per iteration.
        assert!(rep.evaluations > 2 * (rep.iterations + 1));
    }

    #[test]
    fn rosenbrock_with_bound_cutting_off_the_minimum() {
        // With x1 ≤ 0.5 the minimum of 100(x2 − x1²)² + (1 − x1)² is at x1 = 0.5, x2 = x1² = 0.25:
        // for fixed x1 the first term vanishes at x2 = x1², and (1 − x1)² falls as x1 → 1.
        let rep = minimise(
            &rosenbrock(),
            &[-1.2, 1.0],
            &[-INF, -INF],
            &[0.5, INF],
            &LmOptions::default(),
        )
        .unwrap();
        assert!(rep.termination.converged(), "{}", rep.termination);
        assert_eq!(rep.x[0], 0.5);
        assert!((rep.x[1] - 0.25).abs() < 1e-9, "{:?}", rep.x);
        assert!((rep.cost - 0.25).abs() < 1e-12, "{}", rep.cost);
        assert_eq!(rep.at_bound, vec![Some(BoundSide::Upper), None]);
        // The difference step flips inside the box at the bound: ∂r1/∂x1 = −20 x1 = −10.
        assert!(
            (rep.jacobian[(0, 0)] + 10.0).abs() < 1e-5,
            "{}",
            rep.jacobian
        );
        assert!((rep.jacobian[(1, 0)] + 1.0).abs() < 1e-6);
    }

    #[test]
    fn linear_model_with_slope_bound() {
        // Unconstrained slope is ≈ 2; with b ≤ 1.2 the optimum is b = 1.2 and a = mean(y − 1.2 t).
        let t: Vec<f64> = (0..10).map(f64::from).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| 0.5 + 2.0 * t + 0.01 * (t * 1.7).sin())
            .collect();
        let a_expected = t.iter().zip(&y).map(|(t, y)| y - 1.2 * t).sum::<f64>() / 10.0;
        let curve = Curve {
            t,
            y,
            model: |x: &[f64], t| x[0] + x[1] * t,
        };
        let rep = minimise(
            &curve,
            &[0.0, 1.0],
            &[-10.0, 0.0],
            &[10.0, 1.2],
            &LmOptions::default(),
        )
        .unwrap();
        assert!(rep.termination.converged(), "{}", rep.termination);
        assert_eq!(rep.x[1], 1.2);
        assert!(
            (rep.x[0] - a_expected).abs() < 1e-7,
            "{} vs {a_expected}",
            rep.x[0]
        );
        assert_eq!(rep.at_bound, vec![None, Some(BoundSide::Upper)]);
    }

    #[test]
    fn badly_scaled_parameters_converge() {
        // p1 ~ 2e-3 (a length in m), p2 ~ 150 (a time constant): five orders of magnitude apart.
        let t: Vec<f64> = (0..30).map(|i| 20.0 * f64::from(i)).collect();
        let model = |x: &[f64], t: f64| x[0] * (1.0 - (-t / x[1]).exp());
        let y: Vec<f64> = t.iter().map(|&t| model(&[2e-3, 150.0], t)).collect();
        let curve = Curve { t, y, model };
        let rep = minimise(
            &curve,
            &[1e-3, 50.0],
            &[0.0, 1.0],
            &[1.0, 1e4],
            &LmOptions::default(),
        )
        .unwrap();
        assert!(rep.termination.converged(), "{}", rep.termination);
        assert!(rel(rep.x[0], 2e-3) < 1e-8, "{:?}", rep.x);
        assert!(rel(rep.x[1], 150.0) < 1e-8, "{:?}", rep.x);
    }

    // NIST StRD nonlinear regression data, typed from the NIST .dat files (x, y).
    const MISRA1A: [(f64, f64); 14] = [
        (77.6, 10.07),
        (114.9, 14.73),
        (141.1, 17.94),
        (190.8, 23.93),
        (239.9, 29.61),
        (289.0, 35.18),
        (332.8, 40.02),
        (378.4, 44.82),
        (434.8, 50.76),
        (477.3, 55.05),
        (536.8, 61.01),
        (593.1, 66.40),
        (689.1, 75.47),
        (760.0, 81.78),
    ];

    const MGH09: [(f64, f64); 11] = [
        (4.0, 1.957e-1),
        (2.0, 1.947e-1),
        (1.0, 1.735e-1),
        (5.0e-1, 1.600e-1),
        (2.5e-1, 8.440e-2),
        (1.67e-1, 6.270e-2),
        (1.25e-1, 4.560e-2),
        (1.0e-1, 3.420e-2),
        (8.33e-2, 3.230e-2),
        (7.14e-2, 2.350e-2),
        (6.25e-2, 2.460e-2),
    ];

    const THURBER: [(f64, f64); 37] = [
        (-3.067, 80.574),
        (-2.981, 84.248),
        (-2.921, 87.264),
        (-2.912, 87.195),
        (-2.840, 89.076),
        (-2.797, 89.608),
        (-2.702, 89.868),
        (-2.699, 90.101),
        (-2.633, 92.405),
        (-2.481, 95.854),
        (-2.363, 100.696),
        (-2.322, 101.060),
        (-1.501, 401.672),
        (-1.460, 390.724),
        (-1.274, 567.534),
        (-1.212, 635.316),
        (-1.100, 733.054),
        (-1.046, 759.087),
        (-0.915, 894.206),
        (-0.714, 990.785),
        (-0.566, 1090.109),
        (-0.545, 1080.914),
        (-0.400, 1122.643),
        (-0.309, 1178.351),
        (-0.109, 1260.531),
        (-0.103, 1273.514),
        (0.010, 1288.339),
        (0.119, 1327.543),
        (0.377, 1353.863),
        (0.790, 1414.509),
        (0.963, 1425.208),
        (1.006, 1421.384),
        (1.115, 1442.962),
        (1.572, 1464.350),
        (1.841, 1468.705),
        (2.047, 1447.894),
        (2.200, 1457.628),
    ];

    fn nist<F: Fn(&[f64], f64) -> f64 + Sync>(data: &[(f64, f64)], model: F) -> Curve<F> {
        Curve {
            t: data.iter().map(|d| d.0).collect(),
            y: data.iter().map(|d| d.1).collect(),
            model,
        }
    }

    /// Tolerances for certified accuracy: the default ftol = 1e-10 stops where the remaining
    /// reduction is 1e-10 of the cost, i.e. within ~√(1e-10·dof) standard errors, which on these
    /// ill-conditioned problems is only ~5 significant digits.
    fn tight() -> LmOptions {
        LmOptions {
            ftol: 1e-14,
            xtol: 1e-14,
            gtol: 1e-14,
            max_evals: 5000,
            central_diff: false,
            rel_step: None,
        }
    }

    /// Fits a NIST problem from `start`; returns the largest relative deviation from the
    /// certified parameters after checking convergence and the certified residual sum of squares.
    fn nist_error<F: Fn(&[f64], f64) -> f64 + Sync>(
        curve: &Curve<F>,
        start: &[f64],
        certified: &[f64],
        certified_rss: f64,
        opts: &LmOptions,
    ) -> f64 {
        let (lo, hi) = free(start.len());
        let rep = minimise(curve, start, &lo, &hi, opts).unwrap();
        assert!(
            rep.termination.converged(),
            "{}: {:?}",
            rep.termination,
            rep.x
        );
        assert!(
            rel(rep.cost, certified_rss) < 1e-9,
            "{} vs {certified_rss}",
            rep.cost
        );
        rep.x
            .iter()
            .zip(certified)
            .map(|(&got, &want)| rel(got, want))
            .fold(0.0, f64::max)
    }

    const MISRA1A_CERT: [f64; 2] = [2.3894212918e2, 5.5015643181e-4];
    const MGH09_CERT: [f64; 4] = [
        1.9280693458e-1,
        1.9128232873e-1,
        1.2305650693e-1,
        1.3606233068e-1,
    ];
    const THURBER_CERT: [f64; 7] = [
        1.2881396800e3,
        1.4910792535e3,
        5.8323836877e2,
        7.5416644291e1,
        9.6629502864e-1,
        3.9797285797e-1,
        4.9727297349e-2,
    ];

    fn thurber(b: &[f64], x: f64) -> f64 {
        (b[0] + b[1] * x + b[2] * x * x + b[3] * x * x * x)
            / (1.0 + b[4] * x + b[5] * x * x + b[6] * x * x * x)
    }

    #[test]
    fn nist_misra1a_start1() {
        let curve = nist(&MISRA1A, |b: &[f64], x: f64| {
            b[0] * (1.0 - (-b[1] * x).exp())
        });
        let start = [500.0, 1e-4];
        let e = nist_error(
            &curve,
            &start,
            &MISRA1A_CERT,
            1.2455138894e-1,
            &LmOptions::default(),
        );
        assert!(e < 1e-6, "default options: {e:e}");
        let e = nist_error(&curve, &start, &MISRA1A_CERT, 1.2455138894e-1, &tight());
        assert!(e < 1e-8, "tight: {e:e}");
        let central = LmOptions {
            central_diff: true,
            ..tight()
        };
        let e = nist_error(&curve, &start, &MISRA1A_CERT, 1.2455138894e-1, &central);
        assert!(e < 1e-8, "central: {e:e}");
    }

    #[test]
    fn nist_mgh09_start1() {
        // Start 1 (25, 39, 41.5, 39) is the hard one: a local minimum lies at infinity.
        let curve = nist(&MGH09, |b: &[f64], x: f64| {
            b[0] * (x * x + x * b[1]) / (x * x + x * b[2] + b[3])
        });
        let e = nist_error(
            &curve,
            &[25.0, 39.0, 41.5, 39.0],
            &MGH09_CERT,
            3.0750560385e-4,
            &tight(),
        );
        assert!(e < 1e-7, "{e:e}");
    }

    #[test]
    fn nist_thurber_start1() {
        let curve = nist(&THURBER, thurber);
        let start = [1000.0, 1000.0, 400.0, 40.0, 0.7, 0.3, 0.03];
        let e = nist_error(&curve, &start, &THURBER_CERT, 5.6427082397e3, &tight());
        assert!(e < 1e-7, "tight: {e:e}");
        let central = LmOptions {
            central_diff: true,
            ..tight()
        };
        let e = nist_error(&curve, &start, &THURBER_CERT, 5.6427082397e3, &central);
        assert!(e < 1e-7, "central: {e:e}");
        let e = nist_error(
            &curve,
            &start,
            &THURBER_CERT,
            5.6427082397e3,
            &LmOptions::default(),
        );
        assert!(e < 1e-5, "default options: {e:e}");
    }

    /// r = (e^(x1−2) − 1, x2 − x1), undefined for x1 > 3: from x1 = −3 the Gauss–Newton step
    /// for the first residual is 1/e^(−5) ≈ 147, far into the failing region.
    fn failing() -> Direct<impl Fn(&[f64]) -> Result<Vec<f64>, EvalError> + Sync> {
        Direct {
            n: 2,
            f: |x: &[f64]| {
                if x[0] > 3.0 {
                    return Err(EvalError(format!("blow-up at x1 = {}", x[0])));
                }
                Ok(vec![(x[0] - 2.0).exp() - 1.0, x[1] - x[0]])
            },
        }
    }

    #[test]
    fn failing_region_is_stepped_around() {
        let (lo, hi) = free(2);
        let rep = minimise(&failing(), &[-3.0, 0.0], &lo, &hi, &LmOptions::default()).unwrap();
        assert!(rep.termination.converged(), "{}", rep.termination);
        assert!(
            rep.failed_evaluations >= 1,
            "the first step should have failed"
        );
        assert!(
            (rep.x[0] - 2.0).abs() < 1e-8 && (rep.x[1] - 2.0).abs() < 1e-8,
            "{:?}",
            rep.x
        );
    }

    #[test]
    fn failure_at_start_is_an_error() {
        let (lo, hi) = free(2);
        let err = minimise(&failing(), &[3.5, 0.0], &lo, &hi, &LmOptions::default()).unwrap_err();
        assert!(err.0.contains("x0"), "{err}");
        let nan = Direct {
            n: 1,
            f: |_: &[f64]| Ok(vec![f64::NAN]),
        };
        assert!(minimise(&nan, &[1.0], &[-INF], &[INF], &LmOptions::default()).is_err());
    }

    #[test]
    fn difference_step_flips_side_when_the_evaluation_fails() {
        // Undefined for x > 1; started at x = 1 the forward step fails and the backward one is used.
        // Minimum of (x − 0.2)² + (2x)² is at x = 0.04.
        let f = Direct {
            n: 2,
            f: |x: &[f64]| {
                if x[0] > 1.0 {
                    return Err(EvalError("undefined".into()));
                }
                Ok(vec![x[0] - 0.2, 2.0 * x[0]])
            },
        };
        let rep = minimise(&f, &[1.0], &[-INF], &[INF], &LmOptions::default()).unwrap();
        assert!(rep.termination.converged(), "{}", rep.termination);
        assert!(rep.failed_evaluations >= 1);
        assert!((rep.x[0] - 0.04).abs() < 1e-9, "{:?}", rep.x);
        // Residuals defined only at exact integers: no difference step works at x0.
        let g = Direct {
            n: 1,
            f: |x: &[f64]| {
                if x[0].fract() != 0.0 {
                    return Err(EvalError("not an integer".into()));
                }
                Ok(vec![x[0]])
            },
        };
        let err = minimise(&g, &[3.0], &[-INF], &[INF], &LmOptions::default()).unwrap_err();
        assert!(err.0.contains("Jacobian column of parameter 0"), "{err}");
    }

    #[test]
    fn bad_input_is_rejected_with_the_numbers() {
        let f = rosenbrock();
        let o = LmOptions::default();
        let e = minimise(&f, &[2.0, 0.0], &[0.0, 0.0], &[1.0, 1.0], &o).unwrap_err();
        assert!(e.0.contains("x0 = 2") && e.0.contains("[0, 1]"), "{e}");
        let e = minimise(&f, &[0.5, 0.0], &[0.0], &[1.0, 1.0], &o).unwrap_err();
        assert!(e.0.contains("length mismatch"), "{e}");
        let e = minimise(&f, &[0.5, 0.5], &[1.0, 0.0], &[0.0, 1.0], &o).unwrap_err();
        assert!(e.0.contains("invalid bounds"), "{e}");
        let bad = LmOptions {
            ftol: -1.0,
            ..LmOptions::default()
        };
        assert!(minimise(&f, &[0.5, 0.5], &[0.0, 0.0], &[1.0, 1.0], &bad).is_err());
        let empty = Direct {
            n: 0,
            f: |_: &[f64]| Ok(vec![]),
        };
        assert!(minimise(&empty, &[0.5], &[0.0], &[1.0], &o).is_err());
    }

    #[test]
    fn more_parameters_than_residuals_still_runs() {
        // One residual x1 + x2 − 3 in two unknowns: any point on the line is optimal.
        let f = Direct {
            n: 1,
            f: |x: &[f64]| Ok(vec![x[0] + x[1] - 3.0]),
        };
        let (lo, hi) = free(2);
        let rep = minimise(&f, &[0.0, 0.0], &lo, &hi, &LmOptions::default()).unwrap();
        assert!(rep.termination.converged(), "{}", rep.termination);
        assert!(rep.cost < 1e-20);
        assert_eq!(rep.jacobian.shape(), (1, 2));
    }

    #[test]
    fn budget_stops_the_iteration() {
        let (lo, hi) = free(2);
        let opts = LmOptions {
            max_evals: 10,
            ..LmOptions::default()
        };
        let rep = minimise(&rosenbrock(), &[-1.2, 1.0], &lo, &hi, &opts).unwrap();
        assert_eq!(rep.termination, Termination::MaxEvals);
        assert!(!rep.termination.converged());
        // Checked before each trial; at most one Jacobian (2 columns) past the budget.
        assert!(rep.evaluations <= 10 + 2, "{}", rep.evaluations);
    }

    #[test]
    fn fixed_parameter_stays_put() {
        let t: Vec<f64> = (0..8).map(f64::from).collect();
        let y: Vec<f64> = t.iter().map(|&t| 1.0 + 3.0 * t).collect();
        let curve = Curve {
            t,
            y,
            model: |x: &[f64], t| x[0] + x[1] * t,
        };
        let rep = minimise(
            &curve,
            &[0.0, 2.0],
            &[-INF, 2.0],
            &[INF, 2.0],
            &LmOptions::default(),
        )
        .unwrap();
        assert_eq!(rep.x[1], 2.0);
        // With b = 2, a = mean(y − 2t) = 1 + mean(t) = 4.5.
        assert!((rep.x[0] - 4.5).abs() < 1e-9, "{:?}", rep.x);
    }

    #[test]
    fn same_input_same_output_bit_for_bit() {
        let curve = nist(&THURBER, thurber);
        let (lo, hi) = free(7);
        let start = [1000.0, 1000.0, 400.0, 40.0, 0.7, 0.3, 0.03];
        let a = minimise(&curve, &start, &lo, &hi, &LmOptions::default()).unwrap();
        let b = minimise(&curve, &start, &lo, &hi, &LmOptions::default()).unwrap();
        assert_eq!(a.x, b.x);
        assert_eq!(a.residuals, b.residuals);
        assert_eq!(a.jacobian, b.jacobian);
        assert_eq!((a.evaluations, a.iterations), (b.evaluations, b.iterations));
    }

    #[test]
    fn termination_reads_as_a_sentence() {
        assert!(Termination::MaxEvals.to_string().contains("max_evals"));
        assert!(Termination::JacobianFailed { param: 3 }
            .to_string()
            .contains("parameter 3"));
        assert!(Termination::Ftol.converged() && !Termination::Stalled.converged());
    }
}
