//! Parameter uncertainty from the Jacobian at a least-squares solution.
//!
//! # Formulation
//! Linearising the model at the solution `x̂` (Seber & Wild 1989, *Nonlinear Regression*, §2.1):
//! `Cov(x̂) ≈ σ² (JᵀJ)⁻¹` with `σ² = Σ rᵢ² / (n − p)` on `dof = n − p` degrees of freedom;
//! standard errors are the square roots of the diagonal, 95% intervals are
//! `x̂ⱼ ± t₀.₉₇₅(dof) · seⱼ` (Student's t, from statrs) and correlations are
//! `Cᵢⱼ / √(Cᵢᵢ Cⱼⱼ)`. These are the formulas that NIST's StRD certified standard deviations use,
//! so they can be checked against them.
//!
//! # Choices
//! - `(JᵀJ)⁻¹` is never formed from `JᵀJ`: the columns of `J` are first scaled to unit norm (so
//!   parameters in different units, 2e-3 m next to 25 N/m, do not make a well-posed problem look
//!   singular), then `J_s = U Σ Vᵀ` gives `(J_sᵀJ_s)⁻¹ = V Σ⁻² Vᵀ`.
//! - A singular value below `1e-8 · σ_max` (about the relative accuracy of a forward-difference
//!   Jacobian, `√ε`) means the data cannot tell that direction from noise: the covariance is then
//!   reported as unknown (`None`) with a warning naming the parameters involved, rather than as
//!   standard errors of 1e30. A condition number of `J_s` above 1e4 (1e8 for `JᵀJ`) is flagged as
//!   ill-conditioned but still reported.
//! - Warnings, in the manner of lmfit's `fit_report`: a parameter at (within 1e-6 relative of) a
//!   bound, whose interval ignores the bound; `|corr| > 0.95`; singular or ill-conditioned
//!   `JᵀJ`; `dof = 0`.
//! - A linearised interval is only as good as the straight-valley picture behind it, and a
//!   parameter with |corr| > 0.95 sits in a long valley that is rarely straight (m, Ut, Un of the
//!   snake enter almost only as m·g·U). [`confounded`] names those parameters; [`crate::fit::run`]
//!   then adds their profile-likelihood intervals beside these.
//!
//! Hand-written because it is a few lines of linear algebra on top of nalgebra's SVD, and the
//! warnings are what matter; no crate produces them for a user-supplied Jacobian.

use nalgebra::DMatrix;

use crate::numeric::stats::t_quantile;

/// Singular values of the column-scaled Jacobian below this fraction of the largest count as zero.
const RANK_RTOL: f64 = 1e-8;
/// Condition number of the column-scaled Jacobian above which a warning is given.
const COND_WARN: f64 = 1e4;
/// |correlation| above which two parameters are flagged.
pub(super) const CORR_WARN: f64 = 0.95;
/// Relative distance to a bound within which a parameter counts as at the bound.
const BOUND_RTOL: f64 = 1e-6;

/// Standard errors, intervals and correlations of fitted parameters, with what to doubt.
#[derive(Debug, Clone)]
pub struct Uncertainty {
    /// Residual variance `Σ r² / dof` (NaN when `dof = 0`).
    pub sigma2: f64,
    /// Degrees of freedom `n − p` (0 when `p ≥ n`).
    pub dof: usize,
    /// `σ² (JᵀJ)⁻¹`, or `None` when it cannot be estimated (singular, `dof = 0`, bad input).
    pub covariance: Option<DMatrix<f64>>,
    /// Standard error of each parameter, when the covariance exists.
    pub stderr: Vec<Option<f64>>,
    /// 95% interval `x ± t₀.₉₇₅(dof)·se` of each parameter, when the covariance exists.
    pub ci95: Vec<Option<(f64, f64)>>,
    /// Correlation matrix, when `JᵀJ` is invertible (it does not need `dof > 0`).
    pub correlation: Option<DMatrix<f64>>,
    /// Condition number of `JᵀJ` with the Jacobian's columns scaled to unit norm (so units do
    /// not count), when the SVD exists: the square of the scaled Jacobian's.
    pub condition: Option<f64>,
    /// Human-readable doubts naming the parameters and numbers involved.
    pub warnings: Vec<String>,
}

/// Estimates the uncertainty of parameters `x` (named `names`, with bounds) from the Jacobian
/// `jac` (`n × p`) and residuals at the solution.
///
/// Never fails: anything that prevents an estimate (inconsistent lengths, non-finite input,
/// rank deficiency) leaves the corresponding fields `None` and says why in `warnings`.
pub fn estimate(
    names: &[&str],
    x: &[f64],
    lower: &[f64],
    upper: &[f64],
    jac: &DMatrix<f64>,
    residuals: &[f64],
) -> Uncertainty {
    let (n, p) = jac.shape();
    let dof = n.saturating_sub(p);
    let mut out = Uncertainty {
        sigma2: f64::NAN,
        dof,
        covariance: None,
        stderr: vec![None; p],
        ci95: vec![None; p],
        correlation: None,
        condition: None,
        warnings: Vec::new(),
    };
    if names.len() != p || x.len() != p || lower.len() != p || upper.len() != p {
        out.warnings.push(format!(
            "inconsistent inputs: the Jacobian has {p} columns but there are {} names, {} values \
             and {}/{} bounds; no uncertainty computed",
            names.len(),
            x.len(),
            lower.len(),
            upper.len()
        ));
        return out;
    }
    if residuals.len() != n {
        out.warnings.push(format!(
            "inconsistent inputs: the Jacobian has {n} rows but there are {} residuals; \
             no uncertainty computed",
            residuals.len()
        ));
        return out;
    }
    for j in 0..p {
        if let Some((side, bound)) = at_bound(x[j], lower[j], upper[j]) {
            out.warnings.push(format!(
                "`{}` is at its {side} bound {bound} (value {}); its interval is not reliable",
                names[j], x[j]
            ));
        }
    }
    if dof == 0 {
        out.warnings.push(format!(
            "no degrees of freedom ({n} residuals for {p} parameters): σ², the covariance and \
             the intervals cannot be estimated"
        ));
    } else {
        out.sigma2 = residuals.iter().map(|r| r * r).sum::<f64>() / dof as f64;
    }
    if p == 0 || n == 0 {
        return out;
    }
    if jac.iter().chain(residuals).any(|v| !v.is_finite()) {
        out.warnings
            .push("the Jacobian or residuals contain non-finite values; no covariance".into());
        return out;
    }
    let norms: Vec<f64> = jac.column_iter().map(|c| c.norm()).collect();
    let dead: Vec<&str> = (0..p)
        .filter(|&j| norms[j] == 0.0)
        .map(|j| names[j])
        .collect();
    if !dead.is_empty() {
        out.warnings.push(format!(
            "JᵀJ is singular: {} {} no effect on the residuals (zero Jacobian column); no covariance",
            quoted(&dead),
            if dead.len() == 1 { "has" } else { "have" }
        ));
        return out;
    }
    let scaled = DMatrix::from_fn(n, p, |i, j| jac[(i, j)] / norms[j]);
    let Some(svd) = scaled.try_svd(false, true, f64::EPSILON, 10_000) else {
        out.warnings
            .push("the SVD of the Jacobian did not converge; no covariance".into());
        return out;
    };
    let Some(vt) = svd.v_t.as_ref() else {
        return out;
    };
    let sv = &svd.singular_values;
    let smax = sv.iter().copied().fold(0.0, f64::max);
    let smin = sv.iter().copied().fold(f64::INFINITY, f64::min);
    let rank = sv.iter().filter(|&&s| s > RANK_RTOL * smax).count();
    out.condition = Some((smax / smin).powi(2));
    if rank < p {
        let culprits = if n < p {
            format!("{p} parameters cannot be determined from {n} residuals")
        } else {
            // The right singular vector of the smallest singular value is the direction the data
            // do not see; name the parameters that take part in it.
            let (imin, _) = sv
                .iter()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |acc, (i, &s)| if s < acc.1 { (i, s) } else { acc },
                );
            let row: Vec<f64> = (0..p).map(|j| vt[(imin, j)]).collect();
            let big = row.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            let involved: Vec<&str> = (0..p)
                .filter(|&j| row[j].abs() >= 0.1 * big)
                .map(|j| names[j])
                .collect();
            format!("the data do not determine {} separately", quoted(&involved))
        };
        out.warnings.push(format!(
            "JᵀJ is singular (rank {rank} of {p}, smallest/largest singular value {:.1e}): \
             {culprits}; no covariance",
            smin / smax
        ));
        return out;
    }
    let cond = smax / smin;
    if cond > COND_WARN {
        out.warnings.push(format!(
            "JᵀJ is ill-conditioned (condition number {:.1e} after scaling the columns): \
             standard errors are large and sensitive to the data",
            cond * cond
        ));
    }
    // (J_sᵀJ_s)⁻¹ = V Σ⁻² Vᵀ, with V's columns the rows of vt.
    let inv_scaled = DMatrix::from_fn(p, p, |a, b| {
        (0..sv.len())
            .map(|i| vt[(i, a)] * vt[(i, b)] / (sv[i] * sv[i]))
            .sum::<f64>()
    });
    let correlation = DMatrix::from_fn(p, p, |a, b| {
        inv_scaled[(a, b)] / (inv_scaled[(a, a)] * inv_scaled[(b, b)]).sqrt()
    });
    for a in 0..p {
        for b in a + 1..p {
            let c = correlation[(a, b)];
            if c.abs() > CORR_WARN {
                out.warnings.push(format!(
                    "`{}` and `{}` are strongly correlated (r = {c:.4}): the data constrain a \
                     combination of them better than either alone",
                    names[a], names[b]
                ));
            }
        }
    }
    out.correlation = Some(correlation);
    if dof == 0 {
        return out;
    }
    let sigma2 = out.sigma2;
    let cov = DMatrix::from_fn(p, p, |a, b| {
        sigma2 * inv_scaled[(a, b)] / (norms[a] * norms[b])
    });
    let t = t_quantile(0.975, dof as f64);
    for j in 0..p {
        let se = cov[(j, j)].sqrt();
        out.stderr[j] = Some(se);
        out.ci95[j] = t.map(|t| (x[j] - t * se, x[j] + t * se));
    }
    out.covariance = Some(cov);
    out
}

/// The parameters caught in a strong correlation: each index `j` with some partner `k` where
/// |r_jk| > 0.95 (the threshold of the warning), as `(j, k, r_jk)` with `k` the strongest
/// partner, ascending by `j`. These are the parameters whose linearised interval assumes a
/// straight, elliptical valley exactly where it is most likely to be curved and long, so
/// [`crate::fit::run`] profiles them.
pub fn confounded(correlation: &DMatrix<f64>) -> Vec<(usize, usize, f64)> {
    let p = correlation.nrows().min(correlation.ncols());
    (0..p)
        .filter_map(|j| {
            (0..p)
                .filter(|&k| k != j && correlation[(j, k)].abs() > CORR_WARN)
                .max_by(|&a, &b| {
                    correlation[(j, a)]
                        .abs()
                        .total_cmp(&correlation[(j, b)].abs())
                })
                .map(|k| (j, k, correlation[(j, k)]))
        })
        .collect()
}

/// Which bound `x` sits on (within [`BOUND_RTOL`] of the bound's magnitude or the box width).
pub(super) fn at_bound(x: f64, lower: f64, upper: f64) -> Option<(&'static str, f64)> {
    let width = upper - lower;
    let width = if width.is_finite() { width } else { 0.0 };
    let near = |b: f64| {
        let tol = BOUND_RTOL * b.abs().max(width);
        b.is_finite() && (x - b).abs() <= tol
    };
    if near(lower) {
        Some(("lower", lower))
    } else if near(upper) {
        Some(("upper", upper))
    } else {
        None
    }
}

/// "`a`", "`a` and `b`", "`a`, `b` and `c`".
fn quoted(names: &[&str]) -> String {
    let q: Vec<String> = names.iter().map(|s| format!("`{s}`")).collect();
    match q.split_last() {
        None => String::new(),
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} and {last}", rest.join(", ")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn confounded_names_each_parameter_with_its_strongest_partner() {
        let c = DMatrix::from_row_slice(
            4,
            4,
            &[
                1.0, 0.96, -0.97, 0.1, //
                0.96, 1.0, 0.5, 0.2, //
                -0.97, 0.5, 1.0, 0.95, //
                0.1, 0.2, 0.95, 1.0,
            ],
        );
        // 0.95 exactly is not "above 0.95": parameter 3 is not caught.
        assert_eq!(
            confounded(&c),
            vec![(0, 2, -0.97), (1, 0, 0.96), (2, 0, -0.97)]
        );
        assert!(confounded(&DMatrix::identity(3, 3)).is_empty());
    }
    use crate::fit::lsq::{minimise, EvalError, LmOptions, Residuals};

    const INF: f64 = f64::INFINITY;

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    /// Straight-line fit by the centred closed form: (a, b, residuals, J = [1, x]).
    fn line_fit(x: &[f64], y: &[f64]) -> (f64, f64, Vec<f64>, DMatrix<f64>) {
        let n = x.len() as f64;
        let xm = x.iter().sum::<f64>() / n;
        let ym = y.iter().sum::<f64>() / n;
        let sxx: f64 = x.iter().map(|v| (v - xm) * (v - xm)).sum();
        let sxy: f64 = x.iter().zip(y).map(|(u, v)| (u - xm) * (v - ym)).sum();
        let b = sxy / sxx;
        let a = ym - b * xm;
        let r: Vec<f64> = x.iter().zip(y).map(|(u, v)| a + b * u - v).collect();
        let jac = DMatrix::from_fn(x.len(), 2, |i, j| if j == 0 { 1.0 } else { x[i] });
        (a, b, r, jac)
    }

    #[test]
    fn linear_regression_matches_closed_form() {
        let x = [
            1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0,
        ];
        let y = [
            2.1, 3.9, 6.2, 7.8, 10.1, 12.2, 13.8, 16.1, 18.0, 19.9, 22.2, 23.8,
        ];
        let (a, b, r, jac) = line_fit(&x, &y);
        let u = estimate(&["a", "b"], &[a, b], &[-INF; 2], &[INF; 2], &jac, &r);
        let n = 12.0;
        let xm = 6.5;
        let sxx: f64 = x.iter().map(|v| (v - xm) * (v - xm)).sum();
        let s2 = r.iter().map(|v| v * v).sum::<f64>() / (n - 2.0);
        let se_b = (s2 / sxx).sqrt();
        let se_a = (s2 * (1.0 / n + xm * xm / sxx)).sqrt();
        assert_eq!(u.dof, 10);
        assert!(rel(u.sigma2, s2) < 1e-12);
        assert!(
            rel(u.stderr[0].unwrap(), se_a) < 1e-10,
            "{:?} vs {se_a}",
            u.stderr
        );
        assert!(
            rel(u.stderr[1].unwrap(), se_b) < 1e-10,
            "{:?} vs {se_b}",
            u.stderr
        );
        // cov(a, b) = −x̄ σ² / Sxx.
        let cov = u.covariance.as_ref().unwrap();
        assert!(rel(cov[(0, 1)], -xm * s2 / sxx) < 1e-10);
        let (lo, hi) = u.ci95[1].unwrap();
        assert!(rel(hi - b, 2.228139 * se_b) < 1e-6 && rel(b - lo, 2.228139 * se_b) < 1e-6);
        let corr = u.correlation.as_ref().unwrap();
        assert!((corr[(0, 0)] - 1.0).abs() < 1e-12);
        assert!(rel(corr[(0, 1)], -xm / (sxx / n + xm * xm).sqrt()) < 1e-10);
    }

    #[test]
    fn nist_norris_certified_standard_errors() {
        // NIST StRD Norris (lower difficulty): certified b0 = −0.262323073774029 (se
        // 0.232818234301152), b1 = 1.00211681802045 (se 0.429796848199937e-3),
        // residual SD 0.884796396144373.
        let x = [
            0.2, 337.4, 118.2, 884.6, 10.1, 226.5, 666.3, 996.3, 448.6, 777.0, 558.2, 0.4, 0.6,
            775.5, 666.9, 338.0, 447.5, 11.6, 556.0, 228.1, 995.8, 887.6, 120.2, 0.3, 0.3, 556.8,
            339.1, 887.2, 999.0, 779.0, 11.1, 118.3, 229.2, 669.1, 448.9, 0.5,
        ];
        let y = [
            0.1, 338.8, 118.1, 888.0, 9.2, 228.1, 668.5, 998.5, 449.1, 778.9, 559.2, 0.3, 0.1,
            778.1, 668.8, 339.3, 448.9, 10.8, 557.7, 228.3, 998.0, 888.8, 119.6, 0.3, 0.6, 557.6,
            339.3, 888.0, 998.5, 778.9, 10.2, 117.6, 228.9, 668.4, 449.2, 0.2,
        ];
        let (a, b, r, jac) = line_fit(&x, &y);
        assert!(rel(a, -0.262323073774029) < 1e-10 && rel(b, 1.00211681802045) < 1e-12);
        let u = estimate(&["b0", "b1"], &[a, b], &[-INF; 2], &[INF; 2], &jac, &r);
        assert!(rel(u.sigma2.sqrt(), 0.884796396144373) < 1e-12);
        assert!(rel(u.stderr[0].unwrap(), 0.232818234301152) < 1e-10);
        assert!(rel(u.stderr[1].unwrap(), 0.429796848199937e-3) < 1e-10);
        assert!(u.warnings.is_empty(), "{:?}", u.warnings);
    }

    #[test]
    fn rank_deficient_jacobian_has_no_covariance() {
        // Columns 0 and 1 identical: only a + b is determined.
        let jac = DMatrix::from_fn(6, 3, |i, j| match j {
            0 | 1 => 1.0 + i as f64,
            _ => (i as f64).powi(2),
        });
        let r = [0.1, -0.2, 0.05, 0.0, 0.1, -0.05];
        let u = estimate(
            &["a", "b", "c"],
            &[1.0, 2.0, 3.0],
            &[-INF; 3],
            &[INF; 3],
            &jac,
            &r,
        );
        assert!(u.covariance.is_none() && u.correlation.is_none());
        assert!(u.stderr.iter().all(Option::is_none) && u.ci95.iter().all(Option::is_none));
        let w = u.warnings.join("\n");
        assert!(w.contains("singular (rank 2 of 3"), "{w}");
        assert!(w.contains("`a` and `b`") && !w.contains("`c`"), "{w}");
        // A zero column is named too.
        let jac0 = DMatrix::from_fn(4, 2, |i, j| if j == 0 { i as f64 } else { 0.0 });
        let u = estimate(
            &["k", "m"],
            &[1.0, 1.0],
            &[-INF; 2],
            &[INF; 2],
            &jac0,
            &[0.1; 4],
        );
        assert!(u.covariance.is_none());
        assert!(
            u.warnings.join(" ").contains("`m` has no effect"),
            "{:?}",
            u.warnings
        );
    }

    #[test]
    fn nearly_collinear_columns_warn_about_correlation() {
        let jac = DMatrix::from_fn(10, 2, |i, j| {
            let t = i as f64;
            if j == 0 {
                t
            } else {
                t + 0.05 * (3.1 * t).sin()
            }
        });
        let r: Vec<f64> = (0..10).map(|i| 0.01 * (i as f64 * 0.7).cos()).collect();
        let u = estimate(&["cn", "ct"], &[1.0, 1.0], &[-INF; 2], &[INF; 2], &jac, &r);
        let corr = u.correlation.as_ref().unwrap()[(0, 1)];
        assert!(corr.abs() > 0.95, "{corr}");
        assert!(u.covariance.is_some());
        let w = u.warnings.join("\n");
        assert!(w.contains("`cn` and `ct` are strongly correlated"), "{w}");
    }

    #[test]
    fn parameter_at_bound_and_zero_dof_are_flagged() {
        let x = [1.0, 2.0, 3.0, 4.0];
        let y = [2.0, 4.1, 5.9, 8.0];
        let (a, _, r, jac) = line_fit(&x, &y);
        let u = estimate(
            &["a", "k"],
            &[a, 200.0],
            &[-INF, 0.0],
            &[INF, 200.0],
            &jac,
            &r,
        );
        let w = u.warnings.join("\n");
        assert!(w.contains("`k` is at its upper bound 200"), "{w}");
        assert!(w.contains("not reliable"), "{w}");
        assert!(u.covariance.is_some(), "still reported, with the warning");
        // Two points, two parameters: no degrees of freedom.
        let jac2 = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 2.0]);
        let u = estimate(
            &["a", "b"],
            &[0.0, 1.0],
            &[-INF; 2],
            &[INF; 2],
            &jac2,
            &[0.0, 0.0],
        );
        assert_eq!(u.dof, 0);
        assert!(u.sigma2.is_nan() && u.covariance.is_none());
        assert!(u.warnings.join(" ").contains("no degrees of freedom"));
        assert!(u.correlation.is_some());
    }

    #[test]
    fn inconsistent_input_is_a_warning_not_a_panic() {
        let jac = DMatrix::from_element(3, 2, 1.0);
        let u = estimate(&["a"], &[1.0, 2.0], &[0.0; 2], &[1.0; 2], &jac, &[0.0; 3]);
        assert!(u.covariance.is_none() && u.warnings[0].contains("inconsistent"));
        let u = estimate(
            &["a", "b"],
            &[1.0, 2.0],
            &[0.0; 2],
            &[9.0; 2],
            &jac,
            &[0.0; 2],
        );
        assert!(u.covariance.is_none() && u.warnings[0].contains("3 rows"));
        let empty = DMatrix::zeros(0, 0);
        let u = estimate(&[], &[], &[], &[], &empty, &[]);
        assert!(u.stderr.is_empty());
    }

    struct Misra1a;

    const MISRA1A: [(f64, f64); 14] = [
        (77.6, 10.07),
        (114.9, 14.73),
        (141.1, 17.94),
        (190.8, 23.93),
        (239.9, 29.61),
        (289.0, 35.18),
        (332.8, 40.02),
        (378.4, 44.82),
        (434.8, 50.76),
        (477.3, 55.05),
        (536.8, 61.01),
        (593.1, 66.40),
        (689.1, 75.47),
        (760.0, 81.78),
    ];

    impl Residuals for Misra1a {
        fn len(&self) -> usize {
            MISRA1A.len()
        }
        fn eval(&self, b: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
            for (o, (x, y)) in out.iter_mut().zip(MISRA1A) {
                *o = b[0] * (1.0 - (-b[1] * x).exp()) - y;
            }
            Ok(())
        }
    }

    #[test]
    fn nist_misra1a_certified_standard_deviations_from_the_fit() {
        // Certified: b1 se 2.7070075241e0, b2 se 7.2668688436e-6, residual SD 1.0187876330e-1.
        let (lo, hi) = ([-INF; 2], [INF; 2]);
        let rep = minimise(&Misra1a, &[500.0, 1e-4], &lo, &hi, &LmOptions::default()).unwrap();
        let u = estimate(
            &["b1", "b2"],
            &rep.x,
            &lo,
            &hi,
            &rep.jacobian,
            &rep.residuals,
        );
        assert!(rel(u.sigma2.sqrt(), 1.0187876330e-1) < 1e-8);
        // A forward-difference Jacobian is good to ~1e-7; the certified se to 11 digits.
        assert!(
            rel(u.stderr[0].unwrap(), 2.7070075241e0) < 1e-5,
            "{:?}",
            u.stderr
        );
        assert!(
            rel(u.stderr[1].unwrap(), 7.2668688436e-6) < 1e-5,
            "{:?}",
            u.stderr
        );
        // b1 and b2 of this model are strongly (negatively) correlated.
        assert!(
            u.warnings.iter().any(|w| w.contains("`b1` and `b2`")),
            "{:?}",
            u.warnings
        );
    }
}
