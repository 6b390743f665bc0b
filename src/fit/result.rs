//! The fit JSON's types (`fits/NAME.json`), shared by all three fitting routes: each writes a
//! [`FitResult`], and the reports and the optimisers read one back ([`FitResult::read`]) and
//! apply it to a model's parameters ([`FitResult::apply`], [`FitResult::covariance_si`]).
//!
//! Plain serde types: the JSON layout is the contract with the reports and with older files.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{adequacy, SigmaSource};
use crate::error::{Error, Result};
use crate::params::ParamSet;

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

/// The method behind a parameter's reported `ci95`, written as its `ci95_method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntervalMethod {
    /// Student-t interval from the linearised covariance.
    Covariance,
    /// Profile likelihood (the others re-fitted) against the F-test threshold.
    Profile,
    /// A gating parameter's profile scan, at the scan's resolution.
    ProfileScan,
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
    /// `synthetic (seed N)` when the file says it is synthetic.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub synthetic: Option<String>,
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
    /// One identifiability verdict per free parameter ([`super::Identifiability`]), keyed by
    /// name; empty for routes that do not assess it and in older files.
    #[serde(default, skip_serializing_if = "serde_json::Map::is_empty")]
    pub identifiability: serde_json::Map<String, serde_json::Value>,
    /// Condition number of JᵀJ with the Jacobian's columns scaled to unit norm, when computed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub condition_number: Option<f64>,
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

    /// The method behind `name`'s reported `ci95`: its `ci95_method`, or the covariance for a
    /// file written before the key existed.
    pub fn ci95_method(&self, name: &str) -> Option<IntervalMethod> {
        let v = self.params.get(name)?;
        match v.get("ci95_method") {
            Some(m) => serde_json::from_value(m.clone()).ok(),
            None => v
                .get("ci95")
                .filter(|c| !c.is_null())
                .map(|_| IntervalMethod::Covariance),
        }
    }

    /// The linearised (covariance) 95 % interval of `name`: its `covariance_interval` when the
    /// reported `ci95` comes from another method, else the `ci95` itself.
    pub fn covariance_interval(&self, name: &str) -> Option<[f64; 2]> {
        let v = self.params.get(name)?;
        match self.ci95_method(name)? {
            IntervalMethod::Covariance => serde_json::from_value(v.get("ci95")?.clone()).ok(),
            _ => serde_json::from_value(v.get("covariance_interval")?.clone()).ok(),
        }
    }

    /// The indifference range `[lower, upper]` (reporting unit) a cost-based fit (the rolling
    /// robot's Fréchet contact fit) gives `name` instead of a confidence interval: where its
    /// profile stays within the noise floor of the optimum.
    pub fn indifference(&self, name: &str) -> Option<[f64; 2]> {
        self.params
            .get(name)
            .and_then(|v| v.get("indifference"))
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
