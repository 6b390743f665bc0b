//! The command line: argument structs (clap derive), the flags each robot declares, and the
//! handlers.
//!
//! [`main`] is the whole `sorofit` program for a [`Registry`] of robots: the binary runs it on
//! the built-in ones, and a lab's own crate runs it with its robot added, so that every command
//! works on that robot too (see README, "Adding your robot"). `simulate`'s model-specific flags
//! are not written here: they are the registered robots' drive variables and settings
//! ([`crate::robot::Robot::drive`], [`crate::robot::Robot::settings`]), added to the parser at start-up with their units in
//! `--help`; a flag the chosen robot does not declare is refused.
//!
//! Handlers return the process exit code: 0 success, 1 finished without converging, 2 bad input,
//! usage or a failed write (errors are mapped to 2 by [`main`]).

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{anyhow, bail, Context};
use clap::{Args, FromArgMatches, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::data::{self, Kind, LoadOptions};
use crate::fit::FitResult;
use crate::params::ParamSet;
use crate::robot::{Registry, SimArgs};
use crate::{io, pipeline, report};

/// `println!` that returns a failed write as an error (`?` in a function returning
/// `anyhow::Result`); see [`say`].
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::cli::say(format_args!($($arg)*))?
    };
}

// After `say!`, which they use (macros are in scope from their definition on).
mod all;
mod shard;
mod simulate;

pub use simulate::{simulate_flags, SimFlag};

/// Prints one line on stdout.
///
/// A write that fails (`> /dev/full`, a full disk) is an error: the user asked for that output.
/// A reader that stops listening (`sorofit … | head`: EPIPE) is not: the rest of the output is
/// dropped and the exit code stays the job's, as its files have been written by then.
///
/// # Errors
/// Any write error but a broken pipe.
pub fn say(args: std::fmt::Arguments) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    let written = out
        .write_fmt(args)
        .and_then(|()| out.write_all(b"\n"))
        .and_then(|()| out.flush());
    match written {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(anyhow!("writing to standard output: {e}"))
        }
        _ => Ok(()),
    }
}

/// Calibrated models and better gaits for soft robots.
#[derive(Debug, Parser)]
#[command(name = "sorofit", version, about)]
pub struct Cli {
    /// No progress bars.
    #[arg(long, short, global = true)]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Check a lab CSV file and summarise it.
    Check {
        /// The CSV file.
        file: PathBuf,
        /// com-track, force-span, free-bending or speed-sweep.
        #[arg(long)]
        kind: Kind,
        /// Numbers use a decimal comma (delimiter `;` or tab).
        #[arg(long)]
        decimal_comma: bool,
    },
    /// Fit an experiment file: writes NAME.json beside the TOML (or --out) and reports/NAME/ (or
    /// --report).
    ///
    /// Also rebuilds the index.html of the report folder's parent (never one sorofit did not
    /// write). Exit 1 when the fit did not converge.
    Fit {
        /// The experiment TOML.
        experiment: PathBuf,
        /// Output JSON (default: NAME.json beside the TOML); its folder must exist.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Report folder (default: reports/NAME; created if missing). The parent's index.html
        /// is rebuilt; one sorofit did not write is never overwritten.
        #[arg(long)]
        report: Option<PathBuf>,
    },
    /// Check a fit's intervals: refit N synthetic replicates drawn from the fitted model and
    /// report how often each interval method holds the value the replicates were drawn from.
    ///
    /// Writes NAME_validation.json beside the TOML (or --out) and reports/NAME_validation/ (or
    /// --report). Exit 1 when a reported 95 % interval under-covers.
    Validate {
        /// The experiment TOML.
        experiment: PathBuf,
        /// Replicates to draw and refit (200 gives each coverage to about ±3 %).
        #[arg(long)]
        replicates: usize,
        /// Seed of the replicates' noise (replicate r's seed is derived from it).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output JSON (default: NAME_validation.json beside the TOML); its folder must exist.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Report folder (default: reports/NAME_validation; created if missing).
        #[arg(long)]
        report: Option<PathBuf>,
    },
    /// Simulate a model and write its trajectory as CSV.
    Simulate(SimulateArgs),
    /// Optimise actuation for a problem file: writes NAME.json beside the TOML (or --out) and
    /// reports/NAME/ (or --report).
    ///
    /// The JSON holds the best schedule and its predicted performance; the rolling model also
    /// writes that schedule as a CSV beside the JSON. Also rebuilds the index.html of the report
    /// folder's parent (never one sorofit did not write).
    Optimise {
        /// The problem TOML.
        problem: PathBuf,
        /// Output JSON (default: NAME.json beside the TOML); its folder must exist.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Report folder (default: reports/NAME; created if missing). The parent's index.html
        /// is rebuilt; one sorofit did not write is never overwritten.
        #[arg(long)]
        report: Option<PathBuf>,
    },
    /// Evaluate one shard I/N of a problem's design (its grid or sample) and write its part file
    /// into DIR, for `merge` (README, "Sweeps on a cluster").
    Sweep(shard::SweepArgs),
    /// Combine the part files of every shard in DIR, refine, and write what `optimise` writes.
    Merge(shard::MergeArgs),
    /// List each model's parameters: name, unit, default, range.
    Models {
        /// As JSON.
        #[arg(long)]
        json: bool,
    },
    /// The main job: fit every fits/*.toml, optimise every fits/optimise/*.toml, write reports/.
    ///
    /// Each JSON goes beside its TOML, each report into the --reports folder, with one
    /// index.html. A job that fails does not stop the others: every failure is a row of the
    /// summary table. Exit 2 if any job failed, else 1 if any fit did not converge, else 0.
    All {
        /// Folder of experiment files.
        #[arg(long, default_value = "fits")]
        fits: PathBuf,
        /// Folder of reports.
        #[arg(long, default_value = "reports")]
        reports: PathBuf,
    },
    /// Discrete Fréchet distance between two com-track files (first trial of each); the last
    /// number printed is the distance (mm, or percent when normalised).
    Frechet {
        /// The first (e.g. simulated) track.
        a: PathBuf,
        /// The second (measured) track: normalisations use its extent.
        b: PathBuf,
        /// diag (bounding-box diagonal of B), width (x extent of B) or none.
        #[arg(long, default_value = "diag")]
        normalise: crate::metrics::Normalise,
        /// Resample both tracks to N points equally spaced in arc length first (the distance
        /// takes O(n·m) time: advised beyond 20 000 points).
        #[arg(long)]
        resample: Option<usize>,
        /// Numbers use a decimal comma.
        #[arg(long)]
        decimal_comma: bool,
    },
    /// Generate a labelled synthetic dataset from stated true parameters.
    Synth {
        /// The model (see `sorofit models`).
        model: String,
        /// Seed of the noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Parameter values NAME=VALUE (model units).
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Output folder (created if missing).
        #[arg(long)]
        out_dir: PathBuf,
    },
}

/// `sorofit simulate`. The model-specific flags are added from the robots' declarations
/// ([`simulate_flags`]) and read into [`SimulateArgs::given`] after parsing.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// The model (see `sorofit models`).
    pub model: String,
    /// Parameter values NAME=VALUE, in the unit `sorofit models` reports.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Start from a fit's parameters (then `--set` on top).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Output sample interval [s] (default 1 ms; snake and rolling 1/30 s, a video frame).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// Output CSV (written as it is produced; its folder must exist).
    #[arg(long)]
    pub out: PathBuf,
    /// The model-specific flags given, by name (filled from the parsed flags, not by clap's
    /// derive).
    #[arg(skip)]
    pub given: SimArgs,
}

/// The `sorofit` program on `robots`: parses the command line, runs the command and returns
/// the exit code (0 success, 1 not converged, 2 bad input, usage or a failed write). A lab's
/// crate calls it from its own `main` with its robot added:
///
/// ```no_run
/// # use sorofit::robots;
/// fn main() -> std::process::ExitCode {
///     // `.with(&MyRobot)` adds a robot implementing `sorofit::robot::Robot`.
///     sorofit::cli::main(robots::registry())
/// }
/// ```
pub fn main(robots: Registry) -> ExitCode {
    let flags = match simulate_flags(&robots) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e:#}");
            return ExitCode::from(2);
        }
    };
    let parsed = simulate::parser(&flags)
        .try_get_matches()
        .and_then(|m| Cli::from_arg_matches(&m).map(|cli| (cli, m)));
    let cli = match parsed {
        Ok((mut cli, m)) => {
            if let (Command::Simulate(a), Some(sub)) =
                (&mut cli.command, m.subcommand_matches("simulate"))
            {
                a.given = simulate::given_flags(sub, &flags);
            }
            cli
        }
        Err(e) => {
            // clap: --help and --version are successes, everything else is a usage error; a
            // help text that cannot be written (`--help > /dev/full`) is a failed write, but a
            // reader that stopped listening (`--help | head`) is not (see `say`).
            return match e.print() {
                Err(w) if w.kind() != std::io::ErrorKind::BrokenPipe => {
                    eprintln!("error: writing the help text: {w}");
                    ExitCode::from(2)
                }
                _ if e.use_stderr() => ExitCode::from(2),
                _ => ExitCode::SUCCESS,
            };
        }
    };
    match run(cli, &robots, &flags) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// A progress bar on stderr (hidden under `--quiet`, and by indicatif when stderr is not a
/// terminal): a count of `len` steps, or of evaluations when `len` is 0.
fn bar(quiet: bool, len: u64, msg: &str) -> ProgressBar {
    let pb = styled(len, msg);
    if !quiet {
        pb.set_draw_target(ProgressDrawTarget::stderr());
    }
    pb.enable_steady_tick(Duration::from_millis(200));
    pb
}

/// A bar as [`bar`] draws it, drawn nowhere yet (a [`MultiProgress`] adds it to its lines).
fn styled(len: u64, msg: &str) -> ProgressBar {
    let pb = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::hidden());
    let style = if len == 0 {
        ProgressStyle::with_template("{spinner} {msg} {pos} evaluations [{elapsed}]")
    } else {
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} [{elapsed}]")
    };
    if let Ok(s) = style {
        pb.set_style(s.progress_chars("=> "));
    }
    pb.set_message(msg.to_string());
    pb
}

/// A spinner on stderr for a step with no count to show.
fn spinner(quiet: bool, msg: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
    if let Ok(s) = ProgressStyle::with_template("{spinner} {msg} [{elapsed}]") {
        pb.set_style(s);
    }
    pb.set_message(msg.to_string());
    pb.enable_steady_tick(Duration::from_millis(200));
    pb
}

/// Tracks longer than this (points) make `frechet` warn about its O(n·m) time.
const LONG_TRACK: usize = 20_000;

/// Parses `NAME=VALUE` pairs onto `params`.
fn apply_sets(params: &mut ParamSet, sets: &[String]) -> anyhow::Result<()> {
    for s in sets {
        let (name, value) = s
            .split_once('=')
            .with_context(|| format!("--set `{s}`: expected NAME=VALUE"))?;
        let v: f64 = value
            .trim()
            .parse()
            .with_context(|| format!("--set `{s}`: `{value}` is not a number"))?;
        params.set_display(name.trim(), v)?;
    }
    Ok(())
}

/// Runs the parsed command on `robots`; `flags` are `simulate`'s model-specific flags.
///
/// # Errors
/// Any input or output error ([`main`] maps it to exit code 2).
pub fn run(cli: Cli, robots: &Registry, flags: &[SimFlag]) -> anyhow::Result<ExitCode> {
    let quiet = cli.quiet;
    match cli.command {
        Command::Check {
            file,
            kind,
            decimal_comma,
        } => {
            let ds = data::load(&file, kind, &LoadOptions { decimal_comma })?;
            say!("{}", ds.summary());
            Ok(ExitCode::SUCCESS)
        }
        Command::Fit {
            experiment,
            out,
            report,
        } => {
            let pb = bar(quiet, 0, &format!("fitting {}", experiment.display()));
            let outputs = pipeline::Outputs {
                json: out.as_deref(),
                report: report.as_deref(),
                root: Path::new("reports"),
            };
            let run =
                pipeline::fit_file(&experiment, robots, outputs, &|n| pb.set_position(n as u64))?;
            pb.finish_and_clear();
            report::write_index(pipeline::index_folder(&run.report))?;
            print_fit(&run.result)?;
            say!("wrote {} and {}/", run.json.display(), run.report.display());
            Ok(if run.result.converged {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
        Command::Validate {
            experiment,
            replicates,
            seed,
            out,
            report,
        } => {
            let pb = bar(
                quiet,
                replicates as u64,
                &format!("validating {}", experiment.display()),
            );
            let outputs = pipeline::Outputs {
                json: out.as_deref(),
                report: report.as_deref(),
                root: Path::new("reports"),
            };
            let run =
                pipeline::validate_file(&experiment, robots, outputs, (replicates, seed), &|n| {
                    pb.set_position(n as u64)
                })?;
            pb.finish_and_clear();
            report::write_index(pipeline::index_folder(&run.report))?;
            let v = &run.validation;
            say!(
                "{} ({}): {} replicates, seed {}; {} failed, {} did not converge",
                v.name,
                v.model,
                v.replicates,
                v.seed,
                v.failed,
                v.not_converged
            );
            for line in v.verdicts.values().filter_map(|l| l.as_str()) {
                say!("  {line}");
            }
            say!("wrote {} and {}/", run.json.display(), run.report.display());
            Ok(if v.under_covers() {
                ExitCode::from(1)
            } else {
                ExitCode::SUCCESS
            })
        }
        Command::Simulate(args) => simulate::simulate(&args, robots, flags, quiet),
        Command::Optimise {
            problem,
            out,
            report,
        } => {
            let pb = bar(quiet, 0, &format!("optimising {}", problem.display()));
            let outputs = pipeline::Outputs {
                json: out.as_deref(),
                report: report.as_deref(),
                root: Path::new("reports"),
            };
            let run = pipeline::optimise_file(&problem, robots, outputs, &|n| pb.set_position(n))?;
            pb.finish_and_clear();
            report::write_index(pipeline::index_folder(&run.report))?;
            say!("{}: {}", run.name, run.summary);
            say!("wrote {} and {}/", run.json.display(), run.report.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Sweep(args) => shard::sweep(&args, robots, quiet),
        Command::Merge(args) => shard::merge(&args, robots, quiet),
        Command::Models { json } => {
            if json {
                say!("{}", models_json(robots)?);
            } else {
                say!("{}", models_text(robots).trim_end());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::All { fits, reports } => all::all(&fits, &reports, robots, quiet),
        Command::Frechet {
            a,
            b,
            normalise,
            resample,
            decimal_comma,
        } => {
            let opts = LoadOptions { decimal_comma };
            let track = |p: &Path| -> anyhow::Result<Vec<[f64; 2]>> {
                let ds = data::load(p, Kind::ComTrack, &opts)?;
                let data::Data::ComTrack(ct) = ds.data else {
                    bail!("{}: not a com-track", p.display());
                };
                let tr = ct
                    .trials
                    .first()
                    .with_context(|| format!("{}: no trial", p.display()))?;
                if ct.trials.len() > 1 {
                    eprintln!(
                        "note: {} has {} trials; using the first (`{}`)",
                        p.display(),
                        ct.trials.len(),
                        tr.label
                    );
                }
                Ok(tr
                    .x
                    .iter()
                    .zip(&tr.y)
                    .map(|(x, y)| [x * 1e3, y * 1e3])
                    .collect())
            };
            let (ta, tb) = (track(&a)?, track(&b)?);
            let (n, m) = resample.map_or((ta.len(), tb.len()), |r| (r, r));
            if n.max(m) > LONG_TRACK {
                eprintln!(
                    "warning: {n} × {m} points: the discrete Fréchet distance takes O(n·m) time \
                     ({:.1e} cells to fill, minutes at this size; memory O(min(n, m))); \
                     --resample N (e.g. 2000) resamples both tracks to N points first",
                    n as f64 * m as f64
                );
            }
            let d = crate::metrics::normalised_frechet(&ta, &tb, normalise, resample)?;
            match normalise {
                crate::metrics::Normalise::None => {
                    say!("discrete Fréchet distance [mm]: {d:.4}")
                }
                n => say!(
                    "discrete Fréchet distance, normalised by {n} of {} [%]: {:.4}",
                    b.display(),
                    d * 100.0
                ),
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Synth {
            model,
            seed,
            set,
            out_dir,
        } => {
            let robot = robots.get(&model)?;
            let mut params = robots.defaults(&model)?;
            apply_sets(&mut params, &set)?;
            io::check_output_dir(&out_dir)?;
            let files = robot.synth(&params, seed, &out_dir)?;
            // The truth, machine-readable, beside the data it generated (reports read it for
            // their "true value" column).
            // The program as invoked: `sorofit`, or a registry's own binary (the crawler example).
            let program = std::env::args_os()
                .next()
                .and_then(|a| Some(Path::new(&a).file_stem()?.to_string_lossy().into_owned()))
                .unwrap_or_else(|| "sorofit".into());
            let generator = std::iter::once(format!("{program} synth {model} --seed {seed}"))
                .chain(set.iter().map(|s| format!("--set {s}")))
                .collect::<Vec<_>>()
                .join(" ");
            let truth = crate::data::Truth::of_campaign(generator, seed, &params, &files)?;
            let truth_path = out_dir.join(crate::data::TRUTH_FILE);
            io::write_json(&truth, &truth_path)?;
            for f in files.iter().chain([&truth_path]) {
                say!("wrote {}", f.display());
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn print_fit(r: &FitResult) -> anyhow::Result<()> {
    say!(
        "{} ({}): {}, {} evaluations",
        r.name,
        r.model,
        r.termination,
        r.evaluations
    );
    for (name, _) in r.params.iter() {
        if let Some(p) = r.param(name).filter(|p| p.vary) {
            let se = p
                .stderr
                .map_or("   n/a".to_string(), |s| format!("{s:.4e}"));
            // A cost-based fit has no confidence interval but an indifference range.
            let ci = match (p.ci95, r.indifference(name)) {
                (Some([a, b]), _) => format!("95% [{a:.5e}, {b:.5e}]"),
                (None, Some([a, b])) => format!("indifference [{a:.5e}, {b:.5e}]"),
                (None, None) => "95% n/a".to_string(),
            };
            say!("  {name:<14} {:>12.5e} ± {se} {:<7} {ci}", p.value, p.unit);
        }
    }
    for w in &r.warnings {
        say!("  warning: {w}");
    }
    Ok(())
}

fn fmt_bound(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        "–".into()
    }
}

fn models_text(robots: &Registry) -> String {
    let mut s = String::new();
    for r in robots.iter() {
        s.push_str(&format!("{}\n", r.name()));
        s.push_str(&format!(
            "  {:<14} {:<10} {:>12} {:>22}  meaning\n",
            "name", "unit", "default", "range"
        ));
        for p in r.schema() {
            s.push_str(&format!(
                "  {:<14} {:<10} {:>12} {:>22}  {}\n",
                p.name,
                p.unit,
                p.default,
                format!("{} – {}", fmt_bound(p.min), fmt_bound(p.max)),
                p.meaning
            ));
        }
    }
    s
}

fn models_json(robots: &Registry) -> anyhow::Result<String> {
    let mut out = serde_json::Map::new();
    for r in robots.iter() {
        let params: Vec<serde_json::Value> = r
            .schema()
            .iter()
            .map(|p| {
                serde_json::json!({
                    "name": p.name, "unit": p.unit, "default": p.default,
                    "min": Some(p.min).filter(|v| v.is_finite()),
                    "max": Some(p.max).filter(|v| v.is_finite()),
                    "meaning": p.meaning,
                })
            })
            .collect();
        out.insert(r.name().to_string(), serde_json::Value::Array(params));
    }
    Ok(serde_json::to_string_pretty(&out)?)
}
