//! The finite-difference Jacobian of the bounded Levenberg–Marquardt: a residual's own
//! Jacobian when it supplies one, else forward (or central) differences per column, kept inside
//! the box and retried on the other side or with a smaller step when an evaluation fails; the
//! columns are computed in parallel and assembled in index order (the parent module's docs give
//! the step sizes).
//!
//! Hand-written because no crate differentiates inside a box around failing evaluations.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::{eval_checked, Counts, Residuals};

/// Finite-difference Jacobian of one residual function inside one box.
pub(super) struct FiniteDiff<'a> {
    pub(super) f: &'a dyn Residuals,
    pub(super) lower: &'a [f64],
    pub(super) upper: &'a [f64],
    pub(super) typ: &'a [f64],
    pub(super) central: bool,
    pub(super) rel_step: Option<f64>,
}

/// One column's outcome: the derivative (or `None`) and the evaluations spent on it.
struct Column {
    values: Option<Vec<f64>>,
    evaluations: usize,
    failed: usize,
}

impl FiniteDiff<'_> {
    /// The `n × p` Jacobian at `x`; on failure of a column, the matrix with that column zero and
    /// the index of the first such column.
    pub(super) fn jacobian(
        &self,
        x: &[f64],
        r: &DVector<f64>,
        counts: &mut Counts,
    ) -> Result<DMatrix<f64>, (DMatrix<f64>, usize)> {
        let n = r.len();
        let p = x.len();
        if let Some(analytic) = self.f.jacobian(x) {
            counts.evaluations += 1;
            match analytic {
                Ok(j) if j.shape() == (n, p) && j.iter().all(|v| v.is_finite()) => return Ok(j),
                _ => counts.failed_evaluations += 1,
            }
        }
        let columns: Vec<Column> = (0..p)
            .into_par_iter()
            .map(|j| self.column(x, r.as_slice(), j))
            .collect();
        let mut jac = DMatrix::zeros(n, p);
        let mut failed_param = None;
        for (j, col) in columns.into_iter().enumerate() {
            counts.evaluations += col.evaluations;
            counts.failed_evaluations += col.failed;
            match col.values {
                Some(v) => jac.set_column(j, &DVector::from_vec(v)),
                None => {
                    failed_param.get_or_insert(j);
                }
            }
        }
        match failed_param {
            None => Ok(jac),
            Some(j) => Err((jac, j)),
        }
    }

    fn column(&self, x: &[f64], r: &[f64], j: usize) -> Column {
        let n = r.len();
        let (l, u, xj) = (self.lower[j], self.upper[j], x[j]);
        let mut col = Column {
            values: None,
            evaluations: 0,
            failed: 0,
        };
        if l == u {
            col.values = Some(vec![0.0; n]);
            return col;
        }
        let scale = xj.abs().max(self.typ[j]);
        let mut xt = x.to_vec();
        let mut eval_at = |value: f64, col: &mut Column| -> Option<Vec<f64>> {
            xt[j] = value;
            col.evaluations += 1;
            match eval_checked(self.f, &xt, n) {
                Ok(v) => Some(v.as_slice().to_vec()),
                Err(_) => {
                    col.failed += 1;
                    None
                }
            }
        };
        if self.central {
            let h = f64::EPSILON.cbrt() * scale;
            let (hi, lo) = (xj + h, xj - h);
            if hi <= u && lo >= l && hi > lo {
                if let (Some(rp), Some(rm)) = (eval_at(hi, &mut col), eval_at(lo, &mut col)) {
                    let d = hi - lo;
                    let v: Vec<f64> = rp.iter().zip(&rm).map(|(a, b)| (a - b) / d).collect();
                    if v.iter().all(|e| e.is_finite()) {
                        col.values = Some(v);
                        return col;
                    }
                }
            }
        }
        let h = self.rel_step.unwrap_or(f64::EPSILON.sqrt()) * scale;
        let room_up = u - xj;
        let room_down = xj - l;
        let prefer_up = room_up >= h || (room_down < h && room_up >= room_down);
        let sides: [f64; 2] = if prefer_up { [1.0, -1.0] } else { [-1.0, 1.0] };
        for hh in [h, 1e-2 * h] {
            for side in sides {
                let room = if side > 0.0 { room_up } else { room_down };
                let step = hh.min(room);
                if step.is_nan() || step <= 0.0 {
                    continue;
                }
                let target = (xj + side * step).clamp(l, u);
                let actual = target - xj;
                if actual == 0.0 {
                    continue;
                }
                if let Some(rt) = eval_at(target, &mut col) {
                    let v: Vec<f64> = rt.iter().zip(r).map(|(a, b)| (a - b) / actual).collect();
                    if v.iter().all(|e| e.is_finite()) {
                        col.values = Some(v);
                        return col;
                    }
                }
            }
        }
        col
    }
}
