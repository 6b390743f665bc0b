//! The serpentine square-wave gait and the chambers' exact first-order lags under it.

use super::kinematics::Phys;
use super::MAX_SAMPLES;
use crate::error::{Error, Result};
use crate::numeric::dual::Real;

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
    pub(super) fn switch_times(&self, n_seg: usize, duration: f64) -> Result<Vec<f64>> {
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

/// The chambers' torques u⁺, u⁻ (N·m) under the valve command, integrated exactly: the lag
/// τ·u̇ = c − u is linear and c is constant between switches, so over a piece of length s
/// u ends at c + (u₀ − c)·e^(−s/τ) and its integral is c·s + (u₀ − c)·τ·(1 − e^(−s/τ)). A step
/// sees the mean torque over its span, switches inside it included, so nothing depends on where
/// a switch falls against the step grid and the speeds are smooth in the frequency and phase lag.
/// Over [`Dual`] the same closed form gives the torques' derivatives in ΔS, l2, τ_a and τ_vent.
///
/// [`Dual`]: crate::numeric::dual::Dual
pub(super) struct Actuators<T = f64> {
    pub(super) h: f64,
    /// Interval ends: the valve switches, then the duration; and the current interval.
    pub(super) bounds: Vec<f64>,
    pub(super) piece: usize,
    /// Commanded torques ΔS·l2·P, lag time constants and inflating? of the + and − chambers.
    pub(super) cmd: [Vec<T>; 2],
    pub(super) tau: [Vec<T>; 2],
    pub(super) inflating: [Vec<bool>; 2],
    pub(super) u: [Vec<T>; 2],
    /// e^(−h/τ) and τ·(1 − e^(−h/τ)) for τ_a and τ_vent: a whole step within one interval.
    pub(super) full: [(T, T); 2],
    pub(super) gait: Gait,
    pub(super) scale: T,
    pub(super) tau_a: T,
    pub(super) tau_vent: T,
}

impl<T: Real> Actuators<T> {
    pub(super) fn new(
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
    pub(super) fn set_command(&mut self, start: f64) {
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

#[cfg(test)]
mod tests {
    use super::super::kinematics::Phys;
    use super::super::tests::default_snake;
    use super::super::{Snake, PSI};
    use super::*;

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
}
