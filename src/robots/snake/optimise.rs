//! The snake's fastest straight gait: frequency, pressure and phase lag within the valves'
//! limits, with a bound on heading drift.
//!
//! Limits (`[limits]`, in the units shown): `pressure = [lo, hi]` psi (default [0.5, 5]; 5 psi is
//! the prototype's valve limit), `frequency = [lo, hi]` Hz (default [0.05, 0.6]), `phase_lag =
//! [lo, hi]` rad (default [π/4, π]), `duration` s (default 12, the paper's runs from rest),
//! `heading_drift_max` rad (default 0.15: the mean link angle at the end of the run, so the gait
//! goes straight). The grid over frequency × pressure is the speed map of the report (20 × 20 at
//! each of 5 phase lags, in parallel); the speed's standard error comes from the fit's covariance
//! ([`crate::fit::propagate`]).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::optimise::{search, Problem, Quantity};
use crate::robots::snake::model::{Gait, Snake, PSI};

/// The search box (SI) and the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// Frequency range (Hz).
    pub frequency: (f64, f64),
    /// Pressure range (Pa).
    pub pressure: (f64, f64),
    /// Phase-lag range (rad).
    pub phase_lag: (f64, f64),
    /// Run length (s).
    pub duration: f64,
    /// Largest |heading| at the end of the run (rad).
    pub heading_drift_max: f64,
}

impl Limits {
    /// Reads and checks the `[limits]` of a snake problem.
    ///
    /// # Errors
    /// [`Error::Config`] for unknown keys or values outside what the model accepts.
    pub fn from_problem(p: &Problem) -> Result<Limits> {
        p.only_limits(&[
            "pressure",
            "frequency",
            "phase_lag",
            "duration",
            "heading_drift_max",
        ])?;
        let bad = |key: &str, msg: String| Error::Config {
            path: p.path.clone(),
            key: format!("limits.{key}"),
            message: msg,
        };
        let pr = p.range("pressure", (0.5, 5.0))?;
        if !(pr.0 >= 0.0 && pr.1 <= 30.0) {
            return Err(bad(
                "pressure",
                format!("{pr:?} psi: expected within [0, 30] psi"),
            ));
        }
        let f = p.range("frequency", (0.05, 0.6))?;
        if !(f.0 > 0.0 && f.1 <= 5.0) {
            return Err(bad(
                "frequency",
                format!("{f:?} Hz: expected within (0, 5] Hz"),
            ));
        }
        let pi = std::f64::consts::PI;
        let lag = p.range("phase_lag", (pi / 4.0, pi))?;
        if !(lag.0 >= 0.0 && lag.1 <= pi) {
            return Err(bad(
                "phase_lag",
                format!("{lag:?} rad: expected within [0, π]"),
            ));
        }
        let duration = p.limit("duration", Some(12.0))?.unwrap_or(12.0);
        if !(duration > 0.0 && duration <= 600.0) {
            return Err(bad(
                "duration",
                format!("{duration} s: expected within (0, 600] s"),
            ));
        }
        let drift = p.limit("heading_drift_max", Some(0.15))?.unwrap_or(0.15);
        if drift <= 0.0 {
            return Err(bad(
                "heading_drift_max",
                format!("{drift} rad: expected > 0"),
            ));
        }
        Ok(Limits {
            frequency: f,
            pressure: (pr.0 * PSI, pr.1 * PSI),
            phase_lag: lag,
            duration,
            heading_drift_max: drift,
        })
    }
}

/// The optimiser's answer, as written to JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SnakeOptimum {
    /// Problem name.
    pub name: String,
    /// Model name.
    pub model: String,
    /// What was maximised.
    pub objective: String,
    /// The best gait: `frequency` Hz, `pressure` psi, `phase_lag` rad.
    pub schedule: SnakeSchedule,
    /// Predicted performance: `speed` mm/s (± from the fit), `heading_drift` rad,
    /// `body_lengths_per_s`.
    pub predicted: SnakePredicted,
    /// Limits the optimum presses against.
    pub active_limits: Vec<String>,
    /// Where the parameters came from.
    pub params_source: String,
    /// Model evaluations used.
    pub evaluations: usize,
    /// What the reader should doubt.
    pub warnings: Vec<String>,
    /// SHA-256 of the problem file and sorofit's version.
    pub provenance: crate::optimise::OptProvenance,
    /// Wall time.
    pub elapsed_s: f64,
}

/// The gait variables, with units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SnakeSchedule {
    /// Undulation frequency.
    pub frequency: Quantity,
    /// Valve pressure.
    pub pressure: Quantity,
    /// Phase lag between neighbouring segments.
    pub phase_lag: Quantity,
}

/// Predicted performance of the best gait.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SnakePredicted {
    /// Mean CoM speed over the run.
    pub speed: Quantity,
    /// |heading| at the end of the run.
    pub heading_drift: Quantity,
    /// Speed in body lengths (N·l2 + 2·N·l1) per second.
    pub body_lengths_per_s: Quantity,
}

/// What the report needs besides the JSON.
#[derive(Debug, Clone)]
pub struct SnakeSearch {
    /// The model searched.
    pub model: Snake,
    /// The limits.
    pub limits: Limits,
    /// The best gait.
    pub best: Gait,
    /// Frequencies (Hz), pressures (Pa), speeds (m/s, NaN where the heading drifts too far) at
    /// the best phase lag: `map[if][ip]`.
    pub map: (Vec<f64>, Vec<f64>, Vec<Vec<f64>>),
}

/// Finds the fastest straight gait for `problem`.
///
/// # Errors
/// Limit and model errors; [`Error::Config`] when no gait keeps the heading within the bound.
pub fn optimise(
    problem: &Problem,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(SnakeOptimum, SnakeSearch)> {
    let start = std::time::Instant::now();
    let limits = Limits::from_problem(problem)?;
    let model = Snake::from_params(&problem.params)?;
    let run = |x: [f64; 3]| -> Result<(f64, f64)> {
        let gait = Gait::new(x[1], x[0], x[2])?;
        let r = model.simulate(&gait, limits.duration, limits.duration)?;
        let drift = r.heading.last().copied().unwrap_or(0.0).abs();
        Ok((r.mean_speed, drift))
    };
    let objective = |x: [f64; 3]| -> Result<(f64, f64)> {
        let (v, drift) = run(x)?;
        Ok((v, (drift - limits.heading_drift_max).max(0.0)))
    };
    let lo = [limits.frequency.0, limits.pressure.0, limits.phase_lag.0];
    let hi = [limits.frequency.1, limits.pressure.1, limits.phase_lag.1];
    let found =
        search::maximise(lo, hi, [20, 20, 5], &objective, progress).map_err(|e| Error::Config {
            path: problem.path.clone(),
            key: "limits.heading_drift_max".into(),
            message: e.to_string(),
        })?;
    let x = found.x;
    let best = Gait::new(x[1], x[0], x[2])?;
    let (speed, drift) = run(x)?;
    let (params_source, stderr, warnings) =
        problem.propagate(&|q| Snake::from_params(q)?.mean_speed(&best, limits.duration))?;
    let mut active = Vec::new();
    let near = |a: f64, b: f64, span: f64| (a - b).abs() <= 1e-3 * span.max(1e-12);
    for (i, name) in ["frequency", "pressure", "phase_lag"].iter().enumerate() {
        let span = hi[i] - lo[i];
        if span > 0.0 && (near(x[i], lo[i], span) || near(x[i], hi[i], span)) {
            active.push(name.to_string());
        }
    }
    if drift >= limits.heading_drift_max * (1.0 - 1e-3) {
        active.push("heading_drift_max".into());
    }
    let p = &problem.params;
    let length = p.get("n_links")? * (p.get("l2")? + 2.0 * p.get("l1")?);
    let out = SnakeOptimum {
        name: problem.name.clone(),
        model: problem.model.to_string(),
        objective: problem.objective.clone(),
        schedule: SnakeSchedule {
            frequency: Quantity::new(x[0], "Hz"),
            pressure: Quantity::new(x[1] / PSI, "psi"),
            phase_lag: Quantity::new(x[2], "rad"),
        },
        predicted: SnakePredicted {
            speed: Quantity {
                value: speed * 1e3,
                unit: "mm/s".into(),
                stderr: stderr.map(|s| s * 1e3),
            },
            heading_drift: Quantity::new(drift, "rad"),
            body_lengths_per_s: Quantity::new(speed / length, "1/s"),
        },
        active_limits: active,
        params_source,
        evaluations: found.evaluations,
        warnings,
        provenance: crate::optimise::OptProvenance {
            sorofit_version: env!("CARGO_PKG_VERSION").to_string(),
            config_sha256: problem.sha256.clone(),
        },
        elapsed_s: start.elapsed().as_secs_f64(),
    };
    let map = found.slice01();
    Ok((
        out,
        SnakeSearch {
            model,
            limits,
            best,
            map: (found.axes[0].clone(), found.axes[1].clone(), map),
        },
    ))
}
