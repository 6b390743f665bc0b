//! `sorofit sweep` and `sorofit merge`: an optimisation's design evaluated in shards, one
//! process (a SLURM array task) each, and the shards' part files combined and refined into the
//! answer `sorofit optimise` gives (the format, the slices and the checks are
//! [`crate::optimise::shard`]'s). sorofit adds no scheduler: the shards are ordinary commands,
//! for whatever runs them (README, "Sweeps on a cluster").

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::bail;
use clap::Args;

use super::bar;
use crate::optimise::shard::{self, OptimisePart, OptimiseParts, PartFile, Shard};
use crate::robot::Registry;
use crate::{io, pipeline, report};

/// `sorofit sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// The problem TOML.
    pub problem: PathBuf,
    /// The slice to evaluate, I/N with 1 ≤ I ≤ N (1-based, as `--shard
    /// $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT` in a job array `--array=1-N`).
    #[arg(long, value_name = "I/N")]
    pub shard: Shard,
    /// Folder of the part files (created if missing); the part is NAME.optimise.I-of-N.json.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// `sorofit merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The folder of part files `sorofit sweep` wrote (every *.json in it is read as a part).
    pub dir: PathBuf,
    /// Output JSON; its folder must exist (the rolling model's schedule CSV goes beside it).
    #[arg(long)]
    pub out: PathBuf,
    /// Report folder (default: reports/NAME; created if missing). The parent's index.html is
    /// rebuilt; one sorofit did not write is never overwritten.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// Evaluates one shard of a problem's design and writes its part file.
///
/// # Errors
/// Problem-file and model errors; output errors, the folder checked before the evaluation.
pub fn sweep(args: &SweepArgs, robots: &Registry, quiet: bool) -> anyhow::Result<ExitCode> {
    let (problem, robot) = robots.read_problem(&args.problem)?;
    io::check_output_dir(&args.out)?;
    let path = args
        .out
        .join(OptimisePart::file_name(&problem.name, args.shard));
    let size = robot.design_size(&problem)?;
    let indices = args.shard.points(size);
    let pb = bar(
        quiet,
        indices.len() as u64,
        &format!("{} shard {}", problem.name, args.shard),
    );
    let start = Instant::now();
    let points = robot.evaluate_design(&problem, &indices, &|n| pb.set_position(n))?;
    let elapsed = start.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let part = OptimisePart::new(&problem, args.shard, size, &indices, points, elapsed)?;
    io::write_json(&part, &path)?;
    say!(
        "{}: shard {} evaluated {} of {size} design points in {elapsed:.1} s",
        problem.name,
        args.shard,
        indices.len()
    );
    say!("wrote {}", path.display());
    Ok(ExitCode::SUCCESS)
}

/// Combines the part files in `args.dir` by their kind and writes the result.
///
/// # Errors
/// The checks of [`shard::read_parts`] and of the kind's merge; output errors.
pub fn merge(args: &MergeArgs, robots: &Registry, quiet: bool) -> anyhow::Result<ExitCode> {
    let parts = shard::read_parts(&args.dir)?;
    match parts.first().map(|p| p.kind.as_str()) {
        Some(shard::OPTIMISE) => merge_optimise(args, &parts, robots, quiet),
        other => bail!(
            "{}: cannot merge parts of kind {other:?} (this sorofit merges: {})",
            args.dir.display(),
            shard::KINDS.join(", ")
        ),
    }
}

/// Merges an optimisation's parts: the design assembled, then refined and written as
/// `sorofit optimise` writes its answer.
fn merge_optimise(
    args: &MergeArgs,
    parts: &[PartFile],
    robots: &Registry,
    quiet: bool,
) -> anyhow::Result<ExitCode> {
    let sweep = OptimiseParts::new(&args.dir, parts)?;
    let problem = sweep.problem();
    if !problem.is_file() {
        bail!(
            "{}: the parts' problem file {} is not there (its path is as given to `sorofit \
             sweep`: run merge from the folder the sweep ran in)",
            args.dir.display(),
            problem.display()
        );
    }
    let pb = bar(quiet, 0, &format!("refining {}", problem.display()));
    let outputs = pipeline::Outputs {
        json: Some(&args.out),
        report: args.report.as_deref(),
        root: Path::new("reports"),
    };
    let run = pipeline::optimise_with(&problem, robots, outputs, |problem, robot| {
        let design = sweep.design(problem, robot.design_size(problem)?)?;
        let done = design.points.len() as u64;
        robot.optimise_from(problem, &design, &|n| pb.set_position(done + n))
    })?;
    pb.finish_and_clear();
    report::write_index(pipeline::index_folder(&run.report))?;
    say!("{}: {}", run.name, run.summary);
    say!(
        "merged {} parts of {}; wrote {} and {}/",
        parts.len(),
        args.dir.display(),
        run.json.display(),
        run.report.display()
    );
    Ok(ExitCode::SUCCESS)
}
