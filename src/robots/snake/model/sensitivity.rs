//! Forward sensitivities of a run (module docs of [`super`], "Sensitivities"): the implicit
//! derivative of each step on its final active set, advanced beside the run.

use super::actuators::Actuators;
use super::gait::Drive;
use super::kinematics::{assemble_step, contact_rows, Kinematics, Phys, V2};
use super::qp::Bound;
use super::step::Stepper;
use super::{Snake, SnakeRun, G};
use crate::error::Result;
use crate::numeric::dual::{Dual, Real, LANES};

impl Snake {
    /// [`Snake::simulate`] with the derivatives of its CoM samples and mean speed with respect to
    /// the parameters `names` (SI, any of [`DIFFERENTIABLE`]), by forward sensitivities through
    /// the time-stepping (module doc, Sensitivities): exact derivatives of the discrete run on
    /// each step's final active set. Every [`LANES`] parameters take one run.
    ///
    /// # Errors
    /// As [`Snake::simulate`]; [`Error::Invalid`] for a name not in [`DIFFERENTIABLE`].
    ///
    /// [`Error::Invalid`]: crate::error::Error::Invalid
    pub fn simulate_with_sensitivities(
        &self,
        drive: impl Into<Drive>,
        duration: f64,
        sample_dt: f64,
        names: &[&str],
    ) -> Result<(SnakeRun, Sensitivities)> {
        let drive = drive.into();
        let mut sens = Sensitivities {
            names: names.iter().map(|n| n.to_string()).collect(),
            x: Vec::new(),
            y: Vec::new(),
            mean_speed: Vec::new(),
        };
        let mut first = None;
        for chunk in names.chunks(LANES) {
            let phys = Phys::of(self).seeded(chunk)?;
            let mut tr = Trace::default();
            let run = self.run(&drive, duration, sample_dt, Some((phys, &mut tr)))?;
            let lanes = chunk.len();
            let split = |rows: &[[f64; LANES]]| -> Vec<Vec<f64>> {
                rows.iter().map(|r| r[..lanes].to_vec()).collect()
            };
            let (x, y) = (split(&tr.x), split(&tr.y));
            // Mean speed |ΔCoM|/duration: its derivative is the unit displacement's projection
            // (at no displacement |·| has none; 0 is its least-norm subgradient).
            let last = run.x.len() - 1;
            let (dx, dy) = (run.x[last] - run.x[0], run.y[last] - run.y[0]);
            let dist = dx.hypot(dy);
            let speed: Vec<f64> = (0..lanes)
                .map(|l| {
                    let (ddx, ddy) = (x[last][l] - x[0][l], y[last][l] - y[0][l]);
                    if dist > 0.0 {
                        (dx * ddx + dy * ddy) / (dist * duration)
                    } else {
                        0.0
                    }
                })
                .collect();
            if sens.x.is_empty() {
                sens.x = x;
                sens.y = y;
            } else {
                for (all, part) in sens.x.iter_mut().zip(x).chain(sens.y.iter_mut().zip(y)) {
                    all.extend(part);
                }
            }
            sens.mean_speed.extend(speed);
            first.get_or_insert(run);
        }
        let run = match first {
            Some(run) => run,
            None => self.simulate(&drive, duration, sample_dt)?,
        };
        if sens.x.is_empty() {
            sens.x = vec![Vec::new(); run.t.len()];
            sens.y = vec![Vec::new(); run.t.len()];
        }
        Ok((run, sens))
    }
}

/// The parameters [`Snake::simulate_with_sensitivities`] differentiates with respect to: all the
/// continuous physical ones. The gait's (frequency, phase lag) move the valve switches and the
/// step `dt` the grid, which the derivatives do not follow.
pub const DIFFERENTIABLE: &[&str] = &[
    "l1", "l2", "m", "J", "Ut", "Un", "dS", "EI", "eta", "tau_a", "tau_vent",
];

/// Derivatives of a run's outputs with respect to parameters (SI: output unit per parameter
/// unit).
#[derive(Debug, Clone, PartialEq)]
pub struct Sensitivities {
    /// The parameters, in column order.
    pub names: Vec<String>,
    /// ∂x_CoM/∂p per sample of the run, one column per parameter (m per unit).
    pub x: Vec<Vec<f64>>,
    /// ∂y_CoM/∂p, likewise.
    pub y: Vec<Vec<f64>>,
    /// ∂(mean speed)/∂p (m/s per unit).
    pub mean_speed: Vec<f64>,
}

/// CoM sensitivities per sample, one lane per parameter.
#[derive(Debug, Default)]
pub(super) struct Trace {
    pub(super) x: Vec<[f64; LANES]>,
    pub(super) y: Vec<[f64; LANES]>,
}

/// Forward sensitivities S_q = ∂q/∂p, S_v = ∂v/∂p of a run, advanced step by step beside it.
///
/// A step is smooth once its friction problem's final active set is fixed: the stuck contacts
/// F (impulses inside the box) have g_c·v⁺ = 0, the sliding ones λ_c = ±μ_c. Differentiating
/// M̂(q_m)·(v⁺ − v) − h·f(q_m, v) + Gᵀ(q_m)·λ = 0 and G_F(q_m)·v⁺ = 0 gives
/// M̂·dv⁺ + G_Fᵀ·dλ_F = −r₁, G_F·dv⁺ = −r₂, where r₁, r₂ are the derivatives of those two
/// expressions at fixed v⁺ and λ_F (the sliding λ_c = ±h·m·g·U moving with m and U), taken
/// exactly by evaluating the step's smooth part over [`Dual`]. The system is solved by its Schur
/// complement with the step's own factors: A_FF·dλ_F = r₂ − G_F·M̂⁻¹·r₁ on the kept pivots of
/// the active set's pivoted Cholesky (dropped, dependent rows take dλ = 0: v⁺ is unique even
/// where λ_F is not), dv⁺ = −M̂⁻¹·(r₁ + G_Fᵀ·dλ_F) with M̂'s Cholesky, and dq⁺ = dq_m + h/2·dv⁺.
/// Where the stuck rows have full rank the step sets v⁺ = 0 exactly, and dv⁺ = 0 with it.
pub(super) struct Tangents {
    pub(super) p: Phys<Dual>,
    pub(super) h: f64,
    pub(super) dof: usize,
    pub(super) act: Actuators<Dual>,
    pub(super) torque: Vec<Dual>,
    pub(super) kin: Kinematics<Dual>,
    pub(super) chat: Vec<V2<Dual>>,
    pub(super) fk: Vec<V2<Dual>>,
    pub(super) suffix: Vec<V2<Dual>>,
    pub(super) mhat: Vec<Dual>,
    pub(super) force: Vec<Dual>,
    pub(super) gt: Vec<Dual>,
    pub(super) qm: Vec<Dual>,
    pub(super) vd: Vec<Dual>,
    /// v⁺ − v, and the impulses with the sliding ones' dependence on m and U.
    pub(super) dvel: Vec<Dual>,
    pub(super) lambda: Vec<Dual>,
    /// The impulse bounds μ_c = h·m·g·U of the stepper's contacts.
    pub(super) mu: Vec<Dual>,
    pub(super) sq: Vec<[f64; LANES]>,
    pub(super) sv: Vec<[f64; LANES]>,
    /// S_q, S_v at the start of the last step, for samples inside it.
    pub(super) sq0: Vec<[f64; LANES]>,
    pub(super) sv0: Vec<[f64; LANES]>,
    pub(super) r1: Vec<[f64; LANES]>,
    pub(super) dv: Vec<[f64; LANES]>,
    pub(super) u: Vec<[f64; LANES]>,
    pub(super) dl: Vec<f64>,
    pub(super) at: Vec<Dual>,
    pub(super) still: Vec<Dual>,
}

// Index loops over the dof, the contacts and the lanes read like the formulas they implement.
#[allow(clippy::needless_range_loop)]
impl Tangents {
    pub(super) fn new(
        p: Phys<Dual>,
        switches: &[f64],
        s: &Snake,
        drive: &Drive,
        h: f64,
        duration: f64,
    ) -> Self {
        let n = s.n_links;
        let dof = n + 2;
        let mut mu = Vec::with_capacity(2 * n);
        for _ in 0..n {
            for u in [p.ut, p.un] {
                // The stepper's rule for which contacts exist.
                if u.v > 0.0 {
                    mu.push(Dual::cst(h) * p.m * G * u);
                }
            }
        }
        let nc = mu.len();
        let zero = Dual::cst(0.0);
        let act = Actuators::new(&p, n - 1, drive, h, switches.to_vec(), duration);
        Tangents {
            p,
            h,
            dof,
            act,
            torque: vec![zero; n - 1],
            kin: Kinematics::new(n),
            chat: vec![[zero; 2]; n],
            fk: vec![[zero; 2]; n],
            suffix: vec![[zero; 2]; n + 1],
            mhat: vec![zero; dof * dof],
            force: vec![zero; dof],
            gt: vec![zero; dof * nc],
            qm: vec![zero; dof],
            vd: vec![zero; dof],
            dvel: vec![zero; dof],
            lambda: vec![zero; nc],
            mu,
            sq: vec![[0.0; LANES]; dof],
            sv: vec![[0.0; LANES]; dof],
            sq0: vec![[0.0; LANES]; dof],
            sv0: vec![[0.0; LANES]; dof],
            r1: vec![[0.0; LANES]; dof],
            dv: vec![[0.0; LANES]; dof],
            u: vec![[0.0; LANES]; dof],
            dl: vec![0.0; nc],
            at: vec![zero; dof],
            still: vec![zero; dof],
        }
    }

    /// Advances S_q, S_v over the step `st` just took from (q0, v0) at `t0` to velocity `vplus`.
    pub(super) fn step(
        &mut self,
        t0: f64,
        st: &mut Stepper,
        q0: &[f64],
        v0: &[f64],
        vplus: &[f64],
    ) {
        let (dof, h) = (self.dof, self.h);
        self.act.advance(t0, &mut self.torque);
        self.sq0.copy_from_slice(&self.sq);
        self.sv0.copy_from_slice(&self.sv);
        for k in 0..dof {
            let mut d = [0.0; LANES];
            for (l, x) in d.iter_mut().enumerate() {
                *x = self.sq[k][l] + 0.5 * h * self.sv[k][l];
            }
            self.qm[k] = Dual::new(q0[k] + 0.5 * h * v0[k], d);
            self.vd[k] = Dual::new(v0[k], self.sv[k]);
        }
        assemble_step(
            &self.p,
            h,
            &mut self.kin,
            &mut self.chat,
            &mut self.fk,
            &mut self.suffix,
            &self.qm,
            &self.vd,
            &self.torque,
            &mut self.mhat,
            &mut self.force,
        );
        let nc = st.contacts.len();
        if nc > 0 {
            contact_rows(&self.kin, &self.chat, &st.contacts, &mut self.gt);
        }
        // r₁: the derivative of M̂·(v⁺ − v) − h·f + Gᵀλ at fixed v⁺ and stuck λ.
        for j in 0..dof {
            self.dvel[j] = -self.vd[j] + vplus[j];
        }
        for c in 0..nc {
            self.lambda[c] = match st.qp.status[c] {
                Bound::Free => Dual::cst(st.qp.lambda[c]),
                Bound::Upper => self.mu[c],
                Bound::Lower => -self.mu[c],
            };
        }
        for i in 0..dof {
            let mut r = -self.force[i];
            for j in 0..dof {
                r += self.mhat[i * dof + j] * self.dvel[j];
            }
            for c in 0..nc {
                r += self.gt[i * nc + c] * self.lambda[c];
            }
            self.r1[i] = r.d;
        }
        let held = nc > 0 && st.rank == Some(dof);
        let rank = match st.rank {
            Some(r) => r,
            None if nc > 0 => {
                // The fallback's λ was adopted unpolished: factor its free set afresh.
                st.qp.free.clear();
                st.qp
                    .free
                    .extend((0..nc).filter(|&c| st.qp.status[c] == Bound::Free));
                st.qp.factor(&st.a)
            }
            None => 0,
        };
        let dv = &mut self.dv;
        dv.iter_mut().for_each(|d| *d = [0.0; LANES]);
        if !held {
            // With M̂ = L·Lᵀ and the step's W = L⁻¹·Gᵀ: u = L⁻¹·r₁, then G_K·M̂⁻¹·r₁ = W_Kᵀ·u
            // and dv⁺ = −L⁻ᵀ·(u + W_K·dλ_K): one forward and one back substitution for all
            // lanes at once.
            let (l, u) = (&st.mhat, &mut self.u);
            for i in 0..dof {
                let mut x = self.r1[i];
                for k in 0..i {
                    for (xl, ul) in x.iter_mut().zip(u[k]) {
                        *xl -= l[i * dof + k] * ul;
                    }
                }
                u[i] = x.map(|x| x * l[i * dof + i]);
            }
            let lanes = if rank > 0 { LANES } else { 0 };
            for lane in 0..lanes {
                // A_KK·dλ_K = r₂ − W_Kᵀ·u, r₂ the derivative of g_c·v⁺ at fixed v⁺.
                for kk in 0..rank {
                    let c = st.qp.perm[kk];
                    let mut rhs = 0.0;
                    for i in 0..dof {
                        rhs +=
                            self.gt[i * nc + c].d[lane] * vplus[i] - st.w[i * nc + c] * u[i][lane];
                    }
                    st.qp.rhs[kk] = rhs;
                }
                st.qp.solve_kept(rank);
                self.dl.iter_mut().for_each(|x| *x = 0.0);
                for kk in 0..rank {
                    self.dl[st.qp.perm[kk]] = st.qp.rhs[kk];
                }
                for (i, ui) in u.iter_mut().enumerate() {
                    let row = &st.w[i * nc..(i + 1) * nc];
                    ui[lane] += row.iter().zip(&self.dl).map(|(w, d)| w * d).sum::<f64>();
                }
            }
            for i in (0..dof).rev() {
                let mut x = u[i];
                for k in i + 1..dof {
                    for (xl, dl) in x.iter_mut().zip(dv[k]) {
                        *xl -= l[k * dof + i] * dl;
                    }
                }
                dv[i] = x.map(|x| x * l[i * dof + i]);
            }
            dv.iter_mut().for_each(|d| *d = d.map(|x| -x));
        }
        for k in 0..dof {
            for l in 0..LANES {
                self.sv[k][l] = dv[k][l];
                self.sq[k][l] += 0.5 * h * (self.sv0[k][l] + dv[k][l]);
            }
        }
    }

    /// Appends the CoM sensitivities at the pose `q`, which lies on the scheme's path at the end
    /// of the last step (`path` None) or at offset s along it: from its start with v0
    /// (`(true, s)`) or back from its end with v⁺ (`(false, s)`, s ≤ 0).
    pub(super) fn record(&mut self, q: &[f64], path: Option<(bool, f64)>, tr: &mut Trace) {
        let dof = self.dof;
        for k in 0..dof {
            let mut d = [0.0; LANES];
            for (l, x) in d.iter_mut().enumerate() {
                *x = match path {
                    None => self.sq[k][l],
                    Some((true, s)) => self.sq0[k][l] + s * self.sv0[k][l],
                    Some((false, s)) => self.sq[k][l] + s * self.sv[k][l],
                };
            }
            self.at[k] = Dual::new(q[k], d);
        }
        self.kin.update(self.p.l1, self.p.l2, &self.at, &self.still);
        let n = self.kin.n;
        let inv = 1.0 / n as f64;
        let (mut x, mut y) = ([0.0; LANES], [0.0; LANES]);
        for pos in &self.kin.pos {
            for l in 0..LANES {
                x[l] += pos[0].d[l] * inv;
                y[l] += pos[1].d[l] * inv;
            }
        }
        tr.x.push(x);
        tr.y.push(y);
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{default_snake, HEADLINE};
    use super::super::PSI;
    use super::super::{Gait, SCHEMA};
    use super::*;
    use crate::params::ParamSet;

    /// The snake with `name` set to `si`.
    fn with(s: &Snake, name: &str, si: f64) -> Snake {
        let mut p = ParamSet::from_schema("snake", SCHEMA).unwrap();
        for (n, v) in [
            ("l1", s.l1),
            ("l2", s.l2),
            ("m", s.m),
            ("J", s.j),
            ("Ut", s.ut),
            ("Un", s.un),
            ("dS", s.ds),
            ("EI", s.ei),
            ("eta", s.eta),
            ("tau_a", s.tau_a),
            ("tau_vent", s.tau_vent),
        ] {
            p.set(n, v).unwrap();
        }
        p.set(name, si).unwrap();
        Snake::from_params(&p).unwrap()
    }

    /// Relative disagreement of the sensitivities of CoM samples (every 0.5 s) and mean speed
    /// with central differences of whole runs at relative step `rel`, per parameter: the largest
    /// |S − D| over the samples against the largest |D|.
    fn sensitivity_errors(s: &Snake, g: &Gait, names: &[&str], rel: f64) -> Vec<(f64, f64)> {
        let (run, sens) = s.simulate_with_sensitivities(g, 12.0, 0.5, names).unwrap();
        assert_eq!(run, s.simulate(g, 12.0, 0.5).unwrap());
        let value = |name: &str| Phys::of(s).seeded(&[name]).unwrap();
        names
            .iter()
            .enumerate()
            .map(|(j, name)| {
                let ph = value(name);
                let base = [
                    ph.l1,
                    ph.l2,
                    ph.m,
                    ph.j,
                    ph.ut,
                    ph.un,
                    ph.ds,
                    ph.ei,
                    ph.eta,
                    ph.tau_a,
                    ph.tau_vent,
                ]
                .iter()
                .find(|d| d.d[0] == 1.0)
                .unwrap()
                .v;
                let step = rel * base.abs();
                let (up, down) = (
                    with(s, name, base + step).simulate(g, 12.0, 0.5).unwrap(),
                    with(s, name, base - step).simulate(g, 12.0, 0.5).unwrap(),
                );
                let (mut worst, mut big) = (0.0f64, 0.0f64);
                for i in 0..run.t.len() {
                    for (a, b, sv) in [
                        (up.x[i], down.x[i], sens.x[i][j]),
                        (up.y[i], down.y[i], sens.y[i][j]),
                    ] {
                        let d = (a - b) / (2.0 * step);
                        worst = worst.max((sv - d).abs());
                        big = big.max(d.abs());
                    }
                }
                let ds = (up.mean_speed - down.mean_speed) / (2.0 * step);
                let speed = (sens.mean_speed[j] - ds).abs() / ds.abs();
                (worst / big, speed)
            })
            .collect()
    }

    #[test]
    fn sensitivities_match_central_differences_of_whole_runs() {
        // At 4.5 psi, 1/4 Hz some links stick while others slide in more than a tenth of the
        // steps (`stuck_links_stay_stuck_while_others_slide`). Central steps of 1e-5 relative
        // keep the perturbed runs on the same active sets (at 1e-4–1e-3 they change and the
        // differences disagree by up to 3e-2) while truncation and rounding stay small: over the
        // headline gaits the sensitivities agree to 6e-11–5e-8 (`explore_sensitivity_steps`),
        // so 1e-7 passes exact derivatives only. J's differences are the noisiest (up to 3e-6):
        // 1e-5 for it.
        let check = |s: &Snake, names: &[&str]| {
            let g = s.gait(4.5 * PSI, 0.25).unwrap();
            for (name, (track, speed)) in names.iter().zip(sensitivity_errors(s, &g, names, 1e-5)) {
                let tol = if *name == "J" { 1e-5 } else { 1e-7 };
                assert!(
                    track < tol && speed < tol,
                    "{name}: track {track:e}, speed {speed:e}"
                );
            }
        };
        // The shipped fit's free parameters at its model (l1 = 0), then every parameter with
        // rigid links, so the l1 terms are live.
        check(
            &Snake {
                tau_a: 0.8,
                ..default_snake()
            },
            &["Ut", "Un", "tau_a", "dS"],
        );
        check(
            &Snake {
                l1: 2e-3,
                tau_a: 0.8,
                ..default_snake()
            },
            DIFFERENTIABLE,
        );
    }

    /// Prints the sensitivities' disagreement with central differences over relative steps for
    /// the headline gaits (run with `--ignored --nocapture`). Its check: some step gives 1e-7.
    #[test]
    #[ignore]
    fn explore_sensitivity_steps() {
        let s = Snake {
            l1: 2e-3,
            tau_a: 0.8,
            ..default_snake()
        };
        for (psi, f) in HEADLINE {
            let g = s.gait(psi * PSI, f).unwrap();
            let mut best = vec![f64::INFINITY; DIFFERENTIABLE.len()];
            for rel in [1e-3, 1e-4, 1e-5, 1e-6, 1e-7] {
                let e = sensitivity_errors(&s, &g, DIFFERENTIABLE, rel);
                println!("{psi} psi {f:.3} Hz, relative step {rel:e}: track, speed");
                for ((n, (a, b)), m) in DIFFERENTIABLE.iter().zip(e).zip(&mut best) {
                    println!("   {n:>8} {a:.2e} {b:.2e}");
                    *m = m.min(a.max(b));
                }
            }
            assert!(best.iter().all(|b| *b < 1e-5), "{best:?}");
        }
    }
}
