//! `sorofit all`: every experiment and problem file of a folder, several jobs at once, with one
//! progress line a job and a summary table.

use std::path::Path;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{bail, Context};
use indicatif::{MultiProgress, ProgressDrawTarget};

use super::styled;
use crate::robot::Registry;
use crate::{io, pipeline, report};

/// `sorofit all`: every job is run even when another fails, so one bad file does not hide the
/// other results; each failure is a row of the summary table with its error.
///
/// The jobs run several at once ([`pipeline::run_plan`]); each shows one line on stderr while
/// it runs, under a bar of the jobs done. The table is printed at the end, its rows in the
/// order of the files whatever order the jobs ended in, and the index is rebuilt once, when
/// every job has ended.
pub(super) fn all(
    fits: &Path,
    reports: &Path,
    robots: &Registry,
    quiet: bool,
) -> anyhow::Result<ExitCode> {
    io::check_output_dir(reports)?;
    report::check_index(reports)?;
    let exps = pipeline::toml_files(fits)?;
    let opt_dir = fits.join("optimise");
    let problems = if opt_dir.is_dir() {
        pipeline::toml_files(&opt_dir)?
    } else {
        Vec::new()
    };
    if exps.is_empty() && problems.is_empty() {
        bail!("{}: no *.toml experiment or problem files", fits.display());
    }
    let outputs = pipeline::Outputs {
        json: None,
        report: None,
        root: reports,
    };
    let jobs = exps
        .into_iter()
        .map(pipeline::Job::Fit)
        .chain(problems.into_iter().map(pipeline::Job::Optimise))
        .collect();
    let plan = pipeline::Plan::new(jobs, robots, outputs);
    let total = plan.jobs.len();
    let multi = if quiet {
        MultiProgress::with_draw_target(ProgressDrawTarget::hidden())
    } else {
        MultiProgress::with_draw_target(ProgressDrawTarget::stderr())
    };
    let overall = multi.add(styled(total as u64, "sorofit all"));
    overall.enable_steady_tick(Duration::from_millis(200));
    /// A job's row, and whether it failed or did not converge.
    struct Row {
        text: String,
        failed: bool,
        unconverged: bool,
    }
    let run = |j: usize| -> Row {
        let job = &plan.jobs[j];
        let file = job.file();
        let what = match job {
            pipeline::Job::Fit(_) => "fitting",
            pipeline::Job::Optimise(_) => "optimising",
        };
        // Each running job's own line, above the overall bar.
        let line = multi.insert_before(&overall, styled(0, &format!("{what} {}", file.display())));
        line.enable_steady_tick(Duration::from_millis(200));
        let result = match job {
            pipeline::Job::Fit(_) => {
                pipeline::fit_file(file, robots, outputs, &|n| line.set_position(n as u64)).map(
                    |run| Row {
                        text: format!(
                            "{:<24} {:<9} fit       {:<28} rmse {:.3}, {} warnings",
                            run.result.name,
                            run.result.model,
                            run.result.termination,
                            run.result.rmse,
                            run.result.warnings.len()
                        ),
                        failed: false,
                        unconverged: !run.result.converged,
                    },
                )
            }
            pipeline::Job::Optimise(_) => {
                pipeline::optimise_file(file, robots, outputs, &|n| line.set_position(n)).map(
                    |run| Row {
                        text: format!("{:<24} {:<9} optimise  {}", run.name, "", run.summary),
                        failed: false,
                        unconverged: false,
                    },
                )
            }
        };
        line.finish_and_clear();
        multi.remove(&line);
        overall.inc(1);
        result.unwrap_or_else(|e| {
            // The whole message (a TOML error draws its line and a caret) goes to stderr, the
            // table keeps one line a job. `suspend` keeps it off the progress lines.
            multi.suspend(|| eprintln!("error: {e}"));
            let stem = file.file_name().map_or_else(
                || file.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            );
            let msg = e.to_string();
            let first = msg.lines().next().unwrap_or_default();
            let more = if msg.lines().nth(1).is_some() {
                " …"
            } else {
                ""
            };
            let job = match job {
                pipeline::Job::Fit(_) => "fit",
                pipeline::Job::Optimise(_) => "optimise",
            };
            Row {
                text: format!("{stem:<24} {:<9} {job:<9} FAILED: {first}{more}", ""),
                failed: true,
                unconverged: false,
            }
        })
    };
    let rows = pipeline::run_plan(&plan, &run);
    // Every job may have failed before writing anything; the index then says "No results".
    std::fs::create_dir_all(reports).with_context(|| format!("{}", reports.display()))?;
    report::write_index(reports)?;
    overall.finish_and_clear();
    say!("{:<24} {:<9} {:<9} result", "name", "model", "job");
    for r in &rows {
        say!("{}", r.text);
    }
    say!("reports: {}", reports.join("index.html").display());
    let failed = rows.iter().filter(|r| r.failed).count();
    Ok(if failed > 0 {
        eprintln!("error: {failed} of {total} jobs failed (rows marked FAILED above)");
        ExitCode::from(2)
    } else if rows.iter().any(|r| r.unconverged) {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
