//! Pressure-operated soft snake (docs/models.md §2; Luo, Agheli & Onal, IDETC 2014).
//!
//! N rigid links (mass m, inertia J, half-length l1) joined by N−1 constant-curvature soft
//! segments of arc length l2. Link 0 is the tail, link N−1 the head. Generalised coordinates
//! q = (x₀, y₀, θ₀ … θ_{N−1}): the centre of the tail link and every link's angle.
//!
//! # Equations
//! - Kinematics, exact and non-singular when straight: with ū_k = (θ_k+θ_{k+1})/2,
//!   w_k = (θ_{k+1}−θ_k)/2, e(φ) = (cos φ, sin φ), sinc w = sin w / w,
//!   r_{k+1} = r_k + l1·e(θ_k) + l2·sinc(w_k)·e(ū_k) + l1·e(θ_{k+1})
//!   (the chord of an arc of length l2 turning from θ_k to θ_{k+1}). The paper's eqs. 3/17 divide
//!   by κ and are dimensionally wrong; sinc and its two derivatives use their Taylor series for
//!   |w| < 0.1 so nothing cancels catastrophically at κ = 0.
//! - Lagrange: M(q)·q̈ = Σ_k J_kᵀ(f_k − m·J̇_k·q̇) + [0, 0, Dᵀτ], M = m·Σ J_kᵀJ_k +
//!   diag(0, 0, J·I_N), J_k = ∂r_k/∂q, written analytically (checked against finite differences by
//!   proptest); J̇_k·q̇ is the quadratic velocity term, also analytic.
//! - Segment moment τ_k = u_k − EI·κ_k − η·κ̇_k, κ_k = (θ_k − θ_{k+1})/l2, u_k = ΔS·l2·P̃_k. The
//!   paper has only the pressure term; without the stiffness a constant pressure bends a segment
//!   without bound and friction never shapes the body.
//! - Actuators: two chambers per segment, one bending each way, u_k = u⁺_k − u⁻_k, each with a
//!   first-order lag τ·u̇ = ΔS·l2·P_cmd − u, τ = `tau_a` while a chamber is commanded to
//!   inflate and `tau_vent` while it vents. With `tau_vent` = `tau_a` this is exactly the
//!   single lag τ_a·dP̃/dt = P(t) − P̃ on the net pressure (the equations are linear).
//! - Gait (serpentine square wave): P_k(t) = P0·sign(sin(2π·f·t + k·Δφ)); the wave travels from
//!   head to tail, so the snake crawls headward (+x from the initial straight pose).
//! - Friction on every link: set-valued anisotropic Coulomb friction (paper eq. 5 with the sign of
//!   its second row fixed), separate along the link's tangent t_k = e(θ_k) and normal
//!   n_k = e(θ_k + π/2): f_k = −m·g·[Ut·s_t·t_k + Un·s_n·n_k] with s ∈ sign(v) (any value in
//!   [−1, 1] at v = 0), v_t, v_n the link centre's velocity along t_k, n_k. It acts at the link
//!   centre, so it exerts no couple about the link itself (the paper's assumption too). This is the
//!   limit of the former `Ut·tanh(v_t/v_eps)`, `Un·tanh(v_n/v_eps)`, not the elliptic law
//!   ‖diag(Ut, Un)·v‖, which has another limit.
//! - l1 = 0 is the paper's simplified model, l1 > 0 its complete model; the same code does both
//!   and the complete model tends to the simplified one as l1 → 0 (tested).
//!
//! # Time-stepping
//! A fixed step h (parameter `dt`, default 5 ms; a run takes the largest step ≤ dt that divides
//! its duration), Moreau's midpoint scheme:
//! q_mid = q + h/2·v; M, the contact Jacobians and the velocity-quadratic forces at q_mid (those
//! with the initial v); then
//! v⁺ = argmin ½‖v⁺ − v*‖²_M̂ + Σ_c μ_c·|g_c·v⁺|, q⁺ = q_mid + h/2·v⁺,
//! with one "contact" c per link and direction (g_c = t_kᵀJ_k or n_kᵀJ_k, μ_c = h·m·g·U).
//! M̂ = M + h/2·C + h²/4·K takes the segments' damping C and stiffness K implicitly (the spring at
//! the step's mean angle, the damper at its mean rate: trapezoidal, energy-neutral for the
//! spring), and v* is the velocity without friction. The actuator torque enters as its exact mean
//! over the step: the lags are linear with a piecewise-constant command, so each chamber is
//! integrated in closed form (u ends at c + (u₀ − c)·e^(−s/τ) after a piece s), switches inside
//! a step included; nothing depends on where a switch falls against the step grid.
//!
//! The step's problem is strictly convex but not smooth. Its dual is a box QP in the impulses,
//! min ½λᵀAλ − bᵀλ over |λ_c| ≤ μ_c, A = G·M̂⁻¹·Gᵀ, b = G·v*, v⁺ = v* − M̂⁻¹·Gᵀλ: 2N impulses on
//! N + 2 velocities, so A is singular whenever more contacts stick than the body has degrees of
//! freedom (the stuck impulses are then not unique; v⁺ is). [`BoxQp`](qp::BoxQp) solves it by a primal
//! active set, warm-started from the previous step: each iteration factors A on the free (stuck)
//! set with symmetric pivoting, dropping dependent rows, and either steps to the face's minimiser
//! or descends along a zero-curvature direction to the next bound. Its objective never rises and
//! its bound multipliers are the gradient itself, so the non-unique stuck impulses that make a
//! primal–dual active-set (semismooth Newton) update cycle after valve switches cannot; if it
//! still stalls (a cap of 4·2N + 10 iterations), clarabel's interior-point method solves the QP
//! and the active set polishes its answer ([`StepStats::fallbacks`] counts these steps). A stuck
//! contact's velocity is zero to rounding (|g_c·v| < 1e-14 m/s, tested), and when the stuck rows
//! have full rank v⁺ is set to exactly 0: a body held below its friction limit does not move by
//! a single bit (tested). No crate solves this: the QP is tiny (10 × 10 at N = 5) and is solved
//! 2400 times a run, where a warm start is worth more than a general solver's generality, and
//! clarabel, the general solver at hand, neither warm-starts nor lands exactly on the bounds.
//!
//! # Why this scheme, measured
//! Mean CoM speeds (mm/s) of 12-s runs from rest at the defaults, against the exact-Coulomb
//! reference 19.26 / 22.89 / 22.79 / 11.78 / 26.53 (1/6, 1/4, 1/3 Hz at 4.5 psi; 3.5 and 5 psi at
//! 1/3 Hz), with the active-set iterations per step and fallbacks over the five runs
//! (`explore_steps`, `cargo test --release --lib crate::robots::snake::model::simulate::tests::explore_steps --
//! --ignored --nocapture`):
//!
//! | h (ms) | 1/6 Hz | 1/4 Hz | 1/3 Hz | 3.5 psi | 5 psi | worst error | iterations/step | fallbacks |
//! |---|---|---|---|---|---|---|---|---|
//! | 20 | 19.201 | 23.029 | 22.866 | 11.649 | 26.661 | −1.11 % | 1.279 | 0 |
//! | 10 | 19.230 | 22.944 | 22.828 | 11.710 | 26.559 | −0.59 % | 1.141 | 0 |
//! | 7.5 | 19.240 | 22.937 | 22.813 | 11.732 | 26.547 | −0.41 % | 1.105 | 0 |
//! | **5** | **19.247** | **22.923** | **22.805** | **11.748** | **26.541** | **−0.27 %** | **1.070** | **0** |
//! | 2.5 | 19.254 | 22.905 | 22.797 | 11.764 | 26.535 | −0.13 % | 1.035 | 0 |
//! | 1.25 | 19.257 | 22.898 | 22.794 | 11.773 | 26.534 | −0.06 % | 1.018 | 0 |
//! | 0.625 | 19.258 | 22.894 | 22.792 | 11.777 | 26.534 | −0.03 % | 1.009 | 0 |
//!
//! The error is first order in h, as the independent time-stepping found: some hundred
//! stick–slip switches a run keep it there. The default 5 ms is the largest of these steps where
//! every headline speed is within 0.5 % of the reference (worst 3.5 psi, −0.27 %) and halving it
//! moves none by 0.3 % (worst 0.14 %; both tested). Richardson extrapolation 2·V(h/2) − V(h)
//! from 10 and 5 ms is within 0.05 % of the reference but costs 1.5 runs and gives no single
//! trajectory for track fits; from 20 and 10 ms it costs as much as one 5-ms run and is no
//! better (worst −0.28 %), so it is not used. Taking the velocity-quadratic forces at an
//! extrapolated mean velocity 1.5·v − 0.5·v_prev makes the frictionless scheme second order but
//! multiplied its momentum drift 10–30-fold at h = 0.25–2 ms (the first-order term telescopes
//! over the steps), so they are taken at v. Cost: a 12-s run is 2400 steps of one 7 × 7
//! Cholesky, one 10 × 10 pivoted one and ≈ 1.07 active-set iterations: 4.9 ms (`cargo bench
//! --bench snake -- snake/simulate_12s`, criterion interval 4.65–5.12 ms on the 2-core build
//! machine at a load of ≈ 1.5), where the regularised model needed 73 ms and 60k right-hand-side
//! evaluations.
//!
//! Conservation with friction off holds to the scheme's order only: over 3 s of a fast bent
//! motion the energy, momentum and angular momentum drift by 3–7 % at h = 0.25 ms and the drifts
//! halve with h (tested); with actuation, the CoM of a frictionless body drifts 0.69 mm (0.35 mm at 2.5 ms) in
//! 12 s at the default step.
//!
//! # Sensitivities
//! [`Snake::simulate_with_sensitivities`] carries S_q = ∂q/∂p and S_v = ∂v/∂p for up to
//! [`LANES`](crate::numeric::dual::LANES) parameters beside the run, so one run gives the CoM samples, the mean speed and their
//! derivatives: least-squares fits take their Jacobian from it instead of a run per parameter.
//! Once a step's friction problem has found its final active set (stuck contacts free inside
//! the box, sliding ones at ±μ_c) the step map is smooth, so it is differentiated implicitly:
//! the step's equations M̂(v⁺ − v) − h·f + Gᵀλ = 0 and G_F·v⁺ = 0 (stuck contacts do not move)
//! give a linear system in dv⁺, dλ_F that the step's own Cholesky of M̂ and pivoted factor of A
//! on the free set solve (`Tangents` has the algebra); a sliding impulse ±h·m·g·U moves with m
//! and U directly. The derivatives of M̂, the forces and the contact rows along S_q, S_v and the
//! parameters are exact: the kinematics and assembly are written once over a scalar trait and
//! run over dual numbers ([`super::dual`]), and the actuators' closed form over them
//! differentiates the lags (τ_a, τ_vent) and the gain (ΔS·l2) as well. Plain runs use the same
//! code over `f64` and are unchanged to the bit.
//!
//! Measured (`explore_sensitivity_steps`, `cargo test --release --lib
//! crate::robots::snake::model::sensitivity::tests::explore_sensitivity_steps -- --ignored --nocapture`, l1 = 2 mm so every
//! parameter acts): against central differences of whole 12-s runs at the five headline gaits,
//! the sensitivities of CoM samples and mean speed agree to 6e-11–5e-8 relative for every
//! parameter at steps of 1e-5 relative (worst the damping eta; J, whose differences are the
//! noisiest, to 3e-8–3e-6); at 1e-6 and 1e-7 rounding in the differences grows roughly tenfold
//! per decade, as it should, and at 1e-4–1e-3 the perturbed runs change active sets somewhere
//! and the differences disagree by up to 1e-2–3e-2. So the discrete map is piecewise smooth,
//! with pieces wider than 1e-5 relative at these gaits, and the sensitivities are its exact
//! derivative on the piece; across a boundary the run is continuous but its slope jumps, which
//! no local derivative (sensitivity or √ε difference) sees.
//!
//! Cost: a 12-s run with four sensitivities takes 12.8–17.0 ms against 4.9–5.3 ms plain
//! (`cargo bench --bench snake -- snake/simulate_12s`, criterion medians of three sessions on
//! the shared 2-core machine, load 3–4), 2.6–3.2 plain runs, where forward differences take
//! four. On the shipped fit the Jacobians are exact, so Levenberg–Marquardt needs fewer trial
//! steps: 38 evaluations instead of 71 (one per Jacobian), and `sorofit fit fits/snake.toml`
//! takes 5.6–5.7 s instead of 6.6–7.2 s (medians of two sessions of 8 interleaved
//! whole-process runs, paired wall-time ratios 0.75 and 0.81); the fitted values and intervals
//! move by less than 1e-6 of their interval widths (tested: at most 5 %). The intervals still
//! come from the fit's 0.1 % secant Jacobian, which sees across active-set changes; built on
//! the sensitivities instead, the shipped fit's standard errors would differ from the secant's
//! by −1.1 % to +0.1 %.
//!
//! # Layout
//! This module holds the model, its parameters and the run's types; `gait` the valve gait and
//! the actuators' exact lags, `kinematics` the `Real`-generic smooth parts of a step (the
//! kinematics, mass matrix, forces and contact rows, over `f64` and over dual numbers), `qp` the
//! per-step box QP of the friction impulses, `step` one time step, `simulate` the run and
//! `sensitivity` the forward sensitivities beside it.
//!
//! # Parameters
//! | name | unit | default | range | meaning |
//! |---|---|---|---|---|
//! | n_links | – | 5 | 2–20 | number of links N (fixed, not fitted) |
//! | l1 | mm | 0 | 0–50 | half-length of a rigid link (0 = simplified model) |
//! | l2 | mm | 55 | 10–200 | soft segment length |
//! | m | kg | 0.1 | 0.01–1 | mass of a link |
//! | J | kg·m² | 2e-5 | 1e-7–1e-3 | link inertia |
//! | Ut | – | 0.0966 | 0.001–1 | tangential friction coefficient |
//! | Un | – | 0.68 | 0.001–2 | normal friction coefficient |
//! | dS | cm² | 1 | 0.01–10 | actuator cross-section ΔS |
//! | EI | N·m² | 0.01 | 1e-4–1 | segment bending stiffness |
//! | eta | N·m²·s | 5e-4 | 0–1e-1 | segment bending damping |
//! | tau_a | s | 0.9 | 0.01–10 | actuator time constant (inflating) |
//! | phase_lag | rad | π/2 | 0–π | Δφ between segments (a gait parameter) |
//! | tau_vent | s | 0.9 | 0.01–10 | actuator time constant (venting) |
//! | dt | ms | 5 | 0.05–50 | time step h (a numerical setting, see above) |
//!
//! `tau_vent` is a parameter of its own: its default equals `tau_a`'s, but setting `tau_a` does
//! not move it. Set both for a symmetric actuator.
//!
//! Paper errata (docs/models.md §2): eqs. 11 and 12 are identical, eq. 21 treats κ as an
//! angle, m is 0.1 kg in the text but 0.25 kg in Table 2 (0.1 is used).

mod actuators;
mod gait;
mod kinematics;
mod qp;
mod sensitivity;
mod simulate;
mod step;

pub use gait::{Drive, Gait, Schedule, Wave};
pub use sensitivity::{Sensitivities, DIFFERENTIABLE};

use crate::error::{Error, Result};
use crate::params::{spec, ParamSet, ParamSpec};

/// One pound-force per square inch, in pascals.
pub const PSI: f64 = 6894.757;
/// Gravitational acceleration (m/s²).
pub const G: f64 = 9.81;
/// At most this many time steps in one run (≈ 800× a default 12-s run).
pub const MAX_STEPS: usize = 2_000_000;
/// At most this many output samples (or valve switches) in one run.
pub const MAX_SAMPLES: usize = 10_000_000;

/// Parameters of the snake (the table of docs/models.md §2).
pub const SCHEMA: &[ParamSpec] = &[
    spec(
        "n_links",
        "–",
        1.0,
        5.0,
        2.0,
        20.0,
        "number of links N (fixed, not fitted)",
    ),
    spec(
        "l1",
        "mm",
        1e-3,
        0.0,
        0.0,
        50.0,
        "half-length of a rigid link (0 = simplified model)",
    ),
    spec("l2", "mm", 1e-3, 55.0, 10.0, 200.0, "soft segment length"),
    spec("m", "kg", 1.0, 0.1, 0.01, 1.0, "mass of a link"),
    spec("J", "kg·m²", 1.0, 2e-5, 1e-7, 1e-3, "link inertia"),
    spec(
        "Ut",
        "–",
        1.0,
        0.0966,
        0.001,
        1.0,
        "tangential friction coefficient",
    ),
    spec(
        "Un",
        "–",
        1.0,
        0.68,
        0.001,
        2.0,
        "normal friction coefficient",
    ),
    spec(
        "dS",
        "cm²",
        1e-4,
        1.0,
        0.01,
        10.0,
        "actuator cross-section ΔS",
    ),
    spec(
        "EI",
        "N·m²",
        1.0,
        0.01,
        1e-4,
        1.0,
        "segment bending stiffness",
    ),
    spec(
        "eta",
        "N·m²·s",
        1.0,
        5e-4,
        0.0,
        1e-1,
        "segment bending damping",
    ),
    spec(
        "tau_a",
        "s",
        1.0,
        0.9,
        0.01,
        10.0,
        "actuator time constant (inflating)",
    ),
    spec(
        "phase_lag",
        "rad",
        1.0,
        std::f64::consts::FRAC_PI_2,
        0.0,
        std::f64::consts::PI,
        "phase lag Δφ between segments (a gait parameter)",
    ),
    spec(
        "tau_vent",
        "s",
        1.0,
        0.9,
        0.01,
        10.0,
        "actuator time constant (venting)",
    ),
    spec(
        "dt",
        "ms",
        1e-3,
        DEFAULT_DT_MS,
        0.05,
        50.0,
        "time step h of the Coulomb time-stepping",
    ),
];

/// The soft snake's parameters, SI.
#[derive(Debug, Clone, PartialEq)]
pub struct Snake {
    n_links: usize,
    l1: f64,
    l2: f64,
    m: f64,
    j: f64,
    ut: f64,
    un: f64,
    ds: f64,
    ei: f64,
    eta: f64,
    tau_a: f64,
    tau_vent: f64,
    phase_lag: f64,
    /// Nominal time step h (s); a run takes the largest step ≤ h that divides its duration.
    dt: f64,
}
/// The default time step (ms): see the module doc for what it gives and costs.
pub const DEFAULT_DT_MS: f64 = 5.0;

/// Work done by one run of the time-stepping.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepStats {
    /// Time steps taken.
    pub steps: usize,
    /// Active-set iterations of the per-step friction problems, summed over the steps (one
    /// factorisation each).
    pub iterations: usize,
    /// Steps whose active-set solve did not converge and were solved by the interior-point
    /// fallback instead.
    pub fallbacks: usize,
}

/// A simulated run: samples of the body from rest, straight along +x, tail link at the origin.
#[derive(Debug, Clone, PartialEq)]
pub struct SnakeRun {
    /// Sample times (s), from 0 to the duration inclusive.
    pub t: Vec<f64>,
    /// Centre of mass x (m).
    pub x: Vec<f64>,
    /// Centre of mass y (m).
    pub y: Vec<f64>,
    /// Heading: the mean link angle (rad, continuous, 0 at the start).
    pub heading: Vec<f64>,
    /// Per sample, per link (tail first): centre (x, y) in m and angle θ in rad.
    pub links: Vec<Vec<[f64; 3]>>,
    /// Mean CoM speed: |CoM(end) − CoM(0)| / duration (m/s).
    pub mean_speed: f64,
    /// What the time-stepping did.
    pub stats: StepStats,
}

impl Snake {
    /// The snake described by `p` (a `snake` parameter set).
    ///
    /// # Errors
    /// [`Error::UnknownParam`] for a missing parameter; [`Error::Invalid`] when `n_links` is not
    /// an integer in 2–20 or a length, mass, inertia, time constant or the step `dt` is not
    /// positive.
    pub fn from_params(p: &ParamSet) -> Result<Self> {
        let n = p.get("n_links")?;
        if !(2.0..=20.0).contains(&n) || n.fract() != 0.0 {
            return Err(Error::Invalid(format!(
                "snake: n_links must be an integer in 2–20 (got {n})"
            )));
        }
        let s = Snake {
            n_links: n as usize,
            l1: p.get("l1")?,
            l2: p.get("l2")?,
            m: p.get("m")?,
            j: p.get("J")?,
            ut: p.get("Ut")?,
            un: p.get("Un")?,
            ds: p.get("dS")?,
            ei: p.get("EI")?,
            eta: p.get("eta")?,
            tau_a: p.get("tau_a")?,
            tau_vent: p.get("tau_vent")?,
            phase_lag: p.get("phase_lag")?,
            dt: p.get("dt")?,
        };
        let positive = [
            ("l2", s.l2),
            ("m", s.m),
            ("J", s.j),
            ("tau_a", s.tau_a),
            ("tau_vent", s.tau_vent),
            ("dt", s.dt),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::Invalid(format!(
                    "snake: {name} must be > 0 (got {v})"
                )));
            }
        }
        let nonneg = [
            ("l1", s.l1),
            ("Ut", s.ut),
            ("Un", s.un),
            ("dS", s.ds),
            ("EI", s.ei),
            ("eta", s.eta),
        ];
        for (name, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::Invalid(format!(
                    "snake: {name} must be ≥ 0 (got {v})"
                )));
            }
        }
        Ok(s)
    }

    /// The number of links N.
    pub fn n_links(&self) -> usize {
        self.n_links
    }

    /// The gait at `pressure` (Pa) and `frequency` (Hz) with this snake's `phase_lag`.
    ///
    /// # Errors
    /// As [`Gait::new`].
    pub fn gait(&self, pressure: f64, frequency: f64) -> Result<Gait> {
        Gait::new(pressure, frequency, self.phase_lag)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The snake at its schema defaults.
    pub(super) fn default_snake() -> Snake {
        let p = ParamSet::from_schema("snake", SCHEMA).unwrap();
        Snake::from_params(&p).unwrap()
    }

    /// The mean speed of a 12-s run at `psi` psi and `f` Hz.
    pub(super) fn speed(s: &Snake, psi: f64, f: f64) -> f64 {
        s.mean_speed(s.gait(psi * PSI, f).unwrap(), 12.0).unwrap()
    }

    /// The exact-Coulomb reference speeds (mm/s) of the headline gaits.
    pub(super) const REFERENCE: [f64; 5] = [19.26, 22.89, 22.79, 11.78, 26.53];

    /// The headline gaits (docs/models.md §2), (psi, Hz), 4.5 psi at 1/3 Hz shared by both
    /// sweeps.
    pub(super) const HEADLINE: [(f64, f64); 5] = [
        (4.5, 1.0 / 6.0),
        (4.5, 0.25),
        (4.5, 1.0 / 3.0),
        (3.5, 1.0 / 3.0),
        (5.0, 1.0 / 3.0),
    ];

    #[test]
    fn bad_inputs_are_errors() {
        assert!(Gait::new(-1.0, 0.25, 1.0).is_err());
        assert!(Gait::new(1.0, 0.0, 1.0).is_err());
        assert!(Gait::new(1.0, 0.25, 4.0).is_err());
        assert!(Gait::new(1.0, f64::NAN, 1.0).is_err());
        let mut p = ParamSet::from_schema("snake", SCHEMA).unwrap();
        p.set("n_links", 4.5).unwrap();
        assert!(Snake::from_params(&p).is_err());
        let s = default_snake();
        let g = s.gait(PSI, 0.25).unwrap();
        assert!(s.simulate(g, 0.0, 0.1).is_err());
        assert!(s.simulate(g, 1.0, -0.1).is_err());
        let tiny = Snake {
            dt: 1e-9,
            ..s.clone()
        };
        assert!(tiny.simulate(g, 100.0, 1.0).is_err());
        let mut p = ParamSet::from_schema("snake", SCHEMA).unwrap();
        assert!(p.set("dt", 0.0).is_err() || Snake::from_params(&p).is_err());
    }
}
