//! ROS34PW2: a 4-stage, order-3 Rosenbrock–W method with an order-2 embedded solution (Rang &
//! Angermann, *BIT* 45 (2005) 761–787, Table 4.1), in the transformed form of Hairer & Wanner,
//! *Solving ODEs II*, 2nd ed., §IV.7 (eqs. 7.4'–7.5'), which needs no products with the Jacobian.

use super::{OdeSystem, Stats, Tolerances};
use crate::error::{Error, Result};

/// A system that can solve with its own approximation J̃ of ∂f/∂y, as a W-method needs.
///
/// J̃ may be any matrix: the order of the method holds for every choice (that is what makes it
/// a W-method), but its stability only where J̃ captures the stiff part of ∂f/∂y.
pub trait WSystem: OdeSystem {
    /// Evaluates J̃ at (t, y) for the solves that follow.
    ///
    /// # Errors
    /// Whatever the model reports for a state it cannot evaluate.
    fn set_jacobian(&mut self, t: f64, y: &[f64]) -> Result<()>;

    /// Overwrites `b` with (I − g·J̃)⁻¹·b, J̃ from the last [`WSystem::set_jacobian`], g > 0.
    ///
    /// # Errors
    /// When I − g·J̃ is singular (or, for a structured solve, one of its blocks is).
    fn solve_shifted(&mut self, g: f64, b: &mut [f64]) -> Result<()>;
}

const S: usize = 4;
// The tableau is given to the published 17 significant digits, so that the order conditions
// hold to rounding; clippy would cut them to what an f64 shows.
// Rang & Angermann's ROS34PW2 in the (α, γ, b, b̂) form: stage i evaluates f at y + Σ α_ij·k_j
// and solves with γ_ii = GAMMA; it is stiffly accurate (b = last row of α + Γ) and L-stable.
#[allow(clippy::excessive_precision)]
const GAMMA: f64 = 4.358_665_215_084_590e-1;
#[allow(clippy::excessive_precision)]
const ALPHA: [[f64; S]; S] = [
    [0.0; S],
    [8.717_330_430_169_180e-1, 0.0, 0.0, 0.0],
    [
        8.445_706_001_536_942e-1,
        -1.129_906_423_648_419e-1,
        0.0,
        0.0,
    ],
    [0.0, 0.0, 1.0, 0.0],
];
#[allow(clippy::excessive_precision)]
const GAMMA_IJ: [[f64; S]; S] = [
    [GAMMA, 0.0, 0.0, 0.0],
    [-8.717_330_430_169_180e-1, GAMMA, 0.0, 0.0],
    [
        -9.033_805_701_304_408e-1,
        5.418_067_238_809_533e-2,
        GAMMA,
        0.0,
    ],
    [
        2.421_238_070_609_535e-1,
        -1.223_250_583_904_515,
        5.452_602_553_351_021e-1,
        GAMMA,
    ],
];
#[allow(clippy::excessive_precision)]
const B: [f64; S] = [
    2.421_238_070_609_535e-1,
    -1.223_250_583_904_515,
    1.545_260_255_335_102,
    GAMMA,
];
#[allow(clippy::excessive_precision)]
const B_HAT: [f64; S] = [
    3.781_090_314_581_937e-1,
    -9.604_229_221_242_318e-2,
    0.5,
    2.179_332_607_542_295e-1,
];

/// The transformed coefficients: with u_i = Σ_j γ_ij·k_j, stage i solves
/// (I − hγ·J̃)·u_i = hγ·f(t + c_i·h, y + Σ_j a_ij·u_j) + γ·Σ_j cc_ij·u_j, and
/// y₁ = y + Σ m_i·u_i; `e` = m − m̂ gives the error estimate.
struct Transformed {
    a: [[f64; S]; S],
    cc: [[f64; S]; S],
    c: [f64; S],
    m: [f64; S],
    e: [f64; S],
}

/// a = α·Γ⁻¹, cc = diag(1/γ) − Γ⁻¹, m = bᵀΓ⁻¹, m̂ = b̂ᵀΓ⁻¹ (HW II, §IV.7), computed once at compile
/// time from the published tableau rather than copied as further rounded constants.
const fn transform() -> Transformed {
    // Γ⁻¹ of the lower-triangular Γ by forward substitution.
    let mut inv = [[0.0; S]; S];
    let mut i = 0;
    while i < S {
        inv[i][i] = 1.0 / GAMMA_IJ[i][i];
        let mut j = 0;
        while j < i {
            let mut sum = 0.0;
            let mut k = j;
            while k < i {
                sum += GAMMA_IJ[i][k] * inv[k][j];
                k += 1;
            }
            inv[i][j] = -sum / GAMMA_IJ[i][i];
            j += 1;
        }
        i += 1;
    }
    let mut t = Transformed {
        a: [[0.0; S]; S],
        cc: [[0.0; S]; S],
        c: [0.0; S],
        m: [0.0; S],
        e: [0.0; S],
    };
    let mut i = 0;
    while i < S {
        let mut j = 0;
        while j < S {
            let mut sum = 0.0;
            let mut k = 0;
            while k < S {
                sum += ALPHA[i][k] * inv[k][j];
                k += 1;
            }
            t.a[i][j] = sum;
            t.cc[i][j] = if i == j { 0.0 } else { -inv[i][j] };
            t.m[i] += B[j] * inv[j][i];
            t.e[i] += (B[j] - B_HAT[j]) * inv[j][i];
            t.c[i] += ALPHA[i][j];
            j += 1;
        }
        i += 1;
    }
    t
}

const TAB: Transformed = transform();

// Step-size control: the embedded solution is of order 2, so err ∝ h³.
const SAFE: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 6.0;

/// The ROS34PW2 Rosenbrock–W integrator with its work arrays, reusable across intervals.
#[derive(Debug, Clone)]
pub struct Ros34pw2 {
    tol: Tolerances,
    max_steps: usize,
    dim: usize,
    u: [Vec<f64>; S],
    y_stage: Vec<f64>,
    f_stage: Vec<f64>,
    // Proposal for the next step; 0 asks for the starting step.
    h: f64,
    stats: Stats,
}

impl Ros34pw2 {
    /// An integrator for systems of dimension `dim`, giving up after `max_steps` steps in all.
    ///
    /// # Errors
    /// [`Error::Invalid`] for non-positive or non-finite tolerances, or `max_steps` = 0.
    pub fn new(dim: usize, tol: Tolerances, max_steps: usize) -> Result<Self> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if !ok(tol.rtol) || !ok(tol.atol) || max_steps == 0 {
            return Err(Error::Invalid(format!(
                "integrator: need rtol > 0, atol > 0, max_steps > 0 (got {}, {}, {max_steps})",
                tol.rtol, tol.atol
            )));
        }
        let v = || vec![0.0; dim];
        Ok(Ros34pw2 {
            tol,
            max_steps,
            dim,
            u: [v(), v(), v(), v()],
            y_stage: v(),
            f_stage: v(),
            h: 0.0,
            stats: Stats::default(),
        })
    }

    /// Work done so far (each step costs 4 evaluations of f and one of J̃).
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// Advances `y` from `t0` to exactly `t1` (> `t0`); f must be smooth on [t0, t1].
    ///
    /// # Errors
    /// [`Error::Integration`] at the time reached when the step size underflows (also the fate of
    /// a state that turns non-finite), or after `max_steps` steps in all; [`Error::Invalid`] when
    /// `y` has the wrong length or the interval is empty or not finite; any error of the system.
    pub fn integrate<S2: WSystem>(
        &mut self,
        sys: &mut S2,
        t0: f64,
        t1: f64,
        y: &mut [f64],
    ) -> Result<()> {
        if y.len() != self.dim || sys.dim() != self.dim {
            return Err(Error::Invalid(format!(
                "integrator: state has length {}, system {}, integrator {}",
                y.len(),
                sys.dim(),
                self.dim
            )));
        }
        if !(t0.is_finite() && t1.is_finite() && t1 > t0) {
            return Err(Error::Invalid(format!(
                "integrator: need finite t0 < t1 (got {t0}, {t1})"
            )));
        }
        if self.h <= 0.0 {
            // Rosenbrock steps are cheap to reject: start small and let the controller grow.
            self.h = (1e-6f64).max(1e-6 * (t1 - t0)).min(t1 - t0);
        }
        let mut t = t0;
        let mut rejected_last = false;
        let mut nonfinite = false;
        let mut fresh_jacobian = false;
        loop {
            let remaining = t1 - t;
            let h_prop = self.h;
            let clipped = h_prop * 1.01 >= remaining;
            let h = if clipped { remaining } else { h_prop };
            if h <= 16.0 * f64::EPSILON * t.abs().max(1.0) {
                let reason = if nonfinite {
                    "state became non-finite; step size underflow"
                } else {
                    "step size underflow"
                };
                return Err(Error::Integration {
                    t,
                    reason: format!("{reason} (h = {h:e} s)"),
                });
            }
            if self.stats.accepted + self.stats.rejected >= self.max_steps {
                return Err(Error::Integration {
                    t,
                    reason: format!("more than {} steps", self.max_steps),
                });
            }
            // A rejected step retries from the same point: J̃ is still valid there.
            if !fresh_jacobian {
                sys.set_jacobian(t, y)?;
                fresh_jacobian = true;
            }
            let err = self.step(sys, t, h, y)?;
            if err.is_finite() && err <= 1.0 {
                self.stats.accepted += 1;
                let fac = (SAFE * err.max(1e-10).powf(-1.0 / 3.0)).clamp(FAC_MIN, FAC_MAX);
                let mut h_new = h * fac;
                if rejected_last {
                    h_new = h_new.min(h);
                }
                self.h = if clipped && h_new >= h {
                    h_prop.max(h_new)
                } else {
                    h_new
                };
                for (yi, ui) in y.iter_mut().zip(&self.y_stage) {
                    *yi = *ui;
                }
                rejected_last = false;
                nonfinite = false;
                fresh_jacobian = false;
                if clipped {
                    return Ok(());
                }
                t += h;
            } else {
                self.stats.rejected += 1;
                nonfinite = !err.is_finite();
                let fac = if nonfinite {
                    FAC_MIN
                } else {
                    (SAFE * err.powf(-1.0 / 3.0)).max(FAC_MIN)
                };
                self.h = h * fac;
                rejected_last = true;
            }
        }
    }

    /// One trial step of size h from (t, y) with J̃ set at (t, y): leaves the new solution in
    /// `y_stage` and returns the scaled RMS error estimate (≤ 1 to accept).
    fn step<S2: WSystem>(&mut self, sys: &mut S2, t: f64, h: f64, y: &[f64]) -> Result<f64> {
        let g = h * GAMMA;
        for i in 0..S {
            let (done, rest) = self.u.split_at_mut(i);
            let ui = &mut rest[0];
            self.y_stage.copy_from_slice(y);
            for (uj, a) in done.iter().zip(&TAB.a[i]) {
                for (ys, v) in self.y_stage.iter_mut().zip(uj) {
                    *ys += a * v;
                }
            }
            sys.rhs(t + TAB.c[i] * h, &self.y_stage, &mut self.f_stage)?;
            for (u, f) in ui.iter_mut().zip(&self.f_stage) {
                *u = g * f;
            }
            for (uj, cc) in done.iter().zip(&TAB.cc[i]) {
                for (u, v) in ui.iter_mut().zip(uj) {
                    *u += GAMMA * cc * v;
                }
            }
            sys.solve_shifted(g, ui)?;
        }
        self.stats.rhs_evals += S;
        // New solution into y_stage, error estimate alongside.
        let mut sum = 0.0;
        for i in 0..self.dim {
            let (mut dy, mut e) = (0.0, 0.0);
            for (j, uj) in self.u.iter().enumerate() {
                dy += TAB.m[j] * uj[i];
                e += TAB.e[j] * uj[i];
            }
            let yn = y[i] + dy;
            self.y_stage[i] = yn;
            let sk = self.tol.atol + self.tol.rtol * y[i].abs().max(yn.abs());
            sum += (e / sk) * (e / sk);
        }
        Ok((sum / self.dim.max(1) as f64).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Solves the 2×2 system (I − g·J)·x = b by Cramer's rule.
    fn solve2(j: [[f64; 2]; 2], g: f64, b: &mut [f64]) -> Result<()> {
        let (a, bb, c, d) = (
            1.0 - g * j[0][0],
            -g * j[0][1],
            -g * j[1][0],
            1.0 - g * j[1][1],
        );
        let det = a * d - bb * c;
        if det == 0.0 {
            return Err(Error::Invalid("singular".into()));
        }
        let (x0, x1) = ((d * b[0] - bb * b[1]) / det, (a * b[1] - c * b[0]) / det);
        b[0] = x0;
        b[1] = x1;
        Ok(())
    }

    /// y' = A·y with eigenvalues −1 and −λ: A = V·diag(−1, −λ)·V⁻¹, V = [[2, −1], [−1, 1]];
    /// exact y = e^{−t}·(2, −1) + e^{−λt}·(−1, 1) for y(0) = (1, 0).
    struct StiffLinear {
        lambda: f64,
    }
    impl StiffLinear {
        fn a(&self) -> [[f64; 2]; 2] {
            let l = self.lambda;
            [[l - 2.0, 2.0 * l - 2.0], [1.0 - l, 1.0 - 2.0 * l]]
        }
        fn exact(&self, t: f64) -> [f64; 2] {
            let (s, f) = ((-t).exp(), (-self.lambda * t).exp());
            [2.0 * s - f, -s + f]
        }
    }
    impl OdeSystem for StiffLinear {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
            let a = self.a();
            dy[0] = a[0][0] * y[0] + a[0][1] * y[1];
            dy[1] = a[1][0] * y[0] + a[1][1] * y[1];
            Ok(())
        }
    }
    impl WSystem for StiffLinear {
        fn set_jacobian(&mut self, _t: f64, _y: &[f64]) -> Result<()> {
            Ok(())
        }
        fn solve_shifted(&mut self, g: f64, b: &mut [f64]) -> Result<()> {
            solve2(self.a(), g, b)
        }
    }

    /// y'' = −ω²y; exact y = cos ωt. `scale` multiplies the Jacobian the solves use (1 = exact),
    /// to check the order that a W-method keeps with any J̃.
    struct Oscillator {
        omega: f64,
        scale: f64,
    }
    impl OdeSystem for Oscillator {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
            dy[0] = y[1];
            dy[1] = -self.omega * self.omega * y[0];
            Ok(())
        }
    }
    impl WSystem for Oscillator {
        fn set_jacobian(&mut self, _t: f64, _y: &[f64]) -> Result<()> {
            Ok(())
        }
        fn solve_shifted(&mut self, g: f64, b: &mut [f64]) -> Result<()> {
            let s = self.scale;
            solve2([[0.0, s], [-s * self.omega * self.omega, 0.0]], g, b)
        }
    }

    /// y' = λ(y − cos t) − sin t, exact y = cos t (Prothero–Robinson): stiff, non-autonomous,
    /// and J̃ = λ leaves out ∂f/∂t, as the W-form allows.
    struct ProtheroRobinson {
        lambda: f64,
    }
    impl OdeSystem for ProtheroRobinson {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
            dy[0] = self.lambda * (y[0] - t.cos()) - t.sin();
            Ok(())
        }
    }
    impl WSystem for ProtheroRobinson {
        fn set_jacobian(&mut self, _t: f64, _y: &[f64]) -> Result<()> {
            Ok(())
        }
        fn solve_shifted(&mut self, g: f64, b: &mut [f64]) -> Result<()> {
            b[0] /= 1.0 - g * self.lambda;
            Ok(())
        }
    }

    /// y' = y², y(0) = 1: blows up at t = 1.
    struct BlowUp;
    impl OdeSystem for BlowUp {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) -> Result<()> {
            dy[0] = y[0] * y[0];
            Ok(())
        }
    }
    impl WSystem for BlowUp {
        fn set_jacobian(&mut self, _t: f64, _y: &[f64]) -> Result<()> {
            Ok(())
        }
        fn solve_shifted(&mut self, _g: f64, _b: &mut [f64]) -> Result<()> {
            // J̃ = 0: the W-form makes this an explicit Runge–Kutta method.
            Ok(())
        }
    }

    fn tol(rtol: f64) -> Tolerances {
        Tolerances {
            rtol,
            atol: rtol * 1e-3,
        }
    }

    /// n fixed steps of size h from t = 0, J̃ set before each step as `integrate` does.
    fn fixed_steps<W: WSystem>(sys: &mut W, y: &mut [f64], h: f64, n: usize) {
        let mut ode = Ros34pw2::new(y.len(), tol(1.0), 1).unwrap();
        for i in 0..n {
            let t = i as f64 * h;
            sys.set_jacobian(t, y).unwrap();
            ode.step(sys, t, h, y).unwrap();
            y.copy_from_slice(&ode.y_stage);
        }
    }

    #[test]
    fn transformed_coefficients_reproduce_the_tableau() {
        // Independent checks on the compile-time transform: the order conditions of the
        // original tableau, and m = (a_4j…, 1) for a stiffly accurate method (y₁ = Y₄ + u₄).
        let bsum: f64 = B.iter().sum();
        assert!((bsum - 1.0).abs() < 1e-15);
        let alpha: Vec<f64> = ALPHA.iter().map(|r| r.iter().sum()).collect();
        let b_alpha2: f64 = B.iter().zip(&alpha).map(|(b, a)| b * a * a).sum();
        assert!((b_alpha2 - 1.0 / 3.0).abs() < 1e-14, "{b_alpha2}");
        for j in 0..3 {
            assert!((TAB.m[j] - TAB.a[3][j]).abs() < 1e-13, "m {:?}", TAB.m);
        }
        assert!((TAB.m[3] - 1.0).abs() < 1e-13);
        assert_eq!(TAB.c, [0.0, ALPHA[1][0], ALPHA[2][0] + ALPHA[2][1], 1.0]);
    }

    #[test]
    fn third_order_with_exact_and_with_wrong_jacobians() {
        for scale in [1.0, 0.3, 0.0] {
            let mut errs = Vec::new();
            for n in [40, 80, 160] {
                let mut sys = Oscillator { omega: 2.0, scale };
                let mut y = [1.0, 0.0];
                fixed_steps(&mut sys, &mut y, 4.0 / n as f64, n);
                errs.push((y[0] - 8.0f64.cos()).hypot(y[1] + 2.0 * 8.0f64.sin()));
            }
            for w in errs.windows(2) {
                let order = (w[0] / w[1]).log2();
                assert!((2.8..3.3).contains(&order), "J scale {scale}: {errs:?}");
            }
        }
        // Non-autonomous, with ∂f/∂t left out of J̃.
        let mut errs = Vec::new();
        for n in [20, 40, 80] {
            let mut sys = ProtheroRobinson { lambda: -1.0 };
            let mut y = [1.0];
            fixed_steps(&mut sys, &mut y, 2.0 / n as f64, n);
            errs.push((y[0] - 2.0f64.cos()).abs());
        }
        for w in errs.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!((2.8..3.3).contains(&order), "{errs:?}");
        }
    }

    #[test]
    fn stiff_linear_system_in_few_steps() {
        for rtol in [1e-4, 1e-7] {
            let mut sys = StiffLinear { lambda: 1e6 };
            let mut ode = Ros34pw2::new(2, tol(rtol), 100_000).unwrap();
            let mut y = [1.0, 0.0];
            let mut t = 0.0;
            for t1 in [1e-3, 0.5, 2.0] {
                ode.integrate(&mut sys, t, t1, &mut y).unwrap();
                t = t1;
            }
            let ex = sys.exact(2.0);
            let err = (y[0] - ex[0]).abs().max((y[1] - ex[1]).abs());
            assert!(err < 100.0 * rtol, "rtol {rtol}: error {err}");
            // An explicit method would need ≈ 1e6 steps for stability alone.
            let s = ode.stats();
            assert!(s.accepted < 2000, "{s:?}");
            assert_eq!(s.rhs_evals, 4 * (s.accepted + s.rejected));
        }
    }

    #[test]
    fn stiff_prothero_robinson_is_accurate_with_large_steps() {
        let mut sys = ProtheroRobinson { lambda: -1e6 };
        let mut ode = Ros34pw2::new(1, tol(1e-6), 100_000).unwrap();
        let mut y = [1.0];
        ode.integrate(&mut sys, 0.0, 3.0, &mut y).unwrap();
        assert!((y[0] - 3.0f64.cos()).abs() < 1e-5, "{}", y[0]);
        assert!(ode.stats().accepted < 1000, "{:?}", ode.stats());
    }

    #[test]
    fn oscillator_error_tracks_tolerance() {
        let mut errs = Vec::new();
        for rtol in [1e-4, 1e-7, 1e-10] {
            let mut sys = Oscillator {
                omega: 2.0,
                scale: 1.0,
            };
            let mut ode = Ros34pw2::new(2, tol(rtol), 1_000_000).unwrap();
            let mut y = [1.0, 0.0];
            let mut t = 0.0;
            for t1 in [0.3, 2.0, 2.05, 10.0] {
                ode.integrate(&mut sys, t, t1, &mut y).unwrap();
                t = t1;
            }
            let err = (y[0] - 20.0f64.cos())
                .abs()
                .max((y[1] + 2.0 * 20.0f64.sin()).abs());
            assert!(err < 500.0 * rtol, "rtol {rtol}: error {err}");
            errs.push(err);
        }
        assert!(
            errs[1] < errs[0] / 100.0 && errs[2] < errs[1] / 100.0,
            "{errs:?}"
        );
    }

    #[test]
    fn blow_up_is_an_integration_error_near_t1() {
        let mut ode = Ros34pw2::new(1, tol(1e-8), 100_000).unwrap();
        let mut y = [1.0];
        match ode.integrate(&mut BlowUp, 0.0, 2.0, &mut y).unwrap_err() {
            Error::Integration { t, .. } => assert!((t - 1.0).abs() < 1e-3, "t = {t}"),
            other => panic!("unexpected {other}"),
        }
    }

    #[test]
    fn step_budget_and_bad_arguments_are_errors() {
        let mut ode = Ros34pw2::new(2, tol(1e-10), 10).unwrap();
        let mut osc = Oscillator {
            omega: 1.0,
            scale: 1.0,
        };
        let mut y = [1.0, 0.0];
        let e = ode.integrate(&mut osc, 0.0, 100.0, &mut y).unwrap_err();
        assert!(e.to_string().contains("more than 10 steps"), "{e}");
        assert!(Ros34pw2::new(1, tol(f64::NAN), 10).is_err());
        assert!(Ros34pw2::new(1, tol(1e-6), 0).is_err());
        let mut ode = Ros34pw2::new(2, tol(1e-6), 10).unwrap();
        assert!(ode.integrate(&mut osc, 0.0, 1.0, &mut [1.0]).is_err());
        assert!(ode.integrate(&mut osc, 1.0, 1.0, &mut y).is_err());
    }
}
