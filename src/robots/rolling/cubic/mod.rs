//! The two-regime free-bending law of a soft bending actuator (docs/models.md §3): flat up to a
//! knee, a monotone cubic above it.
//!
//! # Formulation
//! Free bending is flat below a threshold pressure (the "knee", c0) and above it follows
//! `P = f(κ) = c0 + c1·κ + c2·κ² + c3·κ³`. The rolling model needs `κ = f⁻¹(P)`, so `f` must be
//! strictly increasing on the data range. For a given knee the cubic is a constrained linear
//! least-squares problem on the points above it (`P > c0`)
//!
//! ```text
//! minimise  Σ wᵢ (f(κᵢ) − Pᵢ)²                      over c1…c3 (and c0 when no point is below)
//! subject to f′(κ) = c1 + 2c2·κ + 3c3·κ² ≥ ε        for κ on a grid of [0, κmax]
//! ```
//!
//! a convex QP solved with clarabel (`½xᵀPx + qᵀx`, `Ax + s = b`, `s ≥ 0`). Points at or below
//! the knee (`P ≤ c0`) say only that the actuator had not yet bent: real sensors never read
//! exactly κ = 0 there, the curvature creeps up (0.01–1 1/m), and fitting those readings as cubic
//! residuals drags c0 far below the real threshold and makes the cubic miss the curve above it.
//!
//! # The knee from the data
//! With c0 free, c0 is chosen by profiling. For each trial c0 the QP above gives c1…c3; the
//! profile `S(c0) = Σ wᵢ (κᵢ − κ̂(Pᵢ))²` is the curvature misfit of the whole two-regime law on
//! every point, `κ̂(P) = 0` up to c0 and `f⁻¹(P)` above. Curvature is the common metric of both
//! regimes: a pressure residual cannot price a point declared "not yet bent" (in pressure it has
//! none, or one the cubic makes as small as it likes by starting flat, which is what a first
//! version of this fit, profiling the pressure cost `max(P, c0) − f(κ)`, did: on noisy data it put
//! points bent to 12 1/m below a knee at 77 kPa). `S` is evaluated at every data pressure and
//! halfway between neighbours (the set below the knee changes only there), on an even grid and at
//! the unconstrained fit's c0, then refined by golden-section search; c0 is never below the
//! lowest exact-zero reading (the actuator was seen straight there, typically unpressurised).
//! Exact zeros above the knee are not a bound but residuals like any other: pressure noise puts
//! some straight readings above the true knee, and a floor at the highest of them biased the
//! knee upwards (synthetic rolling data, truth 41 kPa: 42.4 [42.4, 43.3] kPa with that floor,
//! 42.2 [41.0, 43.3] kPa without). The interval is the hull of
//! `{c0 : S(c0) ≤ S_min·(1 + F₀.₉₅(1, n − 4)/(n − 4))}`, the profile F-test of a continuous
//! two-phase regression (Seber & Wild, *Nonlinear Regression*, 1989, ch. 9), each end refined by
//! bisection. A profile and not a Wald interval: `S` has a kink wherever a point crosses the knee,
//! so its curvature at the minimum describes one piece only; and no bootstrap, which would refit
//! hundreds of profiles for an interval the profile gives directly. Measured: over 200 noisy
//! copies of the paper's curve the interval covers the true c0 in 88 % (the curvature cost is a
//! likelihood only approximately); on creeping synthetic data the knee is within 10 % of the
//! truth. A fixed c0 imposes the knee instead.
//!
//! # Rest curvature
//! c0 may be negative: an actuator curved unpressurised has `f(κ_rest) = 0` with
//! `κ_rest = f⁻¹(0) > 0` ([`CubicFit::kappa_rest`]). No point lies below such a c0, so no knee is
//! reported, and `f⁻¹(P) ≥ κ_rest` for every P ≥ 0.
//!
//! # Choices
//! - **Units.** Inputs and coefficients are SI (Pa, 1/m; Pa, Pa·m, Pa·m², Pa·m³). The paper reports
//!   MPa and 1/mm: [`crate::robots::rolling::model::bending::paper_to_si`] / [`si_to_paper`] convert.
//! - **Conditioning.** κ, κ², κ³ span orders of magnitude in any unit system, so the QP works in
//!   `u = κ/κmax ∈ [0, 1]`, pressures divided by their largest magnitude, and each design column
//!   scaled to unit weighted norm. Constraint rows are normalised to unit length so slacks compare.
//! - **Exact zeros.** A fitted c0 never goes below the lowest pressure read at κ = 0 (see
//!   above). A fixed c0 below the highest such pressure is the caller's decision: it is kept and
//!   flagged in `warnings`, since the law then predicts bending where the actuator read straight.
//! - **Speed.** When the unconstrained least-squares cubic already has `f′ ≥ ε` (checked exactly)
//!   it is the QP's solution; the profile's QPs use a coarse f′ grid (the cutting planes below keep
//!   the constraint exact whatever the grid).
//! - **Exact monotonicity.** A grid cannot see between its nodes, but `f′` is a quadratic, so its
//!   minimum on `[0, κmax]` is known in closed form ([`slope_minimum`]). After each solve the
//!   exact minimiser is added as one more constraint node while it dips below ε (a cutting-plane
//!   refinement, a few rounds at most); the final minimum is reported in [`CubicFit::min_slope`].
//! - **Polish.** An interior-point solution sits a hair inside its active constraints; the final
//!   coefficients solve the equality-constrained problem on the detected active set exactly (KKT
//!   system), kept only if feasible and no worse than clarabel's.
//! - **Uncertainty.** Linearisation about the final active set (with c0 profiled, of the cubic
//!   with c0 free on the points above the knee): with the active constraints (rows `a` at the
//!   exact minimiser of `f′`, by the envelope theorem) taken as equalities, `Cov = σ²·Z(ZᵀXᵀWXZ)⁻¹Zᵀ` with `Z` a basis of their null space and
//!   `σ² = Σwᵢrᵢ²/(n − p + rank a)`. Weights are relative (σ is estimated from the residuals, as
//!   scipy's `absolute_sigma=False`). When a constraint is active the intervals are conditional
//!   on it, and a coefficient the constraints pin has no interval. Intervals use Student's t.
//!
//! # Why hand-written
//! No crate offers shape-constrained polynomial regression with a covariance; the pieces are a
//! small QP (clarabel) and 4 × 4 linear algebra (nalgebra). The inverse is a scalar root find
//! (Newton safeguarded by bisection, as `rtsafe` in Numerical Recipes §9.4).

//!
//! # Layout
//! This file holds the options, the result and [`fit_cubic`], which puts the pieces together:
//! `qp` the scaled QP with its cutting planes and polish, `knee` the profile over c0, and
//! `uncertainty` the covariance on the active set's null space.

mod knee;
mod qp;
mod uncertainty;

use nalgebra::DMatrix;

use crate::error::{Error, Result};
use crate::robots::rolling::model::bending::{
    interior_vertex, si_to_paper, slope_minimum, BendingLaw,
};

use knee::profile_knee;
use qp::{build_scaled, finish, slope_at, solve_split, Pt, C0};
use uncertainty::uncertainty;

/// Options of [`fit_cubic`].
#[derive(Debug, Clone, PartialEq)]
pub struct CubicOptions {
    /// Threshold pressure c0 held fixed (Pa); `None` fits it (never below the lowest pressure
    /// read at κ = 0).
    pub c0: Option<f64>,
    /// Smallest allowed slope ε of `f` on the data range (Pa·m, i.e. Pa per 1/m); must be > 0.
    pub min_slope: f64,
    /// Relative weights, one per input point (with c0 fixed, those of the points below it are
    /// ignored; a profiled knee weights every point); `None` = all 1.
    pub weights: Option<Vec<f64>>,
    /// Number of grid nodes on `[0, κmax]` where `f′ ≥ ε` is imposed (≥ 2).
    pub grid: usize,
}

impl Default for CubicOptions {
    /// c0 fitted, ε = 1 Pa·m (1e-6 MPa·mm), unit weights, 200 grid nodes.
    fn default() -> Self {
        Self {
            c0: None,
            min_slope: 1.0,
            weights: None,
            grid: 200,
        }
    }
}

/// The knee of the two-regime law: the threshold pressure c0 below which the actuator has not
/// yet bent, with the points the fit put there.
#[derive(Debug, Clone, PartialEq)]
pub struct Knee {
    /// Knee pressure (Pa): c0, where the cubic leaves κ = 0.
    pub pressure: f64,
    /// 95 % profile interval of the knee (Pa), `None` when c0 is fixed; an end where the profile
    /// was still under its threshold at a hard limit is flagged in [`Knee::ci95_at_limit`].
    pub ci95: Option<(f64, f64)>,
    /// Points at or below the knee (exact zeros and creep readings).
    pub points_below: usize,
    /// Largest curvature among them (1/m): the creep the fit accepted as "not yet bent".
    pub creep_max: f64,
    /// How the knee was found (`"curvature-cost profile over c0"` or `"fixed c0"`).
    pub method: &'static str,
    /// Whether each end of [`Knee::ci95`] is a hard limit the profile was still under there
    /// (lower: the lowest exact-zero reading, below which c0 may not go, or the end of the scan;
    /// upper: the last split
    /// that leaves enough points for the cubic) rather than a threshold crossing.
    pub ci95_at_limit: (bool, bool),
}

/// Result of [`fit_cubic`]; all numbers SI.
#[derive(Debug, Clone, PartialEq)]
pub struct CubicFit {
    /// Coefficients c0…c3 in Pa, Pa·m, Pa·m², Pa·m³.
    pub c: [f64; 4],
    /// Standard errors; `None` for a fixed c0, a coefficient pinned by an active constraint, or
    /// when the covariance cannot be computed (too few points, singular). With c0 profiled they
    /// are the linearised ones of the cubic with c0 free on the points above the knee.
    pub stderr: [Option<f64>; 4],
    /// 95 % intervals: `c ± t₀.₉₇₅·stderr` for c1…c3 (conditional on the active set and on which
    /// points lie below the knee); for a profiled c0 the knee's profile interval [`Knee::ci95`].
    pub ci95: [Option<(f64, f64)>; 4],
    /// Covariance of the coefficients (rows and columns of a fixed c0 are 0), when computable.
    pub covariance: Option<[[f64; 4]; 4]>,
    /// The knee, when at least one point lies at or below c0; `None` when the law starts bending
    /// below every measured pressure (no flat part: a rest curvature, or no data that low).
    pub knee: Option<Knee>,
    /// Rest curvature `f⁻¹(0)` (1/m) when c0 < 0: the actuator is curved unpressurised.
    pub kappa_rest: Option<f64>,
    /// Per input point, in input order: `true` when it lies at or below the knee.
    pub below: Vec<bool>,
    /// Number of points above the knee (the cubic's residuals).
    pub n_used: usize,
    /// Largest curvature in the data (1/m): `f` is guaranteed increasing on `[0, kappa_max]`.
    pub kappa_max: f64,
    /// Exact minimum of `f′` on `[0, kappa_max]`: (κ where it occurs in 1/m, `f′` there in Pa·m).
    pub min_slope: (f64, f64),
    /// Number of constraints active at the solution, counted exactly: `f′ = ε` at each point where
    /// `f′` attains its minimum.
    pub active_constraints: usize,
    /// What each active constraint is, e.g. `"f′ = ε at κ = 2.1e1 1/m"`.
    pub active_set: Vec<String>,
    /// Root-mean-square residual `Pᵢ − f(κᵢ)` over the points above the knee, unweighted (Pa).
    pub rmse: f64,
    /// Everything the fit cannot vouch for (active constraints, correlations, contradictions).
    pub warnings: Vec<String>,
}

impl CubicFit {
    /// The law with coefficients `c` (SI) and no fit behind it: no intervals, no data, `f`
    /// inverted on its increasing branch from κ = 0 (`kappa_max` bounds the first bracket).
    pub fn from_coefficients(c: [f64; 4], kappa_max: f64) -> Self {
        let mut law = CubicFit {
            c,
            stderr: [None; 4],
            ci95: [None; 4],
            covariance: None,
            knee: None,
            kappa_rest: None,
            below: Vec::new(),
            n_used: 0,
            kappa_max,
            min_slope: slope_minimum(&c, kappa_max),
            active_constraints: 0,
            active_set: Vec::new(),
            rmse: 0.0,
            warnings: Vec::new(),
        };
        if c[0] < 0.0 {
            law.kappa_rest = Some(law.curvature(0.0));
        }
        law
    }

    /// The coefficients in the paper's units (MPa, MPa·mm, MPa·mm², MPa·mm³).
    pub fn paper_units(&self) -> [f64; 4] {
        si_to_paper(self.c)
    }

    /// The law itself, for evaluation: `f(κ)`, `f′(κ)` and `f⁻¹(P)`.
    pub fn law(&self) -> BendingLaw {
        BendingLaw::new(self.c, self.kappa_max)
    }

    /// The cubic `f(κ)` in Pa for κ in 1/m ([`BendingLaw::pressure`]).
    pub fn pressure(&self, kappa: f64) -> f64 {
        self.law().pressure(kappa)
    }

    /// The slope `f′(κ)` in Pa·m ([`BendingLaw::slope`]).
    pub fn slope(&self, kappa: f64) -> f64 {
        self.law().slope(kappa)
    }

    /// The free-bending curvature `f⁻¹(P)` in 1/m for a pressure in Pa ([`BendingLaw::curvature`]).
    pub fn curvature(&self, p: f64) -> f64 {
        self.law().curvature(p)
    }

    /// The end of the increasing branch (1/m) ([`BendingLaw::monotone_limit`]).
    pub fn monotone_limit(&self) -> f64 {
        self.law().monotone_limit()
    }
}

/// Fits the two-regime free-bending law to `(pressure [Pa], curvature [1/m])` points: flat
/// (not yet bent) up to the knee c0, the monotone cubic above it.
///
/// With c0 free the knee is chosen by the data and gets a profile interval (the module docs say
/// how); with c0 fixed the points at `P ≤ c0` are below it.
///
/// # Errors
/// [`Error::Invalid`] when the slices differ in length, a value (or weight, ε, fixed c0) is not
/// finite, a curvature is negative, a weight is not positive, ε ≤ 0, `grid < 2`, fewer than
/// (free coefficients + 1) points lie above the knee (above the lowest exact zero when c0 is
/// free) or fewer distinct curvatures than free coefficients, or clarabel does not reach
/// `Solved` (the status is in the message).
pub fn fit_cubic(pressure: &[f64], curvature: &[f64], opts: &CubicOptions) -> Result<CubicFit> {
    let weights = check_inputs(pressure, curvature, opts)?;
    let eps = opts.min_slope;
    let pts: Vec<Pt> = pressure
        .iter()
        .zip(curvature)
        .zip(&weights)
        .map(|((&p, &k), &w)| Pt { k, p, w })
        .collect();
    let n_free = if opts.c0.is_some() { 3 } else { 4 };
    let mut distinct: Vec<f64> = pts.iter().map(|p| p.k).filter(|&k| k > 0.0).collect();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup();
    if distinct.len() < n_free {
        return Err(Error::Invalid(format!(
            "free-bending cubic: only {} distinct curvature(s) above zero, need {n_free}",
            distinct.len()
        )));
    }
    // The pressures at which the actuator read exactly straight: a fitted c0 stays above the
    // lowest (the profile's floor), and a fixed c0 below the highest is flagged.
    let zeros = pts.iter().filter(|p| p.k == 0.0).map(|p| p.p);
    let zero_min = zeros.clone().fold(f64::INFINITY, f64::min);
    let zero_max = zeros.fold(f64::NEG_INFINITY, f64::max);

    let mut warnings = Vec::new();
    let (mut solved, knee_ci) = match opts.c0 {
        Some(v) => {
            let below: Vec<bool> = pts.iter().map(|p| p.p <= v).collect();
            let n_above = pts
                .iter()
                .zip(&below)
                .filter(|(p, b)| !**b && p.k > 0.0)
                .count();
            if n_above < n_free + 1 {
                return Err(Error::Invalid(format!(
                    "free-bending cubic: {n_above} point(s) with κ > 0 above the fixed c0 = {v} Pa, \
                     need at least {} for {n_free} free coefficients",
                    n_free + 1
                )));
            }
            if zero_max > v {
                warnings.push(format!(
                    "fixed c0 = {v:.6e} Pa is below the highest straight reading (κ = 0 at \
                     {zero_max:.6e} Pa): the model \
                     predicts bending where the actuator was straight"
                ));
            }
            (
                solve_split(&pts, &below, C0::Fixed(v), eps, opts.grid)?,
                None,
            )
        }
        None => profile_knee(&pts, zero_min, eps, opts.grid, &mut warnings)?,
    };
    let active = finish(&mut solved, eps);
    let kappa_max = solved.sc.kappa_scale;
    let slope_scale = eps.max(solved.sc.p_scale / kappa_max);
    let (c, min_slope) = (solved.c, solved.min_slope);
    if min_slope.1 < eps - 1e-6 * slope_scale {
        warnings.push(format!(
            "f′ falls to {:.6e} Pa·m at κ = {:.6e} 1/m, below ε = {eps:.6e} Pa·m",
            min_slope.1, min_slope.0
        ));
    }
    if !active.is_empty() {
        let names: Vec<&str> = active.iter().map(|a| a.2.as_str()).collect();
        warnings.push(format!(
            "active constraint(s): {}; standard errors and intervals are conditional on them",
            names.join(", ")
        ));
    }
    let (active_rows, active_set): (Vec<Vec<f64>>, Vec<String>) =
        active.into_iter().map(|a| (a.0, a.2)).unzip();
    let residuals = solved.residuals();
    let n_used = residuals.len();
    let rmse = (residuals.iter().map(|r| r * r).sum::<f64>() / n_used as f64).sqrt();
    let wss = solved.cost();
    let unc = if opts.c0.is_some() {
        uncertainty(&solved.sc, &solved.h, &active_rows, wss, &mut warnings)
    } else {
        // The profiled c0 is held in the final QP, but it is an estimate: the covariance is the
        // one with c0 free at the same points, or c1…c3 would seem as sure as with c0 known.
        let full = build_scaled(&solved.used, vec![0, 1, 2, 3], 0.0);
        let h_full = full.x.transpose() * DMatrix::from_diagonal(&full.w) * &full.x;
        let kappa_active = match interior_vertex(&c, kappa_max) {
            Some(v) => vec![v],
            None => vec![0.0, kappa_max],
        };
        let rows_full: Vec<Vec<f64>> = kappa_active
            .into_iter()
            .filter(|&k| slope_at(&c, k) <= eps + 1e-6 * slope_scale)
            .map(|k| full.slope_row(k, eps).0)
            .collect();
        uncertainty(&full, &h_full, &rows_full, wss, &mut warnings)
    };
    let mut ci95 = unc.ci95(&c);

    let below = solved.below.clone();
    let points_below = below.iter().filter(|b| **b).count();
    if let Some(k) = knee_ci {
        // c0 is the profiled knee: its interval is the profile's, not a Wald one.
        ci95[0] = Some((k.0, k.1));
    }
    let knee = (points_below > 0).then(|| Knee {
        pressure: c[0],
        ci95: knee_ci.map(|k| (k.0, k.1)),
        ci95_at_limit: knee_ci.map_or((false, false), |k| (k.2, k.3)),
        points_below,
        creep_max: pts
            .iter()
            .zip(&below)
            .filter(|(_, b)| **b)
            .map(|(p, _)| p.k)
            .fold(0.0, f64::max),
        method: if opts.c0.is_some() {
            "fixed c0"
        } else {
            "curvature-cost profile over c0"
        },
    });
    let mut fit = CubicFit {
        c,
        stderr: unc.stderr,
        ci95,
        covariance: unc.covariance,
        knee,
        kappa_rest: None,
        below,
        n_used,
        kappa_max,
        min_slope,
        active_constraints: active_rows.len(),
        active_set,
        rmse,
        warnings,
    };
    if c[0] < 0.0 {
        fit.kappa_rest = Some(fit.curvature(0.0));
    }
    Ok(fit)
}

/// Checks the inputs; returns the weights (all 1 when none are given).
fn check_inputs(pressure: &[f64], curvature: &[f64], opts: &CubicOptions) -> Result<Vec<f64>> {
    if pressure.len() != curvature.len() {
        return Err(Error::Invalid(format!(
            "free-bending cubic: {} pressures but {} curvatures",
            pressure.len(),
            curvature.len()
        )));
    }
    for (i, (&p, &k)) in pressure.iter().zip(curvature).enumerate() {
        if !p.is_finite() || !k.is_finite() {
            return Err(Error::Invalid(format!(
                "free-bending cubic: point {i} is not finite (P = {p} Pa, κ = {k} 1/m)"
            )));
        }
        if k < 0.0 {
            return Err(Error::Invalid(format!(
                "free-bending cubic: point {i} has negative curvature κ = {k} 1/m"
            )));
        }
    }
    if !(opts.min_slope.is_finite() && opts.min_slope > 0.0) {
        return Err(Error::Invalid(format!(
            "free-bending cubic: min_slope ε = {} Pa·m must be finite and > 0",
            opts.min_slope
        )));
    }
    if opts.grid < 2 {
        return Err(Error::Invalid(format!(
            "free-bending cubic: grid = {} nodes, need at least 2",
            opts.grid
        )));
    }
    if let Some(c0) = opts.c0 {
        if !c0.is_finite() {
            return Err(Error::Invalid(format!(
                "free-bending cubic: fixed c0 = {c0} Pa is not finite"
            )));
        }
    }
    match &opts.weights {
        None => Ok(vec![1.0; pressure.len()]),
        Some(w) => {
            if w.len() != pressure.len() {
                return Err(Error::Invalid(format!(
                    "free-bending cubic: {} weights for {} points",
                    w.len(),
                    pressure.len()
                )));
            }
            if let Some((i, v)) = w
                .iter()
                .enumerate()
                .find(|(_, v)| !(v.is_finite() && **v > 0.0))
            {
                return Err(Error::Invalid(format!(
                    "free-bending cubic: weight {i} = {v} must be finite and > 0"
                )));
            }
            Ok(w.clone())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robots::rolling::model::bending::paper_cubic;
    use rand::rngs::StdRng;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    use std::path::PathBuf;

    /// Horner evaluation of a cubic, independent of `CubicFit`.
    fn eval(c: &[f64; 4], k: f64) -> f64 {
        c[0] + c[1] * k + c[2] * k * k + c[3] * k * k * k
    }

    /// The paper's cubic sampled at 40 curvatures on (0, 60] 1/m plus three knee points below c0.
    fn paper_samples(noise: Option<&mut StdRng>) -> (Vec<f64>, Vec<f64>) {
        let c = paper_cubic();
        let mut p = vec![0.0, 15e3, 30e3];
        let mut k = vec![0.0, 0.0, 0.0];
        let normal = Normal::new(0.0, 2e3).unwrap();
        let mut rng = noise;
        for i in 1..=40 {
            let kappa = 60.0 * i as f64 / 40.0;
            let e = rng.as_deref_mut().map_or(0.0, |r| normal.sample(r));
            k.push(kappa);
            p.push(eval(&c, kappa) + e);
        }
        (p, k)
    }

    #[test]
    fn paper_cubic_in_si() {
        let c = paper_cubic();
        // f(0.06 1/mm) in MPa from the paper's numbers, against the SI cubic at 60 1/m in Pa.
        let k_mm: f64 = 0.06;
        let p_mpa = 0.041 + 3.374 * k_mm - 70.241 * k_mm.powi(2) + 1359.551 * k_mm.powi(3);
        assert!((eval(&c, 60.0) / 1e6 - p_mpa).abs() < 1e-12);
        let back = si_to_paper(c);
        for (a, b) in back.iter().zip([0.041, 3.374, -70.241, 1359.551]) {
            assert!((a - b).abs() <= 1e-12 * b.abs());
        }
    }

    #[test]
    fn noise_free_recovery() {
        let (p, k) = paper_samples(None);
        let truth = paper_cubic();
        for c0 in [Some(truth[0]), None] {
            let fit = fit_cubic(
                &p,
                &k,
                &CubicOptions {
                    c0,
                    ..CubicOptions::default()
                },
            )
            .unwrap();
            for (j, (got, want)) in fit.c.iter().zip(truth).enumerate() {
                let rel = (got - want).abs() / want.abs();
                assert!(rel < 1e-6, "c0 {c0:?}: c{j} = {got} vs {want} ({rel:e})");
            }
            assert_eq!(fit.active_constraints, 0);
            let knee = fit.knee.as_ref().unwrap();
            assert_eq!(knee.points_below, 3);
            assert_eq!(knee.creep_max, 0.0);
            assert_eq!(fit.n_used, 40);
            assert!((knee.pressure - truth[0]).abs() < 1e-6 * truth[0]);
            assert!(fit.rmse < 1e-3, "rmse {}", fit.rmse);
        }
    }

    #[test]
    fn paper_min_slope() {
        let (p, k) = paper_samples(None);
        let fit = fit_cubic(&p, &k, &CubicOptions::default()).unwrap();
        // docs/models.md §3: 2.164 MPa·mm at κ = 0.0172 1/mm (rounded there).
        let (kappa, slope) = fit.min_slope;
        assert!((kappa / 1e3 - 0.0172).abs() < 5e-5, "κ at min {kappa}");
        assert!((slope / 1e3 - 2.164).abs() < 5e-4, "min slope {slope}");
    }

    /// Coverage of the 95 % intervals over many noisy data sets (σ = 2 kPa): one seed alone
    /// would pass or fail by luck, 200 seeds measure the coverage to about ±1.5 %.
    #[test]
    fn noisy_recovery_within_intervals() {
        let truth = paper_cubic();
        for c0 in [Some(truth[0]), None] {
            let mut inside = [0usize; 4];
            let runs = 200;
            for seed in 0..runs {
                let mut rng = StdRng::seed_from_u64(seed);
                let (p, k) = paper_samples(Some(&mut rng));
                let opts = CubicOptions {
                    c0,
                    ..CubicOptions::default()
                };
                let fit = fit_cubic(&p, &k, &opts).unwrap();
                // The paper's curve is monotone with room to spare: no f′ = ε constraint binds.
                assert!(
                    fit.active_set.is_empty(),
                    "seed {seed}: {:?}",
                    fit.active_set
                );
                for j in 0..4 {
                    // With c0 free its interval is the knee's profile interval, which does not
                    // condition on which points lie below the knee.
                    let ci = match (c0, j) {
                        (Some(_), 0) => {
                            assert!(fit.ci95[0].is_none() && fit.c[0] == truth[0]);
                            continue;
                        }
                        (None, 0) => fit.knee.as_ref().and_then(|k| k.ci95),
                        _ => fit.ci95[j],
                    };
                    match ci {
                        Some((lo, hi)) => {
                            if lo <= truth[j] && truth[j] <= hi {
                                inside[j] += 1;
                            }
                        }
                        None => panic!("seed {seed}: no interval for c{j}"),
                    }
                }
            }
            let first = if c0.is_some() { 1 } else { 0 };
            for (j, &n) in inside.iter().enumerate().skip(first) {
                let cover = n as f64 / runs as f64;
                // The knee's profile interval covers 88 % here (measured): the F threshold
                // treats the curvature cost as a likelihood, which it is only approximately.
                let least = if j == 0 { 0.85 } else { 0.90 };
                assert!(
                    (least..=0.99).contains(&cover),
                    "c0 {c0:?}: c{j} coverage {cover}"
                );
            }
        }
    }

    /// Single-seed check of the stated test: every coefficient inside its own interval.
    #[test]
    fn noisy_seed_inside_intervals() {
        let truth = paper_cubic();
        let mut rng = StdRng::seed_from_u64(2015);
        let (p, k) = paper_samples(Some(&mut rng));
        for c0 in [Some(truth[0]), None] {
            let fit = fit_cubic(
                &p,
                &k,
                &CubicOptions {
                    c0,
                    ..CubicOptions::default()
                },
            )
            .unwrap();
            let first = usize::from(c0.is_some());
            for (j, (ci, want)) in fit.ci95.iter().zip(truth).enumerate().skip(first) {
                let (lo, hi) = ci.unwrap();
                assert!(lo <= want && want <= hi, "c{j}: {want} not in [{lo}, {hi}]");
            }
            // σ = 2 kPa noise: the residual RMS estimates it (38–36 dof).
            assert!((1.4e3..2.6e3).contains(&fit.rmse), "rmse {}", fit.rmse);
        }
    }

    /// An S-curve whose own least-squares cubic has f′ < 0 in the middle: P = P0·(2.5u − 6u² +
    /// 4u³), u = κ/40 1/m, f′ = (P0/40)·(2.5 − 12u + 12u²), min −P0/80 at u = ½, f(1) = P0/2.
    fn s_curve() -> (Vec<f64>, Vec<f64>) {
        let p0 = 50e3;
        let mut p = vec![0.0];
        let mut k = vec![0.0];
        for i in 1..=30 {
            let u = i as f64 / 30.0;
            k.push(40.0 * u);
            p.push(p0 * (2.5 * u - 6.0 * u * u + 4.0 * u * u * u));
        }
        (p, k)
    }

    #[test]
    fn monotonicity_constraint_binds() {
        let (p, k) = s_curve();
        let eps = 100.0;
        let opts = CubicOptions {
            c0: Some(0.0),
            min_slope: eps,
            ..CubicOptions::default()
        };
        let fit = fit_cubic(&p, &k, &opts).unwrap();
        assert_eq!(fit.active_constraints, 1);
        assert!(fit.warnings.iter().any(|w| w.contains("active constraint")));
        // f′ ≥ ε on the range (exactly, and on a dense independent scan), = ε at the minimum.
        assert!(fit.min_slope.1 >= eps * (1.0 - 1e-6), "{:?}", fit.min_slope);
        assert!(fit.min_slope.1 <= eps * (1.0 + 1e-4), "{:?}", fit.min_slope);
        for i in 0..=10_000 {
            let kappa = 40.0 * i as f64 / 10_000.0;
            assert!(
                fit.slope(kappa) >= eps * (1.0 - 1e-6),
                "f′({kappa}) = {}",
                fit.slope(kappa)
            );
        }

        // Independent optimum: with f′ = ε at an interior vertex m, f = εκ + c3·((κ − m)³ + m³),
        // linear in c3 ≥ 0 for each m; scan m and refine by golden section.
        let sse_for = |m: f64| -> (f64, f64) {
            let g: Vec<f64> = k.iter().map(|&x| (x - m).powi(3) + m.powi(3)).collect();
            let num: f64 = g
                .iter()
                .zip(&k)
                .zip(&p)
                .filter(|((_, &x), _)| x > 0.0)
                .map(|((g, &x), &y)| g * (y - eps * x))
                .sum();
            let den: f64 = g
                .iter()
                .zip(&k)
                .filter(|(_, &x)| x > 0.0)
                .map(|(g, _)| g * g)
                .sum();
            let c3 = (num / den).max(0.0);
            let sse = g
                .iter()
                .zip(&k)
                .zip(&p)
                .filter(|((_, &x), _)| x > 0.0)
                .map(|((g, &x), &y)| (eps * x + c3 * g - y).powi(2))
                .sum();
            (sse, c3)
        };
        let mut best = (f64::INFINITY, 0.0);
        for i in 1..2000 {
            let m = 40.0 * i as f64 / 2000.0;
            if sse_for(m).0 < best.0 {
                best = (sse_for(m).0, m);
            }
        }
        let (mut a, mut b) = (best.1 - 0.02, best.1 + 0.02);
        let phi = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..100 {
            let (x1, x2) = (b - phi * (b - a), a + phi * (b - a));
            if sse_for(x1).0 < sse_for(x2).0 {
                b = x2
            } else {
                a = x1
            }
        }
        let m = 0.5 * (a + b);
        let (sse, c3) = sse_for(m);
        let qp_sse = fit.rmse.powi(2) * fit.n_used as f64;
        assert!(
            (qp_sse - sse).abs() <= 1e-5 * sse,
            "QP sse {qp_sse} vs scan {sse}"
        );
        assert!(
            (fit.c[3] - c3).abs() <= 1e-4 * c3.abs(),
            "c3 {} vs {c3}",
            fit.c[3]
        );
        assert!(
            (fit.min_slope.0 - m).abs() <= 1e-3 * 40.0,
            "vertex {} vs {m}",
            fit.min_slope.0
        );
        // The unconstrained cubic would be the S-curve itself (negative slope): the fit is not.
        assert!(sse > 0.0);
    }

    fn data_dir() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("datasets/marchese2015")
    }

    /// Reads `pressure [kPa],curvature [1/m]` files (comment lines start with '#') into SI.
    fn read_free_bending(name: &str) -> (Vec<f64>, Vec<f64>) {
        let text = std::fs::read_to_string(data_dir().join(name)).unwrap();
        let mut lines = text
            .lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
        assert_eq!(lines.next().unwrap(), "pressure [kPa],curvature [1/m]");
        let (mut p, mut k) = (Vec::new(), Vec::new());
        for line in lines {
            let (a, b) = line.split_once(',').unwrap();
            p.push(a.trim().parse::<f64>().unwrap() * 1e3);
            k.push(b.trim().parse::<f64>().unwrap());
        }
        (p, k)
    }

    #[test]
    fn real_data_fits_monotone() {
        for name in ["free_bending_pleated.csv", "free_bending_ribbed.csv"] {
            let (p, k) = read_free_bending(name);
            let opts = CubicOptions::default();
            let fit = fit_cubic(&p, &k, &opts).unwrap();
            // The straight reading at 0 kPa is below the knee, whatever else is; every other
            // point below it is a creep reading (< 1.1 1/m), every point above a residual.
            assert!(fit.below[0], "{name}");
            let knee = fit.knee.as_ref().unwrap();
            assert!(knee.creep_max < 1.1, "{name}: {knee:?}");
            assert_eq!(fit.n_used, p.len() - knee.points_below, "{name}");
            let (lo, hi) = knee.ci95.unwrap();
            assert!(
                lo <= knee.pressure && knee.pressure <= hi,
                "{name}: {knee:?}"
            );
            assert!(fit.c[0] >= 0.0, "{name}: c0 {}", fit.c[0]);
            assert!(
                fit.min_slope.1 >= opts.min_slope * (1.0 - 1e-6),
                "{name}: {:?}",
                fit.min_slope
            );
            let kmax = k.iter().cloned().fold(0.0, f64::max);
            assert_eq!(fit.kappa_max, kmax);
            let prange = p.iter().cloned().fold(0.0, f64::max);
            assert!(fit.rmse < 0.05 * prange, "{name}: rmse {} Pa", fit.rmse);
            for i in 0..=500 {
                let kappa = kmax * i as f64 / 500.0;
                let back = fit.curvature(fit.pressure(kappa));
                assert!(
                    (back - kappa).abs() <= 1e-9 * kmax,
                    "{name}: {kappa} -> {back}"
                );
            }
        }
    }

    #[test]
    fn inverse_monotone_and_zero_below_threshold() {
        let (p, k) = paper_samples(None);
        let fit = fit_cubic(&p, &k, &CubicOptions::default()).unwrap();
        let c0 = fit.c[0];
        for pr in [-1e5, 0.0, 0.5 * c0, c0] {
            assert_eq!(fit.curvature(pr), 0.0);
        }
        // Paper cubic: f′ > 0 everywhere, so the inverse extends past the data (to 2·f(κmax)).
        assert_eq!(fit.monotone_limit(), f64::INFINITY);
        let top = 2.0 * fit.pressure(fit.kappa_max);
        let mut prev = 0.0;
        for i in 1..=1000 {
            let pr = c0 + (top - c0) * i as f64 / 1000.0;
            let kappa = fit.curvature(pr);
            assert!(kappa > prev, "not increasing at P = {pr}");
            assert!((eval(&fit.c, kappa) - pr).abs() <= 1e-9 * pr);
            prev = kappa;
        }
        assert!(fit.curvature(f64::NAN).is_nan());
    }

    #[test]
    fn inverse_stops_at_end_of_increasing_branch() {
        // f = κ − κ³/3 (SI numbers): f′ = 1 − κ², increasing up to κ = 1 where f = 2/3.
        let fit = CubicFit::from_coefficients([0.0, 1.0, 0.0, -1.0 / 3.0], 0.5);
        assert_eq!(fit.min_slope, (0.5, 0.75));
        assert!((fit.monotone_limit() - 1.0).abs() < 1e-15);
        let k = fit.curvature(0.6);
        // κ³ − 3κ + 1.8 = 0 by Viète: κ = 2·cos((acos(−0.9) + 2πn)/3); n = 2 is the root on the
        // increasing branch (0.7315; the others are 1.2467 and −1.978).
        let viete = 2.0 * ((-0.9f64).acos() / 3.0 + 4.0 * std::f64::consts::PI / 3.0).cos();
        assert!((k - viete).abs() < 1e-14, "κ = {k} vs {viete}");
        assert!(fit.curvature(0.7).is_nan());
    }

    #[test]
    fn slope_minimum_cases() {
        // Convex, vertex inside: f′ = 2 − 4κ + 3κ² (c1 = 2, c2 = −2, c3 = 1): vertex 2/3, value 2 − 8/3 + 4/3 = 2/3.
        let (k, v) = slope_minimum(&[0.0, 2.0, -2.0, 1.0], 1.0);
        assert!((k - 2.0 / 3.0).abs() < 1e-15 && (v - 2.0 / 3.0).abs() < 1e-15);
        // Same cubic on [0, 0.5]: vertex outside, minimum at the right end, 2 − 2 + 0.75.
        assert_eq!(slope_minimum(&[0.0, 2.0, -2.0, 1.0], 0.5), (0.5, 0.75));
        // Concave f′ = 1 + 2κ − 3κ² on [0, 1]: ends 1 and 0, minimum at κ = 1.
        assert_eq!(slope_minimum(&[0.0, 1.0, 1.0, -1.0], 1.0), (1.0, 0.0));
    }

    /// Line data P = 20 kPa + 1 kPa·m·κ, κ = 1…20 1/m, with one straight point at `knee`.
    fn line_with_knee(knee: f64) -> (Vec<f64>, Vec<f64>) {
        let mut p = vec![knee];
        let mut k = vec![0.0];
        for i in 1..=20 {
            let kappa = i as f64;
            k.push(kappa);
            p.push(20e3 + 1e3 * kappa);
        }
        (p, k)
    }

    #[test]
    fn knee_bound_holds_when_c0_free() {
        // The line alone gives c0 = 20 kPa, but the actuator was straight at 21 kPa: c0 may not
        // go below that, and the best knee sits there, the profile interval starting at it.
        let (p, k) = line_with_knee(21e3);
        let fit = fit_cubic(&p, &k, &CubicOptions::default()).unwrap();
        assert!((fit.c[0] - 21e3).abs() < 1e-6, "c0 {}", fit.c[0]);
        let knee = fit.knee.as_ref().unwrap();
        // The straight reading and the point at 21 kPa (κ = 1 1/m) are below the knee.
        assert_eq!((knee.points_below, knee.creep_max), (2, 1.0));
        assert_eq!(fit.n_used, 19);
        let (lo, hi) = knee.ci95.unwrap();
        assert_eq!(lo, 21e3);
        assert!(hi > 21e3 && hi < 22e3, "upper end {hi}");
        assert_eq!(knee.ci95_at_limit, (true, false));
        // c0 is the profiled knee: its interval is the profile's, its error the linearised one.
        assert!(fit.stderr[0].is_some());
        assert_eq!(fit.ci95[0], knee.ci95);
        assert!(fit.stderr[1..].iter().all(Option::is_some));

        // Straight at 25 kPa: the cubic must start that high, and the best it can do is leave
        // κ = 0 with the smallest allowed slope, so f′(0) = ε binds and pins c1 = ε.
        let (p, k) = line_with_knee(25e3);
        let fit = fit_cubic(&p, &k, &CubicOptions::default()).unwrap();
        assert!((fit.c[0] - 25e3).abs() < 1e-6, "c0 {}", fit.c[0]);
        assert!((fit.c[1] - 1.0).abs() < 1e-4, "c1 {}", fit.c[1]);
        assert_eq!(fit.active_constraints, 1);
        assert_eq!(fit.min_slope.0, 0.0);
        let knee = fit.knee.as_ref().unwrap();
        assert_eq!((knee.points_below, knee.creep_max), (6, 5.0));
        assert!(fit.stderr[1].is_none());
        assert!(fit.stderr[2].is_some() && fit.stderr[3].is_some());
    }

    /// Free-bending readings with creep: the paper's cubic above its threshold c0 = 41 kPa,
    /// below it a curvature creeping up from 0.01 to 1 1/m (`(0.01 + 0.99·(P/c0)²)` times a
    /// factor in [0.8, 1.2]); the sensor reads the larger of the creep and the bending, and the
    /// pressure carries N(0, 1.5 kPa). 80 pressures evenly on [0, 200] kPa.
    fn creep_samples(seed: u64) -> (Vec<f64>, Vec<f64>) {
        let law = CubicFit::from_coefficients(paper_cubic(), 60.0);
        let c0 = paper_cubic()[0];
        let mut rng = StdRng::seed_from_u64(seed);
        let noise = Normal::new(0.0, 1.5e3).unwrap();
        let factor = rand_distr::Uniform::new(0.8, 1.2).unwrap();
        let (mut p, mut k) = (Vec::new(), Vec::new());
        for i in 0..80 {
            let truth = 200e3 * i as f64 / 79.0;
            let creep = (0.01 + 0.99 * (truth / c0).min(1.0).powi(2)) * factor.sample(&mut rng);
            k.push(law.curvature(truth).max(creep));
            p.push(truth + noise.sample(&mut rng));
        }
        (p, k)
    }

    #[test]
    fn knee_recovered_from_creeping_data() {
        let c0 = paper_cubic()[0];
        let mut covered = 0;
        for seed in 0..20 {
            let (p, k) = creep_samples(seed);
            let fit = fit_cubic(&p, &k, &CubicOptions::default()).unwrap();
            let knee = fit.knee.as_ref().unwrap();
            assert!(
                (knee.pressure - c0).abs() <= 0.1 * c0,
                "seed {seed}: knee {} Pa vs {c0}",
                knee.pressure
            );
            // The creep points are below the knee, not cubic residuals.
            assert!(knee.points_below >= 14, "seed {seed}: {knee:?}");
            assert!(knee.creep_max <= 1.2 * 1.0 + 1e-12, "seed {seed}: {knee:?}");
            let (lo, hi) = knee.ci95.unwrap();
            assert!(
                lo < knee.pressure && knee.pressure < hi,
                "seed {seed}: {knee:?}"
            );
            assert!(hi - lo < 0.25 * c0, "seed {seed}: {knee:?}");
            if lo <= c0 && c0 <= hi {
                covered += 1;
            }
            // Above the knee the cubic follows the data to the noise (1.5 kPa).
            assert!(fit.rmse < 2.2e3, "seed {seed}: rmse {}", fit.rmse);
            assert!(fit.kappa_rest.is_none());
        }
        // The sensor reads max(creep, bending), so the data only show the actuator bending
        // once f⁻¹(P) passes the creep (≈ 44 kPa): the interval covers the true 41 kPa in 14 of
        // these 20 seeds, not 19 (measured; a bias of the data, not of the profile).
        assert!(
            covered >= 12,
            "knee interval covers the truth in {covered} of 20"
        );

        // Treating the creep as bending (the old model: every κ > 0 a cubic residual, here c0
        // pinned below the first creep point) drags the cubic away: it misses by several kPa.
        let (p, k) = creep_samples(0);
        let old = fit_cubic(
            &p,
            &k,
            &CubicOptions {
                c0: Some(p.iter().cloned().fold(f64::INFINITY, f64::min) - 1.0),
                ..CubicOptions::default()
            },
        )
        .unwrap();
        assert!(old.rmse > 2.0 * 1.5e3, "old-model rmse {}", old.rmse);
    }

    /// An actuator curved unpressurised: the paper's c1…c3 with c0 chosen so that
    /// f(1.5 1/m) = 0, sampled at 50 pressures on [0, 150] kPa with N(0, 1.5 kPa) readings.
    fn rest_curved_samples(seed: u64) -> ([f64; 4], Vec<f64>, Vec<f64>) {
        let mut c = paper_cubic();
        let kr: f64 = 1.5;
        c[0] = -(c[1] * kr + c[2] * kr * kr + c[3] * kr.powi(3));
        let law = CubicFit::from_coefficients(c, 60.0);
        let mut rng = StdRng::seed_from_u64(seed);
        let noise = Normal::new(0.0, 1.5e3).unwrap();
        let (mut p, mut k) = (Vec::new(), Vec::new());
        for i in 0..50 {
            let truth = 150e3 * i as f64 / 49.0;
            k.push(law.curvature(truth));
            p.push(truth + noise.sample(&mut rng));
        }
        (c, p, k)
    }

    #[test]
    fn rest_curvature_is_not_a_knee() {
        let mut covered = 0;
        for seed in 0..5 {
            let (c, p, k) = rest_curved_samples(seed);
            assert!(c[0] < 0.0 && (k[0] - 1.5).abs() < 1e-9);
            let fit = fit_cubic(&p, &k, &CubicOptions::default()).unwrap();
            assert!(fit.knee.is_none(), "seed {seed}: {:?}", fit.knee);
            assert!(fit.below.iter().all(|b| !b));
            assert!(fit.c[0] < 0.0, "seed {seed}: c0 {}", fit.c[0]);
            let rest = fit.kappa_rest.unwrap();
            assert!((rest - 1.5).abs() < 0.5, "seed {seed}: κ_rest {rest}");
            // κ_rest is where the law meets zero pressure.
            assert!(
                fit.pressure(rest).abs() < 1e-6 * fit.c[1].abs() * rest,
                "seed {seed}"
            );
            // c0 keeps a profile interval around its estimate.
            let (lo, hi) = fit.ci95[0].unwrap();
            assert!(lo < fit.c[0] && fit.c[0] < hi, "seed {seed}: [{lo}, {hi}]");
            if lo <= c[0] && c[0] <= hi {
                covered += 1;
            }
            // The inverse from P = 0 up never falls below the rest curvature.
            let mut prev = rest;
            for i in 1..=100 {
                let kappa = fit.curvature(150e3 * i as f64 / 100.0);
                assert!(kappa > prev, "seed {seed}");
                prev = kappa;
            }
        }
        assert!(
            covered >= 4,
            "c0 interval covers the truth in {covered} of 5"
        );
    }

    #[test]
    fn bad_inputs_are_errors() {
        let (p, k) = paper_samples(None);
        let d = CubicOptions::default();
        assert!(fit_cubic(&p[..10], &k, &d).is_err());
        let mut bad = p.clone();
        bad[5] = f64::NAN;
        assert!(fit_cubic(&bad, &k, &d).is_err());
        let mut neg = k.clone();
        neg[5] = -1.0;
        assert!(fit_cubic(&p, &neg, &d).is_err());
        // 3 straight readings + 4 bent: the straight readings above the lowest are residuals of
        // the two-regime law, so c0 can be fitted; with all 3 at the lowest pressure only 4
        // points are above it, one short of 5 for four free coefficients, enough with c0 fixed.
        assert!(fit_cubic(&p[..7], &k[..7], &d).is_ok());
        let mut level = p[..7].to_vec();
        level[1] = level[0];
        level[2] = level[0];
        let err = fit_cubic(&level, &k[..7], &d).unwrap_err().to_string();
        assert!(
            err.contains("4 point(s) above the lowest straight reading"),
            "{err}"
        );
        let fixed = CubicOptions {
            c0: Some(41e3),
            ..CubicOptions::default()
        };
        assert!(fit_cubic(&level, &k[..7], &fixed).is_ok());
        for opts in [
            CubicOptions {
                min_slope: 0.0,
                ..CubicOptions::default()
            },
            CubicOptions {
                grid: 1,
                ..CubicOptions::default()
            },
            CubicOptions {
                c0: Some(f64::INFINITY),
                ..CubicOptions::default()
            },
            CubicOptions {
                weights: Some(vec![1.0; 3]),
                ..CubicOptions::default()
            },
            CubicOptions {
                weights: Some(vec![0.0; p.len()]),
                ..CubicOptions::default()
            },
        ] {
            assert!(fit_cubic(&p, &k, &opts).is_err(), "{opts:?}");
        }
        // Repeated curvatures: 5 points but only 2 distinct κ.
        let e = fit_cubic(&[1.0, 2.0, 3.0, 4.0, 5.0], &[1.0, 1.0, 1.0, 2.0, 2.0], &d).unwrap_err();
        assert!(e.to_string().contains("distinct"), "{e}");
    }
}
