//! `sorofit simulate`: its model-specific flags, built from the registered robots' drive
//! variables and settings, and the command itself.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::bail;

use super::{apply_sets, spinner, Cli, SimulateArgs};
use crate::fit::FitResult;
use crate::io;
use crate::robot::{Registry, SettingKind, SimArgs};
use clap::CommandFactory;

/// One model-specific flag of `simulate`: what it holds and the robots that declare it.
#[derive(Debug, Clone)]
pub struct SimFlag {
    /// The flag's name, without `--`.
    pub name: &'static str,
    /// What it holds.
    pub kind: SettingKind,
    /// The value's name in `--help`.
    pub value_name: String,
    /// `--help`: the robots, what it is, its unit.
    pub help: String,
    /// The robots that take it, in registry order.
    pub robots: Vec<&'static str>,
}

/// The model-specific flags of `simulate`: every registered robot's drive variables and
/// settings, merged by name in registry order.
///
/// # Errors
/// When two robots declare one flag with different kinds or units (their declarations
/// contradict each other, so one would misread the other's value).
pub fn simulate_flags(robots: &Registry) -> anyhow::Result<Vec<SimFlag>> {
    /// A flag as one robot declares it: name, kind, value name, unit, meaning.
    type Declared = (&'static str, SettingKind, String, &'static str, String);
    let mut flags: Vec<(SimFlag, &'static str, String)> = Vec::new();
    for robot in robots.iter() {
        let drive = robot.drive().iter().map(|d| -> Declared {
            // Its range (when bounded on both sides) and default, in the parentheses after what
            // it is.
            let num = |v: f64| {
                let t = format!("{v:.4}");
                t.trim_end_matches('0').trim_end_matches('.').to_string()
            };
            let notes: Vec<String> = (d.min.is_finite() && d.max.is_finite())
                .then(|| format!("{} to {}", num(d.min), num(d.max)))
                .into_iter()
                .chain(d.default.map(|v| format!("default {}", num(v))))
                .collect();
            let meaning = match (notes.is_empty(), d.meaning.strip_suffix(')')) {
                (true, _) => d.meaning.to_string(),
                (false, Some(open)) if open.contains(" (") => {
                    format!("{open}; {})", notes.join("; "))
                }
                (false, _) => format!("{} ({})", d.meaning, notes.join("; ")),
            };
            let value_name = if d.unit.is_empty() {
                "VALUE".to_string()
            } else {
                d.unit.to_uppercase()
            };
            (d.name, SettingKind::Number, value_name, d.unit, meaning)
        });
        let settings = robot.settings().iter().map(|s| -> Declared {
            (
                s.name,
                s.kind,
                s.value_name.to_string(),
                s.unit,
                s.help.to_string(),
            )
        });
        for (name, kind, value_name, unit, meaning) in drive.chain(settings) {
            match flags.iter_mut().find(|(f, _, _)| f.name == name) {
                Some((f, u, _)) => {
                    if f.kind != kind || *u != unit {
                        bail!(
                            "robots {} and {} both declare --{name}, with different kinds or \
                             units",
                            f.robots[0],
                            robot.name()
                        );
                    }
                    f.robots.push(robot.name());
                }
                None => flags.push((
                    SimFlag {
                        name,
                        kind,
                        value_name,
                        help: String::new(),
                        robots: vec![robot.name()],
                    },
                    unit,
                    meaning,
                )),
            }
        }
    }
    Ok(flags
        .into_iter()
        .map(|(mut f, unit, meaning)| {
            let unit = if unit.is_empty() {
                String::new()
            } else {
                format!(" [{unit}]")
            };
            // The unit right after what it measures, before any note in parentheses.
            let (what, note) = meaning
                .split_once(" (")
                .map_or((meaning.as_str(), String::new()), |(w, n)| {
                    (w, format!(" ({n}"))
                });
            f.help = format!("{}: {what}{unit}{note}", capitalised(&and_list(&f.robots)));
            f
        })
        .collect())
}

/// `a`, `a and b`, `a, b and c`.
fn and_list(items: &[&str]) -> String {
    match items {
        [] => String::new(),
        [one] => (*one).to_string(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

/// `s` with its first letter upper case.
fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    c.next().map_or_else(String::new, |f| {
        f.to_uppercase().chain(c).collect::<String>()
    })
}

/// The parser: the derived commands, with `simulate`'s model-specific flags added.
pub(super) fn parser(flags: &[SimFlag]) -> clap::Command {
    Cli::command().mut_subcommand("simulate", |mut c| {
        for f in flags {
            let mut arg = clap::Arg::new(f.name).long(f.name).help(f.help.clone());
            arg = match f.kind {
                SettingKind::Number => arg
                    .value_name(f.value_name.clone())
                    .allow_negative_numbers(true)
                    .value_parser(clap::value_parser!(f64)),
                SettingKind::Count => arg
                    .value_name(f.value_name.clone())
                    .allow_negative_numbers(true)
                    .value_parser(clap::value_parser!(usize)),
                SettingKind::Switch => arg.action(clap::ArgAction::SetTrue),
                SettingKind::File => arg
                    .value_name(f.value_name.clone())
                    .value_parser(clap::value_parser!(PathBuf)),
                SettingKind::Choice(words) => arg
                    .value_name(f.value_name.clone())
                    .value_parser(clap::builder::PossibleValuesParser::new(words)),
            };
            c = c.arg(arg);
        }
        c
    })
}

/// The model-specific flags given to `simulate`, from its matches.
pub(super) fn given_flags(m: &clap::ArgMatches, flags: &[SimFlag]) -> SimArgs {
    let mut given = SimArgs::default();
    for f in flags {
        match f.kind {
            SettingKind::Number => {
                if let Some(v) = m.get_one::<f64>(f.name) {
                    given.numbers.insert(f.name, *v);
                }
            }
            SettingKind::Count => {
                if let Some(v) = m.get_one::<usize>(f.name) {
                    given.counts.insert(f.name, *v);
                }
            }
            SettingKind::Switch => {
                if m.get_flag(f.name) {
                    given.switches.push(f.name);
                }
            }
            SettingKind::File => {
                if let Some(v) = m.get_one::<PathBuf>(f.name) {
                    given.files.insert(f.name, v.clone());
                }
            }
            SettingKind::Choice(_) => {
                if let Some(v) = m.get_one::<String>(f.name) {
                    given.choices.insert(f.name, v.clone());
                }
            }
        }
    }
    given
}

/// Refuses a flag given to a robot that does not declare it (it would be ignored, and the
/// user would believe it had been used).
fn check_simulate_flags(a: &SimulateArgs, flags: &[SimFlag]) -> anyhow::Result<()> {
    let g = &a.given;
    let given = |f: &SimFlag| match f.kind {
        SettingKind::Number => g.number(f.name).is_some(),
        SettingKind::Count => g.count(f.name).is_some(),
        SettingKind::Switch => g.switch(f.name),
        SettingKind::File => g.file(f.name).is_some(),
        SettingKind::Choice(_) => g.choice(f.name).is_some(),
    };
    let model = a.model.as_str();
    let wrong: Vec<String> = flags
        .iter()
        .filter(|f| given(f) && !f.robots.contains(&model))
        .map(|f| format!("--{}", f.name))
        .collect();
    if wrong.is_empty() {
        return Ok(());
    }
    let takes: Vec<String> = flags
        .iter()
        .filter(|f| f.robots.contains(&model))
        .map(|f| format!("--{}", f.name))
        .collect();
    bail!(
        "simulate {model}: {} {} not apply to the {model} model (it takes {}, and --set, \
         --params, --dt, --out)",
        wrong.join(", "),
        if wrong.len() == 1 { "does" } else { "do" },
        takes.join(", ")
    )
}

pub(super) fn simulate(
    a: &SimulateArgs,
    robots: &Registry,
    flags: &[SimFlag],
    quiet: bool,
) -> anyhow::Result<ExitCode> {
    let robot = robots.get(&a.model)?;
    let mut params = robots.defaults(&a.model)?;
    check_simulate_flags(a, flags)?;
    io::check_output_file(&a.out)?;
    if let Some(p) = &a.params {
        FitResult::read(p)?.apply(&mut params)?;
    }
    apply_sets(&mut params, &a.set)?;
    let mut args = a.given.clone();
    args.dt = a.dt;
    let pb = spinner(quiet, &format!("simulating {}", robot.name()));
    let report = robot.simulate(&params, &args, &a.out);
    pb.finish_and_clear();
    let report = report?;
    for line in &report.lines {
        say!("{line}");
    }
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    Ok(ExitCode::SUCCESS)
}
