//! The one shape of a finished optimisation, as every robot writes it to JSON: the problem's
//! name, model and objective, the drive found (`schedule`) and its predicted performance
//! (`predicted`) as named quantities, then the limits it presses against, where the parameters
//! came from, the search's cost, warnings and provenance. What only one robot has (the limits
//! echo, a comparison with a paper, a side file's name, failed evaluations) is an extra placed
//! after one of the common keys, so every robot's JSON keeps its key order.
//!
//! Written by hand rather than derived: the extras sit between the common keys, which
//! `#[serde(flatten)]` cannot place (it appends at the end).

use serde::ser::{Serialize, SerializeMap, Serializer};
use serde_json::{Map, Value};

use super::{OptProvenance, Problem, Quantity};

/// Named values in the order written: a drive (every entry a [`Quantity`]) or a prediction
/// (quantities, and what a prediction needs besides: a flag, a sweep).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
#[serde(transparent)]
pub struct Named(Map<String, Value>);

impl Named {
    /// No values.
    pub fn new() -> Named {
        Named::default()
    }

    /// These values and `name` = `q`.
    #[must_use]
    pub fn with(self, name: &str, q: Quantity) -> Named {
        let mut m = Map::new();
        m.insert("value".into(), Value::from(q.value));
        m.insert("unit".into(), Value::from(q.unit));
        if let Some(e) = q.stderr {
            m.insert("stderr".into(), Value::from(e));
        }
        self.with_json(name, Value::Object(m))
    }

    /// These values and `name` = `v`, any JSON.
    #[must_use]
    pub fn with_json(mut self, name: &str, v: Value) -> Named {
        self.0.insert(name.to_string(), v);
        self
    }

    /// The quantity `name`, if there is one.
    pub fn get(&self, name: &str) -> Option<Quantity> {
        let o = self.0.get(name)?.as_object()?;
        Some(Quantity {
            value: o.get("value")?.as_f64()?,
            unit: o.get("unit")?.as_str()?.to_string(),
            stderr: o.get("stderr").and_then(Value::as_f64),
        })
    }

    /// The value of quantity `name`; NaN when there is none (as a missing number prints).
    pub fn value(&self, name: &str) -> f64 {
        self.get(name).map_or(f64::NAN, |q| q.value)
    }

    /// The raw JSON of `name`.
    pub fn json(&self, name: &str) -> Option<&Value> {
        self.0.get(name)
    }
}

/// After which common key an extra is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum After {
    /// After `schedule`.
    Schedule,
    /// After `predicted`.
    Predicted,
    /// After `evaluations`.
    Evaluations,
}

/// A finished optimisation, as written to JSON (module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct OptResult {
    /// Problem name.
    pub name: String,
    /// Model name.
    pub model: String,
    /// What was maximised.
    pub objective: String,
    /// The best drive found, named (JSON key `schedule`).
    pub schedule: Named,
    /// Its predicted performance, named.
    pub predicted: Named,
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
    /// Wall time (s).
    pub elapsed_s: f64,
    /// The robot's own keys, each after a common one, in the order added.
    pub extras: Vec<(After, String, Value)>,
}

impl OptResult {
    /// The result of `problem` with drive `schedule` and prediction `predicted`; the rest
    /// empty until the caller fills it in.
    pub fn new(problem: &Problem, schedule: Named, predicted: Named) -> OptResult {
        OptResult {
            name: problem.name.clone(),
            model: problem.model.to_string(),
            objective: problem.objective.clone(),
            schedule,
            predicted,
            active_limits: Vec::new(),
            params_source: String::new(),
            evaluations: 0,
            warnings: Vec::new(),
            provenance: OptProvenance {
                sorofit_version: env!("CARGO_PKG_VERSION").to_string(),
                config_sha256: problem.sha256.clone(),
            },
            elapsed_s: 0.0,
            extras: Vec::new(),
        }
    }

    /// Adds the extra `key` = `value` after the common key `after`.
    pub fn extra(&mut self, after: After, key: &str, value: Value) {
        self.extras.push((after, key.to_string(), value));
    }

    /// The extra `key`.
    pub fn get_extra(&self, key: &str) -> Option<&Value> {
        self.extras
            .iter()
            .find(|(_, k, _)| k == key)
            .map(|(_, _, v)| v)
    }
}

impl Serialize for OptResult {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(None)?;
        let extras = |m: &mut S::SerializeMap, slot: After| -> std::result::Result<(), S::Error> {
            for (_, k, v) in self.extras.iter().filter(|(a, _, _)| *a == slot) {
                m.serialize_entry(k, v)?;
            }
            Ok(())
        };
        m.serialize_entry("name", &self.name)?;
        m.serialize_entry("model", &self.model)?;
        m.serialize_entry("objective", &self.objective)?;
        m.serialize_entry("schedule", &self.schedule)?;
        extras(&mut m, After::Schedule)?;
        m.serialize_entry("predicted", &self.predicted)?;
        extras(&mut m, After::Predicted)?;
        m.serialize_entry("active_limits", &self.active_limits)?;
        m.serialize_entry("params_source", &self.params_source)?;
        m.serialize_entry("evaluations", &self.evaluations)?;
        extras(&mut m, After::Evaluations)?;
        m.serialize_entry("warnings", &self.warnings)?;
        m.serialize_entry("provenance", &self.provenance)?;
        m.serialize_entry("elapsed_s", &self.elapsed_s)?;
        m.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extras_sit_after_their_key_and_quantities_read_back() {
        let named = Named::new()
            .with(
                "speed",
                Quantity {
                    value: 1.5,
                    unit: "mm/s".into(),
                    stderr: Some(0.1),
                },
            )
            .with("power", Quantity::new(2.0, "mW"));
        let p = crate::optimise::Problem {
            path: "p.toml".into(),
            name: "n".into(),
            model: "inchworm",
            objective: "speed".into(),
            params: crate::robots::registry().defaults("inchworm").unwrap(),
            fit: None,
            limits: toml::Table::new(),
            sha256: "s".into(),
        };
        let mut r = OptResult::new(&p, Named::new(), named);
        r.extra(After::Evaluations, "failed", Value::from(3));
        r.extra(After::Schedule, "csv", Value::from("x.csv"));
        let v = serde_json::to_value(&r).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(
            keys,
            [
                "name",
                "model",
                "objective",
                "schedule",
                "csv",
                "predicted",
                "active_limits",
                "params_source",
                "evaluations",
                "failed",
                "warnings",
                "provenance",
                "elapsed_s"
            ]
        );
        assert_eq!(r.predicted.get("speed").unwrap().stderr, Some(0.1));
        assert_eq!(r.predicted.value("power"), 2.0);
        assert!(r.predicted.value("drift").is_nan());
        assert_eq!(r.get_extra("failed"), Some(&Value::from(3)));
    }
}
