//! A sampled run of the inchworm from rest.

use super::engine::Engine;
use super::segment::Segment;
use super::steady::window;
use super::{Drive, Inchworm, VoltageSchedule};
use crate::error::{Error, Result};

/// A sampled trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Sample times (s), `k·sample_dt`.
    pub t: Vec<f64>,
    /// Front-foot position (m).
    pub x_front: Vec<f64>,
    /// Hind-foot position (m).
    pub x_hind: Vec<f64>,
    /// Drive voltage at each sample (V).
    pub voltage: Vec<f64>,
    /// Mean speed (m/s): the steady-speed window when the run covers it, else the hind-foot
    /// displacement over the whole run divided by its duration.
    pub mean_speed: f64,
    /// Number of contact events (stick, slip) in the run; voltage switches are not counted.
    pub events: usize,
}

impl Inchworm {
    /// Simulates `duration` seconds from rest (both feet stuck, `xH = 0`, span `rest_span`),
    /// sampled every `sample_dt`.
    ///
    /// # Errors
    /// [`Error::Invalid`] for a non-physical model or drive, a non-positive `duration` or
    /// `sample_dt`, or more than 1e8 samples; [`Error::Integration`] when the contacts chatter
    /// beyond the event budget.
    pub fn simulate(&self, drive: &Drive, duration: f64, sample_dt: f64) -> Result<Run> {
        self.check()?;
        drive.check()?;
        let period = drive.period();
        let mut starts = vec![0.0];
        let mut run = self.sampled(duration, sample_dt, drive.frequency, |eng, sampler| {
            let mut n = 0u64;
            while eng.st.t < duration {
                let on_end = ((n as f64 + drive.duty) * period).min(duration);
                let off_end = ((n + 1) as f64 * period).min(duration);
                eng.advance(on_end, drive.voltage, on_end >= duration, sampler)?;
                if eng.st.t < duration {
                    eng.advance(off_end, 0.0, off_end >= duration, sampler)?;
                }
                n += 1;
                if off_end == (n as f64) * period {
                    starts.push(eng.st.xh);
                }
            }
            Ok(())
        })?;
        let (skip, end) = window(drive);
        let whole = starts.len() - 1;
        if whole > skip {
            let end = end.min(whole);
            run.mean_speed = (starts[end] - starts[skip]) / ((end - skip) as f64 * period);
        }
        Ok(run)
    }

    /// Simulates `duration` seconds from rest under a voltage `schedule`, sampled every
    /// `sample_dt`; the mean speed is the hind foot's displacement over the run.
    ///
    /// # Errors
    /// As [`Inchworm::simulate`].
    pub fn simulate_schedule(
        &self,
        schedule: &VoltageSchedule,
        duration: f64,
        sample_dt: f64,
    ) -> Result<Run> {
        self.check()?;
        // The event budget scales with how often the drive changes, at least once a second.
        let rate = (schedule.t.len() as f64 / duration.max(1e-9)).max(1.0);
        self.sampled(duration, sample_dt, rate, |eng, sampler| {
            for (i, (&t, &v)) in schedule.t.iter().zip(&schedule.voltage).enumerate() {
                let until = schedule
                    .t
                    .get(i + 1)
                    .map_or(duration, |&next| next.min(duration));
                if t >= duration {
                    break;
                }
                eng.advance(until, v, until >= duration, sampler)?;
            }
            Ok(())
        })
    }

    /// The sampled run of `drive_run`, which advances the engine under the drive to `duration`
    /// (handing each segment to the sampler); the mean speed is the hind foot's displacement
    /// over the duration.
    fn sampled(
        &self,
        duration: f64,
        sample_dt: f64,
        frequency: f64,
        drive_run: impl FnOnce(&mut Engine, &mut dyn FnMut(&Segment, f64, f64, bool)) -> Result<()>,
    ) -> Result<Run> {
        if !(duration.is_finite() && duration > 0.0) {
            return Err(Error::Invalid(format!(
                "duration must be finite and > 0 s, got {duration}"
            )));
        }
        if !(sample_dt.is_finite() && sample_dt > 0.0) || duration / sample_dt > 1e8 {
            return Err(Error::Invalid(format!(
                "sample_dt must be > 0 s and give at most 1e8 samples over {duration} s, got {sample_dt}"
            )));
        }
        // The small slack keeps a sample at `duration` when it is a whole number of steps.
        let n_samples = (duration / sample_dt * (1.0 + 1e-12)).floor() as usize + 1;
        let mut run = Run {
            t: Vec::with_capacity(n_samples),
            x_front: Vec::with_capacity(n_samples),
            x_hind: Vec::with_capacity(n_samples),
            voltage: Vec::with_capacity(n_samples),
            mean_speed: 0.0,
            events: 0,
        };
        let mut next = 0usize;
        let mut sampler = |seg: &Segment, t0: f64, t1: f64, last: bool| {
            while next < n_samples {
                let t = next as f64 * sample_dt;
                if t >= t1 && !last {
                    break;
                }
                let s = seg.at((t - t0).max(0.0));
                run.t.push(t);
                run.x_front.push(s.xh + self.rest_span + s.u);
                run.x_hind.push(s.xh);
                run.voltage.push(seg.voltage);
                next += 1;
            }
        };
        let mut eng = Engine::new(self, frequency);
        drive_run(&mut eng, &mut sampler)?;
        run.events = eng.events;
        run.mean_speed = eng.st.xh / duration;
        Ok(run)
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::model;
    use super::*;

    #[test]
    fn first_stop_is_the_analytic_half_period() {
        // From rest at 9 kV the front slides alone (P_H stays below its limit); it stops after
        // half a damped period, π/ω_d, overshooting the anchor u* = (F − f_F)/k by e^{−απ/ω_d}.
        let m = model();
        let run = m
            .simulate(&Drive::new(9e3, 1.0, 0.5).unwrap(), 0.2, 1e-3)
            .unwrap();
        let force = m.beta * 81e6;
        let ustar = (force - m.friction / 3.0) / m.k;
        let alpha = m.body_damping / (2.0 * m.m_front);
        let wd = (m.k / m.m_front - alpha * alpha).sqrt();
        let t_stop = std::f64::consts::PI / wd;
        let u_stop = ustar * (1.0 + (-alpha * t_stop).exp());
        assert!(m.k * u_stop - force < m.mu_static * 2.0 * m.friction / 3.0);
        let i = ((t_stop / 1e-3).ceil() as usize) + 1;
        for j in i..150 {
            let span = run.x_front[j] - run.x_hind[j];
            assert!((span - m.rest_span - u_stop).abs() < 1e-12, "{j}");
            assert_eq!(run.x_hind[j], 0.0);
        }
        // Still moving just before the stop.
        let j = (t_stop / 1e-3).floor() as usize - 1;
        assert!(run.x_front[j + 1] - run.x_front[j] > 1e-7);
    }

    #[test]
    fn a_schedule_of_the_square_wave_is_the_square_wave() {
        // The held voltages of a 16-Hz square wave, switch times as the drive computes them,
        // give the drive's run to the bit; the mean speed is then the whole run's.
        let m = model();
        let d = Drive::new(9e3, 16.0, 0.3).unwrap();
        let period = d.period();
        let mut sch = VoltageSchedule {
            t: Vec::new(),
            voltage: Vec::new(),
        };
        for n in 0..32 {
            sch.t
                .extend([n as f64 * period, (n as f64 + d.duty) * period]);
            sch.voltage.extend([9e3, 0.0]);
        }
        let (a, b) = (
            m.simulate(&d, 2.0, 1e-3).unwrap(),
            m.simulate_schedule(&sch, 2.0, 1e-3).unwrap(),
        );
        assert_eq!(
            (&a.x_front, &a.x_hind, &a.voltage),
            (&b.x_front, &b.x_hind, &b.voltage)
        );
        assert_eq!(a.events, b.events);
        assert!(a.events > 10 && b.mean_speed > 0.0);
        assert_eq!(b.mean_speed, b.x_hind[b.x_hind.len() - 1] / 2.0);
    }

    #[test]
    fn span_settles_to_static_force_over_k_at_low_frequency() {
        let m = Inchworm {
            friction: 0.001,
            ..model()
        };
        let d = Drive::new(9e3, 1.0, 0.5).unwrap();
        let run = m.simulate(&d, 3.0, 1e-3).unwrap();
        let static_u = m.beta * 81e6 / m.k;
        // Stuck feet hold the span anywhere in the static-friction band around F/k.
        let band = m.mu_static * m.friction / m.k;
        for period in 0..3 {
            for ms in [400, 450, 499] {
                let i = period * 1000 + ms;
                assert_eq!(run.voltage[i], 9e3);
                let span = run.x_front[i] - run.x_hind[i];
                assert!((span - m.rest_span - static_u).abs() <= band, "{i}: {span}");
            }
            // And relaxes to the rest span (within the band) when the voltage is off.
            let i = period * 1000 + 990;
            assert_eq!(run.voltage[i], 0.0);
            assert!((run.x_front[i] - run.x_hind[i] - m.rest_span).abs() <= band);
        }
        assert!(band < 0.01 * static_u);
    }

    #[test]
    fn stuck_feet_never_move() {
        let m = Inchworm {
            friction: 1.0,
            ..model()
        };
        let run = m
            .simulate(&Drive::new(9e3, 16.0, 0.5).unwrap(), 2.0, 1e-3)
            .unwrap();
        assert_eq!(run.events, 0);
        assert!(run.x_hind.iter().all(|x| *x == 0.0));
        assert!(run.x_front.iter().all(|x| *x == m.rest_span));
        assert_eq!(run.mean_speed, 0.0);
    }

    #[test]
    fn run_mean_speed_matches_steady_speed() {
        let m = model();
        let d = Drive::new(9e3, 16.0, 0.5).unwrap();
        let run = m.simulate(&d, 10.0, 1e-3).unwrap();
        assert_eq!(run.t.len(), 10_001);
        assert!((run.t[10_000] - 10.0).abs() < 1e-12);
        let v = m.steady_speed(&d).unwrap();
        assert!(
            (run.mean_speed - v).abs() < 1e-9 * v,
            "{} {v}",
            run.mean_speed
        );
        // Hooked feet never move backward.
        assert!(run.x_hind.windows(2).all(|w| w[1] >= w[0]));
        let worst = run
            .x_front
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(0.0, f64::min);
        // xF = xH + rest_span + u is rounded at the metre scale (ulp 2e-16 m).
        assert!(worst >= -1e-15, "front moved back by {worst}");
    }
}
