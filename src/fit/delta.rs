//! Carrying a least-squares fit's covariance to a prediction (the delta method): for the
//! optimisers, the uncertainty of a predicted speed at a candidate gait; for the fit stage, the
//! pointwise 95 % band of a model curve that the report then draws ([`band`]).

use rayon::prelude::*;

use super::FitResult;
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

/// Student-t 97.5 % quantile for the fit's degrees of freedom (1.96 when unknown): the factor
/// from a standard error to a two-sided 95 % half-width.
pub fn t975(result: &FitResult) -> f64 {
    let dof = result.n_data.saturating_sub(result.n_free);
    crate::numeric::stats::t_quantile(0.975, dof.max(1) as f64).unwrap_or(1.96)
}

/// A prediction `f(params, x)` and its pointwise 95 % half-width `t·se` along `xs`, with `se`
/// from the covariance `cov` (SI, of the parameters it names) by [`propagate`]; half-widths are
/// zero without a covariance.
///
/// # Errors
/// The errors of `f` and of [`propagate`].
pub fn band(
    params: &ParamSet,
    cov: Option<&(Vec<String>, nalgebra::DMatrix<f64>)>,
    t: f64,
    xs: &[f64],
    f: &(dyn Fn(&ParamSet, f64) -> Result<f64> + Sync),
) -> Result<(Vec<f64>, Vec<f64>)> {
    let pts: Vec<(f64, f64)> = xs
        .par_iter()
        .map(|&x| match cov {
            Some((names, c)) => propagate(params, names, c, &|q| f(q, x)),
            None => f(params, x).map(|v| (v, 0.0)),
        })
        .collect::<Result<_>>()?;
    Ok(pts.into_iter().map(|(v, se)| (v, t * se)).unzip())
}

#[cfg(test)]
mod tests {
    use super::band;
    use crate::params::{ParamSet, ParamSpec};

    const SCHEMA: &[ParamSpec] = &[ParamSpec {
        name: "k",
        unit: "N/m",
        to_si: 1.0,
        default: 2.0,
        min: 0.0,
        max: 10.0,
        meaning: "slope",
    }];

    #[test]
    fn a_linear_prediction_has_a_band_t_times_its_exact_standard_error() {
        let params = ParamSet::from_schema("t", SCHEMA).unwrap();
        let cov = (
            vec!["k".to_string()],
            nalgebra::DMatrix::from_element(1, 1, 0.04),
        );
        let xs = [1.0, 2.0, -3.0];
        let line = |q: &ParamSet, x: f64| Ok(q.get("k")? * x);
        let (v, hw) = band(&params, Some(&cov), 2.0, &xs, &line).unwrap();
        for ((x, v), hw) in xs.iter().zip(&v).zip(&hw) {
            assert!((v - 2.0 * x).abs() < 1e-12, "value {v} at {x}");
            // se = |x|·√0.04 = 0.2·|x|; the band is t = 2 of them.
            assert!((hw - 0.4 * x.abs()).abs() < 1e-9, "half-width {hw} at {x}");
        }
        let (v0, hw0) = band(&params, None, 2.0, &xs, &line).unwrap();
        assert_eq!(v0, v);
        assert!(hw0.iter().all(|h| *h == 0.0));
    }
}
