//! Fitting model parameters to lab data, with an honest account of what the data determine.
//!
//! Three routes, chosen by the model and the kinds of data in the experiment
//! ([`crate::pipeline::fit_file`]); every one writes a [`FitResult`] (the fit JSON):
//!
//! - **Weighted nonlinear least squares** ([`run`]): the inchworm ([`inchworm`]: pull tests and
//!   speed sweeps) and the snake ([`snake`]: CoM tracks compared frame by frame, or by one
//!   normalised Fréchet distance per track with `[fit] objective = "frechet"`, and speed sweeps).
//!   A model supplies an [`Objective`] (raw residuals per dataset, its gating parameters, its
//!   caveats); everything else is generic and described below.
//! - **Monotone cubic** ([`bending`] on [`cubic`]): the rolling robot's free-bending law from
//!   free-bending data, a linear least-squares problem under the constraint f′(κ) ≥ ε, i.e. a
//!   convex QP solved with clarabel, with a covariance conditional on the active constraints
//!   (docs/models.md §3.1).
//! - **Fréchet distance and Nelder–Mead** ([`rolling`]): the rolling robot's contact law from CoM
//!   tracks, by the sum of normalised Fréchet distances over several tracks (level and slopes),
//!   multistart Nelder–Mead in parallel. That objective has no likelihood, hence no covariance:
//!   each parameter gets a 1-D profile and an *indifference range* against a simulated noise
//!   floor, and is flagged when it is poorly determined.
//!
//! [`propagate`] carries a least-squares fit's covariance to a prediction (the delta method), for
//! the optimisers.
//!
//! # Least squares, step by step ([`run`])
//! 1. Each dataset becomes a *block* of residuals `model − data` (SI) with a per-point noise scale
//!    ([`SigmaSource`]): the experiment's `sigma` when given; for a speed sweep with `speed_std`,
//!    standard errors from a noise model `sd = a + b·|speed|` pooled over the sweep, over √n (a
//!    spread of three repeats is itself ±50 % uncertain); for a pull test, the scatter about its
//!    own straight-line fit; otherwise unknown.
//! 2. Blocks whose noise is unknown are weighted in two passes: a first fit with each block scaled
//!    by the spread of its own data, then each block rescaled by its own RMS residual and refitted,
//!    so that a force curve in newtons and a speed sweep in m/s count by information, not by unit.
//! 3. A `prior = [mean, sd]` on a free parameter adds `(value − mean)/sd` as one more residual (a
//!    pull test or a datasheet value).
//! 4. *Gating* parameters ([`Objective::gating`]: the residuals are only piecewise constant in
//!    them, such as the inchworm's `mu_static`) are searched by their profiles, pinned at each of
//!    `profile_points` values across their bounds with the others re-fitted; when there are any,
//!    the first pass also starts from `starts` seeded points (default 8) and keeps the best.
//! 5. [`lsq::minimise`] (bounded Levenberg–Marquardt) fits the smooth free parameters, with the
//!    objective's own Jacobian where it has one ([`Objective::jacobian`]: the snake's, from
//!    forward sensitivities) and a finite-difference one in parallel otherwise.
//! 6. The covariance is built on a secant Jacobian over 0.1 % of each value, not the solver's
//!    √ε steps (a step that straddles a stick–slip switch reports a jump as a slope); a parameter
//!    whose column is exactly zero is reported as unconstrained and left out.
//! 7. [`uncertainty::estimate`]: covariance σ²(JᵀJ)⁻¹, standard errors, Student-t 95 % intervals,
//!    correlations and the warnings a careful reader needs; a gating parameter's interval is where
//!    its profile stays within the F-test threshold S·(1 + t²/dof).
//! 8. Profile-likelihood intervals (Venzon & Moolgavkar 1988) for every parameter in a pair with
//!    |r| > 0.95, where the linearised interval is least trustworthy: the parameter is pinned and
//!    the others re-fitted, stepping out from the optimum (steps of one standard error, doubling)
//!    until the cost exceeds the same F-test threshold, then bisecting the crossing; a profile
//!    that stays under the threshold up to a bound is reported as *flat* there (the data do not
//!    bound the parameter on that side). The interval goes into the fit JSON as
//!    `profile_interval` beside the linearised `ci95`, and into the report.
//! 9. [`adequacy`]: each block's residuals tested for order along its independent variable (the
//!    lack-of-fit F test where it has replicates, else the runs test on their signs), Holm-
//!    corrected over the blocks; a block whose residuals are systematic rather than noise is a
//!    warning, and every test is listed in the fit JSON's `adequacy`. The cubic fit runs the same
//!    tests along curvature.

pub mod adequacy;
pub mod bending;
pub mod cubic;
pub mod inchworm;
pub mod lsq;
mod noise;
pub mod rolling;
pub mod snake;
mod sweep;
pub mod uncertainty;

use std::path::Path;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::data::{self, Dataset};
use crate::error::{Error, Result};
use crate::experiment::{DataSpec, Experiment};
use crate::params::ParamSet;
use lsq::{EvalError, LmOptions, Residuals};

/// Where a block's noise scale came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SigmaSource {
    /// Per-point standard errors from the data (`speed_std`/√n).
    Data,
    /// Given in the experiment file (`sigma`).
    Given,
    /// From the block's own closed-form fit (a pull test's straight line), before the joint fit.
    Regression,
    /// Estimated from the block's own RMS residual (two-pass fit).
    Estimated,
}

/// One dataset's residuals, as a model's objective produces them.
#[derive(Debug, Clone)]
pub struct Block {
    /// The dataset's spec in the experiment.
    pub spec: DataSpec,
    /// The loaded dataset.
    pub dataset: Dataset,
    /// Per-point relative noise scale (SI); all 1.0 when the data carry none.
    pub point_sigma: Vec<f64>,
    /// Where the scale comes from.
    pub source: SigmaSource,
    /// The unit the block's residuals are reported in, and its factor to SI.
    pub unit: (&'static str, f64),
    /// The observed values (SI), for RMS-of-data scaling and reports.
    pub observed: Vec<f64>,
}

/// A model's objective: raw residuals `model − data` (SI) of every block, concatenated.
pub trait Objective: Sync {
    /// The blocks, in experiment order.
    fn blocks(&self) -> &[Block];
    /// Writes `model − data` for every point of every block, for parameters `p`.
    ///
    /// # Errors
    /// [`EvalError`] when the model cannot be evaluated at `p` (the fitter rejects the step).
    fn raw_residuals(&self, p: &ParamSet, out: &mut [f64]) -> std::result::Result<(), EvalError>;
    /// Caveats the model's objective adds to every fit's warnings.
    fn notes(&self) -> Vec<String> {
        Vec::new()
    }
    /// Parameters the residuals are only piecewise constant in (they gate discrete events): the
    /// fitter searches them by profiles instead of finite differences.
    fn gating(&self) -> &'static [&'static str] {
        &[]
    }
    /// The Jacobian of [`Objective::raw_residuals`] with respect to the free parameters `free`
    /// (SI, one column each, in that order) at `p`, for objectives whose model has sensitivities;
    /// `None`, the default, has the solver take finite differences.
    fn jacobian(
        &self,
        _p: &ParamSet,
        _free: &[&str],
    ) -> Option<std::result::Result<nalgebra::DMatrix<f64>, EvalError>> {
        None
    }
    /// The model's predictions (SI) at the data points, per block (for reports).
    ///
    /// # Errors
    /// As [`Objective::raw_residuals`].
    fn predictions(&self, p: &ParamSet) -> std::result::Result<Vec<Vec<f64>>, EvalError> {
        let n: usize = self.blocks().iter().map(|b| b.observed.len()).sum();
        let mut r = vec![0.0; n];
        self.raw_residuals(p, &mut r)?;
        let mut out = Vec::new();
        let mut i = 0;
        for b in self.blocks() {
            let m = b.observed.len();
            out.push(
                r[i..i + m]
                    .iter()
                    .zip(&b.observed)
                    .map(|(r, o)| r + o)
                    .collect(),
            );
            i += m;
        }
        Ok(out)
    }
}

/// The residual function the solver sees: free parameters in, weighted residuals out.
struct Weighted<'a> {
    objective: &'a dyn Objective,
    base: &'a ParamSet,
    /// One weight per data residual: 1/(point σ × block scale).
    weights: Vec<f64>,
    /// Priors as (index among the free parameters, mean, sd), SI: one residual each, after the
    /// data's.
    priors: Vec<(usize, f64, f64)>,
}

impl Residuals for Weighted<'_> {
    fn len(&self) -> usize {
        self.weights.len() + self.priors.len()
    }
    fn eval(&self, x: &[f64], out: &mut [f64]) -> std::result::Result<(), EvalError> {
        let p = self
            .base
            .with_free(x)
            .map_err(|e| EvalError(e.to_string()))?;
        let (data, prior) = out.split_at_mut(self.weights.len());
        self.objective.raw_residuals(&p, data)?;
        for (r, w) in data.iter_mut().zip(&self.weights) {
            *r *= w;
        }
        for (r, (j, mean, sd)) in prior.iter_mut().zip(&self.priors) {
            *r = (x[*j] - mean) / sd;
        }
        if out.iter().all(|r| r.is_finite()) {
            Ok(())
        } else {
            Err(EvalError("non-finite residual".into()))
        }
    }
    fn jacobian(
        &self,
        x: &[f64],
    ) -> Option<std::result::Result<nalgebra::DMatrix<f64>, EvalError>> {
        let p = match self.base.with_free(x) {
            Ok(p) => p,
            Err(e) => return Some(Err(EvalError(e.to_string()))),
        };
        let free = self.base.free_names();
        let raw = match self.objective.jacobian(&p, &free)? {
            Ok(j) => j,
            Err(e) => return Some(Err(e)),
        };
        if raw.shape() != (self.weights.len(), x.len()) {
            return Some(Err(EvalError("Jacobian of the wrong shape".into())));
        }
        let mut jac = nalgebra::DMatrix::zeros(self.len(), x.len());
        for (i, w) in self.weights.iter().enumerate() {
            for j in 0..x.len() {
                jac[(i, j)] = raw[(i, j)] * w;
            }
        }
        for (k, (j, _, sd)) in self.priors.iter().enumerate() {
            jac[(self.weights.len() + k, *j)] = 1.0 / sd;
        }
        Some(Ok(jac))
    }
}

fn weights(blocks: &[Block], scales: &[f64]) -> Vec<f64> {
    blocks
        .iter()
        .zip(scales)
        .flat_map(|(b, s)| b.point_sigma.iter().map(move |p| 1.0 / (p * s)))
        .collect()
}

/// One parameter of a fit result, in its reporting unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamResult {
    /// Fitted (or fixed) value.
    pub value: f64,
    /// Reporting unit.
    pub unit: String,
    /// Standard error, when the covariance exists and the parameter was free.
    pub stderr: Option<f64>,
    /// 95 % confidence interval (Student t), when available.
    pub ci95: Option<[f64; 2]>,
    /// Whether the fit varied it.
    pub vary: bool,
    /// Starting value.
    pub initial: f64,
    /// Bounds.
    pub min: Option<f64>,
    /// Bounds.
    pub max: Option<f64>,
}

/// A profile-likelihood 95 % interval (reporting unit), stored in the fit JSON under a
/// parameter's `profile_interval` key.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProfileInterval {
    /// Lower end: where the profile crosses the F-test threshold, or the lower bound if flat.
    pub lower: f64,
    /// Upper end: where the profile crosses the F-test threshold, or the upper bound if flat.
    pub upper: f64,
    /// The profile stays under the threshold down to the lower bound.
    pub flat_below: bool,
    /// The profile stays under the threshold up to the upper bound.
    pub flat_above: bool,
}

/// A labelled square matrix (correlation, covariance) of the free parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NamedMatrix {
    /// Row and column names.
    pub names: Vec<String>,
    /// Rows.
    pub matrix: Vec<Vec<f64>>,
}

/// Provenance of one dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetProvenance {
    /// Path as written in the experiment file.
    pub path: String,
    /// SHA-256 of the file.
    pub sha256: String,
    /// Data rows read.
    pub rows: usize,
}

/// What produced a fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// sorofit's version.
    pub sorofit_version: String,
    /// SHA-256 of the experiment file.
    pub config_sha256: String,
    /// The datasets.
    pub datasets: Vec<DatasetProvenance>,
    /// The experiment's seed.
    pub seed: u64,
}

/// How well one dataset is fitted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockResult {
    /// Path as written in the experiment file.
    pub path: String,
    /// Data kind.
    pub kind: String,
    /// Points.
    pub n: usize,
    /// RMS of `model − data` in `unit`.
    pub rmse: f64,
    /// The noise scale the block was weighted by (median over points), in `unit`.
    pub sigma: f64,
    /// Unit of `rmse` and `sigma`.
    pub unit: String,
    /// Where `sigma` came from.
    pub sigma_source: SigmaSource,
}

/// The result of one fit, as written to `fits/NAME.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitResult {
    /// Model name.
    pub model: String,
    /// Experiment name.
    pub name: String,
    /// Every parameter, in schema order (JSON object in that order).
    pub params: serde_json::Map<String, serde_json::Value>,
    /// Σ r² of the weighted residuals at the optimum.
    pub cost: f64,
    /// √(cost / n_data): the RMS weighted residual (≈1 when the noise model is right).
    pub rmse: f64,
    /// Residuals.
    pub n_data: usize,
    /// Free parameters.
    pub n_free: usize,
    /// Why the solver stopped.
    pub termination: String,
    /// Whether that counts as converged.
    pub converged: bool,
    /// Residual evaluations (each one a full set of model simulations).
    pub evaluations: usize,
    /// Evaluations that failed and were rejected.
    pub failed_evaluations: usize,
    /// What the reader should doubt.
    pub warnings: Vec<String>,
    /// Whether each dataset's residuals are noise or systematic ([`adequacy`]); empty for a fit
    /// that has no per-observation residuals (the Fréchet objectives) and in older files.
    #[serde(default)]
    pub adequacy: Vec<adequacy::Adequacy>,
    /// Correlation of the free parameters (absent when the covariance is singular).
    pub correlation: Option<NamedMatrix>,
    /// Covariance of the free parameters in their reporting units.
    pub covariance: Option<NamedMatrix>,
    /// Per-dataset fit quality.
    pub datasets: Vec<BlockResult>,
    /// Inputs.
    pub provenance: Provenance,
    /// Wall time (the only key that changes between identical runs).
    pub elapsed_s: f64,
}

impl FitResult {
    /// The fitted value of `name` in its reporting unit.
    pub fn param(&self, name: &str) -> Option<ParamResult> {
        self.params
            .get(name)
            .and_then(|v| serde_json::from_value(v.clone()).ok())
    }

    /// The profile-likelihood interval of `name`, when the fit computed one (a parameter in a
    /// pair with |r| > 0.95).
    pub fn profile_interval(&self, name: &str) -> Option<ProfileInterval> {
        self.params
            .get(name)
            .and_then(|v| v.get("profile_interval"))
            .and_then(|v| serde_json::from_value(v.clone()).ok())
    }

    /// Reads a fit JSON file.
    ///
    /// # Errors
    /// [`Error::Io`] or [`Error::Invalid`] naming the file when it is not a sorofit fit.
    pub fn read(path: &Path) -> Result<FitResult> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, &e))?;
        serde_json::from_str(&text).map_err(|e| {
            Error::Invalid(format!(
                "{}:{}:{}: not a sorofit fit JSON: {e}",
                path.display(),
                e.line(),
                e.column()
            ))
        })
    }

    /// Applies the fitted values to `params` (same model).
    ///
    /// # Errors
    /// [`Error::Invalid`] for another model's fit, or the errors of [`ParamSet::set_display`].
    pub fn apply(&self, params: &mut ParamSet) -> Result<()> {
        if self.model != params.model() {
            return Err(Error::Invalid(format!(
                "the fit is of model `{}`, not `{}`",
                self.model,
                params.model()
            )));
        }
        for name in self.params.keys() {
            let p = self
                .param(name)
                .ok_or_else(|| Error::Invalid(format!("fit parameter `{name}` is malformed")))?;
            params.configure(name, Some(p.value), None, None, None)?;
        }
        Ok(())
    }

    /// The covariance of the free parameters in SI, with their names, if the fit had one.
    pub fn covariance_si(
        &self,
        params: &ParamSet,
    ) -> Option<(Vec<String>, nalgebra::DMatrix<f64>)> {
        let c = self.covariance.as_ref()?;
        let n = c.names.len();
        let scale: Vec<f64> = c
            .names
            .iter()
            .map(|n| params.param(n).map(|p| p.to_si).unwrap_or(f64::NAN))
            .collect();
        let m = nalgebra::DMatrix::from_fn(n, n, |i, j| {
            c.matrix
                .get(i)
                .and_then(|r| r.get(j))
                .copied()
                .unwrap_or(f64::NAN)
                * scale[i]
                * scale[j]
        });
        m.iter()
            .all(|v| v.is_finite())
            .then(|| (c.names.clone(), m))
    }
}

/// A finished fit: the JSON-able result plus what reports need.
pub struct FitOutcome {
    /// The result as written to JSON.
    pub result: FitResult,
    /// Fitted parameters.
    pub params: ParamSet,
    /// The noise scale of each block (SI).
    pub block_sigma: Vec<f64>,
}

/// Loads every dataset of `exp`, checking its kind is one `accepted` by the model.
///
/// # Errors
/// The loader's errors, or [`Error::Config`] for a kind the model cannot use.
pub fn load_datasets(exp: &Experiment, accepted: &[data::Kind]) -> Result<Vec<Dataset>> {
    exp.data
        .iter()
        .enumerate()
        .map(|(i, spec)| {
            if !accepted.contains(&spec.kind) {
                return Err(Error::Config {
                    path: exp.path.clone(),
                    key: format!("data[{i}].kind"),
                    message: format!(
                        "model `{}` cannot use `{}` data (it uses: {})",
                        exp.model,
                        spec.kind,
                        accepted
                            .iter()
                            .map(|k| k.to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                });
            }
            spec.load(&exp.path)
        })
        .collect()
}

/// Fits `exp` with `objective`, from the experiment's initial values.
///
/// `progress` is called with the number of residual evaluations so far (for a progress bar).
///
/// # Errors
/// [`Error::Invalid`] when no parameter is free, the data are too few for the free parameters, or
/// the model cannot be evaluated at the initial values.
pub fn run(
    exp: &Experiment,
    objective: &dyn Objective,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<FitOutcome> {
    let start = Instant::now();
    let blocks = objective.blocks();
    let base = &exp.params;
    let free = base.free_names();
    let n_data: usize = blocks.iter().map(|b| b.observed.len()).sum::<usize>() + exp.priors.len();
    if free.is_empty() {
        return Err(Error::Config {
            path: exp.path.clone(),
            key: "params".into(),
            message: "no parameter is free: give at least one as a table (`k = { value = 20 }`)"
                .into(),
        });
    }
    if n_data <= free.len() {
        let last = blocks.last().map(|b| &b.dataset);
        return Err(match last {
            Some(d) => d
                .require_rows(d.rows + free.len() + 1 - n_data, "this fit")
                .err()
                .unwrap_or_else(|| Error::Invalid("too few data".into())),
            None => Error::Invalid("no data".into()),
        });
    }
    // Pass 1 scale of a block with unknown noise: the spread of its observations (never zero).
    let mut scales: Vec<f64> = blocks
        .iter()
        .map(|b| match b.source {
            SigmaSource::Data | SigmaSource::Given | SigmaSource::Regression => 1.0,
            SigmaSource::Estimated => {
                let n = b.observed.len().max(1) as f64;
                let mean = b.observed.iter().sum::<f64>() / n;
                let sd = (b.observed.iter().map(|o| (o - mean).powi(2)).sum::<f64>() / n).sqrt();
                let rms = (b.observed.iter().map(|o| o * o).sum::<f64>() / n).sqrt();
                // A block whose targets are all zero (distances to minimise) has no spread to
                // scale by: its values are already dimensionless, so it starts unscaled.
                let s = (0.05 * sd).max(1e-6 * rms);
                if s > 0.0 {
                    s
                } else {
                    1.0
                }
            }
        })
        .collect();
    let (lower, upper) = base.free_bounds();
    let opts = LmOptions {
        max_evals: exp.fit.max_evals,
        ..LmOptions::default()
    };
    let counted = Counted {
        inner: Weighted {
            objective,
            base,
            weights: weights(blocks, &scales),
            priors: exp
                .priors
                .iter()
                .filter_map(|p| {
                    free.iter()
                        .position(|n| *n == p.name)
                        .map(|j| (j, p.mean, p.sd))
                })
                .collect(),
        },
        count: std::sync::atomic::AtomicUsize::new(0),
        progress,
    };
    let gating: Vec<usize> = objective
        .gating()
        .iter()
        .filter_map(|g| free.iter().position(|n| n == g))
        .collect();
    let mut total_evals = 0;
    let mut failed = 0;
    let passes = if blocks.iter().any(|b| b.source == SigmaSource::Estimated) {
        2
    } else {
        1
    };
    let mut counted = counted;
    let mut report = None;
    let mut x0 = base.free_values();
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
        let x_start = if starts > 1 {
            let (x, e) = best_start(
                &counted,
                &x0,
                (&lower, &upper),
                &gating,
                &opts,
                starts,
                exp.seed,
            );
            total_evals += e;
            x
        } else {
            x0.clone()
        };
        let r =
            solve(&counted, &x_start, (&lower, &upper), &gating, &opts, points).map_err(|e| {
                Error::Invalid(format!(
                    "{}: the model cannot be evaluated at the {} values: {e}",
                    exp.path.display(),
                    if pass == 0 { "initial" } else { "first-pass" }
                ))
            })?;
        total_evals += r.evaluations;
        failed += r.failed_evaluations;
        x0 = r.x.clone();
        if pass + 1 < passes {
            // Rescale each estimated block by its own RMS residual (in SI), then refit.
            let mut i = 0;
            for (b, s) in blocks.iter().zip(scales.iter_mut()) {
                let m = b.observed.len();
                if b.source == SigmaSource::Estimated {
                    let rms = (r.residuals[i..i + m]
                        .iter()
                        .map(|w| (w * *s).powi(2))
                        .sum::<f64>()
                        / m.max(1) as f64)
                        .sqrt();
                    if rms > 0.0 && rms.is_finite() {
                        *s = rms;
                    }
                }
                i += m;
            }
            counted.inner.weights = weights(blocks, &scales);
        }
        report = Some(r);
    }
    let report = report.ok_or_else(|| Error::Invalid("no solver pass ran".into()))?;
    let fitted = base
        .with_free(&report.x)
        .map_err(|e| Error::Invalid(e.to_string()))?;

    // The covariance is built on a secant Jacobian over 0.1 % of each value rather than the
    // solver's (√ε steps): the models are only piecewise smooth, and an infinitesimal step that
    // straddles a switch (a foot that now breaks loose at one sweep point) reports a jump as an
    // enormous slope, hence an absurdly small standard error. Where the two disagree the reader
    // is told.
    let (jac, rough) = secant_jacobian(
        &counted,
        &report.x,
        &report.smooth,
        (&lower, &upper),
        &report.residuals,
        &report.jacobian,
    );
    total_evals += 2 * report.smooth.len();
    let report = Solved {
        jacobian: jac,
        ..report
    };
    // A smooth parameter whose Jacobian column is exactly zero does not move the residuals at
    // all near the optimum. Leaving it in would make JᵀJ singular and deny every other parameter
    // its interval; it is decoupled, so the covariance of the rest is exact without it.
    let flat: Vec<usize> = flat_columns(&report.jacobian)
        .into_iter()
        .map(|c| report.smooth[c])
        .collect();
    let keep: Vec<usize> = report
        .smooth
        .iter()
        .copied()
        .filter(|j| !flat.contains(j))
        .collect();
    let pick = |v: &[f64]| keep.iter().map(|&j| v[j]).collect::<Vec<f64>>();
    let kept_names: Vec<&'static str> = keep.iter().map(|&j| free[j]).collect();
    let cols: Vec<usize> = keep
        .iter()
        .filter_map(|j| report.smooth.iter().position(|s| s == j))
        .collect();
    let sub = report.jacobian.select_columns(cols.iter());
    let unc = uncertainty::estimate(
        &kept_names,
        &pick(&report.x),
        &pick(&lower),
        &pick(&upper),
        &sub,
        &report.residuals,
    );
    let mut warnings = objective.notes();
    // What the loader noticed in the files (repeated rows) stays with the fit that used them.
    warnings.extend(
        blocks
            .iter()
            .flat_map(|b| b.dataset.warnings.iter().cloned()),
    );
    warnings.extend(unc.warnings.iter().cloned());
    for &c in &rough {
        warnings.push(format!(
            "the residuals are not smooth in `{}` at the optimum (derivatives over √ε and over 0.1 % \
             of its value disagree by more than a factor 2, e.g. a sweep point at a stick–slip \
             switch): its interval uses the 0.1 % secant and is only as good as that average slope",
            free[report.smooth[c]]
        ));
    }
    if !report.termination.converged() {
        warnings.push(format!(
            "the solver did not converge: {}; the values are the best found",
            report.termination
        ));
    }
    let mut stderr_si: Vec<Option<f64>> = vec![None; free.len()];
    let mut ci_si: Vec<Option<(f64, f64)>> = vec![None; free.len()];
    for (k, &j) in keep.iter().enumerate() {
        stderr_si[j] = unc.stderr[k];
        ci_si[j] = unc.ci95[k];
    }
    let threshold = f_threshold(report.cost, n_data, keep.len() + report.profiles.len());
    for &j in &flat {
        warnings.push(format!(
            "`{}` does not change the residuals near the optimum (zero Jacobian column): the data \
             do not constrain it; it has no interval",
            free[j]
        ));
    }
    for (j, prof) in &report.profiles {
        let j = *j;
        let p = fitted.param(free[j])?;
        match profile_interval(prof, threshold) {
            Some((lo, hi)) => {
                ci_si[j] = Some((lo, hi));
                warnings.push(format!(
                    "`{}` gates the model (the residuals are piecewise constant in it): its value \
                     is the best of a {}-point profile and its 95 % interval [{}, {}] {} is where \
                     the profile (the other parameters re-fitted) stays within the F-test \
                     threshold, at the scan's resolution; it has no standard error",
                    free[j],
                    prof.len(),
                    p.to_display(lo),
                    p.to_display(hi),
                    p.unit
                ));
            }
            None => warnings.push(format!(
                "`{}` gates the model but its profile could not be evaluated",
                free[j]
            )),
        }
    }

    // Profile intervals of the confounded parameters (module doc, step 5).
    let confounded: Vec<(usize, usize, f64)> = unc
        .correlation
        .as_ref()
        .map(uncertainty::confounded)
        .unwrap_or_default()
        .into_iter()
        .map(|(a, b, r)| (keep[a], keep[b], r))
        .collect();
    let pinned_gating: Vec<usize> = report.profiles.iter().map(|(g, _)| *g).collect();
    let prof = confound_profiles(
        &counted,
        &report.x,
        &confounded.iter().map(|c| c.0).collect::<Vec<_>>(),
        &stderr_si,
        &pinned_gating,
        (&lower, &upper),
        &opts,
        threshold,
    );
    total_evals += prof.evaluations;
    failed += prof.failed_evaluations;
    let mut profile_si: Vec<Option<ProfileInterval>> = vec![None; free.len()];
    for ((j, partner, r), iv) in confounded.iter().zip(&prof.intervals) {
        let p = fitted.param(free[*j])?;
        let lin = ci_si[*j].map_or("none".to_string(), |(a, b)| {
            format!("[{}, {}]", p.to_display(a), p.to_display(b))
        });
        let flat = match (iv.flat_below, iv.flat_above) {
            (true, true) => "; the profile is flat to both bounds: the data do not bound it",
            (true, false) => {
                "; the profile is flat down to the lower bound: the data do not bound it below"
            }
            (false, true) => {
                "; the profile is flat up to the upper bound: the data do not bound it above"
            }
            (false, false) => "",
        };
        warnings.push(format!(
            "`{}` is confounded with `{}` (r = {r:.4}): its linearised 95 % interval {lin} {} \
             assumes a straight valley; the profile (the others re-fitted) stays within the \
             F-test threshold over [{}, {}] {}{flat}",
            free[*j],
            free[*partner],
            p.unit,
            p.to_display(iv.lower),
            p.to_display(iv.upper),
            p.unit
        ));
        profile_si[*j] = Some(*iv);
    }

    let mut params = serde_json::Map::new();
    for p in fitted.iter() {
        let idx = free.iter().position(|n| *n == p.name);
        let stderr = idx.and_then(|i| stderr_si[i]).map(|s| p.to_display(s));
        let ci95 = idx
            .and_then(|i| ci_si[i])
            .map(|(lo, hi)| [p.to_display(lo), p.to_display(hi)]);
        let initial = base.param(p.name).map(|q| q.display_value())?;
        let r = ParamResult {
            value: p.display_value(),
            unit: p.unit.to_string(),
            stderr,
            ci95,
            vary: p.vary,
            initial,
            min: Some(p.to_display(p.min)).filter(|v| v.is_finite()),
            max: Some(p.to_display(p.max)).filter(|v| v.is_finite()),
        };
        let mut value = serde_json::to_value(r).map_err(|e| Error::Invalid(e.to_string()))?;
        if let (Some(iv), Some(obj)) = (idx.and_then(|i| profile_si[i]), value.as_object_mut()) {
            let shown = ProfileInterval {
                lower: p.to_display(iv.lower),
                upper: p.to_display(iv.upper),
                ..iv
            };
            obj.insert(
                "profile_interval".into(),
                serde_json::to_value(shown).map_err(|e| Error::Invalid(e.to_string()))?,
            );
        }
        params.insert(p.name.to_string(), value);
    }
    let names: Vec<String> = kept_names.iter().map(|s| s.to_string()).collect();
    let to_rows = |m: &nalgebra::DMatrix<f64>, f: &dyn Fn(usize, usize, f64) -> f64| {
        (0..m.nrows())
            .map(|i| (0..m.ncols()).map(|j| f(i, j, m[(i, j)])).collect())
            .collect::<Vec<Vec<f64>>>()
    };
    let to_si: Vec<f64> = kept_names
        .iter()
        .map(|n| fitted.param(n).map(|p| p.to_si))
        .collect::<Result<_>>()?;
    let correlation = unc.correlation.as_ref().map(|c| NamedMatrix {
        names: names.clone(),
        matrix: to_rows(c, &|_, _, v| v),
    });
    let covariance = unc.covariance.as_ref().map(|c| NamedMatrix {
        names: names.clone(),
        matrix: to_rows(c, &|i, j, v| v / (to_si[i] * to_si[j])),
    });

    // Each block's share of the smooth parameters, for its lack-of-fit test (adequacy.rs).
    let leverage = adequacy::leverages(&sub);
    let mut tests = Vec::new();
    let mut block_results = Vec::new();
    let mut i = 0;
    for (b, s) in blocks.iter().zip(&scales) {
        let m = b.observed.len();
        let raw: Vec<f64> = report.residuals[i..i + m]
            .iter()
            .zip(&b.point_sigma)
            .map(|(w, p)| w * p * s)
            .collect();
        if let Some(layout) = adequacy::Layout::of(&b.dataset.data, m) {
            let weight: Vec<f64> = b.point_sigma.iter().map(|p| (p * s).powi(-2)).collect();
            let share = leverage.get(i..i + m).map_or(0.0, |h| h.iter().sum());
            tests.extend(adequacy::assess(
                &b.spec.path_as_written,
                &layout,
                &raw,
                &weight,
                share,
            ));
        }
        i += m;
        let rmse = (raw.iter().map(|r| r * r).sum::<f64>() / m.max(1) as f64).sqrt();
        let mut sig: Vec<f64> = b.point_sigma.iter().map(|p| p * s).collect();
        sig.sort_by(f64::total_cmp);
        block_results.push(BlockResult {
            path: b.spec.path_as_written.clone(),
            kind: b.spec.kind.to_string(),
            n: m,
            rmse: rmse / b.unit.1,
            sigma: sig.get(m / 2).copied().unwrap_or(f64::NAN) / b.unit.1,
            unit: b.unit.0.to_string(),
            sigma_source: b.source,
        });
    }
    let (adequacy, adequacy_warnings) = adequacy::conclude(tests);
    warnings.extend(adequacy_warnings);
    let block_sigma = scales.clone();
    let cost = report.cost;
    let result = FitResult {
        model: exp.model.to_string(),
        name: exp.name.clone(),
        params,
        cost,
        rmse: (cost / n_data as f64).sqrt(),
        n_data,
        n_free: free.len(),
        termination: report.termination.to_string(),
        converged: report.termination.converged(),
        evaluations: total_evals,
        failed_evaluations: failed,
        warnings,
        adequacy,
        correlation,
        covariance,
        datasets: block_results,
        provenance: Provenance {
            sorofit_version: env!("CARGO_PKG_VERSION").to_string(),
            config_sha256: exp.sha256.clone(),
            datasets: blocks
                .iter()
                .map(|b| DatasetProvenance {
                    path: b.spec.path_as_written.clone(),
                    sha256: b.dataset.sha256.clone(),
                    rows: b.dataset.rows,
                })
                .collect(),
            seed: exp.seed,
        },
        elapsed_s: start.elapsed().as_secs_f64(),
    };
    Ok(FitOutcome {
        result,
        params: fitted,
        block_sigma,
    })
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
    fn jacobian(
        &self,
        x: &[f64],
    ) -> Option<std::result::Result<nalgebra::DMatrix<f64>, EvalError>> {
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
struct ProfilePoint {
    value: f64,
    cost: f64,
    x: Vec<f64>,
}

/// A solved fit in the full free-parameter space.
struct Solved {
    /// All free parameters (SI).
    x: Vec<f64>,
    /// Weighted residuals at `x`.
    residuals: Vec<f64>,
    /// Jacobian columns of the smooth parameters, in the order of `smooth`.
    jacobian: nalgebra::DMatrix<f64>,
    /// Indices (into the free parameters) that least squares varied.
    smooth: Vec<usize>,
    cost: f64,
    termination: lsq::Termination,
    evaluations: usize,
    failed_evaluations: usize,
    /// Profiles of the gating parameters, by index.
    profiles: Vec<(usize, Vec<ProfilePoint>)>,
}

/// Least squares over the smooth parameters with the `fixed` ones pinned, from `x` (full).
fn pinned_fit(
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
/// twice round.
fn solve(
    f: &dyn Residuals,
    x0: &[f64],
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
                    match pinned_fit(f, &x, fixed, bounds, opts) {
                        Ok((full, r)) => (
                            Some(ProfilePoint {
                                value,
                                cost: r.cost,
                                x: full,
                            }),
                            r.evaluations,
                            r.failed_evaluations,
                        ),
                        Err(_) => (None, 1, 1),
                    }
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
            jacobian: nalgebra::DMatrix::zeros(f.len(), 0),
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
/// refined in parallel; ties keep the earlier start, so thread timing cannot change the answer.
/// Returns the best refined point (or `x0` when nothing could be evaluated) and the evaluations.
fn best_start(
    f: &dyn Residuals,
    x0: &[f64],
    bounds: (&[f64], &[f64]),
    gating: &[usize],
    opts: &LmOptions,
    n: usize,
    seed: u64,
) -> (Vec<f64>, usize) {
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
    let best = runs
        .into_iter()
        .flatten()
        .reduce(|a, b| if b.1 < a.1 { b } else { a });
    (best.map_or_else(|| x0.to_vec(), |b| b.0), evals)
}

/// The cost a one-parameter profile may reach and stay inside the 95 % interval: the F-test
/// threshold S·(1 + F₀.₉₅(1, dof)/dof) with F(1, dof) = t₀.₉₇₅(dof)², dof = n − p (at least 1).
fn f_threshold(cost: f64, n_data: usize, n_params: usize) -> f64 {
    let dof = n_data.saturating_sub(n_params).max(1);
    let t = statrs::distribution::StudentsT::new(0.0, 1.0, dof as f64)
        .map(|d| statrs::distribution::ContinuousCDF::inverse_cdf(&d, 0.975))
        .unwrap_or(1.96);
    cost * (1.0 + t * t / dof as f64)
}

/// Profile intervals of some smooth parameters, with the evaluations they took.
struct Profiles {
    /// One per requested parameter, in order (SI).
    intervals: Vec<ProfileInterval>,
    evaluations: usize,
    failed_evaluations: usize,
}

/// Steps of the walk out from the optimum (doubling from one standard error: 2⁴⁰ of them is
/// past any bound) and bisections of the crossing (to 1/1024 of the last step).
const PROFILE_WALK: usize = 40;
const PROFILE_BISECT: usize = 10;

/// The profile-likelihood interval of each parameter in `which` (indices into the free
/// parameters) at the optimum `x`: each end found by [`profile_end`], all ends in parallel.
/// `pinned` are held at their values throughout (the gating parameters, already profiled).
#[allow(clippy::too_many_arguments)]
fn confound_profiles(
    f: &dyn Residuals,
    x: &[f64],
    which: &[usize],
    stderr: &[Option<f64>],
    pinned: &[usize],
    bounds: (&[f64], &[f64]),
    opts: &LmOptions,
    threshold: f64,
) -> Profiles {
    use rayon::prelude::*;
    let ends: Vec<(f64, bool, usize, usize)> = which
        .iter()
        .flat_map(|&j| [(j, -1.0), (j, 1.0)])
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|(j, dir)| {
            let (lo, hi) = (bounds.0[j], bounds.1[j]);
            let range = hi - lo;
            let step = match stderr.get(j).copied().flatten() {
                Some(se) if se.is_finite() && se > 0.0 => se,
                _ if x[j] != 0.0 => 1e-2 * x[j].abs(),
                _ if range.is_finite() => 1e-2 * range,
                _ => 1e-2,
            };
            profile_end(f, x, j, dir, step, pinned, bounds, opts, threshold)
        })
        .collect();
    let intervals = ends
        .chunks(2)
        .map(|e| ProfileInterval {
            lower: e[0].0,
            upper: e[1].0,
            flat_below: e[0].1,
            flat_above: e[1].1,
        })
        .collect();
    Profiles {
        intervals,
        evaluations: ends.iter().map(|e| e.2).sum(),
        failed_evaluations: ends.iter().map(|e| e.3).sum(),
    }
}

/// One end of the profile interval of parameter `j`, walking from `x` in direction `dir` (±1):
/// pin it at x_j + dir·step·(1, 2, 4, …) with the other smooth parameters re-fitted (each fit
/// warm-started from the last point inside) until the cost exceeds `threshold`, then bisect the
/// crossing. Returns (end, flat, evaluations, failed evaluations): the end is the outer side of
/// the final bracket, so the resolution errs towards a wider interval, or the bound itself with
/// `flat` when the profile never leaves the threshold before reaching it. A re-fit that cannot
/// be evaluated counts as outside: the interval does not reach where the model fails.
#[allow(clippy::too_many_arguments)]
fn profile_end(
    f: &dyn Residuals,
    x: &[f64],
    j: usize,
    dir: f64,
    step: f64,
    pinned: &[usize],
    bounds: (&[f64], &[f64]),
    opts: &LmOptions,
    threshold: f64,
) -> (f64, bool, usize, usize) {
    let bound = if dir > 0.0 { bounds.1[j] } else { bounds.0[j] };
    let (mut evals, mut failed) = (0, 0);
    let mut at = |v: f64, from: &[f64]| -> Option<Vec<f64>> {
        let mut fixed: Vec<(usize, f64)> = pinned
            .iter()
            .map(|&k| (k, x[k]))
            .chain(std::iter::once((j, v)))
            .collect();
        fixed.sort_by_key(|p| p.0);
        match pinned_fit(f, from, fixed, bounds, opts) {
            Ok((full, r)) => {
                evals += r.evaluations;
                failed += r.failed_evaluations;
                (r.cost <= threshold).then_some(full)
            }
            Err(_) => {
                evals += 1;
                failed += 1;
                None
            }
        }
    };
    let (mut inside, mut from) = (x[j], x.to_vec());
    let mut outside = None;
    let mut h = step;
    for _ in 0..PROFILE_WALK {
        let v = x[j] + dir * h;
        let v = if (v - bound) * dir >= 0.0 { bound } else { v };
        match at(v, &from) {
            Some(full) => {
                (inside, from) = (v, full);
                if v == bound {
                    return (bound, true, evals, failed);
                }
                h *= 2.0;
            }
            None => {
                outside = Some(v);
                break;
            }
        }
    }
    // Never left the threshold over 2⁴⁰ steps towards an infinite bound: flat as far as it went.
    let Some(mut out) = outside else {
        return (inside, true, evals, failed);
    };
    for _ in 0..PROFILE_BISECT {
        let mid = 0.5 * (inside + out);
        match at(mid, &from) {
            Some(full) => (inside, from) = (mid, full),
            None => out = mid,
        }
    }
    (out, false, evals, failed)
}

/// The range of a profile whose cost stays at or below `threshold`, widened to the neighbouring
/// scan points so that the grid's resolution errs on the side of a wider interval.
fn profile_interval(s: &[ProfilePoint], threshold: f64) -> Option<(f64, f64)> {
    let inside: Vec<usize> = (0..s.len()).filter(|&i| s[i].cost <= threshold).collect();
    let (a, b) = (*inside.first()?, *inside.last()?);
    Some((
        s[a.saturating_sub(1)].value,
        s[(b + 1).min(s.len() - 1)].value,
    ))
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
    fine: &nalgebra::DMatrix<f64>,
) -> (nalgebra::DMatrix<f64>, Vec<usize>) {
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
fn flat_columns(jac: &nalgebra::DMatrix<f64>) -> Vec<usize> {
    (0..jac.ncols())
        .filter(|&j| jac.column(j).iter().all(|v| *v == 0.0))
        .collect()
}

/// Counts evaluations for the progress callback.
struct Counted<'a> {
    inner: Weighted<'a>,
    count: std::sync::atomic::AtomicUsize,
    progress: &'a (dyn Fn(usize) + Sync),
}

impl Residuals for Counted<'_> {
    fn len(&self) -> usize {
        self.inner.len()
    }
    fn eval(&self, x: &[f64], out: &mut [f64]) -> std::result::Result<(), EvalError> {
        let n = self
            .count
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        (self.progress)(n + 1);
        self.inner.eval(x, out)
    }
    fn jacobian(
        &self,
        x: &[f64],
    ) -> Option<std::result::Result<nalgebra::DMatrix<f64>, EvalError>> {
        let jac = self.inner.jacobian(x)?;
        let n = self
            .count
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        (self.progress)(n + 1);
        Some(jac)
    }
}

/// Propagates the covariance `cov` (SI, of the parameters `names`) to a scalar prediction
/// `f(params)` by the delta method: returns `(f(params), √(gᵀ·cov·g))`.
///
/// The gradient `g` is taken by central differences at a tenth of each parameter's standard
/// error — a step matched to the scale on which the parameter is uncertain rather than to machine
/// precision, because model predictions such as the inchworm's steady speed are only piecewise
/// smooth in the parameters. Steps are clipped to the parameter bounds.
///
/// # Errors
/// The errors of `f`, and [`Error::UnknownParam`] for a name `params` does not have.
pub fn propagate(
    params: &ParamSet,
    names: &[String],
    cov: &nalgebra::DMatrix<f64>,
    f: &(dyn Fn(&ParamSet) -> Result<f64> + Sync),
) -> Result<(f64, f64)> {
    use rayon::prelude::*;
    let value = f(params)?;
    let grad = names
        .par_iter()
        .enumerate()
        .map(|(j, name)| {
            let p = params.param(name)?;
            let h = 0.1 * cov[(j, j)].sqrt().max(1e-9 * p.value.abs().max(1e-12));
            let (a, b) = ((p.value - h).max(p.min), (p.value + h).min(p.max));
            if b <= a {
                return Ok(0.0);
            }
            let at = |v: f64| -> Result<f64> {
                let mut q = params.clone();
                q.set(name, v)?;
                f(&q)
            };
            Ok((at(b)? - at(a)?) / (b - a))
        })
        .collect::<Result<Vec<f64>>>()?;
    let g = nalgebra::DVector::from_vec(grad);
    Ok((value, (g.transpose() * cov * &g)[(0, 0)].max(0.0).sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// r_i = b·(a·x_i + u) − y_i: only the product a·b is well determined when u is small against
    /// a·x, so a and b are strongly (negatively) correlated and their valley is curved.
    struct Confounded {
        x: Vec<f64>,
        u: f64,
        y: Vec<f64>,
    }

    impl Residuals for Confounded {
        fn len(&self) -> usize {
            self.x.len()
        }
        fn eval(&self, p: &[f64], out: &mut [f64]) -> std::result::Result<(), EvalError> {
            for ((o, x), y) in out.iter_mut().zip(&self.x).zip(&self.y) {
                *o = p[1] * (p[0] * x + self.u) - y;
            }
            Ok(())
        }
    }

    /// Ten points x = 1…2, u = 0.3, truth a = b = 1, noise 0.05·z with z ten standard normal
    /// draws (Python's `random.Random(67).gauss(0, 1)`, to 4 decimals). Over 1000 such seeds the
    /// linearised interval of `a` covers the truth 92.8 % of the time and the profile interval
    /// 94.8 % (computed outside this crate); seed 67 is one where only the profile does.
    fn problem() -> Confounded {
        let z = [
            1.5196, 0.7718, 1.0201, -0.1807, 0.9965, -0.3596, -1.6205, -1.553, 0.0816, 0.2728,
        ];
        let x: Vec<f64> = (0..10).map(|i| 1.0 + i as f64 / 9.0).collect();
        let y = x.iter().zip(z).map(|(x, z)| x + 0.3 + 0.05 * z).collect();
        Confounded { x, u: 0.3, y }
    }

    /// The closed-form profile of either parameter: with one pinned the model is linear in the
    /// other, so the least cost is a projection residual.
    fn closed_profile(c: &Confounded, j: usize, v: f64) -> f64 {
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
        let (basis, target): (Vec<f64>, Vec<f64>) = if j == 0 {
            // a pinned: y ≈ b·(a x + u).
            (c.x.iter().map(|x| v * x + c.u).collect(), c.y.clone())
        } else {
            // b pinned: y − b u ≈ a·(b x).
            (
                c.x.iter().map(|x| v * x).collect(),
                c.y.iter().map(|y| y - v * c.u).collect(),
            )
        };
        dot(&target, &target) - dot(&target, &basis).powi(2) / dot(&basis, &basis)
    }

    /// Where the closed-form profile crosses `level` between `inside` and `outside`.
    fn closed_crossing(c: &Confounded, j: usize, level: f64, inside: f64, outside: f64) -> f64 {
        let (mut i, mut o) = (inside, outside);
        for _ in 0..200 {
            let m = 0.5 * (i + o);
            if closed_profile(c, j, m) <= level {
                i = m
            } else {
                o = m
            }
        }
        i
    }

    /// Fits `c` from (0.8, 1.2) within a ∈ [0.01, `a_max`], b ∈ [0.01, 100], then profiles the
    /// parameters `which` at the F-test level of 10 data and 2 parameters.
    fn fit_and_profile(
        c: &Confounded,
        a_max: f64,
        which: &[usize],
    ) -> (Solved, uncertainty::Uncertainty, Profiles) {
        let (lower, upper) = (vec![0.01, 0.01], vec![a_max, 100.0]);
        let opts = LmOptions::default();
        let fit = solve(c, &[0.8, 1.2], (&lower, &upper), &[], &opts, 0).unwrap();
        let unc = uncertainty::estimate(
            &["a", "b"],
            &fit.x,
            &lower,
            &upper,
            &fit.jacobian,
            &fit.residuals,
        );
        let threshold = f_threshold(fit.cost, 10, 2);
        let prof = confound_profiles(
            c,
            &fit.x,
            which,
            &unc.stderr,
            &[],
            (&lower, &upper),
            &opts,
            threshold,
        );
        (fit, unc, prof)
    }

    #[test]
    fn profile_intervals_are_right_where_the_linearised_ones_mislead() {
        let c = problem();
        let (fit, unc, prof) = fit_and_profile(&c, 100.0, &[0, 1]);
        let corr = unc.correlation.as_ref().unwrap();
        assert_eq!(
            uncertainty::confounded(corr).len(),
            2,
            "r = {}",
            corr[(0, 1)]
        );
        // Independent: the closed-form minimum over a fine grid refined by golden section, the
        // same F-test level, and the closed-form crossings.
        let (mut a0, mut a1) = (0.1f64, 10.0f64);
        for _ in 0..200 {
            let (m1, m2) = (a0 + 0.382 * (a1 - a0), a0 + 0.618 * (a1 - a0));
            if closed_profile(&c, 0, m1) < closed_profile(&c, 0, m2) {
                a1 = m2
            } else {
                a0 = m1
            }
        }
        let a_hat = 0.5 * (a0 + a1);
        let s_min = closed_profile(&c, 0, a_hat);
        assert!((fit.x[0] - a_hat).abs() < 1e-6, "{} vs {a_hat}", fit.x[0]);
        let t = 2.306_004_135; // t₀.₉₇₅(8)
        let level = s_min * (1.0 + t * t / 8.0);
        let b_hat = fit.x[1];
        let expect = [
            (
                closed_crossing(&c, 0, level, a_hat, 0.01),
                closed_crossing(&c, 0, level, a_hat, 10.0),
            ),
            (
                closed_crossing(&c, 1, level, b_hat, 0.01),
                closed_crossing(&c, 1, level, b_hat, 10.0),
            ),
        ];
        for (j, (iv, (lo, hi))) in prof.intervals.iter().zip(expect).enumerate() {
            let se = unc.stderr[j].unwrap();
            assert!(!iv.flat_below && !iv.flat_above, "{j}: {iv:?}");
            // The bisection stops at 1/1024 of a step of ≤ 2 se, on the outer side.
            for (got, want) in [(iv.lower, lo), (iv.upper, hi)] {
                assert!(
                    (got - want).abs() < 5e-3 * se,
                    "{j}: {got} vs {want} (se {se})"
                );
            }
            // Truth a = b = 1 inside both profile intervals.
            assert!(iv.lower < 1.0 && 1.0 < iv.upper, "{j}: profile {iv:?}");
        }
        // ... but outside the symmetric linearised interval of a (b's, [0.96, 2.01], holds it).
        let (l0, l1) = unc.ci95[0].unwrap();
        assert!(l1 < 1.0, "linearised [{l0}, {l1}] holds the truth");
        // The valley is curved: the profile interval of a is lopsided, ≈ 0.21 below â and 0.44
        // above it, where the linearised one is ± 0.28.
        let iv = prof.intervals[0];
        assert!(iv.upper - a_hat > 1.8 * (a_hat - iv.lower), "{iv:?}");
    }

    #[test]
    fn a_profile_that_reaches_a_bound_is_flat_there() {
        let c = problem();
        // The profile of a crosses the threshold at ≈ 1.048 above â ≈ 0.609: a bound at 0.9
        // comes first.
        let (_, _, prof) = fit_and_profile(&c, 0.9, &[0]);
        let iv = prof.intervals[0];
        assert!(iv.flat_above && !iv.flat_below, "{iv:?}");
        assert_eq!(iv.upper, 0.9);
        assert!((0.35..0.45).contains(&iv.lower), "{iv:?}");
        assert!(prof.evaluations > 0 && prof.failed_evaluations == 0);
    }
}
