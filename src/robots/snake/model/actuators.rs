//! The chambers' exact first-order lags under whatever drives the valves.

use super::gait::{Drive, Shape};
use super::kinematics::Phys;
use crate::numeric::dual::Real;

/// One chamber's command c(t) = ΔS·l2·max(±P(t), 0) on the current piece (N·m): the piece's
/// [`Shape`] scaled, or 0 while the chamber vents.
#[derive(Debug, Clone, Copy)]
enum Cmd<T> {
    Const(T),
    Ramp {
        at: f64,
        value: T,
        rate: T,
    },
    Sine {
        amplitude: T,
        omega: f64,
        phase: f64,
    },
}

/// The chambers' torques u⁺, u⁻ (N·m) under the valve command, integrated exactly: the lag
/// τ·u̇ = c − u is linear and on each piece c is a constant, a ramp a + b·(t − s₀) or a sinusoid
/// A·sin θ, θ = ωt + φ, all of which it solves in closed form. Over a piece of length s, with
/// e = e^(−s/τ):
/// - constant: u ends at c + (u₀ − c)·e, its integral is c·s + (u₀ − c)·τ·(1 − e);
/// - ramp: u = c(t) − bτ + (u₀ − a + bτ)·e^(−(t−s₀)/τ), integral a·s + b·s²/2 − bτ·s +
///   (u₀ − a + bτ)·τ·(1 − e);
/// - sinusoid: the periodic solution u_p = A·(sin θ − ωτ·cos θ)/(1 + ω²τ²) plus
///   (u₀ − u_p(s₀))·e^(−(t−s₀)/τ); u_p integrates to
///   A·[(cos θ₀ − cos θ₁)/ω − τ·(sin θ₁ − sin θ₀)]/(1 + ω²τ²).
///
/// A step sees the mean torque over its span, switches inside it included, so nothing depends
/// on where a switch falls against the step grid and the speeds are smooth in the frequency
/// and phase lag. Over [`Dual`] the same closed forms give the torques' derivatives in ΔS, l2,
/// τ_a and τ_vent.
///
/// [`Dual`]: crate::numeric::dual::Dual
pub(super) struct Actuators<T = f64> {
    pub(super) h: f64,
    /// Interval ends: the valve switches, then the duration; and the current interval.
    pub(super) bounds: Vec<f64>,
    pub(super) piece: usize,
    /// Commands, lag time constants and inflating? of the + and − chambers.
    cmd: [Vec<Cmd<T>>; 2],
    pub(super) tau: [Vec<T>; 2],
    pub(super) inflating: [Vec<bool>; 2],
    pub(super) u: [Vec<T>; 2],
    /// e^(−h/τ) and τ·(1 − e^(−h/τ)) for τ_a and τ_vent: a whole step within one interval.
    pub(super) full: [(T, T); 2],
    drive: Drive,
    pub(super) scale: T,
    pub(super) tau_a: T,
    pub(super) tau_vent: T,
}

impl<T: Real> Actuators<T> {
    pub(super) fn new(
        p: &Phys<T>,
        nseg: usize,
        drive: &Drive,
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
            cmd: [vec![Cmd::Const(z); nseg], vec![Cmd::Const(z); nseg]],
            tau: [vec![p.tau_vent; nseg], vec![p.tau_vent; nseg]],
            inflating: [vec![false; nseg], vec![false; nseg]],
            u: [vec![z; nseg], vec![z; nseg]],
            full: [full(p.tau_a), full(p.tau_vent)],
            drive: drive.clone(),
            scale: p.ds * p.l2,
            tau_a: p.tau_a,
            tau_vent: p.tau_vent,
        };
        a.set_command(0.0);
        a
    }

    /// The command of the current interval, read at its midpoint so round-off at a switch time
    /// cannot pick the wrong side.
    pub(super) fn set_command(&mut self, start: f64) {
        let mid = 0.5 * (start + self.bounds[self.piece]);
        let z = T::cst(0.0);
        for k in 0..self.cmd[0].len() {
            let shape = self.drive.shape(k, mid);
            let p = shape.at(mid);
            for (side, sign) in [(0, 1.0), (1, -1.0)] {
                let on = sign * p > 0.0;
                self.cmd[side][k] = match shape {
                    _ if !on => Cmd::Const(z),
                    Shape::Const(c) => Cmd::Const(self.scale * (sign * c)),
                    Shape::Ramp { at, value, rate } => Cmd::Ramp {
                        at,
                        value: self.scale * (sign * value),
                        rate: self.scale * (sign * rate),
                    },
                    Shape::Sine {
                        amplitude,
                        omega,
                        phase,
                    } => Cmd::Sine {
                        amplitude: self.scale * (sign * amplitude),
                        omega,
                        phase,
                    },
                };
                self.inflating[side][k] = on;
                self.tau[side][k] = if on { self.tau_a } else { self.tau_vent };
            }
        }
    }

    /// Advances over [t0, t0 + h] and writes each segment's mean net torque u⁺ − u⁻ there.
    pub(super) fn advance(&mut self, t0: f64, mean: &mut [T]) {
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
                    let (tau, u0) = (self.tau[side][k], self.u[side][k]);
                    let (span, e, int_factor) = if whole {
                        let (e, f) = self.full[usize::from(!self.inflating[side][k])];
                        (self.h, e, f)
                    } else {
                        let e = (T::cst(-(stop - s0)) / tau).exp();
                        (stop - s0, e, tau * (T::cst(1.0) - e))
                    };
                    let (integral, u1) = lag(self.cmd[side][k], tau, u0, s0, span, e, int_factor);
                    *mk += integral * sign;
                    self.u[side][k] = u1;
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

/// The lag's integral over [s0, s0 + span] and its end value from `u0` under `cmd`, given
/// e = e^(−span/τ) and f = τ·(1 − e) (the closed forms of [`Actuators`]).
#[inline(always)]
fn lag<T: Real>(cmd: Cmd<T>, tau: T, u0: T, s0: f64, span: f64, e: T, f: T) -> (T, T) {
    match cmd {
        Cmd::Const(c) => (c * span + (u0 - c) * f, c + (u0 - c) * e),
        Cmd::Ramp { at, value, rate } => {
            let a = value + rate * (s0 - at);
            let w0 = u0 - a + rate * tau;
            let integral = a * span + rate * (0.5 * span * span) - rate * tau * span + w0 * f;
            (integral, a + rate * span - rate * tau + w0 * e)
        }
        Cmd::Sine {
            amplitude,
            omega,
            phase,
        } => {
            let wt = tau * omega;
            let k = amplitude / (wt * wt + 1.0);
            let (th0, th1) = (omega * s0 + phase, omega * (s0 + span) + phase);
            let (sin0, cos0) = th0.sin_cos();
            let (sin1, cos1) = th1.sin_cos();
            let up0 = k * (T::cst(sin0) - wt * cos0);
            let up1 = k * (T::cst(sin1) - wt * cos1);
            let int_p = k * (T::cst((cos0 - cos1) / omega) - tau * (sin1 - sin0));
            let w0 = u0 - up0;
            (int_p + w0 * f, up1 + w0 * e)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::kinematics::Phys;
    use super::super::tests::default_snake;
    use super::super::{Snake, PSI};
    use super::*;
    use crate::robots::snake::model::Drive;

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
                &g.into(),
                h,
                Drive::from(g).switch_times(4, duration).unwrap(),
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

    /// τ·u̇ = c(t) − u by classical Runge–Kutta with `n` steps over `span` from `u0`: the
    /// lag's end value and integral, an independent check of the closed forms.
    fn rk4(c: impl Fn(f64) -> f64, tau: f64, u0: f64, s0: f64, span: f64, n: usize) -> (f64, f64) {
        let f = |t: f64, y: [f64; 2]| [(c(t) - y[0]) / tau, y[0]];
        let h = span / n as f64;
        let mut y = [u0, 0.0];
        for i in 0..n {
            let t = s0 + i as f64 * h;
            let add = |y: [f64; 2], k: [f64; 2], a: f64| [y[0] + a * k[0], y[1] + a * k[1]];
            let k1 = f(t, y);
            let k2 = f(t + h / 2.0, add(y, k1, h / 2.0));
            let k3 = f(t + h / 2.0, add(y, k2, h / 2.0));
            let k4 = f(t + h, add(y, k3, h));
            for j in 0..2 {
                y[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
        }
        (y[1], y[0])
    }

    #[test]
    fn closed_forms_match_a_numerical_solution() {
        let (tau, u0, s0, span) = (0.7, 0.3, 1.2, 0.9);
        let e = (-span / tau).exp();
        let f = tau * (1.0 - e);
        type Input = Box<dyn Fn(f64) -> f64>;
        let cases: [(Cmd<f64>, Input); 3] = [
            (Cmd::Const(1.5), Box::new(|_| 1.5)),
            (
                Cmd::Ramp {
                    at: 1.0,
                    value: 2.0,
                    rate: -1.3,
                },
                Box::new(|t| 2.0 - 1.3 * (t - 1.0)),
            ),
            (
                Cmd::Sine {
                    amplitude: 2.5,
                    omega: 4.0,
                    phase: 0.4,
                },
                Box::new(|t| 2.5 * (4.0 * t + 0.4).sin()),
            ),
        ];
        for (cmd, c) in cases {
            let (integral, end) = lag(cmd, tau, u0, s0, span, e, f);
            let (ri, re) = rk4(c, tau, u0, s0, span, 2000);
            assert!((integral - ri).abs() < 1e-11, "{cmd:?}: {integral} vs {ri}");
            assert!((end - re).abs() < 1e-11, "{cmd:?}: {end} vs {re}");
        }
    }
}
