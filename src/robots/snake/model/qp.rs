//! The per-step friction problem: a box QP in the impulses, solved by a warm-started primal
//! active set with clarabel's interior-point method behind it (module docs of [`super`],
//! "Time-stepping", say why by hand).

use crate::error::{Error, Result};

/// Status of one friction "contact" (a link's tangential or normal direction) in the per-step
/// problem: its impulse strictly inside its bounds (stuck) or at one of them (sliding).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Bound {
    Free,
    Upper,
    Lower,
}

/// How a box QP was solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Solved {
    /// Active-set iterations (factorisations).
    pub(super) iterations: usize,
    /// Rank of the stuck contacts' rows (`None` when the fallback solved it).
    pub(super) rank: Option<usize>,
    pub(super) fallback: bool,
}

/// min ½λᵀAλ − bᵀλ over the box |λ_c| ≤ μ_c, with A = G·M̂⁻¹·Gᵀ positive semi-definite and
/// singular whenever more contacts stick than the body has degrees of freedom.
///
/// A primal active-set method, warm-started from the previous step's λ and statuses: each
/// iteration factors A on the free set with symmetric pivoting (dropping pivots that vanish, i.e.
/// rows that depend on others), takes the Newton step to the face's minimiser or, where the
/// gradient has a component along a null direction, moves along that zero-curvature direction
/// to the next bound; at a face's minimiser it frees the bound whose gradient has the wrong sign.
/// The objective never increases and the bound multipliers are the gradient itself, unique,
/// so non-unique stuck impulses cannot make it cycle the way a primal–dual active-set (semismooth
/// Newton) update does; degenerate zero steps still can, so it has an iteration cap and
/// [`solve_box_qp_clarabel`] behind it.
#[derive(Debug, Clone)]
pub(super) struct BoxQp {
    pub(super) m: usize,
    pub(super) lambda: Vec<f64>,
    pub(super) status: Vec<Bound>,
    pub(super) grad: Vec<f64>,
    pub(super) free: Vec<usize>,
    /// Pivoted Cholesky of A on the free set (row-major, |F| × |F|) and its pivot order.
    pub(super) fac: Vec<f64>,
    pub(super) perm: Vec<usize>,
    pub(super) rhs: Vec<f64>,
    pub(super) newton: Vec<f64>,
    pub(super) dir: Vec<f64>,
}

impl BoxQp {
    pub(super) fn new(m: usize) -> Self {
        BoxQp {
            m,
            lambda: vec![0.0; m],
            status: vec![Bound::Free; m],
            grad: vec![0.0; m],
            free: Vec::with_capacity(m),
            fac: vec![0.0; m * m],
            perm: Vec::with_capacity(m),
            rhs: vec![0.0; m],
            newton: vec![0.0; m],
            dir: vec![0.0; m],
        }
    }

    pub(super) fn gradient(&mut self, a: &[f64], b: &[f64]) {
        let m = self.m;
        for i in 0..m {
            let row = &a[i * m..(i + 1) * m];
            self.grad[i] = row
                .iter()
                .zip(&self.lambda)
                .map(|(x, l)| x * l)
                .sum::<f64>()
                - b[i];
        }
    }

    /// Factors A on the free set with symmetric pivoting; returns the rank.
    pub(super) fn factor(&mut self, a: &[f64]) -> usize {
        let (m, f) = (self.m, self.free.len());
        self.perm.clear();
        self.perm.extend_from_slice(&self.free);
        let s = &mut self.fac;
        for (i, &ci) in self.perm.iter().enumerate() {
            for (j, &cj) in self.perm.iter().enumerate() {
                s[i * f + j] = a[ci * m + cj];
            }
        }
        let big = (0..f).map(|i| s[i * f + i]).fold(0.0, f64::max);
        let tol = 1e-11 * big;
        for j in 0..f {
            let (mut best, mut bi) = (s[j * f + j], j);
            for i in j + 1..f {
                if s[i * f + i] > best {
                    (best, bi) = (s[i * f + i], i);
                }
            }
            // `<=` would let a NaN pivot through.
            if best.partial_cmp(&tol) != Some(std::cmp::Ordering::Greater) {
                return j;
            }
            if bi != j {
                self.perm.swap(j, bi);
                for k in 0..f {
                    s.swap(j * f + k, bi * f + k);
                }
                for k in 0..f {
                    s.swap(k * f + j, k * f + bi);
                }
            }
            let d = s[j * f + j].sqrt();
            s[j * f + j] = d;
            for i in j + 1..f {
                s[i * f + j] /= d;
            }
            for i in j + 1..f {
                let lij = s[i * f + j];
                for k in j + 1..=i {
                    s[i * f + k] -= lij * s[k * f + j];
                    s[k * f + i] = s[i * f + k];
                }
            }
        }
        f
    }

    /// Solves A_KK·x = rhs[..r] in place (K the first r pivots).
    pub(super) fn solve_kept(&mut self, r: usize) {
        let f = self.free.len();
        let (l, x) = (&self.fac, &mut self.rhs);
        for i in 0..r {
            let mut v = x[i];
            for k in 0..i {
                v -= l[i * f + k] * x[k];
            }
            x[i] = v / l[i * f + i];
        }
        for i in (0..r).rev() {
            let mut v = x[i];
            for k in i + 1..r {
                v -= l[k * f + i] * x[k];
            }
            x[i] = v / l[i * f + i];
        }
    }

    /// The largest step along `dir` (on the free set) that stays in the box, capped at `cap`,
    /// and the index that blocks it with the bound it meets.
    pub(super) fn ratio(&self, mu: &[f64], cap: f64) -> (f64, Option<(usize, Bound)>) {
        let (mut alpha, mut block) = (cap, None);
        for &c in &self.free {
            let d = self.dir[c];
            let (room, side) = if d > 0.0 {
                ((mu[c] - self.lambda[c]) / d, Bound::Upper)
            } else if d < 0.0 {
                ((-mu[c] - self.lambda[c]) / d, Bound::Lower)
            } else {
                continue;
            };
            let room = room.max(0.0);
            if room < alpha {
                (alpha, block) = (room, Some((c, side)));
            }
        }
        (alpha, block)
    }

    /// Solves the QP for `a` (m × m, row-major), `b`, bounds `mu`, stopping when gradients are
    /// below `tol`; `max_iter` caps the iterations. None when the cap is reached.
    pub(super) fn solve(
        &mut self,
        a: &[f64],
        b: &[f64],
        mu: &[f64],
        tol: f64,
        max_iter: usize,
    ) -> Option<(usize, usize)> {
        let m = self.m;
        for iter in 1..=max_iter {
            self.gradient(a, b);
            self.free.clear();
            self.free
                .extend((0..m).filter(|&c| self.status[c] == Bound::Free));
            let f = self.free.len();
            let r = self.factor(a);
            // Newton step on the kept pivots: p_K = −A_KK⁻¹·g_K.
            for i in 0..r {
                self.rhs[i] = -self.grad[self.perm[i]];
            }
            self.solve_kept(r);
            self.newton[..r].copy_from_slice(&self.rhs[..r]);
            // Reduced gradient along each dropped pivot's null direction.
            let mut worst: Option<(usize, f64)> = None;
            for jj in r..f {
                let j = self.perm[jj];
                let mut rho = self.grad[j];
                for (i, p) in self.newton[..r].iter().enumerate() {
                    rho += a[j * m + self.perm[i]] * p;
                }
                if rho.abs() > tol && worst.is_none_or(|(_, w)| rho.abs() > w.abs()) {
                    worst = Some((jj, rho));
                }
            }
            self.dir.iter_mut().for_each(|d| *d = 0.0);
            if let Some((jj, rho)) = worst {
                // Zero curvature: descend along n_j = e_j − A_KK⁻¹·A_Kj to the next bound.
                let j = self.perm[jj];
                let sj = -rho.signum();
                for i in 0..r {
                    self.rhs[i] = a[self.perm[i] * m + j];
                }
                self.solve_kept(r);
                for i in 0..r {
                    self.dir[self.perm[i]] = -sj * self.rhs[i];
                }
                self.dir[j] = sj;
                let (alpha, block) = self.ratio(mu, f64::INFINITY);
                // The box is bounded, so a direction with d_j ≠ 0 always meets a bound.
                let (c, side) = block?;
                for &k in &self.free {
                    self.lambda[k] += alpha * self.dir[k];
                }
                self.set_bound(c, side, mu);
                continue;
            }
            for i in 0..r {
                self.dir[self.perm[i]] = self.newton[i];
            }
            let (alpha, block) = self.ratio(mu, 1.0);
            for &k in &self.free {
                self.lambda[k] += alpha * self.dir[k];
            }
            if let Some((c, side)) = block {
                self.set_bound(c, side, mu);
                continue;
            }
            // At the face's minimiser: a bound whose gradient points inwards is released.
            self.gradient(a, b);
            let mut release: Option<(usize, f64)> = None;
            for c in 0..m {
                let wrong = match self.status[c] {
                    Bound::Free => continue,
                    Bound::Upper => self.grad[c],
                    Bound::Lower => -self.grad[c],
                };
                if wrong > tol && release.is_none_or(|(_, w)| wrong > w) {
                    release = Some((c, wrong));
                }
            }
            match release {
                Some((c, _)) => self.status[c] = Bound::Free,
                None => return Some((iter, r)),
            }
        }
        None
    }

    pub(super) fn set_bound(&mut self, c: usize, side: Bound, mu: &[f64]) {
        self.status[c] = side;
        self.lambda[c] = if side == Bound::Upper { mu[c] } else { -mu[c] };
    }

    /// Takes λ from another solver: statuses from which bounds it (nearly) touches.
    pub(super) fn adopt(&mut self, lambda: &[f64], mu: &[f64]) {
        for c in 0..self.m {
            let l = lambda[c].clamp(-mu[c], mu[c]);
            let near = 1e-7 * mu[c];
            if l >= mu[c] - near {
                self.set_bound(c, Bound::Upper, mu);
            } else if l <= -mu[c] + near {
                self.set_bound(c, Bound::Lower, mu);
            } else {
                self.status[c] = Bound::Free;
                self.lambda[c] = l;
            }
        }
    }
}

/// The fallback for [`BoxQp`]: the same QP by clarabel's interior-point method, which always
/// converges on a convex QP but neither warm-starts nor lands exactly on the bounds.
pub(super) fn solve_box_qp_clarabel(a: &[f64], b: &[f64], mu: &[f64]) -> Result<Vec<f64>> {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{
        DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
    };
    let m = mu.len();
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for j in 0..m {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(a[i * m + j]);
        }
        colptr.push(rowval.len());
    }
    let p_mat = CscMatrix::new(m, m, colptr, rowval, nzval);
    // λ ≤ μ and −λ ≤ μ.
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for j in 0..m {
        rowval.extend([j, m + j]);
        nzval.extend([1.0, -1.0]);
        colptr.push(rowval.len());
    }
    let a_mat = CscMatrix::new(2 * m, m, colptr, rowval, nzval);
    let q: Vec<f64> = b.iter().map(|x| -x).collect();
    let bounds: Vec<f64> = mu.iter().chain(mu).copied().collect();
    let cones: [SupportedConeT<f64>; 1] = [NonnegativeConeT(2 * m)];
    let settings = DefaultSettings {
        verbose: false,
        tol_gap_abs: 1e-14,
        tol_gap_rel: 1e-12,
        tol_feas: 1e-12,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p_mat, &q, &a_mat, &bounds, &cones, settings)
        .map_err(|e| Error::Invalid(format!("snake: friction QP setup failed: {e}")))?;
    solver.solve();
    let status = solver.solution.status;
    if !matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
        return Err(Error::Integration {
            t: f64::NAN,
            reason: format!("friction QP: clarabel stopped with status {status:?}"),
        });
    }
    Ok(solver.solution.x.clone())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A random degenerate box QP: A = Gᵀ·G-type with more contacts than rank.
    fn random_qp(seed: u64, m: usize, rank: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let g: Vec<f64> = (0..m * rank).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut a = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..m {
                a[i * m + j] = (0..rank).map(|k| g[i * rank + k] * g[j * rank + k]).sum();
            }
        }
        let b: Vec<f64> = (0..m).map(|_| rng.random_range(-2.0..2.0)).collect();
        let mu: Vec<f64> = (0..m).map(|_| rng.random_range(0.1..1.0)).collect();
        (a, b, mu)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        /// The active-set solution satisfies the box QP's optimality conditions exactly (to
        /// rounding) and agrees with clarabel's objective, warm-started or cold.
        #[test]
        fn box_qp_meets_its_optimality_conditions(seed in any::<u64>(), rank in 1usize..=7) {
            let m = 10;
            let (a, b, mu) = random_qp(seed, m, rank);
            let mut qp = BoxQp::new(m);
            let (iters, _) = qp.solve(&a, &b, &mu, 1e-12, 4 * m + 10).expect("converged");
            prop_assert!(iters >= 1);
            qp.gradient(&a, &b);
            for (c, &muc) in mu.iter().enumerate() {
                let (l, g) = (qp.lambda[c], qp.grad[c]);
                prop_assert!(l.abs() <= muc);
                match qp.status[c] {
                    Bound::Free => prop_assert!(g.abs() < 1e-10, "free {c}: grad {g:e}"),
                    Bound::Upper => prop_assert!(l == muc && g <= 1e-10),
                    Bound::Lower => prop_assert!(l == -muc && g >= -1e-10),
                }
            }
            let obj = |l: &[f64]| {
                let mut o = 0.0;
                for i in 0..m {
                    o -= b[i] * l[i];
                    for j in 0..m {
                        o += 0.5 * l[i] * a[i * m + j] * l[j];
                    }
                }
                o
            };
            let reference = solve_box_qp_clarabel(&a, &b, &mu).unwrap();
            prop_assert!(obj(&qp.lambda) <= obj(&reference) + 1e-8);
            // Warm start from a solution of a perturbed problem converges as well.
            let b2: Vec<f64> = b.iter().map(|x| 0.9 * x + 0.05).collect();
            prop_assert!(qp.solve(&a, &b2, &mu, 1e-12, 4 * m + 10).is_some());
        }
    }

    #[test]
    fn fallback_answer_is_polished_onto_the_bounds() {
        // The path a stalled step takes: clarabel's interior-point answer, adopted and finished
        // by the active set, lands on the same solution with impulses exactly on their bounds.
        let mut polished = 0;
        for seed in 0..20 {
            let (a, b, mu) = random_qp(seed, 10, 6);
            let mut cold = BoxQp::new(10);
            cold.solve(&a, &b, &mu, 1e-12, 50).unwrap();
            let lambda = solve_box_qp_clarabel(&a, &b, &mu).unwrap();
            let mut qp = BoxQp::new(10);
            qp.adopt(&lambda, &mu);
            let (iters, _) = qp.solve(&a, &b, &mu, 1e-12, 50).expect("polished");
            polished += usize::from(iters <= 2);
            for (c, &bound) in mu.iter().enumerate() {
                assert_eq!(qp.status[c], cold.status[c], "seed {seed}, contact {c}");
                if qp.status[c] != Bound::Free {
                    assert_eq!(qp.lambda[c].abs(), bound);
                }
            }
        }
        // Mostly the adopted statuses are already right: one solve and one check.
        assert!(polished >= 15, "{polished} of 20");
    }
}
