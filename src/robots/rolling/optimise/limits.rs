//! The rolling optimiser's search box and budget: the `[limits]` table of a problem, read,
//! checked against what the model accepts and converted to SI.

use super::{Vars, PHASES, VARIABLES};
use crate::error::{Error, Result};
use crate::optimise::search::{Space, Var};
use crate::optimise::Problem;
use crate::robots::rolling::model::schedule::DEFAULT_LIMIT;

/// The search box (SI) and the search's budget.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// The range of each variable (five durations in s, p1 and p2 in Pa), kept in the order of
    /// [`VARIABLES`] and read and set only by name ([`Limits::range`], [`Limits::set_range`],
    /// [`Limits::space`]).
    ranges: [(f64, f64); 7],
    /// Cycles simulated per evaluation.
    pub cycles: usize,
    /// Upper end of the slope bisection (rad).
    pub slope_max: f64,
    /// Width at which the bisection stops (rad).
    pub slope_resolution: f64,
    /// Step of the reported slope sweep (rad).
    pub sweep_step: f64,
    /// Largest slope of the reported sweep (rad).
    pub sweep_max: f64,
    /// Latin-hypercube design points.
    pub design_points: usize,
    /// Nelder–Mead chains.
    pub refine_starts: usize,
    /// Evaluations per chain.
    pub refine_evaluations: usize,
    /// Design seed.
    pub seed: u64,
}

impl Default for Limits {
    /// The defaults of the module doc's table.
    fn default() -> Self {
        Limits {
            ranges: [
                (0.3, 2.0),
                (0.3, 2.0),
                (0.3, 2.0),
                (0.3, 2.0),
                (0.3, 2.0),
                (0.0, DEFAULT_LIMIT),
                (0.0, DEFAULT_LIMIT),
            ],
            cycles: 1,
            slope_max: 16f64.to_radians(),
            slope_resolution: 0.25f64.to_radians(),
            sweep_step: 1f64.to_radians(),
            sweep_max: 16f64.to_radians(),
            design_points: 16,
            refine_starts: 2,
            refine_evaluations: 20,
            seed: 1,
        }
    }
}

impl Limits {
    /// Reads and checks the `[limits]` of a rolling problem (keys and units in the module doc).
    ///
    /// # Errors
    /// [`Error::Config`] for unknown keys or values outside what the model accepts.
    pub fn from_problem(p: &Problem) -> Result<Limits> {
        let mut keys: Vec<&str> = PHASES.to_vec();
        keys.extend([
            "p1",
            "p2",
            "cycles",
            "slope_max",
            "slope_resolution",
            "sweep_step",
            "sweep_max",
            "design_points",
            "refine_starts",
            "refine_evaluations",
            "seed",
        ]);
        p.only_limits(&keys)?;
        let bad = |key: &str, msg: String| Error::Config {
            path: p.path.clone(),
            key: format!("limits.{key}"),
            message: msg,
        };
        let mut l = Limits::default();
        for name in PHASES {
            let r = p.range(name, l.range(name)?)?;
            if !(r.0 >= 0.05 && r.1 <= 30.0) {
                return Err(bad(name, format!("{r:?} s: expected within [0.05, 30] s")));
            }
            l.set_range(name, r)?;
        }
        for name in ["p1", "p2"] {
            let r = p.range(name, (0.0, DEFAULT_LIMIT / 1e6))?;
            if !(r.0 >= 0.0 && r.1 <= DEFAULT_LIMIT / 1e6) {
                return Err(bad(
                    name,
                    format!(
                        "{r:?} MPa: expected within [0, {}] MPa (the valves' limit)",
                        DEFAULT_LIMIT / 1e6
                    ),
                ));
            }
            l.set_range(name, (r.0 * 1e6, r.1 * 1e6))?;
        }
        let count = |key: &str, default: usize, max: usize| -> Result<usize> {
            match p.limit(key, None)? {
                None => Ok(default),
                Some(v) if v >= 0.0 && v <= max as f64 && v.fract() == 0.0 => Ok(v as usize),
                Some(v) => Err(bad(key, format!("{v}: expected a whole number 0–{max}"))),
            }
        };
        l.cycles = count("cycles", l.cycles, 20)?;
        if l.cycles == 0 {
            return Err(bad("cycles", "0: expected at least 1 cycle".into()));
        }
        l.design_points = count("design_points", l.design_points, 10_000)?;
        l.refine_starts = count("refine_starts", l.refine_starts, 64)?;
        l.refine_evaluations = count("refine_evaluations", l.refine_evaluations, 10_000)?;
        l.seed = count("seed", 1, u32::MAX as usize)? as u64;
        let angle = |key: &str, default: f64, lo: f64, hi: f64| -> Result<f64> {
            let v = p.limit(key, Some(default.to_degrees()))?.unwrap_or(default);
            if !(v > lo && v <= hi) {
                return Err(bad(key, format!("{v}°: expected within ({lo}, {hi}]°")));
            }
            Ok(v.to_radians())
        };
        l.slope_max = angle("slope_max", l.slope_max, 0.0, 45.0)?;
        l.slope_resolution = angle("slope_resolution", l.slope_resolution, 0.0, 10.0)?;
        l.sweep_step = angle("sweep_step", l.sweep_step, 0.0, 10.0)?;
        l.sweep_max = angle("sweep_max", l.sweep_max, 0.0, 45.0)?;
        if l.slope_resolution >= l.slope_max {
            return Err(bad(
                "slope_resolution",
                format!(
                    "{}° is not below slope_max = {}°: the bisection would not run",
                    l.slope_resolution.to_degrees(),
                    l.slope_max.to_degrees()
                ),
            ));
        }
        if l.sweep_step > l.sweep_max {
            return Err(bad(
                "sweep_step",
                format!(
                    "{}° is greater than sweep_max = {}°",
                    l.sweep_step.to_degrees(),
                    l.sweep_max.to_degrees()
                ),
            ));
        }
        Ok(l)
    }

    /// The position of variable `name` in [`VARIABLES`].
    fn index(name: &str) -> Result<usize> {
        VARIABLES.iter().position(|v| *v == name).ok_or_else(|| {
            Error::Invalid(format!(
                "the rolling schedule has no variable `{name}` (it has: {})",
                VARIABLES.join(", ")
            ))
        })
    }

    /// The range `(min, max)` (SI) of variable `name`.
    ///
    /// # Errors
    /// [`Error::Invalid`] for a name not in [`VARIABLES`].
    pub fn range(&self, name: &str) -> Result<(f64, f64)> {
        Ok(self.ranges[Self::index(name)?])
    }

    /// Sets the range `(min, max)` (SI) of variable `name`; `min = max` fixes it.
    ///
    /// # Errors
    /// [`Error::Invalid`] for a name not in [`VARIABLES`].
    pub fn set_range(&mut self, name: &str, range: (f64, f64)) -> Result<()> {
        self.ranges[Self::index(name)?] = range;
        Ok(())
    }

    /// The box as named variables ([`VARIABLES`]).
    pub fn space(&self) -> Space {
        Space::new(
            VARIABLES
                .iter()
                .zip(self.ranges)
                .map(|(name, r)| Var::new(name, r))
                .collect(),
        )
    }

    /// Clamps `v` into the box.
    ///
    /// # Errors
    /// Never for variables of [`Vars`] (the box names them all).
    pub fn clamp(&self, v: Vars) -> Result<Vars> {
        let space = self.space();
        Vars::from_point(&space.clamp(&v.point(&space)?))
    }
}
