//! The trust-region subproblem of the bounded Levenberg–Marquardt: the step minimising
//! `‖r + J s‖²` inside `‖D s‖ ≤ Δ` for the free parameters, through the SVD of `J D⁻¹` and a
//! safeguarded Newton iteration for Moré's λ (the parent module's docs say why an SVD and not
//! MINPACK's QR and `lmpar`).
//!
//! Hand-written because it is the core of the bounded Levenberg–Marquardt no crate offers.

use nalgebra::{DMatrix, DVector};

/// Relative threshold below which a singular value of `J D⁻¹` is treated as zero in the step.
const SVD_RTOL: f64 = 1e3 * f64::EPSILON;

/// The trust-region step for the free parameters (zero for the others), or `None` if the SVD
/// does not converge.
pub(super) fn trust_region_step(
    jac: &DMatrix<f64>,
    r: &DVector<f64>,
    free: &[bool],
    diag: &[f64],
    delta: f64,
) -> Option<Vec<f64>> {
    let p = jac.ncols();
    let idx: Vec<usize> = (0..p).filter(|&j| free[j]).collect();
    let mut step = vec![0.0; p];
    if idx.is_empty() {
        return Some(step);
    }
    let n = jac.nrows();
    let k = idx.len();
    let a = DMatrix::from_fn(n, k, |i, c| jac[(i, idx[c])] / diag[idx[c]]);
    let svd = a.try_svd(true, true, f64::EPSILON, 10_000)?;
    let u = svd.u.as_ref()?;
    let vt = svd.v_t.as_ref()?;
    let sv = &svd.singular_values;
    let smax = sv.iter().copied().fold(0.0, f64::max);
    let beta = u.tr_mul(r);
    // Only singular values above the threshold carry the step (pseudo-inverse for λ = 0).
    let kept: Vec<(usize, f64, f64)> = (0..sv.len())
        .filter(|&i| sv[i] > SVD_RTOL * smax * (n.max(k) as f64))
        .map(|i| (i, sv[i], beta[i]))
        .collect();
    let coeff_norm = |lambda: f64| -> (f64, f64) {
        // ‖z(λ)‖ and d‖z‖/dλ.
        let mut sq = 0.0;
        let mut dsq = 0.0;
        for &(_, s, b) in &kept {
            let den = s * s + lambda;
            let c = s * b / den;
            sq += c * c;
            dsq += -2.0 * c * c / den;
        }
        let norm = sq.sqrt();
        let dnorm = if norm > 0.0 { 0.5 * dsq / norm } else { 0.0 };
        (norm, dnorm)
    };
    let (gn_norm, _) = coeff_norm(0.0);
    let mut lambda = 0.0;
    if gn_norm > delta {
        let grad_norm = kept
            .iter()
            .map(|&(_, s, b)| (s * b) * (s * b))
            .sum::<f64>()
            .sqrt();
        let (mut lo, mut hi) = (0.0, grad_norm / delta);
        let mut lam = 0.0;
        for _ in 0..100 {
            let (norm, dnorm) = coeff_norm(lam);
            if (norm - delta).abs() <= 0.1 * delta {
                break;
            }
            if norm > delta {
                lo = lam;
            } else {
                hi = lam;
            }
            // Newton on 1/Δ − 1/‖z(λ)‖ (Moré 1978 §5), bisection when it leaves the bracket.
            let newton = if dnorm < 0.0 {
                lam - (norm - delta) * norm / (delta * dnorm)
            } else {
                f64::NAN
            };
            lam = if newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
        }
        lambda = lam;
    }
    for c in 0..k {
        let mut z = 0.0;
        for &(i, s, b) in &kept {
            z -= vt[(i, c)] * s * b / (s * s + lambda);
        }
        step[idx[c]] = z / diag[idx[c]];
    }
    Some(step)
}
