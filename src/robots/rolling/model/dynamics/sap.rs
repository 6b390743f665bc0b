//! One step's convex contact problem (SAP; module docs of [`super`], "Time stepping (SAP)"):
//! the nodes near the ground, their cone projections, and Newton's method with an exact line
//! search on the three velocities.

use nalgebra::{Matrix3, Vector3};

use super::{Contact, MAX_NEWTON, SIGMA};
use crate::robots::rolling::model::Point;

/// One node in a step's contact problem: its contact Jacobian rows over v = (φ̇, ẋ_g, ẏ_g),
/// tangential (p, 1, 0) and normal (q, 0, 1) with (p, q) = (−a_y, a_x) for the lever arm a, the
/// shape's own velocity, and SAP's regularisation.
#[derive(Debug, Clone, Copy)]
pub(super) struct Node {
    pub(super) p: f64,
    pub(super) q: f64,
    pub(super) bt: f64,
    pub(super) bn: f64,
    pub(super) rt: f64,
    pub(super) rn: f64,
    // √R_t, √R_n and μ·√(R_t/R_n): the projection's scaled coordinates.
    pub(super) st: f64,
    pub(super) sn: f64,
    pub(super) mt: f64,
    pub(super) vhat: f64,
    // h·ct·ℓ while below the ground line at the step's start, else 0.
    pub(super) damp: f64,
}

/// A node's response at one contact velocity: impulse (tangential, normal), generalised
/// Hessian −∂γ/∂v_c (tt, tn, nn) and cost ½‖γ‖²_R.
pub(super) struct Response {
    pub(super) gt: f64,
    pub(super) gn: f64,
    pub(super) tt: f64,
    pub(super) tn: f64,
    pub(super) nn: f64,
    pub(super) cost: f64,
}

/// SAP's projection of y = −R⁻¹·(v_c − v̂) onto the friction cone in the R norm, for node `nd`
/// at contact velocity (`vt`, `vn`).
pub(super) fn project(mu: f64, nd: &Node, vt: f64, vn: f64) -> Response {
    let (rt, rn) = (nd.rt, nd.rn);
    let yt = -vt / rt;
    let yn = -(vn - nd.vhat) / rn;
    let (ty, ny) = (nd.st * yt.abs(), nd.sn * yn);
    let mt = nd.mt;
    if ty <= mt * ny {
        // Stiction: γ = y.
        return Response {
            gt: yt,
            gn: yn,
            tt: 1.0 / rt,
            tn: 0.0,
            nn: 1.0 / rn,
            cost: 0.5 * (rt * yt * yt + rn * yn * yn),
        };
    }
    if mt * ty <= -ny {
        return Response {
            gt: 0.0,
            gn: 0.0,
            tt: 0.0,
            tn: 0.0,
            nn: 0.0,
            cost: 0.0,
        };
    }
    // Sliding: the projection onto the cone's surface.
    let scale = 1.0 / (1.0 + mt * mt);
    let gn = (ny + mt * ty) * scale / nd.sn;
    let u = yt.signum();
    let gt = mu * u * gn;
    let f = scale / rn;
    Response {
        gt,
        gn,
        tt: f * mu * mu,
        tn: f * mu * u,
        nn: f,
        cost: 0.5 * (rt * gt * gt + rn * gn * gn),
    }
}

/// The per-step convex problem (module doc), for the nodes near the ground.
pub(super) struct StepSolver {
    pub(super) contact: Contact,
    pub(super) a: [f64; 3],
    pub(super) star: [f64; 3],
    pub(super) h: f64,
    // Every node this step: (height at t₀, lever arm, shape velocity, profile length).
    pub(super) all: Vec<(f64, Point, Point, f64)>,
    // The nodes in the problem, and whether each of `all` is among them.
    pub(super) near: Vec<Node>,
    pub(super) taken: Vec<bool>,
    pub(super) iterations: usize,
}

impl StepSolver {
    pub(super) fn new(contact: &Contact) -> Self {
        StepSolver {
            contact: *contact,
            a: [1.0; 3],
            star: [0.0; 3],
            h: 1.0,
            all: Vec::new(),
            near: Vec::new(),
            taken: Vec::new(),
            iterations: 0,
        }
    }

    pub(super) fn begin(&mut self, a: [f64; 3], star: [f64; 3], h: f64) {
        self.a = a;
        self.star = star;
        self.h = h;
        self.all.clear();
        self.near.clear();
        self.taken.clear();
        self.iterations = 0;
    }

    /// Adds a node at `height` above the ground at t₀, lever arm `arm` (world axes, from the
    /// CoM, at t₀ + h), shape velocity `shape` and profile length `len`.
    pub(super) fn node(&mut self, height: f64, arm: Point, shape: Point, len: f64) {
        self.all.push((height, arm, shape, len));
        self.taken.push(false);
    }

    /// Brings node `i` of `all` into the problem.
    pub(super) fn take(&mut self, i: usize) {
        let (height, arm, shape, len) = self.all[i];
        let c = &self.contact;
        let h = self.h;
        let (k, damping) = (c.kn * len, c.cn * len);
        let wt = arm[1] * arm[1] / self.a[0] + 1.0 / self.a[1];
        let rt = SIGMA * wt;
        let rn = 1.0 / (h * (h * k + damping));
        self.near.push(Node {
            p: -arm[1],
            q: arm[0],
            bt: shape[0],
            bn: shape[1],
            rt,
            rn,
            st: rt.sqrt(),
            sn: rn.sqrt(),
            mt: c.mu * (rt / rn).sqrt(),
            vhat: -k * height / (h * k + damping),
            damp: if height < 0.0 { h * c.ct * len } else { 0.0 },
        });
        self.taken[i] = true;
    }

    /// Cost, gradient and Hessian (upper triangle: 00, 01, 02, 11, 12, 22) at `v`.
    pub(super) fn eval(&self, v: &[f64; 3]) -> (f64, [f64; 3], [f64; 6]) {
        let mu = self.contact.mu;
        let dv = [0, 1, 2].map(|i| v[i] - self.star[i]);
        let mut cost = 0.5 * (0..3).map(|i| self.a[i] * dv[i] * dv[i]).sum::<f64>();
        let mut g = [0, 1, 2].map(|i| self.a[i] * dv[i]);
        let mut hm = [self.a[0], 0.0, 0.0, self.a[1], 0.0, self.a[2]];
        for nd in &self.near {
            let vt = nd.p * v[0] + v[1] + nd.bt;
            let vn = nd.q * v[0] + v[2] + nd.bn;
            let r = project(mu, nd, vt, vn);
            cost += r.cost + 0.5 * nd.damp * vt * vt;
            let ft = r.gt - nd.damp * vt;
            g[0] -= nd.p * ft + nd.q * r.gn;
            g[1] -= ft;
            g[2] -= r.gn;
            let tt = r.tt + nd.damp;
            hm[0] += tt * nd.p * nd.p + 2.0 * r.tn * nd.p * nd.q + r.nn * nd.q * nd.q;
            hm[1] += tt * nd.p + r.tn * nd.q;
            hm[2] += r.tn * nd.p + r.nn * nd.q;
            hm[3] += tt;
            hm[4] += r.tn;
            hm[5] += r.nn;
        }
        (cost, g, hm)
    }

    /// The cost's first and second derivatives along `dv` at `v + alpha·dv`.
    pub(super) fn along(&self, v: &[f64; 3], dv: &[f64; 3], alpha: f64) -> (f64, f64) {
        let mu = self.contact.mu;
        let w = [0, 1, 2].map(|i| v[i] + alpha * dv[i]);
        let (mut d, mut dd) = (0.0, 0.0);
        for i in 0..3 {
            d += self.a[i] * (w[i] - self.star[i]) * dv[i];
            dd += self.a[i] * dv[i] * dv[i];
        }
        for nd in &self.near {
            let vt = nd.p * w[0] + w[1] + nd.bt;
            let vn = nd.q * w[0] + w[2] + nd.bn;
            let (et, en) = (nd.p * dv[0] + dv[1], nd.q * dv[0] + dv[2]);
            let r = project(mu, nd, vt, vn);
            d -= (r.gt - nd.damp * vt) * et + r.gn * en;
            dd += (r.tt + nd.damp) * et * et + 2.0 * r.tn * et * en + r.nn * en * en;
        }
        (d, dd)
    }

    /// Solves the step from the guess `warm`, with the nodes within reach of the ground for
    /// node speeds up to `speed` (m/s); `None` when Newton does not converge.
    ///
    /// A node pushes (γ_n > 0: it is not in the polar cone) exactly when
    /// `height < (h + cn/kn)·(μ·|v_t| − v_n)`, so nodes above `(h + cn/kn)·(1 + μ)·speed` are
    /// left out, and checked against that condition after the solve.
    pub(super) fn solve(&mut self, speed: f64, warm: [f64; 3]) -> Option<[f64; 3]> {
        let c = self.contact;
        let reach = self.h + c.cn / c.kn;
        let margin = reach * (1.0 + c.mu) * speed;
        for i in 0..self.all.len() {
            if self.all[i].0 < margin {
                self.take(i);
            }
        }
        let mut v = warm;
        loop {
            v = self.newton(v)?;
            // A node left out that would push: add it and solve again.
            let mut added = false;
            for i in 0..self.all.len() {
                let (height, arm, shape, _) = self.all[i];
                if self.taken[i] {
                    continue;
                }
                let vt = -arm[1] * v[0] + v[1] + shape[0];
                let vn = arm[0] * v[0] + v[2] + shape[1];
                if height < reach * (c.mu * vt.abs() - vn) {
                    self.take(i);
                    added = true;
                }
            }
            if !added {
                return Some(v);
            }
        }
    }

    /// Newton's method with SAP's exact line search: the cost along the Newton direction is
    /// convex and C¹, so its minimiser is the root of the directional derivative, found by
    /// safeguarded Newton–bisection. (Armijo backtracking zig-zags between the stick and slide
    /// regions of a node, where the Hessian jumps, and stalls.)
    pub(super) fn newton(&mut self, mut v: [f64; 3]) -> Option<[f64; 3]> {
        // Converged when the step is below 1e-9 of the velocity scale (with a floor of 1 mm/s),
        // measured in the A norm: the sticking nodes' stiff 1/R_t terms leave round-off of
        // ≈ 1e-12 m/s.
        let scale = self.a[1].sqrt()
            * (self.star[1].hypot(self.star[2])
                + self.star[0].abs() * (self.a[0] / self.a[1]).sqrt()
                + 1e-3);
        for _ in 0..MAX_NEWTON {
            self.iterations += 1;
            let (_, g, h) = self.eval(&v);
            let hm = Matrix3::new(h[0], h[1], h[2], h[1], h[3], h[4], h[2], h[4], h[5]);
            let dv = hm.cholesky()?.solve(&Vector3::from(g)) * -1.0;
            let dv = [dv[0], dv[1], dv[2]];
            let size = (0..3)
                .map(|i| self.a[i] * dv[i] * dv[i])
                .sum::<f64>()
                .sqrt();
            if size <= 1e-9 * scale {
                return Some([v[0] + dv[0], v[1] + dv[1], v[2] + dv[2]]);
            }
            let d0 = (0..3).map(|i| g[i] * dv[i]).sum::<f64>();
            if d0 >= 0.0 {
                // Round-off: no descent left.
                return Some(v);
            }
            let (d1, dd1) = self.along(&v, &dv, 1.0);
            let alpha = if d1 <= 0.0 {
                1.0
            } else {
                let (mut lo, mut hi) = (0.0, 1.0);
                let (mut alpha, mut d, mut dd) = (1.0, d1, dd1);
                for _ in 0..50 {
                    if d > 0.0 {
                        hi = alpha;
                    } else {
                        lo = alpha;
                    }
                    let newton = alpha - d / dd;
                    alpha = if dd > 0.0 && newton > lo && newton < hi {
                        newton
                    } else {
                        0.5 * (lo + hi)
                    };
                    (d, dd) = self.along(&v, &dv, alpha);
                    if d.abs() <= 1e-10 * -d0 || hi - lo <= 1e-12 {
                        break;
                    }
                }
                alpha
            };
            v = [0, 1, 2].map(|i| v[i] + alpha * dv[i]);
        }
        None
    }
}
