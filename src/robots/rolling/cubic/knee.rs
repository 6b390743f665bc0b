//! The knee c0 chosen by the data: the curvature-cost profile `S(c0)` over trial knees, its
//! golden-section refinement and the profile F-test interval (the parent module's docs say why
//! a profile and not a Wald interval or a bootstrap).
//!
//! Hand-written because no crate profiles the breakpoint of a constrained two-phase regression.

use statrs::distribution::{ContinuousCDF, FisherSnedecor};

use super::qp::{solve_split, Pt, Solved, C0};
use super::CubicFit;
use crate::error::{Error, Result};

/// f′ grid nodes of the QPs the knee profile evaluates (the final fit uses the caller's grid).
const PROFILE_GRID: usize = 24;

/// The curvature cost of the two-regime law `c` on every point: `Σ wᵢ (κᵢ − κ̂(Pᵢ))²` with
/// `κ̂(P) = 0` up to c0 and `f⁻¹(P)` above (1/m²). Where no increasing branch reaches `Pᵢ`, the
/// linearised distance `(Pᵢ − f(κᵢ))/max(f′(κᵢ), ε)` stands in for `κᵢ − f⁻¹(Pᵢ)`.
fn kappa_cost(pts: &[Pt], c: [f64; 4], kappa_max: f64, eps: f64) -> f64 {
    let law = CubicFit::from_coefficients(c, kappa_max);
    pts.iter()
        .map(|pt| {
            let k_hat = law.curvature(pt.p);
            let r = if k_hat.is_finite() {
                pt.k - k_hat
            } else {
                (pt.p - law.pressure(pt.k)) / law.slope(pt.k).max(eps)
            };
            pt.w * r * r
        })
        .sum()
}

/// A knee interval (Pa) and whether each end sits at a hard limit.
pub(super) type KneeInterval = (f64, f64, bool, bool);

/// Chooses the knee c0 by the data and profiles it (c0 free); see the module docs.
///
/// `S(c0)` is the curvature cost ([`kappa_cost`]) of the law whose c1…c3 are the pressure QP
/// fit at that c0 of the points above it. It is evaluated at every data pressure and halfway
/// between neighbours (where the set of points below changes), at the unconstrained QP's c0,
/// and on an even grid; the best candidate is refined by golden-section search between its
/// neighbours. The interval is the hull of `{c0 : S(c0) ≤ S_min·(1 + F₀.₉₅(1, n − 4)/(n − 4))}`,
/// each end refined by bisection between the candidates on either side of the threshold.
pub(super) fn profile_knee(
    pts: &[Pt],
    zero_min: f64,
    eps: f64,
    grid: usize,
    warnings: &mut Vec<String>,
) -> Result<(Solved, Option<KneeInterval>)> {
    let n = pts.len();
    let n_free = 4;
    let mut ps: Vec<f64> = pts.iter().map(|p| p.p).collect();
    ps.sort_by(f64::total_cmp);
    // No exact zero (`zero_min` = ∞): no floor.
    let floor = if zero_min.is_finite() {
        zero_min
    } else {
        f64::NEG_INFINITY
    };
    let n_zero_side = ps.iter().filter(|&&p| p <= floor).count();
    if n < n_zero_side + n_free + 1 {
        return Err(Error::Invalid(format!(
            "free-bending cubic: {} point(s) above the lowest straight reading (κ = 0 at \
             {zero_min} Pa), need at least {} for {n_free} free coefficients",
            n - n_zero_side,
            n_free + 1
        )));
    }
    // c0 must leave at least n_free points strictly above it (c1…c3 free at fixed c0, plus one).
    let hi_limit = ps[n - n_free];
    let below_of = |v: f64| -> Vec<bool> { pts.iter().map(|p| p.p <= v).collect() };
    // Profile evaluations use a coarse f′ grid: the cutting-plane refinement keeps f′ ≥ ε exact
    // whatever the grid, and a small QP is about four times faster. The final fit uses `grid`.
    let eval_on = |v: f64, grid: usize| -> Option<(f64, Solved)> {
        if v >= hi_limit || v < floor {
            return None;
        }
        let sol = solve_split(pts, &below_of(v), C0::Fixed(v), eps, grid).ok()?;
        Some((kappa_cost(pts, sol.c, sol.sc.kappa_scale, eps), sol))
    };
    let eval = |v: f64| eval_on(v, grid.min(PROFILE_GRID));

    // The unconstrained fit (no point below the knee) when the data allow it.
    let free_c0 = if zero_min == f64::INFINITY {
        let none = vec![false; n];
        solve_split(pts, &none, C0::Free, eps, grid)
            .ok()
            .map(|s| s.c[0])
            .filter(|&c0| c0 <= ps[0])
    } else {
        None
    };
    let span = (ps[n - 1] - ps[0]).max(1.0);
    let lo_limit = if zero_min.is_finite() {
        zero_min
    } else {
        free_c0.unwrap_or(ps[0]).min(ps[0]) - 0.5 * span
    };
    let mut cands: Vec<f64> = Vec::new();
    for w in ps.windows(2) {
        cands.push(w[0]);
        cands.push(0.5 * (w[0] + w[1]));
    }
    cands.extend(free_c0);
    let steps = 64;
    cands.extend((0..=steps).map(|i| lo_limit + (hi_limit - lo_limit) * i as f64 / steps as f64));
    cands.retain(|&v| v >= lo_limit && v < hi_limit);
    cands.sort_by(f64::total_cmp);
    cands.dedup();
    let costs: Vec<f64> = cands
        .iter()
        .map(|&v| eval(v).map_or(f64::INFINITY, |e| e.0))
        .collect();
    let Some(ib) = (0..cands.len())
        .filter(|&i| costs[i].is_finite())
        .min_by(|&a, &b| costs[a].total_cmp(&costs[b]))
    else {
        return Err(Error::Invalid(
            "free-bending cubic: no knee pressure between the data gives a solvable fit".into(),
        ));
    };
    // Golden-section refinement between the best candidate's neighbours.
    let (mut a, mut b) = (
        cands[ib.saturating_sub(1)],
        cands[(ib + 1).min(cands.len() - 1)],
    );
    let s_of = |v: f64| eval(v).map_or(f64::INFINITY, |e| e.0);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let (mut best_v, mut best_s) = (cands[ib], costs[ib]);
    for _ in 0..40 {
        let (x1, x2) = (b - phi * (b - a), a + phi * (b - a));
        let (s1, s2) = (s_of(x1), s_of(x2));
        for (x, sx) in [(x1, s1), (x2, s2)] {
            if sx < best_s {
                (best_v, best_s) = (x, sx);
            }
        }
        if s1 < s2 {
            b = x2;
        } else {
            a = x1;
        }
    }
    let Some((s_min, sol)) = eval_on(best_v, grid) else {
        return Err(Error::Invalid(
            "free-bending cubic: the best knee pressure gives no solvable fit".into(),
        ));
    };

    // `fit_cubic` finishes (polishes) the chosen fit once; the profile needs only its cost.
    let dof = n as f64 - n_free as f64;
    let f95 = FisherSnedecor::new(1.0, dof)
        .ok()
        .map(|f| f.inverse_cdf(0.95))
        .filter(|f| f.is_finite() && dof >= 1.0);
    let Some(f95) = f95 else {
        warnings.push(format!(
            "no knee interval: {n} points leave no degrees of freedom"
        ));
        return Ok((sol, None));
    };
    let threshold = s_min * (1.0 + f95 / dof);
    let c0 = sol.c[0];
    // Merge the refined optimum into the scan, then take the outermost candidates inside.
    let mut scan: Vec<(f64, f64)> = cands.iter().copied().zip(costs).collect();
    scan.push((c0, s_min));
    scan.sort_by(|x, y| x.0.total_cmp(&y.0));
    let inside: Vec<usize> = (0..scan.len())
        .filter(|&i| scan[i].1 <= threshold)
        .collect();
    let (first, last) = (inside[0], inside[inside.len() - 1]);
    let refine = |out: f64, mut inn: f64| {
        let mut out = out;
        for _ in 0..40 {
            let mid = 0.5 * (out + inn);
            if s_of(mid) <= threshold {
                inn = mid;
            } else {
                out = mid;
            }
        }
        inn
    };
    let (lower, lower_limit) = if first == 0 {
        (scan[0].0, true)
    } else {
        (refine(scan[first - 1].0, scan[first].0), false)
    };
    let (upper, upper_limit) = if last == scan.len() - 1 {
        (scan[last].0, true)
    } else {
        (refine(scan[last + 1].0, scan[last].0), false)
    };
    if lower_limit && !zero_min.is_finite() {
        warnings.push(format!(
            "the knee's profile is still under its threshold at the lowest c0 tried ({:.6e} Pa)",
            lower
        ));
    }
    Ok((
        sol,
        Some((lower.min(c0), upper.max(c0), lower_limit, upper_limit)),
    ))
}
