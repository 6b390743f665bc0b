//! The rolling robot's contact law from centre-of-mass tracks: μ, cn, ct (optionally kn,
//! k_out) by the sum of normalised discrete Fréchet distances between measured and simulated CoM
//! paths, several tracks (level and slopes, each with its own slope) in one fit.
//!
//! # Objective
//! `F(θ) = Σ_k d_k(θ)`, where `d_k` is [`normalised_frechet`] between track k's measured path
//! and the path [`Prepared::run`] simulates from rest on the track's slope, divided by the
//! measured path's bounding-box diagonal ([`Normalise::Diagonal`], the default of
//! docs/models.md §3; the paper does not say). Paths are compared in mm, simulated at the track's
//! own frame interval.
//!
//! - **Origin.** The simulation starts with its CoM at x = 0; the measured x may start anywhere.
//!   The simulated path is shifted by the measured first sample's x, then the remaining offset
//!   δ ∈ [−10, 10] mm is profiled out by golden-section search on `d_k` (the better of δ = 0 and
//!   the search's result is kept, so a noise-free track at the truth gives exactly 0). The height
//!   y is not shifted: a calibrated camera knows the ground line.
//! - **Slope and cycles per track.** `slope = 8` (degrees, uphill in the rolling direction) in the
//!   track's `[[data]]` table; `cycles = N`, default the track's duration over the schedule's
//!   period, rounded. The schedule is the paper's (Fig. 9). One deformation table per cycle count
//!   serves every evaluation (the table depends only on the shape parameters); a free `k_out`
//!   re-solves it per evaluation (≈ 2 s each), which is supported but not cheap.
//!
//! # Optimiser
//! Nelder–Mead ([`crate::numeric::nelder_mead`]) on box-normalised coordinates `u ∈ [0, 1]ⁿ`,
//! logarithmic in a parameter whose bounds are positive and span a factor ≥ 10 (cn, ct, kn),
//! linear otherwise; a step outside the box is clamped and charged its distance. Derivative-free because `F` is a min–max
//! (it has kinks wherever the maximising pair of the coupling changes) and bounded because the
//! contact law is unphysical outside. Starts: the experiment's initial values plus `starts − 1`
//! Latin-hypercube points of the box (seeded by the experiment's seed), run in parallel with
//! rayon; `[fit] max_evals` caps the Nelder–Mead iterations *per start*. An evaluation that fails
//! (the rolling stage does not integrate) costs [`FAILED_COST`] and is counted.
//!
//! # What the fit can vouch for
//! A Fréchet objective has no likelihood, so there is no covariance and no confidence interval.
//! Instead, per free parameter:
//! - a 1-D **profile** of `F` over the parameter's whole bounds (`profile_points` values, the
//!   other parameters **held at the optimum**, not re-optimised: re-optimising would multiply the
//!   cost by the Nelder–Mead budget);
//! - the **noise floor**: per track, the distance the same alignment gives between the fitted
//!   simulation and that simulation plus fresh Gaussian noise of the track's σ
//!   ([`NOISE_REALISATIONS`] realisations, seeded). σ is the dataset's `sigma` when given, else
//!   estimated from the measured track as 1.4826·median|Δ²x| / √6 over x and y (second
//!   differences of white noise have variance 6σ²; the median ignores the frames where the
//!   robot accelerates);
//! - the **indifference range**: where the profile stays below
//!   `max(F(θ̂), Σ floor mean) + 2·sd(Σ floor)`, i.e. where the model's tracks are as close to the
//!   data as noise alone would put the fitted track; interpolated linearly between profile
//!   points, and running to a bound when the profile never leaves it;
//! - **poorly determined** when that range covers more than half of the bounds (in the
//!   coordinates the optimiser uses).
//!
//! Hand-written around the shared bounded Nelder–Mead ([`crate::numeric::nelder_mead`]) because no crate fits a penalty-contact simulation
//! to a path metric; the profiles and the noise floor are the project's own criteria.

use std::time::Instant;

use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::Serialize;

use crate::data::{Data, Kind};
use crate::error::{Error, Result};
use crate::experiment::{DataSpec, Experiment};
use crate::fit::{
    load_datasets, BlockResult, DatasetProvenance, FitResult, ParamResult, Provenance, SigmaSource,
};
use crate::metrics::{normalised_frechet, Normalise, Point};
use crate::numeric::design::{latin_hypercube, Draws};
use crate::numeric::nelder_mead::{self, minimise, Counter, Failure, Options};
use crate::params::ParamSet;
use crate::robots::rolling::model::dynamics::Contact;
use crate::robots::rolling::model::schedule::Schedule;
use crate::robots::rolling::model::simulate::{
    contact, max_cycles, Prepared, Setup, Trajectory, TABLE_DT,
};
use crate::robots::rolling::model::Rolling;

/// Parameters the contact fit may vary.
pub const FITTABLE: [&str; 5] = ["mu", "cn", "ct", "kn", "k_out"];
/// Per-dataset keys of a CoM track in a rolling experiment.
pub const DATA_KEYS: [&str; 2] = ["slope", "cycles"];
/// Cost of an evaluation at which the model fails: far above any sum of normalised distances.
pub const FAILED_COST: f64 = 1e3;
/// Noise realisations per track for the noise floor.
pub const NOISE_REALISATIONS: usize = 16;
/// Half-width of the profiled x offset (mm).
const SHIFT_RANGE: f64 = 10.0;
/// The Fréchet normalisation of every contact fit.
pub const NORMALISE: Normalise = Normalise::Diagonal;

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
    load_warnings: Vec<String>,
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

/// Tracker noise σ (m) estimated from a track: 1.4826·median|Δ²| / √6 over x and y.
pub fn noise_sigma(x: &[f64], y: &[f64]) -> f64 {
    let mut d: Vec<f64> = [x, y]
        .iter()
        .flat_map(|v| v.windows(3).map(|w| (w[2] - 2.0 * w[1] + w[0]).abs()))
        .collect();
    if d.is_empty() {
        return f64::NAN;
    }
    d.sort_by(f64::total_cmp);
    1.4826 * d[d.len() / 2] / 6f64.sqrt()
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
fn cost_at(objective: &ContactObjective, u: &[f64]) -> Result<f64> {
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

/// One free parameter's profile and what it says.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Profile {
    /// The parameter.
    pub name: String,
    /// Profile values (reporting unit), ascending, the optimum among them.
    pub values: Vec<f64>,
    /// `F` at each value (sum of normalised distances, in %); NaN where the model failed.
    pub objective: Vec<f64>,
    /// The indifference range (reporting unit).
    pub indifference: [f64; 2],
    /// Fraction of the bounds (optimiser coordinates) the range covers.
    pub coverage: f64,
    /// The range covers more than half of the bounds.
    pub poorly_determined: bool,
}

/// One track's outcome at the optimum.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackResult {
    /// The path as written in the experiment.
    pub path: String,
    /// Slope (degrees).
    pub slope_deg: f64,
    /// Cycles simulated.
    pub cycles: usize,
    /// Normalised Fréchet distance (%).
    pub frechet_pct: f64,
    /// Mean noise floor of this track (%).
    pub noise_floor_pct: f64,
    /// Tracker σ (mm).
    pub sigma_mm: f64,
    /// Where σ came from.
    pub sigma_source: SigmaSource,
    /// x offset applied to the simulation (mm).
    pub shift_mm: f64,
    /// Per cycle: measured stride (mm).
    pub measured_stride_mm: Vec<f64>,
    /// Per cycle: simulated stride (mm).
    pub simulated_stride_mm: Vec<f64>,
    /// Per cycle: whether the simulation rolled.
    pub rolled: Vec<bool>,
}

/// How the objective and its noise floor were formed (the JSON's `objective` key).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectiveSummary {
    /// What is minimised.
    pub kind: String,
    /// Normalisation of each distance.
    pub normalise: String,
    /// How the simulated path is aligned with the measured one.
    pub alignment: String,
    /// How profiles treat the other parameters.
    pub profiles: String,
    /// `F` at the optimum (%).
    pub optimum_pct: f64,
    /// Σ over tracks of the mean noise floor (%).
    pub noise_floor_pct: f64,
    /// Standard deviation of that sum over the realisations (%).
    pub noise_floor_sd_pct: f64,
    /// The profile level that bounds the indifference ranges (%).
    pub threshold_pct: f64,
    /// Starts run (in parallel).
    pub starts: usize,
}

/// A finished contact fit: the JSON-able result and what the report needs.
pub struct ContactOutcome {
    /// The result (the common fit JSON; `objective`, `tracks` and per-parameter `indifference`,
    /// `poorly_determined` are added when written, see [`ContactOutcome::json`]).
    pub result: FitResult,
    /// Fitted parameters.
    pub params: ParamSet,
    /// The tracks at the optimum.
    pub comparisons: Vec<Comparison>,
    /// The profiles, one per free parameter.
    pub profiles: Vec<Profile>,
    /// Per-track summaries.
    pub tracks: Vec<TrackResult>,
    /// The objective's summary.
    pub summary: ObjectiveSummary,
}

impl ContactOutcome {
    /// The fit JSON: [`FitResult`] with the keys `objective` and `tracks` added at the top and
    /// `indifference`, `coverage`, `poorly_determined`, `profile` added to each free parameter.
    ///
    /// # Errors
    /// [`Error::Invalid`] when serialisation fails.
    pub fn json(&self) -> Result<serde_json::Value> {
        let ser = |e: serde_json::Error| Error::Invalid(e.to_string());
        let mut v = serde_json::to_value(&self.result).map_err(ser)?;
        if let Some(params) = v.get_mut("params").and_then(|p| p.as_object_mut()) {
            for prof in &self.profiles {
                if let Some(p) = params.get_mut(&prof.name).and_then(|p| p.as_object_mut()) {
                    p.insert("indifference".into(), serde_json::json!(prof.indifference));
                    p.insert("coverage".into(), serde_json::json!(prof.coverage));
                    p.insert(
                        "poorly_determined".into(),
                        serde_json::json!(prof.poorly_determined),
                    );
                    p.insert(
                        "profile".into(),
                        serde_json::json!({ "values": prof.values, "objective_pct": prof.objective }),
                    );
                }
            }
        }
        if let Some(obj) = v.as_object_mut() {
            obj.insert(
                "objective".into(),
                serde_json::to_value(&self.summary).map_err(ser)?,
            );
            obj.insert(
                "tracks".into(),
                serde_json::to_value(&self.tracks).map_err(ser)?,
            );
        }
        Ok(v)
    }
}

/// Mean of the samples of `v` at times within 0.1 s of `time`: a cycle boundary's position with
/// the tracker noise averaged down (the robot is at rest between cycles).
fn settled(t: &[f64], v: &[f64], time: f64) -> f64 {
    let (s, n) = t
        .iter()
        .zip(v)
        .filter(|(ti, _)| (**ti - time).abs() <= 0.1 + 1e-9)
        .fold((0.0, 0usize), |(s, n), (_, x)| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// `v` with four significant digits.
fn sig(v: f64) -> String {
    format!("{v:.3e}")
}

/// The indifference range on profile `(u, F)` (sorted by `u`) around index `best`: where `F`
/// stays ≤ `threshold`, interpolated linearly at the crossings, to the bound when it never
/// crosses. Returns the range in coordinates.
fn indifference(u: &[f64], f: &[f64], best: usize, threshold: f64) -> (f64, f64) {
    let crossing = |i: usize, j: usize| -> f64 {
        // i is inside, j outside (or failed: take the inside point).
        if f[j].is_finite() && f[j] > f[i] {
            u[i] + (u[j] - u[i]) * ((threshold - f[i]) / (f[j] - f[i])).clamp(0.0, 1.0)
        } else {
            u[i]
        }
    };
    let mut lo = u[best];
    let mut i = best;
    loop {
        if i == 0 {
            lo = u[0].min(lo);
            break;
        }
        if f[i - 1].is_finite() && f[i - 1] <= threshold {
            i -= 1;
            lo = u[i];
        } else {
            lo = crossing(i, i - 1);
            break;
        }
    }
    let mut hi = u[best];
    let mut i = best;
    while i + 1 < u.len() {
        if f[i + 1].is_finite() && f[i + 1] <= threshold {
            i += 1;
            hi = u[i];
        } else {
            hi = crossing(i, i + 1);
            break;
        }
    }
    (lo, hi)
}

/// Fits the contact law of a `rolling` experiment with `com-track` data.
///
/// `progress` is called with the number of objective evaluations so far.
///
/// # Errors
/// The errors of [`ContactObjective::new`]; [`Error::Invalid`] when the model cannot be
/// evaluated at the optimum found (every start failed).
pub fn fit(
    exp: &Experiment,
    objective: &ContactObjective,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<ContactOutcome> {
    let start = Instant::now();
    let counter = Counter::with_progress(progress);
    let cost = |u: &[f64]| cost_at(objective, u);
    // A step outside the box is charged its distance; a failed evaluation far more than any sum
    // of normalised distances.
    let options = Options {
        step: 0.15,
        sd_tolerance: 5e-4,
        max_iters: exp.fit.max_evals as u64,
        outside_weight: 1.0,
        failure: Failure::Charge(FAILED_COST),
        budget: None,
    };
    let dim = objective.axes.len();
    let mut rng = StdRng::seed_from_u64(exp.seed);
    let n_starts = exp.fit.starts.unwrap_or(4).max(1);
    let mut starts = vec![objective.coords(&exp.params)?];
    starts.extend(latin_hypercube(
        n_starts - 1,
        dim,
        Draws::CellsFirst,
        &mut rng,
    ));
    let runs: Vec<(Vec<f64>, f64, String, bool)> = starts
        .par_iter()
        .map(|u0| -> Result<(Vec<f64>, f64, String, bool)> {
            let run = minimise(&cost, &counter, u0, &options)?;
            // Every start is inside the box, as the clamped best is.
            let u = run.best.unwrap_or_else(|| u0.clone());
            Ok((u, run.cost, run.reason, run.converged))
        })
        .collect::<Result<_>>()?;
    let best = runs
        .iter()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .ok_or_else(|| Error::Invalid("no start ran".into()))?;
    let (u_best, reason, converged) = (best.0.clone(), best.2.clone(), best.3);
    let fitted = objective.params_at(&u_best)?;
    let comparisons = objective.compare(&fitted).map_err(|e| {
        Error::Invalid(format!(
            "{}: the model cannot be evaluated at the best point found: {e}",
            exp.path.display()
        ))
    })?;
    let f_best: f64 = comparisons.iter().map(|c| c.distance).sum();

    // Noise floor: the fitted tracks against themselves plus fresh noise, aligned as the data.
    let normal = Normal::new(0.0, 1.0).map_err(|e| Error::Invalid(e.to_string()))?;
    let mut noise: Vec<Vec<Vec<Point>>> = Vec::new();
    for (c, tr) in comparisons.iter().zip(&objective.tracks) {
        noise.push(
            (0..NOISE_REALISATIONS)
                .map(|_| {
                    c.path
                        .iter()
                        .map(|p| {
                            [
                                p[0] + tr.sigma * normal.sample(&mut rng),
                                p[1] + tr.sigma * normal.sample(&mut rng),
                            ]
                        })
                        .collect()
                })
                .collect(),
        );
    }
    let floors: Vec<Vec<f64>> = comparisons
        .par_iter()
        .zip(&noise)
        .zip(&objective.tracks)
        .map(|((c, reals), tr)| {
            reals
                .iter()
                .map(|noisy| Ok(aligned_distance(&c.path, noisy)?.0 / tr.scale))
                .collect::<Result<Vec<f64>>>()
        })
        .collect::<Result<_>>()?;
    let sums: Vec<f64> = (0..NOISE_REALISATIONS)
        .map(|r| floors.iter().map(|f| f[r]).sum())
        .collect();
    let n_r = NOISE_REALISATIONS as f64;
    let floor_mean = sums.iter().sum::<f64>() / n_r;
    let floor_sd =
        (sums.iter().map(|s| (s - floor_mean).powi(2)).sum::<f64>() / (n_r - 1.0)).sqrt();
    let threshold = f_best.max(floor_mean) + 2.0 * floor_sd;

    // Profiles, the other parameters held at the optimum.
    let points = exp.fit.profile_points.max(2);
    let mut jobs: Vec<(usize, f64)> = Vec::new();
    for j in 0..dim {
        for i in 0..points {
            jobs.push((j, i as f64 / (points - 1) as f64));
        }
    }
    let values: Vec<f64> = jobs
        .par_iter()
        .map(|&(j, uj)| {
            let mut u = u_best.clone();
            u[j] = uj;
            match nelder_mead::cost(&cost, &counter, &options, &u) {
                Ok(c) if c < FAILED_COST => c,
                _ => f64::NAN,
            }
        })
        .collect();
    let mut profiles = Vec::new();
    let mut warnings = objective.load_warnings.clone();
    for (j, axis) in objective.axes.iter().enumerate() {
        let mut prof: Vec<(f64, f64)> = jobs
            .iter()
            .zip(&values)
            .filter(|((k, _), _)| *k == j)
            .map(|((_, u), f)| (*u, *f))
            .collect();
        prof.push((u_best[j], f_best));
        prof.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (u, f): (Vec<f64>, Vec<f64>) = prof.into_iter().unzip();
        let best_i = u.iter().position(|v| *v == u_best[j]).unwrap_or(0);
        let (lo, hi) = indifference(&u, &f, best_i, threshold);
        let p = fitted.param(axis.name)?;
        let coverage = hi - lo;
        let poorly = coverage > 0.5;
        let range = [p.to_display(axis.value(lo)), p.to_display(axis.value(hi))];
        if poorly {
            warnings.push(format!(
                "`{}` is poorly determined: the objective stays within the noise floor over \
                 [{}, {}] {}, {:.0} % of its bounds{} (profile with the other parameters held at \
                 the optimum)",
                axis.name,
                sig(range[0]),
                sig(range[1]),
                p.unit,
                100.0 * coverage,
                if axis.log { " in log scale" } else { "" }
            ));
        }
        if u_best[j] <= 1e-3 || u_best[j] >= 1.0 - 1e-3 {
            warnings.push(format!("`{}` is at a bound of its search box", axis.name));
        }
        profiles.push(Profile {
            name: axis.name.to_string(),
            values: u.iter().map(|v| p.to_display(axis.value(*v))).collect(),
            objective: f.iter().map(|v| 100.0 * v).collect(),
            indifference: range,
            coverage,
            poorly_determined: poorly,
        });
    }
    warnings.push(format!(
        "no confidence intervals: a Fréchet objective has no likelihood; each free parameter has \
         an indifference range instead, where its profile stays below {:.3} % = max(optimum, \
         noise floor {:.3} %) + 2 × {:.3} % (the noise floor's spread)",
        100.0 * threshold,
        100.0 * floor_mean,
        100.0 * floor_sd
    ));
    let n_failed = counter.failed();
    if n_failed > 0 {
        let first = counter.first_failure().unwrap_or_default();
        warnings.push(format!(
            "{n_failed} evaluations failed and were charged {FAILED_COST} (the first: {first})"
        ));
    }
    if !converged {
        warnings.push(format!(
            "the best start's Nelder–Mead stopped without converging ({reason}); the values are \
             the best found"
        ));
    }

    let mut params = serde_json::Map::new();
    for p in fitted.iter() {
        let r = ParamResult {
            value: p.display_value(),
            unit: p.unit.to_string(),
            stderr: None,
            ci95: None,
            vary: p.vary,
            initial: exp.params.param(p.name)?.display_value(),
            min: Some(p.to_display(p.min)).filter(|v| v.is_finite()),
            max: Some(p.to_display(p.max)).filter(|v| v.is_finite()),
        };
        params.insert(
            p.name.to_string(),
            serde_json::to_value(r).map_err(|e| Error::Invalid(e.to_string()))?,
        );
    }
    let period = objective.schedule.duration();
    let tracks: Vec<TrackResult> = objective
        .tracks
        .iter()
        .zip(&comparisons)
        .zip(&floors)
        .map(|((tr, c), fl)| {
            let xs: Vec<f64> = tr.path.iter().map(|p| p[0]).collect();
            TrackResult {
                path: tr.spec.path_as_written.clone(),
                slope_deg: tr.slope.to_degrees(),
                cycles: tr.cycles,
                frechet_pct: 100.0 * c.distance,
                noise_floor_pct: 100.0 * fl.iter().sum::<f64>() / n_r,
                sigma_mm: tr.sigma,
                sigma_source: tr.sigma_source,
                shift_mm: c.shift,
                measured_stride_mm: (0..tr.cycles)
                    .map(|k| {
                        settled(&tr.t, &xs, (k + 1) as f64 * period)
                            - settled(&tr.t, &xs, k as f64 * period)
                    })
                    .collect(),
                simulated_stride_mm: c.trajectory.cycles.iter().map(|y| y.stride * 1e3).collect(),
                rolled: c.trajectory.cycles.iter().map(|y| y.rolled).collect(),
            }
        })
        .collect();
    let n_tracks = tracks.len();
    let summary = ObjectiveSummary {
        kind: "sum over tracks of the discrete Fréchet distance between measured and simulated \
               CoM paths, each normalised"
            .into(),
        normalise: format!("{NORMALISE} (bounding-box diagonal of the measured track)"),
        alignment: format!(
            "simulated x shifted by the measured first sample's x, then the remaining offset \
             profiled over ±{SHIFT_RANGE} mm (golden section); y not shifted"
        ),
        profiles: "1-D over the whole bounds, the other parameters held at the optimum".into(),
        optimum_pct: 100.0 * f_best,
        noise_floor_pct: 100.0 * floor_mean,
        noise_floor_sd_pct: 100.0 * floor_sd,
        threshold_pct: 100.0 * threshold,
        starts: starts.len(),
    };
    let result = FitResult {
        model: exp.model.to_string(),
        name: exp.name.clone(),
        params,
        cost: f_best,
        rmse: (comparisons.iter().map(|c| c.distance.powi(2)).sum::<f64>() / n_tracks as f64)
            .sqrt(),
        n_data: n_tracks,
        n_free: dim,
        termination: format!("Nelder–Mead, best of {} starts: {reason}", starts.len()),
        converged,
        evaluations: counter.evaluations(),
        failed_evaluations: n_failed,
        warnings,
        // One Fréchet distance per track, not residuals per observation: nothing to order.
        adequacy: Vec::new(),
        correlation: None,
        covariance: None,
        datasets: objective
            .tracks
            .iter()
            .zip(&tracks)
            .map(|(tr, r)| BlockResult {
                path: tr.spec.path_as_written.clone(),
                kind: tr.spec.kind.to_string(),
                n: tr.path.len(),
                rmse: r.frechet_pct,
                sigma: r.noise_floor_pct,
                unit: "% (normalised Fréchet distance, diag; sigma = its noise floor)".into(),
                sigma_source: tr.sigma_source,
            })
            .collect(),
        provenance: Provenance {
            sorofit_version: env!("CARGO_PKG_VERSION").to_string(),
            config_sha256: exp.sha256.clone(),
            datasets: objective
                .tracks
                .iter()
                .map(|tr| DatasetProvenance {
                    path: tr.spec.path_as_written.clone(),
                    sha256: tr.sha256.clone(),
                    rows: tr.path.len(),
                })
                .collect(),
            seed: exp.seed,
        },
        elapsed_s: start.elapsed().as_secs_f64(),
    };
    Ok(ContactOutcome {
        result,
        params: fitted,
        comparisons,
        profiles,
        tracks,
        summary,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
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
    fn indifference_interpolates_the_crossings_and_runs_to_a_flat_bound() {
        let u = [0.0, 0.25, 0.5, 0.75, 1.0];
        // Crossings of 2.0 at u = 0.125 (between 3 and 1) and none on the right.
        let f = [3.0, 1.0, 0.5, 1.5, 1.9];
        assert_eq!(indifference(&u, &f, 2, 2.0), (0.125, 1.0));
        // A failed point bounds the range at the last good one.
        let f = [0.9, 1.0, 0.5, f64::NAN, 1.9];
        assert_eq!(indifference(&u, &f, 2, 2.0), (0.0, 0.5));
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
