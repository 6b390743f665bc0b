//! The scaled convex QP of the free-bending cubic at one knee assignment: design scaling,
//! clarabel, the cutting-plane rounds that make `f′ ≥ ε` exact between grid nodes, and the
//! polish onto the detected active set (see the parent module's docs for the formulation).
//!
//! Hand-written because no crate offers shape-constrained polynomial regression; clarabel
//! solves the QP, nalgebra the small dense systems around it.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};
use crate::robots::rolling::model::bending::{interior_vertex, slope_minimum};

/// Most cutting-plane rounds after the grid solve; each adds the exact minimiser of `f′`.
const MAX_REFINE_ROUNDS: usize = 8;

/// The scaled QP: unknowns `y_k`, one per free coefficient `c_{free[k]}`.
pub(super) struct Scaled {
    /// Coefficient index (0…3) of each unknown.
    pub(super) free: Vec<usize>,
    /// Curvature scale κmax (1/m).
    pub(super) kappa_scale: f64,
    /// Pressure scale (Pa).
    pub(super) p_scale: f64,
    /// Weighted norm of each design column in `u = κ/κmax`.
    col_norm: Vec<f64>,
    /// Design matrix `u^j / col_norm` (rows: the points above the knee).
    pub(super) x: DMatrix<f64>,
    /// Targets `(P − c0_fixed)/p_scale`.
    t: DVector<f64>,
    /// Weights of the used points.
    pub(super) w: DVector<f64>,
}

impl Scaled {
    /// Factor with `c_{free[k]} = factor(k)·y_k`.
    pub(super) fn factor(&self, k: usize) -> f64 {
        let j = self.free[k];
        self.p_scale / (self.col_norm[k] * self.kappa_scale.powi(j as i32))
    }

    /// Normalised row `a` and bound `b` of `f′(κ) ≥ ε` written as `a·y ≤ b`.
    pub(super) fn slope_row(&self, kappa: f64, eps: f64) -> (Vec<f64>, f64) {
        let u = kappa / self.kappa_scale;
        // f′(κ) = (p_scale/κmax)·Σ_k j·u^{j−1}/col_norm_k · y_k.
        let g: Vec<f64> = self
            .free
            .iter()
            .zip(&self.col_norm)
            .map(|(&j, &d)| {
                if j == 0 {
                    0.0
                } else {
                    j as f64 * u.powi(j as i32 - 1) / d
                }
            })
            .collect();
        let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        let bound = eps * self.kappa_scale / self.p_scale;
        (g.iter().map(|v| -v / norm).collect(), -bound / norm)
    }

    /// Coefficients c0…c3 from the unknowns (`c0_fixed` where c0 is not free).
    pub(super) fn coefficients(&self, y: &[f64], c0_fixed: f64) -> [f64; 4] {
        let mut c = [c0_fixed, 0.0, 0.0, 0.0];
        for (k, (&j, &yk)) in self.free.iter().zip(y).enumerate() {
            c[j] = self.factor(k) * yk;
        }
        c
    }
}

/// One data point: curvature (1/m), pressure (Pa), weight.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pt {
    pub(super) k: f64,
    pub(super) p: f64,
    pub(super) w: f64,
}

/// How c0 enters one QP.
#[derive(Debug, Clone, Copy)]
pub(super) enum C0 {
    /// Held at this value (Pa).
    Fixed(f64),
    /// Free and unbounded (no point below the knee).
    Free,
}

/// One solved QP: the cubic through the points above the knee.
pub(super) struct Solved {
    pub(super) sc: Scaled,
    pub(super) h: DMatrix<f64>,
    q: DVector<f64>,
    y: Vec<f64>,
    pub(super) c: [f64; 4],
    pub(super) min_slope: (f64, f64),
    rows: Vec<Vec<f64>>,
    bounds: Vec<f64>,
    /// The points above the knee: `(κ, P, w)`.
    pub(super) used: Vec<(f64, f64, f64)>,
    /// The assignment, per input point: at or below the knee.
    pub(super) below: Vec<bool>,
    c0: C0,
}

impl Solved {
    /// The pressure residuals `P − f(κ)` of the points above the knee (Pa).
    pub(super) fn residuals(&self) -> Vec<f64> {
        let [c0, c1, c2, c3] = self.c;
        self.used
            .iter()
            .map(|&(k, p, _)| p - (c0 + k * (c1 + k * (c2 + k * c3))))
            .collect()
    }

    /// The weighted pressure cost `Σ wᵢ (Pᵢ − f(κᵢ))²` above the knee (Pa²).
    pub(super) fn cost(&self) -> f64 {
        self.residuals()
            .iter()
            .zip(&self.used)
            .map(|(r, u)| u.2 * r * r)
            .sum()
    }

    /// The fixed c0 (Pa), or 0 when c0 is an unknown.
    fn c0_fixed(&self) -> f64 {
        match self.c0 {
            C0::Fixed(v) => v,
            C0::Free => 0.0,
        }
    }
}

/// Fits the cubic to the points with `below[i] == false` (a convex QP).
pub(super) fn solve_split(
    pts: &[Pt],
    below: &[bool],
    c0: C0,
    eps: f64,
    grid: usize,
) -> Result<Solved> {
    let used: Vec<(f64, f64, f64)> = pts
        .iter()
        .zip(below)
        .filter(|(_, &b)| !b)
        .map(|(pt, _)| (pt.k, pt.p, pt.w))
        .collect();
    let (free, c0_fixed) = match c0 {
        C0::Fixed(v) => (vec![1, 2, 3], v),
        C0::Free => (vec![0, 1, 2, 3], 0.0),
    };
    let sc = build_scaled(&used, free, c0_fixed);
    let h = sc.x.transpose() * DMatrix::from_diagonal(&sc.w) * &sc.x;
    let q = -(sc.x.transpose() * sc.w.component_mul(&sc.t));

    // Constraint rows a·y ≤ b: f′ ≥ ε on a grid of [0, κmax].
    let kappa_max = sc.kappa_scale;
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut bounds: Vec<f64> = Vec::new();
    for i in 0..grid {
        let kappa = kappa_max * i as f64 / (grid - 1) as f64;
        let (a, b) = sc.slope_row(kappa, eps);
        rows.push(a);
        bounds.push(b);
    }

    // Typical slope of the data: tolerances on f′ are relative to it (or to ε if larger).
    let slope_scale = eps.max(sc.p_scale / kappa_max);
    // When the unconstrained least-squares cubic already satisfies f′ ≥ ε (checked exactly),
    // it is the QP's solution: a 4 × 4 solve instead of an interior-point run. The knee profile
    // evaluates hundreds of fits, most of them of this kind.
    let unconstrained = h
        .clone()
        .cholesky()
        .map(|ch| ch.solve(&(-&q)))
        .map(|v| v.as_slice().to_vec())
        .filter(|v| v.iter().all(|x| x.is_finite()));
    let mut y = match unconstrained {
        Some(v) if slope_minimum(&sc.coefficients(&v, c0_fixed), kappa_max).1 >= eps => v,
        _ => solve_qp(&h, q.as_slice(), &rows, &bounds)?,
    };
    let mut c = sc.coefficients(&y, c0_fixed);
    let mut min_slope = slope_minimum(&c, kappa_max);
    for _ in 0..MAX_REFINE_ROUNDS {
        if min_slope.1 >= eps - 1e-9 * slope_scale {
            break;
        }
        let (a, b) = sc.slope_row(min_slope.0, eps);
        rows.push(a);
        bounds.push(b);
        y = solve_qp(&h, q.as_slice(), &rows, &bounds)?;
        c = sc.coefficients(&y, c0_fixed);
        min_slope = slope_minimum(&c, kappa_max);
    }
    Ok(Solved {
        sc,
        h,
        q,
        y,
        c,
        min_slope,
        rows,
        bounds,
        used,
        below: below.to_vec(),
        c0,
    })
}

/// Detects the active set of a solved QP exactly and polishes the solution on it; returns the
/// active constraints as `(row, bound, description)`.
pub(super) fn finish(s: &mut Solved, eps: f64) -> Vec<(Vec<f64>, f64, String)> {
    let kappa_max = s.sc.kappa_scale;
    let slope_scale = eps.max(s.sc.p_scale / kappa_max);
    let active_tol = 1e-6 * slope_scale;
    let mut active: Vec<(Vec<f64>, f64, String)> = Vec::new();
    let candidates: Vec<f64> = match interior_vertex(&s.c, kappa_max) {
        Some(v) => vec![v],
        None => vec![0.0, kappa_max],
    };
    for k in candidates {
        if slope_at(&s.c, k) <= eps + active_tol {
            let (a, b) = s.sc.slope_row(k, eps);
            active.push((a, b, format!("f′ = ε at κ = {k:.6e} 1/m")));
        }
    }
    if let Some(yp) = polish(&s.h, s.q.as_slice(), &s.y, &active, &s.rows, &s.bounds) {
        let cp = s.sc.coefficients(&yp, s.c0_fixed());
        let mp = slope_minimum(&cp, kappa_max);
        if mp.1 >= eps - 1e-9 * slope_scale {
            s.c = cp;
            s.min_slope = mp;
            s.y = yp;
        }
    }
    active
}

/// `f′(κ)` of coefficients `c`.
pub(super) fn slope_at(c: &[f64; 4], k: f64) -> f64 {
    c[1] + k * (2.0 * c[2] + 3.0 * k * c[3])
}

/// Exact minimiser of `½yᵀHy + qᵀy` with the active constraints as equalities `a·y = b`.
///
/// An interior-point solution sits a little inside its active constraints (slack ~1e-9 in scaled
/// units); solving the equality-constrained problem removes that. The result is kept only when it
/// satisfies every constraint row and its objective is not worse than the interior point's.
fn polish(
    h: &DMatrix<f64>,
    q: &[f64],
    y: &[f64],
    active: &[(Vec<f64>, f64, String)],
    rows: &[Vec<f64>],
    bounds: &[f64],
) -> Option<Vec<f64>> {
    let n = h.ncols();
    let m = active.len();
    let q = DVector::from_column_slice(q);
    let y0 = DVector::from_column_slice(y);
    // KKT system [H Aᵀ; A 0]·[y; λ] = [−q; b]; LU with pivoting, None when singular.
    let mut kkt = DMatrix::<f64>::zeros(n + m, n + m);
    let mut rhs = DVector::<f64>::zeros(n + m);
    kkt.view_mut((0, 0), (n, n)).copy_from(h);
    rhs.rows_mut(0, n).copy_from(&(-&q));
    for (i, (a, b, _)) in active.iter().enumerate() {
        for (j, &v) in a.iter().enumerate() {
            kkt[(n + i, j)] = v;
            kkt[(j, n + i)] = v;
        }
        rhs[n + i] = *b;
    }
    let sol = kkt.lu().solve(&rhs)?;
    let yp = sol.rows(0, n).into_owned();
    if !yp.iter().all(|v| v.is_finite()) {
        return None;
    }
    let feasible = rows.iter().zip(bounds).all(|(a, &b)| {
        let ay: f64 = a.iter().zip(yp.iter()).map(|(a, y)| a * y).sum();
        ay <= b + 1e-9 * (1.0 + b.abs())
    });
    let objective = |v: &DVector<f64>| 0.5 * v.dot(&(h * v)) + q.dot(v);
    let (f0, fp) = (objective(&y0), objective(&yp));
    (feasible && fp <= f0 + 1e-12 * (1.0 + f0.abs())).then(|| yp.as_slice().to_vec())
}

/// Builds the scaled design for the used points `(κ, P, w)` (at least one, some κ > 0).
pub(super) fn build_scaled(used: &[(f64, f64, f64)], free: Vec<usize>, c0_fixed: f64) -> Scaled {
    let kappa_scale = used.iter().map(|u| u.0).fold(0.0, f64::max);
    let p_max = used
        .iter()
        .map(|u| (u.1 - c0_fixed).abs())
        .fold(0.0, f64::max);
    let p_scale = if p_max > 0.0 { p_max } else { 1.0 };
    let n = used.len();
    let raw = DMatrix::from_fn(n, free.len(), |i, k| {
        (used[i].0 / kappa_scale).powi(free[k] as i32)
    });
    let w = DVector::from_iterator(n, used.iter().map(|u| u.2));
    let col_norm: Vec<f64> = raw
        .column_iter()
        .map(|col| {
            col.iter()
                .zip(w.iter())
                .map(|(x, w)| w * x * x)
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    let x = DMatrix::from_fn(n, free.len(), |i, k| raw[(i, k)] / col_norm[k]);
    let t = DVector::from_iterator(n, used.iter().map(|u| (u.1 - c0_fixed) / p_scale));
    Scaled {
        free,
        kappa_scale,
        p_scale,
        col_norm,
        x,
        t,
        w,
    }
}

/// Solves `min ½yᵀHy + qᵀy` s.t. `rows·y ≤ bounds` with clarabel.
fn solve_qp(h: &DMatrix<f64>, q: &[f64], rows: &[Vec<f64>], bounds: &[f64]) -> Result<Vec<f64>> {
    let n = h.ncols();
    let m = rows.len();
    // Upper triangle of H, column by column (CSC).
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..n {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(h[(i, j)]);
        }
        colptr.push(rowval.len());
    }
    let p_mat = CscMatrix::new(n, n, colptr, rowval, nzval);
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..n {
        for (i, row) in rows.iter().enumerate() {
            let v = row[j];
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    let a_mat = CscMatrix::new(m, n, colptr, rowval, nzval);
    let cones: [SupportedConeT<f64>; 1] = [NonnegativeConeT(m)];
    let settings = DefaultSettings {
        verbose: false,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p_mat, q, &a_mat, bounds, &cones, settings)
        .map_err(|e| Error::Invalid(format!("free-bending cubic: clarabel setup failed: {e}")))?;
    solver.solve();
    let status = solver.solution.status;
    if status != SolverStatus::Solved {
        return Err(Error::Invalid(format!(
            "free-bending cubic: clarabel stopped with status {status:?} after {} iterations",
            solver.solution.iterations
        )));
    }
    Ok(solver.solution.x.clone())
}
