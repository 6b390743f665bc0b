//! The inchworm's fastest drive: voltage, frequency and duty within the supply's limits.
//!
//! Objective: `speed` only. Limits (`[limits]`, in the units shown): `voltage_max` kV (default
//! 9, the paper's top; at most 20), `voltage_min` kV (default 1, or `voltage_max` when that is
//! lower; above it is an error), `frequency = [lo, hi]` Hz (default [1, 40], within (0, 500]),
//! `duty` (default 0.5 fixed; a range in (0, 1) frees it), `power_max` mW (optional; P = C·V²·f
//! with C the `capacitance` parameter). The predicted speed's standard error is propagated from the fit's covariance by
//! the delta method ([`crate::fit::propagate`]).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::optimise::search::{Grid, Point, Space, Var};
use crate::optimise::shard::{Design, Evaluated};
use crate::optimise::{After, Named, OptResult, Problem, Quantity};
use crate::robots::inchworm::model::{Drive, Inchworm};

/// The search box, SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// Voltage range (V).
    pub voltage: (f64, f64),
    /// Frequency range (Hz).
    pub frequency: (f64, f64),
    /// Duty range.
    pub duty: (f64, f64),
    /// Power cap (W).
    pub power_max: Option<f64>,
}

impl Limits {
    /// Reads and checks the `[limits]` of an inchworm problem.
    ///
    /// # Errors
    /// [`Error::Config`] for unknown keys or ranges outside what the model accepts.
    pub fn from_problem(p: &Problem) -> Result<Limits> {
        p.only_limits(&[
            "voltage_max",
            "voltage_min",
            "frequency",
            "duty",
            "power_max",
        ])?;
        let bad = |key: &str, msg: String| Error::Config {
            path: p.path.clone(),
            key: format!("limits.{key}"),
            message: msg,
        };
        let vmax = p.limit("voltage_max", Some(9.0))?.unwrap_or(9.0);
        if !(vmax > 0.0 && vmax <= 20.0) {
            return Err(bad(
                "voltage_max",
                format!("{vmax} kV: expected 0 < V ≤ 20 kV"),
            ));
        }
        // The default floor follows a ceiling set below it; a floor the user gives above the
        // ceiling is a contradiction, not something to clamp.
        let vmin = match p.limit("voltage_min", None)? {
            None => vmax.min(1.0),
            Some(v) if v < 0.0 => {
                return Err(bad("voltage_min", format!("{v} kV: expected ≥ 0 kV")));
            }
            Some(v) if v > vmax => {
                return Err(bad(
                    "voltage_min",
                    format!("{v} kV is greater than voltage_max = {vmax} kV"),
                ));
            }
            Some(v) => v,
        };
        let f = p.range("frequency", (1.0, 40.0))?;
        if !(f.0 > 0.0 && f.1 <= 500.0) {
            return Err(bad(
                "frequency",
                format!("{f:?} Hz: expected within (0, 500] Hz"),
            ));
        }
        let d = p.range("duty", (0.5, 0.5))?;
        if !(d.0 > 0.0 && d.1 < 1.0) {
            return Err(bad("duty", format!("{d:?}: expected within (0, 1)")));
        }
        let power_max = p.limit("power_max", None)?.map(|mw| mw * 1e-3);
        if let Some(pm) = power_max {
            if pm <= 0.0 {
                return Err(bad("power_max", format!("{} mW: expected > 0", pm * 1e3)));
            }
        }
        Ok(Limits {
            voltage: (vmin * 1e3, vmax * 1e3),
            frequency: f,
            duty: d,
            power_max,
        })
    }

    /// The box searched, SI, in the grid's order: voltage, frequency, duty.
    fn space(&self) -> Space {
        Space::new(vec![
            Var::new("voltage", self.voltage),
            Var::new("frequency", self.frequency),
            Var::new("duty", self.duty),
        ])
    }
}

/// The limits in file units, as the JSON echoes them.
#[derive(Debug, Clone, PartialEq, Serialize)]
struct LimitsOut {
    voltage_kv: [f64; 2],
    frequency_hz: [f64; 2],
    duty: [f64; 2],
    power_max_mw: Option<f64>,
}

/// What the report draws besides the JSON, computed here so that the report only draws.
#[derive(Debug, Clone)]
pub struct Search {
    /// The fitted/default model (its capacitance labels the power cap).
    pub model: Inchworm,
    /// The limits.
    pub limits: Limits,
    /// The best drive.
    pub best: Drive,
    /// Grid voltages (V) and frequencies (Hz) and the speed map (m/s, over the power cap too) at
    /// the grid's duty nearest the best: `map[iv][if]`.
    pub grid: (Vec<f64>, Vec<f64>, Vec<Vec<f64>>),
    /// The grid's duty of `grid`.
    pub map_duty: f64,
    /// Frequencies (Hz) of the line through the optimum: 81 across the frequency range.
    pub line: Vec<f64>,
    /// Steady speed (mm/s) along `line` at the optimum's voltage and duty.
    pub at_optimum: Vec<f64>,
    /// The same at the supply's top voltage, when it is not the optimum's (by more than 1 V).
    pub at_supply_limit: Option<Vec<f64>>,
}

/// What both stages rebuild from the problem file: the limits, the model and the grid.
fn setup(problem: &Problem) -> Result<(Limits, Inchworm, Grid)> {
    let limits = Limits::from_problem(problem)?;
    let model = Inchworm::from_params(&problem.params)?;
    let (flo, fhi) = limits.frequency;
    let nodes = [9, ((fhi - flo) / 0.5).round() as usize + 1, 5];
    let grid = Grid::new(&limits.space(), nodes)?;
    Ok((limits, model, grid))
}

/// The drive at `x`.
fn drive_at(x: &Point) -> Result<Drive> {
    Drive::new(x.get("voltage")?, x.get("frequency")?, x.get("duty")?)
}

/// The objective at `x`: the steady speed (m/s) and the violation of the power cap (W).
fn objective(limits: &Limits, model: &Inchworm, x: &Point) -> Result<(f64, f64)> {
    let d = drive_at(x)?;
    let over = limits
        .power_max
        .map_or(0.0, |pm| (model.power(&d) - pm).max(0.0));
    // The violation in W: the search weighs it at 1e3 a unit, so 1 mW over costs 1 m/s.
    Ok((model.steady_speed(&d)?, over))
}

/// A search error as the problem's: the box's limits leave no feasible point.
fn in_limits(problem: &Problem) -> impl Fn(Error) -> Error + '_ {
    |e| Error::Config {
        path: problem.path.clone(),
        key: "limits".into(),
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

/// The grid points `indices` of `problem`: speed (m/s) and the power cap's violation (W).
///
/// # Errors
/// Limit and model errors.
pub fn evaluate_design(
    problem: &Problem,
    indices: &[usize],
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<Evaluated>> {
    let (limits, model, grid) = setup(problem)?;
    let record = |x: &Point| objective(&limits, &model, x).map(|(v, over)| vec![v, over]);
    grid.evaluate(indices, &record, progress)
        .map_err(in_limits(problem))
}

/// Finds the fastest drive for `problem` from its evaluated grid ([`evaluate_design`]).
///
/// # Errors
/// Limit and model errors; [`Error::Config`] when no grid point satisfies the power cap.
pub fn optimise_from(
    problem: &Problem,
    design: &Design,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(OptResult, Search)> {
    let start = std::time::Instant::now();
    let (limits, model, grid) = setup(problem)?;
    let space = limits.space();
    let found = grid
        .maximise(design, &|x| objective(&limits, &model, x), progress)
        .map_err(in_limits(problem))?;
    let (x, speed) = (&found.x, found.value);
    let drive = drive_at(x)?;
    let (params_source, stderr, warnings) =
        problem.propagate(&|q| Inchworm::from_params(q)?.steady_speed(&drive))?;
    let mut active = Vec::new();
    let tol = |a: f64, b: f64| (a - b).abs() <= 1e-3 * b.abs().max(1e-12);
    if tol(x.get("voltage")?, limits.voltage.1) {
        active.push("voltage_max".to_string());
    }
    for name in ["frequency", "duty"] {
        let (v, xi) = (space.var(name)?, x.get(name)?);
        if v.hi > v.lo && (tol(xi, v.lo) || tol(xi, v.hi)) {
            active.push(name.to_string());
        }
    }
    if let Some(pm) = limits.power_max {
        if model.power(&drive) >= pm * (1.0 - 1e-3) {
            active.push("power_max".to_string());
        }
    }
    let power = model.power(&drive);
    let (voltage, frequency, duty) = (x.get("voltage")?, x.get("frequency")?, x.get("duty")?);
    let mut out = OptResult::new(
        problem,
        Named::new()
            .with("voltage", Quantity::new(voltage / 1e3, "kV"))
            .with("frequency", Quantity::new(frequency, "Hz"))
            .with("duty", Quantity::new(duty, "–")),
        Named::new()
            .with(
                "speed",
                Quantity {
                    value: speed * 1e3,
                    unit: "mm/s".into(),
                    stderr: stderr.map(|s| s * 1e3),
                },
            )
            .with("power", Quantity::new(power * 1e3, "mW"))
            .with(
                "energy_per_cycle",
                Quantity::new(power / frequency * 1e3, "mJ"),
            ),
    );
    let echo = LimitsOut {
        voltage_kv: [limits.voltage.0 / 1e3, limits.voltage.1 / 1e3],
        frequency_hz: [limits.frequency.0, limits.frequency.1],
        duty: [limits.duty.0, limits.duty.1],
        power_max_mw: limits.power_max.map(|p| p * 1e3),
    };
    out.extra(
        After::Predicted,
        "limits",
        serde_json::to_value(echo).map_err(|e| Error::Invalid(e.to_string()))?,
    );
    out.active_limits = active;
    out.params_source = params_source;
    out.evaluations = found.evaluations;
    out.warnings = warnings;
    out.elapsed_s = design.elapsed_s + start.elapsed().as_secs_f64();
    // The curves the report draws: speed against frequency through the optimum.
    let (flo, fhi) = limits.frequency;
    let line: Vec<f64> = (0..=80)
        .map(|i| flo + (fhi - flo) * i as f64 / 80.0)
        .collect();
    let curve = |v: f64| -> Result<Vec<f64>> {
        line.par_iter()
            .map(|&f| {
                model
                    .steady_speed(&Drive::new(v, f, drive.duty)?)
                    .map(|s| s * 1e3)
            })
            .collect()
    };
    let at_optimum = curve(drive.voltage)?;
    let vmax = limits.voltage.1;
    let at_supply_limit = if (vmax - drive.voltage).abs() > 1.0 {
        Some(curve(vmax)?)
    } else {
        None
    };
    // The map's slice: the grid's duty nearest the best, as `found.slice01` takes it, with the
    // speed over the power cap too (the search keeps only allowed values; the report draws the
    // cap as a boundary over them).
    let [vs, fs, duties] = &found.axes;
    let map_duty = duties
        .iter()
        .copied()
        .min_by(|a, b| (a - drive.duty).abs().total_cmp(&(b - drive.duty).abs()))
        .unwrap_or(drive.duty);
    let map = vs
        .par_iter()
        .map(|&v| {
            fs.iter()
                .map(|&f| model.steady_speed(&Drive::new(v, f, map_duty)?))
                .collect::<Result<Vec<f64>>>()
        })
        .collect::<Result<Vec<Vec<f64>>>>()?;
    let grid = (vs.clone(), fs.clone(), map);
    Ok((
        out,
        Search {
            model,
            limits,
            best: drive,
            grid,
            map_duty,
            line,
            at_optimum,
            at_supply_limit,
        },
    ))
}
