//! The stepping loop (module docs of [`super`], "Time stepping (SAP)"): from rest on the ground,
//! one convex contact step after another, positions by semi-implicit Euler.

use std::f64::consts::PI;

use super::sap::StepSolver;
use super::shape::{hermite, sub, RollShape};
use super::{Contact, RollOptions, RollRun, G, MAX_NEWTON, MAX_SAMPLES, MAX_STEPS};
use crate::error::{Error, Result};
use crate::robots::rolling::model::Point;

impl RollShape {
    /// Runs the rolling stage from rest on the ground (see the module doc for the start), and
    /// samples it every `opts.sample_dt` by linear interpolation between steps.
    ///
    /// # Errors
    /// [`Error::Invalid`] for bad contact parameters or options (non-finite, |slope| ≥ 90°, a
    /// step that is not finite and > 0 or gives more than [`MAX_STEPS`] steps, sample_dt ≤ 0,
    /// more than [`MAX_SAMPLES`] samples); [`Error::Integration`] when a step's contact problem
    /// does not converge.
    pub fn roll(&self, contact: &Contact, opts: &RollOptions) -> Result<RollRun> {
        contact.check()?;
        if !(opts.slope.is_finite() && opts.slope.abs() < PI / 2.0 && opts.phi0.is_finite()) {
            return Err(Error::Invalid(format!(
                "rolling: need a finite slope within ±90° and a finite phi0 (got {} rad, {} rad)",
                opts.slope, opts.phi0
            )));
        }
        let t0 = self.t[0];
        let span = self.t[self.t.len() - 1] - t0;
        let dt = opts.sample_dt;
        let count = span / dt;
        if !(dt.is_finite() && dt > 0.0 && count < MAX_SAMPLES as f64) {
            return Err(Error::Invalid(format!(
                "rolling: sample_dt must be positive and give ≤ {MAX_SAMPLES} samples over {span} s (got {dt} s)"
            )));
        }
        let mut samples: Vec<f64> = (0..=(count + 1e-9).floor() as usize)
            .map(|i| t0 + i as f64 * dt)
            .collect();
        if samples.last().is_some_and(|&l| l < t0 + span - 1e-9 * dt) {
            samples.push(t0 + span);
        }
        let (sb, cb) = opts.slope.sin_cos();
        let setup = StepSettings {
            gravity: [-G * sb, -G * cb],
            simplified: opts.simplified,
            step: opts.step,
        };
        let yg = self.resting_height(opts.phi0, contact, self.mass * G * cb)?;
        let mut run = RollRun {
            t: Vec::with_capacity(samples.len()),
            x: Vec::with_capacity(samples.len()),
            y: Vec::with_capacity(samples.len()),
            phi: Vec::with_capacity(samples.len()),
            steps: 0,
            newton_iterations: 0,
            max_penetration: 0.0,
        };
        let mut next = 0;
        let mut last: Option<(f64, [f64; 6])> = None;
        let stats = self.simulate(
            contact,
            &setup,
            [opts.phi0, 0.0, yg, 0.0, 0.0, 0.0],
            |t, s| {
                while let Some(&ts) = samples.get(next) {
                    if ts > t + 1e-9 * dt {
                        break;
                    }
                    let (tp, sp) = last.unwrap_or((t, *s));
                    let u = if t > tp {
                        ((ts - tp) / (t - tp)).clamp(0.0, 1.0)
                    } else {
                        1.0
                    };
                    let lerp = |a: f64, b: f64| a + u * (b - a);
                    run.t.push(ts);
                    run.phi.push(lerp(sp[0], s[0]));
                    run.x.push(lerp(sp[1], s[1]));
                    run.y.push(lerp(sp[2], s[2]));
                    next += 1;
                }
                last = Some((t, *s));
            },
        )?;
        run.steps = stats.steps;
        run.newton_iterations = stats.newton_iterations;
        run.max_penetration = stats.max_penetration;
        Ok(run)
    }

    /// CoM height that puts the first shape, turned by `phi`, in vertical static equilibrium
    /// (normal force = `load`) on the ground line under the node law.
    pub(super) fn resting_height(&self, phi: f64, contact: &Contact, load: f64) -> Result<f64> {
        let (s, c) = phi.sin_cos();
        let qy: Vec<f64> = self.rel[..self.n]
            .iter()
            .map(|p| s * p[0] + c * p[1])
            .collect();
        let lowest = qy.iter().copied().fold(f64::INFINITY, f64::min);
        let total: f64 = self.support.iter().sum();
        // Normal force with the lowest node at depth `depth`.
        let force = |depth: f64| -> f64 {
            qy.iter()
                .zip(&self.support)
                .map(|(&y, &l)| contact.kn * l * (lowest + depth - y).max(0.0))
                .sum()
        };
        // The force never exceeds kn·depth·(whole length), so this depth is a lower bound.
        let mut lo = 0.0;
        let mut hi = load / (contact.kn * total);
        let mut doublings = 0;
        while force(hi) < load {
            lo = hi;
            hi *= 2.0;
            doublings += 1;
            if doublings > 200 || !hi.is_finite() {
                return Err(Error::Invalid(format!(
                    "rolling: no resting depth carries the weight {load} N"
                )));
            }
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if force(mid) < load {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Ok(-lowest - 0.5 * (lo + hi))
    }

    /// Steps from the table's first time to its last from `start` = (φ, x_g, y_g, φ̇, ẋ_g, ẏ_g),
    /// calling `on_step(t, state)` at the start and after every step (state with φ̇).
    pub(super) fn simulate(
        &self,
        contact: &Contact,
        setup: &StepSettings,
        start: [f64; 6],
        mut on_step: impl FnMut(f64, &[f64; 6]),
    ) -> Result<Stats> {
        let h_max = setup.step;
        let span = self.t[self.t.len() - 1] - self.t[0];
        if !(h_max.is_finite() && h_max > 0.0 && span / h_max < MAX_STEPS as f64) {
            return Err(Error::Invalid(format!(
                "rolling: the time step must be finite, > 0 and give ≤ {MAX_STEPS} steps over \
                 {span} s (got {h_max} s)"
            )));
        }
        let n = self.n;
        let m = self.mass;
        let mut stats = Stats::default();
        let mut solver = StepSolver::new(contact);
        let (b0, db0) = hermite(0.0);
        let (mut phi, mut x, mut y) = (start[0], start[1], start[2]);
        let (mut w, mut vx, mut vy) = (start[3], start[4], start[5]);
        // H = I·φ̇ + h (or φ̇ itself when simplified).
        let mut big_h = if setup.simplified {
            w
        } else {
            self.inertia(0, &b0) * w + self.spin(0, &b0, &db0)
        };
        let mut rho0: Vec<Point> = (0..n).map(|i| self.node(0, i, &b0)).collect();
        let mut rho1 = rho0.clone();
        on_step(self.t[0], &start);
        let mut deepest: f64 = 0.0;
        for k in 0..self.t.len() - 1 {
            let interval = self.t[k + 1] - self.t[k];
            let pieces = ((interval / h_max) * (1.0 - 1e-12)).ceil().max(1.0) as usize;
            let h = interval / pieces as f64;
            for j in 0..pieces {
                let tau = (j + 1) as f64 / pieces as f64;
                let (b, db) = hermite(tau);
                for (i, r) in rho1.iter_mut().enumerate() {
                    *r = self.node(k, i, &b);
                }
                let inertia = self.inertia(k, &b);
                let spin = self.spin(k, &b, &db);
                let star = if setup.simplified {
                    [big_h, vx + h * setup.gravity[0], vy + h * setup.gravity[1]]
                } else {
                    [
                        (big_h - spin) / inertia,
                        vx + h * setup.gravity[0],
                        vy + h * setup.gravity[1],
                    ]
                };
                let (s, c) = phi.sin_cos();
                let rot = |p: Point| -> Point { [c * p[0] - s * p[1], s * p[0] + c * p[1]] };
                solver.begin([inertia, m, m], star, h);
                let mut shape_speed2: f64 = 0.0;
                for i in 0..n {
                    let q0 = rot(rho0[i]);
                    let height = y + q0[1];
                    deepest = deepest.max(-height);
                    let a = rot(rho1[i]);
                    let d = sub(a, q0);
                    let bv = [d[0] / h, d[1] / h];
                    shape_speed2 = shape_speed2.max(bv[0] * bv[0] + bv[1] * bv[1]);
                    solver.node(height, a, bv, self.support[i]);
                }
                let speed = 2.0
                    * (star[1].hypot(star[2]) + star[0].abs() * self.reach + shape_speed2.sqrt())
                    + 1.0;
                let v = solver
                    .solve(speed, [w, vx, vy])
                    .ok_or_else(|| Error::Integration {
                        t: self.t[k] + (j as f64) * h,
                        reason: format!(
                            "rolling: the contact problem of a {h:e}-s step did not converge \
                             in {MAX_NEWTON} Newton iterations"
                        ),
                    })?;
                stats.newton_iterations += solver.iterations;
                stats.steps += 1;
                [w, vx, vy] = v;
                big_h = if setup.simplified {
                    w
                } else {
                    inertia * w + spin
                };
                phi += h * w;
                x += h * vx;
                y += h * vy;
                std::mem::swap(&mut rho0, &mut rho1);
                on_step(self.t[k] + tau * interval, &[phi, x, y, w, vx, vy]);
            }
        }
        let (s, c) = phi.sin_cos();
        for r in &rho0 {
            deepest = deepest.max(-(y + s * r[0] + c * r[1]));
        }
        stats.max_penetration = deepest;
        Ok(stats)
    }
}

/// Settings of one run beyond the contact law (the stepping loop's own; `simulate::Setup` is
/// what a user sets).
pub(super) struct StepSettings {
    pub(super) gravity: Point,
    pub(super) simplified: bool,
    pub(super) step: f64,
}

/// Counters of one run.
#[derive(Debug, Default)]
pub(super) struct Stats {
    pub(super) steps: usize,
    pub(super) newton_iterations: usize,
    pub(super) max_penetration: f64,
}

#[cfg(test)]
mod tests {
    use super::super::shape::cross;
    use super::super::tests::{grid, quiet, rigid, table, triangle, L, MASS};
    use super::super::{roll, stride, DEFAULT_STEP};
    use super::*;
    use crate::robots::rolling::model::mass_properties;

    #[test]
    fn rigid_triangle_at_rest_on_level_ground_stays() {
        let run = roll(
            &rigid(2.0),
            MASS,
            &Contact::paper(),
            &RollOptions::default(),
        )
        .unwrap();
        // The edge's 41 nodes (corners included) stand for 41·L/40 of profile, all at one depth.
        let kn = Contact::paper().kn;
        let depth = MASS * G / (kn * 41.0 * L / 40.0);
        let height = L / (2.0 * 3f64.sqrt()) - depth;
        assert!(
            (run.y[0] - height).abs() < 1e-9 * depth,
            "{} vs {height}",
            run.y[0]
        );
        assert!(
            (run.max_penetration - depth).abs() < 1e-6 * depth,
            "{:e} vs {depth:e}",
            run.max_penetration
        );
        for i in 0..run.t.len() {
            assert!(run.x[i].abs() < 1e-12, "x {}", run.x[i]);
            assert!((run.y[i] - height).abs() < 1e-12);
            assert!((run.phi[i] - PI).abs() < 1e-12);
        }
        assert_eq!(run.steps, 2000);
        assert_eq!(stride(&run), run.x[run.x.len() - 1] - run.x[0]);
    }

    fn on_slope(deg: f64, contact: &Contact, duration: f64, step: f64) -> RollRun {
        let opts = RollOptions {
            slope: deg.to_radians(),
            step,
            ..RollOptions::default()
        };
        roll(&rigid(duration), MASS, contact, &opts).unwrap()
    }

    fn turn(r: &RollRun) -> f64 {
        r.phi.iter().map(|p| (p - PI).abs()).fold(0.0, f64::max)
    }

    #[test]
    fn tips_over_its_corner_only_beyond_sixty_degrees() {
        let c = Contact {
            mu: 3.0,
            ..Contact::paper()
        };
        let stays = on_slope(58.0, &c, 1.0, DEFAULT_STEP);
        assert!(turn(&stays) < 1e-3, "58°: turned {}", turn(&stays));
        let tips = on_slope(62.0, &c, 1.0, DEFAULT_STEP);
        assert!(turn(&tips) > 2.0, "62°: turned {}", turn(&tips));
        // Rolling downhill: toward −x, counter-clockwise.
        assert!(stride(&tips) < -0.05 && tips.phi[tips.phi.len() - 1] > PI + 2.0);
        // The next edge lands hard on 62°: the corner node's compliance kn·ℓ takes ≈ 0.6 mm.
        assert!(tips.max_penetration < 1e-2 * L, "{}", tips.max_penetration);
    }

    #[test]
    fn tipping_converges_at_first_order_in_the_step() {
        // One pivot about the downhill corner from rest (a turn of 0.8 rad by 0.5 s): the state
        // at 0.5 s for steps 2, 1, 0.5, 0.25 ms. The scheme is first order, but the pivot grows
        // exponentially from its unstable start and amplifies the start-up error, so successive
        // differences shrink by 1.3–1.4 rather than 2.
        let c = Contact {
            mu: 3.0,
            ..Contact::paper()
        };
        let at = |step: f64| {
            let r = on_slope(62.0, &c, 0.5, step);
            let i = r.t.len() - 1;
            [r.x[i], r.y[i], L * r.phi[i]]
        };
        let runs: Vec<_> = [2e-3, 1e-3, 5e-4, 2.5e-4].iter().map(|&h| at(h)).collect();
        let diff =
            |a: &[f64; 3], b: &[f64; 3]| (0..3).map(|d| (a[d] - b[d]).abs()).fold(0.0, f64::max);
        let d: Vec<f64> = runs.windows(2).map(|w| diff(&w[0], &w[1])).collect();
        eprintln!("tipping: successive differences {d:?} m");
        assert!(d[2] < 1e-3, "{d:?}");
        for w in d.windows(2) {
            let ratio = w[0] / w[1];
            assert!(ratio > 1.2 && ratio < 3.0, "{d:?}");
        }
    }

    #[test]
    fn a_body_below_its_friction_limit_does_not_move() {
        // tan 20° = 0.364 < μ = 0.5: exact Coulomb sticks. SAP's friction regularisation lets a
        // sticking node slip at R_t·γ_t, ≈ 1e-7 m/s here (module doc); the tanh law with
        // v_eps = 1 mm/s crept at 0.9 mm/s.
        let c = Contact {
            ct: 0.0,
            ..Contact::paper()
        };
        let run = on_slope(20.0, &c, 1.5, DEFAULT_STEP);
        let creep = run.x.iter().map(|x| x.abs()).fold(0.0, f64::max);
        eprintln!("20°: largest displacement {creep:e} m");
        assert!(creep < 1e-6, "crept {creep:e} m");
        assert!(turn(&run) < 1e-5, "turned {}", turn(&run));
    }

    #[test]
    fn a_body_beyond_its_friction_limit_slides_at_the_coulomb_rate() {
        // tan 30° = 0.577 > μ = 0.5: a flat edge slides with a = g·(sin β − μ·cos β) and no tilt
        // (a 60° triangle tips only beyond 60°).
        let c = quiet(0.5);
        let beta = 30f64.to_radians();
        let run = on_slope(30.0, &c, 1.0, DEFAULT_STEP);
        let a = G * (beta.sin() - c.mu * beta.cos());
        let i = run.t.len() - 1;
        let exact = -0.5 * a * run.t[i] * run.t[i];
        eprintln!("30°: x(1 s) {} vs {exact} m", run.x[i]);
        assert!(
            (run.x[i] - exact).abs() < 3e-3 * exact.abs(),
            "{} vs {exact}",
            run.x[i]
        );
        assert!(turn(&run) < 1e-3, "tilted {}", turn(&run));
    }

    /// Kinetic + gravitational + contact-spring energy of a rigid (constant) shape, with the
    /// state's φ̇ (index 3).
    fn energy(shape: &RollShape, c: &Contact, g: Point, s: &[f64; 6]) -> f64 {
        let (b, _) = hermite(0.0);
        let inertia = shape.inertia(0, &b);
        let kinetic = 0.5 * MASS * (s[4] * s[4] + s[5] * s[5]) + 0.5 * inertia * s[3] * s[3];
        let potential = -MASS * (g[0] * s[1] + g[1] * s[2]);
        let (sn, cs) = s[0].sin_cos();
        let spring: f64 = shape.rel[..shape.n]
            .iter()
            .zip(&shape.support)
            .map(|(p, l)| {
                let d = (-(s[2] + sn * p[0] + cs * p[1])).max(0.0);
                0.5 * c.kn * l * d * d
            })
            .sum();
        kinetic + potential + spring
    }

    fn trace(
        shape: &RollShape,
        c: &Contact,
        setup: &StepSettings,
        start: [f64; 6],
    ) -> (Vec<f64>, Vec<[f64; 6]>, f64) {
        let (mut ts, mut states) = (Vec::new(), Vec::new());
        let stats = shape
            .simulate(c, setup, start, |t, s| {
                ts.push(t);
                states.push(*s);
            })
            .unwrap();
        (ts, states, stats.max_penetration)
    }

    /// A rigid triangle tilted 20° off an edge, its lowest corner 5 mm up, dropped on level
    /// frictionless ground without damping: largest energy gain and the energy lost by 0.5 s,
    /// over the drop's m·g·5 mm (the tilt releases more when the edge lands: the loss can
    /// exceed 1), and the deepest penetration.
    fn bouncing(step: f64) -> (f64, f64, f64) {
        let shape = RollShape::new(&rigid(0.5), MASS).unwrap();
        let c = quiet(0.0);
        let setup = StepSettings {
            gravity: [0.0, -G],
            simplified: false,
            step,
        };
        let phi = PI + 0.35;
        let (sn, cs) = phi.sin_cos();
        let lowest = shape.rel[..shape.n]
            .iter()
            .map(|p| sn * p[0] + cs * p[1])
            .fold(f64::INFINITY, f64::min);
        let start = [phi, 0.0, 0.005 - lowest, 0.0, 0.0, 0.0];
        let (_, states, pen) = trace(&shape, &c, &setup, start);
        let g = setup.gravity;
        let e0 = energy(&shape, &c, g, &states[0]);
        let drop = MASS * G * 0.005;
        let gain = states
            .iter()
            .map(|s| energy(&shape, &c, g, s) - e0)
            .fold(f64::NEG_INFINITY, f64::max);
        let loss = e0 - energy(&shape, &c, g, &states[states.len() - 1]);
        (gain / drop, loss / drop, pen)
    }

    #[test]
    fn frictionless_bouncing_only_loses_energy_and_less_so_for_smaller_steps() {
        // The implicit contact dissipates at impacts (it cannot gain energy), by an amount that
        // vanishes with the step: the energy test of a rigid body for a first-order implicit
        // scheme. An undamped stiff contact is the worst case: at 25 µs steps (60 per contact
        // period) the impacts still lose most of their energy (2.5 drops by 0.5 s).
        let runs: Vec<_> = [1e-4, 5e-5, 2.5e-5].iter().map(|&h| bouncing(h)).collect();
        eprintln!("bouncing (gain, loss, penetration): {runs:?}");
        for (gain, _, pen) in &runs {
            assert!(*gain < 1e-6, "energy gained {gain:e} of the drop");
            assert!(*pen > 1e-5 && *pen < 1e-2 * L, "penetration {pen:e}");
        }
        for w in runs.windows(2) {
            assert!(w[1].1 < 0.75 * w[0].1, "{runs:?}");
        }
    }

    #[test]
    fn tipping_with_sticking_friction_keeps_its_energy() {
        // Pivoting on a sticking corner does no work: energy is kept to the scheme's first
        // order, the error shrinking with the step.
        let worst = |step: f64| {
            let shape = RollShape::new(&rigid(1.0), MASS).unwrap();
            let c = quiet(3.0);
            let beta = 62f64.to_radians();
            let g = [-G * beta.sin(), -G * beta.cos()];
            let setup = StepSettings {
                gravity: g,
                simplified: false,
                step,
            };
            let yg = shape.resting_height(PI, &c, MASS * G * beta.cos()).unwrap();
            let (_, states, pen) = trace(&shape, &c, &setup, [PI, 0.0, yg, 0.0, 0.0, 0.0]);
            let e0 = energy(&shape, &c, g, &states[0]);
            // Until the next edge nears the ground (a turn of 120° about the corner).
            let pivoting: Vec<_> = states.iter().take_while(|s| s[0] - PI < 1.7).collect();
            assert!(pivoting.len() < states.len(), "did not tip");
            let mut rest = *pivoting[pivoting.len() - 1];
            rest[3] = 0.0;
            rest[4] = 0.0;
            rest[5] = 0.0;
            let released = e0 - energy(&shape, &c, g, &rest);
            let err = pivoting
                .iter()
                .map(|s| (energy(&shape, &c, g, s) - e0).abs())
                .fold(0.0, f64::max);
            assert!(pen < 1e-2 * L, "penetration {pen:e}");
            err / released
        };
        let (a, b) = (worst(1e-3), worst(5e-4));
        eprintln!("tipping: energy error {a:e}, {b:e} of the released energy");
        assert!(a < 0.03 && b < 0.6 * a, "{a:e} {b:e}");
    }

    fn free_setup(simplified: bool, step: f64) -> StepSettings {
        StepSettings {
            gravity: [0.0, 0.0],
            simplified,
            step,
        }
    }

    /// Largest error of φ against `exact` over a free flight of `shape` from `start`.
    fn free_error(
        shape: &RollShape,
        simplified: bool,
        step: f64,
        start: [f64; 6],
        exact: impl Fn(f64) -> f64,
    ) -> f64 {
        let (ts, states, _) = trace(
            shape,
            &Contact::paper(),
            &free_setup(simplified, step),
            start,
        );
        ts.iter()
            .zip(&states)
            .map(|(&t, s)| (s[0] - exact(t)).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn scaling_about_the_com_spins_like_a_skater() {
        // s(t) = 1 + αt about the CoM: I ∝ s², h = 0, so I·φ̇ is conserved and
        // φ = φ0 + ω0·t/(1 + αt); the simplified model keeps φ̇ = ω0 (exact for any step).
        let alpha = 0.5;
        let (c, _) = mass_properties(&triangle(20));
        let tab = table(grid(1.0, 11), |t| {
            let s = 1.0 + alpha * t;
            triangle(20)
                .iter()
                .map(|p| [c[0] + s * (p[0] - c[0]), c[1] + s * (p[1] - c[1])])
                .collect()
        });
        let shape = RollShape::new(&tab, MASS).unwrap();
        let w0 = 2.0;
        let start = [0.3, 0.0, 10.0, w0, 0.0, 0.0];
        let full = |h| {
            free_error(&shape, false, h, start, |t| {
                0.3 + w0 * t / (1.0 + alpha * t)
            })
        };
        let (e1, e2) = (full(1e-3), full(5e-4));
        eprintln!("skater: φ error {e1:e}, {e2:e} rad");
        assert!(e1 < 2e-3 && (e1 / e2 - 2.0).abs() < 0.2, "{e1:e} {e2:e}");
        let simple = free_error(&shape, true, 1e-3, start, |t| 0.3 + w0 * t);
        assert!(simple < 1e-12, "{simple:e}");
    }

    #[test]
    fn a_shape_spun_in_its_frame_leaves_a_free_body_still() {
        // Zero total angular momentum: the world shape keeps its orientation, φ + Ωt = φ0. The
        // stepper carries H exactly, so φ̇ = −h/I at every step: only the interpolant's error.
        let omega = 3.0;
        let (c, _) = mass_properties(&triangle(20));
        let tab = table(grid(1.0, 201), |t| {
            let (s, co) = (omega * t).sin_cos();
            triangle(20)
                .iter()
                .map(|p| {
                    let d = sub(*p, c);
                    [c[0] + co * d[0] - s * d[1], c[1] + s * d[0] + co * d[1]]
                })
                .collect()
        });
        let shape = RollShape::new(&tab, MASS).unwrap();
        // H = 0 exactly: the table's one-sided end slope misses Ω by ≈ (Ω·Δt)²/3.
        let (b, db) = hermite(0.0);
        let w0 = -shape.spin(0, &b, &db) / shape.inertia(0, &b);
        assert!((w0 + omega).abs() < 1e-4 * omega);
        let start = [0.3, 0.0, 10.0, w0, 0.0, 0.0];
        let err = free_error(&shape, false, 1e-3, start, |t| 0.3 - omega * t);
        assert!(err < 1e-5, "{err:e}");
    }

    #[test]
    fn an_asymmetric_shape_change_keeps_zero_world_angular_momentum() {
        // Edge 1 bulges with an antisymmetric profile; the reaction rotation must keep the
        // world angular momentum (from finite differences of world node positions) at zero, to
        // the scheme's first order.
        let k = 20;
        let shape_at = |t: f64| -> Vec<Point> {
            let amp = 0.02 * (1.0 - (2.0 * PI * t).cos()) / 2.0;
            let mut nodes = triangle(k);
            for (i, p) in nodes.iter_mut().enumerate().take(k) {
                p[1] -= amp * (2.0 * PI * i as f64 / k as f64).sin();
            }
            nodes
        };
        let tab = table(grid(1.0, 201), shape_at);
        let shape = RollShape::new(&tab, MASS).unwrap();
        let n = 3 * k;
        let first = shape_at(0.0);
        let seg_mass: Vec<f64> = {
            let lens: Vec<f64> = (0..n)
                .map(|j| {
                    let d = sub(first[(j + 1) % n], first[j]);
                    d[0].hypot(d[1])
                })
                .collect();
            let total: f64 = lens.iter().sum();
            lens.iter().map(|l| MASS * l / total).collect()
        };
        let run = |step: f64| -> (f64, f64, f64) {
            let (ts, states, _) = trace(
                &shape,
                &Contact::paper(),
                &free_setup(false, step),
                [0.0, 0.0, 10.0, 0.0, 0.0, 0.0],
            );
            let world = |i: usize| -> Vec<Point> {
                let nodes = shape_at(ts[i]);
                let mut c = [0.0; 2];
                for j in 0..n {
                    let b = nodes[(j + 1) % n];
                    for d in 0..2 {
                        c[d] += seg_mass[j] * (nodes[j][d] + b[d]) / (2.0 * MASS);
                    }
                }
                let (s, co) = states[i][0].sin_cos();
                nodes
                    .iter()
                    .map(|p| {
                        let d = sub(*p, c);
                        [
                            states[i][1] + co * d[0] - s * d[1],
                            states[i][2] + s * d[0] + co * d[1],
                        ]
                    })
                    .collect()
            };
            let (mut worst, mut scale, mut turned) = (0.0f64, 0.0f64, 0.0f64);
            let i_body = MASS * L * L / 6.0;
            for (i, st) in states.iter().enumerate().take(ts.len() - 1).skip(1) {
                let dt = ts[i + 1] - ts[i - 1];
                let (wm, w0, wp) = (world(i - 1), world(i), world(i + 1));
                let v: Vec<Point> = (0..n)
                    .map(|j| [(wp[j][0] - wm[j][0]) / dt, (wp[j][1] - wm[j][1]) / dt])
                    .collect();
                let rg = [st[1], st[2]];
                let mut ang = 0.0;
                for j in 0..n {
                    let jn = (j + 1) % n;
                    let (a, b) = (sub(w0[j], rg), sub(w0[jn], rg));
                    ang += seg_mass[j] / 6.0
                        * (2.0 * cross(a, v[j])
                            + cross(a, v[jn])
                            + cross(b, v[j])
                            + 2.0 * cross(b, v[jn]));
                }
                worst = worst.max(ang.abs());
                scale = scale.max(i_body * st[3].abs());
                turned = turned.max(st[0].abs());
            }
            (worst, scale, turned)
        };
        let (w1, scale, turned) = run(1e-3);
        let (w2, _, _) = run(5e-4);
        eprintln!("asymmetric: angular momentum {w1:e}, {w2:e} of {scale:e}");
        assert!(turned > 0.01, "no reaction rotation ({turned})");
        assert!(
            w1 < 1e-2 * scale && w2 < 0.7 * w1,
            "{w1:e} {w2:e} vs {scale:e}"
        );
    }
}
