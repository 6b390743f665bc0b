//! The inchworm's residuals: pull tests and speed sweeps against [`Inchworm`].
//!
//! - force–span (pull test, feet held, no voltage): `F = k·(span − rest_span)`, so the block pins
//!   `k` (slope) and `rest_span` (intercept) and nothing else;
//! - speed–frequency sweeps at several voltages: the steady speed of the event-exact model at each
//!   (voltage, frequency) point, evaluated in parallel. One voltage alone confounds `beta` with
//!   damping (docs/models.md §1); three voltages separate them.

use rayon::prelude::*;

use crate::data::{Amplitude, Data, Kind};
use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::fit::lsq::EvalError;
use crate::fit::sweep::{self, SweepDrive};
use crate::fit::{load_datasets, Block, Objective, SigmaSource};
use crate::params::ParamSet;
use crate::robots::inchworm::model::{Drive, Inchworm};

/// How the inchworm reads a speed sweep: driven by voltage, two rows at least.
const SWEEP: SweepDrive = SweepDrive {
    robot: "inchworm",
    amplitude: Amplitude::Voltage,
    min_rows: 2,
};

/// What one block compares.
#[derive(Debug, Clone)]
enum Target {
    /// Spans (m) of a pull test.
    Pull { span: Vec<f64> },
    /// Drives of a speed sweep.
    Sweep { drives: Vec<Drive> },
}

/// The inchworm's objective over an experiment's datasets.
#[derive(Debug, Clone)]
pub struct InchwormObjective {
    blocks: Vec<Block>,
    targets: Vec<Target>,
}

impl InchwormObjective {
    /// Loads and checks the experiment's datasets.
    ///
    /// # Errors
    /// Loader errors; [`Error::Config`] for a sweep whose amplitude is a pressure; too few rows.
    pub fn new(exp: &Experiment) -> Result<Self> {
        let sets = load_datasets(exp, &[Kind::ForceSpan, Kind::SpeedSweep])?;
        let mut blocks = Vec::new();
        let mut targets = Vec::new();
        for (spec, ds) in exp.data.iter().zip(sets) {
            spec.check_keys(
                &exp.path,
                if spec.kind == Kind::SpeedSweep {
                    &["duty"]
                } else {
                    &[]
                },
            )?;
            let (block, target) = match &ds.data {
                Data::ForceSpan(fs) => {
                    ds.require_rows(2, "a force–span fit (slope and intercept)")?;
                    let n = fs.force.len();
                    let (sigma, source) = match spec.sigma {
                        Some(g) => (g, SigmaSource::Given),
                        None => match line_noise(&fs.span, &fs.force) {
                            Some(s) => (s, SigmaSource::Regression),
                            None => (1.0, SigmaSource::Estimated),
                        },
                    };
                    let target = Target::Pull {
                        span: fs.span.clone(),
                    };
                    let observed = fs.force.clone();
                    let block = Block {
                        spec: spec.clone(),
                        dataset: ds,
                        point_sigma: vec![sigma; n],
                        source,
                        unit: ("mN", 1e-3),
                        observed,
                    };
                    (block, target)
                }
                Data::SpeedSweep(_) => {
                    let duty = spec.get("duty").unwrap_or(0.5);
                    let (block, drives) =
                        sweep::block(exp, spec, ds, &SWEEP, |v, f| Drive::new(v, f, duty))?;
                    (block, Target::Sweep { drives })
                }
                _ => {
                    return Err(Error::Invalid(format!(
                        "{}: the inchworm uses only force-span and speed-sweep data",
                        spec.path.display()
                    )))
                }
            };
            blocks.push(block);
            targets.push(target);
        }
        Ok(InchwormObjective { blocks, targets })
    }
}

/// The noise of a pull test from its own straight-line fit: √(SSR/(n − 2)).
///
/// The pull test's model is exactly linear, so its noise is known before the joint fit. Taking
/// it from the joint fit's residuals instead would let the speed sweep bend `k`, then read the
/// bend as pull-test noise and down-weight the pull test further. `None` when there are fewer than
/// three points, no spread in span, or a perfect fit.
fn line_noise(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len() as f64;
    if x.len() < 3 {
        return None;
    }
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let b = x
        .iter()
        .zip(y)
        .map(|(u, v)| (u - mx) * (v - my))
        .sum::<f64>()
        / sxx;
    let ssr: f64 = x
        .iter()
        .zip(y)
        .map(|(u, v)| (v - my - b * (u - mx)).powi(2))
        .sum();
    let s = (ssr / (n - 2.0)).sqrt();
    (s > 0.0 && s.is_finite()).then_some(s)
}

impl Objective for InchwormObjective {
    fn blocks(&self) -> &[Block] {
        &self.blocks
    }

    /// Static friction only decides whether a foot breaks loose at a voltage switch (the muscle
    /// force jumps there), so the steady speed is piecewise constant in `mu_static`.
    fn gating(&self) -> &'static [&'static str] {
        &["mu_static"]
    }

    fn raw_residuals(&self, p: &ParamSet, out: &mut [f64]) -> std::result::Result<(), EvalError> {
        let model = Inchworm::from_params(p).map_err(|e| EvalError(e.to_string()))?;
        let mut i = 0;
        for (b, t) in self.blocks.iter().zip(&self.targets) {
            let m = b.observed.len();
            let dst = &mut out[i..i + m];
            match t {
                Target::Pull { span } => {
                    for ((r, s), f) in dst.iter_mut().zip(span).zip(&b.observed) {
                        *r = model.k * (s - model.rest_span) - f;
                    }
                }
                Target::Sweep { drives } => {
                    let speeds: Vec<std::result::Result<f64, EvalError>> = drives
                        .par_iter()
                        .map(|d| model.steady_speed(d).map_err(|e| EvalError(e.to_string())))
                        .collect();
                    for ((r, v), o) in dst.iter_mut().zip(speeds).zip(&b.observed) {
                        *r = v? - o;
                    }
                }
            }
            i += m;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pull_noise_from_its_own_line() {
        // Residuals ±1 around y = 2x + 1: SSR = 4, n − 2 = 2, so σ = √2.
        let x = [0.0, 1.0, 2.0, 3.0];
        let y = [2.0, 2.0, 6.0, 6.0];
        let s = line_noise(&x, &y).unwrap();
        let (mx, my) = (1.5, 4.0);
        let b = 1.6; // Σ(x−x̄)(y−ȳ)/Σ(x−x̄)² = 8/5
        let ssr: f64 = x
            .iter()
            .zip(&y)
            .map(|(u, v)| (v - my - b * (u - mx)).powi(2))
            .sum();
        assert!((s - (ssr / 2.0).sqrt()).abs() < 1e-12);
        assert!(line_noise(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]).is_none());
    }
}
