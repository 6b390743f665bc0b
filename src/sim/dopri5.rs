//! Dormand–Prince 5(4) with PI step-size control (Hairer, Nørsett & Wanner, §II.4–II.5).

use super::OdeSystem;
use crate::error::{Error, Result};

// Butcher tableau of DOPRI5 (Hairer, Nørsett & Wanner, Table II.5.2).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Difference between the 5th- and 4th-order weights: the local error estimate.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

// Controller constants of Hairer's dopri5: safety factor, step ratio limits, PI exponents.
const SAFE: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 10.0;
const BETA: f64 = 0.04;
const EXPO1: f64 = 0.2 - BETA * 0.75;

/// Error tolerances: a component's error is scaled by `atol + rtol·|y|`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance (in the units of each state component).
    pub atol: f64,
}

/// Work counters of an integrator.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Right-hand-side evaluations.
    pub rhs_evals: usize,
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected steps.
    pub rejected: usize,
}

/// The Dormand–Prince 5(4) integrator with its work arrays, reusable across intervals.
#[derive(Debug, Clone)]
pub struct Dopri5 {
    tol: Tolerances,
    max_steps: usize,
    dim: usize,
    k: [Vec<f64>; 7],
    y_stage: Vec<f64>,
    y_new: Vec<f64>,
    // Proposal for the next step; 0 asks for the starting-step heuristic.
    h: f64,
    facold: f64,
    // Whether k[0] holds f(t, y) at the current point (first same as last).
    fsal: bool,
    stats: Stats,
}

impl Dopri5 {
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
        Ok(Dopri5 {
            tol,
            max_steps,
            dim,
            k: [v(), v(), v(), v(), v(), v(), v()],
            y_stage: v(),
            y_new: v(),
            h: 0.0,
            facold: 1e-4,
            fsal: false,
            stats: Stats::default(),
        })
    }

    /// Forgets the stored derivative, so the next step re-evaluates f: call after the system's
    /// right-hand side changes discontinuously (a valve switch).
    pub fn reset(&mut self) {
        self.fsal = false;
    }

    /// Work done so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// Advances `y` from `t0` to exactly `t1` (> `t0`); f must be smooth on [t0, t1].
    ///
    /// # Errors
    /// [`Error::Integration`] at the time reached when the step size underflows (also the fate of
    /// a state that turns non-finite), or after `max_steps` steps in all; [`Error::Invalid`] when
    /// `y` has the wrong length or the interval is empty or not finite; any error of `sys.rhs`.
    pub fn integrate<S: OdeSystem>(
        &mut self,
        sys: &mut S,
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
        if !self.fsal {
            sys.rhs(t0, y, &mut self.k[0])?;
            self.stats.rhs_evals += 1;
            self.fsal = true;
        }
        if self.h <= 0.0 {
            self.h = self.initial_step(sys, t0, y, t1 - t0)?;
        }
        let mut t = t0;
        let mut rejected_last = false;
        let mut nonfinite = false;
        loop {
            let remaining = t1 - t;
            let h_prop = self.h;
            // Stretch the last step a little rather than leave a sliver behind.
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
            let err = self.step(sys, t, h, y)?;
            if err.is_finite() && err <= 1.0 {
                self.stats.accepted += 1;
                let fac11 = err.powf(EXPO1);
                let fac =
                    (fac11 / self.facold.powf(BETA) / SAFE).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
                let mut h_new = h / fac;
                if rejected_last {
                    h_new = h_new.min(h);
                }
                self.facold = err.max(1e-4);
                // A step shortened to hit t1 says little about the step size that fits.
                self.h = if clipped && h_new >= h {
                    h_prop.max(h_new)
                } else {
                    h_new
                };
                y.copy_from_slice(&self.y_new);
                self.k.swap(0, 6);
                rejected_last = false;
                nonfinite = false;
                if clipped {
                    return Ok(());
                }
                t += h;
            } else {
                self.stats.rejected += 1;
                nonfinite = !err.is_finite();
                let shrink = if nonfinite {
                    1.0 / FAC_MIN
                } else {
                    (err.powf(EXPO1) / SAFE).min(1.0 / FAC_MIN)
                };
                self.h = h / shrink;
                rejected_last = true;
            }
        }
    }

    /// One trial step of size `h` from (t, y) with k[0] = f(t, y): fills `y_new` and k[6] =
    /// f(t + h, y_new), returns the scaled RMS error estimate (≤ 1 to accept).
    fn step<S: OdeSystem>(&mut self, sys: &mut S, t: f64, h: f64, y: &[f64]) -> Result<f64> {
        let n = self.dim;
        let [k1, k2, k3, k4, k5, k6, k7] = &mut self.k;
        let ys = &mut self.y_stage;
        for i in 0..n {
            ys[i] = y[i] + h * A21 * k1[i];
        }
        sys.rhs(t + C2 * h, ys, k2)?;
        for i in 0..n {
            ys[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
        }
        sys.rhs(t + C3 * h, ys, k3)?;
        for i in 0..n {
            ys[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
        }
        sys.rhs(t + C4 * h, ys, k4)?;
        for i in 0..n {
            ys[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
        }
        sys.rhs(t + C5 * h, ys, k5)?;
        for i in 0..n {
            ys[i] =
                y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
        }
        sys.rhs(t + h, ys, k6)?;
        let yn = &mut self.y_new;
        for i in 0..n {
            yn[i] =
                y[i] + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i]);
        }
        sys.rhs(t + h, yn, k7)?;
        self.stats.rhs_evals += 6;
        let mut sum = 0.0;
        for i in 0..n {
            let e =
                h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            let sk = self.tol.atol + self.tol.rtol * y[i].abs().max(yn[i].abs());
            sum += (e / sk) * (e / sk);
        }
        Ok((sum / n.max(1) as f64).sqrt())
    }

    /// Hairer's starting-step heuristic (HNW I, §II.4): h with h·|f| and h²·|f'| small against
    /// the tolerance, capped by the interval length.
    fn initial_step<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t0: f64,
        y: &[f64],
        span: f64,
    ) -> Result<f64> {
        let n = self.dim.max(1) as f64;
        let sk = |v: f64| self.tol.atol + self.tol.rtol * v.abs();
        let (mut d0, mut d1) = (0.0, 0.0);
        for (yi, fi) in y.iter().zip(&self.k[0]) {
            d0 += (yi / sk(*yi)).powi(2);
            d1 += (fi / sk(*yi)).powi(2);
        }
        let (d0, d1) = ((d0 / n).sqrt(), (d1 / n).sqrt());
        let h0 = if d0 < 1e-10 || d1 < 1e-10 {
            1e-6
        } else {
            0.01 * d0 / d1
        }
        .min(span);
        for ((ys, yi), fi) in self.y_stage.iter_mut().zip(y).zip(&self.k[0]) {
            *ys = yi + h0 * fi;
        }
        sys.rhs(t0 + h0, &self.y_stage, &mut self.k[1])?;
        self.stats.rhs_evals += 1;
        let mut d2 = 0.0;
        for ((f1, f0), yi) in self.k[1].iter().zip(&self.k[0]).zip(y) {
            d2 += ((f1 - f0) / sk(*yi)).powi(2);
        }
        let d2 = (d2 / n).sqrt() / h0;
        let dm = d1.max(d2);
        let h1 = if dm <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / dm).powf(0.2)
        };
        let h = (100.0 * h0).min(h1).min(span);
        if h.is_finite() && h > 0.0 {
            Ok(h)
        } else {
            Err(Error::Integration {
                t: t0,
                reason: format!("no finite starting step (derivative norm {dm:e})"),
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y'' = −ω²y as a first-order system; exact y = cos ωt, y' = −ω sin ωt.
    struct Oscillator {
        omega: f64,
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

    /// y' = λ(y − cos t) − sin t; exact y = cos t for y(0) = 1 (Prothero–Robinson, stiff for
    /// λ ≪ 0).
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

    fn tol(rtol: f64) -> Tolerances {
        Tolerances {
            rtol,
            atol: rtol * 1e-3,
        }
    }

    #[test]
    fn oscillator_error_tracks_tolerance() {
        let mut errs = Vec::new();
        for rtol in [1e-4, 1e-7, 1e-10] {
            let mut sys = Oscillator { omega: 2.0 };
            let mut ode = Dopri5::new(2, tol(rtol), 1_000_000).unwrap();
            let mut y = [1.0, 0.0];
            // Several intervals with restarts, as the models use it.
            let mut t = 0.0;
            for t1 in [0.3, 2.0, 2.05, 10.0] {
                ode.integrate(&mut sys, t, t1, &mut y).unwrap();
                ode.reset();
                t = t1;
            }
            let err = (y[0] - (20.0f64).cos())
                .abs()
                .max((y[1] + 2.0 * (20.0f64).sin()).abs());
            errs.push(err);
            // Global error within a modest multiple of the tolerance over 6 periods.
            assert!(err < 200.0 * rtol, "rtol {rtol}: error {err}");
        }
        // Fifth order: tightening by 1e3 must cut the error by well over 1e2.
        assert!(
            errs[1] < errs[0] / 100.0 && errs[2] < errs[1] / 100.0,
            "{errs:?}"
        );
    }

    #[test]
    fn ends_exactly_at_t1_and_counts_work() {
        let mut sys = Oscillator { omega: 1.0 };
        let mut ode = Dopri5::new(2, tol(1e-8), 100_000).unwrap();
        let mut y = [1.0, 0.0];
        ode.integrate(&mut sys, 0.0, std::f64::consts::PI, &mut y)
            .unwrap();
        assert!((y[0] + 1.0).abs() < 1e-6 && y[1].abs() < 1e-6, "{y:?}");
        let s = ode.stats();
        // FSAL: 6 new evaluations per step, plus the first and the starting-step probe.
        assert_eq!(s.rhs_evals, 6 * (s.accepted + s.rejected) + 2);
        assert!(s.accepted > 5);
    }

    #[test]
    fn stiff_problem_is_stable_with_stability_limited_steps() {
        // λ = −3000 as the snake's friction; the step is limited to ≈ 3.3/3000 s.
        let mut sys = ProtheroRobinson { lambda: -3000.0 };
        let mut ode = Dopri5::new(1, tol(1e-6), 1_000_000).unwrap();
        let mut y = [1.0];
        ode.integrate(&mut sys, 0.0, 1.0, &mut y).unwrap();
        assert!((y[0] - 1.0f64.cos()).abs() < 1e-6, "{}", y[0]);
        let steps = ode.stats().accepted;
        assert!((500..5000).contains(&steps), "{steps} steps");
    }

    #[test]
    fn blow_up_is_an_integration_error_near_t1() {
        let mut ode = Dopri5::new(1, tol(1e-8), 100_000).unwrap();
        let mut y = [1.0];
        let e = ode.integrate(&mut BlowUp, 0.0, 2.0, &mut y).unwrap_err();
        match e {
            Error::Integration { t, .. } => assert!((t - 1.0).abs() < 1e-3, "t = {t}"),
            other => panic!("unexpected {other}"),
        }
    }

    #[test]
    fn step_budget_is_an_integration_error() {
        let mut ode = Dopri5::new(2, tol(1e-10), 10).unwrap();
        let mut y = [1.0, 0.0];
        let e = ode
            .integrate(&mut Oscillator { omega: 1.0 }, 0.0, 100.0, &mut y)
            .unwrap_err();
        assert!(e.to_string().contains("more than 10 steps"), "{e}");
    }

    #[test]
    fn bad_arguments_are_errors() {
        assert!(Dopri5::new(1, tol(0.0), 10).is_err());
        let mut ode = Dopri5::new(2, tol(1e-6), 10).unwrap();
        let mut y = [1.0];
        assert!(ode
            .integrate(&mut Oscillator { omega: 1.0 }, 0.0, 1.0, &mut y)
            .is_err());
        let mut y = [1.0, 0.0];
        assert!(ode
            .integrate(&mut Oscillator { omega: 1.0 }, 1.0, 1.0, &mut y)
            .is_err());
    }
}
