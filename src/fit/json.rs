//! Assembling a least-squares fit's JSON ([`FitResult`]) from what the steps of [`super::run`]
//! computed in SI: each parameter's entry in its reporting unit (value, standard error, 95 %
//! interval, profile interval), the correlation and covariance matrices, each dataset's fit
//! quality and the provenance.
//!
//! Kept apart from the computation so that the JSON layout, which reports and older files rely
//! on, is written in one place.

use std::time::Instant;

use nalgebra::DMatrix;

use super::adequacy::Adequacy;
use super::solve::Solved;
use super::uncertainty::Uncertainty;
use super::weighted::unweighted;
use super::{
    Block, BlockResult, DatasetProvenance, FitResult, IntervalMethod, NamedMatrix, ParamResult,
    ProfileInterval, Provenance,
};
use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::params::ParamSet;

/// Every free parameter's uncertainty (SI), by index into the free parameters.
pub(super) struct Intervals {
    /// Standard error (linearised), where the covariance has one.
    pub(super) stderr: Vec<Option<f64>>,
    /// The reported 95 % interval, by the method in `method`.
    pub(super) ci95: Vec<Option<(f64, f64)>>,
    /// The linearised (covariance) 95 % interval.
    pub(super) covariance: Vec<Option<(f64, f64)>>,
    /// The method behind `ci95`.
    pub(super) method: Vec<Option<IntervalMethod>>,
    /// Profile-likelihood interval, where the fit profiled the parameter.
    pub(super) profile: Vec<Option<ProfileInterval>>,
}

/// What a least-squares fit's JSON is assembled from.
pub(super) struct Assembly<'a> {
    /// The experiment (names, seed, initial values, provenance).
    pub(super) exp: &'a Experiment,
    /// The objective's blocks, in experiment order.
    pub(super) blocks: &'a [Block],
    /// Each block's final scale (SI).
    pub(super) scales: &'a [f64],
    /// The fitted parameters.
    pub(super) fitted: &'a ParamSet,
    /// The free parameters' names.
    pub(super) free: &'a [&'static str],
    /// Their intervals (SI).
    pub(super) intervals: &'a Intervals,
    /// The covariance estimate of the parameters `kept`.
    pub(super) uncertainty: &'a Uncertainty,
    /// The parameters the covariance is of, in its order.
    pub(super) kept: &'a [&'static str],
    /// The solved fit (cost, termination, weighted residuals).
    pub(super) solved: &'a Solved,
    /// Residuals, the priors' included.
    pub(super) n_data: usize,
    /// Residual evaluations in all, and how many failed.
    pub(super) evaluations: usize,
    pub(super) failed_evaluations: usize,
    /// The warnings, in order.
    pub(super) warnings: Vec<String>,
    /// The adequacy tests of the blocks.
    pub(super) adequacy: Vec<Adequacy>,
    /// Each free parameter's identifiability verdict, keyed by name.
    pub(super) identifiability: serde_json::Map<String, serde_json::Value>,
    /// When the fit started (for `elapsed_s`).
    pub(super) start: Instant,
}

/// The fit JSON of a least-squares fit.
///
/// # Errors
/// [`Error::UnknownParam`] when a fitted parameter is missing from the experiment's, or
/// [`Error::Invalid`] when an entry cannot be serialised.
pub(super) fn fit_result(a: Assembly) -> Result<FitResult> {
    let params = param_entries(a.fitted, &a.exp.params, a.free, a.intervals)?;
    let (correlation, covariance) = matrices(a.uncertainty, a.kept, a.fitted)?;
    let cost = a.solved.cost;
    Ok(FitResult {
        model: a.exp.model.to_string(),
        name: a.exp.name.clone(),
        params,
        cost,
        rmse: (cost / a.n_data as f64).sqrt(),
        n_data: a.n_data,
        n_free: a.free.len(),
        termination: a.solved.termination.to_string(),
        converged: a.solved.termination.converged(),
        evaluations: a.evaluations,
        failed_evaluations: a.failed_evaluations,
        warnings: a.warnings,
        adequacy: a.adequacy,
        correlation,
        covariance,
        identifiability: a.identifiability,
        condition_number: a.uncertainty.condition,
        datasets: block_results(a.blocks, a.scales, &a.solved.residuals),
        provenance: Provenance {
            sorofit_version: env!("CARGO_PKG_VERSION").to_string(),
            config_sha256: a.exp.sha256.clone(),
            datasets: a
                .blocks
                .iter()
                .map(|b| DatasetProvenance {
                    path: b.spec.path_as_written.clone(),
                    sha256: b.dataset.sha256.clone(),
                    rows: b.dataset.rows,
                    synthetic: b.dataset.synthetic.clone(),
                })
                .collect(),
            seed: a.exp.seed,
        },
        elapsed_s: a.start.elapsed().as_secs_f64(),
    })
}

/// Every parameter's entry, in schema order and reporting units: the fitted (or fixed) value,
/// its initial value from `base`, and for a free one its intervals.
fn param_entries(
    fitted: &ParamSet,
    base: &ParamSet,
    free: &[&str],
    intervals: &Intervals,
) -> Result<serde_json::Map<String, serde_json::Value>> {
    let mut params = serde_json::Map::new();
    for p in fitted.iter() {
        let idx = free.iter().position(|n| *n == p.name);
        let stderr = idx
            .and_then(|i| intervals.stderr[i])
            .map(|s| p.to_display(s));
        let ci95 = idx
            .and_then(|i| intervals.ci95[i])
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
        if let (Some(i), Some(obj)) = (idx, value.as_object_mut()) {
            if let Some(m) = intervals.method[i] {
                let name = serde_json::to_value(m).map_err(|e| Error::Invalid(e.to_string()))?;
                obj.insert("ci95_method".into(), name);
                if let (IntervalMethod::Profile, Some((a, b))) = (m, intervals.covariance[i]) {
                    obj.insert(
                        "covariance_interval".into(),
                        serde_json::json!([p.to_display(a), p.to_display(b)]),
                    );
                }
            }
        }
        if let (Some(iv), Some(obj)) = (
            idx.and_then(|i| intervals.profile[i]),
            value.as_object_mut(),
        ) {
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
    Ok(params)
}

/// The correlation and the covariance (in reporting units) of the parameters `kept`, where the
/// estimate has them.
fn matrices(
    unc: &Uncertainty,
    kept: &[&str],
    fitted: &ParamSet,
) -> Result<(Option<NamedMatrix>, Option<NamedMatrix>)> {
    let names: Vec<String> = kept.iter().map(|s| s.to_string()).collect();
    let to_rows = |m: &DMatrix<f64>, f: &dyn Fn(usize, usize, f64) -> f64| {
        (0..m.nrows())
            .map(|i| (0..m.ncols()).map(|j| f(i, j, m[(i, j)])).collect())
            .collect::<Vec<Vec<f64>>>()
    };
    let to_si: Vec<f64> = kept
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
    Ok((correlation, covariance))
}

/// Each block's fit quality in its own unit: RMS residual and median noise scale.
fn block_results(blocks: &[Block], scales: &[f64], residuals: &[f64]) -> Vec<BlockResult> {
    let mut out = Vec::new();
    let mut i = 0;
    for (b, s) in blocks.iter().zip(scales) {
        let m = b.observed.len();
        let raw = unweighted(b, *s, &residuals[i..i + m]);
        i += m;
        let rmse = (raw.iter().map(|r| r * r).sum::<f64>() / m.max(1) as f64).sqrt();
        let mut sig: Vec<f64> = b.point_sigma.iter().map(|p| p * s).collect();
        sig.sort_by(f64::total_cmp);
        out.push(BlockResult {
            path: b.spec.path_as_written.clone(),
            kind: b.spec.kind.to_string(),
            n: m,
            rmse: rmse / b.unit.1,
            sigma: sig.get(m / 2).copied().unwrap_or(f64::NAN) / b.unit.1,
            unit: b.unit.0.to_string(),
            sigma_source: b.source,
        });
    }
    out
}
