//! The one interface a robot implements, and the registry that is the only list of robots.
//!
//! A robot is a [`Robot`]: its name and parameter schema, the data kinds it can fit and how
//! ([`Robot::fit`], which returns a [`Fitted`] the pipeline writes and asks to draw its report),
//! its actuation (the drive variables a gait is made of, [`Robot::drive`], and the other
//! settings a simulation takes, [`Robot::settings`]), simulation to a trajectory CSV, a synthetic
//! campaign, and its optimisation problems (`optimise`, returning an [`Optimised`], in two
//! stages a sharded sweep can split: [`Robot::evaluate_design`], [`Robot::optimise_from`]). The
//! design follows argmin's capability traits: every capability is a method with a clear "cannot"
//! answer (a data kind a robot does not fit, an objective it does not have), so a robot that
//! lacks one fails with an error that names it, never in a fallback arm of a `match` on names.
//!
//! [`Registry`] holds the robots a run knows, by name; the built-in three are
//! `sorofit::robots::registry()`, and a lab's own crate adds its robot with [`Registry::with`]
//! and runs the whole command line on it (`sorofit::cli::main`). Every reader, command and error
//! message that needs a model by name goes through it; the experiment and problem readers sit
//! below this layer and take its [`Catalogue`] of schemas.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::data::Kind;
use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::fit::{Block, FitOutcome, FitResult, Objective};
use crate::optimise::shard::{Design, Evaluated};
use crate::optimise::Problem;
use crate::params::{Catalogue, ParamSet, ParamSpec};

/// One variable a gait or command schedule is made of, as users give it (`--voltage 8`) and as
/// optimisation results name it: a name, its unit and the range a value must lie in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveVar {
    /// The name, as flag (`--phase-lag`) and result key, in kebab case.
    pub name: &'static str,
    /// The unit users give and read it in (`kV`, `Hz`, `psi`; empty when dimensionless).
    pub unit: &'static str,
    /// What it is, for `--help` (lower case, no unit).
    pub meaning: &'static str,
    /// Smallest valid value, in `unit`.
    pub min: f64,
    /// Largest valid value, in `unit`.
    pub max: f64,
    /// The value used when it is not given, if it has one (else it is required).
    pub default: Option<f64>,
}

/// What a simulation setting holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SettingKind {
    /// A real number in the setting's unit.
    Number,
    /// A whole number.
    Count,
    /// On when given.
    Switch,
    /// A file path.
    File,
    /// One of these words.
    Choice(&'static [&'static str]),
}

/// A simulation setting that is not a drive variable (duration, ground slope, a schedule file,
/// a switch of the model's variant), with its help text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Setting {
    /// The flag's name, kebab case.
    pub name: &'static str,
    /// What it holds.
    pub kind: SettingKind,
    /// The value's name in `--help` (`DEG`).
    pub value_name: &'static str,
    /// The unit, empty when none; shown in `--help`.
    pub unit: &'static str,
    /// What it is and its default, for `--help` (lower case, no unit).
    pub help: &'static str,
}

/// `--duration S`: the simulated time of a parametric gait, declared once so every robot that
/// takes it shares one flag, one unit and one help text.
pub const DURATION: Setting = Setting {
    name: "duration",
    kind: SettingKind::Number,
    value_name: "S",
    unit: "s",
    help: "simulated time",
};

/// `--schedule FILE`: a command schedule (`t [s]` and one command column per actuator, with
/// `# interpolate: hold` or `linear`; [`crate::data::Commands`]) instead of the parametric gait,
/// declared once so every robot shares one flag and one help text.
pub const SCHEDULE: Setting = Setting {
    name: "schedule",
    kind: SettingKind::File,
    value_name: "SCHEDULE",
    unit: "",
    help: "command schedule CSV instead of the parametric gait: `t [s]` and one command column \
           per actuator (inchworm `v1 [kV]`; snake `p1` … `p4 [kPa]`, tail first; rolling \
           `p1`–`p3 [kPa]`), after a line `# interpolate: hold` or `# interpolate: linear` \
           (rolling also reads its phase format `duration [s], p1 [MPa], …`)",
};

/// The drive variables `drive` given in `args`, which a `--schedule` replaces: an error naming
/// them, since they would be ignored.
///
/// # Errors
/// [`Error::Invalid`] when one is given beside a schedule.
pub fn refuse_drive_with_schedule(drive: &[DriveVar], args: &SimArgs) -> Result<()> {
    let given: Vec<String> = drive
        .iter()
        .filter(|d| args.number(d.name).is_some())
        .map(|d| format!("--{}", d.name))
        .collect();
    if given.is_empty() {
        return Ok(());
    }
    Err(Error::Invalid(format!(
        "{} cannot be used with --schedule: the schedule gives the commands",
        given.join(", ")
    )))
}

/// The values one `simulate` run was given, by flag name.
#[derive(Debug, Clone, Default)]
pub struct SimArgs {
    /// Numbers (drive variables and number settings), in the unit each declares.
    pub numbers: BTreeMap<&'static str, f64>,
    /// Whole-number settings.
    pub counts: BTreeMap<&'static str, usize>,
    /// Switches given.
    pub switches: Vec<&'static str>,
    /// File settings.
    pub files: BTreeMap<&'static str, PathBuf>,
    /// Choice settings: the word given.
    pub choices: BTreeMap<&'static str, String>,
    /// `--dt`: the output sample interval (s), when given.
    pub dt: Option<f64>,
}

impl SimArgs {
    /// The number given as `--NAME`.
    pub fn number(&self, name: &str) -> Option<f64> {
        self.numbers.get(name).copied()
    }
    /// The numbers `--NAME` of a parametric gait, all of which `robot` needs unless it is
    /// driven by `--schedule`.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming every flag when one is missing.
    pub fn gait<const N: usize>(&self, robot: &str, names: [&str; N]) -> Result<[f64; N]> {
        let mut out = [0.0; N];
        for (o, name) in out.iter_mut().zip(names) {
            *o = self.number(name).ok_or_else(|| {
                let flags: Vec<String> = names.iter().map(|n| format!("--{n}")).collect();
                Error::Invalid(format!(
                    "simulate {robot} needs {}, or --schedule FILE",
                    flags.join(" ")
                ))
            })?;
        }
        Ok(out)
    }
    /// The whole number given as `--NAME`.
    pub fn count(&self, name: &str) -> Option<usize> {
        self.counts.get(name).copied()
    }
    /// Whether the switch `--NAME` was given.
    pub fn switch(&self, name: &str) -> bool {
        self.switches.contains(&name)
    }
    /// The file given as `--NAME`.
    pub fn file(&self, name: &str) -> Option<&Path> {
        self.files.get(name).map(PathBuf::as_path)
    }
    /// The word given as `--NAME`.
    pub fn choice(&self, name: &str) -> Option<&str> {
        self.choices.get(name).map(String::as_str)
    }
}

/// What a simulation printed: lines for stdout, warnings for stderr.
#[derive(Debug, Clone, Default)]
pub struct SimReport {
    /// The run's summary (mean speed, strides…), one line each.
    pub lines: Vec<String>,
    /// Warnings about the run's trustworthiness.
    pub warnings: Vec<String>,
}

/// A finished fit, before it is written: the pipeline writes [`Fitted::json`] and asks the fit
/// to draw its report, so the robot decides what is fitted and drawn and the pipeline where it
/// goes.
pub trait Fitted {
    /// The fit's result (parameters, intervals, warnings), as summaries and later jobs read it.
    fn result(&self) -> &FitResult;
    /// The JSON to write (the result, with any route-specific additions).
    ///
    /// # Errors
    /// Serialisation errors.
    fn json(&self) -> Result<serde_json::Value>;
    /// Draws the report into `dir` (which exists or can be made).
    ///
    /// # Errors
    /// Output errors.
    fn report(&self, dir: &Path) -> Result<()>;
    /// One synthetic replicate of every dataset, in experiment order, drawn from the fitted
    /// model with the fitted noise (`sorofit validate` refits them); `seed` fixes the draw.
    ///
    /// # Errors
    /// [`Error::Invalid`] when the fit's route cannot draw replicates (the default).
    fn replicate(&self, _seed: u64) -> Result<Vec<crate::data::Dataset>> {
        Err(Error::Invalid(format!(
            "a `{}` fit cannot draw replicates of its data yet, so it cannot be validated",
            self.result().model
        )))
    }
}

/// A file an optimisation writes beside its JSON: its name and its contents.
pub type SideFile = (String, Vec<u8>);

/// A finished optimisation, before it is written.
pub trait Optimised {
    /// The JSON to write.
    ///
    /// # Errors
    /// Serialisation errors.
    fn json(&self) -> Result<serde_json::Value>;
    /// One line saying what was found, for the terminal and the summary table of `all`.
    fn summary(&self) -> String;
    /// Files written beside the JSON besides it ([`Robot::side_outputs`] names them), with
    /// their contents.
    ///
    /// # Errors
    /// Errors building a file's contents.
    fn side_files(&self) -> Result<Vec<SideFile>>;
    /// Draws the report into `dir`.
    ///
    /// # Errors
    /// Output errors.
    fn report(&self, dir: &Path) -> Result<()>;
}

/// A soft robot sorofit can fit, simulate, optimise and report. See the module doc.
pub trait Robot: Sync {
    /// The model's name, as experiment and problem files give it (`model = "snake"`).
    fn name(&self) -> &'static str;

    /// Its parameters: names, units, defaults and ranges.
    fn schema(&self) -> &'static [ParamSpec];

    /// The data kinds [`Robot::fit`] accepts (an experiment with any other is refused before
    /// anything is loaded).
    fn fit_kinds(&self) -> &'static [Kind];

    /// Fits the experiment (its model is this robot, its data kinds among
    /// [`Robot::fit_kinds`]). `progress` is told the evaluations done so far.
    ///
    /// # Errors
    /// Input errors of the experiment and its data; a fit that cannot start.
    fn fit<'a>(
        &self,
        exp: &'a Experiment,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Box<dyn Fitted + 'a>>;

    /// The expected wall time of fitting `exp` on two cores, in seconds: only its order among
    /// jobs matters (`all` starts the longest chain of work first). Never timed, so the plan
    /// depends on the files alone.
    fn fit_cost(&self, exp: &Experiment) -> u32;

    /// The drive variables of its parametric gait, which `simulate` takes as flags.
    fn drive(&self) -> &'static [DriveVar];

    /// The other settings `simulate` takes.
    fn settings(&self) -> &'static [Setting];

    /// Simulates with `params` under `args` and writes the trajectory CSV to `out`, which has
    /// been checked as writable.
    ///
    /// # Errors
    /// Bad arguments (naming the flag) and model errors.
    fn simulate(&self, params: &ParamSet, args: &SimArgs, out: &Path) -> Result<SimReport>;

    /// Writes its synthetic campaign with true parameters `truth` and noise seed `seed` into
    /// `dir`, and returns the files written.
    ///
    /// # Errors
    /// Model and output errors.
    fn synth(&self, truth: &ParamSet, seed: u64, dir: &Path) -> Result<Vec<PathBuf>>;

    /// The objectives a problem file may name (`objective = …`), the default first; empty when
    /// the robot has no optimisation.
    fn objectives(&self) -> &'static [&'static str];

    /// Checks a problem's `[limits]` before anything runs.
    ///
    /// # Errors
    /// [`Error::Config`] naming the limit.
    fn check_problem(&self, problem: &Problem) -> Result<()>;

    /// The files an optimisation of problem `name` writes beside its JSON (so they are checked
    /// before the search, and `all` plans around them).
    fn side_outputs(&self, _name: &str) -> Vec<String> {
        Vec::new()
    }

    /// The points of `problem`'s design (checked by [`Robot::check_problem`]): what its
    /// optimisation evaluates before it refines (a grid, a sample), flattened, which
    /// `sorofit sweep` splits into shards ([`crate::optimise::shard`]).
    ///
    /// # Errors
    /// Limit errors.
    fn design_size(&self, problem: &Problem) -> Result<usize>;

    /// Evaluates the design points `indices` (each below [`Robot::design_size`]), one record
    /// each, in order. `progress` is told the points done so far.
    ///
    /// # Errors
    /// Model errors.
    fn evaluate_design(
        &self,
        problem: &Problem,
        indices: &[usize],
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Vec<Evaluated>>;

    /// Refines from the evaluated `design` (every point of it, by index) to the optimisation's
    /// answer. `progress` is told the evaluations done so far.
    ///
    /// # Errors
    /// Model errors; [`Error::Invalid`] for a design that is not `problem`'s.
    fn optimise_from<'a>(
        &self,
        problem: &'a Problem,
        design: &Design,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Box<dyn Optimised + 'a>>;

    /// The expected wall time of one optimisation, in seconds, as [`Robot::fit_cost`].
    fn optimise_cost(&self) -> u32;
}

impl dyn Robot {
    /// Optimises the actuation for `problem` (checked by [`Robot::check_problem`]): its whole
    /// design evaluated ([`Robot::evaluate_design`]), then refined ([`Robot::optimise_from`]).
    /// Not a method a robot implements, so one process and a sharded sweep merged run the same
    /// two stages and cannot drift apart. `progress` is told the evaluations done so far.
    ///
    /// # Errors
    /// Limit and model errors.
    pub fn optimise<'a>(
        &self,
        problem: &'a Problem,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Box<dyn Optimised + 'a>> {
        let start = std::time::Instant::now();
        let size = self.design_size(problem)?;
        let all: Vec<usize> = (0..size).collect();
        let points = self.evaluate_design(problem, &all, progress)?;
        let design = Design {
            points,
            elapsed_s: start.elapsed().as_secs_f64(),
        };
        self.optimise_from(problem, &design, &|n| progress(size as u64 + n))
    }
}

/// The robots a run knows: the only list of model names. Built-in robots come from
/// `sorofit::robots::registry()`; [`Registry::with`] adds a lab's own.
#[derive(Clone)]
pub struct Registry {
    robots: Vec<&'static dyn Robot>,
}

impl std::fmt::Debug for Registry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.names()).finish()
    }
}

impl Registry {
    /// A registry of `robots`, listed in this order.
    ///
    /// # Panics
    /// When two robots share a name: a programming error of the crate that builds the list.
    pub fn new(robots: Vec<&'static dyn Robot>) -> Registry {
        for (i, r) in robots.iter().enumerate() {
            assert!(
                robots[..i].iter().all(|q| q.name() != r.name()),
                "two robots are named `{}`",
                r.name()
            );
        }
        Registry { robots }
    }

    /// This registry with `robot` added at the end.
    ///
    /// # Panics
    /// When a robot of that name is already registered.
    #[must_use]
    pub fn with(mut self, robot: &'static dyn Robot) -> Registry {
        self.robots.push(robot);
        Registry::new(self.robots)
    }

    /// The robots, in order.
    pub fn iter(&self) -> impl Iterator<Item = &'static dyn Robot> + '_ {
        self.robots.iter().copied()
    }

    /// The robots' names, in order.
    pub fn names(&self) -> Vec<&'static str> {
        self.robots.iter().map(|r| r.name()).collect()
    }

    /// The robot named `name`.
    ///
    /// # Errors
    /// [`Error::UnknownModel`] listing the names known.
    pub fn get(&self, name: &str) -> Result<&'static dyn Robot> {
        self.iter()
            .find(|r| r.name() == name)
            .ok_or_else(|| Error::UnknownModel {
                name: name.to_string(),
                known: self.names().join(", "),
            })
    }

    /// The schemas, for the readers below this layer.
    pub fn catalogue(&self) -> Catalogue {
        Catalogue::new(self.iter().map(|r| (r.name(), r.schema())).collect())
    }

    /// The default parameters of the robot `name`, all fixed.
    ///
    /// # Errors
    /// [`Error::UnknownModel`].
    pub fn defaults(&self, name: &str) -> Result<ParamSet> {
        let r = self.get(name)?;
        ParamSet::from_schema(r.name(), r.schema())
    }

    /// Reads an experiment file and checks its data kinds against what its robot fits.
    ///
    /// # Errors
    /// The reader's errors; [`Error::Config`] naming `data[i].kind` for a kind the robot cannot
    /// fit.
    pub fn read_experiment(&self, path: &Path) -> Result<(Experiment, &'static dyn Robot)> {
        let exp = Experiment::read(path, &self.catalogue())?;
        let robot = self.get(exp.model)?;
        let kinds = robot.fit_kinds();
        if let Some((i, spec)) = exp
            .data
            .iter()
            .enumerate()
            .find(|(_, d)| !kinds.contains(&d.kind))
        {
            return Err(Error::Config {
                path: exp.path.clone(),
                key: format!("data[{i}].kind"),
                message: format!(
                    "model `{}` cannot fit `{}` data (it fits: {})",
                    exp.model,
                    spec.kind,
                    list(kinds.iter().map(ToString::to_string))
                ),
            });
        }
        Ok((exp, robot))
    }

    /// Reads and checks a problem file: every key, the objective against the robot's and
    /// `[limits]` with the robot's own check. Nothing is simulated.
    ///
    /// # Errors
    /// The reader's errors; [`Error::Config`] naming the objective or limit.
    pub fn read_problem(&self, path: &Path) -> Result<(Problem, &'static dyn Robot)> {
        let problem = Problem::read(path, &self.catalogue())?;
        let robot = self.get(problem.model)?;
        let allowed = robot.objectives();
        if allowed.is_empty() {
            return Err(Error::Config {
                path: path.to_path_buf(),
                key: "model".into(),
                message: format!("model `{}` has no optimisation problems", robot.name()),
            });
        }
        if !allowed.contains(&problem.objective.as_str()) {
            return Err(Error::Config {
                path: path.to_path_buf(),
                key: "objective".into(),
                message: format!(
                    "`{}` is not an objective of the {} model (expected: {})",
                    problem.objective,
                    robot.name(),
                    allowed
                        .iter()
                        .map(|o| format!("\"{o}\""))
                        .collect::<Vec<_>>()
                        .join(" or ")
                ),
            });
        }
        robot.check_problem(&problem)?;
        Ok((problem, robot))
    }
}

/// The weighted least-squares route ([`crate::fit::run`]) for a robot whose objective is
/// residuals: fits `objective` to `exp`; its report computes with `figures` everything it shows
/// that the model gives (curves, bands, predictions, simulations) and hands that to `draw`. A
/// robot with a [`crate::fit::Objective`] returns this from [`Robot::fit`].
///
/// `draw` is handed the objective's data blocks (the measured points) and the figures, not the
/// objective, so a report only draws. The figures are computed when the report is asked for,
/// not with the fit, so the refits of `sorofit validate` do not pay for simulations no one
/// draws.
///
/// # Errors
/// The fit's errors.
pub fn least_squares<'a, O: Objective + 'a, F: 'a>(
    exp: &'a Experiment,
    objective: O,
    progress: &(dyn Fn(usize) + Sync),
    figures: fn(&O, &FitOutcome) -> Result<F>,
    draw: fn(&Experiment, &[Block], &FitOutcome, &F, &Path) -> Result<()>,
) -> Result<Box<dyn Fitted + 'a>> {
    let outcome = crate::fit::run(exp, &objective, progress)?;
    Ok(Box::new(LeastSquares {
        exp,
        objective,
        outcome,
        figures,
        draw,
    }))
}

/// A finished least-squares fit ([`least_squares`]).
struct LeastSquares<'a, O, F> {
    exp: &'a Experiment,
    objective: O,
    outcome: FitOutcome,
    figures: fn(&O, &FitOutcome) -> Result<F>,
    draw: fn(&Experiment, &[Block], &FitOutcome, &F, &Path) -> Result<()>,
}

impl<O: Objective, F> Fitted for LeastSquares<'_, O, F> {
    fn result(&self) -> &FitResult {
        &self.outcome.result
    }
    fn json(&self) -> Result<serde_json::Value> {
        serde_json::to_value(&self.outcome.result).map_err(|e| Error::Invalid(e.to_string()))
    }
    fn report(&self, dir: &Path) -> Result<()> {
        let figures = (self.figures)(&self.objective, &self.outcome)?;
        (self.draw)(
            self.exp,
            self.objective.blocks(),
            &self.outcome,
            &figures,
            dir,
        )
    }
    fn replicate(&self, seed: u64) -> Result<Vec<crate::data::Dataset>> {
        use rand::SeedableRng;
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        crate::fit::replicate(&self.objective, &self.outcome, &mut rng)
    }
}

/// A finished optimisation as most robots keep it: the result written as JSON, the search
/// that found it (for the report), and the robot's functions that summarise, draw and add side
/// files.
pub struct Optimum<'a, O, S> {
    /// The problem solved.
    pub problem: &'a Problem,
    /// The result, written as the JSON.
    pub optimum: O,
    /// The search behind it.
    pub search: S,
    /// The one-line summary.
    pub summary: fn(&O) -> String,
    /// Draws the report.
    pub draw: fn(&Problem, &O, &S, &Path) -> Result<()>,
    /// The files written beside the JSON ([`Robot::side_outputs`]).
    pub side: fn(&Problem, &O, &S) -> Result<Vec<SideFile>>,
}

/// For [`Optimum::side`]: no side files.
///
/// # Errors
/// Never.
pub fn no_side_files<O, S>(_: &Problem, _: &O, _: &S) -> Result<Vec<SideFile>> {
    Ok(Vec::new())
}

impl<O: serde::Serialize, S> Optimised for Optimum<'_, O, S> {
    fn json(&self) -> Result<serde_json::Value> {
        serde_json::to_value(&self.optimum).map_err(|e| Error::Invalid(e.to_string()))
    }
    fn summary(&self) -> String {
        (self.summary)(&self.optimum)
    }
    fn side_files(&self) -> Result<Vec<SideFile>> {
        (self.side)(self.problem, &self.optimum, &self.search)
    }
    fn report(&self, dir: &Path) -> Result<()> {
        (self.draw)(self.problem, &self.optimum, &self.search, dir)
    }
}

/// `a, b, c`.
fn list(items: impl Iterator<Item = String>) -> String {
    items.collect::<Vec<_>>().join(", ")
}

/// Refuses a duration and sample interval that cannot work: not positive, over an hour, or more
/// samples of `values` numbers each than a simulation may hold in memory before its CSV is
/// written (4·10⁷ `f64`, 320 MB: 10⁷ samples of the inchworm's four columns).
///
/// # Errors
/// [`Error::Invalid`] naming `--duration` and `--dt`.
pub fn check_duration(d: f64, dt: f64, values: usize) -> Result<()> {
    let most = (MAX_VALUES / values as f64).floor();
    if !(d > 0.0 && d <= 3600.0 && dt > 0.0 && dt.is_finite() && d / dt <= most) {
        return Err(Error::Invalid(format!(
            "--duration {d} s with --dt {dt} s: expected 0 < duration ≤ 3600 s, dt > 0 and at \
             most {most:.0} samples ({values} numbers a sample held in memory), got {:.0}",
            d / dt
        )));
    }
    Ok(())
}

/// Values (samples × numbers a sample) a simulation may hold in memory before its CSV is
/// written.
pub const MAX_VALUES: f64 = 4e7;
