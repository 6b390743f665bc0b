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

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::optimise::search::{Grid, Point, Space, Var};
use crate::optimise::shard::{Design, Evaluated};
use crate::optimise::{Named, OptResult, Problem, Quantity};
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

impl Limits {
    /// The box searched, SI, in the grid's order: frequency, pressure, phase lag.
    fn space(&self) -> Space {
        Space::new(vec![
            Var::new("frequency", self.frequency),
            Var::new("pressure", self.pressure),
            Var::new("phase_lag", self.phase_lag),
        ])
    }
}

/// What the report draws besides the JSON, computed here so that the report only draws.
#[derive(Debug, Clone)]
pub struct SnakeSearch {
    /// The limits.
    pub limits: Limits,
    /// The best gait.
    pub best: Gait,
    /// Frequencies (Hz), pressures (Pa), speeds (m/s, also where the heading drifts too far;
    /// NaN where not evaluated) at the grid's phase lag nearest the best: `map[if][ip]`.
    pub map: (Vec<f64>, Vec<f64>, Vec<Vec<f64>>),
    /// The heading drift (rad) at the same nodes, `drift[if][ip]`: the constraint the report
    /// draws as a boundary.
    pub drift: Vec<Vec<f64>>,
    /// The grid's phase lag (rad) of `map`.
    pub map_lag: f64,
    /// Frequencies (Hz) of the line through the optimum: 31 across the frequency range.
    pub line: Vec<f64>,
    /// Mean speed (mm/s) along `line` at the optimum's pressure and phase lag.
    pub at_optimum: Vec<f64>,
    /// Heading drift (rad) along `line`.
    pub line_drift: Vec<f64>,
    /// The best gait's body over its first 12 s, every 3 s, as the fit report draws it.
    pub body: crate::robots::snake::figures::Body,
}

/// What both stages rebuild from the problem file: the limits, the model and the grid (20 × 20
/// over frequency × pressure at each of 5 phase lags).
fn setup(problem: &Problem) -> Result<(Limits, Snake, Grid)> {
    let limits = Limits::from_problem(problem)?;
    let model = Snake::from_params(&problem.params)?;
    let grid = Grid::new(&limits.space(), [20, 20, 5])?;
    Ok((limits, model, grid))
}

/// The gait at `x`.
fn gait_at(x: &Point) -> Result<Gait> {
    Gait::new(x.get("pressure")?, x.get("frequency")?, x.get("phase_lag")?)
}

/// The mean speed (m/s) and the final heading drift (rad) of the gait at `x`.
fn run(model: &Snake, limits: &Limits, x: &Point) -> Result<(f64, f64)> {
    let r = model.simulate(gait_at(x)?, limits.duration, limits.duration)?;
    let drift = r.heading.last().copied().unwrap_or(0.0).abs();
    Ok((r.mean_speed, drift))
}

/// The objective: the speed and the drift beyond the bound.
fn objective(model: &Snake, limits: &Limits, x: &Point) -> Result<(f64, f64)> {
    let (v, drift) = run(model, limits, x)?;
    Ok((v, (drift - limits.heading_drift_max).max(0.0)))
}

/// A search error as the problem's: no gait keeps the heading within the bound.
fn in_limits(problem: &Problem) -> impl Fn(Error) -> Error + '_ {
    |e| Error::Config {
        path: problem.path.clone(),
        key: "limits.heading_drift_max".into(),
        message: e.to_string(),
    }
}

/// The points of `problem`'s grid (its design).
///
/// # Errors
/// Limit errors.
pub fn design_size(problem: &Problem) -> Result<usize> {
    Ok(setup(problem)?.2.len())
}

/// The grid points `indices` of `problem`: speed (m/s), the drift beyond the bound and the drift
/// (rad), which the report draws at the excluded nodes too.
///
/// # Errors
/// Limit and model errors.
pub fn evaluate_design(
    problem: &Problem,
    indices: &[usize],
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<Evaluated>> {
    let (limits, model, grid) = setup(problem)?;
    let record = |x: &Point| {
        let (v, drift) = run(&model, &limits, x)?;
        Ok(vec![v, (drift - limits.heading_drift_max).max(0.0), drift])
    };
    grid.evaluate(indices, &record, progress)
        .map_err(in_limits(problem))
}

/// Finds the fastest straight gait for `problem` from its evaluated grid ([`evaluate_design`]).
///
/// # Errors
/// Limit and model errors; [`Error::Config`] when no gait keeps the heading within the bound.
pub fn optimise_from(
    problem: &Problem,
    design: &Design,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(OptResult, SnakeSearch)> {
    let start = std::time::Instant::now();
    let (limits, model, grid) = setup(problem)?;
    let space = limits.space();
    let found = grid
        .maximise(design, &|x| objective(&model, &limits, x), progress)
        .map_err(in_limits(problem))?;
    let x = &found.x;
    let best = gait_at(x)?;
    let (speed, drift) = run(&model, &limits, x)?;
    let (params_source, stderr, warnings) =
        problem.propagate(&|q| Snake::from_params(q)?.mean_speed(best, limits.duration))?;
    let mut active = Vec::new();
    let near = |a: f64, b: f64, span: f64| (a - b).abs() <= 1e-3 * span.max(1e-12);
    for v in space.vars() {
        let (span, xi) = (v.hi - v.lo, x.get(v.name)?);
        if span > 0.0 && (near(xi, v.lo, span) || near(xi, v.hi, span)) {
            active.push(v.name.to_string());
        }
    }
    if drift >= limits.heading_drift_max * (1.0 - 1e-3) {
        active.push("heading_drift_max".into());
    }
    let p = &problem.params;
    let length = p.get("n_links")? * (p.get("l2")? + 2.0 * p.get("l1")?);
    let mut out = OptResult::new(
        problem,
        Named::new()
            .with("frequency", Quantity::new(x.get("frequency")?, "Hz"))
            .with("pressure", Quantity::new(x.get("pressure")? / PSI, "psi"))
            .with("phase_lag", Quantity::new(x.get("phase_lag")?, "rad")),
        Named::new()
            .with(
                "speed",
                Quantity {
                    value: speed * 1e3,
                    unit: "mm/s".into(),
                    stderr: stderr.map(|s| s * 1e3),
                },
            )
            .with("heading_drift", Quantity::new(drift, "rad"))
            .with("body_lengths_per_s", Quantity::new(speed / length, "1/s")),
    );
    out.active_limits = active;
    out.params_source = params_source;
    out.evaluations = found.evaluations;
    out.warnings = warnings;
    out.elapsed_s = design.elapsed_s + start.elapsed().as_secs_f64();
    // The curve the report draws: speed against frequency through the optimum.
    let (flo, fhi) = limits.frequency;
    let line: Vec<f64> = (0..=30)
        .map(|i| flo + (fhi - flo) * f64::from(i) / 30.0)
        .collect();
    let (at_optimum, line_drift): (Vec<f64>, Vec<f64>) = line
        .par_iter()
        .map(|f| {
            let x = space.point(vec![*f, best.pressure, best.phase_lag]);
            run(&model, &limits, &x).map(|(v, drift)| (v * 1e3, drift))
        })
        .collect::<Result<Vec<(f64, f64)>>>()?
        .into_iter()
        .unzip();
    let body = crate::robots::snake::figures::body(&model, &best)?;
    // The map's slice: the grid's phase lag nearest the best, as `found.slice01` takes it.
    let [fs, ps, lags] = &found.axes;
    let (k, map_lag) = lags
        .iter()
        .copied()
        .enumerate()
        .min_by(|a, b| {
            (a.1 - best.phase_lag)
                .abs()
                .total_cmp(&(b.1 - best.phase_lag).abs())
        })
        .unwrap_or((0, best.phase_lag));
    // The map's nodes from the grid's records: the speed and the drift also where the heading
    // drifts too far (the search keeps only allowed values; the report draws the excluded
    // nodes' speeds and the drift's boundary too).
    let nodes = |pick: usize| -> Vec<Vec<f64>> {
        (0..fs.len())
            .map(|i| {
                (0..ps.len())
                    .map(|j| {
                        design.points[(i * ps.len() + j) * lags.len() + k]
                            .as_ref()
                            .and_then(|r| r.get(pick).copied())
                            .unwrap_or(f64::NAN)
                    })
                    .collect()
            })
            .collect()
    };
    Ok((
        out,
        SnakeSearch {
            limits,
            best,
            map: (fs.clone(), ps.clone(), nodes(0)),
            drift: nodes(2),
            map_lag,
            line,
            at_optimum,
            line_drift,
            body,
        },
    ))
}
