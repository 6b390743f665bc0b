//! Profile-likelihood intervals (steps 4, 7 and 8 of [`super`]'s doc; Venzon & Moolgavkar 1988):
//! the F-test threshold a one-parameter profile is held to ([`f_threshold`]), the interval of a
//! gating parameter read off its scan ([`profile_interval`]), the walk-and-bisect intervals of
//! smooth parameters ([`profiles_at`]), and their union over the gating parameters'
//! accepted scan points ([`carried_profiles`]).
//!
//! Hand-written because each profile point is a bounded least-squares re-fit with some
//! parameters pinned ([`pinned_fit`]), which no statistics crate does for a user's residuals.

use super::lsq::{LmOptions, Residuals};
use super::solve::{pinned_fit, ProfilePoint};
use super::ProfileInterval;
use crate::numeric::stats::t_quantile;

/// The cost a one-parameter profile may reach and stay inside the 95 % interval: the F-test
/// threshold S·(1 + F₀.₉₅(1, dof)/dof) with F(1, dof) = t₀.₉₇₅(dof)², dof = n − p (at least 1).
pub(super) fn f_threshold(cost: f64, n_data: usize, n_params: usize) -> f64 {
    let dof = n_data.saturating_sub(n_params).max(1);
    let t = t_quantile(0.975, dof as f64).unwrap_or(1.96);
    cost * (1.0 + t * t / dof as f64)
}

/// Profile intervals of some smooth parameters, with the evaluations they took.
pub(super) struct Profiles {
    /// One per requested parameter, in order (SI).
    pub(super) intervals: Vec<ProfileInterval>,
    /// Residual evaluations the profiles took, and how many of them failed.
    pub(super) evaluations: usize,
    pub(super) failed_evaluations: usize,
}

/// Steps of the walk out from the optimum (doubling from one standard error: 2⁴⁰ of them is
/// past any bound) and bisections of the crossing (to 1/64 of the bracket: 1/64 of a standard
/// error where the profile is near quadratic, finer than the F threshold itself is known).
const PROFILE_WALK: usize = 40;
const PROFILE_BISECT: usize = 6;

/// The profile-likelihood interval of each parameter in `which` (indices into the free
/// parameters) at the optimum `x`: each end found by [`profile_end`], all ends in parallel.
/// `pinned` are held at their values throughout (the gating parameters, already profiled).
#[allow(clippy::too_many_arguments)]
fn profiles_at(
    f: &dyn Residuals,
    x: &[f64],
    which: &[usize],
    stderr: &[Option<f64>],
    pinned: &[usize],
    bounds: (&[f64], &[f64]),
    opts: &LmOptions,
    threshold: f64,
) -> Profiles {
    use rayon::prelude::*;
    let ends: Vec<(f64, bool, usize, usize)> = which
        .iter()
        .flat_map(|&j| [(j, -1.0), (j, 1.0)])
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|(j, dir)| {
            let (lo, hi) = (bounds.0[j], bounds.1[j]);
            let range = hi - lo;
            let step = match stderr.get(j).copied().flatten() {
                Some(se) if se.is_finite() && se > 0.0 => se,
                _ if x[j] != 0.0 => 1e-2 * x[j].abs(),
                _ if range.is_finite() => 1e-2 * range,
                _ => 1e-2,
            };
            profile_end(f, x, j, dir, step, pinned, bounds, opts, threshold)
        })
        .collect();
    let intervals = ends
        .chunks(2)
        .map(|e| ProfileInterval {
            lower: e[0].0,
            upper: e[1].0,
            flat_below: e[0].1,
            flat_above: e[1].1,
        })
        .collect();
    Profiles {
        intervals,
        evaluations: ends.iter().map(|e| e.2).sum(),
        failed_evaluations: ends.iter().map(|e| e.3).sum(),
    }
}

/// Profile intervals of `which` that carry the gating parameters' uncertainty: the union of
/// [`profiles_at`] from each point of `starts` (the optimum first, then every gating-scan
/// point whose cost is within `threshold`, each with its gating values pinned), all against the
/// one threshold. The profile over a gating parameter and the smooth ones together is the least
/// cost over both; at scan resolution that is the least over the accepted scan points, whose
/// sub-level sets are these intervals, so their union is its interval. Holding the gating
/// parameter at its best scan value instead gives intervals too narrow by the spread its own
/// uncertainty causes.
#[allow(clippy::too_many_arguments)]
pub(super) fn carried_profiles(
    f: &dyn Residuals,
    starts: &[Vec<f64>],
    which: &[usize],
    stderr: &[Option<f64>],
    pinned: &[usize],
    bounds: (&[f64], &[f64]),
    opts: &LmOptions,
    threshold: f64,
) -> Profiles {
    let mut out: Option<Profiles> = None;
    for x in starts {
        let p = profiles_at(f, x, which, stderr, pinned, bounds, opts, threshold);
        out = Some(match out {
            None => p,
            Some(mut acc) => {
                for (a, b) in acc.intervals.iter_mut().zip(&p.intervals) {
                    if b.lower < a.lower {
                        (a.lower, a.flat_below) = (b.lower, b.flat_below);
                    } else if b.lower == a.lower {
                        a.flat_below |= b.flat_below;
                    }
                    if b.upper > a.upper {
                        (a.upper, a.flat_above) = (b.upper, b.flat_above);
                    } else if b.upper == a.upper {
                        a.flat_above |= b.flat_above;
                    }
                }
                acc.evaluations += p.evaluations;
                acc.failed_evaluations += p.failed_evaluations;
                acc
            }
        });
    }
    out.unwrap_or(Profiles {
        intervals: Vec::new(),
        evaluations: 0,
        failed_evaluations: 0,
    })
}

/// One end of the profile interval of parameter `j`, walking from `x` in direction `dir` (±1):
/// pin it at x_j + dir·step·(1, 2, 4, …) with the other smooth parameters re-fitted (each fit
/// warm-started from the last point inside) until the cost exceeds `threshold`, then bisect the
/// crossing. Returns (end, flat, evaluations, failed evaluations): the end is the outer side of
/// the final bracket, so the resolution errs towards a wider interval, or the bound itself with
/// `flat` when the profile never leaves the threshold before reaching it. A re-fit that cannot
/// be evaluated counts as outside: the interval does not reach where the model fails.
#[allow(clippy::too_many_arguments)]
fn profile_end(
    f: &dyn Residuals,
    x: &[f64],
    j: usize,
    dir: f64,
    step: f64,
    pinned: &[usize],
    bounds: (&[f64], &[f64]),
    opts: &LmOptions,
    threshold: f64,
) -> (f64, bool, usize, usize) {
    let bound = if dir > 0.0 { bounds.1[j] } else { bounds.0[j] };
    let (mut evals, mut failed) = (0, 0);
    let mut at = |v: f64, from: &[f64]| -> Option<Vec<f64>> {
        let mut fixed: Vec<(usize, f64)> = pinned
            .iter()
            .map(|&k| (k, x[k]))
            .chain(std::iter::once((j, v)))
            .collect();
        fixed.sort_by_key(|p| p.0);
        match pinned_fit(f, from, fixed, bounds, opts) {
            Ok((full, r)) => {
                evals += r.evaluations;
                failed += r.failed_evaluations;
                (r.cost <= threshold).then_some(full)
            }
            Err(_) => {
                evals += 1;
                failed += 1;
                None
            }
        }
    };
    let (mut inside, mut from) = (x[j], x.to_vec());
    let mut outside = None;
    let mut h = step;
    for _ in 0..PROFILE_WALK {
        let v = x[j] + dir * h;
        let v = if (v - bound) * dir >= 0.0 { bound } else { v };
        match at(v, &from) {
            Some(full) => {
                (inside, from) = (v, full);
                if v == bound {
                    return (bound, true, evals, failed);
                }
                h *= 2.0;
            }
            None => {
                outside = Some(v);
                break;
            }
        }
    }
    // Never left the threshold over 2⁴⁰ steps towards an infinite bound: flat as far as it went.
    let Some(mut out) = outside else {
        return (inside, true, evals, failed);
    };
    for _ in 0..PROFILE_BISECT {
        let mid = 0.5 * (inside + out);
        match at(mid, &from) {
            Some(full) => (inside, from) = (mid, full),
            None => out = mid,
        }
    }
    (out, false, evals, failed)
}

/// The range of a profile whose cost stays at or below `threshold`, widened to the neighbouring
/// scan points so that the grid's resolution errs on the side of a wider interval.
pub(super) fn profile_interval(s: &[ProfilePoint], threshold: f64) -> Option<(f64, f64)> {
    let inside: Vec<usize> = (0..s.len()).filter(|&i| s[i].cost <= threshold).collect();
    let (a, b) = (*inside.first()?, *inside.last()?);
    Some((
        s[a.saturating_sub(1)].value,
        s[(b + 1).min(s.len() - 1)].value,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::lsq::EvalError;
    use crate::fit::solve::{solve, Solved};
    use crate::fit::uncertainty;

    /// r_i = b·(a·x_i + u) − y_i: only the product a·b is well determined when u is small against
    /// a·x, so a and b are strongly (negatively) correlated and their valley is curved.
    struct Confounded {
        x: Vec<f64>,
        u: f64,
        y: Vec<f64>,
    }

    impl Residuals for Confounded {
        fn len(&self) -> usize {
            self.x.len()
        }
        fn eval(&self, p: &[f64], out: &mut [f64]) -> std::result::Result<(), EvalError> {
            for ((o, x), y) in out.iter_mut().zip(&self.x).zip(&self.y) {
                *o = p[1] * (p[0] * x + self.u) - y;
            }
            Ok(())
        }
    }

    /// Ten points x = 1…2, u = 0.3, truth a = b = 1, noise 0.05·z with z ten standard normal
    /// draws (Python's `random.Random(67).gauss(0, 1)`, to 4 decimals). Over 1000 such seeds the
    /// linearised interval of `a` covers the truth 92.8 % of the time and the profile interval
    /// 94.8 % (computed outside this crate); seed 67 is one where only the profile does.
    fn problem() -> Confounded {
        let z = [
            1.5196, 0.7718, 1.0201, -0.1807, 0.9965, -0.3596, -1.6205, -1.553, 0.0816, 0.2728,
        ];
        let x: Vec<f64> = (0..10).map(|i| 1.0 + i as f64 / 9.0).collect();
        let y = x.iter().zip(z).map(|(x, z)| x + 0.3 + 0.05 * z).collect();
        Confounded { x, u: 0.3, y }
    }

    /// The closed-form profile of either parameter: with one pinned the model is linear in the
    /// other, so the least cost is a projection residual.
    fn closed_profile(c: &Confounded, j: usize, v: f64) -> f64 {
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
        let (basis, target): (Vec<f64>, Vec<f64>) = if j == 0 {
            // a pinned: y ≈ b·(a x + u).
            (c.x.iter().map(|x| v * x + c.u).collect(), c.y.clone())
        } else {
            // b pinned: y − b u ≈ a·(b x).
            (
                c.x.iter().map(|x| v * x).collect(),
                c.y.iter().map(|y| y - v * c.u).collect(),
            )
        };
        dot(&target, &target) - dot(&target, &basis).powi(2) / dot(&basis, &basis)
    }

    /// Where the closed-form profile crosses `level` between `inside` and `outside`.
    fn closed_crossing(c: &Confounded, j: usize, level: f64, inside: f64, outside: f64) -> f64 {
        let (mut i, mut o) = (inside, outside);
        for _ in 0..200 {
            let m = 0.5 * (i + o);
            if closed_profile(c, j, m) <= level {
                i = m
            } else {
                o = m
            }
        }
        i
    }

    /// Fits `c` from (0.8, 1.2) within a ∈ [0.01, `a_max`], b ∈ [0.01, 100], then profiles the
    /// parameters `which` at the F-test level of 10 data and 2 parameters.
    fn fit_and_profile(
        c: &Confounded,
        a_max: f64,
        which: &[usize],
    ) -> (Solved, uncertainty::Uncertainty, Profiles) {
        let (lower, upper) = (vec![0.01, 0.01], vec![a_max, 100.0]);
        let opts = LmOptions::default();
        let fit = solve(c, &[0.8, 1.2], &[], (&lower, &upper), &[], &opts, 0).unwrap();
        let unc = uncertainty::estimate(
            &["a", "b"],
            &fit.x,
            &lower,
            &upper,
            &fit.jacobian,
            &fit.residuals,
        );
        let threshold = f_threshold(fit.cost, 10, 2);
        let prof = profiles_at(
            c,
            &fit.x,
            which,
            &unc.stderr,
            &[],
            (&lower, &upper),
            &opts,
            threshold,
        );
        (fit, unc, prof)
    }

    #[test]
    fn profile_intervals_are_right_where_the_linearised_ones_mislead() {
        let c = problem();
        let (fit, unc, prof) = fit_and_profile(&c, 100.0, &[0, 1]);
        let corr = unc.correlation.as_ref().unwrap();
        assert_eq!(
            uncertainty::confounded(corr).len(),
            2,
            "r = {}",
            corr[(0, 1)]
        );
        // Independent: the closed-form minimum over a fine grid refined by golden section, the
        // same F-test level, and the closed-form crossings.
        let (mut a0, mut a1) = (0.1f64, 10.0f64);
        for _ in 0..200 {
            let (m1, m2) = (a0 + 0.382 * (a1 - a0), a0 + 0.618 * (a1 - a0));
            if closed_profile(&c, 0, m1) < closed_profile(&c, 0, m2) {
                a1 = m2
            } else {
                a0 = m1
            }
        }
        let a_hat = 0.5 * (a0 + a1);
        let s_min = closed_profile(&c, 0, a_hat);
        assert!((fit.x[0] - a_hat).abs() < 1e-6, "{} vs {a_hat}", fit.x[0]);
        let t = 2.306_004_135; // t₀.₉₇₅(8)
        let level = s_min * (1.0 + t * t / 8.0);
        let b_hat = fit.x[1];
        let expect = [
            (
                closed_crossing(&c, 0, level, a_hat, 0.01),
                closed_crossing(&c, 0, level, a_hat, 10.0),
            ),
            (
                closed_crossing(&c, 1, level, b_hat, 0.01),
                closed_crossing(&c, 1, level, b_hat, 10.0),
            ),
        ];
        for (j, (iv, (lo, hi))) in prof.intervals.iter().zip(expect).enumerate() {
            let se = unc.stderr[j].unwrap();
            assert!(!iv.flat_below && !iv.flat_above, "{j}: {iv:?}");
            // The bisection stops at 1/64 of a step of ≤ 2 se, on the outer side.
            for (got, want) in [(iv.lower, lo), (iv.upper, hi)] {
                assert!(
                    (got - want).abs() < 0.035 * se,
                    "{j}: {got} vs {want} (se {se})"
                );
            }
            // Truth a = b = 1 inside both profile intervals.
            assert!(iv.lower < 1.0 && 1.0 < iv.upper, "{j}: profile {iv:?}");
        }
        // ... but outside the symmetric linearised interval of a (b's, [0.96, 2.01], holds it).
        let (l0, l1) = unc.ci95[0].unwrap();
        assert!(l1 < 1.0, "linearised [{l0}, {l1}] holds the truth");
        // The valley is curved: the profile interval of a is lopsided, ≈ 0.21 below â and 0.44
        // above it, where the linearised one is ± 0.28.
        let iv = prof.intervals[0];
        assert!(iv.upper - a_hat > 1.8 * (a_hat - iv.lower), "{iv:?}");
    }

    #[test]
    fn a_profile_that_reaches_a_bound_is_flat_there() {
        let c = problem();
        // The profile of a crosses the threshold at ≈ 1.048 above â ≈ 0.609: a bound at 0.9
        // comes first.
        let (_, _, prof) = fit_and_profile(&c, 0.9, &[0]);
        let iv = prof.intervals[0];
        assert!(iv.flat_above && !iv.flat_below, "{iv:?}");
        assert_eq!(iv.upper, 0.9);
        assert!((0.35..0.45).contains(&iv.lower), "{iv:?}");
        assert!(prof.evaluations > 0 && prof.failed_evaluations == 0);
    }
}
