//! One identifiability verdict per free parameter (the fit JSON's `identifiability`), from what
//! the fit already computed: does the data determine it, only in combination with another, not
//! at all (its profile runs flat to a bound), or is the answer a bound or a scan?
//!
//! The categories follow Raue et al. 2009 (*Bioinformatics* 25, 1923): *structural*
//! non-identifiability shows as a zero Jacobian column, *practical* as a profile that stays
//! under the threshold to a bound; a strong correlation is the common intermediate case, where
//! each parameter alone is poorly known but a combination is well determined.

use serde::{Deserialize, Serialize};

/// What the data say about one parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Bounded on both sides, and no |r| > 0.95 with another parameter.
    Determined,
    /// Bounded, but |r| > 0.95 with the parameters in `with`: a combination is known better.
    Correlated,
    /// The profile stays within the threshold up to a bound: practically non-identifiable.
    FlatProfile,
    /// The value sits on a bound: the interval ignores it, the data may want beyond it.
    AtBound,
    /// Piecewise constant in the residuals: known only to its scan's resolution.
    Gating,
    /// The residuals do not change with it at all: structurally non-identifiable.
    NoEffect,
}

/// A parameter's verdict, the parameters it is tied to, and a sentence saying why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Identifiability {
    /// The verdict.
    pub verdict: Verdict,
    /// The partners of a correlated parameter (|r| > 0.95), strongest first.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub with: Vec<String>,
    /// Why, in words.
    pub note: String,
}

/// What one parameter's verdict is read from.
pub(super) struct Evidence<'a> {
    /// It gates the model (profiled by a scan).
    pub(super) gating: bool,
    /// Its Jacobian column is zero.
    pub(super) no_effect: bool,
    /// The bound it sits on, if any (`lower`/`upper`, value in SI).
    pub(super) at_bound: Option<(&'static str, f64)>,
    /// Its profile runs flat below / above.
    pub(super) flat: (bool, bool),
    /// Partners with |r| > 0.95 and their correlation, strongest first.
    pub(super) correlated: Vec<(&'a str, f64)>,
}

/// The verdict the evidence gives, most serious first.
pub(super) fn verdict(e: &Evidence) -> Identifiability {
    let (verdict, note) = if e.no_effect {
        (
            Verdict::NoEffect,
            "the residuals do not change with it: the data cannot determine it".to_string(),
        )
    } else if e.gating {
        (
            Verdict::Gating,
            "the residuals are piecewise constant in it: known to its scan's resolution".into(),
        )
    } else if let Some((side, _)) = e.at_bound {
        (
            Verdict::AtBound,
            format!("it sits on its {side} bound: the data may want a value beyond it"),
        )
    } else if e.flat.0 || e.flat.1 {
        let side = match e.flat {
            (true, true) => "either",
            (true, false) => "the lower",
            _ => "the upper",
        };
        (
            Verdict::FlatProfile,
            format!(
                "its profile stays within the threshold up to {side} bound: the data do not \
                 bound it there (practically non-identifiable)"
            ),
        )
    } else if let Some((other, r)) = e.correlated.first() {
        (
            Verdict::Correlated,
            format!(
                "correlated with `{other}` (r = {r:.3}): a combination is determined better \
                 than either"
            ),
        )
    } else {
        (
            Verdict::Determined,
            "bounded on both sides, not confounded".into(),
        )
    };
    let with = if verdict == Verdict::Correlated {
        e.correlated.iter().map(|(n, _)| n.to_string()).collect()
    } else {
        Vec::new()
    };
    Identifiability {
        verdict,
        with,
        note,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn evidence() -> Evidence<'static> {
        Evidence {
            gating: false,
            no_effect: false,
            at_bound: None,
            flat: (false, false),
            correlated: Vec::new(),
        }
    }

    #[test]
    fn the_most_serious_finding_decides() {
        assert_eq!(verdict(&evidence()).verdict, Verdict::Determined);
        let mut e = evidence();
        e.correlated = vec![("b", 0.97)];
        let v = verdict(&e);
        assert_eq!(
            (v.verdict, v.with.clone()),
            (Verdict::Correlated, vec!["b".into()])
        );
        e.flat = (false, true);
        assert_eq!(verdict(&e).verdict, Verdict::FlatProfile);
        assert!(verdict(&e).with.is_empty());
        e.at_bound = Some(("upper", 1.0));
        assert_eq!(verdict(&e).verdict, Verdict::AtBound);
        e.gating = true;
        assert_eq!(verdict(&e).verdict, Verdict::Gating);
        e.no_effect = true;
        assert_eq!(verdict(&e).verdict, Verdict::NoEffect);
    }
}
