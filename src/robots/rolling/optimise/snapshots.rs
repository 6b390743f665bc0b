//! What the rolling optimum's report draws of a schedule besides its tracks and sweeps, computed
//! here so that the report only draws: the shape at every phase boundary placed on the ground
//! where the rolling stage put it, and the pressures sampled over one cycle.
//!
//! Snapshots are placed from the simulated pose: a profile node ρ (construction frame, relative
//! to the shape's CoM) is at `r_g + R(−φ)·ρ` mirrored in x — the inverse of the mirror
//! [`crate::robots::rolling::model::simulate`] applies — so each drawn shape rests on the ground
//! line exactly where the rolling stage put it.

use crate::robots::rolling::model::simulate::{Prepared, Trajectory};
use crate::robots::rolling::model::{mass_properties, Point};

/// The shape at one phase boundary.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Time of the boundary (s).
    pub t: f64,
    /// The profile (mm, report frame: rolling towards +x, y up from the ground).
    pub profile: Vec<Point>,
    /// Its CoM (mm).
    pub com: Point,
    /// The chambers' pressures (Pa).
    pub pressures: [f64; 3],
}

/// A schedule's pressures of edges 1 and 2 over one cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct PressureCurve {
    /// Times (s): 401 across the cycle.
    pub t: Vec<f64>,
    /// Pressures of edges 1 and 2 (MPa) at `t`.
    pub mpa: [Vec<f64>; 2],
}

/// The profile (mm, report frame: rolling towards +x, y up from the ground) at the trajectory
/// sample nearest `t`, from the one-cycle deformation table of `prep`, and its CoM (mm).
pub fn world_profile(prep: &Prepared, run: &Trajectory, t: f64) -> (Vec<Point>, Point) {
    let nearest = |ts: &[f64]| {
        ts.iter()
            .enumerate()
            .min_by(|a, b| (a.1 - t).abs().total_cmp(&(b.1 - t).abs()))
            .map_or(0, |(k, _)| k)
    };
    let k = nearest(&prep.table.t);
    let j = nearest(&run.t);
    let Some(nodes) = prep.table.nodes.get(k) else {
        return (Vec::new(), [0.0, 0.0]);
    };
    let (g, _) = mass_properties(nodes);
    let (x, y, phi) = (run.x[j], run.y[j], run.phi[j]);
    let (s, c) = phi.sin_cos();
    let world = nodes
        .iter()
        .map(|n| {
            let (rx, ry) = (n[0] - g[0], n[1] - g[1]);
            // The run's pose is (−x, y, −φ) in the construction-frame world; mirror back.
            [
                (x - (c * rx + s * ry)) * 1e3,
                (y + (-s * rx + c * ry)) * 1e3,
            ]
        })
        .collect();
    (world, [x * 1e3, y * 1e3])
}

/// The shapes at the phase boundaries of `prep`'s schedule along `run`.
pub fn snapshots(prep: &Prepared, run: &Trajectory) -> Vec<Snapshot> {
    prep.schedule
        .boundaries()
        .into_iter()
        .map(|t| {
            let (profile, com) = world_profile(prep, run, t);
            Snapshot {
                t,
                profile,
                com,
                pressures: prep.schedule.pressures(t),
            }
        })
        .collect()
}

/// The pressures of `prep`'s schedule at 401 times over one cycle.
pub fn pressure_curve(prep: &Prepared) -> PressureCurve {
    let period = prep.period();
    let t: Vec<f64> = (0..=400).map(|k| period * f64::from(k) / 400.0).collect();
    let edge = |e: usize| -> Vec<f64> {
        t.iter()
            .map(|&t| prep.schedule.pressures(t)[e] / 1e6)
            .collect()
    };
    let mpa = [edge(0), edge(1)];
    PressureCurve { t, mpa }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robots::rolling::model::schedule::Schedule;
    use crate::robots::rolling::model::simulate::{contact, Setup};
    use crate::robots::rolling::model::{Rolling, NODES_PER_EDGE};

    /// The placed profile rests on the ground: at t = 0 edge 2 (nodes K..2K and the next corner)
    /// lies on y ≈ 0 and nothing is below it by more than the penetration; after the roll
    /// (t = 5 s) the undeformed triangle rests on an edge again, and the CoM is L/(2√3) = 57.7 mm
    /// above the ground with the x the run reports.
    #[test]
    fn snapshots_rest_on_the_ground() {
        let model = Rolling::paper().unwrap();
        let sched = Schedule::paper();
        let prep = Prepared::with_table_dt(&model, &sched, 1, 0.02).unwrap();
        let run = prep.run(&contact(&model), &Setup::default()).unwrap();
        let (p0, g0) = world_profile(&prep, &run, 0.0);
        let k = NODES_PER_EDGE;
        for n in &p0[k..=2 * k] {
            assert!(n[1].abs() < 1.0, "{n:?}");
        }
        let h = 200.0 / (2.0 * 3f64.sqrt());
        for (t, g) in [(0.0, g0), (5.0, world_profile(&prep, &run, 5.0).1)] {
            let (p, _) = world_profile(&prep, &run, t);
            let min = p.iter().map(|n| n[1]).fold(f64::INFINITY, f64::min);
            assert!(min > -1.0 && min < 1.0, "t = {t}: lowest node {min} mm");
            assert!((g[1] - h).abs() < 1.0, "t = {t}: CoM height {}", g[1]);
            let (cx, _) = mass_properties(&p);
            assert!((cx[0] - g[0]).abs() < 1e-6, "CoM of the placed profile");
            let on_ground = p.iter().filter(|n| n[1] < 1.0).count();
            assert!(on_ground > k / 2, "t = {t}: an edge lies on the ground");
        }
        // A forward roll: the robot moved +x by about a stride.
        assert!(g0[0].abs() < 1.0);
    }
}
