//! The pressure-operated soft snake as a [`Robot`]: fitted by least squares to CoM tracks
//! (frame by frame, or by normalised Fréchet distances) and speed sweeps, driven by a square
//! wave of valve pressure, frequency and phase lag.

pub mod figures;
pub mod fit;
pub mod model;
pub mod optimise;
pub mod report_fit;
pub mod report_optimum;
pub mod synth;

use std::path::{Path, PathBuf};

use crate::data::{Commands, Kind};
use crate::error::{Error, Result};
use crate::experiment::{Experiment, TrackObjective};
use crate::io::{self, csv::Rows};
use crate::optimise::shard::{Design, Evaluated};
use crate::optimise::Problem;
use crate::params::{ParamSet, ParamSpec};
use crate::robot::{
    self, DriveVar, Fitted, Optimised, Optimum, Robot, Setting, SettingKind, SimArgs, SimReport,
};
use fit::SnakeObjective;
use model::{Drive, Wave, PSI};

/// The snake robot.
#[derive(Debug, Clone, Copy)]
pub struct SnakeRobot;

/// Its square-wave gait.
const DRIVE: &[DriveVar] = &[
    DriveVar {
        name: "pressure",
        unit: "psi",
        meaning: "valve pressure amplitude",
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
        name: "phase-lag",
        unit: "rad",
        meaning: "phase lag between segments (default: the model's `phase_lag`)",
        min: 0.0,
        max: std::f64::consts::PI,
        default: None,
    },
];

/// Its other simulation settings.
const SETTINGS: &[Setting] = &[
    robot::DURATION,
    Setting {
        name: "wave",
        kind: SettingKind::Choice(&["square", "sine"]),
        value_name: "WAVE",
        unit: "",
        help: "the gait's waveform: on/off valves or a sinusoidal duty cycle (default square)",
    },
    robot::SCHEDULE,
];

impl Robot for SnakeRobot {
    fn name(&self) -> &'static str {
        "snake"
    }

    fn schema(&self) -> &'static [ParamSpec] {
        model::SCHEMA
    }

    fn fit_kinds(&self) -> &'static [Kind] {
        &[Kind::ComTrack, Kind::SpeedSweep]
    }

    fn fit<'a>(
        &self,
        exp: &'a Experiment,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Box<dyn Fitted + 'a>> {
        let objective = SnakeObjective::new(exp)?;
        robot::least_squares(
            exp,
            objective,
            progress,
            figures::figures,
            report_fit::fit_report,
        )
    }

    fn fit_cost(&self, exp: &Experiment) -> u32 {
        // The performance table's targets: a snake fit 20 s, its Fréchet fit 30 s.
        if exp.fit.objective == TrackObjective::Frechet {
            30
        } else {
            20
        }
    }

    fn drive(&self) -> &'static [DriveVar] {
        DRIVE
    }

    fn settings(&self) -> &'static [Setting] {
        SETTINGS
    }

    fn simulate(&self, params: &ParamSet, args: &SimArgs, out: &Path) -> Result<SimReport> {
        let dt = args.dt.unwrap_or(1.0 / 30.0);
        let (model, drive, d) = match args.file("schedule") {
            Some(path) => {
                robot::refuse_drive_with_schedule(DRIVE, args)?;
                if args.choice("wave").is_some() {
                    return Err(Error::Invalid(
                        "--wave cannot be used with --schedule: the schedule gives the commands"
                            .into(),
                    ));
                }
                let model = model::Snake::from_params(params)?;
                let schedule = model::Schedule::new(&Commands::read(path)?, model.n_links())?;
                // The schedule's own length unless told otherwise (its last command holds).
                let d = args.number("duration").unwrap_or(schedule.end());
                (model, Drive::from(schedule), d)
            }
            None => {
                let [p, f, d] = args.gait("snake", ["pressure", "frequency", "duration"])?;
                let mut params = params.clone();
                if let Some(lag) = args.number("phase-lag") {
                    params.set_display("phase_lag", lag)?;
                }
                let model = model::Snake::from_params(&params)?;
                let wave = args.choice("wave").map_or(Ok(Wave::Square), Wave::parse)?;
                let gait = model.gait(p * PSI, f)?.with_wave(wave);
                (model, Drive::from(gait), d)
            }
        };
        robot::check_duration(d, dt, 4 + 3 * model.n_links())?;
        let run = model.simulate(&drive, d, dt)?;
        io::write_with(out, io::Durability::Process, |w| {
            write!(w, "t [s],x [mm],y [mm],heading [rad]")?;
            for k in 0..model.n_links() {
                write!(w, ",link{k}_x [mm],link{k}_y [mm],link{k}_theta [rad]")?;
            }
            writeln!(w)?;
            let mut rows = Rows::new(w);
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
        Ok(SimReport {
            lines: vec![format!("mean CoM speed {:.2} mm/s", run.mean_speed * 1e3)],
            warnings: Vec::new(),
        })
    }

    fn synth(&self, truth: &ParamSet, seed: u64, dir: &Path) -> Result<Vec<PathBuf>> {
        synth::campaign(truth, &synth::SnakeCampaign::default(), seed, dir)
    }

    fn objectives(&self) -> &'static [&'static str] {
        &["speed"]
    }

    fn check_problem(&self, problem: &Problem) -> Result<()> {
        optimise::Limits::from_problem(problem).map(drop)
    }

    fn design_size(&self, problem: &Problem) -> Result<usize> {
        optimise::design_size(problem)
    }

    fn evaluate_design(
        &self,
        problem: &Problem,
        indices: &[usize],
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Vec<Evaluated>> {
        optimise::evaluate_design(problem, indices, progress)
    }

    fn optimise_from<'a>(
        &self,
        problem: &'a Problem,
        design: &Design,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Box<dyn Optimised + 'a>> {
        let (optimum, search) = optimise::optimise_from(problem, design, progress)?;
        Ok(Box::new(Optimum {
            problem,
            optimum,
            search,
            summary: |opt| {
                let (d, p) = (&opt.schedule, &opt.predicted);
                let s = p.get("speed");
                format!(
                    "{:.3} Hz, {:.2} psi, lag {:.2} rad: {:.1}{} mm/s, drift {:.3} rad",
                    d.value("frequency"),
                    d.value("pressure"),
                    d.value("phase_lag"),
                    p.value("speed"),
                    s.and_then(|s| s.stderr)
                        .map_or(String::new(), |e| format!(" ± {e:.1}")),
                    p.value("heading_drift")
                )
            },
            draw: report_optimum::optimum_report,
            side: robot::no_side_files,
        }))
    }

    fn optimise_cost(&self) -> u32 {
        // The gait map's target: 10 s.
        10
    }
}
