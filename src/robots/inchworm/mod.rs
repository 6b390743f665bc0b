//! The dielectric-elastomer inchworm as a [`Robot`]: fitted by least squares to pull tests and
//! speed sweeps, driven by a square wave of voltage, frequency and duty.

pub mod figures;
pub mod fit;
pub mod model;
pub mod optimise;
pub mod report_fit;
pub mod report_optimum;
pub mod synth;

use std::path::{Path, PathBuf};

use crate::data::{Commands, Kind};
use crate::error::Result;
use crate::experiment::Experiment;
use crate::io::{self, csv::Rows};
use crate::optimise::shard::{Design, Evaluated};
use crate::optimise::Problem;
use crate::params::{ParamSet, ParamSpec};
use crate::robot::{
    self, DriveVar, Fitted, Optimised, Optimum, Robot, Setting, SimArgs, SimReport,
};
use fit::InchwormObjective;
use model::{Drive, VoltageSchedule};

/// The inchworm robot.
#[derive(Debug, Clone, Copy)]
pub struct InchwormRobot;

/// Its square-wave drive.
const DRIVE: &[DriveVar] = &[
    DriveVar {
        name: "voltage",
        unit: "kV",
        meaning: "square-wave amplitude",
        min: 0.0,
        max: f64::INFINITY,
        default: None,
    },
    DriveVar {
        name: "duty",
        unit: "",
        meaning: "fraction of each period the voltage is on",
        min: 0.0,
        max: 1.0,
        default: Some(0.5),
    },
    DriveVar {
        name: "frequency",
        unit: "Hz",
        meaning: "drive frequency",
        min: 0.0,
        max: f64::INFINITY,
        default: None,
    },
];

/// Its other simulation setting.
const SETTINGS: &[Setting] = &[robot::DURATION, robot::SCHEDULE];

impl Robot for InchwormRobot {
    fn name(&self) -> &'static str {
        "inchworm"
    }

    fn schema(&self) -> &'static [ParamSpec] {
        model::SCHEMA
    }

    fn fit_kinds(&self) -> &'static [Kind] {
        &[Kind::ForceSpan, Kind::SpeedSweep]
    }

    fn fit<'a>(
        &self,
        exp: &'a Experiment,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Box<dyn Fitted + 'a>> {
        let objective = InchwormObjective::new(exp)?;
        robot::least_squares(
            exp,
            objective,
            progress,
            figures::figures,
            report_fit::fit_report,
        )
    }

    fn fit_cost(&self, _: &Experiment) -> u32 {
        // Closed form event by event: a second.
        1
    }

    fn drive(&self) -> &'static [DriveVar] {
        DRIVE
    }

    fn settings(&self) -> &'static [Setting] {
        SETTINGS
    }

    fn simulate(&self, params: &ParamSet, args: &SimArgs, out: &Path) -> Result<SimReport> {
        let dt = args.dt.unwrap_or(1e-3);
        let model = model::Inchworm::from_params(params)?;
        let run = if let Some(path) = args.file("schedule") {
            robot::refuse_drive_with_schedule(DRIVE, args)?;
            let schedule = VoltageSchedule::new(&Commands::read(path)?)?;
            // The schedule's own length unless told otherwise (its last voltage holds).
            let d = args.number("duration").unwrap_or(schedule.end());
            robot::check_duration(d, dt, 4)?;
            model.simulate_schedule(&schedule, d, dt)?
        } else {
            let [v, f, d] = args.gait("inchworm", ["voltage", "frequency", "duration"])?;
            robot::check_duration(d, dt, 4)?;
            let drive = Drive::new(v * 1e3, f, args.number("duty").unwrap_or(0.5))?;
            model.simulate(&drive, d, dt)?
        };
        let (mf, mh) = (model.m_front, model.m_hind);
        io::write_with(out, io::Durability::Process, |w| {
            writeln!(w, "t [s],x_front [mm],x_hind [mm],voltage [kV],x_com [mm]")?;
            let mut rows = Rows::new(w);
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
        Ok(SimReport {
            lines: vec![format!("mean speed {:.2} mm/s", run.mean_speed * 1e3)],
            warnings: Vec::new(),
        })
    }

    fn synth(&self, truth: &ParamSet, seed: u64, dir: &Path) -> Result<Vec<PathBuf>> {
        synth::campaign(truth, &synth::InchwormCampaign::default(), seed, dir)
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
                    "{:.2} kV, {:.2} Hz, duty {:.2}: {:.1}{} mm/s, {:.1} mW",
                    d.value("voltage"),
                    d.value("frequency"),
                    d.value("duty"),
                    p.value("speed"),
                    s.and_then(|s| s.stderr)
                        .map_or(String::new(), |e| format!(" ± {e:.1}")),
                    p.value("power")
                )
            },
            draw: report_optimum::optimum_report,
            side: robot::no_side_files,
        }))
    }

    fn optimise_cost(&self) -> u32 {
        1
    }
}
