//! Standard errors, covariance and intervals of the free-bending cubic, linearised about the
//! final active set: the covariance restricted to the null space of the active constraint rows
//! (the parent module's docs give the formula and its conditions).
//!
//! Hand-written because no crate gives the covariance of an inequality-constrained least-squares
//! fit; nalgebra supplies the eigen- and Cholesky decompositions.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::qp::Scaled;
use crate::numeric::stats::t_quantile;

/// Standard errors and covariance of the coefficients.
pub(super) struct Uncertainty {
    pub(super) stderr: [Option<f64>; 4],
    pub(super) covariance: Option<[[f64; 4]; 4]>,
    /// Student-t quantile t₀.₉₇₅ for the residual degrees of freedom.
    t975: Option<f64>,
}

impl Uncertainty {
    /// 95 % intervals around `c`.
    pub(super) fn ci95(&self, c: &[f64; 4]) -> [Option<(f64, f64)>; 4] {
        let mut ci = [None; 4];
        if let Some(t) = self.t975 {
            for (j, se) in self.stderr.iter().enumerate() {
                ci[j] = se.map(|s| (c[j] - t * s, c[j] + t * s));
            }
        }
        ci
    }

    /// No uncertainty available.
    fn none() -> Self {
        Self {
            stderr: [None; 4],
            covariance: None,
            t975: None,
        }
    }
}

/// Covariance restricted to the null space of the active constraint rows (see the module docs).
pub(super) fn uncertainty(
    sc: &Scaled,
    h: &DMatrix<f64>,
    active_rows: &[Vec<f64>],
    wss: f64,
    warnings: &mut Vec<String>,
) -> Uncertainty {
    let p = sc.free.len();
    // Null space of the active rows: eigenvectors of AᵀA with (numerically) zero eigenvalue.
    let mut ata = DMatrix::<f64>::zeros(p, p);
    for row in active_rows {
        let a = DVector::from_column_slice(row);
        ata += &a * a.transpose();
    }
    let eig = SymmetricEigen::new(ata);
    let max_eig = eig.eigenvalues.iter().cloned().fold(0.0, f64::max);
    let null: Vec<usize> = (0..p)
        .filter(|&i| eig.eigenvalues[i] <= 1e-10 * max_eig.max(1.0))
        .collect();
    let n = sc.x.nrows();
    let dof = n as f64 - null.len() as f64;
    if dof < 1.0 {
        warnings.push(format!(
            "no standard errors: {n} points leave no residual degrees of freedom"
        ));
        return Uncertainty::none();
    }
    if null.is_empty() {
        warnings.push("no standard errors: the active constraints fix every coefficient".into());
        return Uncertainty::none();
    }
    let z = DMatrix::from_fn(p, null.len(), |i, k| eig.eigenvectors[(i, null[k])]);
    let reduced = z.transpose() * h * &z;
    let (Some(chol_r), Some(chol_full)) = (reduced.cholesky(), h.clone().cholesky()) else {
        warnings.push("no standard errors: XᵀWX is singular".into());
        return Uncertainty::none();
    };
    // σ² in the scaled pressure units of the design; `factor` carries it back to SI.
    let sigma2 = wss / (sc.p_scale * sc.p_scale) / dof;
    let cov_y = &z * chol_r.inverse() * z.transpose() * sigma2;
    let cov_free = chol_full.inverse() * sigma2;

    let mut cov = [[0.0; 4]; 4];
    let mut stderr = [None; 4];
    for k in 0..p {
        for m in 0..p {
            cov[sc.free[k]][sc.free[m]] = cov_y[(k, m)] * sc.factor(k) * sc.factor(m);
        }
        // A variance the constraints removed (relative to the unconstrained one) is pinned.
        if cov_y[(k, k)] > 1e-12 * cov_free[(k, k)] {
            stderr[sc.free[k]] = Some(cov[sc.free[k]][sc.free[k]].sqrt());
        } else {
            warnings.push(format!(
                "c{} is pinned by the active constraints: no interval",
                sc.free[k]
            ));
        }
    }
    let mut strong = Vec::new();
    for (a, &j) in sc.free.iter().enumerate() {
        for &l in sc.free.iter().skip(a + 1) {
            if let (Some(sj), Some(sl)) = (stderr[j], stderr[l]) {
                let r = cov[j][l] / (sj * sl);
                if r.abs() > 0.95 {
                    strong.push(format!("c{j}–c{l} {r:+.3}"));
                }
            }
        }
    }
    if !strong.is_empty() {
        warnings.push(format!(
            "|correlation| > 0.95: {} (the curve is better determined than its coefficients)",
            strong.join(", ")
        ));
    }
    let t975 = t_quantile(0.975, dof);
    if t975.is_none() {
        warnings.push(format!(
            "no intervals: Student t with {dof} dof unavailable"
        ));
    }
    Uncertainty {
        stderr,
        covariance: Some(cov),
        t975,
    }
}
