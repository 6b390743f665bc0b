//! The triangular rolling robot as a [`Robot`]: its free-bending law fitted from free-bending
//! data (a monotone cubic), its ground contact from CoM tracks (Fréchet distance), actuated by
//! a pressure schedule of three curl muscles.

pub mod bending_fit;
pub mod contact_fit;
pub mod cubic;
pub mod figures;
pub mod model;
pub mod optimise;
pub mod report_fit;
pub mod report_optimum;
pub mod synth;

use std::path::{Path, PathBuf};

use crate::data::Kind;
use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::fit::FitResult;
use crate::io::{self, csv::Rows};
use crate::optimise::shard::{Design, Evaluated};
use crate::optimise::Problem;
use crate::params::{ParamSet, ParamSpec};
use crate::robot::{
    DriveVar, Fitted, Optimised, Optimum, Robot, Setting, SettingKind, SimArgs, SimReport,
    MAX_VALUES,
};
use bending_fit::BendingFit;
use contact_fit::{ContactObjective, ContactOutcome};
use figures::{BendingFigures, ContactFigures};
use model::{schedule::Schedule, simulate};

/// The rolling robot.
#[derive(Debug, Clone, Copy)]
pub struct RollingRobot;

/// Its simulation settings; its actuation is a schedule file, not a parametric gait.
const SETTINGS: &[Setting] = &[
    Setting {
        name: "slope",
        kind: SettingKind::Number,
        value_name: "DEG",
        unit: "deg",
        help: "ground slope (x runs uphill; default 0)",
    },
    crate::robot::SCHEDULE,
    Setting {
        name: "ground-edge",
        kind: SettingKind::Count,
        value_name: "K",
        unit: "",
        help: "the edge (1, 2 or 3) resting on the ground at the start (default 2)",
    },
    Setting {
        name: "simplified",
        kind: SettingKind::Switch,
        value_name: "",
        unit: "",
        help: "the paper's eq. 31 (drops the shape's own angular momentum)",
    },
    Setting {
        name: "cycles",
        kind: SettingKind::Count,
        value_name: "N",
        unit: "",
        help: "number of schedule cycles (each cycle moves the edges' roles on by one; default \
               1, at most 100 of the paper's 5-s schedule)",
    },
];

/// A contact-law fit from CoM tracks.
struct ContactFit<'a> {
    exp: &'a Experiment,
    objective: ContactObjective,
    outcome: ContactOutcome,
    figures: ContactFigures,
}

impl Fitted for ContactFit<'_> {
    fn result(&self) -> &FitResult {
        &self.outcome.result
    }
    fn json(&self) -> Result<serde_json::Value> {
        self.outcome.json()
    }
    fn report(&self, dir: &Path) -> Result<()> {
        report_fit::contact_report(
            self.exp,
            &self.objective.tracks,
            &self.outcome,
            &self.figures,
            dir,
        )
    }
}

/// A bending-law fit from free-bending data.
struct Bending<'a> {
    exp: &'a Experiment,
    fit: BendingFit,
    figures: BendingFigures,
}

impl Fitted for Bending<'_> {
    fn result(&self) -> &FitResult {
        &self.fit.result
    }
    fn json(&self) -> Result<serde_json::Value> {
        self.fit.json()
    }
    fn report(&self, dir: &Path) -> Result<()> {
        report_fit::bending_report(self.exp, &self.fit, &self.figures, dir)
    }
}

/// Whether `exp` fits the contact law (it has CoM tracks) rather than the bending law.
fn fits_contact(exp: &Experiment) -> bool {
    exp.data.iter().any(|d| d.kind == Kind::ComTrack)
}

impl Robot for RollingRobot {
    fn name(&self) -> &'static str {
        "rolling"
    }

    fn schema(&self) -> &'static [ParamSpec] {
        model::SCHEMA
    }

    fn fit_kinds(&self) -> &'static [Kind] {
        &[Kind::FreeBending, Kind::ComTrack]
    }

    fn fit<'a>(
        &self,
        exp: &'a Experiment,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Box<dyn Fitted + 'a>> {
        // Free-bending data fit the bending law; CoM tracks fit the contact law.
        if fits_contact(exp) {
            let objective = ContactObjective::new(exp)?;
            let outcome = contact_fit::fit(exp, &objective, progress)?;
            let figures = figures::contact(&objective, &outcome)?;
            Ok(Box::new(ContactFit {
                exp,
                objective,
                outcome,
                figures,
            }))
        } else {
            let fit = bending_fit::fit(exp)?;
            let figures = figures::bending(exp, &fit);
            Ok(Box::new(Bending { exp, fit, figures }))
        }
    }

    fn fit_cost(&self, exp: &Experiment) -> u32 {
        // The contact fit's target is 20 s; the bending law is a QP, a second.
        if fits_contact(exp) {
            20
        } else {
            1
        }
    }

    fn drive(&self) -> &'static [DriveVar] {
        &[]
    }

    fn settings(&self) -> &'static [Setting] {
        SETTINGS
    }

    fn simulate(&self, params: &ParamSet, args: &SimArgs, out: &Path) -> Result<SimReport> {
        let model = model::Rolling::from_params(params)?;
        let sched = match args.file("schedule") {
            Some(p) => Schedule::read(p)?,
            None => Schedule::paper(),
        };
        let cycles = args.count("cycles").unwrap_or(1);
        let ground_edge = args.count("ground-edge").unwrap_or(2);
        let setup = simulate::Setup {
            slope: args.number("slope").unwrap_or(0.0).to_radians(),
            ground_edge,
            simplified: args.switch("simplified"),
            sample_dt: args.dt.unwrap_or(1.0 / 30.0),
            ..simulate::Setup::default()
        };
        setup.check()?;
        let duration = cycles as f64 * sched.duration();
        let most = (MAX_VALUES / 7.0).floor();
        let dt = setup.sample_dt;
        if !(dt.is_finite() && dt > 0.0 && duration / dt <= most) {
            return Err(Error::Invalid(format!(
                "--dt {dt} s over {cycles} cycle(s) of {} s: expected dt > 0 and at most \
                 {most:.0} samples (7 numbers a sample held in memory), got {:.0}",
                sched.duration(),
                duration / dt
            )));
        }
        let prep = simulate::Prepared::new(&model, &sched, cycles)?;
        let run = prep.run(&simulate::contact(&model), &setup)?;
        io::write_with(out, io::Durability::Process, |w| {
            writeln!(
                w,
                "t [s],x [mm],y [mm],phi [rad],p1 [MPa],p2 [MPa],p3 [MPa]"
            )?;
            let mut rows = Rows::new(w);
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
        let mut report = SimReport::default();
        for (k, c) in run.cycles.iter().enumerate() {
            report.lines.push(format!(
                "cycle {}: stride {:.1} mm, turned {:.1} deg ({})",
                k + 1,
                c.stride * 1e3,
                c.turn.to_degrees(),
                if c.rolled { "rolled" } else { "did not roll" }
            ));
        }
        let lost = prep.closure_lost();
        report.lines.push(format!(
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
        ));
        if run.max_penetration > 0.01 * model.edge_length {
            report.warnings.push(format!(
                "the profile sank {:.1} mm into the ground (over 1 % of the edge): the contact \
                 penalty is overwhelmed and the motion is not to be trusted",
                run.max_penetration * 1e3
            ));
        }
        Ok(report)
    }

    fn synth(&self, truth: &ParamSet, seed: u64, dir: &Path) -> Result<Vec<PathBuf>> {
        synth::campaign(truth, &synth::RollingCampaign::default(), seed, dir)
    }

    fn objectives(&self) -> &'static [&'static str] {
        &["speed", "slope"]
    }

    fn check_problem(&self, problem: &Problem) -> Result<()> {
        optimise::Limits::from_problem(problem).map(drop)
    }

    fn side_outputs(&self, name: &str) -> Vec<String> {
        vec![optimise::schedule_csv_name(name)]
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
                let (s, p) = (&opt.schedule, &opt.predicted);
                format!(
                    "{:.2} s cycle, p1 {:.3} MPa, p2 {:.3} MPa: {:.1} mm/s level ({:.1} mm \
                     stride){}",
                    s.value("period"),
                    s.value("p1"),
                    s.value("p2"),
                    p.value("speed"),
                    p.value("level_stride"),
                    p.get("max_slope")
                        .map_or(String::new(), |m| format!(", rolls up to {:.2}°", m.value))
                )
            },
            draw: report_optimum::optimum_report,
            side: |problem, opt, search| {
                let comment = format!(
                    "{}: best schedule for objective `{}` (sorofit optimise {})",
                    opt.name,
                    opt.objective,
                    problem.path.display()
                );
                Ok(vec![(
                    optimise::schedule_csv_name(&problem.name),
                    optimise::schedule_csv(&search.best.schedule()?, &comment).into_bytes(),
                )])
            },
        }))
    }

    fn optimise_cost(&self) -> u32 {
        // Each schedule search's target: 20 s.
        20
    }
}
