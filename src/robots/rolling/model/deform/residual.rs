//! The deformation equations: each segment's constitutive law under the contact moments, the
//! residual `κ − law(P, P − M/S_p)`, its Jacobian on the held contact set, and the
//! Newton–Broyden solve.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::shape::System;
use super::{FINE, K, MAX_HALVINGS, N, SUB};
use crate::robots::rolling::model::bending::BendingLaw;

/// The constitutive law of one segment: curvature (1/m) at pressure `p` and effective pressure
/// `p_eff = p − M/S_p` (Pa).
pub(super) fn curvature_law(f: &BendingLaw, k_out: f64, p: f64, p_eff: f64) -> f64 {
    let c0 = f.c[0];
    if p_eff > c0 {
        f.curvature(p_eff)
    } else {
        let knee = p.min(c0);
        if p_eff >= knee {
            0.0
        } else {
            -(knee - p_eff) / k_out
        }
    }
}

/// [`curvature_law`] with the cubic inverted by Newton's method from `guess` (the segment's
/// current curvature, which near convergence is the answer: two or three iterations instead of
/// the bracketing inversion's ten or more); the bracketing inversion when that does not
/// converge.
pub(super) fn curvature_law_near(
    f: &BendingLaw,
    k_out: f64,
    p: f64,
    p_eff: f64,
    guess: f64,
) -> f64 {
    if p_eff > f.c[0] && guess > 0.0 {
        let mut k = guess;
        for _ in 0..8 {
            let d = f.slope(k);
            if d.is_nan() || d <= 0.0 {
                break;
            }
            let step = (f.pressure(k) - p_eff) / d;
            k -= step;
            if k.is_nan() || k <= 0.0 {
                break;
            }
            if step.abs() <= 4.0 * f64::EPSILON * k {
                return k;
            }
        }
    }
    curvature_law(f, k_out, p, p_eff)
}

/// The derivative of [`curvature_law`] with respect to `p_eff` (1/(m·Pa)): 1/f′(κ) on the
/// cubic, 0 in the dead zone, 1/K_out on the outward branch.
pub(super) fn law_slope(f: &BendingLaw, k_out: f64, p: f64, p_eff: f64) -> f64 {
    let c0 = f.c[0];
    if p_eff > c0 {
        1.0 / f.slope(f.curvature(p_eff))
    } else if p_eff >= p.min(c0) {
        0.0
    } else {
        1.0 / k_out
    }
}

impl System {
    /// `M/S_p` (Pa) at each segment's midpoint of an edge loaded by the depths `q` (eq. 15 by
    /// trapezoidal double integrals on the samples); `None` for an unloaded edge.
    pub(super) fn moments(&self, q: &[f64; FINE]) -> Option<[f64; K]> {
        if !q.iter().any(|&v| v > 0.0) {
            return None;
        }
        let ds = self.length / (K * SUB) as f64;
        let (mut i1, mut i2) = ([0.0; FINE], [0.0; FINE]);
        for m in 1..FINE {
            i1[m] = i1[m - 1] + 0.5 * ds * (q[m - 1] + q[m]);
            i2[m] = i2[m - 1] + 0.5 * ds * (i1[m - 1] + i1[m]);
        }
        let total = i2[FINE - 1];
        Some(std::array::from_fn(|j| {
            let mid = j * SUB + SUB / 2;
            let s = mid as f64 * ds;
            self.ratio * (s / self.length * total - i2[mid])
        }))
    }

    /// The residual `κ − law(P, P − M/S_p)`; `None` when the shape does not close.
    pub(super) fn residual(&self, kappa: &[f64]) -> Option<DVector<f64>> {
        let geo = self.geometry(kappa)?;
        let contacts = self.penetrations(&geo);
        let mut r = DVector::zeros(N);
        for i in 0..3 {
            let p = self.pressures[i];
            let rows = i * K..(i + 1) * K;
            match self.moments(&contacts.depth[i]) {
                Some(m) => {
                    for (j, r) in r.as_mut_slice()[rows.clone()].iter_mut().enumerate() {
                        let k = kappa[i * K + j];
                        *r = k - curvature_law_near(&self.f, self.k_out, p, p - m[j], k);
                    }
                }
                None => {
                    // Unloaded: every segment at the free curvature of P.
                    let free = curvature_law(&self.f, self.k_out, p, p);
                    for (r, k) in r.as_mut_slice()[rows.clone()].iter_mut().zip(&kappa[rows]) {
                        *r = k - free;
                    }
                }
            }
        }
        Some(r)
    }

    /// The Jacobian of the residual at `x` with the contacts held to the samples and features
    /// they have at `x`: forward differences of the shape (backward where forward does not
    /// close), the moments linear in the depths, and the law's derivative in closed form.
    ///
    /// Rows of an edge without contact are the identity (its curvatures do not depend on the
    /// shape). Holding the contact set gives the Jacobian of the smooth piece the iterate is
    /// on, where differencing the full residual also picks up samples entering or leaving
    /// contact; and a column then costs a shape and the held contacts' distances, not a
    /// residual with its contact search and 3K law inversions (≈ 20× cheaper, measured).
    pub(super) fn jacobian(&self, x: &[f64]) -> Option<DMatrix<f64>> {
        let geo = self.geometry(x)?;
        let contacts = self.penetrations(&geo);
        let depth0 = self.held_depths(&geo, &contacts);
        let base = depth0.map(|q| self.moments(&q));
        // d law / d P_eff at each loaded segment.
        let slope: [Option<[f64; K]>; 3] = [0, 1, 2].map(|i| {
            let p = self.pressures[i];
            base[i].map(|m| std::array::from_fn(|j| law_slope(&self.f, self.k_out, p, p - m[j])))
        });
        let columns: Option<Vec<Vec<f64>>> = (0..N)
            .into_par_iter()
            .map(|c| {
                let mut col = vec![0.0; N];
                col[c] = 1.0;
                if slope.iter().all(Option::is_none) {
                    return Some(col);
                }
                let mut xp = x.to_vec();
                let mut h = 1e-7 * (x[c].abs() + 1.0 / self.length);
                xp[c] = x[c] + h;
                let geo = match self.geometry(&xp) {
                    Some(g) => g,
                    None => {
                        h = -h;
                        xp[c] = x[c] + h;
                        self.geometry(&xp)?
                    }
                };
                let depth = self.held_depths(&geo, &contacts);
                for i in 0..3 {
                    let (Some(s), Some(m0)) = (&slope[i], &base[i]) else {
                        continue;
                    };
                    let m1 = self.moments(&depth[i]).unwrap_or([0.0; K]);
                    for j in 0..K {
                        // F = κ − law(P − M/S_p): ∂F/∂κ_c = e_c + law′·∂(M/S_p)/∂κ_c.
                        col[i * K + j] += s[j] * (m1[j] - m0[j]) / h;
                    }
                }
                Some(col)
            })
            .collect();
        let columns = columns?;
        Some(DMatrix::from_fn(N, N, |r, c| columns[c][r]))
    }

    /// Newton–Broyden with backtracking from `x` at the current pressures, carrying the inverse
    /// Jacobian `inv`: a fresh one is inverted once, and Broyden's good update is applied to the
    /// inverse by Sherman–Morrison, H += (s − H·y)·sᵀH / (sᵀH·y), which equals updating J by
    /// (y − J·s)·sᵀ/(sᵀs) and solving, at O(N²) instead of an O(N³) factorisation per iteration.
    /// At most `max_iter` iterations; with `refresh` false a step that fails on a carried
    /// Jacobian fails the solve instead of recomputing it.
    pub(super) fn newton(
        &self,
        x: &[f64],
        inv: Option<DMatrix<f64>>,
        max_iter: usize,
        refresh: bool,
    ) -> Option<(Vec<f64>, Option<DMatrix<f64>>)> {
        let tol = 1e-6 / self.length;
        let mut x = DVector::from_column_slice(x);
        let mut f = self.residual(x.as_slice())?;
        let mut inv = inv;
        let mut fresh = false;
        for _ in 0..max_iter {
            if f.amax() <= tol {
                return Some((x.as_slice().to_vec(), inv));
            }
            let h = match inv.take() {
                Some(h) => h,
                None => {
                    fresh = true;
                    self.jacobian(x.as_slice())?.try_inverse()?
                }
            };
            let dx = -(&h * &f);
            let accepted = {
                let norm = f.norm();
                let mut lambda = 1.0;
                let mut found = None;
                for _ in 0..=MAX_HALVINGS {
                    let xt = &x + &dx * lambda;
                    if let Some(ft) = self.residual(xt.as_slice()) {
                        if ft.norm() <= (1.0 - 1e-4 * lambda) * norm {
                            found = Some((&dx * lambda, xt, ft));
                            break;
                        }
                    }
                    lambda *= 0.5;
                }
                found
            };
            match accepted {
                Some((s, xt, ft)) => {
                    let y = &ft - &f;
                    let hy = &h * &y;
                    let denom = s.dot(&hy);
                    let mut h = h;
                    if denom.is_finite() && denom != 0.0 {
                        // In place, as the rank-one update it is: H += (s − H·y)·(Hᵀs)ᵀ/denom.
                        let hts = h.tr_mul(&s);
                        h.ger(1.0 / denom, &(s - hy), &hts, 1.0);
                    }
                    inv = Some(h);
                    x = xt;
                    f = ft;
                    fresh = false;
                }
                None if !fresh && refresh => {
                    // A stale Jacobian misled the step: recompute it and retry.
                    inv = None;
                }
                None => return None,
            }
        }
        (f.amax() <= tol).then(|| (x.as_slice().to_vec(), inv))
    }
}
