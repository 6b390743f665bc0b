//! The least-squares fit's warnings, the prose a careful reader of the fit JSON needs: what the
//! model's objective and the data files caveat, what [`super::uncertainty`] noticed, and what the
//! solve found (rough or flat parameters, no convergence, the gating parameters' profile
//! intervals, the confounded parameters' profile intervals beside their linearised ones).
//!
//! Kept apart from the computation in [`super::run`] so that the wording can be read and changed
//! in one place; it only formats what the steps found.

use super::json::Intervals;
use super::solve::{Linearised, Solved};
use super::{IntervalMethod, Objective, ProfileInterval};
use crate::error::Result;
use crate::params::ParamSet;

/// What the steps of [`super::run`] found that its warnings report.
pub(super) struct Findings<'a> {
    /// The model's objective: its caveats and its blocks' loader warnings.
    pub(super) objective: &'a dyn Objective,
    /// The warnings of [`super::uncertainty::estimate`].
    pub(super) uncertainty: &'a [String],
    /// The free parameters' names.
    pub(super) free: &'a [&'static str],
    /// The fitted parameters (for display units).
    pub(super) fitted: &'a ParamSet,
    /// The linearised fit: its rough and flat parameters, termination and gating profiles.
    pub(super) linearised: &'a Linearised,
    /// The gating parameters' profile intervals (SI), one per profile of the fit, `None` when
    /// the profile could not be evaluated.
    pub(super) gating: &'a [Option<(f64, f64)>],
    /// Confounded parameters (free index, partner's free index, correlation).
    pub(super) confounded: &'a [(usize, usize, f64)],
    /// Every free parameter's intervals (SI).
    pub(super) intervals: &'a Intervals,
    /// Whether the profiles were carried over more than one accepted gating scan point.
    pub(super) carried: bool,
}

/// The warnings of a least-squares fit, in the fit JSON's order (the adequacy tests' follow).
///
/// # Errors
/// [`crate::error::Error::UnknownParam`] when a free parameter is missing from the fit.
pub(super) fn least_squares(f: &Findings) -> Result<Vec<String>> {
    let Solved {
        smooth,
        termination,
        profiles,
        ..
    } = &f.linearised.solved;
    let free = f.free;
    let mut warnings = f.objective.notes();
    // What the loader noticed in the files (repeated rows) stays with the fit that used them.
    warnings.extend(
        f.objective
            .blocks()
            .iter()
            .flat_map(|b| b.dataset.warnings.iter().cloned()),
    );
    warnings.extend(f.uncertainty.iter().cloned());
    for &c in &f.linearised.rough {
        let j = smooth[c];
        let p = f.fitted.param(free[j])?;
        warnings.push(format!(
            "the residuals are not smooth in `{}` at the optimum (derivatives over √ε and over \
             0.1 % of its value disagree by more than a factor 2, e.g. a sweep point at a \
             stick–slip switch): its 95 % interval is its profile{}, since a standard error \
             from a local slope is an average over switches",
            free[j],
            profile_text(f.intervals.profile[j], p)
        ));
    }
    if !termination.converged() {
        warnings.push(format!(
            "the solver did not converge: {termination}; the values are the best found"
        ));
    }
    for &j in &f.linearised.flat {
        warnings.push(format!(
            "`{}` does not change the residuals near the optimum (zero Jacobian column): the data \
             do not constrain it; it has no interval",
            free[j]
        ));
    }
    for ((j, prof), interval) in profiles.iter().zip(f.gating) {
        let j = *j;
        let p = f.fitted.param(free[j])?;
        match interval {
            Some((lo, hi)) => warnings.push(format!(
                "`{}` gates the model (the residuals are piecewise constant in it): its value \
                 is the best of a {}-point profile and its 95 % interval [{}, {}] {} is where \
                 the profile (the other parameters re-fitted) stays within the F-test \
                 threshold, at the scan's resolution; it has no standard error",
                free[j],
                prof.len(),
                p.to_display(*lo),
                p.to_display(*hi),
                p.unit
            )),
            None => warnings.push(format!(
                "`{}` gates the model but its profile could not be evaluated",
                free[j]
            )),
        }
    }
    for (j, partner, r) in f.confounded {
        let p = f.fitted.param(free[*j])?;
        let lin = f.intervals.covariance[*j].map_or("none".to_string(), |(a, b)| {
            format!(
                "[{}, {}] {}",
                short(p.to_display(a)),
                short(p.to_display(b)),
                p.unit
            )
        });
        warnings.push(format!(
            "`{}` is confounded with `{}` (r = {r:.4}): its 95 % interval is its profile{}; \
             the linearised {lin} assumes a straight valley",
            free[*j],
            free[*partner],
            profile_text(f.intervals.profile[*j], p)
        ));
    }
    if f.carried {
        let carried: Vec<String> = (0..free.len())
            .filter(|&j| f.intervals.method[j] == Some(IntervalMethod::Profile))
            .map(|j| format!("`{}`", free[j]))
            .collect();
        let gating: Vec<String> = profiles
            .iter()
            .map(|(g, _)| format!("`{}`", free[*g]))
            .collect();
        warnings.push(format!(
            "the 95 % intervals of {} are profiles over every value of {} its scan accepts, \
             so they carry its uncertainty (at its best value alone they would be too narrow)",
            carried.join(", "),
            gating.join(", ")
        ));
    }
    Ok(warnings)
}

/// ` [a, b] unit` of a profile interval in display units, with where it is flat to a bound.
fn profile_text(iv: Option<ProfileInterval>, p: &crate::params::Param) -> String {
    let Some(iv) = iv else {
        return " (not computed)".into();
    };
    let flat = match (iv.flat_below, iv.flat_above) {
        (true, true) => ", flat to both bounds: the data do not bound it",
        (true, false) => ", flat down to the lower bound: the data do not bound it below",
        (false, true) => ", flat up to the upper bound: the data do not bound it above",
        (false, false) => "",
    };
    format!(
        " [{}, {}] {} (the others re-fitted, within the F-test threshold){flat}",
        short(p.to_display(iv.lower)),
        short(p.to_display(iv.upper)),
        p.unit
    )
}

/// `v` to five significant digits, the precision an interval end in a sentence needs (the JSON
/// keeps every digit).
fn short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return v.to_string();
    }
    let digits = (4 - v.abs().log10().floor() as i32).max(0) as usize;
    if v.abs() < 1e-3 || v.abs() >= 1e6 {
        format!("{v:.4e}")
    } else {
        format!("{v:.digits$}")
    }
}
