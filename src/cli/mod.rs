//! The command line: argument structs (clap derive) and their handlers.
//!
//! Handlers return the process exit code: 0 success, 1 finished without converging, 2 bad input,
//! usage or a failed write (errors are mapped to 2 by `main`).

mod csv;

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{anyhow, bail, Context};
use clap::{Args, Parser, Subcommand};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use sorofit::data::{self, Kind, LoadOptions};
use sorofit::fit::FitResult;
use sorofit::models::{self, inchworm, snake};
use sorofit::params::ParamSet;
use sorofit::{io, pipeline, report, synth};

/// `println!` that returns a failed write as an error (`?` in a function returning
/// `anyhow::Result`); see [`say`].
macro_rules! say {
    ($($arg:tt)*) => {
        say(format_args!($($arg)*))?
    };
}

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
        normalise: sorofit::metrics::Normalise,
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
        /// The model (inchworm, snake, rolling).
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

/// `sorofit simulate`. The model-specific flags are `Option`s (defaults applied in the handler)
/// so that a flag given to a model it does not apply to is detected and refused.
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
    /// Inchworm: square-wave amplitude [kV].
    #[arg(long, value_name = "KV", allow_negative_numbers = true)]
    pub voltage: Option<f64>,
    /// Inchworm and snake: drive frequency [Hz].
    #[arg(long, value_name = "HZ", allow_negative_numbers = true)]
    pub frequency: Option<f64>,
    /// Snake: valve pressure amplitude [psi].
    #[arg(long, value_name = "PSI", allow_negative_numbers = true)]
    pub pressure: Option<f64>,
    /// Snake: phase lag between segments [rad] (default: the model's `phase_lag`).
    #[arg(long, value_name = "RAD", allow_negative_numbers = true)]
    pub phase_lag: Option<f64>,
    /// Rolling: ground slope [deg] (x runs uphill; default 0).
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    pub slope: Option<f64>,
    /// Rolling: pressure schedule CSV (`duration [s], p1 [MPa], p2 [MPa], p3 [MPa]`; default the
    /// paper's 5-s schedule).
    #[arg(long)]
    pub schedule: Option<PathBuf>,
    /// Rolling: the edge (1, 2 or 3) resting on the ground at the start (default 2).
    #[arg(long, value_name = "K", allow_negative_numbers = true)]
    pub ground_edge: Option<u8>,
    /// Rolling: the paper's eq. 31 (drops the shape's own angular momentum).
    #[arg(long)]
    pub simplified: bool,
    /// Rolling: number of schedule cycles (each cycle moves the edges' roles on by one;
    /// default 1, at most 100 of the paper's 5-s schedule).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub cycles: Option<usize>,
    /// Inchworm: fraction of each period the voltage is on (default 0.5).
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    pub duty: Option<f64>,
    /// Inchworm and snake: simulated time [s].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Output sample interval [s] (default 1 ms; snake and rolling 1/30 s, a video frame).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// Output CSV (written as it is produced; its folder must exist).
    #[arg(long)]
    pub out: PathBuf,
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

/// Runs the parsed command.
///
/// # Errors
/// Any input or output error (the binary maps it to exit code 2).
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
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
            let run = pipeline::fit_file(&experiment, outputs, &|n| pb.set_position(n as u64))?;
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
        Command::Simulate(args) => simulate(args, quiet),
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
            let run = pipeline::optimise_file(&problem, outputs, &|n| pb.set_position(n))?;
            pb.finish_and_clear();
            report::write_index(pipeline::index_folder(&run.report))?;
            say!("{}: {}", run.name, run.summary);
            say!("wrote {} and {}/", run.json.display(), run.report.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Models { json } => {
            if json {
                say!("{}", models_json()?);
            } else {
                say!("{}", models_text()?.trim_end());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::All { fits, reports } => all(&fits, &reports, quiet),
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
            let d = sorofit::metrics::normalised_frechet(&ta, &tb, normalise, resample)?;
            match normalise {
                sorofit::metrics::Normalise::None => {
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
            let mut params = models::defaults(&model)?;
            apply_sets(&mut params, &set)?;
            io::check_output_dir(&out_dir)?;
            let files = match model.as_str() {
                "inchworm" => {
                    synth::inchworm(&params, &synth::InchwormCampaign::default(), seed, &out_dir)?
                }
                "snake" => synth::snake(&params, &synth::SnakeCampaign::default(), seed, &out_dir)?,
                "rolling" => {
                    synth::rolling(&params, &synth::RollingCampaign::default(), seed, &out_dir)?
                }
                other => {
                    bail!(
                        "synth: model `{other}` has no generator yet (known: inchworm, snake, \
                         rolling)"
                    )
                }
            };
            for f in files {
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
            let ci = p
                .ci95
                .map_or("n/a".to_string(), |[a, b]| format!("[{a:.5e}, {b:.5e}]"));
            say!(
                "  {name:<14} {:>12.5e} ± {se} {:<7} 95% {ci}",
                p.value,
                p.unit
            );
        }
    }
    for w in &r.warnings {
        say!("  warning: {w}");
    }
    Ok(())
}

/// The model-specific flags of `simulate` and the models each applies to.
const SIMULATE_FLAGS: [(&str, &[&str]); 11] = [
    ("--voltage", &["inchworm"]),
    ("--duty", &["inchworm"]),
    ("--frequency", &["inchworm", "snake"]),
    ("--duration", &["inchworm", "snake"]),
    ("--pressure", &["snake"]),
    ("--phase-lag", &["snake"]),
    ("--slope", &["rolling"]),
    ("--schedule", &["rolling"]),
    ("--ground-edge", &["rolling"]),
    ("--simplified", &["rolling"]),
    ("--cycles", &["rolling"]),
];

/// Refuses a flag given to a model it does not apply to (it would be ignored, and the user
/// would believe it had been used).
fn check_simulate_flags(a: &SimulateArgs) -> anyhow::Result<()> {
    let given = [
        a.voltage.is_some(),
        a.duty.is_some(),
        a.frequency.is_some(),
        a.duration.is_some(),
        a.pressure.is_some(),
        a.phase_lag.is_some(),
        a.slope.is_some(),
        a.schedule.is_some(),
        a.ground_edge.is_some(),
        a.simplified,
        a.cycles.is_some(),
    ];
    let model = a.model.as_str();
    let wrong: Vec<&str> = SIMULATE_FLAGS
        .iter()
        .zip(given)
        .filter(|((_, models), g)| *g && !models.contains(&model))
        .map(|((flag, _), _)| *flag)
        .collect();
    if wrong.is_empty() {
        return Ok(());
    }
    let takes: Vec<&str> = SIMULATE_FLAGS
        .iter()
        .filter(|(_, models)| models.contains(&model))
        .map(|(flag, _)| *flag)
        .collect();
    bail!(
        "simulate {model}: {} {} not apply to the {model} model (it takes {}, and --set, \
         --params, --dt, --out)",
        wrong.join(", "),
        if wrong.len() == 1 { "does" } else { "do" },
        takes.join(", ")
    )
}

/// Values (samples × numbers a sample) a simulation may hold in memory before its CSV is
/// written: 4·10⁷ `f64`, 320 MB (10⁷ samples of the inchworm's four columns).
const MAX_VALUES: f64 = 4e7;

/// Refuses a duration and sample interval that cannot work: not positive, over an hour, or
/// more samples of `values` numbers each than [`MAX_VALUES`] allows.
fn check_duration(d: f64, dt: f64, values: usize) -> anyhow::Result<()> {
    let most = (MAX_VALUES / values as f64).floor();
    if !(d > 0.0 && d <= 3600.0 && dt > 0.0 && dt.is_finite() && d / dt <= most) {
        bail!(
            "--duration {d} s with --dt {dt} s: expected 0 < duration ≤ 3600 s, dt > 0 and at \
             most {most:.0} samples ({values} numbers a sample held in memory), got {:.0}",
            d / dt
        );
    }
    Ok(())
}

fn simulate(a: SimulateArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let mut params = models::defaults(&a.model)?;
    check_simulate_flags(&a)?;
    io::check_output_file(&a.out)?;
    if let Some(p) = &a.params {
        FitResult::read(p)?.apply(&mut params)?;
    }
    apply_sets(&mut params, &a.set)?;
    match a.model.as_str() {
        "inchworm" => {
            let (Some(v), Some(f), Some(d)) = (a.voltage, a.frequency, a.duration) else {
                bail!("simulate inchworm needs --voltage KV --frequency HZ --duration S");
            };
            let dt = a.dt.unwrap_or(1e-3);
            check_duration(d, dt, 4)?;
            let model = inchworm::Inchworm::from_params(&params)?;
            let drive = inchworm::Drive::new(v * 1e3, f, a.duty.unwrap_or(0.5))?;
            let run = model.simulate(&drive, d, dt)?;
            let (mf, mh) = (model.m_front, model.m_hind);
            io::write_with(&a.out, io::Durability::Process, |w| {
                writeln!(w, "t [s],x_front [mm],x_hind [mm],voltage [kV],x_com [mm]")?;
                let mut rows = csv::Rows::new(w);
                for i in 0..run.t.len() {
                    let com = (mf * run.x_front[i] + mh * run.x_hind[i]) / (mf + mh);
                    rows.fixed(run.t[i], 6)
                        .fixed(run.x_front[i] * 1e3, 6)
                        .fixed(run.x_hind[i] * 1e3, 6)
                        .shortest(run.voltage[i] / 1e3)
                        .fixed(com * 1e3, 6)
                        .end()?;
                }
                rows.finish()
            })?;
            say!("mean speed {:.2} mm/s", run.mean_speed * 1e3);
            Ok(ExitCode::SUCCESS)
        }
        "snake" => {
            let (Some(p), Some(f), Some(d)) = (a.pressure, a.frequency, a.duration) else {
                bail!("simulate snake needs --pressure PSI --frequency HZ --duration S");
            };
            let dt = a.dt.unwrap_or(1.0 / 30.0);
            if let Some(lag) = a.phase_lag {
                params.set_display("phase_lag", lag)?;
            }
            let model = snake::Snake::from_params(&params)?;
            check_duration(d, dt, 4 + 3 * model.n_links())?;
            let gait = model.gait(p * snake::PSI, f)?;
            let run = model.simulate(&gait, d, dt)?;
            io::write_with(&a.out, io::Durability::Process, |w| {
                write!(w, "t [s],x [mm],y [mm],heading [rad]")?;
                for k in 0..model.n_links() {
                    write!(w, ",link{k}_x [mm],link{k}_y [mm],link{k}_theta [rad]")?;
                }
                writeln!(w)?;
                let mut rows = csv::Rows::new(w);
                for i in 0..run.t.len() {
                    rows.fixed(run.t[i], 6)
                        .fixed(run.x[i] * 1e3, 4)
                        .fixed(run.y[i] * 1e3, 4)
                        .fixed(run.heading[i], 6);
                    for l in &run.links[i] {
                        rows.fixed(l[0] * 1e3, 4)
                            .fixed(l[1] * 1e3, 4)
                            .fixed(l[2], 6);
                    }
                    rows.end()?;
                }
                rows.finish()
            })?;
            say!("mean CoM speed {:.2} mm/s", run.mean_speed * 1e3);
            Ok(ExitCode::SUCCESS)
        }
        "rolling" => {
            use sorofit::models::rolling::{self, schedule::Schedule, simulate};
            let model = rolling::Rolling::from_params(&params)?;
            let sched = match &a.schedule {
                Some(p) => Schedule::read(p)?,
                None => Schedule::paper(),
            };
            let cycles = a.cycles.unwrap_or(1);
            let setup = simulate::Setup {
                slope: a.slope.unwrap_or(0.0).to_radians(),
                ground_edge: usize::from(a.ground_edge.unwrap_or(2)),
                simplified: a.simplified,
                sample_dt: a.dt.unwrap_or(1.0 / 30.0),
                ..simulate::Setup::default()
            };
            setup.check()?;
            let duration = cycles as f64 * sched.duration();
            let most = (MAX_VALUES / 7.0).floor();
            let dt = setup.sample_dt;
            if !(dt.is_finite() && dt > 0.0 && duration / dt <= most) {
                bail!(
                    "--dt {dt} s over {cycles} cycle(s) of {} s: expected dt > 0 and at most \
                     {most:.0} samples (7 numbers a sample held in memory), got {:.0}",
                    sched.duration(),
                    duration / dt
                );
            }
            let pb = spinner(quiet, "solving the deformation table");
            let prep = simulate::Prepared::new(&model, &sched, cycles)?;
            pb.finish_and_clear();
            let run = prep.run(&simulate::contact(&model), &setup)?;
            io::write_with(&a.out, io::Durability::Process, |w| {
                writeln!(
                    w,
                    "t [s],x [mm],y [mm],phi [rad],p1 [MPa],p2 [MPa],p3 [MPa]"
                )?;
                let mut rows = csv::Rows::new(w);
                for i in 0..run.t.len() {
                    let p = run.pressures[i];
                    rows.fixed(run.t[i], 6)
                        .fixed(run.x[i] * 1e3, 4)
                        .fixed(run.y[i] * 1e3, 4)
                        .fixed(run.phi[i], 6)
                        .fixed(p[0] / 1e6, 5)
                        .fixed(p[1] / 1e6, 5)
                        .fixed(p[2] / 1e6, 5)
                        .end()?;
                }
                rows.finish()
            })?;
            for (k, c) in run.cycles.iter().enumerate() {
                say!(
                    "cycle {}: stride {:.1} mm, turned {:.1} deg ({})",
                    k + 1,
                    c.stride * 1e3,
                    c.turn.to_degrees(),
                    if c.rolled { "rolled" } else { "did not roll" }
                );
            }
            let lost = prep.closure_lost();
            say!(
                "max penetration {:.2} mm{}",
                run.max_penetration * 1e3,
                if lost > 0 {
                    format!(
                        "; closure lost at {lost} of {} shape samples per cycle (shape held)",
                        prep.table.t.len()
                    )
                } else {
                    String::new()
                }
            );
            if run.max_penetration > 0.01 * model.edge_length {
                eprintln!(
                    "warning: the profile sank {:.1} mm into the ground (over 1 % of the edge): \
                     the contact penalty is overwhelmed and the motion is not to be trusted",
                    run.max_penetration * 1e3
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        other => bail!("simulate: model `{other}` is not implemented yet"),
    }
}

fn fmt_bound(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        "–".into()
    }
}

fn models_text() -> anyhow::Result<String> {
    let mut s = String::new();
    for m in models::MODELS {
        s.push_str(&format!("{m}\n"));
        s.push_str(&format!(
            "  {:<14} {:<10} {:>12} {:>22}  meaning\n",
            "name", "unit", "default", "range"
        ));
        for p in models::schema(m)? {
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
    Ok(s)
}

fn models_json() -> anyhow::Result<String> {
    let mut out = serde_json::Map::new();
    for m in models::MODELS {
        let params: Vec<serde_json::Value> = models::schema(m)?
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
        out.insert(m.to_string(), serde_json::Value::Array(params));
    }
    Ok(serde_json::to_string_pretty(&out)?)
}

/// `sorofit all`: every job is run even when another fails, so one bad file does not hide the
/// other results; each failure is a row of the summary table with its error.
///
/// The jobs run several at once ([`pipeline::run_plan`]); each shows one line on stderr while
/// it runs, under a bar of the jobs done. The table is printed at the end, its rows in the
/// order of the files whatever order the jobs ended in, and the index is rebuilt once, when
/// every job has ended.
fn all(fits: &Path, reports: &Path, quiet: bool) -> anyhow::Result<ExitCode> {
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
    let plan = pipeline::Plan::new(jobs, outputs);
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
                pipeline::fit_file(file, outputs, &|n| line.set_position(n as u64)).map(|run| Row {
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
                })
            }
            pipeline::Job::Optimise(_) => {
                pipeline::optimise_file(file, outputs, &|n| line.set_position(n)).map(|run| Row {
                    text: format!("{:<24} {:<9} optimise  {}", run.name, "", run.summary),
                    failed: false,
                    unconverged: false,
                })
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
