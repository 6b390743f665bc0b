//! Axis ranges and ticks: the data range with its margin (or the caller's, checked), plotters'
//! key points thinned until their labels fit, labels with just enough digits, and the widening
//! that gives both axes one scale.
//!
//! Hand-written because plotters' own labels print every float digit and it has no notion of
//! labels that must fit side by side.

use plotters::coord::ranged1d::Ranged;
use plotters::coord::types::RangedCoordf64;

use crate::error::{Error, Result};

/// The largest set of plotters' key points on `range` (at most 10) whose labels, as measured by
/// `extent`, fit in `length` pixels.
pub(super) fn fit_ticks(
    range: (f64, f64),
    length: f64,
    extent: impl Fn(&[String]) -> f64,
) -> Vec<f64> {
    let coord = RangedCoordf64::from(range.0..range.1);
    let mut ticks = coord.key_points(2usize);
    for n in (2..=10usize).rev() {
        let candidate = coord.key_points(n);
        if extent(&tick_labels(&candidate)) <= length {
            ticks = candidate;
            break;
        }
    }
    ticks
}

/// Labels of `ticks` as [`format_tick`] writes them.
pub(in crate::report) fn tick_labels(ticks: &[f64]) -> Vec<String> {
    let (step, max) = tick_scale(ticks);
    ticks.iter().map(|&t| format_tick(t, step, max)).collect()
}

/// A plotters label formatter consistent with [`tick_labels`].
pub(super) fn tick_formatter(ticks: &[f64]) -> impl Fn(&f64) -> String {
    let (step, max) = tick_scale(ticks);
    move |v: &f64| format_tick(*v, step, max)
}

/// Tick step and largest tick magnitude.
fn tick_scale(ticks: &[f64]) -> (f64, f64) {
    let step = match ticks {
        [a, b, ..] => (b - a).abs(),
        _ => 1.0,
    };
    let max = ticks.iter().fold(0.0, |m: f64, t| m.max(t.abs()));
    (step, max)
}

/// `v` with just enough digits to tell ticks `step` apart: fixed-point for magnitudes in
/// [1e-3, 1e5), scientific outside it.
fn format_tick(v: f64, step: f64, max: f64) -> String {
    let step = if step > 0.0 && step.is_finite() {
        step
    } else {
        1.0
    };
    // Ticks are multiples of the step: a sum that is not exactly zero would print as "-0.0".
    let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
    let step_exp = (step.log10() + 1e-9).floor();
    if v == 0.0 {
        // "0.0e0" reads worse than a plain zero among scientific labels.
        if !(1e-3..1e5).contains(&max) {
            return "0".into();
        }
    }
    if max >= 1e5 || (max > 0.0 && max < 1e-3) {
        let digits = ((max.log10() + 1e-9).floor() - step_exp).clamp(0.0, 6.0) as usize;
        format!("{v:.digits$e}")
    } else {
        let digits = (-step_exp).clamp(0.0, 10.0) as usize;
        format!("{v:.digits$}")
    }
}

/// Widens `x` and `y` about their centres so that both axes have the same data units per pixel
/// on a `pw` × `ph` pixel plot.
pub(super) fn equalise(x: (f64, f64), y: (f64, f64), pw: f64, ph: f64) -> ((f64, f64), (f64, f64)) {
    let scale = ((x.1 - x.0) / pw).max((y.1 - y.0) / ph);
    let around = |r: (f64, f64), pixels: f64| {
        let mid = 0.5 * (r.0 + r.1);
        let half = 0.5 * scale * pixels;
        (mid - half, mid + half)
    };
    (around(x, pw), around(y, ph))
}

/// The axis range: `given` (checked, widened if degenerate) or the finite `values` with a 5%
/// margin each side; `(0, 1)` when there are none.
pub(in crate::report) fn axis_range(
    given: Option<(f64, f64)>,
    axis: &str,
    values: impl Iterator<Item = f64>,
) -> Result<(f64, f64)> {
    if let Some((lo, hi)) = given {
        if !lo.is_finite() || !hi.is_finite() || hi < lo {
            return Err(Error::Invalid(format!(
                "{axis} range ({lo}, {hi}) must be finite with min <= max"
            )));
        }
        return Ok(widen(lo, hi));
    }
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return Ok((0.0, 1.0));
    }
    let margin = 0.05 * (hi - lo);
    Ok(widen(lo - margin, hi + margin))
}

/// `(lo, hi)`, widened when its span is too small to place distinct ticks (all values equal).
fn widen(lo: f64, hi: f64) -> (f64, f64) {
    let mid = 0.5 * (lo + hi);
    if hi - lo > mid.abs() * 1e-9 && hi - lo > f64::MIN_POSITIVE {
        return (lo, hi);
    }
    let half = if mid == 0.0 { 1.0 } else { 0.05 * mid.abs() };
    (mid - half, mid + half)
}

#[cfg(test)]
mod tests {
    use super::super::TICK_PX;
    use super::*;
    use crate::report::text_width;

    #[test]
    fn auto_range_adds_five_percent() {
        let r = axis_range(None, "x", [2.0, 4.0, f64::NAN, 12.0].into_iter()).unwrap();
        assert!(
            (r.0 - 1.5).abs() < 1e-12 && (r.1 - 12.5).abs() < 1e-12,
            "{r:?}"
        );
    }

    #[test]
    fn degenerate_ranges_are_widened() {
        assert_eq!(
            axis_range(None, "x", std::iter::empty()).unwrap(),
            (0.0, 1.0)
        );
        assert_eq!(
            axis_range(None, "x", [f64::NAN].into_iter()).unwrap(),
            (0.0, 1.0)
        );
        let r = axis_range(None, "x", [2.0, 2.0].into_iter()).unwrap();
        assert!(
            (r.0 - 1.9).abs() < 1e-12 && (r.1 - 2.1).abs() < 1e-12,
            "{r:?}"
        );
        assert_eq!(
            axis_range(Some((0.0, 0.0)), "x", std::iter::empty()).unwrap(),
            (-1.0, 1.0)
        );
        assert!(axis_range(Some((1.0, 0.0)), "x", std::iter::empty()).is_err());
        assert!(axis_range(Some((0.0, f64::INFINITY)), "x", std::iter::empty()).is_err());
    }

    #[test]
    fn tick_labels_have_just_enough_digits() {
        assert_eq!(format_tick(0.30000000000000004, 0.1, 1.0), "0.3");
        assert_eq!(format_tick(-1e-17, 0.1, 1.0), "0.0");
        assert_eq!(format_tick(250.0, 50.0, 500.0), "250");
        assert_eq!(format_tick(0.0025, 0.0005, 0.004), "0.0025");
        assert_eq!(format_tick(0.00015, 0.00005, 0.0003), "1.5e-4");
        assert_eq!(format_tick(2.5e6, 5e5, 3e6), "2.5e6");
        assert_eq!(format_tick(0.0, 5e4, 1e5), "0");
        assert_eq!(format_tick(0.0, 0.5, 1.0), "0.0");
    }

    #[test]
    fn x_ticks_do_not_overlap_on_narrow_charts() {
        // Long labels (1.000002e6 style) on a narrow plot: ticks are thinned until they fit.
        let ticks = fit_ticks((1_000_000.0, 1_000_010.0), 150.0, |labels| {
            labels.iter().map(|s| text_width(s, TICK_PX) + 14.0).sum()
        });
        let labels = tick_labels(&ticks);
        let total: f64 = labels.iter().map(|s| text_width(s, TICK_PX) + 14.0).sum();
        assert!(
            ticks.len() >= 2 && (ticks.len() == 2 || total <= 150.0),
            "{labels:?}"
        );
    }
}
