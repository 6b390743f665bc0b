//! What the snake's fit report shows of the fitted model, computed right after the fit so the
//! report only draws ([`report_fit`](super::report_fit)): every trial's measured and fitted CoM
//! path with the fitted body at its end (and, for a Fréchet fit, the optimal coupling), each
//! track's mean speeds, each sweep's speed curves, the predictions behind the residuals, and the
//! body at a few instants.

use rayon::prelude::*;

use crate::data::Data;
use crate::data::{ComTrack, Commands};
use crate::error::{Error, Result};
use crate::fit::{FitOutcome, Objective};
use crate::metrics::frechet_coupling;
use crate::robots::snake::fit::{SnakeObjective, TrialPaths};
use crate::robots::snake::model::{Gait, Snake, PSI};

/// A CoM track: every trial, measured and fitted, and its first trial's mean speeds.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// The track's nominal gait, valve pressure (Pa) and frequency (Hz); `None` when its trials
    /// were driven by logged commands.
    pub gait: Option<(f64, f64)>,
    /// Every trial, in file order.
    pub trials: Vec<TrialFigure>,
    /// The first trial's measured mean speed: displacement over duration (m/s; NaN without a
    /// duration).
    pub measured_speed: f64,
    /// The first trial's fitted mean speed, likewise (m/s).
    pub fitted_speed: f64,
}

/// One trial of a track as its panel shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialFigure {
    /// What drove it, with units, for the panel's title: `3.50 psi, 0.167 Hz`, or for logged
    /// commands their peak pressure and mean zero-crossing frequency.
    pub drive: String,
    /// The trial's label in its file (`""` without a `trial` column).
    pub label: String,
    /// Measured and fitted paths and the fitted body at the end (mm).
    pub paths: TrialPaths,
    /// The optimal Fréchet coupling of the fitted path with the measured one, when the fit
    /// compared tracks by Fréchet distance.
    pub coupling: Option<Coupling>,
}

/// The optimal discrete Fréchet coupling of a trial's fitted path with its measured one.
#[derive(Debug, Clone, PartialEq)]
pub struct Coupling {
    /// The Fréchet distance: the length of the longest coupled pair (mm).
    pub distance: f64,
    /// The distance as a fraction of the measured path's bounding-box diagonal (what the fit
    /// minimises).
    pub normalised: f64,
    /// The longest pair, (fitted point, measured point) in mm.
    pub longest: ([f64; 2], [f64; 2]),
    /// Every coupled pair, (index into the fitted path, index into the measured path).
    pub pairs: Vec<(usize, usize)>,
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
                let paths = obj.track_trials(params, bi)?;
                if paths.is_empty() {
                    BlockFigure::None
                } else {
                    BlockFigure::Track(track(ct, gait, paths, obj.is_frechet())?)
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

/// The figure of a track whose trials `paths` were fitted (in the order of `ct`'s trials).
///
/// # Errors
/// The coupling's errors (non-finite paths) when `frechet`.
fn track(
    ct: &ComTrack,
    gait: Option<Gait>,
    paths: Vec<TrialPaths>,
    frechet: bool,
) -> Result<Track> {
    // Mean speed of the first trial: its displacement over its duration, as in the paper's
    // protocol (and `Snake::mean_speed`). Paths are in mm; speeds are kept in m/s.
    let dur = ct
        .trials
        .first()
        .and_then(|t| Some(t.t.last()? - t.t.first()?))
        .unwrap_or(0.0);
    let speed = |v: &[[f64; 2]]| match (v.first(), v.last()) {
        (Some(a), Some(b)) if dur > 0.0 => (b[0] - a[0]).hypot(b[1] - a[1]) / dur * 1e-3,
        _ => f64::NAN,
    };
    let (measured_speed, fitted_speed) = paths.first().map_or((f64::NAN, f64::NAN), |p| {
        (speed(&p.measured), speed(&p.fitted))
    });
    let several = ct.trials.len() > 1;
    let trials = paths
        .into_iter()
        .zip(&ct.trials)
        .map(|(paths, trial)| {
            let drive = match (gait, &trial.commands) {
                (Some(g), _) => {
                    let nominal = format!("{:.2} psi, {:.3} Hz", g.pressure / PSI, g.frequency);
                    if several && !trial.label.is_empty() {
                        format!("{nominal}, {}", trial.label)
                    } else {
                        nominal
                    }
                }
                (None, Some(c)) => logged_drive(c),
                (None, None) => "logged commands".to_string(),
            };
            let coupling = if frechet {
                Some(coupling(&paths)?)
            } else {
                None
            };
            Ok(TrialFigure {
                drive,
                label: trial.label.clone(),
                paths,
                coupling,
            })
        })
        .collect::<Result<_>>()?;
    Ok(Track {
        gait: gait.map(|g| (g.pressure, g.frequency)),
        trials,
        measured_speed,
        fitted_speed,
    })
}

/// The optimal Fréchet coupling of a trial's fitted path with its measured one, normalised by
/// the measured path's bounding-box diagonal as the fit's residual is
/// ([`crate::metrics::normalised_frechet`] with `diag`).
///
/// # Errors
/// The coupling's errors.
fn coupling(paths: &TrialPaths) -> Result<Coupling> {
    let (fitted, measured) = (&paths.fitted, &paths.measured);
    let (distance, pairs) = frechet_coupling(fitted, measured)?;
    let (lo, hi) = measured.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    );
    let diagonal = (hi[0] - lo[0]).hypot(hi[1] - lo[1]);
    let gap = |&(i, j): &(usize, usize)| {
        let (a, b) = (fitted[i], measured[j]);
        (a[0] - b[0]).hypot(a[1] - b[1])
    };
    let longest = pairs
        .iter()
        .max_by(|a, b| gap(a).total_cmp(&gap(b)))
        .map_or(([f64::NAN; 2], [f64::NAN; 2]), |&(i, j)| {
            (fitted[i], measured[j])
        });
    Ok(Coupling {
        distance,
        normalised: distance / diagonal,
        longest,
        pairs,
    })
}

/// A logged trial's drive for its title: the peak pressure command and the commands' mean
/// frequency, from the times each channel crosses zero (two crossings a period), e.g.
/// `logged: peak 3.50 psi, 0.167 Hz`. Without two crossings on any channel (a drive that does
/// not alternate) the frequency is left out.
pub fn logged_drive(c: &Commands) -> String {
    let peak = c
        .channels
        .iter()
        .flat_map(|ch| ch.values.iter())
        .fold(0.0f64, |a, v| a.max(v.abs()));
    // Half periods and the time they span, summed over the channels.
    let (mut halves, mut span) = (0usize, 0.0);
    for ch in &c.channels {
        let crossings: Vec<f64> =
            c.t.windows(2)
                .zip(ch.values.windows(2))
                .filter(|(_, v)| (v[0] < 0.0 && v[1] >= 0.0) || (v[0] > 0.0 && v[1] <= 0.0))
                .map(|(t, v)| t[0] + (t[1] - t[0]) * v[0] / (v[0] - v[1]))
                .collect();
        if let (Some(first), Some(last)) = (crossings.first(), crossings.last()) {
            halves += crossings.len() - 1;
            span += last - first;
        }
    }
    if halves > 0 && span > 0.0 {
        format!(
            "logged: peak {:.2} psi, {:.3} Hz",
            peak / PSI,
            halves as f64 / (2.0 * span)
        )
    } else {
        format!("logged: peak {:.2} psi", peak / PSI)
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{Channel, Interpolation};
    use crate::metrics::discrete_frechet;
    use crate::units::Dimension;

    /// Four channels of `amplitude` (Pa) · sin(2π·f·t + k·π/2), logged at 30 fps for 12 s.
    fn sine(amplitude: f64, f: f64) -> Commands {
        let t: Vec<f64> = (0..=360).map(|i| f64::from(i) / 30.0).collect();
        Commands {
            path: "sine.csv".into(),
            interpolation: Interpolation::Linear,
            directive_line: 1,
            header_line: 2,
            lines: (3..3 + t.len()).collect(),
            channels: (0..4)
                .map(|k| Channel {
                    name: format!("p{}", k + 1),
                    dimension: Dimension::Pressure,
                    unit: "kPa".into(),
                    field: k + 3,
                    values: t
                        .iter()
                        .map(|t| {
                            let phase = std::f64::consts::TAU * f * t;
                            amplitude * (phase + k as f64 * std::f64::consts::FRAC_PI_2).sin()
                        })
                        .collect(),
                })
                .collect(),
            t,
        }
    }

    #[test]
    fn a_logged_drive_is_read_from_its_commands() {
        assert_eq!(
            logged_drive(&sine(3.5 * PSI, 1.0 / 6.0)),
            "logged: peak 3.50 psi, 0.167 Hz"
        );
        assert_eq!(
            logged_drive(&sine(5.0 * PSI, 1.0 / 3.0)),
            "logged: peak 5.00 psi, 0.333 Hz"
        );
        // A drive that never alternates has no frequency to state.
        let mut held = sine(4.5 * PSI, 0.25);
        for ch in &mut held.channels {
            ch.values.iter_mut().for_each(|v| *v = v.abs());
        }
        assert_eq!(logged_drive(&held), "logged: peak 4.50 psi");
    }

    #[test]
    fn the_coupling_is_the_frechet_distance_normalised_by_the_diagonal() {
        let measured: Vec<[f64; 2]> = (0..50).map(|i| [f64::from(i), 0.0]).collect();
        let mut fitted = measured.clone();
        fitted[20][1] = 3.0;
        let paths = TrialPaths {
            measured: measured.clone(),
            fitted: fitted.clone(),
            body_end: Vec::new(),
        };
        let cp = coupling(&paths).unwrap();
        assert_eq!(cp.distance, discrete_frechet(&fitted, &measured).unwrap());
        assert_eq!(cp.distance, 3.0);
        assert_eq!(cp.longest, ([20.0, 3.0], [20.0, 0.0]));
        assert_eq!(cp.normalised, 3.0 / 49.0);
    }
}
