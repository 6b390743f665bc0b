//! Carrying a least-squares fit's covariance to a prediction (the delta method), for the
//! optimisers: the uncertainty of a predicted speed at a candidate gait.

use crate::error::Result;
use crate::params::ParamSet;

/// Propagates the covariance `cov` (SI, of the parameters `names`) to a scalar prediction
/// `f(params)` by the delta method: returns `(f(params), √(gᵀ·cov·g))`.
///
/// The gradient `g` is taken by central differences at a tenth of each parameter's standard
/// error — a step matched to the scale on which the parameter is uncertain rather than to machine
/// precision, because model predictions such as the inchworm's steady speed are only piecewise
/// smooth in the parameters. Steps are clipped to the parameter bounds.
///
/// # Errors
/// The errors of `f`, and [`Error::UnknownParam`](crate::error::Error::UnknownParam) for a name
/// `params` does not have.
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
