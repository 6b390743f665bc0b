//! The inchworm's fastest drive: voltage, frequency and duty within the supply's limits.
//!
//! Objective: `speed` only. Limits (`[limits]`, in the units shown): `voltage_max` kV (default
//! 9, the paper's top; at most 20), `voltage_min` kV (default 1, or `voltage_max` when that is
//! lower; above it is an error), `frequency = [lo, hi]` Hz (default [1, 40], within (0, 500]),
//! `duty` (default 0.5 fixed; a range in (0, 1) frees it), `power_max` mW (optional; P = C·V²·f
//! with C the `capacitance` parameter). The predicted speed's standard error is propagated from the fit's covariance by
//! the delta method ([`crate::fit::propagate`]).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::optimise::{search, OptProvenance, Problem, Quantity};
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

    fn lo(&self) -> [f64; 3] {
        [self.voltage.0, self.frequency.0, self.duty.0]
    }
    fn hi(&self) -> [f64; 3] {
        [self.voltage.1, self.frequency.1, self.duty.1]
    }
}

/// The optimiser's answer, as written to JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InchwormOptimum {
    /// Problem name.
    pub name: String,
    /// Model name.
    pub model: String,
    /// What was maximised.
    pub objective: String,
    /// The best drive found.
    pub schedule: Schedule,
    /// Its predicted performance.
    pub predicted: Predicted,
    /// The limits searched within (in the units of the problem file).
    pub limits: LimitsOut,
    /// Limits the optimum presses against.
    pub active_limits: Vec<String>,
    /// Where the parameters came from (`defaults` or the fit's path).
    pub params_source: String,
    /// Model evaluations used.
    pub evaluations: usize,
    /// What the reader should doubt.
    pub warnings: Vec<String>,
    /// Inputs.
    pub provenance: OptProvenance,
    /// Wall time.
    pub elapsed_s: f64,
}

/// The schedule variables, with units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    /// Amplitude of the unipolar square wave.
    pub voltage: Quantity,
    /// Drive frequency.
    pub frequency: Quantity,
    /// Fraction of the period the voltage is on.
    pub duty: Quantity,
}

/// Predicted performance at the optimum.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Predicted {
    /// Steady speed (± from the fit's covariance).
    pub speed: Quantity,
    /// Electrical power C·V²·f.
    pub power: Quantity,
    /// Energy per cycle C·V².
    pub energy_per_cycle: Quantity,
}

/// The limits in file units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LimitsOut {
    /// kV.
    pub voltage_kv: [f64; 2],
    /// Hz.
    pub frequency_hz: [f64; 2],
    /// –.
    pub duty: [f64; 2],
    /// mW.
    pub power_max_mw: Option<f64>,
}

/// What the report needs besides the JSON.
#[derive(Debug, Clone)]
pub struct Search {
    /// The fitted/default model.
    pub model: Inchworm,
    /// The limits.
    pub limits: Limits,
    /// The best drive.
    pub best: Drive,
    /// Grid voltages (V) and frequencies (Hz) and the speed map (m/s, NaN where infeasible) at the
    /// best duty: `map[iv][if]`.
    pub grid: (Vec<f64>, Vec<f64>, Vec<Vec<f64>>),
}

/// Finds the fastest drive for `problem`.
///
/// # Errors
/// Limit and model errors; [`Error::Config`] when no grid point satisfies the power cap.
pub fn optimise(
    problem: &Problem,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(InchwormOptimum, Search)> {
    let start = std::time::Instant::now();
    let limits = Limits::from_problem(problem)?;
    let model = Inchworm::from_params(&problem.params)?;
    let (lo, hi) = (limits.lo(), limits.hi());
    let objective = |x: [f64; 3]| -> Result<(f64, f64)> {
        let d = Drive::new(x[0], x[1], x[2])?;
        let over = limits
            .power_max
            .map_or(0.0, |pm| (model.power(&d) - pm).max(0.0));
        // The violation in W: the search weighs it at 1e3 a unit, so 1 mW over costs 1 m/s.
        Ok((model.steady_speed(&d)?, over))
    };
    let grid = [9, ((hi[1] - lo[1]) / 0.5).round() as usize + 1, 5];
    let found =
        search::maximise(lo, hi, grid, &objective, progress).map_err(|e| Error::Config {
            path: problem.path.clone(),
            key: "limits".into(),
            message: e.to_string(),
        })?;
    let (x, speed) = (found.x, found.value);
    let drive = Drive::new(x[0], x[1], x[2])?;
    let (params_source, stderr, warnings) =
        problem.propagate(&|q| Inchworm::from_params(q)?.steady_speed(&drive))?;
    let mut active = Vec::new();
    let tol = |a: f64, b: f64| (a - b).abs() <= 1e-3 * b.abs().max(1e-12);
    if tol(x[0], hi[0]) {
        active.push("voltage_max".to_string());
    }
    for (i, name) in [(1, "frequency"), (2, "duty")] {
        if hi[i] > lo[i] && (tol(x[i], lo[i]) || tol(x[i], hi[i])) {
            active.push(name.to_string());
        }
    }
    if let Some(pm) = limits.power_max {
        if model.power(&drive) >= pm * (1.0 - 1e-3) {
            active.push("power_max".to_string());
        }
    }
    let power = model.power(&drive);
    let out = InchwormOptimum {
        name: problem.name.clone(),
        model: problem.model.to_string(),
        objective: problem.objective.clone(),
        schedule: Schedule {
            voltage: Quantity::new(x[0] / 1e3, "kV"),
            frequency: Quantity::new(x[1], "Hz"),
            duty: Quantity::new(x[2], "–"),
        },
        predicted: Predicted {
            speed: Quantity {
                value: speed * 1e3,
                unit: "mm/s".into(),
                stderr: stderr.map(|s| s * 1e3),
            },
            power: Quantity::new(power * 1e3, "mW"),
            energy_per_cycle: Quantity::new(power / x[1] * 1e3, "mJ"),
        },
        limits: LimitsOut {
            voltage_kv: [lo[0] / 1e3, hi[0] / 1e3],
            frequency_hz: [lo[1], hi[1]],
            duty: [lo[2], hi[2]],
            power_max_mw: limits.power_max.map(|p| p * 1e3),
        },
        active_limits: active,
        params_source,
        evaluations: found.evaluations,
        warnings,
        provenance: OptProvenance {
            sorofit_version: env!("CARGO_PKG_VERSION").to_string(),
            config_sha256: problem.sha256.clone(),
        },
        elapsed_s: start.elapsed().as_secs_f64(),
    };
    Ok((
        out,
        Search {
            model,
            limits,
            best: drive,
            grid: (
                found.axes[0].clone(),
                found.axes[1].clone(),
                found.slice01(),
            ),
        },
    ))
}
