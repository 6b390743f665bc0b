//! Named, united, bounded model parameters.
//!
//! Modelled on lmfit's `Parameter(name, value, vary, min, max)`: every model publishes a schema
//! ([`ParamSpec`]) with the unit the parameter is reported in, its default and its range; a
//! [`ParamSet`] holds the values of one model instance. Values are SI inside (`value`, `min`,
//! `max`); the unit is metadata used to read experiment files and `--set`, and to write JSON and
//! reports. Every setter checks and returns a [`Result`]: nothing outside the solver boundary is a
//! bare positional `p[0]`.

use crate::error::{Error, Result};

/// One parameter of a model's schema. Numbers are in the reporting `unit`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    /// Canonical name used in experiment files, JSON and reports.
    pub name: &'static str,
    /// The unit the value is read and reported in (e.g. `"mm"`, `"N/kV²"`, `"–"`).
    pub unit: &'static str,
    /// Factor from `unit` to SI: `si = value * to_si`.
    pub to_si: f64,
    /// Default value, in `unit`.
    pub default: f64,
    /// Lower bound, in `unit` (`-inf` when unbounded).
    pub min: f64,
    /// Upper bound, in `unit` (`inf` when unbounded).
    pub max: f64,
    /// What the parameter means, for `sorofit models`.
    pub meaning: &'static str,
}

/// A [`ParamSpec`] by position, so a model's schema table reads as one row a parameter:
/// `spec(name, unit, to_si, default, min, max, meaning)`.
pub const fn spec(
    name: &'static str,
    unit: &'static str,
    to_si: f64,
    default: f64,
    min: f64,
    max: f64,
    meaning: &'static str,
) -> ParamSpec {
    ParamSpec {
        name,
        unit,
        to_si,
        default,
        min,
        max,
        meaning,
    }
}

/// A parameter's value, bounds and whether a fit may vary it. Numbers are SI.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// Canonical name.
    pub name: &'static str,
    /// Reporting unit.
    pub unit: &'static str,
    /// Factor from `unit` to SI.
    pub to_si: f64,
    /// Value (SI).
    pub value: f64,
    /// Lower bound (SI).
    pub min: f64,
    /// Upper bound (SI).
    pub max: f64,
    /// Whether a fit may change it.
    pub vary: bool,
}

impl Param {
    /// The value in the reporting unit.
    pub fn display_value(&self) -> f64 {
        self.value / self.to_si
    }
    /// Converts an SI quantity of this parameter (a value, a bound, a standard error) to the
    /// reporting unit.
    pub fn to_display(&self, si: f64) -> f64 {
        si / self.to_si
    }
}

/// The parameter values of one model instance, in schema order.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSet {
    model: &'static str,
    params: Vec<Param>,
    /// The schema's range of each parameter in its reporting unit (as written in the schema, so
    /// a bound equal to an end is not refused for a rounding in the SI conversion), which
    /// configured bounds must stay inside.
    ranges: Vec<(f64, f64)>,
}

/// The models a reader may name, with their schemas: what the experiment and problem readers
/// need of the robot registry (`crate::robot::Registry::catalogue`), which sits above them.
#[derive(Debug, Clone)]
pub struct Catalogue {
    models: Vec<(&'static str, &'static [ParamSpec])>,
}

impl Catalogue {
    /// The models `(name, schema)`, in the order errors list them.
    pub fn new(models: Vec<(&'static str, &'static [ParamSpec])>) -> Catalogue {
        Catalogue { models }
    }

    /// The default parameters of `model`, all fixed.
    ///
    /// # Errors
    /// [`Error::UnknownModel`] listing the models known; the schema's own inconsistencies.
    pub fn defaults(&self, model: &str) -> Result<ParamSet> {
        let (name, schema) = self
            .models
            .iter()
            .find(|(n, _)| *n == model)
            .ok_or_else(|| Error::UnknownModel {
                name: model.to_string(),
                known: self
                    .models
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        ParamSet::from_schema(name, schema)
    }
}

impl ParamSet {
    /// All parameters at their defaults, fixed (`vary = false`).
    ///
    /// # Errors
    /// [`Error::Invalid`] when the schema itself is inconsistent (duplicate names, a default
    /// outside its range, min > max): a programming error caught once, at build.
    pub fn from_schema(model: &'static str, schema: &[ParamSpec]) -> Result<Self> {
        let mut params = Vec::with_capacity(schema.len());
        let mut ranges = Vec::with_capacity(schema.len());
        for s in schema {
            if params.iter().any(|p: &Param| p.name == s.name) {
                return Err(Error::Invalid(format!(
                    "model `{model}`: duplicate parameter `{}` in schema",
                    s.name
                )));
            }
            // Written so that a NaN bound fails too.
            let ordered = s.min <= s.max;
            if !ordered || !s.default.is_finite() || s.default < s.min || s.default > s.max {
                return Err(Error::Invalid(format!(
                    "model `{model}`: schema of `{}` is inconsistent (default {} outside [{}, {}])",
                    s.name, s.default, s.min, s.max
                )));
            }
            params.push(Param {
                name: s.name,
                unit: s.unit,
                to_si: s.to_si,
                value: s.default * s.to_si,
                min: s.min * s.to_si,
                max: s.max * s.to_si,
                vary: false,
            });
            ranges.push((s.min, s.max));
        }
        Ok(ParamSet {
            model,
            params,
            ranges,
        })
    }

    /// The model these parameters belong to.
    pub fn model(&self) -> &'static str {
        self.model
    }

    /// All parameters, in schema order.
    pub fn iter(&self) -> impl Iterator<Item = &Param> {
        self.params.iter()
    }

    /// The parameter called `name`.
    ///
    /// # Errors
    /// [`Error::UnknownParam`] when the model has no such parameter.
    pub fn param(&self, name: &str) -> Result<&Param> {
        self.params
            .iter()
            .find(|p| p.name == name)
            .ok_or_else(|| self.unknown(name))
    }

    /// The SI value of `name`.
    ///
    /// # Errors
    /// [`Error::UnknownParam`] when the model has no such parameter.
    pub fn get(&self, name: &str) -> Result<f64> {
        self.param(name).map(|p| p.value)
    }

    fn unknown(&self, name: &str) -> Error {
        Error::UnknownParam {
            model: self.model.to_string(),
            name: name.to_string(),
        }
    }

    fn index(&self, name: &str) -> Result<usize> {
        self.params
            .iter()
            .position(|p| p.name == name)
            .ok_or_else(|| self.unknown(name))
    }

    /// Configures `name` from values in its reporting unit, as read from an experiment file or
    /// `--set`. `None` leaves that field as it is. The result is checked: a bound given here must
    /// be finite and inside the model's range (as `sorofit models` lists it), min ≤ max, the value
    /// finite and within the (possibly narrowed) bounds, and a free parameter needs min < max.
    ///
    /// A given bound must be finite because an infinite one is not "no bound" to every part of a
    /// fit: the profile search of a gating parameter and the contact fit's box need both ends,
    /// and a bound outside the model's range would let the solver into parameters the model
    /// cannot evaluate.
    ///
    /// # Errors
    /// [`Error::UnknownParam`], [`Error::Invalid`] for a NaN or infinite number, a bound outside
    /// the model's range, min > max or min = max on a free parameter, [`Error::OutOfBounds`] for
    /// a value outside its bounds.
    pub fn configure(
        &mut self,
        name: &str,
        value: Option<f64>,
        min: Option<f64>,
        max: Option<f64>,
        vary: Option<bool>,
    ) -> Result<()> {
        let i = self.index(name)?;
        let p = &self.params[i];
        let (to_si, unit) = (p.to_si, p.unit);
        let (range_lo, range_hi) = self.ranges[i];
        let range = || format_range(range_lo, range_hi, unit);
        for (which, b) in [("min", min), ("max", max)] {
            let Some(b) = b else { continue };
            if !b.is_finite() {
                return Err(Error::Invalid(format!(
                    "parameter `{name}`: {which} = {b} is not a finite number; give a finite \
                     bound inside the model's range {} (see `sorofit models`)",
                    range()
                )));
            }
            if b < range_lo || b > range_hi {
                return Err(Error::Invalid(format!(
                    "parameter `{name}`: {which} = {b} {unit} is outside the model's range {} \
                     (see `sorofit models`)",
                    range()
                )));
            }
        }
        let v = value.map_or(p.display_value(), |v| v);
        let lo = min.map_or(p.to_display(p.min), |v| v);
        let hi = max.map_or(p.to_display(p.max), |v| v);
        if !v.is_finite() {
            return Err(Error::Invalid(format!(
                "parameter `{name}`: value = {v} is not a finite number"
            )));
        }
        if lo > hi {
            return Err(Error::Invalid(format!(
                "parameter `{name}`: min {lo} {unit} is greater than max {hi} {unit}"
            )));
        }
        if v < lo || v > hi {
            return Err(Error::OutOfBounds {
                name: name.to_string(),
                value: v,
                min: lo,
                max: hi,
                unit: unit.to_string(),
            });
        }
        if vary.unwrap_or(p.vary) && lo == hi {
            return Err(Error::Invalid(format!(
                "parameter `{name}`: min = max = {lo} {unit} leaves a free parameter no room; \
                 fix it with `vary = false` (or a bare number) instead"
            )));
        }
        let p = &mut self.params[i];
        p.value = v * to_si;
        p.min = lo * to_si;
        p.max = hi * to_si;
        if let Some(vary) = vary {
            p.vary = vary;
        }
        Ok(())
    }

    /// Sets the value of `name` from its reporting unit (the `--set NAME=VALUE` path).
    ///
    /// # Errors
    /// As [`ParamSet::configure`].
    pub fn set_display(&mut self, name: &str, value: f64) -> Result<()> {
        self.configure(name, Some(value), None, None, None)
    }

    /// Sets the SI value of `name`, checked against its bounds.
    ///
    /// # Errors
    /// [`Error::UnknownParam`] or [`Error::OutOfBounds`] (numbers reported in the display unit).
    pub fn set(&mut self, name: &str, si: f64) -> Result<()> {
        let to_si = self.param(name)?.to_si;
        self.set_display(name, si / to_si)
    }

    /// Names of the parameters a fit may vary, in schema order.
    pub fn free_names(&self) -> Vec<&'static str> {
        self.params
            .iter()
            .filter(|p| p.vary)
            .map(|p| p.name)
            .collect()
    }

    /// SI values of the free parameters, in schema order.
    pub fn free_values(&self) -> Vec<f64> {
        self.params
            .iter()
            .filter(|p| p.vary)
            .map(|p| p.value)
            .collect()
    }

    /// SI bounds `(lower, upper)` of the free parameters, in schema order.
    pub fn free_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.params
            .iter()
            .filter(|p| p.vary)
            .map(|p| (p.min, p.max))
            .unzip()
    }

    /// A copy with the free parameters replaced by `x` (SI, schema order), clamped to their
    /// bounds. This is the solver boundary: the fitter works on plain vectors, the model on names.
    ///
    /// # Errors
    /// [`Error::Invalid`] when `x` does not have one value per free parameter.
    pub fn with_free(&self, x: &[f64]) -> Result<ParamSet> {
        let mut out = self.clone();
        let mut it = x.iter();
        for p in out.params.iter_mut().filter(|p| p.vary) {
            let v = *it.next().ok_or_else(|| {
                Error::Invalid(format!("expected {} free values", self.free_names().len()))
            })?;
            p.value = v.clamp(p.min, p.max);
        }
        if it.next().is_some() {
            return Err(Error::Invalid(format!(
                "expected {} free values, got {}",
                self.free_names().len(),
                x.len()
            )));
        }
        Ok(out)
    }
}

/// `[lo, hi] unit`, with an open end written as ∓∞, for messages.
fn format_range(lo: f64, hi: f64, unit: &str) -> String {
    let end = |x: f64| {
        if x.is_infinite() {
            if x < 0.0 {
                "−∞".to_string()
            } else {
                "∞".to_string()
            }
        } else {
            x.to_string()
        }
    };
    format!("[{}, {}] {unit}", end(lo), end(hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCHEMA: &[ParamSpec] = &[
        ParamSpec {
            name: "k",
            unit: "N/m",
            to_si: 1.0,
            default: 25.0,
            min: 1.0,
            max: 500.0,
            meaning: "stiffness",
        },
        ParamSpec {
            name: "rest_span",
            unit: "mm",
            to_si: 1e-3,
            default: 40.0,
            min: 5.0,
            max: 200.0,
            meaning: "span",
        },
    ];

    #[test]
    fn units_round_trip_and_bounds_checked() {
        let mut ps = ParamSet::from_schema("t", SCHEMA).unwrap();
        assert!((ps.get("rest_span").unwrap() - 0.040).abs() < 1e-15);
        ps.set_display("rest_span", 50.0).unwrap();
        assert!((ps.get("rest_span").unwrap() - 0.050).abs() < 1e-15);
        let e = ps.set_display("rest_span", 300.0).unwrap_err();
        assert!(
            matches!(e, Error::OutOfBounds { max, .. } if max == 200.0),
            "{e}"
        );
        let e = ps
            .configure("k", None, Some(10.0), Some(5.0), None)
            .unwrap_err();
        assert!(e.to_string().contains("greater than max"), "{e}");
        assert!(matches!(ps.get("nope"), Err(Error::UnknownParam { .. })));
    }

    #[test]
    fn bounds_are_finite_inside_the_range_and_leave_room() {
        let mut ps = ParamSet::from_schema("t", SCHEMA).unwrap();
        let err = |ps: &mut ParamSet, min: Option<f64>, max: Option<f64>, vary: bool| {
            ps.configure("k", None, min, max, Some(vary))
                .unwrap_err()
                .to_string()
        };
        let e = err(&mut ps, Some(f64::NEG_INFINITY), None, true);
        assert!(e.contains("min = -inf is not a finite number"), "{e}");
        assert!(e.contains("[1, 500] N/m"), "{e}");
        assert!(err(&mut ps, None, Some(f64::NAN), true).contains("max = NaN is not a finite"));
        let e = err(&mut ps, Some(0.5), None, true);
        assert!(
            e.contains("min = 0.5 N/m is outside the model's range [1, 500] N/m"),
            "{e}"
        );
        assert!(err(&mut ps, None, Some(501.0), true).contains("outside the model's range"));
        let e = err(&mut ps, Some(25.0), Some(25.0), true);
        assert!(
            e.contains("min = max = 25 N/m") && e.contains("vary = false"),
            "{e}"
        );
        // Nothing was changed by the refused calls; min = max on a fixed parameter is fine.
        assert_eq!(ps.param("k").unwrap().min, 1.0);
        ps.configure("k", None, Some(25.0), Some(25.0), Some(false))
            .unwrap();
        assert!(ps
            .configure("k", Some(f64::NAN), None, None, None)
            .unwrap_err()
            .to_string()
            .contains("value = NaN"));
    }

    #[test]
    fn free_vector_boundary() {
        let mut ps = ParamSet::from_schema("t", SCHEMA).unwrap();
        ps.configure("rest_span", None, None, None, Some(true))
            .unwrap();
        assert_eq!(ps.free_names(), vec!["rest_span"]);
        let q = ps.with_free(&[1.0]).unwrap();
        // Clamped to the upper bound, 200 mm.
        assert!((q.get("rest_span").unwrap() - 0.2).abs() < 1e-15);
        assert!(ps.with_free(&[1.0, 2.0]).is_err());
    }

    #[test]
    fn inconsistent_schema_is_an_error() {
        let bad = [ParamSpec {
            default: 1000.0,
            ..SCHEMA[0]
        }];
        assert!(ParamSet::from_schema("t", &bad).is_err());
    }
}
