//! The jobs the CLI runs, as library functions: fit an experiment file, optimise a problem file,
//! and the plan by which the `all` command (in the CLI, which owns its progress display and
//! summary table) runs every file of a folder, several at once ([`Plan`], [`run_plan`]). Each job
//! finds its robot in the [`Registry`] by the model its file names, checks where it will write
//! before the work starts (a bad `--out` must not cost an hour's optimisation), has the robot
//! compute, and writes the outputs through [`crate::io`].

use std::path::{Component, Path, PathBuf};
use std::sync::{Condvar, Mutex, PoisonError};
use std::time::Duration;

use crate::error::{Error, Result};
use crate::fit::FitResult;
use crate::io::write_json;
use crate::optimise::Problem;
use crate::report;
use crate::robot::{Optimised, Registry, Robot};

/// Where a fit wrote its outputs.
#[derive(Debug, Clone)]
pub struct FitRun {
    /// The result (also in `json`).
    pub result: FitResult,
    /// The fit JSON.
    pub json: PathBuf,
    /// The report folder.
    pub report: PathBuf,
}

/// `fits/NAME.json` beside the experiment file.
pub fn default_json(toml: &Path, name: &str) -> PathBuf {
    toml.parent()
        .unwrap_or(Path::new("."))
        .join(format!("{name}.json"))
}

/// Where a job writes: its JSON (default `NAME.json` beside the TOML) and its report folder
/// (default `root/NAME`). The defaults need the name inside the file, so the job, which reads
/// the file anyway, resolves them.
#[derive(Debug, Clone, Copy)]
pub struct Outputs<'a> {
    /// `--out`.
    pub json: Option<&'a Path>,
    /// `--report`.
    pub report: Option<&'a Path>,
    /// The folder of reports (and of `index.html`).
    pub root: &'a Path,
}

impl Outputs<'_> {
    /// The JSON path and report folder of a job, checked: the JSON's folder exists and the path
    /// is no folder, the report folder can be made, and the index beside it is sorofit's own.
    fn resolve(&self, toml: &Path, name: &str) -> Result<(PathBuf, PathBuf)> {
        let json = self
            .json
            .map_or_else(|| default_json(toml, name), Path::to_path_buf);
        let report = self
            .report
            .map_or_else(|| self.root.join(name), Path::to_path_buf);
        crate::io::check_output_file(&json)?;
        crate::io::check_output_dir(&report)?;
        report::check_index(index_folder(&report))?;
        Ok((json, report))
    }
}

/// The folder whose `index.html` lists the report folder `report`: its parent, or the current
/// folder for a bare name such as `--report rep` (whose parent is the empty path).
pub fn index_folder(report: &Path) -> &Path {
    match report.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Fits one experiment file with the robot it names in `robots`, and writes its JSON and its
/// report.
///
/// # Errors
/// Any input error of the experiment or its datasets; output errors, the paths checked before
/// the fit starts.
pub fn fit_file(
    path: &Path,
    robots: &Registry,
    outputs: Outputs,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<FitRun> {
    let (exp, robot) = robots.read_experiment(path)?;
    let (json, report) = outputs.resolve(path, &exp.name)?;
    let fitted = robot.fit(&exp, progress)?;
    write_json(&fitted.json()?, &json)?;
    fitted.report(&report)?;
    Ok(FitRun {
        result: fitted.result().clone(),
        json,
        report,
    })
}

/// Where a validation wrote its outputs, and what it found.
#[derive(Debug, Clone)]
pub struct ValidateRun {
    /// The coverages (also in `json`).
    pub validation: crate::validate::Validation,
    /// The validation JSON.
    pub json: PathBuf,
    /// The report folder.
    pub report: PathBuf,
}

/// Validates the intervals of one experiment file's fit with `replicates` synthetic replicates
/// seeded by `seed` ([`crate::validate`]), and writes its JSON (default
/// `NAME_validation.json` beside the experiment) and report (default `root/NAME_validation`).
///
/// # Errors
/// As [`fit_file`], and [`crate::validate::validate`]'s.
pub fn validate_file(
    path: &Path,
    robots: &Registry,
    outputs: Outputs,
    (replicates, seed): (usize, u64),
    progress: &(dyn Fn(usize) + Sync),
) -> Result<ValidateRun> {
    let (exp, robot) = robots.read_experiment(path)?;
    let (json, report) = outputs.resolve(path, &format!("{}_validation", exp.name))?;
    let validation = crate::validate::validate(&exp, robot, replicates, seed, progress)?;
    write_json(&validation, &json)?;
    report::validation::write(&validation, &report)?;
    Ok(ValidateRun {
        validation,
        json,
        report,
    })
}

/// Where an optimisation wrote its outputs, and a one-line summary of its answer.
#[derive(Debug, Clone)]
pub struct OptRun {
    /// The problem's name.
    pub name: String,
    /// The JSON written.
    pub json: PathBuf,
    /// The report folder.
    pub report: PathBuf,
    /// Human summary of the optimum.
    pub summary: String,
}

/// Optimises one problem file with the robot it names in `robots`, and writes its JSON, the
/// robot's side files beside it and its report.
///
/// # Errors
/// Problem-file and model errors; output errors, the paths checked before the search starts.
pub fn optimise_file(
    path: &Path,
    robots: &Registry,
    outputs: Outputs,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<OptRun> {
    optimise_with(path, robots, outputs, |problem, robot| {
        robot.optimise(problem, progress)
    })
}

/// [`optimise_file`] with the optimisation given: `run` computes it from the problem read and
/// its robot, after the outputs are checked (`sorofit merge` refines a sharded sweep's design).
///
/// # Errors
/// As [`optimise_file`], and the errors of `run`.
pub fn optimise_with(
    path: &Path,
    robots: &Registry,
    outputs: Outputs,
    run: impl for<'a> FnOnce(&'a Problem, &'static dyn Robot) -> Result<Box<dyn Optimised + 'a>>,
) -> Result<OptRun> {
    let (problem, robot) = robots.read_problem(path)?;
    let (json, report) = outputs.resolve(path, &problem.name)?;
    let side = robot.side_outputs(&problem.name);
    if !side.is_empty() {
        // The side files go beside the JSON, so they are checked before the search too; a JSON
        // written in place (`--out /dev/null`) has no folder of results to put them in.
        if std::fs::metadata(&json).is_ok_and(|m| !m.is_file()) {
            return Err(Error::Io {
                path: json,
                message: format!(
                    "a {} optimisation also writes {} beside its JSON: --out must be a file path",
                    robot.name(),
                    robot.side_outputs("NAME").join(", ")
                ),
            });
        }
        for name in &side {
            crate::io::check_output_file(&json.with_file_name(name))?;
        }
    }
    let optimised = run(&problem, robot)?;
    for (name, bytes) in optimised.side_files()? {
        crate::io::write_atomic(&json.with_file_name(name), &bytes)?;
    }
    write_json(&optimised.json()?, &json)?;
    optimised.report(&report)?;
    Ok(OptRun {
        summary: optimised.summary(),
        name: problem.name.clone(),
        json,
        report,
    })
}

/// The `*.toml` files directly in `dir`, sorted (so `all` runs in a stable order).
///
/// # Errors
/// [`Error::Io`] when `dir` cannot be read.
pub fn toml_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, &e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml") && p.is_file())
        .collect();
    v.sort();
    Ok(v)
}

/// One job of `all`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Job {
    /// Fit this experiment file.
    Fit(PathBuf),
    /// Optimise this problem file.
    Optimise(PathBuf),
}

impl Job {
    /// The file the job runs.
    pub fn file(&self) -> &Path {
        match self {
            Job::Fit(p) | Job::Optimise(p) => p,
        }
    }
}

/// How `all` runs its jobs: which must wait for which, and in which order the ready ones start.
///
/// Jobs are independent unless they touch the same file: an optimisation reads the fit JSON its
/// problem file names (`fit = "../snake.json"`), which a fit job of the same run writes, and two
/// jobs of one name write the same report folder. Such a pair runs one after the other, in the
/// order of [`Plan::jobs`] (every fit, then every optimisation, each sorted by file name: the order
/// `all` ran them in one at a time), so every job reads and leaves what it did then.
///
/// Of the jobs ready to start, the one with the longest chain of expected work ahead of it
/// starts first (its own expected cost plus that of the longest chain of jobs waiting for it), so
/// that a long job does not start last and leave a core idle at the end. The expected costs are
/// fixed (the robot's [`crate::robot::Robot::fit_cost`] and
/// [`crate::robot::Robot::optimise_cost`]), never timed, so the order depends on the files alone.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The jobs, in the order of the summary table.
    pub jobs: Vec<Job>,
    /// For each job, the earlier jobs it must wait for.
    pub after: Vec<Vec<usize>>,
    /// The jobs by priority, highest first.
    pub priority: Vec<usize>,
}

/// What planning needs to know of a job file; read cheaply and leniently (a file that cannot be
/// read plans as touching nothing and fails with its own error when the job runs).
#[derive(Debug, Default)]
struct Outline {
    /// Files and folders written.
    writes: Vec<PathBuf>,
    /// Files read that another job may write.
    reads: Vec<PathBuf>,
    /// The robot's expected cost of the job ([`crate::robot::Robot::fit_cost`]).
    cost: u32,
}

/// `path` with `.` and `..` removed lexically, made absolute against the current folder, so
/// that two spellings of one file compare equal (`fits/optimise/../snake.json`).
fn normal(path: &Path) -> PathBuf {
    let mut out = std::env::current_dir().unwrap_or_default();
    if path.is_absolute() {
        out = PathBuf::new();
    }
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out
}

fn outline(job: &Job, robots: &Registry, outputs: Outputs) -> Outline {
    let report = |name: &str| normal(&outputs.root.join(name));
    match job {
        Job::Fit(path) => {
            let Ok((exp, robot)) = robots.read_experiment(path) else {
                return Outline::default();
            };
            Outline {
                writes: vec![normal(&default_json(path, &exp.name)), report(&exp.name)],
                reads: Vec::new(),
                cost: robot.fit_cost(&exp),
            }
        }
        Job::Optimise(path) => {
            let table = std::fs::read_to_string(path)
                .ok()
                .and_then(|t| t.parse::<toml::Table>().ok())
                .unwrap_or_default();
            let key = |k: &str| table.get(k).and_then(|v| v.as_str());
            let robot = key("model").and_then(|m| robots.get(m).ok());
            let mut o = Outline {
                cost: robot.map_or(1, |r| r.optimise_cost()),
                ..Outline::default()
            };
            if let Some(name) = key("name") {
                let json = default_json(path, name);
                o.writes = vec![normal(&json), report(name)];
                for side in robot.map(|r| r.side_outputs(name)).unwrap_or_default() {
                    o.writes.push(normal(&json.with_file_name(side)));
                }
            }
            if let Some(fit) = key("fit") {
                o.reads
                    .push(normal(&path.parent().unwrap_or(Path::new(".")).join(fit)));
            }
            o
        }
    }
}

impl Plan {
    /// Plans `jobs` (in the order of the summary table), whose outputs go where `outputs` says.
    pub fn new(jobs: Vec<Job>, robots: &Registry, outputs: Outputs) -> Plan {
        let outlines: Vec<Outline> = jobs.iter().map(|j| outline(j, robots, outputs)).collect();
        let meets = |a: &[PathBuf], b: &[PathBuf]| a.iter().any(|p| b.contains(p));
        let after: Vec<Vec<usize>> = (0..jobs.len())
            .map(|j| {
                let b = &outlines[j];
                (0..j)
                    .filter(|&i| {
                        let a = &outlines[i];
                        meets(&a.writes, &b.writes)
                            || meets(&a.writes, &b.reads)
                            || meets(&a.reads, &b.writes)
                    })
                    .collect()
            })
            .collect();
        // The chain of work from each job on, latest jobs first (a job waits only for earlier
        // ones, so its waiters' chains are known when it is reached).
        let mut chain: Vec<u32> = outlines.iter().map(|o| o.cost).collect();
        for j in (0..jobs.len()).rev() {
            for &i in &after[j] {
                chain[i] = chain[i].max(outlines[i].cost + chain[j]);
            }
        }
        let mut priority: Vec<usize> = (0..jobs.len()).collect();
        // Stable: equal chains keep the table's order.
        priority.sort_by_key(|&j| std::cmp::Reverse(chain[j]));
        Plan {
            jobs,
            after,
            priority,
        }
    }
}

/// Runs every job of `plan` with `run` (given the job's index), as many at once as rayon has
/// threads, and returns the results in the order of [`Plan::jobs`].
///
/// Each thread of rayon's pool takes the next ready job by priority and runs it; the jobs'
/// own parallel loops share the same pool, so the machine is never asked for more threads than
/// it has, and a thread that finds no job ready (all wait for running ones) helps with the
/// running jobs' parallel work instead. With one thread the jobs run one by one, in priority
/// order.
pub fn run_plan<R: Send>(plan: &Plan, run: &(dyn Fn(usize) -> R + Sync)) -> Vec<R> {
    /// Jobs started and jobs done.
    struct State {
        started: Vec<bool>,
        done: Vec<bool>,
    }
    let n = plan.jobs.len();
    let state = Mutex::new(State {
        started: vec![false; n],
        done: vec![false; n],
    });
    let changed = Condvar::new();
    let results: Vec<Mutex<Option<R>>> = (0..n).map(|_| Mutex::new(None)).collect();
    let lock = || state.lock().unwrap_or_else(PoisonError::into_inner);
    // The next job to start, marked started; `Err(true)` when none is ready yet, `Err(false)`
    // when every job has started.
    let next = |st: &mut State| -> std::result::Result<usize, bool> {
        let ready = plan
            .priority
            .iter()
            .copied()
            .find(|&j| !st.started[j] && plan.after[j].iter().all(|&i| st.done[i]));
        match ready {
            Some(j) => {
                st.started[j] = true;
                Ok(j)
            }
            None => Err(st.started.iter().any(|s| !s)),
        }
    };
    let worker = || loop {
        let got = next(&mut lock());
        match got {
            Ok(j) => {
                let r = run(j);
                *results[j].lock().unwrap_or_else(PoisonError::into_inner) = Some(r);
                lock().done[j] = true;
                changed.notify_all();
            }
            Err(false) => break,
            Err(true) => {
                // Help the running jobs; wait for one to end when they have nothing to share.
                if rayon::yield_now() != Some(rayon::Yield::Executed) {
                    let st = lock();
                    let _ = changed.wait_timeout(st, Duration::from_millis(5));
                }
            }
        }
    };
    let threads = rayon::current_num_threads().clamp(1, n.max(1));
    // Exactly one loop per thread: a thread waiting inside a job's parallel loop then only
    // ever takes that loop's (short) pieces of work, never a whole other job, which would hold
    // up the job below it on its stack until it finished.
    rayon::scope(|s| {
        for _ in 0..threads {
            s.spawn(|_| worker());
        }
    });
    results
        .into_iter()
        .map(|r| {
            r.into_inner()
                .unwrap_or_else(PoisonError::into_inner)
                .expect("every job of the plan ran")
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped files' plan, and a job's index by file stem.
    fn shipped() -> (Plan, impl Fn(&str) -> usize) {
        let fits = toml_files(Path::new("fits")).unwrap();
        let problems = toml_files(Path::new("fits/optimise")).unwrap();
        let jobs: Vec<Job> = fits
            .into_iter()
            .map(Job::Fit)
            .chain(problems.into_iter().map(Job::Optimise))
            .collect();
        let stems: Vec<String> = jobs
            .iter()
            .map(|j| j.file().file_stem().unwrap().to_string_lossy().into_owned())
            .collect();
        let outputs = Outputs {
            json: None,
            report: None,
            root: Path::new("reports"),
        };
        let plan = Plan::new(jobs, &crate::robots::registry(), outputs);
        (plan, move |s: &str| {
            stems.iter().position(|x| x == s).unwrap()
        })
    }

    #[test]
    fn an_optimisation_waits_for_the_fit_it_reads_and_independent_jobs_for_nothing() {
        let (plan, at) = shipped();
        let after = |s: &str| &plan.after[at(s)];
        assert_eq!(after("inchworm_fastest"), &[at("inchworm")]);
        assert_eq!(after("snake_fastest"), &[at("snake")]);
        assert_eq!(after("rolling_fastest"), &[at("rolling_contact")]);
        assert_eq!(after("rolling_steepest"), &[at("rolling_contact")]);
        for s in ["inchworm", "marchese_pleated", "snake", "snake_frechet"] {
            assert!(after(s).is_empty(), "{s}: {:?}", after(s));
        }
    }

    #[test]
    fn the_longest_chain_of_work_starts_first_and_the_closed_form_fits_last() {
        let (plan, at) = shipped();
        // The contact fit and the two schedule searches that wait for it: 20 + 20 s.
        assert_eq!(plan.priority[0], at("rolling_contact"));
        let rank = |s: &str| plan.priority.iter().position(|&j| j == at(s)).unwrap();
        assert!(rank("snake_frechet") < rank("rolling_fastest"));
        assert!(rank("snake") < rank("snake_fastest"));
        for light in [
            "inchworm",
            "marchese_pleated",
            "marchese_ribbed",
            "rolling_bending",
        ] {
            assert!(rank(light) > rank("snake_fastest"), "{light}");
        }
    }

    #[test]
    fn two_jobs_of_one_name_run_one_after_the_other() {
        let dir = tempfile::tempdir().unwrap();
        let text = std::fs::read_to_string("fits/inchworm.toml").unwrap();
        for f in ["a.toml", "b.toml"] {
            std::fs::write(dir.path().join(f), &text).unwrap();
        }
        let reports = dir.path().join("reports");
        let outputs = Outputs {
            json: None,
            report: None,
            root: &reports,
        };
        let jobs = toml_files(dir.path())
            .unwrap()
            .into_iter()
            .map(Job::Fit)
            .collect();
        let plan = Plan::new(jobs, &crate::robots::registry(), outputs);
        assert_eq!(plan.after, [vec![], vec![0]]);
        let order = Mutex::new(Vec::new());
        let ran = run_plan(&plan, &|j| {
            order.lock().unwrap().push(j);
            j * 10
        });
        assert_eq!(ran, [0, 10]);
        assert_eq!(order.into_inner().unwrap(), [0, 1]);
    }
}
