//! One schedule's simulated performance for the rolling optimiser: the level run, the speed
//! objective and, for the slope objective, the bisection for the steepest slope that still rolls.

use super::{Goal, Limits, Vars};
use crate::error::{Error, Result};
use crate::robots::rolling::model::simulate::{contact, Prepared, Setup, Trajectory};
use crate::robots::rolling::model::Rolling;

/// One schedule's simulated performance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation {
    /// The objective (mm/s for [`Goal::Speed`], ° for [`Goal::Slope`]; module doc).
    pub value: f64,
    /// Mean level speed over the cycles when all rolled, else `min(stride, 0)/duration` (m/s).
    pub speed: f64,
    /// First cycle's level stride (m).
    pub stride: f64,
    /// Whether every cycle rolled on level ground.
    pub rolled: bool,
    /// The largest slope found to roll by bisection (rad), for [`Goal::Slope`] when level rolls.
    pub max_slope: Option<f64>,
    /// First cycle's stride on that slope (m).
    pub stride_at_max_slope: Option<f64>,
}

impl Evaluation {
    /// As a design record (`sorofit sweep`'s part files): `value`, `speed`, `stride`, `rolled`
    /// (1 or 0), then `max_slope` and `stride_at_max_slope` when there are (both or neither).
    pub fn record(&self) -> Vec<f64> {
        let mut r = vec![
            self.value,
            self.speed,
            self.stride,
            f64::from(u8::from(self.rolled)),
        ];
        if let (Some(s), Some(at)) = (self.max_slope, self.stride_at_max_slope) {
            r.extend([s, at]);
        }
        r
    }

    /// The evaluation a [`Evaluation::record`] holds.
    ///
    /// # Errors
    /// [`Error::Invalid`] for a record of another shape.
    pub fn from_record(r: &[f64]) -> Result<Evaluation> {
        let (slope, at) = match r.len() {
            4 => (None, None),
            6 => (Some(r[4]), Some(r[5])),
            n => {
                return Err(Error::Invalid(format!(
                    "a rolling design record has 4 or 6 numbers, got {n}"
                )))
            }
        };
        Ok(Evaluation {
            value: r[0],
            speed: r[1],
            stride: r[2],
            rolled: r[3] != 0.0,
            max_slope: slope,
            stride_at_max_slope: at,
        })
    }
}

/// The largest `s` in [`lo`, `hi`) with `rolls(s)` = `Some(_)`, by bisection to width `tol`,
/// given that `lo` rolls with outcome `at_lo`; `hi` is taken to fail (it is never run).
///
/// # Errors
/// The errors of `rolls`.
pub fn bisect_max<T>(
    lo: f64,
    hi: f64,
    tol: f64,
    at_lo: T,
    mut rolls: impl FnMut(f64) -> Result<Option<T>>,
) -> Result<(f64, T)> {
    let (mut a, mut b, mut best) = (lo, hi, at_lo);
    while b - a > tol {
        let mid = 0.5 * (a + b);
        match rolls(mid)? {
            Some(v) => (a, best) = (mid, v),
            None => b = mid,
        }
    }
    Ok((a, best))
}

/// Simulates `vars` for `goal` (module doc).
///
/// # Errors
/// Schedule, model and integration errors.
pub fn evaluate(model: &Rolling, limits: &Limits, goal: Goal, vars: &Vars) -> Result<Evaluation> {
    let prep = Prepared::new(model, &vars.schedule()?, limits.cycles)?;
    evaluate_prepared(model, &prep, limits, goal)
}

/// [`evaluate`] for a schedule already prepared.
pub(super) fn evaluate_prepared(
    model: &Rolling,
    prep: &Prepared,
    limits: &Limits,
    goal: Goal,
) -> Result<Evaluation> {
    let c = contact(model);
    let level = prep.run(&c, &Setup::default())?;
    let rolled = all_rolled(&level);
    let stride = first_stride(&level);
    let period = prep.period();
    let speed = if rolled {
        level.cycles.iter().map(|c| c.stride).sum::<f64>() / (prep.cycles as f64 * period)
    } else {
        stride.min(0.0) / period
    };
    let mut e = Evaluation {
        value: speed * 1e3,
        speed,
        stride,
        rolled,
        max_slope: None,
        stride_at_max_slope: None,
    };
    if goal == Goal::Slope {
        if !rolled {
            e.value = -1.0 + stride.min(0.0) / model.edge_length;
        } else {
            let (s, at) = bisect_max(
                0.0,
                limits.slope_max,
                limits.slope_resolution,
                stride,
                |slope| {
                    let run = prep.run(
                        &c,
                        &Setup {
                            slope,
                            ..Setup::default()
                        },
                    )?;
                    Ok(all_rolled(&run).then(|| first_stride(&run)))
                },
            )?;
            e.value = s.to_degrees() + 0.01 * at / model.edge_length;
            e.max_slope = Some(s);
            e.stride_at_max_slope = Some(at);
        }
    }
    Ok(e)
}

pub(super) fn all_rolled(run: &Trajectory) -> bool {
    !run.cycles.is_empty() && run.cycles.iter().all(|c| c.rolled)
}

fn first_stride(run: &Trajectory) -> f64 {
    run.cycles.first().map_or(0.0, |c| c.stride)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_hold_evaluations_exactly() {
        let level = Evaluation {
            value: 21.25,
            speed: 0.02125,
            stride: 0.1062,
            rolled: true,
            max_slope: None,
            stride_at_max_slope: None,
        };
        let steep = Evaluation {
            rolled: false,
            max_slope: Some(0.2),
            stride_at_max_slope: Some(0.05),
            ..level
        };
        for e in [level, steep] {
            assert_eq!(Evaluation::from_record(&e.record()).unwrap(), e);
        }
        assert!(Evaluation::from_record(&[1.0; 5]).is_err());
    }

    #[test]
    fn bisection_finds_a_threshold_to_the_tolerance() {
        // Rolls below 7.3°: the answer is the largest tested slope below it, within 0.25°.
        let mut runs = 0;
        let (s, at) = bisect_max(0.0, 16.0, 0.25, 0.0, |x| {
            runs += 1;
            Ok((x < 7.3).then_some(x))
        })
        .unwrap();
        assert!(s < 7.3 && s > 7.3 - 0.25, "{s}");
        assert_eq!(at, s);
        // 16 → 0.25 halves the bracket 6 times.
        assert_eq!(runs, 6);
        // Nothing above lo rolls: the answer is lo with its own outcome.
        let (s, at) = bisect_max(0.0, 1.0, 0.1, 42.0, |_| Ok(None)).unwrap();
        assert_eq!((s, at), (0.0, 42.0));
    }
}
