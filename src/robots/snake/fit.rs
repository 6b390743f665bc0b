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
//! Smooth residuals, differentiated by the model: the model's fixed-step time-stepping has no
//! accept/reject decisions, and its per-step friction solution is piecewise smooth in the
//! parameters, with pieces wider than 1e-5 relative at the headline gaits (crate::robots::snake::model,
//! Sensitivities). The least-squares objective therefore gives the solver its Jacobian
//! ([`Objective::jacobian`]) from the model's forward sensitivities: one run per trial or sweep
//! point gives its rows for all free parameters, exact on the run's piece (tested against
//! central differences of the residuals), where forward differences took a run per parameter
//! and a √ε-step truncation. A free parameter the sensitivities do not follow (the gait's
//! `phase_lag`, the step `dt`) sends the fit back to forward differences, which are clean here
//! too: the elasticities ∂ln v/∂ln p of 12-s speeds from forward steps of 1.5e-8 relative agree
//! with central ones of 6e-6 to ≤ 1e-5. The Fréchet objective is a min–max over the path, not
//! smooth where its maximising pair changes, yet forward differences serve it as well: on the
//! shipped `fits/snake_frechet.toml` they reach the same optimum as central ones (every value
//! within 0.02 % of its interval's width) in 239 evaluations instead of 322.
//!
//! Which parameters these pin down (docs/models.md §2): mainly Un/Ut, tau_a and the friction level
//! against the actuation (m·g·U against ΔS/EI); m, Ut and Un enter almost only as m·g·U, so
//! absolute friction coefficients need a pull test (`prior = [mean, sd]` on Ut, Un) and the fit
//! reports the confound as correlation when it is left out.

use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::data::{Amplitude, ComTrack, Data, Kind};
use crate::error::{Error, Result};
use crate::experiment::DataSpec;
use crate::experiment::{Experiment, TrackObjective};
use crate::fit::lsq::EvalError;
use crate::fit::sweep::{self, SweepDrive};
use crate::fit::{load_datasets, Block, Objective, SigmaSource};
use crate::metrics::{normalised_frechet, Normalise};
use crate::params::ParamSet;
use crate::robots::snake::model::{Drive, Gait, Schedule, Snake, SnakeRun, DIFFERENTIABLE, PSI};

/// Simulation output interval for track residuals (s). The CoM moves at ≈ 20 mm/s and turns
/// over seconds, so linear interpolation over 5 ms errs by micrometres, far below a tracker's
/// millimetre, while finer output would only cost allocation.
const SIM_DT: f64 = 5e-3;

/// How the snake reads a speed sweep: driven by pressure, any number of rows.
const SWEEP: SweepDrive = SweepDrive {
    robot: "snake",
    amplitude: Amplitude::Pressure,
    min_rows: 1,
};

/// What one block compares.
#[derive(Debug, Clone)]
enum Target {
    /// Trials of one nominal gait, or each driven by its logged commands (`gait` then `None`):
    /// for each, its drive, sample times from its start (s) and the measured displacements from
    /// its first sample, interleaved x, y (m).
    Track {
        gait: Option<Gait>,
        drives: Vec<Drive>,
        times: Vec<Vec<f64>>,
        measured: Vec<Vec<f64>>,
    },
    /// Gaits of a speed sweep and the run duration (s).
    Sweep { gaits: Vec<Gait>, duration: f64 },
}

/// The snake's objective over an experiment's datasets.
#[derive(Debug, Clone)]
pub struct SnakeObjective {
    blocks: Vec<Block>,
    targets: Vec<Target>,
    /// Tracks compared by normalised Fréchet distance instead of frame by frame.
    frechet: bool,
}

impl SnakeObjective {
    /// Loads and checks the experiment's datasets.
    ///
    /// # Errors
    /// Loader errors; [`Error::Config`] for a missing gait key or a voltage-driven sweep.
    pub fn new(exp: &Experiment) -> Result<Self> {
        let sets = load_datasets(exp, &[Kind::ComTrack, Kind::SpeedSweep])?;
        let default_lag = exp.params.get("phase_lag")?;
        let frechet = exp.fit.objective == TrackObjective::Frechet;
        let mut blocks = Vec::new();
        let mut targets = Vec::new();
        for (spec, ds) in exp.data.iter().zip(sets) {
            let lag = spec.get("phase_lag").unwrap_or(default_lag);
            let (block, target) = match &ds.data {
                Data::ComTrack(ct) => {
                    spec.check_keys(&exp.path, &["pressure", "frequency", "phase_lag"])?;
                    let (gait, drives) = track_drives(exp, spec, ct, lag)?;
                    ds.require_rows(3, "a CoM-track fit")?;
                    let mut times = Vec::new();
                    let mut measured = Vec::new();
                    for tr in &ct.trials {
                        let (t0, x0, y0) = (tr.t[0], tr.x[0], tr.y[0]);
                        times.push(tr.t.iter().map(|t| t - t0).collect());
                        measured.push(
                            (0..tr.t.len())
                                .flat_map(|i| [tr.x[i] - x0, tr.y[i] - y0])
                                .collect::<Vec<f64>>(),
                        );
                    }
                    // Least squares compares every frame; the Fréchet objective one distance
                    // per trial, whose target is 0.
                    let observed: Vec<f64> = if frechet {
                        vec![0.0; measured.len()]
                    } else {
                        measured.concat()
                    };
                    let n = observed.len();
                    let (sig, src) = match (spec.sigma, frechet) {
                        (Some(g), false) => (g, SigmaSource::Given),
                        _ => (1.0, SigmaSource::Estimated),
                    };
                    let block = Block {
                        spec: spec.clone(),
                        dataset: ds,
                        point_sigma: vec![sig; n],
                        source: src,
                        unit: if frechet {
                            ("% of the track's diagonal", 1e-2)
                        } else {
                            ("mm", 1e-3)
                        },
                        observed,
                    };
                    let target = Target::Track {
                        gait,
                        drives,
                        times,
                        measured,
                    };
                    (block, target)
                }
                Data::SpeedSweep(_) => {
                    spec.check_keys(&exp.path, &["phase_lag", "duration"])?;
                    let duration = spec.get("duration").unwrap_or(12.0);
                    let (block, gaits) =
                        sweep::block(exp, spec, ds, &SWEEP, |p, f| Gait::new(p, f, lag))?;
                    (block, Target::Sweep { gaits, duration })
                }
                _ => {
                    return Err(Error::Invalid(format!(
                        "{}: the snake uses only com-track and speed-sweep data",
                        spec.path.display()
                    )))
                }
            };
            blocks.push(block);
            targets.push(target);
        }
        Ok(SnakeObjective {
            blocks,
            targets,
            frechet,
        })
    }
}

impl SnakeObjective {
    /// The nominal gait of block `i` when it is a CoM track driven by one (not by logged
    /// commands).
    pub fn track_gait(&self, i: usize) -> Option<&Gait> {
        match self.targets.get(i) {
            Some(Target::Track { gait, .. }) => gait.as_ref(),
            _ => None,
        }
    }

    /// Whether block `i` is a CoM track.
    pub fn is_track(&self, i: usize) -> bool {
        matches!(self.targets.get(i), Some(Target::Track { .. }))
    }

    /// The run duration (s) of block `i` when it is a speed sweep.
    pub fn sweep_duration(&self, i: usize) -> Option<f64> {
        match self.targets.get(i) {
            Some(Target::Sweep { duration, .. }) => Some(*duration),
            _ => None,
        }
    }
}

/// One simulation of the objective: a trial of a track (its gait, frame times and measured
/// displacements) or a sweep point (its gait and duration).
enum Job<'a> {
    Trial(&'a Drive, &'a [f64], &'a [f64]),
    Speed(&'a Gait, f64),
}

impl SnakeObjective {
    /// The simulations behind the residuals, in residual order.
    fn jobs(&self) -> Vec<Job<'_>> {
        self.targets
            .iter()
            .flat_map(|t| -> Vec<Job> {
                match t {
                    Target::Track {
                        drives,
                        times,
                        measured,
                        ..
                    } => drives
                        .iter()
                        .zip(times)
                        .zip(measured)
                        .map(|((d, ts), m)| Job::Trial(d, ts, m))
                        .collect(),
                    Target::Sweep { gaits, duration } => {
                        gaits.iter().map(|g| Job::Speed(g, *duration)).collect()
                    }
                }
            })
            .collect()
    }

    /// The residuals' Jacobian by the model's forward sensitivities: one run per trial or sweep
    /// point, as for the residuals. A trial's rows are the interpolated CoM sensitivities less
    /// their mean over the trial (the profiled-out translation moves with the path); a sweep
    /// point's row is its mean speed's.
    fn sensitivity_jacobian(
        &self,
        p: &ParamSet,
        free: &[&str],
    ) -> std::result::Result<DMatrix<f64>, EvalError> {
        let model = Snake::from_params(p).map_err(|e| EvalError(e.to_string()))?;
        let jobs = self.jobs();
        let err = |e: Error| EvalError(e.to_string());
        let rows: Vec<std::result::Result<Vec<Vec<f64>>, EvalError>> = jobs
            .par_iter()
            .map(|job| match job {
                Job::Trial(drive, ts, _) => {
                    let end = ts.last().copied().unwrap_or(0.0);
                    let (_, sens) = model
                        .simulate_with_sensitivities(*drive, end.max(SIM_DT), SIM_DT, free)
                        .map_err(err)?;
                    let mut rows = vec![vec![0.0; free.len()]; 2 * ts.len()];
                    for (coord, samples) in [&sens.x, &sens.y].into_iter().enumerate() {
                        for j in 0..free.len() {
                            let col: Vec<f64> = samples.iter().map(|r| r[j]).collect();
                            let at: Vec<f64> =
                                ts.iter().map(|t| interp(&col, SIM_DT, *t)).collect();
                            let mean = at.iter().sum::<f64>() / at.len().max(1) as f64;
                            for (i, a) in at.iter().enumerate() {
                                rows[2 * i + coord][j] = a - mean;
                            }
                        }
                    }
                    Ok(rows)
                }
                Job::Speed(gait, duration) => model
                    .simulate_with_sensitivities(*gait, *duration, *duration, free)
                    .map(|(_, sens)| vec![sens.mean_speed])
                    .map_err(err),
            })
            .collect();
        let n: usize = self.blocks.iter().map(|b| b.observed.len()).sum();
        let mut jac = DMatrix::zeros(n, free.len());
        let mut i = 0;
        for r in rows {
            for row in r? {
                if i >= n {
                    return Err(EvalError("more predictions than data".into()));
                }
                for (j, v) in row.iter().enumerate() {
                    jac[(i, j)] = *v;
                }
                i += 1;
            }
        }
        if i != n {
            return Err(EvalError("fewer predictions than data".into()));
        }
        Ok(jac)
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

    /// Least squares only: the Fréchet distance is a min–max over the path, not differentiable
    /// where its maximising pair changes, and keeps finite differences.
    fn jacobian(
        &self,
        p: &ParamSet,
        free: &[&str],
    ) -> Option<std::result::Result<DMatrix<f64>, EvalError>> {
        if self.frechet || !free.iter().all(|n| DIFFERENTIABLE.contains(n)) {
            return None;
        }
        Some(self.sensitivity_jacobian(p, free))
    }

    fn notes(&self) -> Vec<String> {
        if self.frechet {
            vec![
                "tracks are compared by normalised Fréchet distance (one residual a trial): the \
                 intervals linearise a min–max and are indicative only"
                    .into(),
            ]
        } else {
            Vec::new()
        }
    }

    fn raw_residuals(&self, p: &ParamSet, out: &mut [f64]) -> std::result::Result<(), EvalError> {
        let model = Snake::from_params(p).map_err(|e| EvalError(e.to_string()))?;
        // One simulation per trial or sweep point, all in parallel.
        let jobs = self.jobs();
        let results: Vec<std::result::Result<Vec<f64>, EvalError>> = jobs
            .par_iter()
            .map(|job| match job {
                Job::Trial(drive, ts, m) => {
                    let sim = aligned_path(&model, drive, ts, m)?;
                    if self.frechet {
                        let pts = |v: &[f64]| v.chunks(2).map(|c| [c[0], c[1]]).collect::<Vec<_>>();
                        normalised_frechet(&pts(&sim), &pts(m), Normalise::Diagonal, None)
                            .map(|d| vec![d])
                            .map_err(|e| EvalError(e.to_string()))
                    } else {
                        Ok(sim.iter().zip(*m).map(|(p, o)| p - o).collect())
                    }
                }
                Job::Speed(gait, duration) => model
                    .mean_speed(*gait, *duration)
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
            let r = r?;
            for (j, v) in r.iter().enumerate() {
                let slot = out
                    .get_mut(i + j)
                    .ok_or_else(|| EvalError("more predictions than data".into()))?;
                // Trials already return residuals (least squares) or distances whose target is
                // 0; a sweep point returns its speed.
                *slot = match job {
                    Job::Trial(..) => *v,
                    Job::Speed(..) => v - observed.get(i + j).copied().unwrap_or(f64::NAN),
                };
            }
            i += r.len();
        }
        if i != out.len() {
            return Err(EvalError("fewer predictions than data".into()));
        }
        Ok(())
    }
}

/// The simulated CoM displacements of a trial at its frame times (interleaved x, y; m), shifted
/// onto the measured ones `m` by the least-squares translation. A track's origin is a nuisance:
/// the first frame is as noisy as any other, so anchoring on it would shift every residual of the
/// track by that frame's error; the offset (mean of data − model, per coordinate) is profiled out
/// in closed form instead, at the cost of two of a track's hundreds of residuals.
fn aligned_path(
    model: &Snake,
    drive: &Drive,
    ts: &[f64],
    m: &[f64],
) -> std::result::Result<Vec<f64>, EvalError> {
    aligned_run(model, drive, ts, m).map(|(sim, _, _)| sim)
}

/// [`aligned_path`], with the run behind it and the translation `c` it added to the run's
/// displacements from its first sample (m), so that plots can move the body by the same.
fn aligned_run(
    model: &Snake,
    drive: &Drive,
    ts: &[f64],
    m: &[f64],
) -> std::result::Result<(Vec<f64>, SnakeRun, [f64; 2]), EvalError> {
    let end = ts.last().copied().unwrap_or(0.0);
    let run = model
        .simulate(drive, end.max(SIM_DT), SIM_DT)
        .map_err(|e| EvalError(e.to_string()))?;
    let (x0, y0) = (run.x[0], run.y[0]);
    let mut sim: Vec<f64> = ts
        .iter()
        .flat_map(|t| {
            [
                interp(&run.x, SIM_DT, *t) - x0,
                interp(&run.y, SIM_DT, *t) - y0,
            ]
        })
        .collect();
    let k = (sim.len() / 2).max(1) as f64;
    let mut c = [0.0, 0.0];
    for (j, (p, o)) in sim.iter().zip(m).enumerate() {
        c[j % 2] += (o - p) / k;
    }
    for (j, p) in sim.iter_mut().enumerate() {
        *p += c[j % 2];
    }
    Ok((sim, run, c))
}

/// The drive of every trial of a com-track: the logged commands when the file has command
/// columns (then the experiment must not give a nominal gait, which would be ignored), else the
/// square-wave gait of the entry's `pressure` (psi), `frequency` (Hz) and phase lag `lag`.
///
/// # Errors
/// Errors naming the experiment entry for missing or contradicting keys; the
/// schedule's errors for command columns the snake does not have.
fn track_drives(
    exp: &Experiment,
    spec: &DataSpec,
    ct: &ComTrack,
    lag: f64,
) -> Result<(Option<Gait>, Vec<Drive>)> {
    let logged: Vec<_> = ct
        .trials
        .iter()
        .filter_map(|t| t.commands.as_ref())
        .collect();
    if logged.is_empty() {
        let p = spec.require(&exp.path, "pressure", "the gait's pressure [psi]")?;
        let f = spec.require(&exp.path, "frequency", "the gait's frequency [Hz]")?;
        let gait = Gait::new(p * PSI, f, lag)?;
        return Ok((Some(gait), vec![Drive::from(gait); ct.trials.len()]));
    }
    if let Some(key) = ["pressure", "frequency", "phase_lag"]
        .into_iter()
        .find(|k| spec.get(k).is_some())
    {
        return Err(Error::Invalid(format!(
            "{}: data[{}].{key}: {} logs the commands each trial was sent, which the fit \
             uses; a nominal gait would be ignored, so remove `{key}`",
            exp.path.display(),
            spec.index,
            spec.path.display()
        )));
    }
    let n_links = exp.params.get("n_links")? as usize;
    let drives = logged
        .into_iter()
        .map(|c| Schedule::new(c, n_links).map(Drive::from))
        .collect::<Result<_>>()?;
    Ok((None, drives))
}

/// One trial of a CoM track as plots draw it, in mm.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialPaths {
    /// The measured path, displacements from its first frame.
    pub measured: Vec<[f64; 2]>,
    /// The fitted path at the same frames, translated onto the measured one as the residuals
    /// compare them.
    pub fitted: Vec<[f64; 2]>,
    /// The fitted body at the trial's last frame: link centres, tail first, moved by the same
    /// translation as the fitted path.
    pub body_end: Vec<[f64; 2]>,
}

impl SnakeObjective {
    /// Whether tracks are compared by normalised Fréchet distance (else frame by frame).
    pub fn is_frechet(&self) -> bool {
        self.frechet
    }

    /// Every trial of block `i` (empty when it is not a track), measured and fitted at `p`, for
    /// plots.
    ///
    /// # Errors
    /// Model errors at `p`.
    pub fn track_trials(&self, p: &ParamSet, i: usize) -> Result<Vec<TrialPaths>> {
        let Some(Target::Track {
            drives,
            times,
            measured,
            ..
        }) = self.targets.get(i)
        else {
            return Ok(Vec::new());
        };
        let model = Snake::from_params(p)?;
        let mm = |v: &[f64]| v.chunks(2).map(|c| [c[0] * 1e3, c[1] * 1e3]).collect();
        drives
            .par_iter()
            .zip(times)
            .zip(measured)
            .map(|((drive, ts), m)| {
                let (sim, run, c) =
                    aligned_run(&model, drive, ts, m).map_err(|e| Error::Invalid(e.0))?;
                let (x0, y0) = (run.x[0], run.y[0]);
                let body_end = run.links.last().map_or(Vec::new(), |links| {
                    links
                        .iter()
                        .map(|l| [(l[0] - x0 + c[0]) * 1e3, (l[1] - y0 + c[1]) * 1e3])
                        .collect()
                });
                Ok(TrialPaths {
                    measured: mm(m),
                    fitted: mm(&sim),
                    body_end,
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::Objective;

    #[test]
    fn sensitivity_jacobian_matches_central_differences_of_the_residuals() {
        // The shipped experiment (nine tracks, a sweep) at its fitted values: every residual's
        // derivative in Ut, Un, dS and tau_a from one sensitivity run per trial against central
        // differences of the residuals. Over 6,500 residuals from 16 runs, steps of 1e-5 and
        // 1e-4 relative already move some run onto other active sets (the columns then disagree
        // by 1e-4–2e-3); at 1e-6 none does and they agree to 4e-9–7e-9 (rounding), so 1e-7
        // passes exact derivatives only.
        let toml = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fits/snake.toml");
        let exp = Experiment::read(&toml, &crate::robots::registry().catalogue()).unwrap();
        let obj = SnakeObjective::new(&exp).unwrap();
        let mut p = exp.params.clone();
        for (name, v) in [
            ("Ut", 0.0903),
            ("Un", 0.603),
            ("dS", 1.096e-4),
            ("tau_a", 0.799),
        ] {
            p.set(name, v).unwrap();
        }
        let free = p.free_names();
        let jac = obj
            .jacobian(&p, &free)
            .expect("least squares has one")
            .unwrap();
        let n = jac.nrows();
        assert_eq!(
            n,
            obj.blocks().iter().map(|b| b.observed.len()).sum::<usize>()
        );
        for (j, name) in free.iter().enumerate() {
            let v = p.get(name).unwrap();
            let step = 1e-6 * v;
            let at = |x: f64| {
                let mut q = p.clone();
                q.set(name, x).unwrap();
                let mut r = vec![0.0; n];
                obj.raw_residuals(&q, &mut r).unwrap();
                r
            };
            let (up, down) = (at(v + step), at(v - step));
            let (mut worst, mut big) = (0.0f64, 0.0f64);
            for i in 0..n {
                let d = (up[i] - down[i]) / (2.0 * step);
                worst = worst.max((jac[(i, j)] - d).abs());
                big = big.max(d.abs());
            }
            assert!(
                big > 0.0 && worst < 1e-7 * big,
                "{name}: {worst:e} of {big:e}"
            );
        }
        // A parameter the sensitivities do not follow (the gait's phase lag) is left to finite
        // differences.
        assert!(obj.jacobian(&p, &["Ut", "phase_lag"]).is_none());
    }

    #[test]
    fn every_trial_is_plotted_with_the_body_at_its_end() {
        // The logged-command experiment has three trials in one file: all are returned, the
        // fitted path is the residuals' (least squares: measured − fitted = −residual), and the
        // body's link centres average to the fitted CoM at the last frame (equal links).
        let toml = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fits/snake_sine.toml");
        let exp = Experiment::read(&toml, &crate::robots::registry().catalogue()).unwrap();
        let obj = SnakeObjective::new(&exp).unwrap();
        let p = exp.params.clone();
        let trials = obj.track_trials(&p, 0).unwrap();
        assert_eq!(trials.len(), 3);
        let n = obj.blocks()[0].observed.len();
        let mut r = vec![0.0; n];
        obj.raw_residuals(&p, &mut r).unwrap();
        let fitted: Vec<f64> = trials
            .iter()
            .flat_map(|t| t.fitted.iter().flat_map(|q| [q[0], q[1]]))
            .collect();
        let measured: Vec<f64> = trials
            .iter()
            .flat_map(|t| t.measured.iter().flat_map(|q| [q[0], q[1]]))
            .collect();
        for ((f, m), r) in fitted.iter().zip(&measured).zip(&r) {
            assert!((f - m - r * 1e3).abs() < 1e-9, "{f} {m} {r}");
        }
        for t in &trials {
            let k = t.body_end.len() as f64;
            let mean = t
                .body_end
                .iter()
                .fold([0.0, 0.0], |a, q| [a[0] + q[0] / k, a[1] + q[1] / k]);
            let end = t.fitted.last().unwrap();
            assert!(
                (mean[0] - end[0]).hypot(mean[1] - end[1]) < 1e-6,
                "{mean:?} {end:?}"
            );
        }
        assert!(obj.track_trials(&p, 1).unwrap().is_empty());
    }

    #[test]
    fn interpolation_is_linear_and_clamped() {
        let ys = [0.0, 1.0, 4.0];
        assert_eq!(super::interp(&ys, 0.5, 0.25), 0.5);
        assert_eq!(super::interp(&ys, 0.5, 0.75), 2.5);
        assert_eq!(super::interp(&ys, 0.5, 1.0), 4.0);
        assert_eq!(super::interp(&ys, 0.5, 2.0), 4.0);
    }
}
