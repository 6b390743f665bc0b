//! Optimising actuation within the actuators' limits.
//!
//! A problem file names the model, where its parameters come from (a fit JSON, path relative to
//! the problem file; the model defaults without one), the objective and the limits:
//!
//! ```toml
//! name = "inchworm_fastest"
//! model = "inchworm"
//! fit = "../inchworm.json"   # optional; defaults otherwise
//! objective = "speed"        # the default; the rolling robot also has "slope"
//! [limits]                   # per model, in the units shown in each model's module doc
//! voltage_max = 9.0          # kV (default 9, the paper's top)
//! frequency = [1.0, 40.0]    # Hz
//! duty = [0.3, 0.7]          # a range frees it; one number fixes it
//! power_max = 40.0           # mW, optional: P = C·V²·f
//! [set]                      # optional parameter overrides, in model units
//! capacitance = 35.0
//! ```
//!
//! The whole file is checked before anything runs (`crate::robot::Registry::read_problem`):
//! unknown keys in every table ([`Problem::read`]), the objective against the robot's (`speed`
//! for every model, `slope` for the rolling robot), `[set]` against the model's parameters and
//! ranges, and `[limits]` with the robot's reader (keys, units and defaults in each model's
//! module); a range `[min, max]` with min > max is an error, never clamped. The problems:
//!
//! - [`inchworm`]: the fastest steady speed over voltage, frequency and duty, under an optional
//!   power cap;
//! - [`snake`]: the fastest straight gait over frequency, pressure and phase lag, with a bound on
//!   heading drift;
//! - [`rolling`]: the five phase durations and two pressures of the paper's schedule structure,
//!   for the fastest level roll (`speed`) or the steepest slope that still rolls (`slope`).
//!
//! Every robot's answer has one shape, [`OptResult`]: the drive found and its prediction as
//! named quantities, and the robot's own extras.
//!
//! The inchworm and the snake are searched by [`search::Grid`]: a parallel grid over three
//! named drive variables (the speed map the reports draw), then Nelder–Mead from the best grid
//! points. Every optimisation is two stages, the design (the grid, the rolling robot's sample)
//! evaluated, then refined from it, so that `sorofit sweep` can evaluate the design in shards
//! across a cluster and `sorofit merge` refine once ([`shard`]). The rolling robot cannot afford a grid (each evaluation solves a new deformation
//! table), so it takes a seeded Latin-hypercube design and parallel Nelder–Mead chains on a small
//! budget ([`rolling::search`]). For the inchworm and the snake, [`Problem::propagate`] gives the
//! predicted speed a standard error from the fit's covariance, and says so when there is none
//! (model defaults); the rolling robot's answers carry no uncertainty (each perturbed parameter
//! would need new deformation tables) and say that too.

pub mod result;
pub mod search;
pub mod shard;

pub use result::{After, Named, OptResult};

use std::path::{Path, PathBuf};

use crate::config::{cfg, number, only_keys, read_table, string};
use crate::error::Result;
use crate::fit::FitResult;
use crate::params::{Catalogue, ParamSet};

/// A checked optimisation problem file.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The problem file.
    pub path: PathBuf,
    /// Names the output JSON and report.
    pub name: String,
    /// Model name.
    pub model: &'static str,
    /// The objective (`speed`).
    pub objective: String,
    /// Model parameters (from the fit, then `[set]`).
    pub params: ParamSet,
    /// The fit the parameters came from, with its path as written.
    pub fit: Option<(String, FitResult)>,
    /// The `[limits]` table, checked by the model's optimiser.
    pub limits: toml::Table,
    /// SHA-256 of the problem file.
    pub sha256: String,
}

impl Problem {
    /// Reads a problem file and checks every key, `[set]` against the model's parameters and
    /// ranges, and the fit it names. The objective and `[limits]` are the robot's to check
    /// (`crate::robot::Registry::read_problem` reads and checks a whole file). Nothing is
    /// simulated.
    ///
    /// # Errors
    /// [`Error::Io`], [`Error::Config`] naming the key, errors reading the fit JSON.
    pub fn read(path: &Path, models: &Catalogue) -> Result<Problem> {
        let (table, sha256) = read_table(path)?;
        only_keys(
            path,
            "",
            &table,
            &["name", "model", "fit", "objective", "limits", "set"],
        )?;
        let s = |k: &str| -> Result<Option<String>> {
            table
                .get(k)
                .map(|v| string(path, k, v).map(str::to_string))
                .transpose()
        };
        let name = s("name")?.ok_or_else(|| cfg(path, "name", "missing (required)"))?;
        let model_name = s("model")?.ok_or_else(|| cfg(path, "model", "missing (required)"))?;
        let mut params = models
            .defaults(&model_name)
            .map_err(|e| cfg(path, "model", e.to_string()))?;
        let model = params.model();
        let objective = s("objective")?.unwrap_or_else(|| "speed".to_string());
        let base = path.parent().unwrap_or(Path::new("."));
        let fit = match s("fit")? {
            None => None,
            Some(rel) => {
                let f = FitResult::read(&base.join(&rel))
                    .map_err(|e| cfg(path, "fit", e.to_string()))?;
                f.apply(&mut params)
                    .map_err(|e| cfg(path, "fit", e.to_string()))?;
                Some((rel, f))
            }
        };
        if let Some(set) = table.get("set") {
            let set = set
                .as_table()
                .ok_or_else(|| cfg(path, "set", "expected a table of NAME = VALUE"))?;
            for (k, v) in set {
                let key = format!("set.{k}");
                let x = number(path, &key, v)?;
                params
                    .set_display(k, x)
                    .map_err(|e| cfg(path, &key, e.to_string()))?;
            }
        }
        let limits = match table.get("limits") {
            None => toml::Table::new(),
            Some(v) => v
                .as_table()
                .cloned()
                .ok_or_else(|| cfg(path, "limits", "expected a table"))?,
        };
        let problem = Problem {
            path: path.to_path_buf(),
            name,
            model,
            objective,
            params,
            fit,
            limits,
            sha256,
        };
        Ok(problem)
    }

    /// A number in `[limits]`, or `default`.
    ///
    /// # Errors
    /// [`Error::Config`] for a non-number.
    pub fn limit(&self, key: &str, default: Option<f64>) -> Result<Option<f64>> {
        let k = format!("limits.{key}");
        match self.limits.get(key) {
            None => Ok(default),
            Some(v) => match number(&self.path, &k, v)? {
                x if x.is_finite() => Ok(Some(x)),
                x => Err(cfg(
                    &self.path,
                    &k,
                    format!("{x}: expected a finite number"),
                )),
            },
        }
    }

    /// A `[lo, hi]` range (or a single number, meaning fixed) in `[limits]`, or `default`.
    ///
    /// # Errors
    /// [`Error::Config`] for a malformed range or lo > hi.
    pub fn range(&self, key: &str, default: (f64, f64)) -> Result<(f64, f64)> {
        let k = format!("limits.{key}");
        let num = |v: &toml::Value| {
            v.as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .filter(|x| x.is_finite())
        };
        let r = match self.limits.get(key) {
            None => default,
            Some(toml::Value::Array(a)) if a.len() == 2 => match (num(&a[0]), num(&a[1])) {
                (Some(lo), Some(hi)) => (lo, hi),
                _ => return Err(cfg(&self.path, &k, "expected [min, max] numbers")),
            },
            Some(v) => match num(v) {
                Some(x) => (x, x),
                None => return Err(cfg(&self.path, &k, "expected a number or [min, max]")),
            },
        };
        if r.0 > r.1 {
            return Err(cfg(
                &self.path,
                &k,
                format!("min {} is greater than max {}", r.0, r.1),
            ));
        }
        Ok(r)
    }

    /// Where the parameters came from, the standard error of `prediction` at them propagated
    /// from the fit's covariance ([`crate::fit::propagate`]), and the warnings when there is none.
    ///
    /// # Errors
    /// The errors of `prediction`.
    pub fn propagate(
        &self,
        prediction: &(dyn Fn(&ParamSet) -> Result<f64> + Sync),
    ) -> Result<(String, Option<f64>, Vec<String>)> {
        let Some((rel, fit)) = &self.fit else {
            return Ok((
                "defaults".into(),
                None,
                vec!["parameters are the model defaults, not a fit: no uncertainty".into()],
            ));
        };
        match fit.covariance_si(&self.params) {
            Some((names, cov)) => {
                let (_, se) = crate::fit::propagate(&self.params, &names, &cov, prediction)?;
                Ok((rel.clone(), Some(se), Vec::new()))
            }
            None => Ok((
                rel.clone(),
                None,
                vec!["the fit has no covariance: the prediction carries no uncertainty".into()],
            )),
        }
    }

    /// Checks that `[limits]` holds only `allowed` keys.
    ///
    /// # Errors
    /// [`Error::Config`] naming the unknown key.
    pub fn only_limits(&self, allowed: &[&str]) -> Result<()> {
        match self.limits.keys().find(|k| !allowed.contains(&k.as_str())) {
            Some(k) => Err(cfg(
                &self.path,
                format!("limits.{k}"),
                format!("unknown limit (expected one of: {})", allowed.join(", ")),
            )),
            None => Ok(()),
        }
    }
}

/// Inputs of an optimisation, as every result records them.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OptProvenance {
    /// sorofit's version.
    pub sorofit_version: String,
    /// SHA-256 of the problem file.
    pub config_sha256: String,
}

/// A value with its unit (and, for predictions, its standard error), as written to JSON.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Quantity {
    /// The value.
    pub value: f64,
    /// Its unit.
    pub unit: String,
    /// Standard error propagated from the fit's covariance, when there is one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stderr: Option<f64>,
}

impl Quantity {
    /// A quantity without an error.
    pub fn new(value: f64, unit: &str) -> Self {
        Quantity {
            value,
            unit: unit.to_string(),
            stderr: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reads `text` as a problem file.
    fn read(text: &str) -> Result<Problem> {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("p.toml");
        std::fs::write(&p, text).unwrap();
        read_file(&p)
    }

    /// Reads and checks a problem file as `optimise` does, against the built-in robots.
    fn read_file(path: &Path) -> Result<Problem> {
        crate::robots::registry().read_problem(path).map(|(p, _)| p)
    }

    fn err_of(text: &str) -> String {
        read(text).unwrap_err().to_string()
    }

    fn ok(text: &str) -> Problem {
        read(text).unwrap()
    }

    #[test]
    fn every_shipped_problem_file_reads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fits/optimise");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                read_file(&path).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(n >= 4, "{n} problem files");
    }

    #[test]
    fn objectives_are_checked_per_model() {
        for model in ["inchworm", "snake"] {
            let e = err_of(&format!(
                "name = \"x\"\nmodel = \"{model}\"\nobjective = \"efficiency\"\n"
            ));
            assert!(
                e.contains("`objective`: `efficiency` is not an objective of the")
                    && e.contains("(expected: \"speed\")"),
                "{e}"
            );
        }
        let e = err_of("name = \"x\"\nmodel = \"rolling\"\nobjective = \"efficiency\"\n");
        assert!(e.contains("\"speed\" or \"slope\""), "{e}");
        assert_eq!(
            ok("name = \"x\"\nmodel = \"rolling\"\nobjective = \"slope\"\n").objective,
            "slope"
        );
        assert_eq!(ok("name = \"x\"\nmodel = \"snake\"\n").objective, "speed");
    }

    #[test]
    fn limits_are_checked_when_the_file_is_read() {
        let inch = "name = \"x\"\nmodel = \"inchworm\"\n[limits]\n";
        let e = err_of(&format!("{inch}voltage_min = 5.0\nvoltage_max = 3.0\n"));
        assert!(
            e.contains("`limits.voltage_min`: 5 kV is greater than voltage_max = 3 kV"),
            "{e}"
        );
        // The default floor follows a low ceiling instead of contradicting it.
        ok(&format!("{inch}voltage_max = 0.5\n"));
        assert!(err_of(&format!("{inch}voltage_min = -1.0\n")).contains("expected ≥ 0 kV"));
        assert!(err_of(&format!("{inch}frequency = [40.0, 1.0]\n")).contains("greater than max"));
        assert!(err_of(&format!("{inch}frequency = [0.0, 1.0]\n")).contains("(0, 500]"));
        assert!(err_of(&format!("{inch}voltage = 3.0\n")).contains("`limits.voltage`: unknown"));
        assert!(err_of(&format!("{inch}voltage_max = nan\n")).contains("finite"));
        let snake = "name = \"x\"\nmodel = \"snake\"\n[limits]\n";
        assert!(err_of(&format!("{snake}pressure = [6.0, 5.0]\n")).contains("greater than max"));
        assert!(err_of(&format!("{snake}pressure = [0.0, 50.0]\n")).contains("[0, 30] psi"));
        assert!(err_of(&format!("{snake}phase_lag = [0.0, 4.0]\n")).contains("[0, π]"));
        let roll = "name = \"x\"\nmodel = \"rolling\"\n[limits]\n";
        assert!(err_of(&format!("{roll}p2 = [0.0, 0.5]\n")).contains("valves' limit"));
        assert!(err_of(&format!("{roll}hold = [2.0, 1.0]\n")).contains("greater than max"));
        assert!(err_of(&format!("{roll}cycles = 1.5\n")).contains("whole number"));
        assert!(
            err_of(&format!("{roll}slope_resolution = 5.0\nslope_max = 4.0\n"))
                .contains("`limits.slope_resolution`")
        );
        assert!(
            err_of(&format!("{roll}sweep_step = 5.0\nsweep_max = 4.0\n"))
                .contains("`limits.sweep_step`")
        );
    }

    #[test]
    fn every_other_key_is_checked() {
        let base = "name = \"x\"\nmodel = \"inchworm\"\n";
        assert!(err_of(&format!("{base}objectiv = \"speed\"\n")).contains("`objectiv`: unknown"));
        assert!(err_of(&format!("{base}[set]\nkk = 3.0\n")).contains("`set.kk`"));
        assert!(err_of(&format!("{base}[set]\nk = 1000.0\n")).contains("outside its range"));
        assert!(err_of(&format!("{base}[set]\nk = \"a\"\n")).contains("expected a number"));
        assert!(err_of(&format!("{base}limits = 3\n")).contains("`limits`: expected a table"));
        assert!(err_of(&format!("{base}fit = \"none.json\"\n")).contains("`fit`"));
        assert!(err_of("model = \"inchworm\"\n").contains("`name`: missing"));
        assert!(err_of("name = \"x\"\nmodel = \"worm\"\n").contains("`model`"));
    }
}
