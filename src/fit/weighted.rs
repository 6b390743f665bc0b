//! The weighted-residual plumbing of the least-squares route (steps 1–3 of [`super`]'s doc):
//! each block's raw residuals `model − data` divided by its per-point noise scale times a
//! block scale, the priors appended as residuals, and the evaluation count the progress bar
//! shows. The block scales start from the spread of each block's data where its noise is
//! unknown ([`initial_scales`]) and are re-estimated from the first pass's residuals
//! ([`rescale`]).

use std::sync::atomic::{AtomicUsize, Ordering};

use super::lsq::{EvalError, Residuals};
use super::{Block, Objective, SigmaSource};
use crate::experiment::Experiment;
use crate::params::ParamSet;

/// The residual function the solver sees: free parameters in, weighted residuals out.
pub(super) struct Weighted<'a> {
    pub(super) objective: &'a dyn Objective,
    pub(super) base: &'a ParamSet,
    /// One weight per data residual: 1/(point σ × block scale).
    pub(super) weights: Vec<f64>,
    /// Priors as (index among the free parameters, mean, sd), SI: one residual each, after the
    /// data's.
    pub(super) priors: Vec<(usize, f64, f64)>,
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

/// One weight per data residual of `blocks`: 1/(point σ × block scale).
pub(super) fn weights(blocks: &[Block], scales: &[f64]) -> Vec<f64> {
    blocks
        .iter()
        .zip(scales)
        .flat_map(|(b, s)| b.point_sigma.iter().map(move |p| 1.0 / (p * s)))
        .collect()
}

/// The residuals the solver sees, counting evaluations for the progress callback.
pub(super) struct Counted<'a> {
    pub(super) inner: Weighted<'a>,
    count: AtomicUsize,
    progress: &'a (dyn Fn(usize) + Sync),
}

impl<'a> Counted<'a> {
    /// The weighted residuals of `objective` about `exp`'s parameters, blocks scaled by
    /// `scales`, with `exp`'s priors on the `free` parameters.
    pub(super) fn new(
        exp: &'a Experiment,
        objective: &'a dyn Objective,
        free: &[&str],
        scales: &[f64],
        progress: &'a (dyn Fn(usize) + Sync),
    ) -> Self {
        Counted {
            inner: Weighted {
                objective,
                base: &exp.params,
                weights: weights(objective.blocks(), scales),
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
            count: AtomicUsize::new(0),
            progress,
        }
    }
}

impl Residuals for Counted<'_> {
    fn len(&self) -> usize {
        self.inner.len()
    }
    fn eval(&self, x: &[f64], out: &mut [f64]) -> std::result::Result<(), EvalError> {
        let n = self.count.fetch_add(1, Ordering::Relaxed);
        (self.progress)(n + 1);
        self.inner.eval(x, out)
    }
    fn jacobian(
        &self,
        x: &[f64],
    ) -> Option<std::result::Result<nalgebra::DMatrix<f64>, EvalError>> {
        let jac = self.inner.jacobian(x)?;
        let n = self.count.fetch_add(1, Ordering::Relaxed);
        (self.progress)(n + 1);
        Some(jac)
    }
}

/// The first pass's scale of each block: 1 where its noise is known, else the spread of its
/// observations (never zero).
pub(super) fn initial_scales(blocks: &[Block]) -> Vec<f64> {
    blocks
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
        .collect()
}

/// Rescales each block of estimated noise by its own RMS residual (in SI) in `residuals`, the
/// weighted residuals of a pass weighted by `scales`; other blocks keep their scale.
pub(super) fn rescale(blocks: &[Block], scales: &mut [f64], residuals: &[f64]) {
    let mut i = 0;
    for (b, s) in blocks.iter().zip(scales.iter_mut()) {
        let m = b.observed.len();
        if b.source == SigmaSource::Estimated {
            let rms = (residuals[i..i + m]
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
}

/// Block `b`'s raw residuals `model − data` (SI) from its slice `weighted` of the weighted ones,
/// the block scaled by `scale`.
pub(super) fn unweighted(b: &Block, scale: f64, weighted: &[f64]) -> Vec<f64> {
    weighted
        .iter()
        .zip(&b.point_sigma)
        .map(|(w, p)| w * p * scale)
        .collect()
}
