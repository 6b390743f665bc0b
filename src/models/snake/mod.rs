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
//! freedom (the stuck impulses are then not unique; v⁺ is). [`BoxQp`] solves it by a primal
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
//! (`explore_steps` below, `cargo test --release --lib models::snake::tests::explore_steps --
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
//! The error is first order in h, as the issue's independent time-stepping found: some hundred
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
//! [`LANES`] parameters beside the run, so one run gives the CoM samples, the mean speed and their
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
//! models::snake::tests::explore_sensitivity_steps -- --ignored --nocapture`, l1 = 2 mm so every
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

use super::dual::{Dual, Real, LANES};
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

/// A serpentine square-wave gait: P_k(t) = pressure·sign(sin(2π·frequency·t + k·phase_lag)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gait {
    /// Valve pressure P0 (Pa).
    pub pressure: f64,
    /// Undulation frequency f (Hz).
    pub frequency: f64,
    /// Phase lag Δφ between neighbouring segments (rad).
    pub phase_lag: f64,
}

impl Gait {
    /// A checked gait.
    ///
    /// # Errors
    /// [`Error::Invalid`] unless 0 ≤ pressure, 0 < frequency and 0 ≤ phase_lag ≤ π, all finite.
    pub fn new(pressure: f64, frequency: f64, phase_lag: f64) -> Result<Self> {
        let pi = std::f64::consts::PI;
        if !(pressure.is_finite() && pressure >= 0.0) {
            return Err(Error::Invalid(format!(
                "gait: pressure must be ≥ 0 Pa (got {pressure})"
            )));
        }
        if !(frequency.is_finite() && frequency > 0.0) {
            return Err(Error::Invalid(format!(
                "gait: frequency must be > 0 Hz (got {frequency})"
            )));
        }
        if !(0.0..=pi).contains(&phase_lag) {
            return Err(Error::Invalid(format!(
                "gait: phase lag must lie in [0, π] rad (got {phase_lag})"
            )));
        }
        Ok(Gait {
            pressure,
            frequency,
            phase_lag,
        })
    }

    /// The commanded pressure of segment `k` at time `t` (Pa, signed: + bends one way).
    pub fn command(&self, k: usize, t: f64) -> f64 {
        let phase = 2.0 * std::f64::consts::PI * self.frequency * t + k as f64 * self.phase_lag;
        let s = phase.sin();
        if s > 0.0 {
            self.pressure
        } else if s < 0.0 {
            -self.pressure
        } else {
            0.0
        }
    }

    /// The valve switch times in (0, duration) of `n_seg` segments, sorted, without duplicates.
    fn switch_times(&self, n_seg: usize, duration: f64) -> Result<Vec<f64>> {
        let pi = std::f64::consts::PI;
        let omega = 2.0 * pi * self.frequency;
        let per_seg = (2.0 * self.frequency * duration).ceil() + 2.0;
        if per_seg * n_seg as f64 > MAX_SAMPLES as f64 {
            return Err(Error::Invalid(format!(
                "gait: {} Hz over {duration} s switches more than {MAX_SAMPLES} times",
                self.frequency
            )));
        }
        let mut out = Vec::new();
        for k in 0..n_seg {
            let shift = k as f64 * self.phase_lag;
            // Zeros of sin(ω t + shift): t = (jπ − shift)/ω.
            let j0 = (shift / pi).floor() as i64;
            let j1 = ((omega * duration + shift) / pi).ceil() as i64;
            for j in j0..=j1 {
                let t = (j as f64 * pi - shift) / omega;
                if t > 0.0 && t < duration {
                    out.push(t);
                }
            }
        }
        out.sort_by(f64::total_cmp);
        out.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * b.abs().max(1.0));
        Ok(out)
    }
}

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

    /// Simulates `duration` seconds from rest, sampling every `sample_dt` seconds (and at the
    /// end). Between steps the body moves as the scheme moves it: with the step's initial
    /// velocity for its first half and its final velocity for the second.
    ///
    /// # Errors
    /// [`Error::Invalid`] for a non-positive duration or sample interval, more than
    /// [`MAX_SAMPLES`] samples or more than [`MAX_STEPS`] steps; [`Error::Integration`] when a
    /// step fails (a singular mass matrix, a non-finite state).
    pub fn simulate(&self, gait: &Gait, duration: f64, sample_dt: f64) -> Result<SnakeRun> {
        self.run(gait, duration, sample_dt, None)
    }

    /// [`Snake::simulate`] with the derivatives of its CoM samples and mean speed with respect to
    /// the parameters `names` (SI, any of [`DIFFERENTIABLE`]), by forward sensitivities through
    /// the time-stepping (module doc, Sensitivities): exact derivatives of the discrete run on
    /// each step's final active set. Every [`LANES`] parameters take one run.
    ///
    /// # Errors
    /// As [`Snake::simulate`]; [`Error::Invalid`] for a name not in [`DIFFERENTIABLE`].
    pub fn simulate_with_sensitivities(
        &self,
        gait: &Gait,
        duration: f64,
        sample_dt: f64,
        names: &[&str],
    ) -> Result<(SnakeRun, Sensitivities)> {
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
            let run = self.run(gait, duration, sample_dt, Some((phys, &mut tr)))?;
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
            None => self.simulate(gait, duration, sample_dt)?,
        };
        if sens.x.is_empty() {
            sens.x = vec![Vec::new(); run.t.len()];
            sens.y = vec![Vec::new(); run.t.len()];
        }
        Ok((run, sens))
    }

    /// The time-stepping loop of [`Snake::simulate`], with the sensitivities of the `tangent`
    /// parameters (seeded in `Phys<Dual>`) traced alongside when given.
    fn run(
        &self,
        gait: &Gait,
        duration: f64,
        sample_dt: f64,
        tangent: Option<(Phys<Dual>, &mut Trace)>,
    ) -> Result<SnakeRun> {
        if !(duration.is_finite() && duration > 0.0 && sample_dt.is_finite() && sample_dt > 0.0) {
            return Err(Error::Invalid(format!(
                "snake: duration and sample interval must be > 0 s (got {duration}, {sample_dt})"
            )));
        }
        let n_samples = (duration / sample_dt).ceil();
        if n_samples >= MAX_SAMPLES as f64 {
            return Err(Error::Invalid(format!(
                "snake: {duration} s every {sample_dt} s is more than {MAX_SAMPLES} samples"
            )));
        }
        let n_steps = (duration / self.dt * (1.0 - 1e-12)).ceil().max(1.0);
        if n_steps > MAX_STEPS as f64 {
            return Err(Error::Invalid(format!(
                "snake: {duration} s in steps of {} ms is more than {MAX_STEPS} steps",
                self.dt * 1e3
            )));
        }
        let n_steps = n_steps as usize;
        let h = duration / n_steps as f64;
        let n_samples = n_samples as usize;
        let mut samples: Vec<f64> = (1..n_samples).map(|i| i as f64 * sample_dt).collect();
        // Drop a sample that would sit a hair before the end.
        samples.retain(|&t| t < duration - 1e-9 * sample_dt);
        samples.push(duration);

        let n = self.n_links;
        let dof = n + 2;
        let switches = gait.switch_times(n - 1, duration)?;
        let mut tangent =
            tangent.map(|(p, tr)| (Tangents::new(p, &switches, self, gait, h, duration), tr));
        let mut act = Actuators::new(&Phys::of(self), n - 1, gait, h, switches, duration);
        let mut stepper = Stepper::new(self, h);
        let (mut q, mut v) = (vec![0.0; dof], vec![0.0; dof]);
        let (mut q0, mut v0) = (q.clone(), v.clone());
        let mut pose = Kinematics::new(n);
        let mut run = SnakeRun {
            t: Vec::with_capacity(samples.len() + 1),
            x: Vec::with_capacity(samples.len() + 1),
            y: Vec::with_capacity(samples.len() + 1),
            heading: Vec::with_capacity(samples.len() + 1),
            links: Vec::with_capacity(samples.len() + 1),
            mean_speed: 0.0,
            stats: StepStats::default(),
        };
        record(self, &mut pose, 0.0, &q, &mut run);
        if let Some((tg, tr)) = tangent.as_mut() {
            tg.record(&q, None, tr);
        }
        let mut next_sample = samples.iter().copied().peekable();
        let mut at = vec![0.0; dof];
        let mut torque = vec![0.0; n - 1];
        for i in 0..n_steps {
            let t0 = i as f64 * h;
            let t1 = if i + 1 == n_steps {
                duration
            } else {
                (i + 1) as f64 * h
            };
            q0.copy_from_slice(&q);
            v0.copy_from_slice(&v);
            act.advance(t0, &mut torque);
            stepper.step(t0, &mut q, &mut v, &torque)?;
            if let Some((tg, _)) = tangent.as_mut() {
                tg.step(t0, &mut stepper, &q0, &v0, &v);
            }
            // The scheme's own path: q0 + s·v0 up to the midpoint, then on with the new v.
            let tm = t0 + 0.5 * h;
            while let Some(ts) = next_sample.next_if(|&ts| ts <= t1 + 1e-9 * h) {
                for k in 0..dof {
                    at[k] = if ts <= tm {
                        q0[k] + (ts - t0) * v0[k]
                    } else {
                        q[k] - (t1 - ts) * v[k]
                    };
                }
                let at_ref: &[f64] = if ts >= t1 { &q } else { &at };
                record(self, &mut pose, ts, at_ref, &mut run);
                if let Some((tg, tr)) = tangent.as_mut() {
                    // The same path for the sensitivities: S_q0 + s·S_v0, then S_q − s·S_v.
                    let path = if ts >= t1 {
                        None
                    } else if ts <= tm {
                        Some((true, ts - t0))
                    } else {
                        Some((false, -(t1 - ts)))
                    };
                    tg.record(at_ref, path, tr);
                }
            }
        }
        let last = run.x.len() - 1;
        let (dx, dy) = (run.x[last] - run.x[0], run.y[last] - run.y[0]);
        run.mean_speed = dx.hypot(dy) / duration;
        run.stats = stepper.stats;
        Ok(run)
    }

    /// The mean CoM speed (m/s) over `duration` seconds from rest: CoM displacement / duration,
    /// the paper's protocol (12-s runs).
    ///
    /// # Errors
    /// As [`Snake::simulate`].
    pub fn mean_speed(&self, gait: &Gait, duration: f64) -> Result<f64> {
        self.simulate(gait, duration, duration)
            .map(|r| r.mean_speed)
    }
}

/// Appends the sample at time `t` of the pose `q` to `run`.
fn record(s: &Snake, pose: &mut Kinematics, t: f64, q: &[f64], run: &mut SnakeRun) {
    let n = s.n_links;
    let still = vec![0.0; n + 2];
    pose.update(s.l1, s.l2, q, &still);
    let th = &q[2..2 + n];
    let links: Vec<[f64; 3]> = (0..n)
        .map(|k| [pose.pos[k][0], pose.pos[k][1], th[k]])
        .collect();
    let inv = 1.0 / n as f64;
    run.t.push(t);
    run.x.push(links.iter().map(|l| l[0]).sum::<f64>() * inv);
    run.y.push(links.iter().map(|l| l[1]).sum::<f64>() * inv);
    run.heading.push(th.iter().sum::<f64>() * inv);
    run.links.push(links);
}

/// The physical parameters the stepping depends on, over `f64` for a run and over [`Dual`]
/// (seeded in the lanes of the differentiated parameters) for its sensitivities.
#[derive(Debug, Clone, Copy)]
struct Phys<T> {
    l1: T,
    l2: T,
    m: T,
    j: T,
    ut: T,
    un: T,
    ds: T,
    ei: T,
    eta: T,
    tau_a: T,
    tau_vent: T,
}

impl Phys<f64> {
    fn of(s: &Snake) -> Self {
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
    fn seeded(&self, names: &[&str]) -> Result<Phys<Dual>> {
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

/// The chambers' torques u⁺, u⁻ (N·m) under the valve command, integrated exactly: the lag
/// τ·u̇ = c − u is linear and c is constant between switches, so over a piece of length s
/// u ends at c + (u₀ − c)·e^(−s/τ) and its integral is c·s + (u₀ − c)·τ·(1 − e^(−s/τ)). A step
/// sees the mean torque over its span, switches inside it included, so nothing depends on where
/// a switch falls against the step grid and the speeds are smooth in the frequency and phase lag.
/// Over [`Dual`] the same closed form gives the torques' derivatives in ΔS, l2, τ_a and τ_vent.
struct Actuators<T = f64> {
    h: f64,
    /// Interval ends: the valve switches, then the duration; and the current interval.
    bounds: Vec<f64>,
    piece: usize,
    /// Commanded torques ΔS·l2·P, lag time constants and inflating? of the + and − chambers.
    cmd: [Vec<T>; 2],
    tau: [Vec<T>; 2],
    inflating: [Vec<bool>; 2],
    u: [Vec<T>; 2],
    /// e^(−h/τ) and τ·(1 − e^(−h/τ)) for τ_a and τ_vent: a whole step within one interval.
    full: [(T, T); 2],
    gait: Gait,
    scale: T,
    tau_a: T,
    tau_vent: T,
}

impl<T: Real> Actuators<T> {
    fn new(
        p: &Phys<T>,
        nseg: usize,
        gait: &Gait,
        h: f64,
        switches: Vec<f64>,
        duration: f64,
    ) -> Self {
        let mut bounds = switches;
        bounds.push(duration);
        let full = |tau: T| {
            let e = (T::cst(-h) / tau).exp();
            (e, tau * (T::cst(1.0) - e))
        };
        let z = T::cst(0.0);
        let mut a = Actuators {
            h,
            bounds,
            piece: 0,
            cmd: [vec![z; nseg], vec![z; nseg]],
            tau: [vec![p.tau_vent; nseg], vec![p.tau_vent; nseg]],
            inflating: [vec![false; nseg], vec![false; nseg]],
            u: [vec![z; nseg], vec![z; nseg]],
            full: [full(p.tau_a), full(p.tau_vent)],
            gait: *gait,
            scale: p.ds * p.l2,
            tau_a: p.tau_a,
            tau_vent: p.tau_vent,
        };
        a.set_command(0.0);
        a
    }

    /// The command of the current interval, read at its midpoint so round-off at a switch time
    /// cannot pick the wrong side.
    fn set_command(&mut self, start: f64) {
        let mid = 0.5 * (start + self.bounds[self.piece]);
        for k in 0..self.cmd[0].len() {
            let p = self.gait.command(k, mid);
            for (side, sign) in [(0, 1.0), (1, -1.0)] {
                let c = self.scale * (sign * p).max(0.0);
                let on = c.re() > 0.0;
                self.cmd[side][k] = c;
                self.inflating[side][k] = on;
                self.tau[side][k] = if on { self.tau_a } else { self.tau_vent };
            }
        }
    }

    /// Advances over [t0, t0 + h] and writes each segment's mean net torque u⁺ − u⁻ there.
    fn advance(&mut self, t0: f64, mean: &mut [T]) {
        let t1 = t0 + self.h;
        // A switch within round-off of the step's end counts as on it.
        let tiny = 1e-9 * self.h;
        mean.iter_mut().for_each(|m| *m = T::cst(0.0));
        let mut s0 = t0;
        loop {
            let end = self.bounds[self.piece];
            let last = self.piece + 1 == self.bounds.len();
            let to_end = last || end >= t1 - tiny;
            let stop = if to_end { t1 } else { end };
            let whole = s0 == t0 && to_end;
            for (side, sign) in [(0, 1.0), (1, -1.0)] {
                for (k, mk) in mean.iter_mut().enumerate() {
                    let (c, tau, u0) = (self.cmd[side][k], self.tau[side][k], self.u[side][k]);
                    let (span, e, int_factor) = if whole {
                        let (e, f) = self.full[usize::from(!self.inflating[side][k])];
                        (self.h, e, f)
                    } else {
                        let e = (T::cst(-(stop - s0)) / tau).exp();
                        (stop - s0, e, tau * (T::cst(1.0) - e))
                    };
                    *mk += (c * span + (u0 - c) * int_factor) * sign;
                    self.u[side][k] = c + (u0 - c) * e;
                }
            }
            if to_end {
                if !last && end <= t1 + tiny {
                    self.piece += 1;
                    self.set_command(end);
                }
                break;
            }
            s0 = end;
            self.piece += 1;
            self.set_command(end);
        }
        let inv = 1.0 / self.h;
        mean.iter_mut().for_each(|m| *m = *m * inv);
    }
}

/// Status of one friction "contact" (a link's tangential or normal direction) in the per-step
/// problem: its impulse strictly inside its bounds (stuck) or at one of them (sliding).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    Free,
    Upper,
    Lower,
}

/// How a box QP was solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Solved {
    /// Active-set iterations (factorisations).
    iterations: usize,
    /// Rank of the stuck contacts' rows (`None` when the fallback solved it).
    rank: Option<usize>,
    fallback: bool,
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
struct BoxQp {
    m: usize,
    lambda: Vec<f64>,
    status: Vec<Bound>,
    grad: Vec<f64>,
    free: Vec<usize>,
    /// Pivoted Cholesky of A on the free set (row-major, |F| × |F|) and its pivot order.
    fac: Vec<f64>,
    perm: Vec<usize>,
    rhs: Vec<f64>,
    newton: Vec<f64>,
    dir: Vec<f64>,
}

impl BoxQp {
    fn new(m: usize) -> Self {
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

    fn gradient(&mut self, a: &[f64], b: &[f64]) {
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
    fn factor(&mut self, a: &[f64]) -> usize {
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
    fn solve_kept(&mut self, r: usize) {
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
    fn ratio(&self, mu: &[f64], cap: f64) -> (f64, Option<(usize, Bound)>) {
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
    fn solve(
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

    fn set_bound(&mut self, c: usize, side: Bound, mu: &[f64]) {
        self.status[c] = side;
        self.lambda[c] = if side == Bound::Upper { mu[c] } else { -mu[c] };
    }

    /// Takes λ from another solver: statuses from which bounds it (nearly) touches.
    fn adopt(&mut self, lambda: &[f64], mu: &[f64]) {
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
fn solve_box_qp_clarabel(a: &[f64], b: &[f64], mu: &[f64]) -> Result<Vec<f64>> {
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

/// One step of the time-stepping (see the module doc): the workspace of a run.
struct Stepper {
    phys: Phys<f64>,
    h: f64,
    dof: usize,
    kin: Kinematics,
    chat: Vec<V2>,
    fk: Vec<V2>,
    suffix: Vec<V2>,
    /// M̂ (then its Cholesky factor), the step's impulse, the midpoint and the free velocity.
    mhat: Vec<f64>,
    impulse: Vec<f64>,
    qm: Vec<f64>,
    vstar: Vec<f64>,
    push: Vec<f64>,
    /// Contacts (link, normal?), their rows g_c = d_cᵀ·J_k (stored as Gᵀ, dof × nc), L⁻¹·Gᵀ,
    /// the dual Hessian A = G·M̂⁻¹·Gᵀ, b = G·v*, the impulse bounds μ_c = h·m·g·U.
    contacts: Vec<(usize, bool)>,
    rows: Vec<f64>,
    w: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    mu: Vec<f64>,
    qp: BoxQp,
    /// The rank of the stuck contacts' rows in the last step's solution (`None` when the
    /// fallback's answer could not be polished, so the factor on the free set is stale).
    rank: Option<usize>,
    stats: StepStats,
}

impl Stepper {
    fn new(s: &Snake, h: f64) -> Self {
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
    fn step(&mut self, t: f64, q: &mut [f64], v: &mut [f64], torque: &[f64]) -> Result<()> {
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
    fn friction(&mut self, t: f64) -> Result<bool> {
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
struct Trace {
    x: Vec<[f64; LANES]>,
    y: Vec<[f64; LANES]>,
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
struct Tangents {
    p: Phys<Dual>,
    h: f64,
    dof: usize,
    act: Actuators<Dual>,
    torque: Vec<Dual>,
    kin: Kinematics<Dual>,
    chat: Vec<V2<Dual>>,
    fk: Vec<V2<Dual>>,
    suffix: Vec<V2<Dual>>,
    mhat: Vec<Dual>,
    force: Vec<Dual>,
    gt: Vec<Dual>,
    qm: Vec<Dual>,
    vd: Vec<Dual>,
    /// v⁺ − v, and the impulses with the sliding ones' dependence on m and U.
    dvel: Vec<Dual>,
    lambda: Vec<Dual>,
    /// The impulse bounds μ_c = h·m·g·U of the stepper's contacts.
    mu: Vec<Dual>,
    sq: Vec<[f64; LANES]>,
    sv: Vec<[f64; LANES]>,
    /// S_q, S_v at the start of the last step, for samples inside it.
    sq0: Vec<[f64; LANES]>,
    sv0: Vec<[f64; LANES]>,
    r1: Vec<[f64; LANES]>,
    dv: Vec<[f64; LANES]>,
    u: Vec<[f64; LANES]>,
    dl: Vec<f64>,
    at: Vec<Dual>,
    still: Vec<Dual>,
}

// Index loops over the dof, the contacts and the lanes read like the formulas they implement.
#[allow(clippy::needless_range_loop)]
impl Tangents {
    fn new(p: Phys<Dual>, switches: &[f64], s: &Snake, gait: &Gait, h: f64, duration: f64) -> Self {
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
        let act = Actuators::new(&p, n - 1, gait, h, switches.to_vec(), duration);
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
    fn step(&mut self, t0: f64, st: &mut Stepper, q0: &[f64], v0: &[f64], vplus: &[f64]) {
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
    fn record(&mut self, q: &[f64], path: Option<(bool, f64)>, tr: &mut Trace) {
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

/// M̂ and h times the frictionless generalised force of one step (module doc, Time-stepping) at
/// the midpoint `qm` with the step's initial velocity `v` and mean actuator torques `torque`:
/// the step's smooth part, over `f64` for the stepping and over [`Dual`] for its sensitivities.
#[allow(clippy::too_many_arguments)]
fn assemble_step<T: Real>(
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
fn contact_rows<T: Real>(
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

/// Cholesky factorisation A = L·Lᵀ in place of the symmetric n × n `a` (flat, n² long): L in
/// the lower triangle by rows, the reciprocals of its diagonal on the diagonal. False unless A
/// is positive definite. Hand-written: nalgebra's dynamic-size Cholesky and triangular solves
/// cost about four times as much at n = 7, and the snake does one per evaluation.
fn cholesky(a: &mut [f64], n: usize) -> bool {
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
fn cholesky_solve(l: &[f64], n: usize, b: &mut [f64]) {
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
/// sinc(w) = sin w / w and its first two derivatives, accurate through w = 0, given
/// (sn, cs) = (sin w, cos w) (only used away from 0).
fn sinc3<T: Real>(w: T, sn: T, cs: T) -> (T, T, T) {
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
type V2<T = f64> = [T; 2];

/// Positions, velocities and Jacobians of the link centres at one (q, q̇), over `f64` for the
/// stepping and over [`Dual`] for its sensitivities.
#[derive(Debug, Clone)]
struct Kinematics<T = f64> {
    n: usize,
    cth: Vec<T>,
    sth: Vec<T>,
    /// ∂d_j/∂θ_j and ∂d_j/∂θ_{j+1} of segment j's displacement d_j = r_{j+1} − r_j.
    a: Vec<V2<T>>,
    b: Vec<V2<T>>,
    pos: Vec<V2<T>>,
    vel: Vec<V2<T>>,
    /// J̇_k·q̇: the acceleration of link k's centre when q̈ = 0.
    acc0: Vec<V2<T>>,
}

impl<T: Real> Kinematics<T> {
    fn new(n: usize) -> Self {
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
    fn update(&mut self, l1: T, l2: T, q: &[T], qd: &[T]) {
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
    fn dr_dtheta(&self, k: usize, i: usize) -> V2<T> {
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
fn fill_columns<T: Real>(kin: &Kinematics<T>, chat: &mut [V2<T>]) {
    let n = kin.n;
    let z = T::cst(0.0);
    for (i, c) in chat.iter_mut().enumerate() {
        let a = if i + 1 < n { kin.a[i] } else { [z, z] };
        let b = b_before(kin, i);
        *c = [a[0] + b[0], a[1] + b[1]];
    }
}

/// b_{i−1} = ∂r_i/∂θ_i (0 for the tail link).
fn b_before<T: Real>(kin: &Kinematics<T>, i: usize) -> V2<T> {
    if i >= 1 {
        kin.b[i - 1]
    } else {
        [T::cst(0.0); 2]
    }
}

fn dot<T: Real>(u: V2<T>, v: V2<T>) -> T {
    u[0] * v[0] + u[1] * v[1]
}

/// u·S·v for a symmetric 2×2 S stored as (xx, xy, yy).
fn quad<T: Real>(u: V2<T>, s: [T; 3], v: V2<T>) -> T {
    u[0] * (s[0] * v[0] + s[1] * v[1]) + u[1] * (s[1] * v[0] + s[2] * v[1])
}

/// Σ_k J_kᵀ·W_k·J_k (column-major, dof × dof) for per-link symmetric 2×2 weights W_k whose
/// suffix sums P_j = Σ_{k≥j} W_k are given, plus `diag` on the θ diagonal.
///
/// ∂r_k/∂θ_i is ĉ_i for k > i, b_{i−1} for k = i and 0 for k < i (Kinematics::dr_dtheta), so
/// the sum over links collapses to O(N²): entry (θ_i, θ_l), i ≤ l, is
/// ĉ_i·P_{l+1}·ĉ_l + (i < l ? ĉ_i : b_{l−1})·W_l·b_{l−1}; (r, θ_i) is P_{i+1}·ĉ_i + W_i·b_{i−1};
/// (r, r) is P_0. The mass matrix is the case W_k = m·I.
fn assemble_chain<T: Real>(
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
    use super::*;
    use proptest::prelude::*;

    fn default_snake() -> Snake {
        let p = ParamSet::from_schema("snake", SCHEMA).unwrap();
        Snake::from_params(&p).unwrap()
    }

    fn speed(s: &Snake, psi: f64, f: f64) -> f64 {
        s.mean_speed(&s.gait(psi * PSI, f).unwrap(), 12.0).unwrap()
    }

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
            let run = Snake { dt, ..s.clone() }.simulate(&g, 12.0, 0.5).unwrap();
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

    /// The issue's exact-Coulomb reference speeds (mm/s) of the headline gaits.
    const REFERENCE: [f64; 5] = [19.26, 22.89, 22.79, 11.78, 26.53];

    /// The headline gaits (docs/models.md §2), (psi, Hz), 4.5 psi at 1/3 Hz shared by both
    /// sweeps.
    const HEADLINE: [(f64, f64); 5] = [
        (4.5, 1.0 / 6.0),
        (4.5, 0.25),
        (4.5, 1.0 / 3.0),
        (3.5, 1.0 / 3.0),
        (5.0, 1.0 / 3.0),
    ];

    /// Prints the module doc's step table (run with `--ignored --nocapture`): speeds, worst error
    /// against the reference, iterations per step and fallbacks for each step size. Its check:
    /// the error shrinks from the coarsest to the finest step.
    #[test]
    #[ignore]
    fn explore_steps() {
        let s = default_snake();
        let mut errors = Vec::new();
        println!("| h (ms) | 1/6 Hz | 1/4 Hz | 1/3 Hz | 3.5 psi | 5 psi | worst error | iterations/step | fallbacks |");
        println!("|---|---|---|---|---|---|---|---|---|");
        for dt in [20e-3, 10e-3, 7.5e-3, 5e-3, 2.5e-3, 1.25e-3, 0.625e-3] {
            let sd = Snake { dt, ..s.clone() };
            let mut line = format!("| {} |", dt * 1e3);
            let (mut st, mut worst) = (StepStats::default(), 0.0f64);
            for ((psi, f), r) in HEADLINE.iter().zip(REFERENCE) {
                let run = sd
                    .simulate(&sd.gait(psi * PSI, *f).unwrap(), 12.0, 12.0)
                    .unwrap();
                let v = run.mean_speed * 1e3;
                line += &format!(" {v:.3} |");
                let e = (v - r) / r;
                if e.abs() > worst.abs() {
                    worst = e;
                }
                st.steps += run.stats.steps;
                st.iterations += run.stats.iterations;
                st.fallbacks += run.stats.fallbacks;
            }
            let per_step = st.iterations as f64 / st.steps as f64;
            println!(
                "{line} {:+.2} % | {per_step:.3} | {} |",
                worst * 100.0,
                st.fallbacks
            );
            errors.push(worst.abs());
        }
        assert!(errors[errors.len() - 1] < errors[0], "{errors:?}");
    }

    #[test]
    fn headline_speeds_match_the_coulomb_reference() {
        let s = default_snake();
        for ((psi, f), r) in HEADLINE.iter().zip(REFERENCE) {
            let v = speed(&s, *psi, *f) * 1e3;
            assert!(
                (v - r).abs() < 5e-3 * r,
                "{psi} psi, {f} Hz: {v} vs {r} mm/s"
            );
        }
    }

    #[test]
    fn halving_the_default_step_moves_no_headline_speed_by_0_3_percent() {
        let s = default_snake();
        let half = Snake {
            dt: 0.5 * s.dt,
            ..s.clone()
        };
        for (psi, f) in HEADLINE {
            let (v, vh) = (speed(&s, psi, f), speed(&half, psi, f));
            assert!(
                (v - vh).abs() < 3e-3 * vh,
                "{psi} psi, {f} Hz: {v} at {} ms vs {vh} at half",
                s.dt * 1e3
            );
        }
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
        let g = s.gait(4.5 * PSI, 0.25).unwrap();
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

    #[test]
    fn actuator_torques_are_integrated_exactly_across_switches() {
        // Coarse steps with switches inside them give the same torque integral and end state
        // as steps that divide every piece finely: the exponential solution is exact.
        let s = Snake {
            tau_vent: 0.3,
            ..default_snake()
        };
        let g = s.gait(4.5 * PSI, 0.37).unwrap();
        let duration = 3.0;
        let run = |h: f64| {
            let n = (duration / h).round() as usize;
            let mut act = Actuators::new(
                &Phys::of(&s),
                4,
                &g,
                h,
                g.switch_times(4, duration).unwrap(),
                duration,
            );
            let (mut total, mut m) = (vec![0.0; 4], vec![0.0; 4]);
            for i in 0..n {
                act.advance(i as f64 * h, &mut m);
                for k in 0..4 {
                    total[k] += m[k] * h;
                }
            }
            (total, act.u.clone())
        };
        let (coarse, uc) = run(0.1);
        let (fine, uf) = run(1e-4);
        let scale = s.ds * s.l2 * 4.5 * PSI;
        for k in 0..4 {
            assert!(
                (coarse[k] - fine[k]).abs() < 1e-9 * scale,
                "{coarse:?} vs {fine:?}"
            );
            for side in 0..2 {
                assert!((uc[side][k] - uf[side][k]).abs() < 1e-9 * scale);
            }
        }
        // And not trivially: the torques did work over the run.
        assert!(coarse.iter().any(|x| x.abs() > 1e-3 * scale), "{coarse:?}");
    }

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

    /// Prototype speeds (docs/models.md §2, mm/s): must be met within 25 %.
    fn near(v: f64, reference_mm_s: f64) -> bool {
        (v * 1e3 - reference_mm_s).abs() < 0.25 * reference_mm_s
    }

    #[test]
    fn headline_frequency_sweep() {
        let s = default_snake();
        let v: Vec<f64> = [1.0 / 6.0, 0.25, 1.0 / 3.0]
            .iter()
            .map(|f| speed(&s, 4.5, *f))
            .collect();
        assert!(v[1] > v[0] && v[1] > v[2], "fastest is not 1/4 Hz: {v:?}");
        for (vi, r) in v.iter().zip([17.9, 22.0, 20.1]) {
            assert!(near(*vi, r), "{} mm/s vs {r}", vi * 1e3);
        }
    }

    #[test]
    fn headline_pressure_sweep() {
        let s = default_snake();
        let v: Vec<f64> = [3.5, 4.5, 5.0]
            .iter()
            .map(|p| speed(&s, *p, 1.0 / 3.0))
            .collect();
        assert!(
            v[0] < v[1] && v[1] < v[2],
            "speed does not grow with pressure: {v:?}"
        );
        // 4.5 and 5 psi meet the prototype; 3.5 psi does not in the Coulomb limit (11.8 vs
        // 8.9 mm/s, +32 %: the prototype's regularisation, see docs/models.md §2).
        for (vi, r) in v[1..].iter().zip([20.1, 24.9]) {
            assert!(near(*vi, r), "{} mm/s vs {r}", vi * 1e3);
        }
        assert!(
            !near(v[0], 8.9),
            "3.5 psi now meets the prototype: {}",
            v[0] * 1e3
        );
    }

    #[test]
    fn run_is_sampled_and_moves_headward() {
        let s = default_snake();
        let run = s
            .simulate(&s.gait(4.5 * PSI, 0.25).unwrap(), 2.0, 0.1)
            .unwrap();
        assert_eq!(run.t.len(), 21);
        assert!((run.t[20] - 2.0).abs() < 1e-15 && (run.t[7] - 0.7).abs() < 1e-12);
        assert!(run.links.iter().all(|l| l.len() == 5));
        // Straight along +x with the tail at the origin: links at k·l2.
        for (k, l) in run.links[0].iter().enumerate() {
            assert!((l[0] - k as f64 * 0.055).abs() < 1e-12 && l[1] == 0.0 && l[2] == 0.0);
        }
        assert!((run.x[0] - 0.11).abs() < 1e-12);
        assert_eq!(run.stats.steps, 400);
        // Off-grid samples lie on the scheme's own piecewise-linear path: sampling every
        // 0.0123 s changes nothing at the shared times.
        let odd = s
            .simulate(&s.gait(4.5 * PSI, 0.25).unwrap(), 2.0, 0.0123)
            .unwrap();
        let last = odd.x.len() - 1;
        assert!((odd.x[last] - run.x[20]).abs() < 1e-15 && odd.t[last] == 2.0);
        let long = s
            .simulate(&s.gait(4.5 * PSI, 0.25).unwrap(), 12.0, 12.0)
            .unwrap();
        assert!(
            long.x[1] - long.x[0] > 0.2,
            "headward: {}",
            long.x[1] - long.x[0]
        );
    }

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

    #[test]
    fn isotropic_friction_collapses_the_speed() {
        let s = default_snake();
        let aniso = speed(&s, 4.5, 0.25);
        for u in [s.ut, s.un] {
            let iso = Snake {
                ut: u,
                un: u,
                ..s.clone()
            };
            let v = speed(&iso, 4.5, 0.25);
            assert!(v < 0.15 * aniso, "U = {u}: {v} vs anisotropic {aniso}");
        }
    }

    #[test]
    fn complete_model_tends_to_the_simplified_one() {
        let s = default_snake();
        let g = s.gait(4.5 * PSI, 0.25).unwrap();
        let base = s.simulate(&g, 12.0, 12.0).unwrap();
        let gap = |l1: f64| {
            let r = Snake { l1, ..s.clone() }.simulate(&g, 12.0, 12.0).unwrap();
            let a = &r.links[1];
            let b = &base.links[1];
            // Largest distance between corresponding link centres at the end.
            a.iter()
                .zip(b)
                .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
                .fold(0.0, f64::max)
        };
        let (g3, g4, g5) = (gap(1e-3), gap(1e-4), gap(1e-5));
        // l1 = 1 mm changes the end pose visibly, and the difference shrinks like l1.
        assert!(g3 > 1e-3, "{g3}");
        assert!(g4 < g3 / 5.0 && g5 < g4 / 5.0, "gaps {g3}, {g4}, {g5} m");
        assert!(g5 < 3e-4, "{g5} m at l1 = 0.01 mm");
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

    #[test]
    fn switch_times_by_hand() {
        // f = 1/4 Hz, Δφ = π/2: segment 0 switches at 2 s, segment 1 at 1 s and 3 s.
        let g = Gait::new(1.0, 0.25, std::f64::consts::FRAC_PI_2).unwrap();
        let t = g.switch_times(2, 4.0).unwrap();
        assert_eq!(t.len(), 3, "{t:?}");
        for (a, b) in t.iter().zip([1.0, 2.0, 3.0]) {
            assert!((a - b).abs() < 1e-12, "{t:?}");
        }
        assert_eq!(g.command(0, 1.0), 1.0);
        assert_eq!(g.command(1, 1.5), -1.0);
    }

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
        assert!(s.simulate(&g, 0.0, 0.1).is_err());
        assert!(s.simulate(&g, 1.0, -0.1).is_err());
        let tiny = Snake {
            dt: 1e-9,
            ..s.clone()
        };
        assert!(tiny.simulate(&g, 100.0, 1.0).is_err());
        let mut p = ParamSet::from_schema("snake", SCHEMA).unwrap();
        assert!(p.set("dt", 0.0).is_err() || Snake::from_params(&p).is_err());
    }
}
