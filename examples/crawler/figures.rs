//! What the crawler's fit report shows of the fitted model, computed right after the fit (the
//! `figures` function handed to [`sorofit::robot::least_squares`]) so the report only draws: the
//! speed curves per pressure with their pointwise 95 % bands (delta method,
//! [`sorofit::fit::band`]), the pull test's line, and the predictions behind the residuals.

use sorofit::data::Data;
use sorofit::error::{Error, Result};
use sorofit::fit::{band, FitOutcome, FitResult, Objective};

use crate::fit::CrawlerObjective;
use crate::model::{Crawler, Drive};

/// A model curve along `x` (SI) with its pointwise 95 % half-width.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Where it is evaluated (Hz).
    pub x: Vec<f64>,
    /// The predicted speed at each `x` (m/s).
    pub y: Vec<f64>,
    /// The 95 % half-width at each `x` (m/s; zero without a covariance).
    pub half_width: Vec<f64>,
}

/// What the report draws over one data block.
#[derive(Debug, Clone, PartialEq)]
pub enum BlockFigure {
    /// A speed sweep: per pressure (Pa, ascending) its curve, and the feet's friction loss a
    /// cycle (m).
    SpeedSweep {
        /// Per pressure.
        curves: Vec<(f64, Curve)>,
        /// The friction loss.
        friction_loss: f64,
    },
    /// A pull test: the fitted line through the measured spans' ends.
    ForceSpan {
        /// The stiffness (N/m).
        k: f64,
        /// The rest span (m).
        rest_span: f64,
        /// The spans' ends (m).
        span: [f64; 2],
        /// The force at each (N).
        force: [f64; 2],
    },
    /// A block the report draws nothing over.
    None,
}

/// Everything the crawler's fit report shows of the fitted model.
#[derive(Debug, Clone, PartialEq)]
pub struct Figures {
    /// Per block, in the objective's order.
    pub blocks: Vec<BlockFigure>,
    /// The model's prediction of every data point, per block (SI), for the residuals.
    pub predictions: Vec<Vec<f64>>,
}

/// Student-t 97.5 % quantile for the fit's residual degrees of freedom.
fn t975(result: &FitResult) -> f64 {
    let dof = result.n_data.saturating_sub(result.n_free).max(1) as f64;
    statrs::distribution::StudentsT::new(0.0, 1.0, dof)
        .map(|t| statrs::distribution::ContinuousCDF::inverse_cdf(&t, 0.975))
        .unwrap_or(1.96)
}

/// Computes the figures of a finished fit of `obj`.
///
/// # Errors
/// Model errors at the fitted parameters or along a curve.
pub fn figures(obj: &CrawlerObjective, outcome: &FitOutcome) -> Result<Figures> {
    let (result, params) = (&outcome.result, &outcome.params);
    let cov = result.covariance_si(params);
    let t = t975(result);
    let mut blocks = Vec::new();
    for b in obj.blocks() {
        blocks.push(match &b.dataset.data {
            Data::SpeedSweep(sw) => {
                let mut pressures = sw.amplitude.clone();
                pressures.sort_by(f64::total_cmp);
                pressures.dedup();
                let (fmin, fmax) = sw
                    .frequency
                    .iter()
                    .fold((f64::INFINITY, 0.0f64), |(a, b), f| (a.min(*f), b.max(*f)));
                let xs: Vec<f64> = (0..=60)
                    .map(|i| fmin + (fmax - fmin) * f64::from(i) / 60.0)
                    .collect();
                let duty = b.spec.get("duty").unwrap_or(0.5);
                let curves = pressures
                    .iter()
                    .map(|&p| {
                        let (y, half_width) = band(params, cov.as_ref(), t, &xs, &|q, f| {
                            Ok(Crawler::from_params(q)?.steady_speed(&Drive::new(p, f, duty)?))
                        })?;
                        Ok((
                            p,
                            Curve {
                                x: xs.clone(),
                                y,
                                half_width,
                            },
                        ))
                    })
                    .collect::<Result<_>>()?;
                BlockFigure::SpeedSweep {
                    curves,
                    friction_loss: Crawler::from_params(params)?.friction_loss(),
                }
            }
            Data::ForceSpan(fs) => {
                let (lo, hi) = fs
                    .span
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| {
                        (a.min(*s), b.max(*s))
                    });
                let model = Crawler::from_params(params)?;
                BlockFigure::ForceSpan {
                    k: model.k,
                    rest_span: model.rest_span,
                    span: [lo, hi],
                    force: [lo, hi].map(|s| model.k * (s - model.rest_span)),
                }
            }
            _ => BlockFigure::None,
        });
    }
    let predictions = obj.predictions(params).map_err(|e| Error::Invalid(e.0))?;
    Ok(Figures {
        blocks,
        predictions,
    })
}
