//! Continuation in pressure: a branch of solved shapes along one straight pressure segment at
//! adaptive knots, interpolated between them, and plain continuation in bounded pieces.

use nalgebra::DMatrix;

use super::shape::System;
use super::{
    State, BRANCH_ITER, CLOSURE_TOL, KNOT_TOL, LOCATE_ITER, MAX_FAILS, MAX_ITER, MAX_SPLITS,
    MAX_STEP, N,
};

/// A continuation branch along the pressure segment `from → to`: the curvatures at knots
/// λ₀ = 0 < λ₁ < … ≤ 1 (pressures `from + (to − from)·λ`), solved from the state at `from`.
/// `reach` is the last knot: 1, or where closure was lost.
#[derive(Debug, Clone)]
pub(super) struct Branch {
    pub(super) from: [f64; 3],
    pub(super) to: [f64; 3],
    pub(super) lambda: Vec<f64>,
    pub(super) kappa: Vec<Vec<f64>>,
    // Knots where the law has a kink (an edge's pressure crosses the threshold c0): the
    // interpolant restarts there, one-sided on each side.
    pub(super) breaks: Vec<usize>,
    pub(super) reach: f64,
    // The states at λ = 0 and at `reach` (blocked when short of 1), for the next phase.
    pub(super) first: State,
    pub(super) last: State,
}

impl Branch {
    /// The curvatures at λ and whether λ is on the branch (else the held shape at `reach`):
    /// cubic Hermite in λ through the knots, with three-point slopes (one-sided at the ends).
    pub(super) fn at(&self, lambda: f64) -> (Vec<f64>, bool) {
        let total = self.lambda.len();
        if lambda > self.reach * (1.0 + 1e-12) || total == 1 {
            let on = lambda <= self.reach;
            return (self.kappa[total - 1].clone(), on);
        }
        let j = self
            .lambda
            .partition_point(|&l| l <= lambda)
            .clamp(1, total - 1)
            - 1;
        // The piece between kinks that holds interval j.
        let lo = self
            .breaks
            .iter()
            .rev()
            .find(|&&b| b <= j)
            .copied()
            .unwrap_or(0);
        let hi = self
            .breaks
            .iter()
            .find(|&&b| b > j)
            .copied()
            .unwrap_or(total - 1);
        let lam = &self.lambda[lo..=hi];
        let kap = &self.kappa[lo..=hi];
        let m = lam.len();
        let j = j - lo;
        let (l0, l1) = (lam[j], lam[j + 1]);
        let d = l1 - l0;
        let u = ((lambda - l0) / d).clamp(0.0, 1.0);
        let slope = |i: usize| -> Vec<f64> {
            let secant = |a: usize| -> Vec<f64> {
                let h = lam[a + 1] - lam[a];
                (0..N).map(|q| (kap[a + 1][q] - kap[a][q]) / h).collect()
            };
            if m == 2 {
                return secant(0);
            }
            let mix = |a: Vec<f64>, wa: f64, b: Vec<f64>, wb: f64| -> Vec<f64> {
                a.iter().zip(&b).map(|(x, y)| wa * x + wb * y).collect()
            };
            let (a, wa, b, wb) = crate::robots::rolling::model::slope_weights(lam, i);
            mix(secant(a), wa, secant(b), wb)
        };
        let (s0, s1) = (slope(j), slope(j + 1));
        let (u2, u3) = (u * u, u * u * u);
        let (h00, h10, h01, h11) = (
            2.0 * u3 - 3.0 * u2 + 1.0,
            u3 - 2.0 * u2 + u,
            -2.0 * u3 + 3.0 * u2,
            u3 - u2,
        );
        let kappa = (0..N)
            .map(|q| h00 * kap[j][q] + h10 * d * s0[q] + h01 * kap[j + 1][q] + h11 * d * s1[q])
            .collect();
        (kappa, true)
    }
}

impl System {
    /// The continuation branch from `start` (solved at `from`) along the segment to `to`.
    ///
    /// Knots at most [`MAX_STEP`] apart in pressure; each is predicted by linear extrapolation
    /// through the last two knots and corrected by [`System::newton`]. The next knot's spacing
    /// follows the predictor's error e (≈ ½κ''·Δλ²): ×√([`KNOT_TOL`]/e), within ×0.5…×2, so
    /// the interpolation error between knots (≈ e/8 for a cubic through them, measured below)
    /// stays near [`KNOT_TOL`]/8. Knots sit on `grid` (the ramp weights of the samples that
    /// read the branch) where the spacing would be finer than the samples. A failed knot is
    /// retried at half the spacing, and the spacing never grows again; closure counts as lost
    /// at the last knot once the spacing falls below [`CLOSURE_TOL`] or after [`MAX_FAILS`]
    /// failures (module doc, "Locating lost closure").
    pub(super) fn branch(
        &self,
        start: &State,
        from: [f64; 3],
        to: [f64; 3],
        grid: &[f64],
    ) -> Branch {
        let mut sys = System {
            length: self.length,
            f: self.f,
            k_out: self.k_out,
            ratio: self.ratio,
            pressures: from,
        };
        let span = (0..3).fold(0.0, |m: f64, i| m.max((to[i] - from[i]).abs()));
        let most = (MAX_STEP / span).min(1.0);
        let mut out = Branch {
            from,
            to,
            lambda: vec![0.0],
            kappa: vec![start.kappa.clone()],
            breaks: Vec::new(),
            reach: 0.0,
            first: start.clone(),
            last: start.clone(),
        };
        let c0 = self.f.c[0];
        let mut kinks: Vec<f64> = (0..3)
            .filter(|&i| to[i] != from[i])
            .map(|i| (c0 - from[i]) / (to[i] - from[i]))
            .filter(|l| *l > 1e-9 && *l < 1.0 - 1e-9)
            .collect();
        kinks.sort_by(f64::total_cmp);
        let mut jacobian = start.jacobian.clone();
        // The inverse Jacobian at the last knot once a solve has failed.
        let mut located: Option<DMatrix<f64>> = None;
        // After a failed solve closure is near: the spacing no longer grows.
        let (mut lambda, mut step, mut fails) = (0.0, most, 0);
        while lambda < 1.0 {
            let mut next = if lambda + step > 1.0 - 1e-9 {
                1.0
            } else {
                lambda + step
            };
            if fails == 0 {
                // Knots on the samples: the last one within the step, or the next one when the
                // step falls short of it (no sample in between needs a finer knot) and it is
                // within MAX_STEP.
                let after = grid.partition_point(|&g| g <= lambda + 1e-12);
                let within = grid.partition_point(|&g| g <= next + 1e-12);
                if within > after {
                    next = grid[within - 1];
                } else if after < grid.len() && grid[after] <= lambda + most {
                    next = grid[after];
                }
            }
            let kink = kinks
                .iter()
                .copied()
                .find(|&l| l > lambda + 1e-12 && l <= next);
            if let Some(l) = kink {
                next = l;
            }
            sys.pressures = [0, 1, 2].map(|i| from[i] + (to[i] - from[i]) * next);
            let m = out.lambda.len();
            let last = &out.kappa[m - 1];
            let piece = out.breaks.last().map_or(m, |&b| m - b);
            let guess: Option<Vec<f64>> = (piece >= 2).then(|| {
                let r = (next - lambda) / (lambda - out.lambda[m - 2]);
                last.iter()
                    .zip(&out.kappa[m - 2])
                    .map(|(k1, k0)| k1 + (k1 - k0) * r)
                    .collect()
            });
            let from_here: &[f64] = guess.as_deref().unwrap_or(last);
            // Near lost closure a knot that converges does so from its close predictor and the
            // last knot's Jacobian in a few iterations; the caps keep the failures that locate
            // it cheap.
            let solved = if fails == 0 {
                sys.newton(from_here, jacobian.take(), BRANCH_ITER, true)
            } else {
                sys.newton(from_here, located.clone(), LOCATE_ITER, false)
            };
            match solved {
                Some((kappa, inv)) => {
                    let error = guess.as_ref().map_or(0.0, |g| {
                        g.iter()
                            .zip(&kappa)
                            .fold(0.0, |e: f64, (a, b)| e.max((a - b).abs()))
                    });
                    let grow = if error > 0.0 {
                        (KNOT_TOL / error).sqrt().clamp(0.5, 2.0)
                    } else {
                        2.0
                    };
                    if fails == 0 {
                        step = ((next - lambda) * grow).min(most);
                    } else {
                        located.clone_from(&inv);
                    }
                    jacobian = inv;
                    lambda = next;
                    out.lambda.push(next);
                    out.kappa.push(kappa);
                    if kink.is_some() {
                        out.breaks.push(out.lambda.len() - 1);
                    }
                }
                None => {
                    fails += 1;
                    step = 0.5 * (next - lambda);
                    if step * span <= CLOSURE_TOL || fails > MAX_FAILS {
                        break;
                    }
                    if located.is_none() {
                        // One fresh Jacobian at the last knot serves the solves that follow.
                        sys.pressures = [0, 1, 2].map(|i| from[i] + (to[i] - from[i]) * lambda);
                        let last = &out.kappa[out.kappa.len() - 1];
                        located = sys.jacobian(last).and_then(|j| j.try_inverse());
                    }
                }
            }
        }
        let m = out.lambda.len();
        out.reach = out.lambda[m - 1];
        let reach = out.reach;
        out.last = State {
            pressures: [0, 1, 2].map(|i| from[i] + (to[i] - from[i]) * reach),
            kappa: out.kappa[m - 1].clone(),
            jacobian,
            blocked: (reach < 1.0).then(|| [0, 1, 2].map(|i| to[i] - from[i])),
        };
        out
    }

    /// Continues `state` to `target` pressures in pieces of at most [`MAX_STEP`], halving a piece
    /// that does not converge. Returns the last state reached and whether it is the target.
    pub(super) fn continue_to(&self, state: State, target: [f64; 3]) -> (State, bool) {
        let mut state = state;
        let from = state.pressures;
        let delta = [0, 1, 2].map(|i| target[i] - from[i]);
        if let Some(b) = state.blocked {
            // Pressing on in the direction that lost closure cannot regain it: only a move back
            // (a release) is worth a solve.
            if (0..3).map(|i| delta[i] * b[i]).sum::<f64>() > 0.0 {
                return (state, false);
            }
        }
        let mut sys = System {
            length: self.length,
            f: self.f,
            k_out: self.k_out,
            ratio: self.ratio,
            pressures: from,
        };
        let span = delta.iter().fold(0.0, |a: f64, d| a.max(d.abs()));
        let pieces = ((span / MAX_STEP).ceil() as usize).max(1);
        let (mut u, mut du, mut splits) = (0.0, 1.0 / pieces as f64, 0);
        while u < 1.0 {
            let next_u = (u + du).min(1.0);
            let p = if next_u >= 1.0 {
                target
            } else {
                [0, 1, 2].map(|i| from[i] + delta[i] * next_u)
            };
            sys.pressures = p;
            match sys.newton(&state.kappa, state.jacobian.take(), MAX_ITER, true) {
                Some((kappa, jacobian)) => {
                    state = State {
                        pressures: p,
                        kappa,
                        jacobian,
                        blocked: None,
                    };
                    u = next_u;
                }
                None if splits < MAX_SPLITS => {
                    splits += 1;
                    du *= 0.5;
                    state.jacobian = None;
                }
                None => {
                    // Keep the direction that first lost closure: a release that fails from
                    // the held shape must not turn the block around, or no later, larger
                    // release would ever be tried.
                    let dir = [0, 1, 2].map(|i| p[i] - state.pressures[i]);
                    state.blocked = Some(state.blocked.unwrap_or(dir));
                    return (state, false);
                }
            }
        }
        (state, true)
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{edges, max_depth, model, self_crossings, turning};
    use super::super::{deformation_table, shape_at, Schedule, K};
    use super::*;
    use crate::robots::rolling::model::deform::residual::curvature_law;
    use std::f64::consts::PI;

    /// The branch table against the plain continuation it replaces: every sample solved by
    /// continuation from the previous one ([`System::continue_to`], 5-kPa pieces). Same
    /// feasibility flags but where closure is lost within one sample of the other, and nodes
    /// within 50 µm (41 µm measured, where edge 2's contact sets in at ≈ 1.4 s; the largest
    /// node move between 5-ms samples is 2.8 mm).
    #[test]
    fn branch_table_matches_sample_by_sample_continuation() {
        let m = model();
        let s = Schedule::paper();
        let started = std::time::Instant::now();
        let table = deformation_table(&m, &s, 5e-3).unwrap();
        eprintln!("branch table in {:.2?} (not asserted)", started.elapsed());
        let sys = System::new(&m);
        let mut state = State::undeformed();
        let (mut worst, mut held, mut flags, mut at) = (0.0f64, 0.0f64, 0, 0.0);
        for (k, &t) in table.t.iter().enumerate() {
            let (next, reached) = sys.continue_to(state, s.pressures(t));
            state = next;
            let nodes = sys.geometry(&state.kappa).unwrap().nodes();
            if reached != table.feasible[k] {
                flags += 1;
                continue;
            }
            let d = nodes
                .iter()
                .zip(&table.nodes[k])
                .fold(0.0f64, |w, (a, b)| w.max((a[0] - b[0]).hypot(a[1] - b[1])));
            if reached {
                if d > worst {
                    at = t;
                }
                worst = worst.max(d);
            } else {
                held = held.max(d);
            }
        }
        eprintln!(
            "largest node difference {:.2} µm (at {at} s), held shapes {:.2} µm, {flags} flags differ",
            worst * 1e6,
            held * 1e6
        );
        assert!(flags <= 2, "{flags} feasibility flags differ");
        assert!(worst < 5e-5, "nodes differ by {worst:e} m");
    }

    #[test]
    fn continuation_keeps_edge_2_from_spiralling() {
        let m = model();
        let p = [0.06e6, 0.2e6, 0.0];
        let (nodes, state, reached) = shape_at(&m, p, None).unwrap();
        let turn = turning(&state);
        eprintln!(
            "continued: reached {reached}, turning {turn:.0?}°, stopped at {:?} Pa",
            state.pressures()
        );
        for e in edges(&nodes) {
            assert_eq!(self_crossings(&e), 0);
        }
        assert!(max_depth(&nodes) < 1e-3);
        assert!(turn[1] < 400.0);
        // The same equations solved cold, from the free-bending arcs (566° for edge 2): Newton
        // either fails or lands on a shape that the continued path never visits.
        let mut sys = System::new(&m);
        sys.pressures = p;
        let f = m.free_bending();
        let free: Vec<f64> = (0..N)
            .map(|k| curvature_law(&f, m.k_out, p[k / K], p[k / K]))
            .collect();
        assert!(
            (free[K] * 0.2 * 180.0 / PI - 566.0).abs() < 2.0,
            "{}",
            free[K] * 0.2 * 180.0 / PI
        );
        match sys.newton(&free, None, MAX_ITER, true) {
            None => eprintln!("cold start: no convergence"),
            Some((kappa, _)) => {
                let cold = State {
                    pressures: p,
                    kappa,
                    jacobian: None,
                    blocked: None,
                };
                let geo = sys.geometry(&cold.kappa).unwrap();
                let n = geo.nodes();
                let crossings: usize = edges(&n).iter().map(|e| self_crossings(e)).sum();
                eprintln!(
                    "cold start: turning {:.0?}°, {crossings} self-crossings, depth {:.1} mm",
                    turning(&cold),
                    max_depth(&n) * 1e3
                );
                assert!(crossings > 0 || max_depth(&n) > 1e-3 || turning(&cold)[1] > 400.0);
            }
        }
    }
}
