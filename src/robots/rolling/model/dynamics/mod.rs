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
//! # Layout
//! This module holds the contact law, the options and the run; `shape` prepares a shape table
//! (interpolation, inertia and shape momentum), `sap` is one step's convex contact problem and
//! its Newton solve, and `stepping` the loop of steps from rest.
//!
//! Hand-written because no crate steps a rigid body with a morphing profile through SAP's
//! convex contact problem; the problem has three unknowns, so a dense 3×3 Newton is all it
//! needs (clarabel would solve the same conic problem with far more overhead per step).

mod sap;
mod shape;
mod stepping;

pub use shape::RollShape;

use std::f64::consts::PI;

use super::ShapeTable;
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

#[cfg(test)]
mod tests {
    use super::super::Point;
    use super::*;

    pub(super) const L: f64 = 0.2;
    pub(super) const MASS: f64 = 0.11;

    /// Equilateral triangle in the construction frame, `k` segments per edge, no repeated node.
    pub(super) fn triangle(k: usize) -> Vec<Point> {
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

    /// A table of `shape(t)` at `times`.
    pub(super) fn table(times: Vec<f64>, shape: impl Fn(f64) -> Vec<Point>) -> ShapeTable {
        let m = times.len();
        ShapeTable {
            nodes: times.iter().map(|&t| shape(t)).collect(),
            feasible: vec![true; m],
            pressures: vec![[0.0; 3]; m],
            t: times,
        }
    }

    /// The rigid triangle over `duration` s.
    pub(super) fn rigid(duration: f64) -> ShapeTable {
        table(vec![0.0, duration], |_| triangle(40))
    }

    /// `knots` equally spaced times over `duration` s.
    pub(super) fn grid(duration: f64, knots: usize) -> Vec<f64> {
        (0..knots)
            .map(|i| duration * i as f64 / (knots - 1) as f64)
            .collect()
    }

    /// The paper's contact without damping, friction `mu`.
    pub(super) fn quiet(mu: f64) -> Contact {
        Contact {
            cn: 0.0,
            ct: 0.0,
            mu,
            ..Contact::paper()
        }
    }
}
