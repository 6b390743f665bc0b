//! What drives the snake's valves: a parametric gait (square or sine wave) or a command
//! schedule from the lab's log.
//!
//! Both are read piece by piece: the run is cut where any segment's command changes form (a
//! valve switch, a schedule row, a ramp or sine crossing zero), and on each piece every
//! segment's signed pressure is a constant, a linear ramp or a sinusoid. Those are the inputs
//! whose first-order lag has a closed form, so the actuators (`actuators`) stay exact whatever
//! drives them.

use std::f64::consts::PI;
use std::sync::Arc;

use super::MAX_SAMPLES;
use crate::data::{Channel, Commands, Interpolation};
use crate::error::{Error, Result};
use crate::units::Dimension;

/// The waveform of a parametric gait.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Wave {
    /// P_k(t) = P0·sign(sin(2π·f·t + k·Δφ)): on/off valves (the paper's gait).
    #[default]
    Square,
    /// P_k(t) = P0·sin(2π·f·t + k·Δφ): proportional valves driven by a sinusoidal duty cycle.
    Sine,
}

impl Wave {
    /// The wave's name as the CLI and problem files write it.
    pub fn name(self) -> &'static str {
        match self {
            Wave::Square => "square",
            Wave::Sine => "sine",
        }
    }

    /// The wave named `s`.
    ///
    /// # Errors
    /// [`Error::Invalid`] for another name.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "square" => Ok(Wave::Square),
            "sine" => Ok(Wave::Sine),
            other => Err(Error::Invalid(format!(
                "unknown wave `{other}`: expected `square` or `sine`"
            ))),
        }
    }
}

/// A serpentine gait: segment k's pressure is P0·w(2π·frequency·t + k·phase_lag), w the wave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gait {
    /// Valve pressure amplitude P0 (Pa).
    pub pressure: f64,
    /// Undulation frequency f (Hz).
    pub frequency: f64,
    /// Phase lag Δφ between neighbouring segments (rad).
    pub phase_lag: f64,
    /// The waveform.
    pub wave: Wave,
}

impl Gait {
    /// A checked square-wave gait.
    ///
    /// # Errors
    /// [`Error::Invalid`] unless 0 ≤ pressure, 0 < frequency and 0 ≤ phase_lag ≤ π, all finite.
    pub fn new(pressure: f64, frequency: f64, phase_lag: f64) -> Result<Self> {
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
        if !(0.0..=PI).contains(&phase_lag) {
            return Err(Error::Invalid(format!(
                "gait: phase lag must lie in [0, π] rad (got {phase_lag})"
            )));
        }
        Ok(Gait {
            pressure,
            frequency,
            phase_lag,
            wave: Wave::Square,
        })
    }

    /// The same gait with waveform `wave`.
    pub fn with_wave(self, wave: Wave) -> Self {
        Gait { wave, ..self }
    }

    /// The phase of segment `k` at time `t` (rad).
    fn phase(&self, k: usize, t: f64) -> f64 {
        2.0 * PI * self.frequency * t + k as f64 * self.phase_lag
    }

    /// The commanded pressure of segment `k` at time `t` (Pa, signed: + bends one way).
    pub fn command(&self, k: usize, t: f64) -> f64 {
        let s = self.phase(k, t).sin();
        match self.wave {
            Wave::Sine => self.pressure * s,
            Wave::Square if s > 0.0 => self.pressure,
            Wave::Square if s < 0.0 => -self.pressure,
            Wave::Square => 0.0,
        }
    }

    /// The zeros of every segment's wave in (0, duration) (valve switches of the square wave,
    /// hand-overs between the chambers of the sine), sorted, without duplicates.
    fn switch_times(&self, n_seg: usize, duration: f64) -> Result<Vec<f64>> {
        let omega = 2.0 * PI * self.frequency;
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
            let j0 = (shift / PI).floor() as i64;
            let j1 = ((omega * duration + shift) / PI).ceil() as i64;
            for j in j0..=j1 {
                let t = (j as f64 * PI - shift) / omega;
                if t > 0.0 && t < duration {
                    out.push(t);
                }
            }
        }
        Ok(sorted(out))
    }
}

/// `times` sorted, with those within round-off of each other merged.
fn sorted(mut times: Vec<f64>) -> Vec<f64> {
    times.sort_by(f64::total_cmp);
    times.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * b.abs().max(1.0));
    times
}

/// A command schedule for the segments: channel k drives segment k (tail first).
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    commands: Commands,
    /// The channels in segment order.
    segments: Vec<Channel>,
}

impl Schedule {
    /// The schedule of `commands` for a snake of `n_links` links: columns `p1` … `p{N−1}`
    /// (pressure; `p1` drives the tail segment), held or ramped linearly.
    ///
    /// # Errors
    /// As [`Commands::require`].
    pub fn new(commands: &Commands, n_links: usize) -> Result<Self> {
        let wanted: Vec<(String, Dimension)> = (1..n_links)
            .map(|k| (format!("p{k}"), Dimension::Pressure))
            .collect();
        let both = [Interpolation::Hold, Interpolation::Linear];
        let segments = commands
            .require(&format!("snake ({n_links} links)"), &wanted, &both, "")?
            .into_iter()
            .cloned()
            .collect();
        Ok(Schedule {
            commands: commands.clone(),
            segments,
        })
    }

    /// The time of the schedule's last row (s).
    pub fn end(&self) -> f64 {
        self.commands.end()
    }

    /// The commanded pressure of segment `k` at time `t` (Pa, signed).
    pub fn command(&self, k: usize, t: f64) -> f64 {
        self.commands.at(&self.segments[k], t).0
    }
}

/// What drives the valves.
#[derive(Debug, Clone, PartialEq)]
pub enum Drive {
    /// A parametric gait.
    Gait(Gait),
    /// A command schedule.
    Schedule(Arc<Schedule>),
}

impl From<Gait> for Drive {
    fn from(g: Gait) -> Self {
        Drive::Gait(g)
    }
}

impl From<&Gait> for Drive {
    fn from(g: &Gait) -> Self {
        Drive::Gait(*g)
    }
}

impl From<&Drive> for Drive {
    fn from(d: &Drive) -> Self {
        d.clone()
    }
}

impl From<Schedule> for Drive {
    fn from(s: Schedule) -> Self {
        Drive::Schedule(Arc::new(s))
    }
}

/// A segment's signed pressure on one piece of the run (Pa).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Shape {
    /// Constant.
    Const(f64),
    /// `value + rate·(t − at)`.
    Ramp { at: f64, value: f64, rate: f64 },
    /// `amplitude·sin(omega·t + phase)`.
    Sine {
        amplitude: f64,
        omega: f64,
        phase: f64,
    },
}

impl Shape {
    /// The value at time `t`.
    pub(super) fn at(&self, t: f64) -> f64 {
        match *self {
            Shape::Const(c) => c,
            Shape::Ramp { at, value, rate } => value + rate * (t - at),
            Shape::Sine {
                amplitude,
                omega,
                phase,
            } => amplitude * (omega * t + phase).sin(),
        }
    }
}

impl Drive {
    /// The command of segment `k` at time `t` (Pa, signed).
    pub fn command(&self, k: usize, t: f64) -> f64 {
        match self {
            Drive::Gait(g) => g.command(k, t),
            Drive::Schedule(s) => s.command(k, t),
        }
    }

    /// The times in (0, duration) where some segment's command changes form, sorted, without
    /// duplicates: the pieces between them each have one [`Shape`] per segment, and no
    /// segment's command changes sign inside one.
    ///
    /// # Errors
    /// [`Error::Invalid`] for too many switches, or a schedule for another number of segments.
    pub(super) fn switch_times(&self, n_seg: usize, duration: f64) -> Result<Vec<f64>> {
        match self {
            Drive::Gait(g) => g.switch_times(n_seg, duration),
            Drive::Schedule(s) => {
                // The schedule was checked against a number of links; a snake of another
                // length would leave segments without commands.
                if s.segments.len() != n_seg {
                    return Err(Error::Invalid(format!(
                        "schedule {}: {} command columns for a snake of {} segments",
                        s.commands.path.display(),
                        s.segments.len(),
                        n_seg
                    )));
                }
                let mut out = Vec::new();
                for c in &s.segments {
                    out.extend(s.commands.breaks(c, duration));
                    if out.len() > MAX_SAMPLES {
                        return Err(Error::Invalid(format!(
                            "schedule {}: more than {MAX_SAMPLES} command changes",
                            s.commands.path.display()
                        )));
                    }
                }
                Ok(sorted(out))
            }
        }
    }

    /// Segment `k`'s command on the piece holding time `mid` (read inside the piece, so
    /// round-off at a switch time cannot pick the wrong side).
    pub(super) fn shape(&self, k: usize, mid: f64) -> Shape {
        match self {
            Drive::Gait(g) if g.wave == Wave::Sine => Shape::Sine {
                amplitude: g.pressure,
                omega: 2.0 * PI * g.frequency,
                phase: g.phase(k, 0.0),
            },
            Drive::Gait(g) => Shape::Const(g.command(k, mid)),
            Drive::Schedule(s) => match s.commands.at(&s.segments[k], mid) {
                (value, 0.0) => Shape::Const(value),
                (value, rate) => Shape::Ramp {
                    at: mid,
                    value,
                    rate,
                },
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let sine = g.with_wave(Wave::Sine);
        assert!((sine.command(0, 1.0) - 1.0).abs() < 1e-15);
        assert!((sine.command(1, 0.5) - (0.75 * PI).sin()).abs() < 1e-15);
        assert_eq!(Drive::from(sine).switch_times(2, 4.0).unwrap(), t);
        assert_eq!(Wave::parse("sine").unwrap(), Wave::Sine);
        assert!(Wave::parse("triangle").is_err());
    }
}
