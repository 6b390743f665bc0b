//! Rolling stage: the robot as one rigid-body frame at its CoM carrying a time-varying shape
//! (docs/models.md §3.3; paper eqs. 19–33), stepped with the ground contact implicit in the
//! velocities.
//!
//! # Equations
//! - State (φ, x_g, y_g, φ̇, ẋ_g, ẏ_g) of a body frame at the CoM, world frame x along the ground
//!   (uphill on a slope), y up from the ground line. m·r̈_g = F_c + m·g with
//!   g = 9.81·(−sin β, −cos β) m/s²; d/dt(I·φ̇ + h) = τ_c, I = m·r_p(t)², h = ∫ρ×ρ̇ dm the
//!   angular momentum of the shape change in the body frame (ρ: node position relative to the CoM).
//!   `simplified` is the paper's eq. 31, I(t)·φ̈ = τ_c (drops İ and h).
//! - Momentum form: the stepper carries H = I·φ̇ + h, so a step changes H by the contact's
//!   angular impulse alone and φ̇ = (H − h)/I needs only h and I at the step's end, never ḣ or İ.
//!   A free body conserves H exactly.
//! - Shape: node-wise cubic Hermite interpolation of the [`ShapeTable`] in time, with three-point
//!   (quadratic-exact) slopes, one-sided at the ends. Each segment keeps the mass it has in the
//!   first shape (uniform line density there), so the material is conserved; the CoM is then a
//!   fixed linear combination of the nodes, and I(t), h(t) are exact quadratic forms in the four
//!   Hermite basis values with one 4×4 Gram matrix per interval (precomputed in
//!   [`RollShape::new`]; build a [`RollShape`] once per table in a fit). For inextensible edges
//!   (constant segment lengths) this is exactly the paper's eqs. 11–12. Steps divide the table's
//!   intervals evenly, so no step straddles a break of the interpolant.
//! - Contact (eqs. 24–28): each node carries the profile length `ℓ_i` it stands for (half of each
//!   adjacent segment), a compliant normal law per unit length `f_n = max(0, kn·d − cn·v_n)` (no
//!   adhesion), Coulomb friction `|f_t| ≤ μ·f_n`, and a tangential damping `−ct·v_t` while the
//!   node is below the ground line at the step's start.
//!
//! # Time stepping (SAP)
//! One step of length h from t₀ is the convex problem of Castro, Permenter & Han's SAP ("An
//! unconstrained convex formulation of compliant contact", IEEE T-RO 2023) in the three
//! velocities v = (φ̇, ẋ_g, ẏ_g) at t₀ + h:
//!
//! `v⁺ = argmin ½‖v − v*‖²_A + Σ_i ½‖P_F(y_i(v))‖²_{R_i} + Σ_{i below} ½·h·ct·ℓ_i·v_t,i²`,
//!
//! with A = diag(I(t₀+h), m, m), v* the free motion (H unchanged, gravity's impulse added), the
//! node's contact velocity `v_c = J_i·v + b_i` (J_i from the lever arm R(φ₀)·ρ_i(t₀+h); b_i the
//! shape's own displacement over the step, R(φ₀)·(ρ_i(t₀+h) − ρ_i(t₀))/h), and
//! `y_i = −R_i⁻¹·(v_c − v̂)` projected onto the friction cone in the R_i norm. The normal
//! regularisation is the compliance itself: `R_n = 1/(h·(h·k + c))`, `v̂_n = −k·φ₀/(h·k + c)`
//! with k = kn·ℓ_i, c = cn·ℓ_i and φ₀ the node's height at t₀, so inside the cone
//! `γ_n = h·(k·d⁺ − c·v_n)`, the compliant law at the penetration d⁺ the step predicts. The
//! friction regularisation is SAP's `R_t = σ·w_t`, σ = 10⁻³, w_t the node's tangential Delassus
//! entry `J_t·A⁻¹·J_tᵀ`: a sticking node slips at `R_t·γ_t`, ≈ 10⁻⁷ m/s under the robot's weight
//! on a 20° slope (tested), four decades below what the former regularised tanh law allowed at
//! its v_eps = 1 mm/s, so a stuck body stays put. Sliding, the cone projection lifts a node by
//! ≈ (h + cn/kn)·μ·|v_t| (≈ 60 µm at 0.1 m/s): SAP's price for convexity.
//! The problem is strictly convex and C¹ with a piecewise-smooth gradient; Newton with the
//! generalised Hessian `A + Σ J_iᵀ·G_i·J_i` (3×3) and Armijo backtracking converges in a few
//! iterations, warm-started from the last step. Positions follow by the semi-implicit Euler
//! update `q⁺ = q₀ + h·v⁺`, so the scheme is first order in h; the cone projection's regions
//! are SAP's (stick, slide, separate).
//!
//! A node pushes exactly when `φ₀ < (h + cn/kn)·(μ·|v_t| − v_n)`; only nodes within
//! `(h + cn/kn)·(1 + μ)·V` of the ground (V bounds a node's speed in the step) enter the
//! problem, and after the solve every other node is checked against that condition, the step
//! solved again with it when it would have pushed.
//!
//! # Cost and accuracy
//! The step follows the shape actuation: [`DEFAULT_STEP`] = 1 ms, five steps per 5-ms table
//! interval; the penalty contact's kHz modes are inside the implicit solve, not the step size.
//! On the paper schedule (defaults, level) a 5-s roll is 5000 steps and 12.8k Newton iterations
//! (2.6 a step), ≈ 40 ms on this shared 2-core machine at a load average of 3–7 (the former
//! Dopri5: 84k right-hand sides, 137 ms). Level / 8° strides for steps of 2, 1, 0.5, 0.25 ms:
//! 106.9 / 25.1, 102.8 / 25.5, 102.5 / 25.6, 102.7 / 25.3 mm. The plateau is the implicit
//! scheme's: at ms steps an impact of a landing corner is inelastic, while the contact's own
//! restitution (cn gives a damping ratio ≈ 0.4) appears only once the 1.5-ms contact period
//! is resolved: 103.0, 104.0, 104.2 mm at 100, 50, 25 µs (with the sample-by-sample table,
//! which gave 102.8 mm at 1 ms), towards the penalty model's 106.2 mm.
//! The rocking during the hold (2–3.6 s) is less lively than with the resolved contact, and the
//! level stride ends 3 % shorter.
//!
//! # Parameters ([`Contact`], SI inside)
//! | name | unit | default | range | meaning |
//! |---|---|---|---|---|
//! | mass | g | 110 | 10–1000 | total mass (argument of [`roll`]) |
//! | kn | N/mm² | 10 | 0.1–1000 | ground normal stiffness per mm of profile |
//! | cn | N·s/mm² | 2e-3 | 0–1 | ground normal damping per mm |
//! | mu | – | 0.5 | 0.05–2 | Coulomb friction |
//! | ct | N·s/mm² | 2e-6 | 0–1e-2 | tangential damping per mm |
//!
//! Hand-written because no crate steps a rigid body with a morphing profile through SAP's
//! convex contact problem; the problem has three unknowns, so a dense 3×3 Newton is all it
//! needs (clarabel would solve the same conic problem with far more overhead per step).

use std::f64::consts::PI;

use nalgebra::{Matrix3, Vector3};

use super::{Point, ShapeTable};
use crate::error::{Error, Result};

/// Gravitational acceleration (m/s²).
pub const G: f64 = 9.81;
/// The default (largest) time step (s).
pub const DEFAULT_STEP: f64 = 1e-3;
/// The most time steps in one run.
pub const MAX_STEPS: usize = 50_000_000;
/// At most this many output samples in one run.
pub const MAX_SAMPLES: usize = 10_000_000;
/// SAP's friction regularisation: R_t = σ·w_t.
const SIGMA: f64 = 1e-3;
/// Newton iterations per step before the step fails.
const MAX_NEWTON: usize = 100;

/// Ground contact law per unit length of profile (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Normal stiffness kn (N/m per m of profile, i.e. N/m²).
    pub kn: f64,
    /// Normal damping cn (N·s/m²).
    pub cn: f64,
    /// Coulomb friction coefficient μ.
    pub mu: f64,
    /// Tangential damping ct (N·s/m²).
    pub ct: f64,
}

impl Contact {
    /// The defaults of docs/models.md §3: kn 10 N/mm², cn 2e-3 N·s/mm², μ 0.5, ct 2e-6 N·s/mm².
    pub fn paper() -> Self {
        Contact {
            kn: 1.0e7,
            cn: 2.0e3,
            mu: 0.5,
            ct: 2.0,
        }
    }

    fn check(&self) -> Result<()> {
        let ok = |v: f64, positive: bool| v.is_finite() && (v > 0.0 || (!positive && v == 0.0));
        if ok(self.kn, true) && ok(self.cn, false) && ok(self.mu, false) && ok(self.ct, false) {
            Ok(())
        } else {
            Err(Error::Invalid(format!(
                "rolling contact: need finite kn > 0, cn ≥ 0, mu ≥ 0, ct ≥ 0 \
                 (got kn {}, cn {}, mu {}, ct {} in SI)",
                self.kn, self.cn, self.mu, self.ct
            )))
        }
    }
}

/// How to run the rolling stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollOptions {
    /// Ground slope β (rad); the world x axis runs uphill.
    pub slope: f64,
    /// The paper's eq. 31: I·φ̈ = τ, dropping İ and the shape's own angular momentum h.
    pub simplified: bool,
    /// Largest time step (s); each table interval is divided into equal steps no longer.
    pub step: f64,
    /// Output sampling interval (s).
    pub sample_dt: f64,
    /// Body angle at the start (rad): the rotation from the construction frame to the world;
    /// π (the default) turns the construction x axis side (edge 1) down onto the ground.
    pub phi0: f64,
}

impl Default for RollOptions {
    fn default() -> Self {
        RollOptions {
            slope: 0.0,
            simplified: false,
            step: DEFAULT_STEP,
            sample_dt: 0.01,
            phi0: PI,
        }
    }
}

/// The outcome of one rolling run, sampled every `sample_dt` (and at the end).
#[derive(Debug, Clone, PartialEq)]
pub struct RollRun {
    /// Sample times (s).
    pub t: Vec<f64>,
    /// CoM x in the world (slope) frame (m).
    pub x: Vec<f64>,
    /// CoM y in the world (slope) frame, above the ground line (m).
    pub y: Vec<f64>,
    /// Body angle φ (rad), unwrapped.
    pub phi: Vec<f64>,
    /// Time steps taken.
    pub steps: usize,
    /// Newton iterations over all steps.
    pub newton_iterations: usize,
    /// Deepest penetration of any node into the ground at the steps' ends (m).
    pub max_penetration: f64,
}

/// CoM x advance over `run` (m): last sample minus first, 0 for an empty run.
pub fn stride(run: &RollRun) -> f64 {
    match (run.x.first(), run.x.last()) {
        (Some(a), Some(b)) => b - a,
        _ => 0.0,
    }
}

/// Runs the rolling stage driven by `table` for a body of `mass` (kg) from rest on the ground.
///
/// Shorthand for [`RollShape::new`] then [`RollShape::roll`]; build the [`RollShape`] once to
/// reuse it across contact parameters.
///
/// # Errors
/// [`Error::Invalid`] for a malformed table or bad parameters, [`Error::Integration`] when a
/// step's contact problem does not converge.
pub fn roll(
    table: &ShapeTable,
    mass: f64,
    contact: &Contact,
    opts: &RollOptions,
) -> Result<RollRun> {
    RollShape::new(table, mass)?.roll(contact, opts)
}

/// A shape table prepared for the dynamics: node positions and Hermite slopes relative to the
/// CoM, and per-interval coefficients of the inertia I(t) and the shape's angular momentum h(t).
#[derive(Debug, Clone)]
pub struct RollShape {
    t: Vec<f64>,
    n: usize,
    mass: f64,
    // At knot k, node i: position relative to the CoM and its time slope (index k·n + i).
    rel: Vec<Point>,
    rel_slope: Vec<Point>,
    // Interval k: I = Σ_{q≤r} G_qr·B_q·B_r (off-diagonal entries doubled), pairs in SYM order.
    gram: Vec<[f64; 10]>,
    // Interval k: h = (1/Δ)·Σ_{q<r} K_qr·(B_q·B'_r − B_r·B'_q), pairs in SKEW order.
    skew: Vec<[f64; 6]>,
    // Length of profile each node stands for in the ground contact (m): half of each adjacent
    // segment in the first shape, the same material share as its mass.
    support: Vec<f64>,
    // Largest node distance from the CoM over the table (m).
    reach: f64,
}

const SYM: [(usize, usize); 10] = [
    (0, 0),
    (0, 1),
    (0, 2),
    (0, 3),
    (1, 1),
    (1, 2),
    (1, 3),
    (2, 2),
    (2, 3),
    (3, 3),
];
const SKEW: [(usize, usize); 6] = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];

fn dot(a: Point, b: Point) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

fn cross(a: Point, b: Point) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn sub(a: Point, b: Point) -> Point {
    [a[0] - b[0], a[1] - b[1]]
}

/// Cubic Hermite basis on τ ∈ [0, 1] (values, then d/dτ) for the data (p_k, Δ·m_k, p_k+1, Δ·m_k+1).
fn hermite(tau: f64) -> ([f64; 4], [f64; 4]) {
    let t2 = tau * tau;
    let t3 = t2 * tau;
    (
        [
            2.0 * t3 - 3.0 * t2 + 1.0,
            t3 - 2.0 * t2 + tau,
            -2.0 * t3 + 3.0 * t2,
            t3 - t2,
        ],
        [
            6.0 * t2 - 6.0 * tau,
            3.0 * t2 - 4.0 * tau + 1.0,
            -6.0 * t2 + 6.0 * tau,
            3.0 * t2 - 2.0 * tau,
        ],
    )
}

impl RollShape {
    /// Prepares `table` for a body of `mass` (kg).
    ///
    /// Each segment (node i → i+1, and the last node → the first) keeps the mass it has in the
    /// first shape (uniform line density there); a closing node that repeats the first is a
    /// zero-length, massless segment.
    ///
    /// # Errors
    /// [`Error::Invalid`] for fewer than two times, times not strictly increasing, a shape count
    /// that differs from the time count, shapes of differing node counts or fewer than three
    /// nodes, non-finite coordinates, a first shape of zero length, or a mass that is not
    /// positive and finite.
    pub fn new(table: &ShapeTable, mass: f64) -> Result<Self> {
        let t = &table.t;
        let m = t.len();
        if m < 2 || table.nodes.len() != m {
            return Err(Error::Invalid(format!(
                "rolling: the shape table needs ≥ 2 times and one shape per time (got {} times, {} shapes)",
                m,
                table.nodes.len()
            )));
        }
        if let Some(w) = t
            .windows(2)
            .find(|w| !(w[0].is_finite() && w[1].is_finite() && w[1] > w[0]))
        {
            return Err(Error::Invalid(format!(
                "rolling: shape table times must be finite and increasing (found {} then {})",
                w[0], w[1]
            )));
        }
        if !(mass.is_finite() && mass > 0.0) {
            return Err(Error::Invalid(format!(
                "rolling: mass must be positive (got {mass} kg)"
            )));
        }
        let n = table.nodes[0].len();
        if n < 3 {
            return Err(Error::Invalid(format!(
                "rolling: a shape needs ≥ 3 nodes (got {n})"
            )));
        }
        for (k, shape) in table.nodes.iter().enumerate() {
            if shape.len() != n {
                return Err(Error::Invalid(format!(
                    "rolling: shape {k} (t = {} s) has {} nodes, shape 0 has {n}",
                    t[k],
                    shape.len()
                )));
            }
            if let Some(i) = shape
                .iter()
                .position(|p| !(p[0].is_finite() && p[1].is_finite()))
            {
                return Err(Error::Invalid(format!(
                    "rolling: shape {k} (t = {} s) has a non-finite node {i}",
                    t[k]
                )));
            }
        }
        let first = &table.nodes[0];
        let lens: Vec<f64> = (0..n)
            .map(|j| {
                let d = sub(first[(j + 1) % n], first[j]);
                d[0].hypot(d[1])
            })
            .collect();
        let total: f64 = lens.iter().sum();
        if total.is_nan() || total <= 0.0 {
            return Err(Error::Invalid(
                "rolling: the first shape has zero length".into(),
            ));
        }
        let seg_mass: Vec<f64> = lens.iter().map(|l| mass * l / total).collect();
        // The CoM of fixed segment masses is a fixed linear combination of the nodes.
        let weight: Vec<f64> = (0..n)
            .map(|i| (seg_mass[(i + n - 1) % n] + seg_mass[i]) / (2.0 * mass))
            .collect();

        let slope_at = |k: usize, i: usize| -> Point {
            let p = |k: usize| table.nodes[k][i];
            let secant = |k: usize| {
                let h = t[k + 1] - t[k];
                let d = sub(p(k + 1), p(k));
                [d[0] / h, d[1] / h]
            };
            // Three-point (quadratic-exact) slopes, one-sided at the ends.
            if m == 2 {
                return secant(0);
            }
            let mix = |a: Point, wa: f64, b: Point, wb: f64| {
                [wa * a[0] + wb * b[0], wa * a[1] + wb * b[1]]
            };
            let (a, wa, b, wb) = super::slope_weights(t, k);
            mix(secant(a), wa, secant(b), wb)
        };

        let mut rel = Vec::with_capacity(m * n);
        let mut rel_slope = Vec::with_capacity(m * n);
        let mut slopes = vec![[0.0; 2]; n];
        for k in 0..m {
            let nodes = &table.nodes[k];
            let (mut c, mut cd) = ([0.0; 2], [0.0; 2]);
            for i in 0..n {
                slopes[i] = slope_at(k, i);
                for d in 0..2 {
                    c[d] += weight[i] * nodes[i][d];
                    cd[d] += weight[i] * slopes[i][d];
                }
            }
            for i in 0..n {
                rel.push(sub(nodes[i], c));
                rel_slope.push(sub(slopes[i], cd));
            }
        }

        let mut gram = Vec::with_capacity(m - 1);
        let mut skew = Vec::with_capacity(m - 1);
        for k in 0..m - 1 {
            let dt = t[k + 1] - t[k];
            let e = |i: usize| -> [Point; 4] {
                let (a, b) = (k * n + i, (k + 1) * n + i);
                let (sa, sb) = (rel_slope[a], rel_slope[b]);
                [
                    rel[a],
                    [dt * sa[0], dt * sa[1]],
                    rel[b],
                    [dt * sb[0], dt * sb[1]],
                ]
            };
            let mut g = [0.0; 10];
            let mut h = [0.0; 6];
            let mut ea = e(0);
            for (j, &mj) in seg_mass.iter().enumerate() {
                let eb = e((j + 1) % n);
                // Segment j: ρ(σ) = (1−σ)·a + σ·b, so ∫|ρ|² dm = mj/3·(a·a + a·b + b·b) and
                // ∫ρ×ρ̇ dm = mj/6·(2a×ȧ + a×ḃ + b×ȧ + 2b×ḃ).
                for (slot, &(q, r)) in g.iter_mut().zip(&SYM) {
                    let v = dot(ea[q], ea[r])
                        + 0.5 * (dot(ea[q], eb[r]) + dot(eb[q], ea[r]))
                        + dot(eb[q], eb[r]);
                    let twice = if q == r { 1.0 } else { 2.0 };
                    *slot += twice * mj / 3.0 * v;
                }
                for (slot, &(q, r)) in h.iter_mut().zip(&SKEW) {
                    let v = 2.0 * cross(ea[q], ea[r])
                        + cross(ea[q], eb[r])
                        + cross(eb[q], ea[r])
                        + 2.0 * cross(eb[q], eb[r]);
                    *slot += mj / 6.0 * v;
                }
                ea = eb;
            }
            gram.push(g);
            skew.push(h);
        }
        let support = (0..n)
            .map(|i| 0.5 * (lens[(i + n - 1) % n] + lens[i]))
            .collect();
        let reach = rel.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max);
        Ok(RollShape {
            t: t.clone(),
            n,
            mass,
            rel,
            rel_slope,
            gram,
            skew,
            support,
            reach,
        })
    }

    /// I(t) = m·r_p(t)² on interval `k` at basis values `b`.
    fn inertia(&self, k: usize, b: &[f64; 4]) -> f64 {
        self.gram[k]
            .iter()
            .zip(&SYM)
            .map(|(g, &(q, r))| g * b[q] * b[r])
            .sum()
    }

    /// h(t) = ∫ρ×ρ̇ dm on interval `k` at basis values `b`, `db` (d/dτ).
    fn spin(&self, k: usize, b: &[f64; 4], db: &[f64; 4]) -> f64 {
        let dt = self.t[k + 1] - self.t[k];
        self.skew[k]
            .iter()
            .zip(&SKEW)
            .map(|(c, &(q, r))| c * (b[q] * db[r] - b[r] * db[q]))
            .sum::<f64>()
            / dt
    }

    /// Node `i`'s position relative to the CoM (body axes) on interval `k` at basis values `b`.
    fn node(&self, k: usize, i: usize, b: &[f64; 4]) -> Point {
        let n = self.n;
        let dt = self.t[k + 1] - self.t[k];
        let (ra, rb) = (self.rel[k * n + i], self.rel[(k + 1) * n + i]);
        let (sa, sb) = (self.rel_slope[k * n + i], self.rel_slope[(k + 1) * n + i]);
        let (b1, b3) = (b[1] * dt, b[3] * dt);
        [
            b[0] * ra[0] + b1 * sa[0] + b[2] * rb[0] + b3 * sb[0],
            b[0] * ra[1] + b1 * sa[1] + b[2] * rb[1] + b3 * sb[1],
        ]
    }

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
        let setup = Setup {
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
    fn resting_height(&self, phi: f64, contact: &Contact, load: f64) -> Result<f64> {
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
    fn simulate(
        &self,
        contact: &Contact,
        setup: &Setup,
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

/// Settings of one run beyond the contact law.
struct Setup {
    gravity: Point,
    simplified: bool,
    step: f64,
}

/// Counters of one run.
#[derive(Debug, Default)]
struct Stats {
    steps: usize,
    newton_iterations: usize,
    max_penetration: f64,
}

/// One node in a step's contact problem: its contact Jacobian rows over v = (φ̇, ẋ_g, ẏ_g),
/// tangential (p, 1, 0) and normal (q, 0, 1) with (p, q) = (−a_y, a_x) for the lever arm a, the
/// shape's own velocity, and SAP's regularisation.
#[derive(Debug, Clone, Copy)]
struct Node {
    p: f64,
    q: f64,
    bt: f64,
    bn: f64,
    rt: f64,
    rn: f64,
    // √R_t, √R_n and μ·√(R_t/R_n): the projection's scaled coordinates.
    st: f64,
    sn: f64,
    mt: f64,
    vhat: f64,
    // h·ct·ℓ while below the ground line at the step's start, else 0.
    damp: f64,
}

/// A node's response at one contact velocity: impulse (tangential, normal), generalised
/// Hessian −∂γ/∂v_c (tt, tn, nn) and cost ½‖γ‖²_R.
struct Response {
    gt: f64,
    gn: f64,
    tt: f64,
    tn: f64,
    nn: f64,
    cost: f64,
}

/// SAP's projection of y = −R⁻¹·(v_c − v̂) onto the friction cone in the R norm, for node `nd`
/// at contact velocity (`vt`, `vn`).
fn project(mu: f64, nd: &Node, vt: f64, vn: f64) -> Response {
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
struct StepSolver {
    contact: Contact,
    a: [f64; 3],
    star: [f64; 3],
    h: f64,
    // Every node this step: (height at t₀, lever arm, shape velocity, profile length).
    all: Vec<(f64, Point, Point, f64)>,
    // The nodes in the problem, and whether each of `all` is among them.
    near: Vec<Node>,
    taken: Vec<bool>,
    iterations: usize,
}

impl StepSolver {
    fn new(contact: &Contact) -> Self {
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

    fn begin(&mut self, a: [f64; 3], star: [f64; 3], h: f64) {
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
    fn node(&mut self, height: f64, arm: Point, shape: Point, len: f64) {
        self.all.push((height, arm, shape, len));
        self.taken.push(false);
    }

    /// Brings node `i` of `all` into the problem.
    fn take(&mut self, i: usize) {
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
    fn eval(&self, v: &[f64; 3]) -> (f64, [f64; 3], [f64; 6]) {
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
    fn along(&self, v: &[f64; 3], dv: &[f64; 3], alpha: f64) -> (f64, f64) {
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
    fn solve(&mut self, speed: f64, warm: [f64; 3]) -> Option<[f64; 3]> {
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
    fn newton(&mut self, mut v: [f64; 3]) -> Option<[f64; 3]> {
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

#[cfg(test)]
mod tests {
    use super::super::mass_properties;
    use super::*;

    const L: f64 = 0.2;
    const MASS: f64 = 0.11;

    /// Equilateral triangle in the construction frame, `k` segments per edge, no repeated node.
    fn triangle(k: usize) -> Vec<Point> {
        let corners = [[0.0, 0.0], [L, 0.0], [L / 2.0, -L * 3f64.sqrt() / 2.0]];
        let mut nodes = Vec::new();
        for e in 0..3 {
            let (a, b) = (corners[e], corners[(e + 1) % 3]);
            for i in 0..k {
                let s = i as f64 / k as f64;
                nodes.push([a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])]);
            }
        }
        nodes
    }

    fn table(times: Vec<f64>, shape: impl Fn(f64) -> Vec<Point>) -> ShapeTable {
        let m = times.len();
        ShapeTable {
            nodes: times.iter().map(|&t| shape(t)).collect(),
            feasible: vec![true; m],
            pressures: vec![[0.0; 3]; m],
            t: times,
        }
    }

    fn rigid(duration: f64) -> ShapeTable {
        table(vec![0.0, duration], |_| triangle(40))
    }

    fn grid(duration: f64, knots: usize) -> Vec<f64> {
        (0..knots)
            .map(|i| duration * i as f64 / (knots - 1) as f64)
            .collect()
    }

    fn quiet(mu: f64) -> Contact {
        Contact {
            cn: 0.0,
            ct: 0.0,
            mu,
            ..Contact::paper()
        }
    }

    #[test]
    fn mass_properties_of_the_prepared_table() {
        let shape = RollShape::new(&rigid(1.0), MASS).unwrap();
        let (b, db) = hermite(0.3);
        // L/√6 is the exact gyration radius of the equilateral triangle (docs/models.md §3.2).
        let i_exact = MASS * L * L / 6.0;
        assert!((shape.inertia(0, &b) - i_exact).abs() < 1e-12 * i_exact);
        assert!(shape.spin(0, &b, &db).abs() < 1e-15);
        let (c, rp) = mass_properties(&triangle(40));
        assert!((c[0] - 0.1).abs() < 1e-12 && (c[1] + L / (2.0 * 3f64.sqrt())).abs() < 1e-12);
        assert!((rp - L / 6f64.sqrt()).abs() < 1e-12);
        // Every node stands for its share of the profile: 3L in all.
        assert!((shape.support.iter().sum::<f64>() - 3.0 * L).abs() < 1e-15);
    }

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
        setup: &Setup,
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
        let setup = Setup {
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
            let setup = Setup {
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

    fn free_setup(simplified: bool, step: f64) -> Setup {
        Setup {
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
