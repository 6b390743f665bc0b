//! The one-DOF pneumatic crawler: two directional feet joined by a lagged, compliant actuator,
//! quasi-static.
//!
//! # Physics (SI inside; the schema's display units in brackets)
//!
//! - **Command.** A square wave of pressure `p` [kPa] at frequency `f` [Hz], on for the first
//!   `duty` of each period `T = 1/f`. It commands a free extension `u = gain·p` [mm/kPa] while
//!   on and `0` while off.
//! - **Actuator lag.** The free extension `e` follows the command through a first-order lag,
//!   `de/dt = (u − e)/tau` [s]: the chamber fills and vents through tubing and a valve.
//! - **Compliance.** The actuator is a spring of axial stiffness `k` [N/m] about its free length
//!   `rest_span + e` [mm]: with its length (foot to foot) `rest_span + L`, it pushes the feet apart
//!   with `F = k·(e − L)`. A pull test with no pressure measures `k` and `rest_span`.
//! - **Feet.** Each foot carries half the body's weight, `N = mass·g/2` [g], and has directional
//!   friction (bristles or scales, as on most pneumatic crawlers): it slides forward under a
//!   Coulomb force `mu·N` (`mu_front`, `mu_hind`) and never backward. So the front foot slides
//!   when `F > F_f = mu_front·N` (extension), the hind foot when `−F > F_h = mu_hind·N`
//!   (contraction), and both stick in between.
//! - **Quasi-static.** The feet and body are massless against these forces (valid well below the
//!   body's natural frequency `√(k/mass)/2π`; [`Crawler::natural_frequency`]), so the force
//!   balance holds at every instant: `−F_h ≤ k·(e − L) ≤ F_f`, i.e. `L` is the *play* (backlash)
//!   operator of `e` with band `[e − F_f/k, e + F_h/k]`. Every increase of `L` moves the front
//!   foot forward by as much, every decrease moves the hind foot forward.
//!
//! # Closed form ([`Crawler::steady_stride`])
//! In the periodic state `e` rises and falls monotonically between `e_lo` and `e_hi`, with
//! `a_on = exp(−duty·T/tau)`, `a_off = exp(−(1 − duty)·T/tau)`:
//! `Δe = e_hi − e_lo = u·(1 − a_on)(1 − a_off)/(1 − a_on·a_off)` (`u·tanh(T/4tau)` at duty ½).
//! The play operator loses `(F_f + F_h)/k` of it, so the stride per cycle is
//! `s = max(0, Δe − (F_f + F_h)/k)`, each foot moves `s` a cycle and the mean speed is `s·f`.
//!
//! [`Crawler::simulate`] instead steps `e` in time (exactly over each step, the command being
//! constant between switches) and applies the force balance at every step; the tests check the
//! two against each other. Why by hand: it is a dozen lines of exact arithmetic, and the value
//! of the example is that a lab can read its whole model in one file.

use sorofit::error::{Error, Result};
use sorofit::params::{spec, ParamSet, ParamSpec};

/// Standard gravity (m/s²).
const G: f64 = 9.80665;

/// The crawler's parameters.
pub const SCHEMA: &[ParamSpec] = &[
    spec(
        "k",
        "N/m",
        1.0,
        300.0,
        1.0,
        1e5,
        "axial stiffness of the actuator",
    ),
    spec(
        "rest_span",
        "mm",
        1e-3,
        60.0,
        5.0,
        500.0,
        "foot-to-foot length at zero pressure and force",
    ),
    spec(
        "gain",
        "mm/kPa",
        1e-6,
        0.25,
        1e-4,
        10.0,
        "free extension per unit pressure",
    ),
    spec(
        "tau",
        "s",
        1.0,
        0.25,
        1e-3,
        10.0,
        "time constant of the actuator's lag",
    ),
    spec(
        "mu_front",
        "–",
        1.0,
        0.3,
        0.0,
        3.0,
        "forward sliding friction coefficient of the front foot",
    ),
    spec(
        "mu_hind",
        "–",
        1.0,
        0.4,
        0.0,
        3.0,
        "forward sliding friction coefficient of the hind foot",
    ),
    spec(
        "mass",
        "g",
        1e-3,
        100.0,
        0.1,
        1e5,
        "body mass, carried half by each foot",
    ),
];

/// A crawler's parameters, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crawler {
    /// Actuator stiffness (N/m).
    pub k: f64,
    /// Rest span (m).
    pub rest_span: f64,
    /// Free extension per pressure (m/Pa).
    pub gain: f64,
    /// Lag time constant (s).
    pub tau: f64,
    /// Front foot's forward friction coefficient.
    pub mu_front: f64,
    /// Hind foot's forward friction coefficient.
    pub mu_hind: f64,
    /// Body mass (kg).
    pub mass: f64,
}

/// A square-wave pressure command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// Pressure while on (Pa).
    pub pressure: f64,
    /// Frequency (Hz).
    pub frequency: f64,
    /// Fraction of each period the pressure is on.
    pub duty: f64,
}

impl Drive {
    /// A checked drive.
    ///
    /// # Errors
    /// [`Error::Invalid`] for a negative pressure, a frequency ≤ 0 or a duty outside (0, 1).
    pub fn new(pressure: f64, frequency: f64, duty: f64) -> Result<Drive> {
        if !(pressure >= 0.0 && pressure.is_finite()) {
            return Err(Error::Invalid(format!(
                "pressure {pressure} Pa: expected ≥ 0"
            )));
        }
        if !(frequency > 0.0 && frequency.is_finite()) {
            return Err(Error::Invalid(format!(
                "frequency {frequency} Hz: expected > 0"
            )));
        }
        if !(duty > 0.0 && duty < 1.0) {
            return Err(Error::Invalid(format!(
                "duty {duty}: expected 0 < duty < 1"
            )));
        }
        Ok(Drive {
            pressure,
            frequency,
            duty,
        })
    }
}

/// A simulated run, sampled at the output interval.
#[derive(Debug, Clone, Default)]
pub struct Run {
    /// Times (s).
    pub t: Vec<f64>,
    /// Front foot position (m).
    pub x_front: Vec<f64>,
    /// Hind foot position (m).
    pub x_hind: Vec<f64>,
    /// Commanded pressure (Pa).
    pub pressure: Vec<f64>,
    /// Mean speed of the front foot over the last whole cycle (m/s), or over the run when it is
    /// shorter than a cycle.
    pub mean_speed: f64,
}

impl Crawler {
    /// Reads the parameters from `p`.
    ///
    /// # Errors
    /// [`Error::Invalid`] when a parameter is missing or not physical (k, tau or mass ≤ 0).
    pub fn from_params(p: &ParamSet) -> Result<Crawler> {
        let c = Crawler {
            k: p.get("k")?,
            rest_span: p.get("rest_span")?,
            gain: p.get("gain")?,
            tau: p.get("tau")?,
            mu_front: p.get("mu_front")?,
            mu_hind: p.get("mu_hind")?,
            mass: p.get("mass")?,
        };
        if !(c.k > 0.0 && c.tau > 0.0 && c.mass > 0.0) {
            return Err(Error::Invalid(format!(
                "crawler: k, tau and mass must be > 0 (got {}, {}, {})",
                c.k, c.tau, c.mass
            )));
        }
        Ok(c)
    }

    /// The forces (N) that slide the front and the hind foot forward.
    pub fn slip_forces(&self) -> (f64, f64) {
        let n = 0.5 * self.mass * G;
        (self.mu_front * n, self.mu_hind * n)
    }

    /// The extension (m) the feet's friction takes out of every cycle: `(F_f + F_h)/k`.
    pub fn friction_loss(&self) -> f64 {
        let (ff, fh) = self.slip_forces();
        (ff + fh) / self.k
    }

    /// The body's natural frequency √(k/mass)/2π (Hz), above a fraction of which the
    /// quasi-static model no longer holds.
    pub fn natural_frequency(&self) -> f64 {
        (self.k / self.mass).sqrt() / std::f64::consts::TAU
    }

    /// The peak-to-peak free extension (m) in the periodic state (closed form).
    pub fn free_stroke(&self, d: &Drive) -> f64 {
        let period = 1.0 / d.frequency;
        let a_on = (-d.duty * period / self.tau).exp();
        let a_off = (-(1.0 - d.duty) * period / self.tau).exp();
        self.gain * d.pressure * (1.0 - a_on) * (1.0 - a_off) / (1.0 - a_on * a_off)
    }

    /// The stride per cycle (m) in the periodic state (closed form, module doc).
    pub fn steady_stride(&self, d: &Drive) -> f64 {
        (self.free_stroke(d) - self.friction_loss()).max(0.0)
    }

    /// The mean speed (m/s) in the periodic state (closed form).
    pub fn steady_speed(&self, d: &Drive) -> f64 {
        self.steady_stride(d) * d.frequency
    }

    /// Steps the crawler from rest (both feet at 0, actuator at rest) for `duration` seconds,
    /// sampled every `dt`. Each step is at most `dt` and a fiftieth of `tau`, and ends at every
    /// switch of the command, so the lag is integrated exactly and the force balance applied
    /// at least fifty times per time constant.
    ///
    /// # Errors
    /// [`Error::Invalid`] for a duration or `dt` that is not positive.
    pub fn simulate(&self, d: &Drive, duration: f64, dt: f64) -> Result<Run> {
        let period = 1.0 / d.frequency;
        let on = |t: f64| (t / period).fract() < d.duty;
        let mut run = self.stepped(
            duration,
            dt,
            period,
            |t| if on(t) { d.pressure } else { 0.0 },
            |t| {
                // The end of this period's on or off part. Nudged, so that a time a rounding
                // below a period's end counts in the next one.
                let cycle = ((t + 1e-9 * period) / period).floor();
                let on_end = (cycle + d.duty) * period;
                if t < on_end - 1e-12 * period {
                    on_end
                } else {
                    (cycle + 1.0) * period
                }
            },
        )?;
        // Mean speed over the last whole cycle, read at the samples nearest its ends.
        let t_end = *run.t.last().unwrap_or(&0.0);
        let t_start = if t_end >= period {
            ((t_end / period).floor() - 1.0) * period
        } else {
            0.0
        };
        let at = |tt: f64| {
            run.t
                .iter()
                .enumerate()
                .min_by(|a, b| (a.1 - tt).abs().total_cmp(&(b.1 - tt).abs()))
                .map_or(0, |(i, _)| i)
        };
        let (i0, i1) = (at(t_start), at(t_start + period.min(t_end)));
        run.mean_speed = if run.t[i1] > run.t[i0] {
            (run.x_front[i1] - run.x_front[i0]) / (run.t[i1] - run.t[i0])
        } else {
            0.0
        };
        Ok(run)
    }

    /// Simulates `duration` seconds from rest under gauge pressures `p` (Pa) held from each time
    /// `t` (s, increasing from 0) to the next, sampled every `dt`; the mean speed is the front
    /// foot's advance over the run.
    ///
    /// # Errors
    /// [`Error::Invalid`] for a non-positive duration or step.
    pub fn simulate_held(&self, t: &[f64], p: &[f64], duration: f64, dt: f64) -> Result<Run> {
        let row = |at: f64| t.partition_point(|&ti| ti <= at).saturating_sub(1);
        let mut run = self.stepped(
            duration,
            dt,
            duration,
            |at| p.get(row(at)).copied().unwrap_or(0.0),
            |at| t.get(row(at) + 1).copied().unwrap_or(f64::INFINITY),
        )?;
        run.mean_speed = run.x_front.last().copied().unwrap_or(0.0) / duration;
        Ok(run)
    }

    /// The time-stepping under the pressure `command(t)` (Pa), constant up to `next_switch(t)`:
    /// `e` is stepped exactly over each step, never across a switch, and the force balance is
    /// applied after every step. `scale` (s) sets the round-off tolerance of times.
    fn stepped(
        &self,
        duration: f64,
        dt: f64,
        scale: f64,
        command: impl Fn(f64) -> f64,
        next_switch: impl Fn(f64) -> f64,
    ) -> Result<Run> {
        if !(duration > 0.0 && dt > 0.0 && duration.is_finite()) {
            return Err(Error::Invalid(format!(
                "duration {duration} s, dt {dt} s: expected both > 0"
            )));
        }
        let (ff, fh) = self.slip_forces();
        let h_max = dt.min(self.tau / 50.0);
        let mut run = Run::default();
        let (mut t, mut e, mut l, mut xf, mut xh) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let mut next_sample = 0.0;
        let mut k_sample = 0usize;
        loop {
            if t >= next_sample - 1e-12 * scale {
                run.t.push(next_sample);
                run.x_front.push(xf);
                run.x_hind.push(xh);
                run.pressure.push(command(t));
                k_sample += 1;
                next_sample = k_sample as f64 * dt;
            }
            if t >= duration - 1e-12 * scale {
                break;
            }
            let t_next = (t + h_max)
                .min(next_switch(t))
                .min(next_sample)
                .min(duration);
            let u = self.gain * command(0.5 * (t + t_next));
            e = u + (e - u) * (-(t_next - t) / self.tau).exp();
            // Force balance: −F_h ≤ k(e − L) ≤ F_f.
            let l_new = l.clamp(e - ff / self.k, e + fh / self.k);
            if l_new > l {
                xf += l_new - l;
            } else {
                xh += l - l_new;
            }
            l = l_new;
            t = t_next;
        }
        Ok(run)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn defaults() -> Crawler {
        Crawler::from_params(&ParamSet::from_schema("crawler", SCHEMA).unwrap()).unwrap()
    }

    #[test]
    fn time_stepping_reaches_the_closed_form_stride() {
        let c = defaults();
        for (p, f, duty) in [
            (60e3, 2.0, 0.5),
            (40e3, 0.5, 0.5),
            (50e3, 3.0, 0.3),
            (60e3, 1.0, 0.7),
        ] {
            let d = Drive::new(p, f, duty).unwrap();
            // Forty cycles from rest: the lag's transient has decayed by e^(−40/(f·tau)).
            let run = c.simulate(&d, 40.0 / f, 1.0 / (f * 100.0)).unwrap();
            let want = c.steady_speed(&d);
            assert!(want > 1e-3, "{want}");
            assert!(
                (run.mean_speed - want).abs() < 1e-9 * want,
                "{p} Pa {f} Hz duty {duty}: stepped {} against closed form {want}",
                run.mean_speed
            );
            // Over a whole cycle both feet move one stride.
            let n = run.t.len() - 1;
            let m = n - 100;
            let (sf, sh) = (
                run.x_front[n] - run.x_front[m],
                run.x_hind[n] - run.x_hind[m],
            );
            assert!((sf - sh).abs() < 1e-9, "{sf} vs {sh}");
        }
    }

    #[test]
    fn held_pressures_of_the_square_wave_are_the_square_wave() {
        // A valve log that writes out the 2-Hz square wave (switch times exact in binary) gives
        // the parametric drive's trajectory.
        let c = defaults();
        let d = Drive::new(60e3, 2.0, 0.5).unwrap();
        let t: Vec<f64> = (0..20).map(|i| i as f64 * 0.25).collect();
        let p: Vec<f64> = (0..20)
            .map(|i| if i % 2 == 0 { 60e3 } else { 0.0 })
            .collect();
        let (a, b) = (
            c.simulate(&d, 5.0, 0.01).unwrap(),
            c.simulate_held(&t, &p, 5.0, 0.01).unwrap(),
        );
        assert_eq!(a.t.len(), b.t.len());
        for i in 0..a.t.len() {
            assert!((a.x_front[i] - b.x_front[i]).abs() < 1e-12, "{i}");
            assert!((a.x_hind[i] - b.x_hind[i]).abs() < 1e-12, "{i}");
        }
        assert!(b.mean_speed > 0.0 && b.x_front[b.t.len() - 1] > 1e-3);
    }

    #[test]
    fn duty_one_half_is_the_tanh_law() {
        let c = defaults();
        let d = Drive::new(50e3, 1.5, 0.5).unwrap();
        let want = c.gain * 50e3 * (1.0 / (4.0 * 1.5 * c.tau)).tanh();
        assert!((c.free_stroke(&d) - want).abs() < 1e-15);
    }

    #[test]
    fn too_much_friction_stops_it() {
        let mut c = defaults();
        c.mu_front = 3.0;
        c.mu_hind = 3.0;
        c.k = 20.0;
        let d = Drive::new(10e3, 2.0, 0.5).unwrap();
        assert_eq!(c.steady_speed(&d), 0.0);
        let run = c.simulate(&d, 10.0, 0.01).unwrap();
        assert!(run.mean_speed.abs() < 1e-15, "{}", run.mean_speed);
    }

    #[test]
    fn bad_drives_are_refused() {
        assert!(Drive::new(-1.0, 1.0, 0.5).is_err());
        assert!(Drive::new(1.0, 0.0, 0.5).is_err());
        assert!(Drive::new(1.0, 1.0, 1.0).is_err());
    }
}
