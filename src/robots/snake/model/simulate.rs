//! A run of the time-stepping from rest, sampled on the scheme's own path.

use super::actuators::Actuators;
use super::gait::Drive;
use super::kinematics::{Kinematics, Phys};
use super::sensitivity::{Tangents, Trace};
use super::step::Stepper;
use super::{Snake, SnakeRun, StepStats, MAX_SAMPLES, MAX_STEPS};
use crate::error::{Error, Result};
use crate::numeric::dual::Dual;

impl Snake {
    /// Simulates `duration` seconds from rest, sampling every `sample_dt` seconds (and at the
    /// end). Between steps the body moves as the scheme moves it: with the step's initial
    /// velocity for its first half and its final velocity for the second.
    ///
    /// # Errors
    /// [`Error::Invalid`] for a non-positive duration or sample interval, more than
    /// [`MAX_SAMPLES`] samples or more than [`MAX_STEPS`] steps; [`Error::Integration`] when a
    /// step fails (a singular mass matrix, a non-finite state).
    pub fn simulate(
        &self,
        drive: impl Into<Drive>,
        duration: f64,
        sample_dt: f64,
    ) -> Result<SnakeRun> {
        self.run(&drive.into(), duration, sample_dt, None)
    }

    /// The time-stepping loop of [`Snake::simulate`], with the sensitivities of the `tangent`
    /// parameters (seeded in `Phys<Dual>`) traced alongside when given.
    pub(super) fn run(
        &self,
        drive: &Drive,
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
        let switches = drive.switch_times(n - 1, duration)?;
        let mut tangent =
            tangent.map(|(p, tr)| (Tangents::new(p, &switches, self, drive, h, duration), tr));
        let mut act = Actuators::new(&Phys::of(self), n - 1, drive, h, switches, duration);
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
    pub fn mean_speed(&self, drive: impl Into<Drive>, duration: f64) -> Result<f64> {
        self.simulate(drive, duration, duration)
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

#[cfg(test)]
mod tests {
    use super::super::tests::{default_snake, speed, HEADLINE, REFERENCE};
    use super::super::PSI;
    use super::*;
    use crate::params::ParamSet;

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
                    .simulate(sd.gait(psi * PSI, *f).unwrap(), 12.0, 12.0)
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
            .simulate(s.gait(4.5 * PSI, 0.25).unwrap(), 2.0, 0.1)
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
            .simulate(s.gait(4.5 * PSI, 0.25).unwrap(), 2.0, 0.0123)
            .unwrap();
        let last = odd.x.len() - 1;
        assert!((odd.x[last] - run.x[20]).abs() < 1e-15 && odd.t[last] == 2.0);
        let long = s
            .simulate(s.gait(4.5 * PSI, 0.25).unwrap(), 12.0, 12.0)
            .unwrap();
        assert!(
            long.x[1] - long.x[0] > 0.2,
            "headward: {}",
            long.x[1] - long.x[0]
        );
    }

    /// A schedule of `values(t)` (Pa per segment) at `rows` times, as read from a file.
    fn schedule(
        how: crate::data::Interpolation,
        rows: &[f64],
        values: impl Fn(usize, f64) -> f64,
    ) -> super::super::Schedule {
        use crate::data::{Channel, Commands};
        use crate::units::Dimension;
        let commands = Commands {
            path: "test.csv".into(),
            interpolation: how,
            directive_line: 1,
            header_line: 2,
            t: rows.to_vec(),
            lines: (3..3 + rows.len()).collect(),
            channels: (0..4)
                .map(|k| Channel {
                    name: format!("p{}", k + 1),
                    dimension: Dimension::Pressure,
                    unit: "Pa".into(),
                    field: k + 2,
                    values: rows.iter().map(|&t| values(k, t)).collect(),
                })
                .collect(),
        };
        super::super::Schedule::new(&commands, 5).unwrap()
    }

    #[test]
    fn sine_gait_is_the_limit_of_a_finely_sampled_linear_schedule() {
        // The sinusoid's closed form against ramps between samples of it: the tracks agree to
        // the ramps' interpolation error, which falls fourfold when the sampling doubles.
        let s = default_snake();
        let g = s
            .gait(4.5 * PSI, 0.25)
            .unwrap()
            .with_wave(super::super::Wave::Sine);
        let exact = s.simulate(g, 12.0, 0.1).unwrap();
        let gap = |per_s: f64| {
            let rows: Vec<f64> = (0..=(12.0 * per_s) as usize)
                .map(|i| i as f64 / per_s)
                .collect();
            let sch = schedule(crate::data::Interpolation::Linear, &rows, |k, t| {
                g.command(k, t)
            });
            let run = s.simulate(Drive::from(sch), 12.0, 0.1).unwrap();
            run.x
                .iter()
                .zip(&run.y)
                .zip(exact.x.iter().zip(&exact.y))
                .map(|((x, y), (ex, ey))| (x - ex).hypot(y - ey))
                .fold(0.0, f64::max)
        };
        let (coarse, fine) = (gap(10.0), gap(20.0));
        assert!(fine < 2e-4 && fine < coarse / 3.5, "{coarse} m, {fine} m");
        // The sine moves the snake, and otherwise than the square wave.
        let square = s
            .simulate(s.gait(4.5 * PSI, 0.25).unwrap(), 12.0, 0.1)
            .unwrap();
        assert!(exact.mean_speed > 0.005 && exact.mean_speed < 0.8 * square.mean_speed);
    }

    #[test]
    fn a_hold_schedule_of_the_square_wave_is_the_square_wave() {
        let s = default_snake();
        let g = s.gait(4.5 * PSI, 0.25).unwrap();
        let mut rows = vec![0.0];
        rows.extend(Drive::from(g).switch_times(4, 12.0).unwrap());
        let mids: Vec<f64> = rows
            .iter()
            .zip(rows.iter().skip(1).chain([&12.0]))
            .map(|(a, b)| 0.5 * (a + b))
            .collect();
        let sch = schedule(crate::data::Interpolation::Hold, &rows, |k, t| {
            let i = rows.iter().position(|&r| r == t).unwrap();
            g.command(k, mids[i])
        });
        let a = s.simulate(g, 12.0, 0.05).unwrap();
        let b = s.simulate(Drive::from(sch.clone()), 12.0, 0.05).unwrap();
        assert_eq!(a.x, b.x);
        assert_eq!(a.y, b.y);
        // A snake of another length is refused, not left with segments lacking commands.
        let mut p = ParamSet::from_schema("snake", super::super::SCHEMA).unwrap();
        p.set("n_links", 6.0).unwrap();
        let six = Snake::from_params(&p).unwrap();
        assert!(six.simulate(Drive::from(sch), 1.0, 0.05).is_err());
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
        let base = s.simulate(g, 12.0, 12.0).unwrap();
        let gap = |l1: f64| {
            let r = Snake { l1, ..s.clone() }.simulate(g, 12.0, 12.0).unwrap();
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
}
