//! One time step (module docs of [`super`], "Time-stepping"): Moreau's midpoint scheme with
//! the friction impulses from the box QP, and the small Cholesky factorisation it runs on.

use super::kinematics::{assemble_step, contact_rows, Kinematics, Phys, V2};
use super::qp::{solve_box_qp_clarabel, BoxQp, Solved};
use super::{Snake, StepStats, G};
use crate::error::{Error, Result};

/// One step of the time-stepping (see the module doc): the workspace of a run.
pub(super) struct Stepper {
    pub(super) phys: Phys<f64>,
    pub(super) h: f64,
    pub(super) dof: usize,
    pub(super) kin: Kinematics,
    pub(super) chat: Vec<V2>,
    pub(super) fk: Vec<V2>,
    pub(super) suffix: Vec<V2>,
    /// M̂ (then its Cholesky factor), the step's impulse, the midpoint and the free velocity.
    pub(super) mhat: Vec<f64>,
    pub(super) impulse: Vec<f64>,
    pub(super) qm: Vec<f64>,
    pub(super) vstar: Vec<f64>,
    pub(super) push: Vec<f64>,
    /// Contacts (link, normal?), their rows g_c = d_cᵀ·J_k (stored as Gᵀ, dof × nc), L⁻¹·Gᵀ,
    /// the dual Hessian A = G·M̂⁻¹·Gᵀ, b = G·v*, the impulse bounds μ_c = h·m·g·U.
    pub(super) contacts: Vec<(usize, bool)>,
    pub(super) rows: Vec<f64>,
    pub(super) w: Vec<f64>,
    pub(super) a: Vec<f64>,
    pub(super) b: Vec<f64>,
    pub(super) mu: Vec<f64>,
    pub(super) qp: BoxQp,
    /// The rank of the stuck contacts' rows in the last step's solution (`None` when the
    /// fallback's answer could not be polished, so the factor on the free set is stale).
    pub(super) rank: Option<usize>,
    pub(super) stats: StepStats,
}

impl Stepper {
    pub(super) fn new(s: &Snake, h: f64) -> Self {
        let n = s.n_links;
        let dof = n + 2;
        let mut contacts = Vec::with_capacity(2 * n);
        let mut mu = Vec::with_capacity(2 * n);
        for k in 0..n {
            for (normal, u) in [(false, s.ut), (true, s.un)] {
                if u > 0.0 {
                    contacts.push((k, normal));
                    mu.push(h * s.m * G * u);
                }
            }
        }
        let nc = contacts.len();
        Stepper {
            phys: Phys::of(s),
            h,
            dof,
            kin: Kinematics::new(n),
            chat: vec![[0.0; 2]; n],
            fk: vec![[0.0; 2]; n],
            suffix: vec![[0.0; 2]; n + 1],
            mhat: vec![0.0; dof * dof],
            impulse: vec![0.0; dof],
            qm: vec![0.0; dof],
            vstar: vec![0.0; dof],
            push: vec![0.0; dof],
            contacts,
            rows: vec![0.0; nc * dof],
            w: vec![0.0; nc * dof],
            a: vec![0.0; nc * nc],
            b: vec![0.0; nc],
            mu,
            qp: BoxQp::new(nc),
            rank: None,
            stats: StepStats::default(),
        }
    }

    /// Advances (q, v) by one step from `t` with the segments' mean actuator torques `torque`.
    pub(super) fn step(
        &mut self,
        t: f64,
        q: &mut [f64],
        v: &mut [f64],
        torque: &[f64],
    ) -> Result<()> {
        let (dof, h) = (self.dof, self.h);
        for k in 0..dof {
            self.qm[k] = q[k] + 0.5 * h * v[k];
        }
        assemble_step(
            &self.phys,
            h,
            &mut self.kin,
            &mut self.chat,
            &mut self.fk,
            &mut self.suffix,
            &self.qm,
            v,
            torque,
            &mut self.mhat,
            &mut self.impulse,
        );
        if !cholesky(&mut self.mhat, dof) {
            return Err(Error::Integration {
                t,
                reason: "mass matrix is not positive definite".to_string(),
            });
        }
        self.vstar.copy_from_slice(&self.impulse);
        cholesky_solve(&self.mhat, dof, &mut self.vstar);
        for (vs, vi) in self.vstar.iter_mut().zip(v.iter()) {
            *vs += vi;
        }
        let nc = self.contacts.len();
        if nc > 0 && self.friction(t)? {
            self.vstar.iter_mut().for_each(|x| *x = 0.0);
        } else if nc > 0 {
            // v⁺ = v* − M̂⁻¹·Gᵀλ.
            let (lam, push) = (&self.qp.lambda, &mut self.push);
            for (p, gi) in push.iter_mut().zip(self.rows.chunks_exact(nc)) {
                *p = gi.iter().zip(lam).map(|(g, l)| g * l).sum();
            }
            cholesky_solve(&self.mhat, dof, push);
            for (vs, p) in self.vstar.iter_mut().zip(push.iter()) {
                *vs -= p;
            }
        }
        v.copy_from_slice(&self.vstar);
        for k in 0..dof {
            q[k] = self.qm[k] + 0.5 * h * v[k];
        }
        if !v.iter().chain(q.iter()).all(|x| x.is_finite()) {
            return Err(Error::Integration {
                t,
                reason: "non-finite state".to_string(),
            });
        }
        self.stats.steps += 1;
        Ok(())
    }

    /// Builds the friction problem at the midpoint and solves it into `qp.lambda`. True when
    /// the stuck contacts' rows have full rank: then v⁺ = 0 exactly, not merely to rounding.
    pub(super) fn friction(&mut self, t: f64) -> Result<bool> {
        let dof = self.dof;
        let nc = self.contacts.len();
        contact_rows(&self.kin, &self.chat, &self.contacts, &mut self.rows);
        let gt = &self.rows;
        // Forward substitution with the factor of M̂ (reciprocal diagonal), all columns at once.
        let l = &self.mhat;
        for i in 0..dof {
            let (done, rest) = self.w.split_at_mut(i * nc);
            let wi = &mut rest[..nc];
            wi.copy_from_slice(&gt[i * nc..(i + 1) * nc]);
            for (k, wk) in done.chunks_exact(nc).enumerate() {
                let lik = l[i * dof + k];
                for (x, y) in wi.iter_mut().zip(wk) {
                    *x -= lik * y;
                }
            }
            let d = l[i * dof + i];
            wi.iter_mut().for_each(|x| *x *= d);
        }
        // A = WᵀW as a sum of outer products, and b = G·v*.
        self.a.iter_mut().for_each(|x| *x = 0.0);
        self.b.iter_mut().for_each(|x| *x = 0.0);
        for (wi, (gi, vi)) in self
            .w
            .chunks_exact(nc)
            .zip(gt.chunks_exact(nc).zip(&self.vstar))
        {
            // Whole rows, not the triangle: fixed-length loops the compiler vectorises.
            for (row, wc) in self.a.chunks_exact_mut(nc).zip(wi) {
                for (x, we) in row.iter_mut().zip(wi) {
                    *x += wc * we;
                }
            }
            for (bc, g) in self.b.iter_mut().zip(gi) {
                *bc += g * vi;
            }
        }
        let scale = self
            .b
            .iter()
            .map(|x| x.abs())
            .chain((0..nc).map(|c| self.a[c * nc + c] * self.mu[c]))
            .fold(0.0, f64::max);
        let tol = 1e-12 * scale;
        let cap = 4 * nc + 10;
        let solved = match self.qp.solve(&self.a, &self.b, &self.mu, tol, cap) {
            Some((iterations, rank)) => Solved {
                iterations,
                rank: Some(rank),
                fallback: false,
            },
            None => {
                let lambda =
                    solve_box_qp_clarabel(&self.a, &self.b, &self.mu).map_err(|e| match e {
                        Error::Integration { reason, .. } => Error::Integration { t, reason },
                        e => e,
                    })?;
                self.qp.adopt(&lambda, &self.mu);
                // Polish from there: the statuses are right, so the active set finishes it.
                match self.qp.solve(&self.a, &self.b, &self.mu, tol, cap) {
                    Some((iterations, rank)) => Solved {
                        iterations: cap + iterations,
                        rank: Some(rank),
                        fallback: true,
                    },
                    None => {
                        self.qp.adopt(&lambda, &self.mu);
                        self.qp.lambda.copy_from_slice(&lambda);
                        Solved {
                            iterations: 2 * cap,
                            rank: None,
                            fallback: true,
                        }
                    }
                }
            }
        };
        self.rank = solved.rank;
        self.stats.iterations += solved.iterations;
        self.stats.fallbacks += usize::from(solved.fallback);
        Ok(solved.rank == Some(dof))
    }
}

/// Cholesky factorisation A = L·Lᵀ in place of the symmetric n × n `a` (flat, n² long): L in
/// the lower triangle by rows, the reciprocals of its diagonal on the diagonal. False unless A
/// is positive definite. Hand-written: nalgebra's dynamic-size Cholesky and triangular solves
/// cost about four times as much at n = 7, and the snake does one per evaluation.
pub(super) fn cholesky(a: &mut [f64], n: usize) -> bool {
    for i in 0..n {
        for j in 0..=i {
            let (head, row_i) = a.split_at_mut(i * n);
            let row_j: &[f64] = if j == i { row_i } else { &head[j * n..] };
            let mut sum = row_i[j];
            for k in 0..j {
                sum -= row_i[k] * row_j[k];
            }
            if j == i {
                if !(sum > 0.0 && sum.is_finite()) {
                    return false;
                }
                row_i[i] = 1.0 / sum.sqrt();
            } else {
                row_i[j] = sum * row_j[j];
            }
        }
    }
    true
}

/// Solves A·x = b in place with the factor from [`cholesky`].
pub(super) fn cholesky_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let row = &l[i * n..i * n + i];
        let s: f64 = row.iter().zip(&b[..i]).map(|(a, x)| a * x).sum();
        b[i] = (b[i] - s) * l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s * l[i * n + i];
    }
}

#[cfg(test)]
mod tests {
    use super::super::actuators::Actuators;
    use super::super::gait::Drive;
    use super::super::kinematics::Kinematics;
    use super::super::qp::Bound;
    use super::super::tests::default_snake;
    use super::super::PSI;
    use super::*;

    /// Steps (q, v) for `duration` s with steps of `h` and the actuators off.
    fn free_run(s: &Snake, q: &mut [f64], v: &mut [f64], duration: f64, h: f64) -> StepStats {
        let steps = (duration / h).round() as usize;
        let mut st = Stepper::new(s, h);
        let torque = vec![0.0; s.n_links - 1];
        for i in 0..steps {
            st.step(i as f64 * h, q, v, &torque).unwrap();
        }
        st.stats
    }

    /// Kinetic + elastic energy, linear momentum and angular momentum about the origin, from the
    /// link velocities (not from the mass matrix the stepping assembles).
    fn invariants(s: &Snake, q: &[f64], qd: &[f64]) -> (f64, [f64; 2], f64) {
        let mut k = Kinematics::new(s.n_links);
        k.update(s.l1, s.l2, q, qd);
        let (mut e, mut p, mut l) = (0.0, [0.0, 0.0], 0.0);
        for i in 0..s.n_links {
            let (r, v, w) = (k.pos[i], k.vel[i], qd[2 + i]);
            e += 0.5 * s.m * (v[0] * v[0] + v[1] * v[1]) + 0.5 * s.j * w * w;
            p[0] += s.m * v[0];
            p[1] += s.m * v[1];
            l += s.m * (r[0] * v[1] - r[1] * v[0]) + s.j * w;
        }
        for i in 0..s.n_links - 1 {
            let dth = q[2 + i] - q[3 + i];
            e += 0.5 * s.ei * dth * dth / s.l2;
        }
        (e, p, l)
    }

    /// A bent, moving initial state: q = (x₀, y₀, θ…) and q̇.
    fn moving_state(s: &Snake) -> (Vec<f64>, Vec<f64>) {
        let n = s.n_links;
        let (mut q, mut v) = (vec![0.0; n + 2], vec![0.0; n + 2]);
        q[0] = 0.01;
        q[1] = -0.02;
        v[0] = 0.03;
        v[1] = -0.01;
        for k in 0..n {
            q[2 + k] = 0.4 * (k as f64 * 1.3).sin();
            v[2 + k] = 2.0 * (k as f64 * 0.7 + 0.3).cos();
        }
        (q, v)
    }

    /// Largest relative changes of energy, momentum and angular momentum over `duration` s.
    fn drift(s: &Snake, h: f64, duration: f64) -> (f64, f64, f64) {
        let (mut q, mut v) = moving_state(s);
        let (e0, p0, l0) = invariants(s, &q, &v);
        free_run(s, &mut q, &mut v, duration, h);
        let (e1, p1, l1) = invariants(s, &q, &v);
        let pn = p0[0].hypot(p0[1]);
        (
            (e1 - e0).abs() / e0,
            (p1[0] - p0[0]).hypot(p1[1] - p0[1]) / pn,
            (l1 - l0).abs() / l0.abs().max(pn * 0.1),
        )
    }

    #[test]
    fn energy_and_momentum_without_friction_hold_to_first_order() {
        // The scheme is first order for the frictionless body too (the velocity-quadratic
        // forces are taken at the step's initial velocity): the drifts over 3 s of a fast,
        // strongly bent motion (link speeds ≈ 0.4 m/s, θ̇ up to 2 rad/s) halve with h.
        for l1 in [0.0, 0.01] {
            let s = Snake {
                ut: 0.0,
                un: 0.0,
                eta: 0.0,
                l1,
                ..default_snake()
            };
            let (mut q, mut v) = moving_state(&s);
            free_run(&s, &mut q, &mut v, 3.0, 5e-4);
            // The body really moved and deformed: the check is not vacuous.
            let turned = (q[2] - moving_state(&s).0[2]).abs();
            let moved = (q[0] - moving_state(&s).0[0]).abs();
            assert!(
                moved > 1e-3 && turned > 0.1,
                "x0 moved {moved}, θ0 turned {turned}"
            );
            let coarse = drift(&s, 1e-3, 3.0);
            let fine = drift(&s, 5e-4, 3.0);
            let finer = drift(&s, 2.5e-4, 3.0);
            // First order: halving h at least nearly halves the worst of the three drifts
            // (one of them alone may pass through zero) ...
            let worst = |d: (f64, f64, f64)| d.0.max(d.1).max(d.2);
            let (c, f, ff) = (worst(coarse), worst(fine), worst(finer));
            assert!(
                f < 0.7 * c && ff < 0.7 * f,
                "l1 {l1}: {coarse:?} {fine:?} {finer:?}"
            );
            // ... to a few per cent at 0.25 ms.
            assert!(ff < 0.1, "l1 {l1}: {finer:?} at 0.25 ms");
        }
    }

    #[test]
    fn damping_dissipates_energy_and_keeps_momentum() {
        let s = Snake {
            ut: 0.0,
            un: 0.0,
            ..default_snake()
        };
        let (mut q, mut v) = moving_state(&s);
        let (e0, p0, _) = invariants(&s, &q, &v);
        free_run(&s, &mut q, &mut v, 1.0, 5e-4);
        let (e1, p1, _) = invariants(&s, &q, &v);
        assert!(e1 < 0.5 * e0, "{e0} -> {e1}");
        // Damping is internal: what momentum changes is the scheme's first-order drift,
        // no more than without damping (the momentum test above).
        let pn = p0[0].hypot(p0[1]);
        assert!(
            (p1[0] - p0[0]).hypot(p1[1] - p0[1]) < 0.1 * pn,
            "{p0:?} -> {p1:?}"
        );
    }

    #[test]
    fn without_friction_the_centre_of_mass_stays_put_to_first_order() {
        let s = Snake {
            ut: 0.0,
            un: 0.0,
            ..default_snake()
        };
        let g = s.gait(4.5 * PSI, 0.25).unwrap();
        let drift = |dt: f64| {
            let run = Snake { dt, ..s.clone() }.simulate(g, 12.0, 0.5).unwrap();
            let last = run.x.len() - 1;
            // The body does move: its tail link travels by centimetres while the CoM stays.
            let tail = run.links[last][0][0].hypot(run.links[last][0][1]);
            assert!(tail > 0.01, "tail moved {tail} m");
            (run.x[last] - run.x[0]).hypot(run.y[last] - run.y[0])
        };
        let (d1, d2) = (drift(s.dt), drift(0.5 * s.dt));
        assert!(d2 < 0.6 * d1, "{d1} m, then {d2} m at half the step");
        assert!(d1 < 2e-3, "CoM drifted {d1} m at the default step");
    }

    #[test]
    fn a_body_held_below_its_friction_limit_does_not_move_at_all() {
        // A bent body at rest whose springs pull it towards straight. Where the springs are
        // weak (EI = 3e-4 N·m²) the links' friction holds it: every coordinate stays bit for bit
        // for 2 s. Ten times stiffer springs exceed the friction limit and the body moves.
        let run = |ei: f64| {
            let s = Snake {
                ei,
                ..default_snake()
            };
            let mut q = vec![0.0; s.n_links + 2];
            for k in 0..s.n_links {
                q[2 + k] = 0.5 * (k as f64 * 1.7).sin();
            }
            let q0 = q.clone();
            let mut v = vec![0.0; q.len()];
            let stats = free_run(&s, &mut q, &mut v, 2.0, s.dt);
            assert_eq!(stats.fallbacks, 0);
            (q0, q, v)
        };
        let (q0, q, v) = run(3e-4);
        assert_eq!(q, q0);
        assert!(v.iter().all(|x| *x == 0.0), "{v:?}");
        let (q0, q, _) = run(3e-3);
        let moved = q
            .iter()
            .zip(&q0)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(moved > 1e-2, "{moved}");
    }

    #[test]
    fn stuck_links_stay_stuck_while_others_slide() {
        // On a headline run some contacts stick while others slide in many steps; a stuck
        // contact's velocity is zero to rounding (no regularisation creep).
        let s = default_snake();
        let g = Drive::from(s.gait(4.5 * PSI, 0.25).unwrap());
        let n_steps = (12.0 / s.dt).round() as usize;
        let mut act = Actuators::new(
            &Phys::of(&s),
            4,
            &g,
            s.dt,
            g.switch_times(4, 12.0).unwrap(),
            12.0,
        );
        let mut st = Stepper::new(&s, s.dt);
        let (mut q, mut v) = (vec![0.0; 7], vec![0.0; 7]);
        let mut torque = vec![0.0; 4];
        let (mut mixed, mut worst) = (0, 0.0f64);
        for i in 0..n_steps {
            let t0 = i as f64 * s.dt;
            act.advance(t0, &mut torque);
            st.step(t0, &mut q, &mut v, &torque).unwrap();
            let stuck: Vec<usize> = (0..10)
                .filter(|&c| st.qp.status[c] == Bound::Free)
                .collect();
            if !stuck.is_empty() && stuck.len() < 10 {
                mixed += 1;
                for c in stuck {
                    let vc: f64 = (0..7).map(|i| st.rows[i * 10 + c] * v[i]).sum();
                    worst = worst.max(vc.abs());
                }
            }
        }
        assert!(mixed > n_steps / 10, "{mixed} of {n_steps} steps mixed");
        assert!(worst < 1e-14, "a stuck contact moved at {worst:e} m/s");
        assert_eq!(st.stats.fallbacks, 0);
    }

    #[test]
    fn cholesky_matches_nalgebra() {
        // A = BᵀB + I for a fixed, non-symmetric B: SPD, with a known nalgebra solution.
        let n = 7;
        let b = nalgebra::DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) as f64 * 0.37).sin());
        let a = b.transpose() * &b + nalgebra::DMatrix::identity(n, n);
        let rhs = nalgebra::DVector::from_fn(n, |i, _| i as f64 - 2.5);
        let expected = a.clone().cholesky().unwrap().solve(&rhs);
        let mut flat: Vec<f64> = a.iter().copied().collect();
        assert!(cholesky(&mut flat, n));
        let mut x: Vec<f64> = rhs.iter().copied().collect();
        cholesky_solve(&flat, n, &mut x);
        for (xi, ei) in x.iter().zip(expected.iter()) {
            assert!(
                (xi - ei).abs() < 1e-12 * (1.0 + ei.abs()),
                "{x:?} vs {expected}"
            );
        }
        let mut not_pd = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky(&mut not_pd, 2));
    }
}
