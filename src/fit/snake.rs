//! The snake's residuals: filmed CoM tracks and speed sweeps against [`Snake`].
//!
//! - com-track (per dataset: `pressure` psi, `frequency` Hz, optional `phase_lag` rad): each
//!   trial is compared sample by sample with the simulated CoM at the same times (x and y: two
//!   residuals a sample), up to a translation fitted in closed form (the laboratory's origin does
//!   not matter, and no single noisy frame anchors the track). Tracks must start at rest with the
//!   body straight along +x, as the simulation does. The simulated CoM is interpolated linearly between its 5-ms output samples.
//! - speed-sweep with a pressure amplitude (optional `phase_lag`, `duration` s, default 12 —
//!   the paper's protocol): the mean CoM speed of a run from rest.
//!
//! Which parameters these pin down (MODELS.md §2): mainly Un/Ut, tau_a and the friction level
//! against the actuation (m·g·U against ΔS/EI); m, Ut and Un enter almost only as m·g·U, so
//! absolute friction coefficients need a pull test (`prior = [mean, sd]` on Ut, Un) and the fit
//! reports the confound as correlation when it is left out.

use rayon::prelude::*;

use super::lsq::EvalError;
use super::noise::sweep_sigma;
use super::{load_datasets, Block, Objective, SigmaSource};
use crate::data::{Amplitude, Data, Kind};
use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::models::snake::{Gait, Snake, PSI};
use crate::params::ParamSet;

/// Simulation output interval for track residuals (s). The CoM moves at ≈ 20 mm/s and turns
/// over seconds, so linear interpolation over 5 ms errs by micrometres, far below a tracker's
/// millimetre, while finer output would only cost allocation.
const SIM_DT: f64 = 5e-3;

/// What one block compares.
#[derive(Debug, Clone)]
enum Target {
    /// Trials of one gait: for each, sample times from its start (s).
    Track { gait: Gait, times: Vec<Vec<f64>> },
    /// Gaits of a speed sweep and the run duration (s).
    Sweep { gaits: Vec<Gait>, duration: f64 },
}

/// The snake's objective over an experiment's datasets.
#[derive(Debug, Clone)]
pub struct SnakeObjective {
    blocks: Vec<Block>,
    targets: Vec<Target>,
}

impl SnakeObjective {
    /// Loads and checks the experiment's datasets.
    ///
    /// # Errors
    /// Loader errors; [`Error::Config`] for a missing gait key or a voltage-driven sweep.
    pub fn new(exp: &Experiment) -> Result<Self> {
        let sets = load_datasets(exp, &[Kind::ComTrack, Kind::SpeedSweep])?;
        let default_lag = exp.params.get("phase_lag")?;
        let mut blocks = Vec::new();
        let mut targets = Vec::new();
        for (spec, ds) in exp.data.iter().zip(sets) {
            let lag = spec.get("phase_lag").unwrap_or(default_lag);
            let (observed, point_sigma, source, target) = match &ds.data {
                Data::ComTrack(ct) => {
                    spec.check_keys(&exp.path, &["pressure", "frequency", "phase_lag"])?;
                    let p = spec.require(&exp.path, "pressure", "the gait's pressure [psi]")?;
                    let f = spec.require(&exp.path, "frequency", "the gait's frequency [Hz]")?;
                    let gait = Gait::new(p * PSI, f, lag)?;
                    ds.require_rows(3, "a CoM-track fit")?;
                    let mut observed = Vec::new();
                    let mut times = Vec::new();
                    for tr in &ct.trials {
                        let (t0, x0, y0) = (tr.t[0], tr.x[0], tr.y[0]);
                        times.push(tr.t.iter().map(|t| t - t0).collect());
                        for i in 0..tr.t.len() {
                            observed.push(tr.x[i] - x0);
                            observed.push(tr.y[i] - y0);
                        }
                    }
                    let n = observed.len();
                    let (sig, src) = match spec.sigma {
                        Some(g) => (g, SigmaSource::Given),
                        None => (1.0, SigmaSource::Estimated),
                    };
                    (observed, vec![sig; n], src, Target::Track { gait, times })
                }
                Data::SpeedSweep(sw) => {
                    spec.check_keys(&exp.path, &["phase_lag", "duration"])?;
                    if sw.amplitude_kind != Amplitude::Pressure {
                        return Err(Error::Config {
                            path: exp.path.clone(),
                            key: format!("data[{}]", spec.index),
                            message: format!(
                                "{}: the snake is driven by pressure; this sweep's amplitude is a voltage",
                                spec.path.display()
                            ),
                        });
                    }
                    let duration = spec.get("duration").unwrap_or(12.0);
                    let gaits = sw
                        .amplitude
                        .iter()
                        .zip(&sw.frequency)
                        .map(|(p, f)| Gait::new(*p, *f, lag))
                        .collect::<Result<Vec<_>>>()?;
                    let (sig, src) = sweep_sigma(sw, spec.sigma);
                    (
                        sw.speed.clone(),
                        sig,
                        src,
                        Target::Sweep { gaits, duration },
                    )
                }
                _ => {
                    return Err(Error::Invalid(format!(
                        "{}: the snake uses only com-track and speed-sweep data",
                        spec.path.display()
                    )))
                }
            };
            blocks.push(Block {
                spec: spec.clone(),
                dataset: ds,
                point_sigma,
                source,
                unit: if matches!(target, Target::Track { .. }) {
                    ("mm", 1e-3)
                } else {
                    ("mm/s", 1e-3)
                },
                observed,
            });
            targets.push(target);
        }
        Ok(SnakeObjective { blocks, targets })
    }
}

impl SnakeObjective {
    /// The gait of block `i` when it is a CoM track.
    pub fn track_gait(&self, i: usize) -> Option<&Gait> {
        match self.targets.get(i) {
            Some(Target::Track { gait, .. }) => Some(gait),
            _ => None,
        }
    }

    /// The run duration (s) of block `i` when it is a speed sweep.
    pub fn sweep_duration(&self, i: usize) -> Option<f64> {
        match self.targets.get(i) {
            Some(Target::Sweep { duration, .. }) => Some(*duration),
            _ => None,
        }
    }
}

/// Linear interpolation of `(ts, ys)` (ts uniform from 0 with step `dt`) at `t`.
fn interp(ys: &[f64], dt: f64, t: f64) -> f64 {
    let u = (t / dt).max(0.0);
    let i = (u.floor() as usize).min(ys.len().saturating_sub(2));
    let w = (u - i as f64).clamp(0.0, 1.0);
    match (ys.get(i), ys.get(i + 1)) {
        (Some(a), Some(b)) => a + w * (b - a),
        (Some(a), None) => *a,
        _ => f64::NAN,
    }
}

impl Objective for SnakeObjective {
    fn blocks(&self) -> &[Block] {
        &self.blocks
    }

    fn raw_residuals(&self, p: &ParamSet, out: &mut [f64]) -> std::result::Result<(), EvalError> {
        let model = Snake::from_params(p).map_err(|e| EvalError(e.to_string()))?;
        // One simulation per trial or sweep point, all in parallel.
        enum Job<'a> {
            Trial(&'a Gait, &'a [f64]),
            Speed(&'a Gait, f64),
        }
        let jobs: Vec<Job> = self
            .targets
            .iter()
            .flat_map(|t| -> Vec<Job> {
                match t {
                    Target::Track { gait, times } => {
                        times.iter().map(|ts| Job::Trial(gait, ts)).collect()
                    }
                    Target::Sweep { gaits, duration } => {
                        gaits.iter().map(|g| Job::Speed(g, *duration)).collect()
                    }
                }
            })
            .collect();
        let results: Vec<std::result::Result<Vec<f64>, EvalError>> = jobs
            .par_iter()
            .map(|job| match job {
                Job::Trial(gait, ts) => {
                    let end = ts.last().copied().unwrap_or(0.0);
                    let run = model
                        .simulate(gait, end.max(SIM_DT), SIM_DT)
                        .map_err(|e| EvalError(e.to_string()))?;
                    let (x0, y0) = (run.x[0], run.y[0]);
                    Ok(ts
                        .iter()
                        .flat_map(|t| {
                            [
                                interp(&run.x, SIM_DT, *t) - x0,
                                interp(&run.y, SIM_DT, *t) - y0,
                            ]
                        })
                        .collect())
                }
                Job::Speed(gait, duration) => model
                    .mean_speed(gait, *duration)
                    .map(|v| vec![v])
                    .map_err(|e| EvalError(e.to_string())),
            })
            .collect();
        let observed: Vec<f64> = self
            .blocks
            .iter()
            .flat_map(|b| b.observed.iter().copied())
            .collect();
        let mut i = 0;
        for (job, r) in jobs.iter().zip(results) {
            let pred = r?;
            let m = pred.len();
            let obs = observed
                .get(i..i + m)
                .ok_or_else(|| EvalError("more predictions than data".into()))?;
            // A track's origin is a nuisance: the first frame is as noisy as any other, so
            // anchoring on it would shift every residual of the track by that frame's error.
            // The least-squares offset (mean of data − model, per coordinate) is profiled out
            // in closed form instead; it costs two of a track's hundreds of residuals.
            let (mut cx, mut cy) = (0.0, 0.0);
            if let Job::Trial(..) = job {
                let k = (m / 2).max(1) as f64;
                for (j, (p, o)) in pred.iter().zip(obs).enumerate() {
                    if j % 2 == 0 {
                        cx += (o - p) / k;
                    } else {
                        cy += (o - p) / k;
                    }
                }
            }
            for (j, (p, o)) in pred.iter().zip(obs).enumerate() {
                let c = if j % 2 == 0 { cx } else { cy };
                out[i + j] = if matches!(job, Job::Trial(..)) {
                    p + c - o
                } else {
                    p - o
                };
            }
            i += m;
        }
        if i != out.len() {
            return Err(EvalError("fewer predictions than data".into()));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn interpolation_is_linear_and_clamped() {
        let ys = [0.0, 1.0, 4.0];
        assert_eq!(super::interp(&ys, 0.5, 0.25), 0.5);
        assert_eq!(super::interp(&ys, 0.5, 0.75), 2.5);
        assert_eq!(super::interp(&ys, 0.5, 1.0), 4.0);
        assert_eq!(super::interp(&ys, 0.5, 2.0), 4.0);
    }
}
