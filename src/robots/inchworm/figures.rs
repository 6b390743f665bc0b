//! What the inchworm's fit report shows of the fitted model, computed right after the fit so the
//! report only draws ([`report_fit`](super::report_fit)): the model curve over each pull test and
//! each voltage of a speed sweep with its pointwise 95 % band, the predictions behind the
//! residuals, and the feet over two periods of a reference drive.
//!
//! The bands are ±t·se with se from the fit's covariance by the delta method
//! ([`crate::fit::band`]); they show where the parameters' uncertainty leaves the prediction, not
//! where new measurements will fall.

use crate::data::Data;
use crate::error::{Error, Result};
use crate::fit::{band, t975, FitOutcome, Objective};
use crate::robots::inchworm::fit::InchwormObjective;
use crate::robots::inchworm::model::{Drive, Inchworm};

/// A model curve along `x` (SI) with its pointwise 95 % half-width.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Where it is evaluated (SI: span in m, frequency in Hz).
    pub x: Vec<f64>,
    /// The prediction at each `x` (SI: force in N, speed in m/s).
    pub y: Vec<f64>,
    /// The 95 % half-width at each `x` (zero without a covariance).
    pub half_width: Vec<f64>,
}

/// The curves drawn over one data block.
#[derive(Debug, Clone, PartialEq)]
pub enum BlockCurves {
    /// A pull test: force against span.
    ForceSpan(Curve),
    /// A speed sweep: speed against frequency at each voltage (V) of the sweep, ascending.
    SpeedSweep(Vec<(f64, Curve)>),
    /// A block the report draws no curve over.
    None,
}

/// The feet over two periods of the periodic steady state under one drive.
#[derive(Debug, Clone, PartialEq)]
pub struct Feet {
    /// The drive's voltage (V).
    pub volts: f64,
    /// Its frequency (Hz).
    pub frequency: f64,
    /// Its duty.
    pub duty: f64,
    /// Its period (s).
    pub period: f64,
    /// Sample times from the window's start (s).
    pub t: Vec<f64>,
    /// Front-foot position from the hind foot at the window's start (m).
    pub front: Vec<f64>,
    /// Hind-foot position from the hind foot at the window's start (m).
    pub hind: Vec<f64>,
    /// The run's mean speed (m/s).
    pub mean_speed: f64,
}

/// Everything the inchworm's fit report shows of the fitted model.
#[derive(Debug, Clone, PartialEq)]
pub struct Figures {
    /// Per block, in the objective's order.
    pub curves: Vec<BlockCurves>,
    /// The model's prediction of every data point, per block (SI), for the residuals.
    pub predictions: Vec<Vec<f64>>,
    /// The feet at the reference drive.
    pub feet: Feet,
}

/// The feet are shown at 9 kV, 16 Hz and duty 0.5: the paper's fastest drive.
const FEET_DRIVE: (f64, f64, f64) = (9e3, 16.0, 0.5);

/// Computes the figures of a finished fit of `obj`.
///
/// # Errors
/// Model errors at the fitted parameters or along a curve.
pub fn figures(obj: &InchwormObjective, outcome: &FitOutcome) -> Result<Figures> {
    let params = &outcome.params;
    let cov = outcome.result.covariance_si(params);
    let t = t975(&outcome.result);
    let predictions = obj
        .predictions(params)
        .map_err(|e| Error::Invalid(e.to_string()))?;
    let mut curves = Vec::new();
    for b in obj.blocks() {
        curves.push(match &b.dataset.data {
            Data::ForceSpan(fs) => {
                let (lo, hi) = fs
                    .span
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| {
                        (a.min(*s), b.max(*s))
                    });
                let xs: Vec<f64> = (0..=40).map(|i| lo + (hi - lo) * i as f64 / 40.0).collect();
                let (y, half_width) = band(params, cov.as_ref(), t, &xs, &|q, s| {
                    let m = Inchworm::from_params(q)?;
                    Ok(m.k * (s - m.rest_span))
                })?;
                BlockCurves::ForceSpan(Curve {
                    x: xs,
                    y,
                    half_width,
                })
            }
            Data::SpeedSweep(sw) => {
                let mut volts: Vec<f64> = sw.amplitude.clone();
                volts.sort_by(f64::total_cmp);
                volts.dedup();
                let fmax = sw.frequency.iter().fold(0.0f64, |a, b| a.max(*b));
                let fmin = sw.frequency.iter().fold(f64::INFINITY, |a, b| a.min(*b));
                let xs: Vec<f64> = (0..=60)
                    .map(|i| fmin + (fmax - fmin) * i as f64 / 60.0)
                    .collect();
                let duty = b.spec.get("duty").unwrap_or(0.5);
                let per_volt = volts
                    .iter()
                    .map(|&v| {
                        let (y, half_width) = band(params, cov.as_ref(), t, &xs, &|q, f| {
                            Inchworm::from_params(q)?.steady_speed(&Drive::new(v, f, duty)?)
                        })?;
                        Ok((
                            v,
                            Curve {
                                x: xs.clone(),
                                y,
                                half_width,
                            },
                        ))
                    })
                    .collect::<Result<_>>()?;
                BlockCurves::SpeedSweep(per_volt)
            }
            _ => BlockCurves::None,
        });
    }
    let (volts, frequency, duty) = FEET_DRIVE;
    Ok(Figures {
        curves,
        predictions,
        feet: feet(&Inchworm::from_params(params)?, volts, frequency, duty)?,
    })
}

/// The feet over two periods in the periodic steady state.
fn feet(model: &Inchworm, volts: f64, frequency: f64, duty: f64) -> Result<Feet> {
    let drive = Drive::new(volts, frequency, duty)?;
    let period = 1.0 / frequency;
    // Two periods after 40 of transient (2.5 s at 16 Hz): well into the periodic state.
    let skip = 40.0 * period;
    let run = model.simulate(&drive, skip + 2.0 * period, period / 200.0)?;
    let keep: Vec<usize> = (0..run.t.len()).filter(|&i| run.t[i] >= skip).collect();
    let t0 = keep.first().map_or(0.0, |&i| run.t[i]);
    let x0 = keep.first().map_or(0.0, |&i| run.x_hind[i]);
    Ok(Feet {
        volts,
        frequency,
        duty,
        period,
        t: keep.iter().map(|&i| run.t[i] - t0).collect(),
        front: keep.iter().map(|&i| run.x_front[i] - x0).collect(),
        hind: keep.iter().map(|&i| run.x_hind[i] - x0).collect(),
        mean_speed: run.mean_speed,
    })
}
