//! The smooth parts of a step, written once over [`Real`] so that they run over `f64` for the
//! stepping and over [`Dual`] for the sensitivities: the physical parameters, the kinematics of
//! the link centres and their Jacobians, the mass matrix and forces of a step, and the contact
//! rows.

use super::{Snake, DIFFERENTIABLE};
use crate::error::{Error, Result};
use crate::numeric::dual::{Dual, Real};

/// The physical parameters the stepping depends on, over `f64` for a run and over [`Dual`]
/// (seeded in the lanes of the differentiated parameters) for its sensitivities.
#[derive(Debug, Clone, Copy)]
pub(super) struct Phys<T> {
    pub(super) l1: T,
    pub(super) l2: T,
    pub(super) m: T,
    pub(super) j: T,
    pub(super) ut: T,
    pub(super) un: T,
    pub(super) ds: T,
    pub(super) ei: T,
    pub(super) eta: T,
    pub(super) tau_a: T,
    pub(super) tau_vent: T,
}

impl Phys<f64> {
    pub(super) fn of(s: &Snake) -> Self {
        Phys {
            l1: s.l1,
            l2: s.l2,
            m: s.m,
            j: s.j,
            ut: s.ut,
            un: s.un,
            ds: s.ds,
            ei: s.ei,
            eta: s.eta,
            tau_a: s.tau_a,
            tau_vent: s.tau_vent,
        }
    }

    /// The same values as duals, parameter `names[i]` the variable of lane i.
    pub(super) fn seeded(&self, names: &[&str]) -> Result<Phys<Dual>> {
        let c = Dual::cst;
        let mut d = Phys {
            l1: c(self.l1),
            l2: c(self.l2),
            m: c(self.m),
            j: c(self.j),
            ut: c(self.ut),
            un: c(self.un),
            ds: c(self.ds),
            ei: c(self.ei),
            eta: c(self.eta),
            tau_a: c(self.tau_a),
            tau_vent: c(self.tau_vent),
        };
        for (lane, name) in names.iter().enumerate() {
            let slot = match *name {
                "l1" => &mut d.l1,
                "l2" => &mut d.l2,
                "m" => &mut d.m,
                "J" => &mut d.j,
                "Ut" => &mut d.ut,
                "Un" => &mut d.un,
                "dS" => &mut d.ds,
                "EI" => &mut d.ei,
                "eta" => &mut d.eta,
                "tau_a" => &mut d.tau_a,
                "tau_vent" => &mut d.tau_vent,
                other => {
                    return Err(Error::Invalid(format!(
                        "snake: no sensitivity with respect to `{other}` (only {})",
                        DIFFERENTIABLE.join(", ")
                    )))
                }
            };
            *slot = Dual::seed(slot.v, lane);
        }
        Ok(d)
    }
}

/// M̂ and h times the frictionless generalised force of one step (module doc, Time-stepping) at
/// the midpoint `qm` with the step's initial velocity `v` and mean actuator torques `torque`:
/// the step's smooth part, over `f64` for the stepping and over [`Dual`] for its sensitivities.
#[allow(clippy::too_many_arguments)]
pub(super) fn assemble_step<T: Real>(
    p: &Phys<T>,
    h: f64,
    kin: &mut Kinematics<T>,
    chat: &mut [V2<T>],
    fk: &mut [V2<T>],
    suffix: &mut [V2<T>],
    qm: &[T],
    v: &[T],
    torque: &[T],
    mhat: &mut [T],
    force: &mut [T],
) {
    let n = kin.n;
    let dof = n + 2;
    let z = T::cst(0.0);
    // The velocity-quadratic forces at the step's initial velocity: taking them at an
    // extrapolated mean velocity 1.5·v − 0.5·v_prev made them second order but multiplied
    // the frictionless momentum drift by 10–30 at h = 0.25–2 ms (the first-order error
    // h/2·(Q(v⁺) − Q(v)) telescopes over the steps; what the midpoint form leaves
    // accumulates).
    kin.update(p.l1, p.l2, qm, v);
    fill_columns(kin, chat);
    let (m, nf) = (p.m, n as f64);
    assemble_chain(
        kin,
        chat,
        &|_| [m, z, m],
        &|j| [m * (nf - j as f64), z, m * (nf - j as f64)],
        p.j,
        mhat,
    );
    // Velocity-quadratic forces −m·J̇_k·q̇ collapse onto q like the mass matrix does.
    suffix[n] = [z, z];
    for k in (0..n).rev() {
        let acc = kin.acc0[k];
        let f = [-m * acc[0], -m * acc[1]];
        fk[k] = f;
        let t = suffix[k + 1];
        suffix[k] = [t[0] + f[0], t[1] + f[1]];
    }
    force[0] = suffix[0][0];
    force[1] = suffix[0][1];
    for i in 0..n {
        force[2 + i] = dot(chat[i], suffix[i + 1]) + dot(b_before(kin, i), fk[i]);
    }
    // Segment moments, the spring at the step's mean angle (θ + θ⁺)/2 = θ_mid + h/4·(v⁺ − v)
    // and the damper at the mean rate (v + v⁺)/2: trapezoidal, so M̂ gains h/2·C + h²/4·K.
    let (stiff, damp) = (p.ei / p.l2, p.eta / p.l2);
    let extra = damp * (0.5 * h) + stiff * (0.25 * h * h);
    for (k, u) in torque.iter().enumerate().take(n - 1) {
        let (i, j) = (2 + k, 3 + k);
        let tau = *u - stiff * (qm[i] - qm[j]) - damp * (v[i] - v[j]);
        force[i] += tau;
        force[j] -= tau;
        mhat[i * dof + i] += extra;
        mhat[j * dof + j] += extra;
        mhat[i * dof + j] -= extra;
        mhat[j * dof + i] -= extra;
    }
    force.iter_mut().for_each(|f| *f *= T::cst(h));
}

/// The contact rows g_c = d_cᵀ·J_k at the kinematics `kin`, stored as Gᵀ by rows of the dof
/// (dof × nc): every inner loop of the friction problem then runs over the contacts, contiguous
/// in memory.
pub(super) fn contact_rows<T: Real>(
    kin: &Kinematics<T>,
    chat: &[V2<T>],
    contacts: &[(usize, bool)],
    gt: &mut [T],
) {
    let nc = contacts.len();
    gt.iter_mut().for_each(|x| *x = T::cst(0.0));
    for (c, &(k, normal)) in contacts.iter().enumerate() {
        let (cs, sn) = (kin.cth[k], kin.sth[k]);
        let d = if normal { [-sn, cs] } else { [cs, sn] };
        gt[c] = d[0];
        gt[nc + c] = d[1];
        for i in 0..k {
            gt[(2 + i) * nc + c] = dot(d, chat[i]);
        }
        gt[(2 + k) * nc + c] = dot(d, b_before(kin, k));
    }
}

/// sinc(w) = sin w / w and its first two derivatives, accurate through w = 0, given
/// (sn, cs) = (sin w, cos w) (only used away from 0).
pub(super) fn sinc3<T: Real>(w: T, sn: T, cs: T) -> (T, T, T) {
    if w.re().abs() < 0.1 {
        // Taylor series to the first neglected term ≈ 1e-18 at |w| = 0.1.
        let w2 = w * w;
        let one = T::cst(1.0);
        let s = one - w2 / 6.0 * (one - w2 / 20.0 * (one - w2 / 42.0 * (one - w2 / 72.0)));
        let s1 = -w / 3.0
            * (one - w2 / 10.0 * (one - w2 / 28.0 * (one - w2 / 54.0 * (one - w2 / 88.0))));
        let s2 = -(one
            - w2 * 0.3
                * (one
                    - w2 * (5.0 / 84.0) * (one - w2 * (7.0 / 270.0) * (one - w2 * (9.0 / 616.0)))))
            / 3.0;
        (s, s1, s2)
    } else {
        let s = sn / w;
        let s1 = (w * cs - sn) / (w * w);
        let s2 = ((-(w * w) + 2.0) * sn - w * cs * 2.0) / (w * w * w);
        (s, s1, s2)
    }
}
pub(super) type V2<T = f64> = [T; 2];

/// Positions, velocities and Jacobians of the link centres at one (q, q̇), over `f64` for the
/// stepping and over [`Dual`] for its sensitivities.
#[derive(Debug, Clone)]
pub(super) struct Kinematics<T = f64> {
    pub(super) n: usize,
    pub(super) cth: Vec<T>,
    pub(super) sth: Vec<T>,
    /// ∂d_j/∂θ_j and ∂d_j/∂θ_{j+1} of segment j's displacement d_j = r_{j+1} − r_j.
    pub(super) a: Vec<V2<T>>,
    pub(super) b: Vec<V2<T>>,
    pub(super) pos: Vec<V2<T>>,
    pub(super) vel: Vec<V2<T>>,
    /// J̇_k·q̇: the acceleration of link k's centre when q̈ = 0.
    pub(super) acc0: Vec<V2<T>>,
}

impl<T: Real> Kinematics<T> {
    pub(super) fn new(n: usize) -> Self {
        let s = n.saturating_sub(1);
        let z = T::cst(0.0);
        Kinematics {
            n,
            cth: vec![z; n],
            sth: vec![z; n],
            a: vec![[z; 2]; s],
            b: vec![[z; 2]; s],
            pos: vec![[z; 2]; n],
            vel: vec![[z; 2]; n],
            acc0: vec![[z; 2]; n],
        }
    }

    /// Fills everything from q = (x₀, y₀, θ…) and q̇ (both of length n + 2).
    pub(super) fn update(&mut self, l1: T, l2: T, q: &[T], qd: &[T]) {
        let n = self.n;
        let th = &q[2..2 + n];
        let thd = &qd[2..2 + n];
        for ((t, s), c) in th.iter().zip(&mut self.sth).zip(&mut self.cth) {
            (*s, *c) = t.sin_cos();
        }
        let z = T::cst(0.0);
        self.pos[0] = [q[0], q[1]];
        self.vel[0] = [qd[0], qd[1]];
        self.acc0[0] = [z, z];
        for j in 0..n - 1 {
            let w = (th[j + 1] - th[j]) * 0.5;
            let (ci, si, cn, sn) = (self.cth[j], self.sth[j], self.cth[j + 1], self.sth[j + 1]);
            // sin w, cos w and e(ū) = e(θ_j + w) from the links' e(θ) by the half-angle
            // formulas: the libm sincos calls were most of the kinematics' cost. cos w > 0.54
            // for |w| < 1 keeps them exact to rounding; past that (bends beyond 2 rad, which
            // the gaits never reach) call libm.
            let (sw, cw) = if w.re().abs() < 1.0 {
                let (c2, s2) = (ci * cn + si * sn, ci * sn - si * cn);
                let cw = ((c2 + 1.0) * 0.5).sqrt();
                (s2 * 0.5 / cw, cw)
            } else {
                w.sin_cos()
            };
            let (cu, su) = (ci * cw - si * sw, si * cw + ci * sw);
            let (s, s1, s2) = sinc3(w, sw, cw);
            let (wd, ud) = ((thd[j + 1] - thd[j]) * 0.5, (thd[j] + thd[j + 1]) * 0.5);
            // d = l1 e(θ_j) + l2 sinc(w) e(ū) + l1 e(θ_{j+1}); e' = e⊥ = (−sin, cos).
            let d = [l1 * (ci + cn) + l2 * s * cu, l1 * (si + sn) + l2 * s * su];
            let half = l2 * 0.5;
            let a = [
                -l1 * si + half * (-s1 * cu - s * su),
                l1 * ci + half * (-s1 * su + s * cu),
            ];
            let b = [
                -l1 * sn + half * (s1 * cu - s * su),
                l1 * cn + half * (s1 * su + s * cu),
            ];
            let (ti2, tn2) = (thd[j] * thd[j], thd[j + 1] * thd[j + 1]);
            let radial = l2 * (s2 * wd * wd - s * ud * ud);
            let tangential = l2 * 2.0 * s1 * wd * ud;
            let g = [
                -l1 * (ti2 * ci + tn2 * cn) + radial * cu - tangential * su,
                -l1 * (ti2 * si + tn2 * sn) + radial * su + tangential * cu,
            ];
            let dd = [
                a[0] * thd[j] + b[0] * thd[j + 1],
                a[1] * thd[j] + b[1] * thd[j + 1],
            ];
            let (p, v, acc) = (self.pos[j], self.vel[j], self.acc0[j]);
            self.pos[j + 1] = [p[0] + d[0], p[1] + d[1]];
            self.vel[j + 1] = [v[0] + dd[0], v[1] + dd[1]];
            self.acc0[j + 1] = [acc[0] + g[0], acc[1] + g[1]];
            self.a[j] = a;
            self.b[j] = b;
        }
    }

    /// ∂r_k/∂θ_i: r_k = r_0 + Σ_{j<k} d_j, so θ_i enters through d_i (if i < k) and d_{i−1}.
    /// The dynamics use the same a, b in collapsed sums; this per-link form is what the finite-
    /// difference test checks them through.
    #[cfg(test)]
    pub(super) fn dr_dtheta(&self, k: usize, i: usize) -> V2<T> {
        let z = T::cst(0.0);
        let mut c = [z, z];
        if i < k {
            c = self.a[i];
        }
        if i >= 1 && i <= k {
            let b = self.b[i - 1];
            c = [c[0] + b[0], c[1] + b[1]];
        }
        c
    }
}

/// Fills ĉ_i = a_i + b_{i−1} (a_{N−1} = b_{−1} = 0), the column of ∂r_k/∂θ_i for every k > i.
pub(super) fn fill_columns<T: Real>(kin: &Kinematics<T>, chat: &mut [V2<T>]) {
    let n = kin.n;
    let z = T::cst(0.0);
    for (i, c) in chat.iter_mut().enumerate() {
        let a = if i + 1 < n { kin.a[i] } else { [z, z] };
        let b = b_before(kin, i);
        *c = [a[0] + b[0], a[1] + b[1]];
    }
}

/// b_{i−1} = ∂r_i/∂θ_i (0 for the tail link).
pub(super) fn b_before<T: Real>(kin: &Kinematics<T>, i: usize) -> V2<T> {
    if i >= 1 {
        kin.b[i - 1]
    } else {
        [T::cst(0.0); 2]
    }
}

pub(super) fn dot<T: Real>(u: V2<T>, v: V2<T>) -> T {
    u[0] * v[0] + u[1] * v[1]
}

/// u·S·v for a symmetric 2×2 S stored as (xx, xy, yy).
pub(super) fn quad<T: Real>(u: V2<T>, s: [T; 3], v: V2<T>) -> T {
    u[0] * (s[0] * v[0] + s[1] * v[1]) + u[1] * (s[1] * v[0] + s[2] * v[1])
}

/// Σ_k J_kᵀ·W_k·J_k (column-major, dof × dof) for per-link symmetric 2×2 weights W_k whose
/// suffix sums P_j = Σ_{k≥j} W_k are given, plus `diag` on the θ diagonal.
///
/// ∂r_k/∂θ_i is ĉ_i for k > i, b_{i−1} for k = i and 0 for k < i (Kinematics::dr_dtheta), so
/// the sum over links collapses to O(N²): entry (θ_i, θ_l), i ≤ l, is
/// ĉ_i·P_{l+1}·ĉ_l + (i < l ? ĉ_i : b_{l−1})·W_l·b_{l−1}; (r, θ_i) is P_{i+1}·ĉ_i + W_i·b_{i−1};
/// (r, r) is P_0. The mass matrix is the case W_k = m·I.
pub(super) fn assemble_chain<T: Real>(
    kin: &Kinematics<T>,
    chat: &[V2<T>],
    weight: &dyn Fn(usize) -> [T; 3],
    suffix: &dyn Fn(usize) -> [T; 3],
    diag: T,
    out: &mut [T],
) {
    let n = kin.n;
    let dof = n + 2;
    let at = |r: usize, c: usize| c * dof + r;
    let p0 = suffix(0);
    out[at(0, 0)] = p0[0];
    out[at(0, 1)] = p0[1];
    out[at(1, 0)] = p0[1];
    out[at(1, 1)] = p0[2];
    for l in 0..n {
        let (cl, bl) = (chat[l], b_before(kin, l));
        let (pl, wl) = (suffix(l + 1), weight(l));
        let col = [
            pl[0] * cl[0] + pl[1] * cl[1] + wl[0] * bl[0] + wl[1] * bl[1],
            pl[1] * cl[0] + pl[2] * cl[1] + wl[1] * bl[0] + wl[2] * bl[1],
        ];
        for (r, v) in col.iter().enumerate() {
            out[at(r, 2 + l)] = *v;
            out[at(2 + l, r)] = *v;
        }
        for i in 0..=l {
            let ci = chat[i];
            let near = if i < l { ci } else { bl };
            let v = quad(ci, pl, cl) + quad(near, wl, bl);
            out[at(2 + i, 2 + l)] = v;
            out[at(2 + l, 2 + i)] = v;
        }
        out[at(2 + l, 2 + l)] += diag;
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::default_snake;
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn sinc_series_meets_closed_form_and_derivatives() {
        // Independent: the closed forms at the switch-over point, and finite differences.
        for w in [0.0999999, 0.1, -0.1000001, 0.05, 1e-9, 0.7] {
            let (s, s1, s2) = sinc3(w, w.sin(), w.cos());
            let sc = if w == 0.0 { 1.0 } else { w.sin() / w };
            assert!((s - sc).abs() < 1e-15, "sinc({w})");
            let h = 1e-4;
            let f = |x: f64| sinc3(x, x.sin(), x.cos()).0;
            let d1 = (f(w + h) - f(w - h)) / (2.0 * h);
            let d2 = (f(w + h) - 2.0 * f(w) + f(w - h)) / (h * h);
            assert!((s1 - d1).abs() < 1e-8, "sinc'({w}) {s1} vs {d1}");
            assert!((s2 - d2).abs() < 1e-6, "sinc''({w}) {s2} vs {d2}");
        }
        assert_eq!(sinc3(0.0, 0.0, 1.0), (1.0, 0.0, -1.0 / 3.0));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// ∂r_k/∂q and J̇_k·q̇ against central differences of the positions.
        #[test]
        fn jacobians_match_finite_differences(
            th in prop::collection::vec(-2.0f64..2.0, 4),
            straight in any::<bool>(),
            thd in prop::collection::vec(-3.0f64..3.0, 6),
            l1 in prop_oneof![Just(0.0f64), 0.0f64..0.05],
        ) {
            let n = 4;
            let s = Snake { n_links: n, l1, ..default_snake() };
            let mut q = vec![0.1, -0.2];
            // Near-straight bodies exercise the series branch of sinc.
            q.extend(th.iter().map(|t| if straight { 1e-3 * t } else { *t }));
            let mut qd = vec![0.0; n + 2];
            qd.copy_from_slice(&thd);
            let mut k0 = Kinematics::new(n);
            k0.update(l1, s.l2, &q, &qd);
            let pos_at = |q: &[f64]| {
                let mut k = Kinematics::new(n);
                k.update(l1, s.l2, q, &vec![0.0; n + 2]);
                k.pos
            };
            let h = 1e-6;
            for i in 0..n {
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[2 + i] += h;
                qm[2 + i] -= h;
                let (pp, pm) = (pos_at(&qp), pos_at(&qm));
                for k in 0..n {
                    let c = k0.dr_dtheta(k, i);
                    for a in 0..2 {
                        let fd = (pp[k][a] - pm[k][a]) / (2.0 * h);
                        prop_assert!((c[a] - fd).abs() < 1e-7, "k {k} i {i}: {} vs {fd}", c[a]);
                    }
                }
            }
            // J̇q̇ = d²/dε² r(q + ε q̇) at ε = 0; the velocities are J q̇.
            let e = 1e-4;
            let shifted = |sign: f64| -> Vec<f64> {
                q.iter().zip(&qd).map(|(a, b)| a + sign * e * b).collect()
            };
            let (pp, p0, pm) = (pos_at(&shifted(1.0)), pos_at(&q), pos_at(&shifted(-1.0)));
            for k in 0..n {
                for a in 0..2 {
                    let acc = (pp[k][a] - 2.0 * p0[k][a] + pm[k][a]) / (e * e);
                    let vel = (pp[k][a] - pm[k][a]) / (2.0 * e);
                    prop_assert!((k0.acc0[k][a] - acc).abs() < 1e-4 * (1.0 + acc.abs()),
                        "acc k {k}: {} vs {acc}", k0.acc0[k][a]);
                    prop_assert!((k0.vel[k][a] - vel).abs() < 1e-6, "vel k {k}");
                }
            }
        }
    }
}
