//! The command line: argument structs (clap derive) and their handlers.
//!
//! Handlers return the process exit code: 0 success, 1 finished without converging, 2 bad input
//! or usage (errors are mapped to 2 by `main`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{bail, Context};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use sorofit::data::{self, Kind, LoadOptions};
use sorofit::fit::FitResult;
use sorofit::models::{self, inchworm, snake};
use sorofit::params::ParamSet;
use sorofit::{io, pipeline, report, synth};

/// `println!` that ignores a closed stdout (`sorofit … | head`): a reader that stops listening is
/// not an error worth a panic.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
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
    /// Fit an experiment file: writes fits/NAME.json and reports/NAME/.
    Fit {
        /// The experiment TOML.
        experiment: PathBuf,
        /// Output JSON (default: NAME.json beside the TOML).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Report folder (default: reports/NAME).
        #[arg(long)]
        report: Option<PathBuf>,
    },
    /// Simulate a model and write its trajectory as CSV.
    Simulate(SimulateArgs),
    /// Optimise actuation for a problem file: writes the best schedule as JSON.
    Optimise {
        /// The problem TOML.
        problem: PathBuf,
        /// Output JSON (default: NAME.json beside the TOML).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Report folder (default: reports/NAME).
        #[arg(long)]
        report: Option<PathBuf>,
    },
    /// List each model's parameters: name, unit, default, range.
    Models {
        /// As JSON.
        #[arg(long)]
        json: bool,
    },
    /// The main job: fit every fits/*.toml, run every fits/optimise/*.toml, write reports/.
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
        /// Resample both tracks to N points equally spaced in arc length first.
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
        /// Output folder.
        #[arg(long)]
        out_dir: PathBuf,
    },
}

/// `sorofit simulate`.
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
    #[arg(long)]
    pub voltage: Option<f64>,
    /// Drive frequency [Hz].
    #[arg(long)]
    pub frequency: Option<f64>,
    /// Snake: valve pressure amplitude [psi].
    #[arg(long)]
    pub pressure: Option<f64>,
    /// Snake: phase lag between segments [rad] (default: the model's `phase_lag`).
    #[arg(long)]
    pub phase_lag: Option<f64>,
    /// Rolling: ground slope [deg] (x runs uphill).
    #[arg(long, default_value_t = 0.0)]
    pub slope: f64,
    /// Rolling: pressure schedule CSV (`duration [s], p1 [MPa], p2 [MPa], p3 [MPa]`; default the
    /// paper's 5-s schedule).
    #[arg(long)]
    pub schedule: Option<PathBuf>,
    /// Rolling: the edge (1, 2 or 3) resting on the ground at the start.
    #[arg(long, default_value_t = 2)]
    pub ground_edge: u8,
    /// Rolling: the paper's eq. 31 (drops the shape's own angular momentum).
    #[arg(long)]
    pub simplified: bool,
    /// Rolling: number of schedule cycles (each cycle moves the edges' roles on by one).
    #[arg(long, default_value_t = 1)]
    pub cycles: usize,
    /// Inchworm: fraction of each period the voltage is on.
    #[arg(long, default_value_t = 0.5)]
    pub duty: f64,
    /// Simulated time [s].
    #[arg(long)]
    pub duration: Option<f64>,
    /// Output sample interval [s] (default 1 ms; snake 1/30 s, a video frame).
    #[arg(long)]
    pub dt: Option<f64>,
    /// Output CSV.
    #[arg(long)]
    pub out: PathBuf,
}

fn bar(quiet: bool, len: u64, msg: &str) -> ProgressBar {
    let pb = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr())
    };
    let style = if len == 0 {
        ProgressStyle::with_template("{spinner} {msg} {pos} evaluations [{elapsed}]")
    } else {
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} [{elapsed}]")
    };
    if let Ok(s) = style {
        pb.set_style(s.progress_chars("=> "));
    }
    pb.set_message(msg.to_string());
    pb.enable_steady_tick(Duration::from_millis(200));
    pb
}

/// The folder whose `index.html` lists the report folder `report`: its parent, or the current
/// folder for a bare name such as `--report rep` (whose parent is the empty path).
fn index_folder(report: &Path) -> &Path {
    match report.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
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
            report::write_index(index_folder(&run.report))?;
            print_fit(&run.result);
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
            report::write_index(index_folder(&run.report))?;
            say!("{}: {}", run.name, run.summary);
            say!("wrote {} and {}/", run.json.display(), run.report.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Models { json } => {
            if json {
                say!("{}", models_json()?);
            } else {
                let text = models_text()?;
                let _ = std::io::Write::write_all(&mut std::io::stdout(), text.as_bytes());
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

fn print_fit(r: &FitResult) {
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
}

fn simulate(a: SimulateArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let mut params = models::defaults(&a.model)?;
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
            check_duration(d, dt)?;
            let model = inchworm::Inchworm::from_params(&params)?;
            let drive = inchworm::Drive::new(v * 1e3, f, a.duty)?;
            let run = model.simulate(&drive, d, dt)?;
            let mut csv = String::from("t [s],x_front [mm],x_hind [mm],voltage [kV],x_com [mm]\n");
            let (mf, mh) = (model.m_front, model.m_hind);
            for i in 0..run.t.len() {
                let com = (mf * run.x_front[i] + mh * run.x_hind[i]) / (mf + mh);
                csv.push_str(&format!(
                    "{:.6},{:.6},{:.6},{},{:.6}\n",
                    run.t[i],
                    run.x_front[i] * 1e3,
                    run.x_hind[i] * 1e3,
                    run.voltage[i] / 1e3,
                    com * 1e3
                ));
            }
            io::write_atomic(&a.out, csv.as_bytes())?;
            say!("mean speed {:.2} mm/s", run.mean_speed * 1e3);
            Ok(ExitCode::SUCCESS)
        }
        "snake" => {
            let (Some(p), Some(f), Some(d)) = (a.pressure, a.frequency, a.duration) else {
                bail!("simulate snake needs --pressure PSI --frequency HZ --duration S");
            };
            let dt = a.dt.unwrap_or(1.0 / 30.0);
            check_duration(d, dt)?;
            if let Some(lag) = a.phase_lag {
                params.set_display("phase_lag", lag)?;
            }
            let model = snake::Snake::from_params(&params)?;
            let gait = model.gait(p * snake::PSI, f)?;
            let run = model.simulate(&gait, d, dt)?;
            let mut csv = String::from("t [s],x [mm],y [mm],heading [rad]");
            for k in 0..model.n_links() {
                csv.push_str(&format!(
                    ",link{k}_x [mm],link{k}_y [mm],link{k}_theta [rad]"
                ));
            }
            csv.push('\n');
            for i in 0..run.t.len() {
                csv.push_str(&format!(
                    "{:.6},{:.4},{:.4},{:.6}",
                    run.t[i],
                    run.x[i] * 1e3,
                    run.y[i] * 1e3,
                    run.heading[i]
                ));
                for l in &run.links[i] {
                    csv.push_str(&format!(",{:.4},{:.4},{:.6}", l[0] * 1e3, l[1] * 1e3, l[2]));
                }
                csv.push('\n');
            }
            io::write_atomic(&a.out, csv.as_bytes())?;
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
            let setup = simulate::Setup {
                slope: a.slope.to_radians(),
                ground_edge: usize::from(a.ground_edge),
                simplified: a.simplified,
                sample_dt: a.dt.unwrap_or(1.0 / 30.0),
                ..simulate::Setup::default()
            };
            setup.check()?;
            let pb = spinner(quiet, "solving the deformation table");
            let prep = simulate::Prepared::new(&model, &sched, a.cycles)?;
            pb.finish_and_clear();
            let run = prep.run(&simulate::contact(&model), &setup)?;
            let mut csv =
                String::from("t [s],x [mm],y [mm],phi [rad],p1 [MPa],p2 [MPa],p3 [MPa]\n");
            for i in 0..run.t.len() {
                let p = run.pressures[i];
                csv.push_str(&format!(
                    "{:.6},{:.4},{:.4},{:.6},{:.5},{:.5},{:.5}\n",
                    run.t[i],
                    run.x[i] * 1e3,
                    run.y[i] * 1e3,
                    run.phi[i],
                    p[0] / 1e6,
                    p[1] / 1e6,
                    p[2] / 1e6
                ));
            }
            io::write_atomic(&a.out, csv.as_bytes())?;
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

fn check_duration(d: f64, dt: f64) -> anyhow::Result<()> {
    if !(d > 0.0 && d <= 3600.0 && dt > 0.0 && d / dt <= 1e7) {
        bail!("--duration {d} s with --dt {dt} s: expected 0 < duration ≤ 3600 s and at most 1e7 samples");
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

fn all(fits: &Path, reports: &Path, quiet: bool) -> anyhow::Result<ExitCode> {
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
    let pb = bar(quiet, (exps.len() + problems.len()) as u64, "sorofit all");
    let mut rows = Vec::new();
    let mut code = ExitCode::SUCCESS;
    let outputs = pipeline::Outputs {
        json: None,
        report: None,
        root: reports,
    };
    for e in &exps {
        pb.set_message(format!("fitting {}", e.display()));
        let run = pipeline::fit_file(e, outputs, &|_| {})?;
        if !run.result.converged {
            code = ExitCode::from(1);
        }
        rows.push(format!(
            "{:<24} {:<9} fit       {:<28} rmse {:.3}, {} warnings",
            run.result.name,
            run.result.model,
            run.result.termination,
            run.result.rmse,
            run.result.warnings.len()
        ));
        pb.inc(1);
    }
    for p in &problems {
        pb.set_message(format!("optimising {}", p.display()));
        let run = pipeline::optimise_file(p, outputs, &|_| {})?;
        rows.push(format!(
            "{:<24} {:<9} optimise  {}",
            run.name, "", run.summary
        ));
        pb.inc(1);
    }
    report::write_index(reports)?;
    pb.finish_and_clear();
    say!("{:<24} {:<9} {:<9} result", "name", "model", "job");
    for r in rows {
        say!("{r}");
    }
    say!("reports: {}", reports.join("index.html").display());
    Ok(code)
}
