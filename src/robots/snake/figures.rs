//! What the snake's fit report shows of the fitted model, computed right after the fit so the
//! report only draws ([`report_fit`](super::report_fit)): each track's fitted CoM path and mean
//! speeds, each sweep's speed curves, the predictions behind the residuals, and the body at a few
//! instants.

use rayon::prelude::*;

use crate::data::Data;
use crate::error::{Error, Result};
use crate::fit::{FitOutcome, Objective};
use crate::robots::snake::fit::SnakeObjective;
use crate::robots::snake::model::{Gait, Snake, PSI};

/// A CoM track's first trial, measured and fitted.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// The track's nominal gait, valve pressure (Pa) and frequency (Hz); `None` when its trials
    /// were driven by logged commands.
    pub gait: Option<(f64, f64)>,
    /// What drove it, for legends (`4.50 psi, 0.250 Hz`, or the trial's logged commands).
    pub label: String,
    /// The measured path from its first frame (mm).
    pub measured: Vec<[f64; 2]>,
    /// The fitted path, translated onto the measured one (mm).
    pub fitted: Vec<[f64; 2]>,
    /// The measured mean speed: displacement over duration (m/s; NaN without a duration).
    pub measured_speed: f64,
    /// The fitted mean speed, likewise (m/s).
    pub fitted_speed: f64,
}

/// A speed sweep's fitted curves.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// The duration of each run (s).
    pub duration: f64,
    /// The frequencies the curves are evaluated at (Hz).
    pub frequency: Vec<f64>,
    /// Per pressure of the sweep (Pa, ascending): the mean speed at each frequency (m/s).
    pub speed: Vec<(f64, Vec<f64>)>,
}

/// What the report draws over one data block.
#[derive(Debug, Clone, PartialEq)]
pub enum BlockFigure {
    /// A CoM track.
    Track(Track),
    /// A speed sweep.
    Sweep(Sweep),
    /// A block the report draws nothing over.
    None,
}

/// The body at a few instants of a run from rest.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// The gait's valve pressure (Pa).
    pub pressure: f64,
    /// Its frequency (Hz).
    pub frequency: f64,
    /// The instants (s).
    pub t: Vec<f64>,
    /// Per instant, the link centres tail first (m).
    pub links: Vec<Vec<[f64; 2]>>,
}

/// Everything the snake's fit report shows of the fitted model.
#[derive(Debug, Clone, PartialEq)]
pub struct Figures {
    /// Per block, in the objective's order.
    pub blocks: Vec<BlockFigure>,
    /// The model's prediction of every data point, per block (SI), for the residuals.
    pub predictions: Vec<Vec<f64>>,
    /// The body under the first track's gait, when there is a track.
    pub body: Option<Body>,
}

/// Computes the figures of a finished fit of `obj`.
///
/// # Errors
/// Model errors at the fitted parameters.
pub fn figures(obj: &SnakeObjective, outcome: &FitOutcome) -> Result<Figures> {
    let params = &outcome.params;
    let model = Snake::from_params(params)?;
    let predictions = obj
        .predictions(params)
        .map_err(|e| Error::Invalid(e.to_string()))?;
    let mut first_gait: Option<Gait> = None;
    let mut blocks = Vec::new();
    for (bi, b) in obj.blocks().iter().enumerate() {
        blocks.push(match &b.dataset.data {
            Data::ComTrack(ct) if obj.is_track(bi) => {
                let gait = obj.track_gait(bi).copied();
                if let Some(g) = gait {
                    first_gait.get_or_insert(g);
                }
                match obj.track_paths(params, bi)? {
                    None => BlockFigure::None,
                    Some((measured, fitted)) => {
                        // Mean speed of the first trial: its displacement over its duration, as
                        // in the paper's protocol (and `Snake::mean_speed`).
                        let dur = ct
                            .trials
                            .first()
                            .and_then(|t| Some(t.t.last()? - t.t.first()?))
                            .unwrap_or(0.0);
                        let speed = |v: &[[f64; 2]]| match (v.first(), v.last()) {
                            (Some(a), Some(b)) if dur > 0.0 => {
                                (b[0] - a[0]).hypot(b[1] - a[1]) / dur
                            }
                            _ => f64::NAN,
                        };
                        let label = match gait {
                            Some(g) => {
                                format!("{:.2} psi, {:.3} Hz", g.pressure / PSI, g.frequency)
                            }
                            None => format!(
                                "trial `{}`, logged commands",
                                ct.trials.first().map_or("", |t| t.label.as_str())
                            ),
                        };
                        // Paths are in mm; speeds are kept in m/s like the rest.
                        BlockFigure::Track(Track {
                            gait: gait.map(|g| (g.pressure, g.frequency)),
                            label,
                            measured_speed: speed(&measured) * 1e-3,
                            fitted_speed: speed(&fitted) * 1e-3,
                            measured,
                            fitted,
                        })
                    }
                }
            }
            Data::SpeedSweep(sw) => {
                let duration = obj.sweep_duration(bi).unwrap_or(12.0);
                let mut press: Vec<f64> = sw.amplitude.clone();
                press.sort_by(f64::total_cmp);
                press.dedup();
                let lag = b
                    .spec
                    .get("phase_lag")
                    .map_or_else(|| params.get("phase_lag"), Ok)?;
                let (fmin, fmax) = sw
                    .frequency
                    .iter()
                    .fold((f64::INFINITY, 0.0f64), |(a, b), f| (a.min(*f), b.max(*f)));
                let fs: Vec<f64> = (0..=16)
                    .map(|i| fmin + (fmax - fmin) * f64::from(i) / 16.0)
                    .collect();
                let speed = press
                    .iter()
                    .map(|p| {
                        let curve = fs
                            .par_iter()
                            .map(|f| model.mean_speed(Gait::new(*p, *f, lag)?, duration))
                            .collect::<Result<Vec<f64>>>()?;
                        Ok((*p, curve))
                    })
                    .collect::<Result<_>>()?;
                BlockFigure::Sweep(Sweep {
                    duration,
                    frequency: fs,
                    speed,
                })
            }
            _ => BlockFigure::None,
        });
    }
    Ok(Figures {
        blocks,
        predictions,
        body: first_gait.map(|g| body(&model, &g)).transpose()?,
    })
}

/// The body every 3 s over the first 12 s under `gait`.
///
/// # Errors
/// Model errors.
pub fn body(model: &Snake, gait: &Gait) -> Result<Body> {
    let run = model.simulate(gait, 12.0, 3.0)?;
    Ok(Body {
        pressure: gait.pressure,
        frequency: gait.frequency,
        t: run.t,
        links: run
            .links
            .iter()
            .map(|links| links.iter().map(|l| [l[0], l[1]]).collect())
            .collect(),
    })
}
