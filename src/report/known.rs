//! What a fit's page knows about its parameters beyond the fit: the true values of synthetic data,
//! and where each fixed value came from.
//!
//! A true value is shown only when every dataset of the fit has a `truth.json` that vouches for
//! its bytes ([`crate::data::Truth::for_dataset`]) and all of them agree: a fit of real data beside
//! synthetic data, or of two campaigns with different truths, has no single truth to compare with.
//! A parameter held fixed at its true value is called out, because then the fit was given the
//! answer for it, which a page that only says "fixed" hides.

use std::collections::BTreeMap;

use crate::data::{TrueValue, Truth};
use crate::experiment::Experiment;
use crate::fit::FitResult;

/// The context of a fit's parameter table.
#[derive(Debug, Clone, Default)]
pub(crate) struct Known {
    /// The synthetic data's true parameters, when every dataset agrees on them.
    truth: Option<BTreeMap<String, TrueValue>>,
    /// The parameters the experiment file set; the others are at the model's defaults.
    set_in_file: Vec<String>,
}

/// Relative difference below which a fixed value "is" the true value (both are printed decimals).
const SAME: f64 = 1e-9;

impl Known {
    /// What is known about `result`'s parameters, from its experiment and the datasets' truths.
    pub(crate) fn of(exp: &Experiment, result: &FitResult) -> Known {
        let truths: Vec<Option<Truth>> = result
            .provenance
            .datasets
            .iter()
            .map(|d| {
                let spec = exp.data.iter().find(|s| s.path_as_written == d.path)?;
                Truth::for_dataset(&spec.path, &d.sha256)
            })
            .collect();
        let truth = match truths.split_first() {
            Some((Some(first), rest))
                if rest
                    .iter()
                    .all(|t| t.as_ref().is_some_and(|t| t.parameters == first.parameters)) =>
            {
                Some(first.parameters.clone())
            }
            _ => None,
        };
        Known {
            truth,
            set_in_file: exp.set_in_file.iter().map(|s| s.to_string()).collect(),
        }
    }

    /// Whether the page has a "true value" column.
    pub(crate) fn has_truth(&self) -> bool {
        self.truth.is_some()
    }

    /// The true value of `name` in `unit` (`None` when unknown or recorded in another unit).
    pub(crate) fn true_value(&self, name: &str, unit: &str) -> Option<f64> {
        let t = self.truth.as_ref()?.get(name)?;
        (t.unit == unit).then_some(t.value)
    }

    /// The notes on the fixed parameters `(name, value, unit, value as shown)`: where each value
    /// came from, each one's true value where it differs, and whether the rest equal the truth.
    pub(crate) fn fixed_notes(&self, fixed: &[(String, f64, String, String)]) -> Vec<String> {
        let is_truth = |(name, value, unit, _): &(String, f64, String, String)| {
            self.true_value(name, unit)
                .is_some_and(|t| (value - t).abs() <= SAME * t.abs().max(f64::MIN_POSITIVE))
        };
        let shown = |f: &(String, f64, String, String)| match self.true_value(&f.0, &f.2) {
            Some(t) if !is_truth(f) => format!("{} (true value {t})", f.3),
            _ => f.3.clone(),
        };
        let mut notes = Vec::new();
        for (from_file, source) in [
            (true, "Held fixed at values set in the experiment file"),
            (
                false,
                "Held fixed at the model's defaults (`sorofit models`)",
            ),
        ] {
            let names: Vec<String> = fixed
                .iter()
                .filter(|f| self.set_in_file.contains(&f.0) == from_file)
                .map(shown)
                .collect();
            if !names.is_empty() {
                notes.push(format!("{source}: {}.", names.join(", ")));
            }
        }
        let given: Vec<&str> = fixed
            .iter()
            .filter(|f| is_truth(f))
            .map(|f| f.0.as_str())
            .collect();
        if !given.is_empty() {
            notes.push(if given.len() == fixed.len() {
                "Every fixed value is the synthetic data's true value: the fit is given them."
                    .to_string()
            } else {
                format!(
                    "{} {} the synthetic data's true value{}: the fit is given {}.",
                    given.join(", "),
                    if given.len() == 1 { "is" } else { "are" },
                    if given.len() == 1 { "" } else { "s" },
                    if given.len() == 1 { "it" } else { "them" },
                )
            });
        }
        notes
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A context with `truth` (name, value, unit) and parameters `set` in the file.
    pub(crate) fn known(truth: &[(&str, f64, &str)], set: &[&str]) -> Known {
        Known {
            truth: Some(
                truth
                    .iter()
                    .map(|&(n, value, unit)| {
                        (
                            n.to_string(),
                            TrueValue {
                                value,
                                unit: unit.into(),
                            },
                        )
                    })
                    .collect(),
            ),
            set_in_file: set.iter().map(|s| s.to_string()).collect(),
        }
    }

    #[test]
    fn fixed_values_say_their_source_and_whether_they_are_the_truth() {
        let k = known(&[("c0", 0.041, "MPa"), ("kn", 10.0, "N/mm²")], &["kn"]);
        let fixed = [
            (
                "c0".to_string(),
                0.041,
                "MPa".to_string(),
                "c0 = 0.041 MPa".to_string(),
            ),
            (
                "kn".to_string(),
                12.0,
                "N/mm²".to_string(),
                "kn = 12 N/mm²".to_string(),
            ),
        ];
        let notes = k.fixed_notes(&fixed);
        assert_eq!(
            notes,
            [
                "Held fixed at values set in the experiment file: kn = 12 N/mm² (true value 10).",
                "Held fixed at the model's defaults (`sorofit models`): c0 = 0.041 MPa.",
                "c0 is the synthetic data's true value: the fit is given it.",
            ]
        );
        assert_eq!(
            k.fixed_notes(&fixed[..1])[1],
            "Every fixed value is the synthetic data's true value: the fit is given them."
        );
        // Another unit is not the same truth.
        assert_eq!(k.true_value("c0", "kPa"), None);
        assert_eq!(Known::default().fixed_notes(&fixed).len(), 1);
    }
}
