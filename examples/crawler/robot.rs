//! The crawler as a [`Robot`]: what `sorofit` needs to fit, simulate, synthesise and optimise
//! it. Every method is the crawler's own; the plumbing (reading files, the least-squares route,
//! the grid-and-Nelder–Mead search, writing JSON and the index) is sorofit's.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;

use sorofit::data::{Commands, Interpolation, Kind};
use sorofit::error::{Error, Result};
use sorofit::experiment::Experiment;
use sorofit::io::{self, csv::Rows};
use sorofit::optimise::search::{self, Grid, Point, Space, Var};
use sorofit::optimise::shard::{Design, Evaluated};
use sorofit::optimise::{Problem, Quantity};
use sorofit::params::{ParamSet, ParamSpec};
use sorofit::robot::{
    self, DriveVar, Fitted, Optimised, Optimum, Robot, Setting, SimArgs, SimReport,
};
use sorofit::units::Dimension;

use crate::figures;
use crate::fit::CrawlerObjective;
use crate::model::{self, Drive};
use crate::report;

/// The pneumatic crawler.
#[derive(Debug, Clone, Copy)]
pub struct Crawler;

/// Its square-wave pressure drive.
const DRIVE: &[DriveVar] = &[
    DriveVar {
        // Not `pressure`: the snake declares that flag in psi, and a flag has one unit.
        name: "gauge-pressure",
        unit: "kPa",
        meaning: "square-wave gauge pressure",
        min: 0.0,
        max: f64::INFINITY,
        default: None,
    },
    DriveVar {
        name: "frequency",
        unit: "Hz",
        meaning: "drive frequency",
        min: 0.0,
        max: f64::INFINITY,
        default: None,
    },
    DriveVar {
        name: "duty",
        unit: "",
        meaning: "fraction of each period the drive is on",
        min: 0.0,
        max: 1.0,
        default: Some(0.5),
    },
];

/// Its other simulation setting, the duration every parametric-gait robot shares.
const SETTINGS: &[Setting] = &[sorofit::robot::DURATION, sorofit::robot::SCHEDULE];

/// The synthetic campaign: a pull test and a speed sweep at three pressures.
pub mod campaign {
    /// Pull-test spans relative to the rest span (m): −5 to +10 mm in 1-mm steps.
    pub fn pull_offsets() -> Vec<f64> {
        (-5..=10).map(|i| f64::from(i) * 1e-3).collect()
    }
    /// Force noise (N) standard deviation.
    pub const FORCE_NOISE: f64 = 5e-3;
    /// Sweep pressures (Pa): the friction loss is the same at every pressure and the stroke is
    /// proportional to it, so a low pressure separates the two.
    pub const PRESSURES: [f64; 3] = [20e3, 40e3, 60e3];
    /// Sweep frequencies (Hz), below the quasi-static ceiling of a 100-g, 300-N/m body (3 Hz).
    pub const FREQUENCIES: [f64; 10] = [0.2, 0.4, 0.6, 0.8, 1.0, 1.25, 1.5, 1.75, 2.0, 2.5];
    /// Runs per sweep point.
    pub const REPEATS: usize = 3;
    /// Speed noise of one run (m/s) standard deviation: a tracker's 0.3 mm/s.
    pub const SPEED_NOISE: f64 = 3e-4;
}

impl Robot for Crawler {
    fn name(&self) -> &'static str {
        "crawler"
    }

    fn schema(&self) -> &'static [ParamSpec] {
        model::SCHEMA
    }

    fn fit_kinds(&self) -> &'static [Kind] {
        &[Kind::ForceSpan, Kind::SpeedSweep]
    }

    fn fit<'a>(
        &self,
        exp: &'a Experiment,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Box<dyn Fitted + 'a>> {
        let objective = CrawlerObjective::new(exp)?;
        robot::least_squares(
            exp,
            objective,
            progress,
            figures::figures,
            report::fit_report,
        )
    }

    fn fit_cost(&self, _: &Experiment) -> u32 {
        // Closed form per data point: well under a second.
        1
    }

    fn drive(&self) -> &'static [DriveVar] {
        DRIVE
    }

    fn settings(&self) -> &'static [Setting] {
        SETTINGS
    }

    fn simulate(&self, params: &ParamSet, args: &SimArgs, out: &Path) -> Result<SimReport> {
        let dt = args.dt.unwrap_or(1e-3);
        let model = model::Crawler::from_params(params)?;
        if let Some(path) = args.file("schedule") {
            // A lab's valve log: one gauge pressure `p1`, held between rows (the stepping is
            // exact for a constant command, as for the square wave).
            robot::refuse_drive_with_schedule(DRIVE, args)?;
            let commands = Commands::read(path)?;
            let p1 = commands.require(
                "crawler",
                &[("p1".to_string(), Dimension::Pressure)],
                &[Interpolation::Hold],
                "its lag is stepped exactly for a command held between rows",
            )?;
            let d = args.number("duration").unwrap_or(commands.end());
            robot::check_duration(d, dt, 4)?;
            let run = model.simulate_held(&commands.t, &p1[0].values, d, dt)?;
            write_run(out, &run)?;
            return Ok(SimReport {
                lines: vec![format!("mean speed {:.2} mm/s", run.mean_speed * 1e3)],
                warnings: Vec::new(),
            });
        }
        let [p, f, d] = args.gait("crawler", ["gauge-pressure", "frequency", "duration"])?;
        robot::check_duration(d, dt, 4)?;
        let drive = Drive::new(p * 1e3, f, args.number("duty").unwrap_or(0.5))?;
        let run = model.simulate(&drive, d, dt)?;
        write_run(out, &run)?;
        let mut warnings = Vec::new();
        if f > model.natural_frequency() / 3.0 {
            warnings.push(format!(
                "{f} Hz is above a third of the body's natural frequency ({:.2} Hz): the \
                 quasi-static model does not hold there",
                model.natural_frequency()
            ));
        }
        if model.steady_stride(&drive) == 0.0 {
            warnings.push("the stroke never overcomes the feet's friction: no stride".into());
        }
        Ok(SimReport {
            lines: vec![
                format!("mean speed {:.2} mm/s", run.mean_speed * 1e3),
                format!(
                    "stride {:.3} mm a cycle (closed form {:.2} mm/s)",
                    model.steady_stride(&drive) * 1e3,
                    model.steady_speed(&drive) * 1e3
                ),
            ],
            warnings,
        })
    }

    fn synth(&self, truth: &ParamSet, seed: u64, dir: &Path) -> Result<Vec<PathBuf>> {
        synth(truth, seed, dir)
    }

    fn objectives(&self) -> &'static [&'static str] {
        &["speed"]
    }

    fn check_problem(&self, problem: &Problem) -> Result<()> {
        Limits::from_problem(problem).map(drop)
    }

    fn design_size(&self, problem: &Problem) -> Result<usize> {
        Ok(setup(problem)?.3.len())
    }

    fn evaluate_design(
        &self,
        problem: &Problem,
        indices: &[usize],
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Vec<Evaluated>> {
        let (_, model, f_qs, grid) = setup(problem)?;
        let record = |x: &Point| objective(&model, f_qs, x).map(|(v, over)| vec![v, over]);
        grid.evaluate(indices, &record, progress)
            .map_err(in_limits(problem))
    }

    fn optimise_from<'a>(
        &self,
        problem: &'a Problem,
        design: &Design,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Box<dyn Optimised + 'a>> {
        let (optimum, search) = optimise_from(problem, design, progress)?;
        Ok(Box::new(Optimum {
            problem,
            optimum,
            search,
            summary: |o: &CrawlerOptimum| {
                let s = &o.predicted.speed;
                format!(
                    "{:.1} kPa, {:.2} Hz, duty {:.2}: {:.2}{} mm/s",
                    o.schedule.pressure.value,
                    o.schedule.frequency.value,
                    o.schedule.duty.value,
                    s.value,
                    s.stderr.map_or(String::new(), |e| format!(" ± {e:.2}")),
                )
            },
            draw: report::optimum_report,
            side: robot::no_side_files,
        }))
    }

    fn optimise_cost(&self) -> u32 {
        1
    }
}

/// Writes `force_span.csv` and `speed_sweep.csv` of the synthetic campaign ([`campaign`]) into
/// `dir`, each with a `# SYNTHETIC` header giving the command, seed, noise and true values.
///
/// # Errors
/// Model errors for the given parameters, [`Error::Io`].
pub fn synth(truth: &ParamSet, seed: u64, dir: &Path) -> Result<Vec<PathBuf>> {
    let model = model::Crawler::from_params(truth)?;
    let mut rng = StdRng::seed_from_u64(seed);
    let normal = Normal::new(0.0, 1.0).map_err(|e| Error::Invalid(e.to_string()))?;
    // The whole command, every parameter given, so the file says how to remake itself.
    let sets: String = truth
        .iter()
        .map(|p| format!(" --set {}={}", p.name, p.display_value()))
        .collect();
    let head = |what: &str, noise: &str| {
        let values: Vec<String> = truth
            .iter()
            .map(|p| format!("{} = {} {}", p.name, p.display_value(), p.unit))
            .collect();
        format!(
            "# SYNTHETIC {what}: generated by `cargo run --release --example crawler -- synth \
             crawler --seed {seed}{sets}`\n# (sorofit {}), not a measurement.\n\
             # noise: {noise}\n# true parameters: {}\n",
            env!("CARGO_PKG_VERSION"),
            values.join(", ")
        )
    };
    let mut fs = head(
        "pull test (force–span)",
        &format!(
            "force + N(0, {} mN); feet held, no pressure; F = k·(span − rest_span)",
            campaign::FORCE_NOISE * 1e3
        ),
    );
    fs.push_str("span [mm],force [mN]\n");
    for off in campaign::pull_offsets() {
        let force = model.k * off + campaign::FORCE_NOISE * normal.sample(&mut rng);
        let _ = writeln!(
            fs,
            "{:.3},{:.3}",
            (model.rest_span + off) * 1e3,
            force * 1e3
        );
    }
    let mut sw = head(
        "speed sweep",
        &format!(
            "each of {} runs per point: steady speed + N(0, {} mm/s); square wave, duty 0.5; \
             mean, sample std and n written",
            campaign::REPEATS,
            campaign::SPEED_NOISE * 1e3
        ),
    );
    sw.push_str("pressure [kPa],frequency [Hz],speed [mm/s],speed_std [mm/s],n\n");
    for p in campaign::PRESSURES {
        for f in campaign::FREQUENCIES {
            let v = model.steady_speed(&Drive::new(p, f, 0.5)?);
            let runs: Vec<f64> = (0..campaign::REPEATS)
                .map(|_| v + campaign::SPEED_NOISE * normal.sample(&mut rng))
                .collect();
            let n = runs.len() as f64;
            let mean = runs.iter().sum::<f64>() / n;
            let sd = (runs.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            let _ = writeln!(
                sw,
                "{},{},{:.3},{:.3},{}",
                p / 1e3,
                f,
                mean * 1e3,
                sd * 1e3,
                runs.len()
            );
        }
    }
    let (a, b) = (dir.join("force_span.csv"), dir.join("speed_sweep.csv"));
    io::write_atomic(&a, fs.as_bytes())?;
    io::write_atomic(&b, sw.as_bytes())?;
    Ok(vec![a, b])
}

/// The search box of a crawler problem, SI.
///
/// `[limits]`: `pressure_max` kPa (default 60, the valve's; at most 500), `pressure_min` kPa
/// (default 10, or `pressure_max` when lower), `frequency = [lo, hi]` Hz (default [0.2, 5],
/// within (0, 100]), `duty` (default 0.5 fixed; a range in (0, 1) frees it). The search also
/// keeps the frequency under a third of the body's natural frequency, where the quasi-static
/// model holds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Limits {
    /// Pressure range (Pa).
    pub pressure: (f64, f64),
    /// Frequency range (Hz).
    pub frequency: (f64, f64),
    /// Duty range.
    pub duty: (f64, f64),
}

impl Limits {
    /// Reads and checks the `[limits]` of a crawler problem.
    ///
    /// # Errors
    /// [`Error::Config`] naming the limit.
    pub fn from_problem(p: &Problem) -> Result<Limits> {
        p.only_limits(&["pressure_max", "pressure_min", "frequency", "duty"])?;
        let bad = |key: &str, message: String| Error::Config {
            path: p.path.clone(),
            key: format!("limits.{key}"),
            message,
        };
        let pmax = p.limit("pressure_max", Some(60.0))?.unwrap_or(60.0);
        if !(pmax > 0.0 && pmax <= 500.0) {
            return Err(bad(
                "pressure_max",
                format!("{pmax} kPa: expected 0 < p ≤ 500 kPa"),
            ));
        }
        let pmin = match p.limit("pressure_min", None)? {
            None => pmax.min(10.0),
            Some(v) if !(0.0..=pmax).contains(&v) => {
                return Err(bad(
                    "pressure_min",
                    format!("{v} kPa: expected 0 ≤ p ≤ pressure_max = {pmax} kPa"),
                ));
            }
            Some(v) => v,
        };
        let f = p.range("frequency", (0.2, 5.0))?;
        if !(f.0 > 0.0 && f.1 <= 100.0) {
            return Err(bad(
                "frequency",
                format!("{f:?} Hz: expected within (0, 100] Hz"),
            ));
        }
        let d = p.range("duty", (0.5, 0.5))?;
        if !(d.0 > 0.0 && d.1 < 1.0) {
            return Err(bad("duty", format!("{d:?}: expected within (0, 1)")));
        }
        Ok(Limits {
            pressure: (pmin * 1e3, pmax * 1e3),
            frequency: f,
            duty: d,
        })
    }
}

/// The box searched, in the problem file's units, as written to JSON.
#[derive(Debug, Clone, Serialize)]
pub struct LimitsOut {
    /// Pressure range (kPa).
    pub pressure_kpa: [f64; 2],
    /// Frequency range (Hz).
    pub frequency_hz: [f64; 2],
    /// Duty range.
    pub duty: [f64; 2],
}

/// The best drive, as written to JSON.
#[derive(Debug, Clone, Serialize)]
pub struct Schedule {
    /// Pressure (kPa).
    pub pressure: Quantity,
    /// Frequency (Hz).
    pub frequency: Quantity,
    /// Duty.
    pub duty: Quantity,
}

/// Its predicted performance.
#[derive(Debug, Clone, Serialize)]
pub struct Predicted {
    /// Mean speed (mm/s), with its standard error from the fit.
    pub speed: Quantity,
    /// Stride per cycle (mm).
    pub stride: Quantity,
}

/// The optimiser's answer, as written to JSON.
#[derive(Debug, Clone, Serialize)]
pub struct CrawlerOptimum {
    /// Problem name.
    pub name: String,
    /// Model name.
    pub model: String,
    /// What was maximised.
    pub objective: String,
    /// The best drive found.
    pub schedule: Schedule,
    /// Its predicted performance.
    pub predicted: Predicted,
    /// The box searched.
    pub limits: LimitsOut,
    /// The quasi-static frequency ceiling (Hz): a third of the natural frequency.
    pub quasi_static_max_hz: f64,
    /// Limits the optimum presses against.
    pub active_limits: Vec<String>,
    /// Where the parameters came from (`defaults` or the fit's path).
    pub params_source: String,
    /// Model evaluations used.
    pub evaluations: usize,
    /// What the reader should doubt.
    pub warnings: Vec<String>,
    /// SHA-256 of the problem file.
    pub config_sha256: String,
    /// Wall time (s).
    pub elapsed_s: f64,
}

/// What the report draws of the search.
#[derive(Debug, Clone)]
pub struct Search {
    /// The model searched.
    pub model: model::Crawler,
    /// The best drive.
    pub best: Drive,
    /// Grid pressures (Pa) and frequencies (Hz) and the speed map (m/s, above the quasi-static
    /// ceiling too) at the grid's duty nearest the best: `map[ip][if]`.
    pub grid: (Vec<f64>, Vec<f64>, Vec<Vec<f64>>),
    /// The grid's duty of `grid`.
    pub map_duty: f64,
    /// Frequencies (Hz) of the line through the optimum: 97 across the frequency range.
    pub line: Vec<f64>,
    /// Steady speed (m/s) along `line` at the optimum's pressure and duty.
    pub at_optimum: Vec<f64>,
}

/// What both stages of the search rebuild from the problem file: the limits, the model, its
/// quasi-static frequency ceiling (Hz, a third of the natural frequency) and the grid.
fn setup(problem: &Problem) -> Result<(Limits, model::Crawler, f64, Grid)> {
    let limits = Limits::from_problem(problem)?;
    let model = model::Crawler::from_params(&problem.params)?;
    let f_qs = model.natural_frequency() / 3.0;
    let space = Space::new(vec![
        Var::new("pressure", limits.pressure),
        Var::new("frequency", limits.frequency),
        Var::new("duty", limits.duty),
    ]);
    let (flo, fhi) = limits.frequency;
    let grid = Grid::new(&space, [11, ((fhi - flo) / 0.1).round() as usize + 1, 5])?;
    Ok((limits, model, f_qs, grid))
}

/// The drive at `x`.
fn drive_at(x: &Point) -> Result<Drive> {
    Drive::new(x.get("pressure")?, x.get("frequency")?, x.get("duty")?)
}

/// The steady speed at `x` and the frequency above the quasi-static ceiling `f_qs`.
fn objective(model: &model::Crawler, f_qs: f64, x: &Point) -> Result<(f64, f64)> {
    let d = drive_at(x)?;
    // Violation in Hz above the quasi-static ceiling: weighed at 1e3 a unit by the search.
    Ok((model.steady_speed(&d), (d.frequency - f_qs).max(0.0)))
}

/// A search error as the problem's `[limits]`.
fn in_limits(problem: &Problem) -> impl Fn(Error) -> Error + '_ {
    |e| Error::Config {
        path: problem.path.clone(),
        key: "limits".into(),
        message: e.to_string(),
    }
}

/// The fastest drive for `problem` from its evaluated grid (`Robot::evaluate_design`): sorofit's
/// Nelder–Mead from the best grid points.
///
/// # Errors
/// Limit and model errors.
pub fn optimise_from(
    problem: &Problem,
    design: &Design,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(CrawlerOptimum, Search)> {
    let start = std::time::Instant::now();
    let (limits, model, f_qs, grid) = setup(problem)?;
    let found = grid
        .maximise(design, &|x| objective(&model, f_qs, x), progress)
        .map_err(in_limits(problem))?;
    let (flo, fhi) = limits.frequency;
    let drive = drive_at(&found.x)?;
    let (params_source, stderr, warnings) =
        problem.propagate(&|q| Ok(model::Crawler::from_params(q)?.steady_speed(&drive)))?;
    let tol = |a: f64, b: f64| (a - b).abs() <= 1e-3 * b.abs().max(1e-12);
    let mut active = Vec::new();
    if tol(drive.pressure, limits.pressure.1) {
        active.push("pressure_max".to_string());
    }
    for (name, (lo, hi), x) in [
        ("frequency", limits.frequency, drive.frequency),
        ("duty", limits.duty, drive.duty),
    ] {
        if hi > lo && (tol(x, lo) || tol(x, hi)) {
            active.push(name.to_string());
        }
    }
    if drive.frequency >= f_qs * (1.0 - 1e-3) {
        active.push("quasi-static ceiling".to_string());
    }
    let out = CrawlerOptimum {
        name: problem.name.clone(),
        model: problem.model.to_string(),
        objective: problem.objective.clone(),
        schedule: Schedule {
            pressure: Quantity::new(drive.pressure / 1e3, "kPa"),
            frequency: Quantity::new(drive.frequency, "Hz"),
            duty: Quantity::new(drive.duty, "–"),
        },
        predicted: Predicted {
            speed: Quantity {
                value: found.value * 1e3,
                unit: "mm/s".into(),
                stderr: stderr.map(|s| s * 1e3),
            },
            stride: Quantity::new(model.steady_stride(&drive) * 1e3, "mm"),
        },
        limits: LimitsOut {
            pressure_kpa: [limits.pressure.0 / 1e3, limits.pressure.1 / 1e3],
            frequency_hz: [limits.frequency.0, limits.frequency.1],
            duty: [limits.duty.0, limits.duty.1],
        },
        quasi_static_max_hz: f_qs,
        active_limits: active,
        params_source,
        evaluations: found.evaluations,
        warnings,
        config_sha256: problem.sha256.clone(),
        elapsed_s: design.elapsed_s + start.elapsed().as_secs_f64(),
    };
    // The map's slice: the grid's duty nearest the best, as `found.slice01` takes it, with the
    // speed above the ceiling too (the search keeps only allowed values; the report draws the
    // ceiling as a boundary over them).
    let [ps, fs, duties] = &found.axes;
    let map_duty = duties
        .iter()
        .copied()
        .min_by(|a, b| (a - drive.duty).abs().total_cmp(&(b - drive.duty).abs()))
        .unwrap_or(drive.duty);
    let speeds = |p: f64, d: f64, fs: &[f64]| -> Result<Vec<f64>> {
        fs.iter()
            .map(|&f| Ok(model.steady_speed(&Drive::new(p, f, d)?)))
            .collect()
    };
    let map = ps
        .iter()
        .map(|&p| speeds(p, map_duty, fs))
        .collect::<Result<Vec<_>>>()?;
    let line = search::linspace(flo, fhi, 97);
    let at_optimum = speeds(drive.pressure, drive.duty, &line)?;
    Ok((
        out,
        Search {
            model,
            best: drive,
            grid: (ps.clone(), fs.clone(), map),
            map_duty,
            line,
            at_optimum,
        },
    ))
}

/// Writes a run's trajectory CSV: `t [s]`, both feet, the commanded pressure and the centre.
fn write_run(out: &Path, run: &model::Run) -> Result<()> {
    io::write_with(out, io::Durability::Process, |w| {
        writeln!(
            w,
            "t [s],x_front [mm],x_hind [mm],pressure [kPa],x_com [mm]"
        )?;
        let mut rows = Rows::new(w);
        for i in 0..run.t.len() {
            rows.fixed(run.t[i], 6)
                .fixed(run.x_front[i] * 1e3, 6)
                .fixed(run.x_hind[i] * 1e3, 6)
                .shortest(run.pressure[i] / 1e3)
                .fixed(0.5 * (run.x_front[i] + run.x_hind[i]) * 1e3, 6)
                .end()?;
        }
        rows.finish()
    })
}
