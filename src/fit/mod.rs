//! Fitting model parameters to lab data, with an honest account of what the data determine.
//!
//! The generic route a robot hands its data to, **weighted nonlinear least squares** ([`run`]):
//! a robot supplies an [`Objective`] (raw residuals per dataset, its gating parameters, its
//! caveats, optionally its Jacobian) and gets the weighting, the solver, the intervals, profiles,
//! warnings and adequacy tests, all described below; the result is a [`FitResult`] (the fit JSON).
//! The inchworm (pull tests and speed sweeps) and the snake (CoM tracks compared frame by frame
//! or by one normalised Fréchet distance per track, and speed sweeps) fit this way
//! ([`crate::robots::inchworm::fit`], [`crate::robots::snake::fit`]), and so does the crawler of
//! `examples/`. A robot whose data call for another method keeps that route in its own folder
//! and still reports a [`FitResult`]: the rolling robot's monotone free-bending cubic, a convex QP
//! ([`crate::robots::rolling::bending_fit`]), and its contact law by Fréchet distance and
//! multistart Nelder–Mead, with profiles and indifference ranges instead of intervals
//! ([`crate::robots::rolling::contact_fit`]).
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
//!
//! [`run`] is those steps in order; the pieces live in private files by job: the weighted
//! residuals and block scales (`weighted.rs`, steps 1–3), the solver passes and the secant
//! Jacobian (`solve.rs`, steps 2 and 4–6), profile intervals (`profile.rs`, steps 4, 7 and 8),
//! the warnings' prose (`warnings.rs`) and the JSON assembly (`json.rs`); the fit JSON's types
//! (`result.rs`) and [`propagate`] (`delta.rs`) are re-exported here.

pub mod adequacy;
mod identify;
pub mod lsq;
pub(crate) mod noise;
mod replicate;
pub(crate) mod sweep;
pub mod uncertainty;

// The least-squares route, by job (module doc); its public items are re-exported below.
mod delta;
mod json;
mod profile;
mod result;
mod solve;
mod warnings;
mod weighted;

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::data::{self, Dataset};
use crate::error::{Error, Result};
use crate::experiment::{DataSpec, Experiment};
use crate::params::ParamSet;
use json::{Assembly, Intervals};
use lsq::{EvalError, LmOptions};
use profile::{carried_profiles, f_threshold, profile_interval};
use warnings::Findings;
use weighted::{initial_scales, unweighted, Counted};

pub use delta::{band, propagate, t975};
pub use identify::{Identifiability, Verdict};
pub use replicate::replicate;
pub use result::{
    BlockResult, DatasetProvenance, FitOutcome, FitResult, IntervalMethod, NamedMatrix,
    ParamResult, ProfileInterval, Provenance,
};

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

/// Fits `exp` with `objective`, from the experiment's initial values: the steps of the module
/// doc, in order.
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
    check_sizes(exp, blocks, free.len(), n_data)?;
    let (lower, upper) = base.free_bounds();
    let bounds = (lower.as_slice(), upper.as_slice());
    let opts = LmOptions {
        max_evals: exp.fit.max_evals,
        ..LmOptions::default()
    };

    // 1–3. The weighted residuals and priors; blocks of unknown noise first scaled by the spread
    // of their own data.
    let mut scales = initial_scales(blocks);
    let mut counted = Counted::new(exp, objective, &free, &scales, progress);
    // 2, 4, 5. The solver passes: profiles of the gating parameters around least squares over
    // the others, the blocks of unknown noise rescaled between passes.
    let gating: Vec<usize> = objective
        .gating()
        .iter()
        .filter_map(|g| free.iter().position(|n| n == g))
        .collect();
    let (solved, mut total_evals, mut failed) =
        solve::passes(exp, &mut counted, &mut scales, bounds, &gating, &opts)?;
    let fitted = base
        .with_free(&solved.x)
        .map_err(|e| Error::Invalid(e.to_string()))?;

    // 6. The secant Jacobian, without the parameters the residuals do not move with.
    let lin = solve::linearise(&counted, solved, bounds);
    total_evals += lin.evaluations;
    let report = &lin.solved;

    // 7. Covariance, standard errors and t intervals of the rest; a gating parameter's interval
    // from its profile.
    let pick = |v: &[f64]| lin.keep.iter().map(|&j| v[j]).collect::<Vec<f64>>();
    let kept_names: Vec<&'static str> = lin.keep.iter().map(|&j| free[j]).collect();
    let unc = uncertainty::estimate(
        &kept_names,
        &pick(&report.x),
        &pick(&lower),
        &pick(&upper),
        &lin.jacobian,
        &report.residuals,
    );
    let mut intervals = Intervals {
        stderr: vec![None; free.len()],
        ci95: vec![None; free.len()],
        covariance: vec![None; free.len()],
        method: vec![None; free.len()],
        profile: vec![None; free.len()],
    };
    for (k, &j) in lin.keep.iter().enumerate() {
        intervals.stderr[j] = unc.stderr[k];
        intervals.ci95[j] = unc.ci95[k];
        intervals.covariance[j] = unc.ci95[k];
        intervals.method[j] = unc.ci95[k].map(|_| IntervalMethod::Covariance);
    }
    let threshold = f_threshold(report.cost, n_data, lin.keep.len() + report.profiles.len());
    let gating_ci: Vec<Option<(f64, f64)>> = report
        .profiles
        .iter()
        .map(|(_, prof)| profile_interval(prof, threshold))
        .collect();
    for ((j, _), ci) in report.profiles.iter().zip(&gating_ci) {
        if ci.is_some() {
            intervals.ci95[*j] = *ci;
            intervals.method[*j] = Some(IntervalMethod::ProfileScan);
        }
    }

    // 8. Profile intervals where the linearised one is suspect: a parameter in a confounded
    // pair (a curved valley), one whose residuals are rough (the secant is an average over
    // switches), and every one when a gating parameter's scan accepts more than its best point
    // (its uncertainty then moves the others); each profile is the union over the accepted
    // scan points. The profile is then the reported 95 % interval.
    let confounded: Vec<(usize, usize, f64)> = unc
        .correlation
        .as_ref()
        .map(uncertainty::confounded)
        .unwrap_or_default()
        .into_iter()
        .map(|(a, b, r)| (lin.keep[a], lin.keep[b], r))
        .collect();
    let mut starts = vec![report.x.clone()];
    for (_, prof) in &report.profiles {
        starts.extend(
            prof.iter()
                .filter(|p| p.cost <= threshold && p.x != report.x)
                .map(|p| p.x.clone()),
        );
    }
    let rough: Vec<usize> = lin.rough.iter().map(|&c| report.smooth[c]).collect();
    let profiled: Vec<usize> = lin
        .keep
        .iter()
        .copied()
        .filter(|j| {
            exp.fit.profile_all
                || starts.len() > 1
                || rough.contains(j)
                || confounded.iter().any(|c| c.0 == *j)
        })
        .collect();
    let pinned_gating: Vec<usize> = report.profiles.iter().map(|(g, _)| *g).collect();
    let prof = carried_profiles(
        &counted,
        &starts,
        &profiled,
        &intervals.stderr,
        &pinned_gating,
        bounds,
        &opts,
        threshold,
    );
    total_evals += prof.evaluations;
    failed += prof.failed_evaluations;
    for (&j, iv) in profiled.iter().zip(&prof.intervals) {
        intervals.profile[j] = Some(*iv);
        intervals.ci95[j] = Some((iv.lower, iv.upper));
        intervals.method[j] = Some(IntervalMethod::Profile);
    }
    let identifiability = identifiability(&free, &report.x, bounds, &lin, &unc, &intervals)?;
    let mut warnings = warnings::least_squares(&Findings {
        objective,
        uncertainty: &unc.warnings,
        free: &free,
        fitted: &fitted,
        linearised: &lin,
        gating: &gating_ci,
        confounded: &confounded,
        intervals: &intervals,
        carried: starts.len() > 1,
    })?;

    // 9. Adequacy: is each block's misfit noise or systematic?
    let (adequacy, adequacy_warnings) = adequacy::conclude(adequacy_tests(
        blocks,
        &scales,
        &report.residuals,
        &lin.jacobian,
    ));
    warnings.extend(adequacy_warnings);

    let result = json::fit_result(Assembly {
        exp,
        blocks,
        scales: &scales,
        fitted: &fitted,
        free: &free,
        intervals: &intervals,
        uncertainty: &unc,
        kept: &kept_names,
        solved: report,
        n_data,
        evaluations: total_evals,
        failed_evaluations: failed,
        warnings,
        adequacy,
        identifiability,
        start,
    })?;
    Ok(FitOutcome {
        result,
        params: fitted,
        block_sigma: scales,
    })
}

/// Each free parameter's identifiability verdict ([`identify`]), keyed by name, from the
/// linearised fit, its correlations and the profiles.
///
/// # Errors
/// [`Error::Invalid`] when a verdict cannot be serialised.
fn identifiability(
    free: &[&'static str],
    x: &[f64],
    (lower, upper): (&[f64], &[f64]),
    lin: &solve::Linearised,
    unc: &uncertainty::Uncertainty,
    intervals: &Intervals,
) -> Result<serde_json::Map<String, serde_json::Value>> {
    let mut out = serde_json::Map::new();
    for (j, name) in free.iter().enumerate() {
        let mut correlated: Vec<(&str, f64)> = Vec::new();
        if let (Some(c), Some(a)) = (&unc.correlation, lin.keep.iter().position(|&k| k == j)) {
            for (b, &k) in lin.keep.iter().enumerate() {
                if b != a && c[(a, b)].abs() > uncertainty::CORR_WARN {
                    correlated.push((free[k], c[(a, b)]));
                }
            }
        }
        correlated.sort_by(|p, q| q.1.abs().total_cmp(&p.1.abs()));
        let profile = intervals.profile[j];
        let v = identify::verdict(&identify::Evidence {
            gating: lin.solved.profiles.iter().any(|(g, _)| *g == j),
            no_effect: lin.flat.contains(&j),
            at_bound: uncertainty::at_bound(x[j], lower[j], upper[j]),
            flat: profile.map_or((false, false), |p| (p.flat_below, p.flat_above)),
            correlated,
        });
        out.insert(
            name.to_string(),
            serde_json::to_value(v).map_err(|e| Error::Invalid(e.to_string()))?,
        );
    }
    Ok(out)
}

/// Checks there is something to fit and enough data for it.
///
/// # Errors
/// [`Error::Config`] when no parameter is free; the last dataset's row error (or
/// [`Error::Invalid`]) when the `n_data` residuals do not exceed the `n_free` parameters.
fn check_sizes(exp: &Experiment, blocks: &[Block], n_free: usize, n_data: usize) -> Result<()> {
    if n_free == 0 {
        return Err(Error::Config {
            path: exp.path.clone(),
            key: "params".into(),
            message: "no parameter is free: give at least one as a table (`k = { value = 20 }`)"
                .into(),
        });
    }
    if n_data <= n_free {
        let last = blocks.last().map(|b| &b.dataset);
        return Err(match last {
            Some(d) => d
                .require_rows(d.rows + n_free + 1 - n_data, "this fit")
                .err()
                .unwrap_or_else(|| Error::Invalid("too few data".into())),
            None => Error::Invalid("no data".into()),
        });
    }
    Ok(())
}

/// The adequacy tests of every block whose data have a layout to test along (step 9), on its
/// raw residuals from the `weighted` ones, each weighted by its inverse noise variance and
/// credited with its share of the smooth parameters (its leverage in `jacobian`).
fn adequacy_tests(
    blocks: &[Block],
    scales: &[f64],
    weighted: &[f64],
    jacobian: &nalgebra::DMatrix<f64>,
) -> Vec<adequacy::Adequacy> {
    // Each block's share of the smooth parameters, for its lack-of-fit test (adequacy.rs).
    let leverage = adequacy::leverages(jacobian);
    let mut tests = Vec::new();
    let mut i = 0;
    for (b, s) in blocks.iter().zip(scales) {
        let m = b.observed.len();
        if let Some(layout) = adequacy::Layout::of(&b.dataset.data, m) {
            let raw = unweighted(b, *s, &weighted[i..i + m]);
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
    }
    tests
}
