//! Whole cycles of the rolling robot: the deformation table of one schedule cycle, repeated for
//! `N` cycles by the robot's three-fold symmetry, driven through the rolling stage, reported so
//! that the robot rolls towards +x, with a summary per cycle. Every user of the model (the CLI,
//! the synthetic data, the contact fit, the schedule optimiser, the reports) goes through here,
//! so they all see the same robot.
//!
//! # Cycles by symmetry
//! The paper's cycle (stiffen edge 1, bend the bottom edge 2, release) rolls the robot by 120°
//! onto edge 3. The next cycle is the same with the edges' roles moved on by one: physical edge
//! 3 is now the bottom edge (role 2), edge 2 is stiffened (role 1), edge 1 is free (role 3). A
//! schedule that ends at zero pressure ends in the undeformed shape, so cycle c + 1 is cycle 1
//! with node `i` playing the part of node `i − c·K` (K nodes per edge) and the whole shape turned
//! by −120°·c about the undeformed centroid, which maps the undeformed triangle onto itself node
//! by node: the table of cycle 1 serves every cycle exactly, and only one deformation table is
//! ever solved. `cycles > 1` therefore needs a schedule that returns to zero pressure.
//!
//! # Mirror image
//! With edge 2 down the construction frame rolls towards −x. The physics is symmetric under the
//! reflection x → −x, so the stage is run with the slope negated and the result mirrored
//! (x → −x, φ → −φ): reported tracks roll towards +x and a positive slope is uphill. A forward
//! roll then turns φ by −120°.

use std::f64::consts::PI;

use super::deform::deformation_table;
use super::dynamics::{Contact, RollOptions, RollShape};
use super::schedule::Schedule;
use super::{Point, Rolling, ShapeTable, NODES_PER_EDGE};
use crate::error::{Error, Result};

/// Sampling interval of the deformation table (s): 5 ms (docs/models.md §3.2).
pub const TABLE_DT: f64 = 5e-3;

/// The most shapes the whole run's table may hold (cycles × shapes per cycle): 100 cycles of
/// the paper's 5-s schedule at [`TABLE_DT`].
pub const MAX_SHAPE_SAMPLES: usize = 100_000;

/// Memory of one shape of the run's table (bytes): its `3·K` nodes, then each node's position
/// and slope in the rolling stage, 16 bytes a point (≈ 5.8 MB a cycle of the paper's schedule,
/// as measured).
const SHAPE_BYTES: f64 = (3 * NODES_PER_EDGE * 16 * 3) as f64;

/// How far (rad) a cycle's turn may be from −120° and still count as a roll.
const ROLL_TOLERANCE: f64 = 30.0 * PI / 180.0;

/// The contact law of `model`'s parameters.
pub fn contact(model: &Rolling) -> Contact {
    Contact {
        kn: model.kn,
        cn: model.cn,
        mu: model.mu,
        ct: model.ct,
    }
}

/// How to run the cycles beyond the robot and its schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setup {
    /// Ground slope (rad), positive uphill in the direction of rolling.
    pub slope: f64,
    /// The edge (1, 2 or 3) on the ground at the start.
    pub ground_edge: usize,
    /// The paper's eq. 31 (drops the shape's own angular momentum).
    pub simplified: bool,
    /// Output sample interval (s).
    pub sample_dt: f64,
    /// Largest time step of the rolling stage (s).
    pub step: f64,
}

impl Setup {
    /// Checks the setup and returns the body angle that puts the ground edge down: callers with
    /// a slow step ahead (solving the deformation table) check first.
    ///
    /// # Errors
    /// [`Error::Invalid`] for a ground edge other than 1–3 or a slope that is not finite and
    /// under 60°.
    pub fn check(&self) -> Result<f64> {
        if !(self.slope.is_finite() && self.slope.abs() < PI / 3.0) {
            return Err(Error::Invalid(format!(
                "rolling: the slope must be finite and under 60°, got {:.3}°",
                self.slope.to_degrees()
            )));
        }
        // The construction frame has edge 1 on top along +x; turning it by φ0 puts edge k's
        // chord at the bottom, interior up.
        match self.ground_edge {
            1 => Ok(PI),
            2 => Ok(-PI / 3.0),
            3 => Ok(PI / 3.0),
            k => Err(Error::Invalid(format!(
                "rolling: the ground edge must be 1, 2 or 3, got {k}"
            ))),
        }
    }
}

impl Default for Setup {
    /// Level ground, edge 2 down (the paper's start), full angular momentum, 30 fps (a video
    /// frame), the rolling stage's default step.
    fn default() -> Self {
        Setup {
            slope: 0.0,
            ground_edge: 2,
            simplified: false,
            sample_dt: 1.0 / 30.0,
            step: RollOptions::default().step,
        }
    }
}

/// One cycle's outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cycle {
    /// CoM advance along the ground over the cycle (m).
    pub stride: f64,
    /// Body rotation over the cycle (rad); a forward roll is ≈ −120°.
    pub turn: f64,
    /// Whether the cycle rolled: a positive stride and a turn within 30° of −120°.
    pub rolled: bool,
}

/// A sampled multi-cycle run.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Sample times (s).
    pub t: Vec<f64>,
    /// CoM position along the ground (m), rolling towards +x.
    pub x: Vec<f64>,
    /// CoM height above the ground line (m).
    pub y: Vec<f64>,
    /// Body angle (rad), unwrapped.
    pub phi: Vec<f64>,
    /// Pressures of physical edges 1, 2, 3 at each sample (Pa).
    pub pressures: Vec<[f64; 3]>,
    /// One entry per cycle.
    pub cycles: Vec<Cycle>,
    /// Deepest penetration of the profile into the ground at the samples (m).
    pub max_penetration: f64,
    /// Time steps of the rolling stage.
    pub steps: usize,
}

/// A robot and schedule prepared for any number of contact-parameter runs: the deformation table
/// is solved once, here.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The deformation table of one cycle.
    pub table: ShapeTable,
    /// The schedule of one cycle.
    pub schedule: Schedule,
    /// Number of cycles.
    pub cycles: usize,
    /// Total mass (kg).
    pub mass: f64,
    shape: RollShape,
}

impl Prepared {
    /// Solves the deformation table of `schedule` for `model` (sampled every [`TABLE_DT`]) and
    /// prepares `cycles` cycles of it.
    ///
    /// # Errors
    /// [`Error::Invalid`] for zero cycles, more cycles than [`MAX_SHAPE_SAMPLES`] shapes hold,
    /// `cycles > 1` with a schedule that does not end at zero pressure, or an unphysical model.
    pub fn new(model: &Rolling, schedule: &Schedule, cycles: usize) -> Result<Self> {
        Self::with_table_dt(model, schedule, cycles, TABLE_DT)
    }

    /// As [`Prepared::new`] with the deformation table sampled every `dt` (s); a coarser table
    /// is cheaper (optimisers scanning many schedules) at the cost of shape-velocity accuracy.
    ///
    /// # Errors
    /// As [`Prepared::new`], and for a `dt` that is not finite and > 0.
    pub fn with_table_dt(
        model: &Rolling,
        schedule: &Schedule,
        cycles: usize,
        dt: f64,
    ) -> Result<Self> {
        if cycles == 0 {
            return Err(Error::Invalid(
                "rolling: cycles must be at least 1, got 0".into(),
            ));
        }
        if dt.is_finite() && dt > 0.0 {
            // The rolling stage needs the whole run's shapes as one table (`repeat`), so its
            // memory grows with the number of cycles; refuse before the slow table solve.
            let per_cycle = shapes_per_cycle(schedule, dt);
            let needed = per_cycle * cycles as f64;
            if needed > MAX_SHAPE_SAMPLES as f64 {
                let most = max_cycles(schedule, dt);
                return Err(Error::Invalid(format!(
                    "rolling: {cycles} cycles of this {} s schedule need {needed:.0} shapes \
                     (one every {} s) held in memory, ≈ {:.1} GB; the limit is \
                     {MAX_SHAPE_SAMPLES} shapes (≈ {:.1} GB), so at most {most:.0} cycles of \
                     this schedule",
                    schedule.duration(),
                    dt,
                    needed * SHAPE_BYTES / 1e9,
                    MAX_SHAPE_SAMPLES as f64 * SHAPE_BYTES / 1e9,
                )));
            }
        }
        let end = schedule.pressures(schedule.duration());
        if cycles > 1 && end.iter().any(|p| *p != 0.0) {
            return Err(Error::Invalid(format!(
                "rolling: {cycles} cycles need a schedule that ends at zero pressure, so that each \
                 cycle starts undeformed (this one ends at {:?} MPa)",
                end.map(|p| p / 1e6)
            )));
        }
        let table = deformation_table(model, schedule, dt)?;
        if cycles > 1 {
            let (first, last) = (&table.nodes[0], &table.nodes[table.nodes.len() - 1]);
            let gap = first
                .iter()
                .zip(last)
                .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
                .fold(0.0, f64::max);
            if gap > 1e-6 * model.edge_length {
                return Err(Error::Invalid(format!(
                    "rolling: the shape does not return to the undeformed triangle at the end of \
                     the cycle (a node is {:.3} mm away; closure was lost and not regained), so \
                     the cycles cannot be chained",
                    gap * 1e3
                )));
            }
        }
        let repeated = repeat(&table, cycles, schedule.duration(), model.edge_length);
        let shape = RollShape::new(&repeated, model.mass)?;
        Ok(Prepared {
            table,
            schedule: schedule.clone(),
            cycles,
            mass: model.mass,
            shape,
        })
    }

    /// Duration of one cycle (s).
    pub fn period(&self) -> f64 {
        self.schedule.duration()
    }

    /// Shape samples of one cycle where closure was lost (the shape was held).
    pub fn closure_lost(&self) -> usize {
        self.table.feasible.iter().filter(|f| !**f).count()
    }

    /// Pressures of the physical edges at time `t` (s) of the whole run: cycle c applies role
    /// r's pressure to physical edge r + c (mod 3).
    pub fn pressures(&self, t: f64) -> [f64; 3] {
        let period = self.period();
        let c = ((t / period).floor().max(0.0) as usize).min(self.cycles - 1);
        let role = self.schedule.pressures(t - c as f64 * period);
        let mut p = [0.0; 3];
        for (e, pe) in p.iter_mut().enumerate() {
            *pe = role[(e + 3 - c % 3) % 3];
        }
        p
    }

    /// Runs every cycle from rest with `contact` on the ground of `setup`.
    ///
    /// # Errors
    /// [`Error::Invalid`] for a ground edge other than 1–3, a slope of 60° or more, bad contact
    /// parameters or sampling; [`Error::Integration`] when the rolling stage fails.
    pub fn run(&self, contact: &Contact, setup: &Setup) -> Result<Trajectory> {
        let phi0 = setup.check()?;
        let opts = RollOptions {
            slope: -setup.slope,
            simplified: setup.simplified,
            step: setup.step,
            sample_dt: setup.sample_dt,
            phi0,
        };
        let run = self.shape.roll(contact, &opts)?;
        let x: Vec<f64> = run.x.iter().map(|x| -x).collect();
        let phi: Vec<f64> = run.phi.iter().map(|p| -p).collect();
        let period = self.period();
        let cycles = (0..self.cycles)
            .map(|c| {
                let (a, b) = (c as f64 * period, (c + 1) as f64 * period);
                let stride = at(&run.t, &x, b) - at(&run.t, &x, a);
                let turn = at(&run.t, &phi, b) - at(&run.t, &phi, a);
                Cycle {
                    stride,
                    turn,
                    rolled: stride > 0.0 && (turn + 2.0 * PI / 3.0).abs() < ROLL_TOLERANCE,
                }
            })
            .collect();
        let pressures = run.t.iter().map(|&t| self.pressures(t)).collect();
        Ok(Trajectory {
            t: run.t,
            x,
            y: run.y,
            phi,
            pressures,
            cycles,
            max_penetration: run.max_penetration,
            steps: run.steps,
        })
    }
}

/// Linear interpolation of samples `v` at times `t` (sorted), clamped to the ends.
fn at(t: &[f64], v: &[f64], time: f64) -> f64 {
    let k = t.partition_point(|&s| s < time);
    match (k, t.len()) {
        (_, 0) => 0.0,
        (0, _) => v[0],
        (k, n) if k >= n => v[n - 1],
        (k, _) => {
            let u = (time - t[k - 1]) / (t[k] - t[k - 1]);
            v[k - 1] + u * (v[k] - v[k - 1])
        }
    }
}

/// `cycles` copies of the one-cycle `table` (period `period`), copy c relabelled and turned by
/// −120°·c about the undeformed centroid (module doc), the shared boundary samples once.
fn repeat(table: &ShapeTable, cycles: usize, period: f64, edge: f64) -> ShapeTable {
    if cycles == 1 {
        return table.clone();
    }
    let n = 3 * NODES_PER_EDGE;
    let centre = [edge / 2.0, -edge / (2.0 * 3f64.sqrt())];
    let mut out = ShapeTable {
        t: Vec::new(),
        nodes: Vec::new(),
        feasible: Vec::new(),
        pressures: Vec::new(),
    };
    for c in 0..cycles {
        let (s, co) = (-2.0 * PI / 3.0 * c as f64).sin_cos();
        let turn = |p: Point| -> Point {
            let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
            [centre[0] + co * dx - s * dy, centre[1] + s * dx + co * dy]
        };
        let skip = usize::from(c > 0);
        for k in skip..table.t.len() {
            let nodes = &table.nodes[k];
            out.t.push(table.t[k] + c as f64 * period);
            out.nodes.push(
                (0..n)
                    .map(|i| turn(nodes[(i + c * (n - NODES_PER_EDGE)) % n]))
                    .collect(),
            );
            out.feasible.push(table.feasible[k]);
            let p = table.pressures[k];
            out.pressures
                .push([0, 1, 2].map(|e| p[(e + 3 - c % 3) % 3]));
        }
    }
    out
}

/// A slope sweep: the slopes tried, in order, and the largest that still rolls.
#[derive(Debug, Clone, PartialEq)]
pub struct SlopeSweep {
    /// The largest slope (rad) up to which every slope tried rolled every cycle; `None` when
    /// level ground already fails.
    pub max: Option<f64>,
    /// Each slope tried (rad) with its first cycle's outcome.
    pub points: Vec<(f64, Cycle)>,
}

/// Shapes one cycle of `schedule` puts in the run's table when sampled every `dt` (s).
fn shapes_per_cycle(schedule: &Schedule, dt: f64) -> f64 {
    (schedule.duration() / dt).ceil().max(1.0)
}

/// The most cycles of `schedule` whose shapes, sampled every `dt` (s), fit under
/// [`MAX_SHAPE_SAMPLES`]: the limit [`Prepared::with_table_dt`] enforces, for callers that check
/// a user's `cycles` where they can name the key it came from.
pub fn max_cycles(schedule: &Schedule, dt: f64) -> usize {
    (MAX_SHAPE_SAMPLES as f64 / shapes_per_cycle(schedule, dt)).floor() as usize
}

/// Sweeps the slopes `0, step, 2·step, … ≤ limit` (rad), stopping at the first that fails to
/// roll every cycle.
///
/// # Errors
/// As [`Prepared::run`], and for a `step` or `limit` that is not finite and > 0.
pub fn max_slope(
    prepared: &Prepared,
    contact: &Contact,
    setup: &Setup,
    step: f64,
    limit: f64,
) -> Result<SlopeSweep> {
    if !(step.is_finite() && step > 0.0 && limit.is_finite() && limit > 0.0) {
        return Err(Error::Invalid(format!(
            "rolling: slope sweep needs a finite step and limit > 0 (got {step}, {limit} rad)"
        )));
    }
    let mut sweep = Vec::new();
    let mut best = None;
    let mut k = 0usize;
    loop {
        let slope = k as f64 * step;
        if slope > limit + 1e-12 {
            break;
        }
        let run = prepared.run(contact, &Setup { slope, ..*setup })?;
        let all = run.cycles.iter().all(|c| c.rolled);
        sweep.push((slope, run.cycles[0]));
        if !all {
            break;
        }
        best = Some(slope);
        k += 1;
    }
    Ok(SlopeSweep {
        max: best,
        points: sweep,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robots::rolling::model::mass_properties;

    #[test]
    fn relabelled_cycles_join_without_a_jump() {
        let model = Rolling::paper().unwrap();
        let sched = Schedule::paper();
        let table = deformation_table(&model, &sched, TABLE_DT).unwrap();
        let rep = repeat(&table, 3, sched.duration(), model.edge_length);
        assert_eq!(rep.t.len(), 3 * table.t.len() - 2);
        let m = table.t.len();
        // The end of cycle 1 and the start of cycle 2 are the same sample; the sample after it
        // is cycle 1's second shape relabelled and turned: same mass properties, same radius.
        for c in 1..3 {
            let k = c * (m - 1);
            assert!((rep.t[k] - c as f64 * 5.0).abs() < 1e-12);
            let (g0, r0) = mass_properties(&table.nodes[1]);
            let (g1, r1) = mass_properties(&rep.nodes[k + 1]);
            assert!((r0 - r1).abs() < 1e-12);
            let centre = [0.1, -0.1 / 3f64.sqrt()];
            let d0 = (g0[0] - centre[0]).hypot(g0[1] - centre[1]);
            let d1 = (g1[0] - centre[0]).hypot(g1[1] - centre[1]);
            assert!((d0 - d1).abs() < 1e-12);
            // Each node of the boundary shape sits where the undeformed node of that index is
            // (to the continuation's tolerance: the release retraces the loading path).
            for (a, b) in rep.nodes[k].iter().zip(&table.nodes[0]) {
                assert!(
                    (a[0] - b[0]).abs() < 1e-7 && (a[1] - b[1]).abs() < 1e-7,
                    "{a:?} {b:?}"
                );
            }
            // Cycle c+1 bends physical edge (2 + c) mod 3 … i.e. role 2 moves on by one.
            let p = rep.pressures[k + m / 3];
            assert!(p[(1 + c) % 3] > 0.0 && p[c % 3] == 0.06e6);
        }
    }

    #[test]
    fn several_cycles_need_a_schedule_that_returns_to_zero() {
        use crate::robots::rolling::model::schedule::Phase;
        let model = Rolling::paper().unwrap();
        let open = Schedule::new(vec![Phase::new(0.1, [0.01e6, 0.0, 0.0])]).unwrap();
        let err = Prepared::with_table_dt(&model, &open, 2, 0.05).unwrap_err();
        assert!(err.to_string().contains("zero pressure"), "{err}");
        assert!(Prepared::with_table_dt(&model, &open, 1, 0.05).is_ok());
        assert!(Prepared::with_table_dt(&model, &open, 0, 0.05).is_err());
    }

    #[test]
    fn cycles_beyond_the_memory_limit_are_refused_before_the_table_is_solved() {
        let model = Rolling::paper().unwrap();
        let paper = Schedule::paper();
        // 1000 cycles used to build a 6-GB table and abort with an allocation failure.
        let err = Prepared::new(&model, &paper, 1000).unwrap_err().to_string();
        assert!(err.contains("at most 100 cycles"), "{err}");
        assert!(err.contains("1000 cycles"), "{err}");
        // A coarser table takes more cycles: the limit counts shapes, not cycles.
        let err = Prepared::with_table_dt(&model, &paper, 1000, 0.02)
            .unwrap_err()
            .to_string();
        assert!(err.contains("at most 400 cycles"), "{err}");
        assert!(Prepared::with_table_dt(&model, &paper, 400, 0.5).is_ok());
    }

    #[test]
    fn setup_check_names_the_bad_value() {
        let ok = Setup::default().check().unwrap();
        assert!((ok + PI / 3.0).abs() < 1e-15);
        let edge = Setup {
            ground_edge: 4,
            ..Setup::default()
        }
        .check()
        .unwrap_err();
        assert!(edge.to_string().contains("got 4"), "{edge}");
        let slope = Setup {
            slope: 1.2,
            ..Setup::default()
        }
        .check()
        .unwrap_err();
        assert!(slope.to_string().contains("68.755°"), "{slope}");
        assert!(Setup {
            slope: f64::NAN,
            ..Setup::default()
        }
        .check()
        .is_err());
    }

    #[test]
    fn interpolation_clamps_and_interpolates() {
        let t = [0.0, 1.0, 2.0];
        let v = [0.0, 10.0, 30.0];
        assert_eq!(at(&t, &v, -1.0), 0.0);
        assert_eq!(at(&t, &v, 0.5), 5.0);
        assert_eq!(at(&t, &v, 1.5), 20.0);
        assert_eq!(at(&t, &v, 9.0), 30.0);
    }

    /// The stride per cycle of the paper's schedule with the defaults, at `slope_deg` and time
    /// step `step` (s).
    fn paper_stride(prep: &Prepared, slope_deg: f64, step: f64) -> Cycle {
        let model = Rolling::paper().unwrap();
        let setup = Setup {
            slope: slope_deg.to_radians(),
            step,
            ..Setup::default()
        };
        let run = prep.run(&contact(&model), &setup).unwrap();
        assert!(
            run.max_penetration < 0.5e-3,
            "{slope_deg}°: penetration {} mm",
            run.max_penetration * 1e3
        );
        run.cycles[0]
    }

    /// Halving the step moves the level and 8° strides by under 1 mm (docs/models.md §3.3:
    /// 102.8 → 102.5 mm and 25.5 → 25.6 mm from 1 to 0.5 ms).
    #[test]
    fn strides_converge_in_the_step() {
        let prep = Prepared::new(&Rolling::paper().unwrap(), &Schedule::paper(), 1).unwrap();
        for deg in [0.0, 8.0] {
            let (a, b) = (
                paper_stride(&prep, deg, 1e-3),
                paper_stride(&prep, deg, 0.5e-3),
            );
            eprintln!("{deg}°: {:.2} → {:.2} mm", a.stride * 1e3, b.stride * 1e3);
            assert!(a.rolled && b.rolled);
            assert!((a.stride - b.stride).abs() < 1e-3, "{a:?} {b:?}");
        }
    }

    /// The slope strides of the penalty-contact model (66.6 / 42.8 / 27.9 / 23.1 mm at
    /// 2 / 4 / 6 / 8°) within 10 % or 3 mm, whichever is larger.
    #[test]
    fn slope_strides_stay_close_to_the_penalty_model() {
        let prep = Prepared::new(&Rolling::paper().unwrap(), &Schedule::paper(), 1).unwrap();
        for (deg, before) in [(2.0, 66.6), (4.0, 42.8), (6.0, 27.9), (8.0, 23.1)] {
            let c = paper_stride(&prep, deg, RollOptions::default().step);
            let mm = c.stride * 1e3;
            eprintln!("{deg}°: {mm:.2} mm (penalty model {before} mm)");
            assert!(c.rolled, "{deg}°: {c:?}");
            assert!(
                (mm - before).abs() <= (0.1 * before).max(3.0),
                "{deg}°: {mm} mm"
            );
        }
    }

    /// The headline numbers of docs/models.md §3 with the defaults and the paper's schedule:
    /// level stride within 10 % of the paper's 106 mm, a roll on 8° (positive stride, −120°
    /// turn), the slope sweep monotone in stride, and a maximum slope of at least the paper's 8°.
    #[test]
    fn paper_headline_numbers() {
        let model = Rolling::paper().unwrap();
        let prep = Prepared::new(&model, &Schedule::paper(), 2).unwrap();
        let contact = contact(&model);
        let level = prep.run(&contact, &Setup::default()).unwrap();
        for c in &level.cycles {
            assert!(c.rolled, "{c:?}");
            assert!((c.stride - 0.106).abs() < 0.0106, "level stride {c:?}");
        }
        assert!(level.max_penetration < 0.01 * model.edge_length);
        let SlopeSweep {
            max: best,
            points: sweep,
        } = max_slope(
            &prep,
            &contact,
            &Setup::default(),
            2f64.to_radians(),
            30f64.to_radians(),
        )
        .unwrap();
        let best = best.unwrap();
        assert!(
            best >= 8f64.to_radians() - 1e-9,
            "max slope {}",
            best.to_degrees()
        );
        let at8 = sweep
            .iter()
            .find(|(s, _)| (s.to_degrees() - 8.0).abs() < 1e-9)
            .unwrap()
            .1;
        assert!(at8.rolled && at8.stride > 0.0, "{at8:?}");
        for w in sweep.windows(2) {
            if w[1].1.rolled {
                assert!(w[1].1.stride < w[0].1.stride, "{sweep:?}");
            }
        }
    }
}
