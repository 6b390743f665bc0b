//! The contact fit's objective `F(θ) = Σ_k d_k(θ)`: the measured CoM tracks and how each is
//! simulated (slope, cycles, frame interval, the prepared deformation tables), the box
//! coordinates of the free parameters, and the aligned, normalised Fréchet distance of each
//! track (the parent module's docs say how the paths are aligned and why).
//!
//! Hand-written because no crate compares a penalty-contact simulation with a measured path.

use rayon::prelude::*;

use super::{DATA_KEYS, FITTABLE, SHIFT_RANGE};
use crate::data::{Data, Kind};
use crate::error::{Error, Result};
use crate::experiment::{DataSpec, Experiment};
use crate::fit::{load_datasets, SigmaSource};
use crate::metrics::{noise_sigma, normalised_frechet, Normalise, Point};
use crate::params::ParamSet;
use crate::robots::rolling::model::dynamics::Contact;
use crate::robots::rolling::model::schedule::Schedule;
use crate::robots::rolling::model::simulate::{
    contact, max_cycles, Prepared, Setup, Trajectory, TABLE_DT,
};
use crate::robots::rolling::model::Rolling;

/// One measured CoM track and how to simulate it.
#[derive(Debug, Clone)]
pub struct Track {
    /// The dataset's spec.
    pub spec: DataSpec,
    /// Ground slope (rad).
    pub slope: f64,
    /// Schedule cycles simulated.
    pub cycles: usize,
    /// Sample times (s).
    pub t: Vec<f64>,
    /// Measured CoM path (mm).
    pub path: Vec<Point>,
    /// Tracker noise σ (mm).
    pub sigma: f64,
    /// Where σ came from.
    pub sigma_source: SigmaSource,
    /// Frame interval the simulation samples at (s): the median of the measured one.
    pub dt: f64,
    /// The normalisation: the measured path's bounding-box diagonal (mm).
    pub scale: f64,
    /// SHA-256 of the file.
    pub sha256: String,
    /// `synthetic (seed N)` when the file says it is synthetic.
    pub synthetic: Option<String>,
}

/// A free parameter in the optimiser's coordinates.
#[derive(Debug, Clone, Copy)]
pub struct Axis {
    /// Parameter name.
    pub name: &'static str,
    /// Lower bound (SI).
    pub lo: f64,
    /// Upper bound (SI).
    pub hi: f64,
    /// Logarithmic coordinate.
    pub log: bool,
}

impl Axis {
    /// The SI value at coordinate `u ∈ [0, 1]` (clamped).
    pub fn value(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        let v = if self.log {
            (self.lo.ln() + u * (self.hi.ln() - self.lo.ln())).exp()
        } else {
            self.lo + u * (self.hi - self.lo)
        };
        // exp(ln lo) can round below lo.
        v.clamp(self.lo, self.hi)
    }
    /// The coordinate of SI value `v`.
    pub fn coord(&self, v: f64) -> f64 {
        let u = if self.log {
            (v.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        };
        u.clamp(0.0, 1.0)
    }
}

/// One track compared with the model at some parameters.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// Normalised Fréchet distance (fraction of the measured bounding-box diagonal).
    pub distance: f64,
    /// x offset added to the simulated path (mm), first-sample alignment included.
    pub shift: f64,
    /// The simulated path as compared (mm, shifted).
    pub path: Vec<Point>,
    /// The simulation.
    pub trajectory: Trajectory,
}

/// The contact-fit objective: the tracks, the prepared deformation tables and the free axes.
pub struct ContactObjective {
    /// The tracks, in experiment order.
    pub tracks: Vec<Track>,
    /// The free parameters.
    pub axes: Vec<Axis>,
    base: ParamSet,
    schedule: Schedule,
    prepared: Vec<(usize, Prepared)>,
    rebuild_table: bool,
    /// What the loader noticed in the track files (repeated rows), for the fit's warnings.
    pub(super) load_warnings: Vec<String>,
}

/// The `slope`, `cycles` of one track spec, checked.
fn track_settings(
    exp: &Experiment,
    spec: &DataSpec,
    duration: f64,
    period: f64,
) -> Result<(f64, usize)> {
    spec.check_keys(&exp.path, &DATA_KEYS)?;
    let key = |k: &str| format!("data[{}].{k}", spec.index);
    let cfg = |k: &str, message: String| Error::Config {
        path: exp.path.clone(),
        key: key(k),
        message,
    };
    let slope = spec.get("slope").unwrap_or(0.0);
    if !(slope.is_finite() && slope.abs() < 60.0) {
        return Err(cfg(
            "slope",
            format!("{slope}: expected degrees in (−60, 60)"),
        ));
    }
    // The rolling stage holds the whole run's shapes in memory: the limit is the simulator's.
    let most = max_cycles(&Schedule::paper(), TABLE_DT);
    let cycles = match spec.get("cycles") {
        Some(c) if (1.0..=most as f64).contains(&c) && c.fract() == 0.0 => c as usize,
        Some(c) => {
            return Err(cfg(
                "cycles",
                format!("{c}: expected an integer from 1 to {most} (the shapes of more cycles do not fit in memory)"),
            ))
        }
        None => ((duration / period).round() as usize).max(1),
    };
    if cycles > most {
        return Err(cfg(
            "path",
            format!(
                "the track lasts {cycles} schedule cycles; at most {most} can be simulated (the \
                 shapes of more do not fit in memory): cut the track or give `cycles`"
            ),
        ));
    }
    Ok((slope.to_radians(), cycles))
}

/// Golden-section minimum of a unimodal-ish `f` on `[a, b]` with `iters` steps: (x, f(x)).
fn golden(
    f: &dyn Fn(f64) -> Result<f64>,
    mut a: f64,
    mut b: f64,
    iters: usize,
) -> Result<(f64, f64)> {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
    let (mut fc, mut fd) = (f(c)?, f(d)?);
    for _ in 0..iters {
        if fc < fd {
            (b, d, fd) = (d, c, fc);
            c = b - r * (b - a);
            fc = f(c)?;
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + r * (b - a);
            fd = f(d)?;
        }
    }
    Ok(if fc < fd { (c, fc) } else { (d, fd) })
}

/// Diagonal of the axis-aligned bounding box of `path` (its unit): the normalisation.
pub fn diagonal(path: &[Point]) -> f64 {
    let (lo, hi) = path.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    );
    (hi[0] - lo[0]).hypot(hi[1] - lo[1])
}

/// Discrete Fréchet distance (mm, not normalised) between `sim` (mm) and `measured` (mm), the
/// simulated x aligned by the first samples and the remaining offset profiled over ±10 mm:
/// (distance, total shift added to `sim`'s x).
///
/// # Errors
/// The errors of [`normalised_frechet`] (empty or non-finite paths).
pub fn aligned_distance(sim: &[Point], measured: &[Point]) -> Result<(f64, f64)> {
    let x0 = measured.first().map_or(0.0, |p| p[0]) - sim.first().map_or(0.0, |p| p[0]);
    let at = |s: f64| -> Result<f64> {
        let moved: Vec<Point> = sim.iter().map(|p| [p[0] + x0 + s, p[1]]).collect();
        normalised_frechet(&moved, measured, Normalise::None, None)
    };
    let d0 = at(0.0)?;
    let (s, d) = golden(&at, -SHIFT_RANGE, SHIFT_RANGE, 30)?;
    Ok(if d < d0 { (d, x0 + s) } else { (d0, x0) })
}

impl ContactObjective {
    /// Loads the CoM tracks of `exp`, checks the free parameters and prepares the deformation
    /// tables at the experiment's initial shape parameters.
    ///
    /// # Errors
    /// Loader errors; [`Error::Config`] for a free parameter the contact fit cannot vary, a free
    /// parameter with an infinite bound, a bad `slope` or `cycles`, or a track too short;
    /// model errors of [`Prepared::new`].
    pub fn new(exp: &Experiment) -> Result<Self> {
        let sets = load_datasets(exp, &[Kind::ComTrack])?;
        let cfg = |key: String, message: String| Error::Config {
            path: exp.path.clone(),
            key,
            message,
        };
        let schedule = Schedule::paper();
        let period = schedule.duration();
        let mut tracks = Vec::new();
        for (ds, spec) in sets.iter().zip(&exp.data) {
            let Data::ComTrack(ct) = &ds.data else {
                return Err(cfg(
                    format!("data[{}].kind", spec.index),
                    "expected a com-track".into(),
                ));
            };
            let [tr] = ct.trials.as_slice() else {
                return Err(cfg(
                    format!("data[{}].path", spec.index),
                    format!(
                        "{} trials in one file; the contact fit takes one track per [[data]] entry",
                        ct.trials.len()
                    ),
                ));
            };
            if tr.t.len() < 10 {
                return Err(cfg(
                    format!("data[{}].path", spec.index),
                    format!("{} samples: a track needs at least 10", tr.t.len()),
                ));
            }
            // The contact fit drives every track with the paper's schedule, so logged commands
            // would be ignored: refused, since the fit would then not be of the motion filmed.
            if let Some(c) = &tr.commands {
                return Err(cfg(
                    format!("data[{}].path", spec.index),
                    format!(
                        "the track logs commands ({}), but the contact fit drives every track \
                         with the paper's schedule and would ignore them; remove the columns \
                         if the robot ran the paper's schedule",
                        c.channels
                            .iter()
                            .map(|ch| ch.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
            let duration = tr.t[tr.t.len() - 1] - tr.t[0];
            let (slope, cycles) = track_settings(exp, spec, duration, period)?;
            let mut steps: Vec<f64> = tr.t.windows(2).map(|w| w[1] - w[0]).collect();
            steps.sort_by(f64::total_cmp);
            let (sigma, sigma_source) = match spec.sigma {
                Some(s) => (s * 1e3, SigmaSource::Given),
                None => (noise_sigma(&tr.x, &tr.y) * 1e3, SigmaSource::Estimated),
            };
            let path: Vec<Point> =
                tr.x.iter()
                    .zip(&tr.y)
                    .map(|(x, y)| [x * 1e3, y * 1e3])
                    .collect();
            let scale = diagonal(&path);
            if !(scale.is_finite() && scale > 0.0) {
                return Err(cfg(
                    format!("data[{}].path", spec.index),
                    format!("the track's bounding-box diagonal is {scale} mm: nothing to compare"),
                ));
            }
            tracks.push(Track {
                spec: spec.clone(),
                slope,
                cycles,
                t: tr.t.iter().map(|t| t - tr.t[0]).collect(),
                path,
                scale,
                sha256: ds.sha256.clone(),
                synthetic: ds.synthetic.clone(),
                sigma,
                sigma_source,
                dt: steps[steps.len() / 2],
            });
        }
        let mut axes = Vec::new();
        for name in exp.params.free_names() {
            if !FITTABLE.contains(&name) {
                return Err(cfg(
                    format!("params.{name}"),
                    format!(
                        "the contact fit of CoM tracks varies only {}; fix `{name}` (a bare \
                         number), or fit the free-bending law from free-bending data",
                        FITTABLE.join(", ")
                    ),
                ));
            }
            let p = exp.params.param(name)?;
            if !(p.min.is_finite() && p.max.is_finite() && p.max > p.min) {
                return Err(cfg(
                    format!("params.{name}"),
                    "the contact fit searches a box: give finite min < max".into(),
                ));
            }
            axes.push(Axis {
                name,
                lo: p.min,
                hi: p.max,
                log: p.min > 0.0 && p.max / p.min >= 10.0,
            });
        }
        if axes.is_empty() {
            return Err(cfg(
                "params".into(),
                "no parameter is free: give at least one as a table (`mu = { value = 0.5 }`)"
                    .into(),
            ));
        }
        if !exp.priors.is_empty() {
            return Err(cfg(
                "params".into(),
                "priors are not supported by the contact fit".into(),
            ));
        }
        let rebuild_table = axes.iter().any(|a| a.name == "k_out");
        let model = Rolling::from_params(&exp.params)?;
        let mut counts: Vec<usize> = tracks.iter().map(|t| t.cycles).collect();
        counts.sort_unstable();
        counts.dedup();
        let prepared = if rebuild_table {
            Vec::new()
        } else {
            counts
                .par_iter()
                .map(|&c| Prepared::new(&model, &schedule, c).map(|p| (c, p)))
                .collect::<Result<Vec<_>>>()?
        };
        Ok(ContactObjective {
            tracks,
            axes,
            base: exp.params.clone(),
            schedule,
            prepared,
            rebuild_table,
            load_warnings: sets
                .iter()
                .flat_map(|d| d.warnings.iter().cloned())
                .collect(),
        })
    }

    /// Duration of one schedule cycle (s).
    pub fn period(&self) -> f64 {
        self.schedule.duration()
    }

    /// The parameters at optimiser coordinates `u`.
    ///
    /// # Errors
    /// [`Error::Invalid`] when a value falls outside its bounds (it cannot, after clamping).
    pub fn params_at(&self, u: &[f64]) -> Result<ParamSet> {
        let mut p = self.base.clone();
        for (a, &ui) in self.axes.iter().zip(u) {
            p.set(a.name, a.value(ui))?;
        }
        Ok(p)
    }

    /// The coordinates of the free parameters of `p`.
    ///
    /// # Errors
    /// [`Error::UnknownParam`] (not for a set of model `rolling`).
    pub fn coords(&self, p: &ParamSet) -> Result<Vec<f64>> {
        self.axes
            .iter()
            .map(|a| Ok(a.coord(p.get(a.name)?)))
            .collect()
    }

    /// Simulates track `k` at parameters `p`.
    ///
    /// # Errors
    /// Model and integration errors.
    pub fn simulate(&self, p: &ParamSet, k: usize) -> Result<Trajectory> {
        let track = self
            .tracks
            .get(k)
            .ok_or_else(|| Error::Invalid(format!("no track {k}")))?;
        let model = Rolling::from_params(p)?;
        let law: Contact = contact(&model);
        let setup = Setup {
            slope: track.slope,
            sample_dt: track.dt,
            ..Setup::default()
        };
        if self.rebuild_table {
            return Prepared::new(&model, &self.schedule, track.cycles)?.run(&law, &setup);
        }
        let prep = self
            .prepared
            .iter()
            .find(|(c, _)| *c == track.cycles)
            .map(|(_, p)| p)
            .ok_or_else(|| Error::Invalid(format!("no table for {} cycles", track.cycles)))?;
        prep.run(&law, &setup)
    }

    /// Every track compared with the model at `p`.
    ///
    /// # Errors
    /// Model, integration and metric errors.
    pub fn compare(&self, p: &ParamSet) -> Result<Vec<Comparison>> {
        (0..self.tracks.len())
            .into_par_iter()
            .map(|k| {
                let trajectory = self.simulate(p, k)?;
                let sim: Vec<Point> = trajectory
                    .x
                    .iter()
                    .zip(&trajectory.y)
                    .map(|(x, y)| [x * 1e3, y * 1e3])
                    .collect();
                let track = &self.tracks[k];
                let (raw, shift) = aligned_distance(&sim, &track.path)?;
                let distance = raw / track.scale;
                Ok(Comparison {
                    distance,
                    shift,
                    path: sim.iter().map(|q| [q[0] + shift, q[1]]).collect(),
                    trajectory,
                })
            })
            .collect()
    }

    /// `F(p)`: the sum over tracks of the normalised Fréchet distances.
    ///
    /// # Errors
    /// As [`ContactObjective::compare`].
    pub fn cost(&self, p: &ParamSet) -> Result<f64> {
        Ok(self.compare(p)?.iter().map(|c| c.distance).sum())
    }
}

/// The objective at box coordinates `u` as Nelder–Mead sees it: a failure (an error or a
/// non-finite cost) is an error that names the point, for the fit's warning.
pub(super) fn cost_at(objective: &ContactObjective, u: &[f64]) -> Result<f64> {
    let failed = |what: String| {
        let at: Vec<String> = objective
            .axes
            .iter()
            .zip(u)
            .map(|(a, v)| format!("{} = {:.3e}", a.name, a.value(*v)))
            .collect();
        Error::Invalid(format!("{what} (at {})", at.join(", ")))
    };
    match objective.params_at(u).and_then(|p| objective.cost(&p)) {
        Ok(c) if c.is_finite() => Ok(c),
        Ok(c) => Err(failed(format!("objective {c}"))),
        Err(e) => Err(failed(e.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    use std::fmt::Write as _;
    use std::path::Path;

    /// Writes a one-cycle level track of `p` (x shifted by `dx` mm) and an experiment for it.
    fn experiment(dir: &Path, p: &ParamSet, dx: f64, extra: &str, params: &str) -> Experiment {
        let model = Rolling::from_params(p).unwrap();
        let prep = Prepared::new(&model, &Schedule::paper(), 1).unwrap();
        let run = prep
            .run(
                &contact(&model),
                &Setup {
                    sample_dt: 1.0 / 30.0,
                    ..Setup::default()
                },
            )
            .unwrap();
        let mut csv = String::from("t [s],x [mm],y [mm]\n");
        for i in 0..run.t.len() {
            let _ = writeln!(
                csv,
                "{},{},{}",
                run.t[i],
                run.x[i] * 1e3 + dx,
                run.y[i] * 1e3
            );
        }
        std::fs::write(dir.join("track.csv"), csv).unwrap();
        let toml = format!(
            "name = \"t\"\nmodel = \"rolling\"\n[[data]]\nkind = \"com-track\"\npath = \
             \"track.csv\"\n{extra}\n[params]\n{params}\n"
        );
        std::fs::write(dir.join("e.toml"), toml).unwrap();
        Experiment::read(&dir.join("e.toml"), &crate::robots::registry().catalogue()).unwrap()
    }

    #[test]
    fn zero_at_the_truth_without_noise_and_large_for_low_friction() {
        let d = tempfile::tempdir().unwrap();
        let truth = crate::robots::registry().defaults("rolling").unwrap();
        // The measured track starts 37 mm along: the first-sample alignment absorbs it.
        let exp = experiment(
            d.path(),
            &truth,
            37.0,
            "slope = 0",
            "mu = { value = 0.5, min = 0.2, max = 1.2 }",
        );
        let obj = ContactObjective::new(&exp).unwrap();
        assert_eq!(obj.tracks[0].cycles, 1);
        // Not bit-exact: the fit samples at the track's median frame interval, which differs
        // from 1/30 s in the last digits, so the integrator's steps differ (≈ 0.1 µm here).
        let c0 = obj.cost(&truth).unwrap();
        assert!(c0 < 1e-5, "{c0}");
        // μ = 0.2 shortens the level stride by ≈ 13 mm (`sorofit simulate rolling --set mu=0.2`:
        // 90.1 against 102.8 mm); the track's box is ≈ 120 × 30 mm, so the normalised distance is
        // several per cent.
        let mut low = truth.clone();
        low.set("mu", 0.2).unwrap();
        let c = obj.cost(&low).unwrap();
        assert!(c > 0.05 && c < 0.2, "{c}");
    }

    #[test]
    fn unknown_keys_and_unfittable_parameters_are_named() {
        let d = tempfile::tempdir().unwrap();
        let truth = crate::robots::registry().defaults("rolling").unwrap();
        let exp = experiment(d.path(), &truth, 0.0, "slop = 8", "mu = { value = 0.5 }");
        let e = ContactObjective::new(&exp).err().unwrap().to_string();
        assert!(e.contains("data[0].slop"), "{e}");
        let exp = experiment(
            d.path(),
            &truth,
            0.0,
            "cycles = 1.5",
            "mu = { value = 0.5 }",
        );
        let e = ContactObjective::new(&exp).err().unwrap().to_string();
        assert!(e.contains("data[0].cycles"), "{e}");
        let exp = experiment(
            d.path(),
            &truth,
            0.0,
            "",
            "c1 = { value = 3.0, min = 1, max = 5 }",
        );
        let e = ContactObjective::new(&exp).err().unwrap().to_string();
        assert!(e.contains("params.c1"), "{e}");
    }

    #[test]
    fn the_profiled_shift_beats_a_displaced_first_sample() {
        // A V-shaped path and its copy 3 mm along x, except that the copy's first sample is
        // where the original's is: first-sample alignment alone leaves a 3 mm gap.
        let sim: Vec<Point> = (0..=40)
            .map(|i| {
                let x = f64::from(i) * 2.5;
                [x, (x - 50.0).abs() * 0.4]
            })
            .collect();
        let mut measured: Vec<Point> = sim.iter().map(|p| [p[0] + 3.0, p[1]]).collect();
        measured[0] = sim[0];
        let (d, shift) = aligned_distance(&sim, &measured).unwrap();
        // Shifting by ≈ 1.5 mm splits the 3 mm between the first pair and the rest.
        assert!((shift - 1.5).abs() < 0.05, "{shift}");
        assert!((d - 1.5).abs() < 0.05, "{d}");
    }

    #[test]
    fn noise_estimate_of_white_noise_on_a_smooth_track() {
        let mut rng = StdRng::seed_from_u64(4);
        let n = Normal::new(0.0, 1e-3).unwrap();
        let t: Vec<f64> = (0..2000).map(|i| f64::from(i) / 30.0).collect();
        let x: Vec<f64> = t.iter().map(|t| 0.02 * t + n.sample(&mut rng)).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|t| 0.05 + 0.01 * t.sin() + n.sample(&mut rng))
            .collect();
        let s = noise_sigma(&x, &y);
        assert!((s - 1e-3).abs() < 0.08e-3, "{s}");
    }

    #[test]
    fn axes_map_the_bounds_and_back() {
        let a = Axis {
            name: "cn",
            lo: 1e-4,
            hi: 1e-1,
            log: true,
        };
        assert!((a.value(0.0) - 1e-4).abs() < 1e-17);
        assert!((a.value(1.0) - 1e-1).abs() < 1e-15);
        assert!((a.value(1.0 / 3.0) - 1e-3).abs() < 1e-14);
        assert!((a.coord(1e-2) - 2.0 / 3.0).abs() < 1e-12);
        assert!((a.value(-0.5) - 1e-4).abs() < 1e-17);
        let b = Axis {
            name: "mu",
            lo: 0.2,
            hi: 1.2,
            log: false,
        };
        assert!((b.value(0.3) - 0.5).abs() < 1e-15);
    }

    #[test]
    fn golden_section_finds_a_parabola_minimum() {
        let (x, f) = golden(&|x| Ok((x - 0.3).powi(2) + 1.0), -2.0, 2.0, 40).unwrap();
        assert!((x - 0.3).abs() < 1e-6 && (f - 1.0).abs() < 1e-10);
    }
}
