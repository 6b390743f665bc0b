//! The jobs the CLI runs, as library functions: fit an experiment file, optimise a problem file,
//! simulate a model, and the whole `all` run. Each dispatches on the model name and writes its
//! outputs atomically.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::fit::{self, FitResult};
use crate::io::write_atomic;
use crate::optimise::{self, Problem};
use crate::report;

/// Where a fit wrote its outputs.
#[derive(Debug, Clone)]
pub struct FitRun {
    /// The result (also in `json`).
    pub result: FitResult,
    /// The fit JSON.
    pub json: PathBuf,
    /// The report folder, when one was written.
    pub report: Option<PathBuf>,
}

/// `fits/NAME.json` beside the experiment file.
pub fn default_json(toml: &Path, name: &str) -> PathBuf {
    toml.parent()
        .unwrap_or(Path::new("."))
        .join(format!("{name}.json"))
}

/// Fits one experiment file, writes its JSON and (unless `report_dir` is `None`) its report.
///
/// # Errors
/// Any input error of the experiment or its datasets; output errors.
pub fn fit_file(
    path: &Path,
    out: Option<&Path>,
    report_dir: Option<&Path>,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<FitRun> {
    let exp = Experiment::read(path)?;
    let json = out.map_or_else(|| default_json(path, &exp.name), Path::to_path_buf);
    let (result, report) = match exp.model {
        "inchworm" => {
            let obj = fit::inchworm::InchwormObjective::new(&exp)?;
            let outcome = fit::run(&exp, &obj, progress)?;
            fit::write_json(&outcome.result, &json)?;
            let rep = match report_dir {
                Some(dir) => {
                    report::inchworm::fit_report(&exp, &obj, &outcome, dir)?;
                    Some(dir.to_path_buf())
                }
                None => None,
            };
            (outcome.result, rep)
        }
        "snake" => {
            let obj = fit::snake::SnakeObjective::new(&exp)?;
            let outcome = fit::run(&exp, &obj, progress)?;
            fit::write_json(&outcome.result, &json)?;
            let rep = match report_dir {
                Some(dir) => {
                    report::snake::fit_report(&exp, &obj, &outcome, dir)?;
                    Some(dir.to_path_buf())
                }
                None => None,
            };
            (outcome.result, rep)
        }
        "rolling" => {
            let (result, cubic, sets) = fit::bending::fit(&exp)?;
            fit::write_json(&result, &json)?;
            let rep = match report_dir {
                Some(dir) => {
                    report::rolling::bending_report(&exp, &result, &cubic, &sets, dir)?;
                    Some(dir.to_path_buf())
                }
                None => None,
            };
            (result, rep)
        }
        other => {
            return Err(Error::Config {
                path: path.to_path_buf(),
                key: "model".into(),
                message: format!("fitting model `{other}` is not implemented yet"),
            })
        }
    };
    Ok(FitRun {
        result,
        json,
        report,
    })
}

/// Where an optimisation wrote its outputs, and a one-line summary of its answer.
#[derive(Debug, Clone)]
pub struct OptRun {
    /// The JSON written.
    pub json: PathBuf,
    /// The report folder, when written.
    pub report: Option<PathBuf>,
    /// Human summary of the optimum.
    pub summary: String,
}

/// Optimises one problem file and writes its JSON (and report).
///
/// # Errors
/// Problem-file and model errors; output errors.
pub fn optimise_file(
    path: &Path,
    out: Option<&Path>,
    report_dir: Option<&Path>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<OptRun> {
    let problem = Problem::read(path)?;
    let json = out.map_or_else(|| default_json(path, &problem.name), Path::to_path_buf);
    match problem.model {
        "inchworm" => {
            let (opt, search) = optimise::inchworm::optimise(&problem, progress)?;
            let mut text =
                serde_json::to_string_pretty(&opt).map_err(|e| Error::Invalid(e.to_string()))?;
            text.push('\n');
            write_atomic(&json, text.as_bytes())?;
            if let Some(dir) = report_dir {
                report::inchworm::optimum_report(&problem, &opt, &search, dir)?;
            }
            let s = &opt.predicted.speed;
            Ok(OptRun {
                json,
                report: report_dir.map(Path::to_path_buf),
                summary: format!(
                    "{:.2} kV, {:.2} Hz, duty {:.2}: {:.1}{} mm/s, {:.1} mW",
                    opt.schedule.voltage.value,
                    opt.schedule.frequency.value,
                    opt.schedule.duty.value,
                    s.value,
                    s.stderr.map_or(String::new(), |e| format!(" ± {e:.1}")),
                    opt.predicted.power.value
                ),
            })
        }
        "snake" => {
            let (opt, search) = optimise::snake::optimise(&problem, progress)?;
            let mut text =
                serde_json::to_string_pretty(&opt).map_err(|e| Error::Invalid(e.to_string()))?;
            text.push('\n');
            write_atomic(&json, text.as_bytes())?;
            if let Some(dir) = report_dir {
                report::snake::optimum_report(&problem, &opt, &search, dir)?;
            }
            let s = &opt.predicted.speed;
            Ok(OptRun {
                json,
                report: report_dir.map(Path::to_path_buf),
                summary: format!(
                    "{:.3} Hz, {:.2} psi, lag {:.2} rad: {:.1}{} mm/s, drift {:.3} rad",
                    opt.schedule.frequency.value,
                    opt.schedule.pressure.value,
                    opt.schedule.phase_lag.value,
                    s.value,
                    s.stderr.map_or(String::new(), |e| format!(" ± {e:.1}")),
                    opt.predicted.heading_drift.value
                ),
            })
        }
        other => Err(Error::Config {
            path: path.to_path_buf(),
            key: "model".into(),
            message: format!("optimising model `{other}` is not implemented yet"),
        }),
    }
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
