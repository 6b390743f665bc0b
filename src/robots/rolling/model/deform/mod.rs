//! The quasi-static deformation stage: edge pressures → closed profile (docs/models.md §3.2, paper
//! §3.2, eqs. 2–16).
//!
//! # Formulation
//! - **Edges.** Each edge (length L) is K = [`NODES_PER_EDGE`] constant-curvature segments of
//!   length h = L/K, with curvatures κ_ij (positive = inward, towards the triangle's interior).
//!   Integrating eqs. 3–4 segment by segment is exact: an arc of curvature κ and length ℓ has
//!   the chord `ℓ·sinc(κℓ/2)` at angle `κℓ/2` to its starting tangent.
//! - **Closure (eqs. 5–9).** The corners are hinges (the paper's edges carry no end moment,
//!   eq. 15 is a simply supported beam), so the three chords D₁, D₂, D₃ alone fix the triangle by
//!   the law of cosines: corner 1 at the origin, corner 2 at (D₁, 0), corner 3 below the x axis.
//!   Each edge is then rotated so that its chord lies on its side. Closure is impossible when the
//!   chords violate the triangle inequality (two corners collide).
//! - **Constitutive law (eq. 2 plus this project's outward compliance).** With the effective
//!   pressure `P_eff = P − M/S_p`:
//!   `κ = f⁻¹(P_eff)` for `P_eff > c0`; `κ = 0` for `min(P, c0) ≤ P_eff ≤ c0` (the dead zone);
//!   `κ = −(min(P, c0) − P_eff)/K_out` below. The literal eq. 2 has no outward branch: an
//!   unpressurised edge could never bend, edge 2 would stop with its corners 154 mm apart and the
//!   robot would never roll (docs/models.md §3.2). `f` and `f⁻¹` are
//!   [`super::bending::BendingLaw`]'s.
//! - **Edge–edge contact (eqs. 15–16).** Each edge is sampled at 4 points per segment (on the
//!   exact arcs); the penetration δ of a sample of edge i into edge j ≠ i is its distance past
//!   edge j towards j's exterior (the left of the clockwise traversal), from the closest point of
//!   the sampled polyline of j, signed by the segment normal or, at a vertex, by the mean of the
//!   two adjacent normals (the pseudo-normal of Bærentzen & Aanæs 2005). Samples whose closest
//!   point is an end of edge j (a corner) or farther than L/10 from it are not in contact. The
//!   load `q = k_c·δ` always pushes an edge outwards, and its moment is eq. 15,
//!   `M(s) = (s/L)·∫₀ᴸ∫₀ˢq − ∫₀ˢ∫₀ˢq` (trapezoidal double integrals on the samples), so
//!   `M/S_p = (k_c/S_p)·[…δ…]`: only `contact_ratio = k_c/S_p` matters. A segment's curvature
//!   uses M at its midpoint. Self-contact of an edge is not modelled: continuation keeps the
//!   curl of edge 2 well below a full turn (tested).
//! - **Solution.** The unknowns are the 3K curvatures; the residual is
//!   `F(κ) = κ − law(P, P − M(κ)/S_p)`. Newton with the Jacobian of the current contact set
//!   (below), refreshed by Broyden's ("good") update between solves and recomputed when a step
//!   fails, with backtracking on ‖F‖₂ (Dennis & Schnabel 1996, §6.3, §8.1); an iterate whose
//!   chords cannot close counts as a failed step. The iteration carries the inverse Jacobian and
//!   applies Broyden's update to it by Sherman–Morrison (the same iterates up to rounding, O(N²)
//!   per iteration instead of an LU). Converged when ‖F‖∞ ≤ 10⁻⁶/L.
//! - **Jacobian.** `∂F/∂κ = I + law′·∂(M/S_p)/∂κ`: the rows of an edge without contact are the
//!   identity, the moments are linear in the depths, and law′ is known in closed form
//!   (1/f′(κ) on the cubic, 0 in the dead zone, 1/K_out outwards). Only the depths' dependence
//!   on the shape is differenced: each of the 3K columns rebuilds the shape and re-measures the
//!   contacts held to the samples and features they have (a sample's closest segment and its
//!   neighbours), in parallel with rayon. That is the Jacobian of the smooth piece the iterate
//!   is on, where differencing the whole residual also saw samples entering or leaving contact,
//!   and a column costs a shape, not a residual with its contact search and 3K law inversions.
//! - **Continuation.** The solution follows the pressure history: each solve starts from the
//!   previous state (curvatures and Jacobian), and a pressure increment is split into pieces of
//!   at most [`MAX_STEP`] (halved further when a piece does not converge). Without it Newton
//!   accepts a self-intersecting spiral: edge 2 alone at 0.2 MPa would curl 566°
//!   (κ = f⁻¹(0.2 MPa) = 0.0494 1/mm over 200 mm).
//! - **Closure lost.** When no piece converges (in practice: the corners would collide), the
//!   last feasible shape is kept and flagged; the next solve resumes from it.
//! - **Table: one branch per phase.** A phase moves the pressures along one straight segment
//!   (the ramp only sets the speed), and the shape is quasi-static, so a phase's shapes are one
//!   continuation branch κ(λ) over the segment, λ ∈ [0, 1]. [`deformation_table`] solves it at
//!   adaptive knots (at most [`MAX_STEP`] apart; predicted by linear extrapolation through the
//!   last two knots, the spacing set by the predictor's error; a forced knot where an edge's
//!   pressure crosses the threshold c0, the law's kink) and interpolates each sample by cubic
//!   Hermite in λ. Knots sit on the phase's samples: the last sample within the adaptive step,
//!   or the next sample when the step falls short of it. Contact makes κ(λ) kink wherever a
//!   sample enters contact, so the predictor's error alone would space the knots finer than
//!   the samples (≈ 240 knots for phase 2's 175 samples); on the samples a knot is exact and
//!   no sample needs a finer one. A phase that retraces the previous segment backwards (the
//!   release after a bend, the last release after the first stiffening) reads the same branch
//!   backwards: continuation back from the branch's end, or from the shape held where closure
//!   was lost, follows the same branch (the path is reversible, tested). A hold repeats the
//!   shape. A phase starting from a held shape whose segment is not a retrace falls back to
//!   sample-by-sample continuation.
//! - **Locating lost closure.** A knot that fails halves the spacing, which then never grows
//!   again; closure counts as lost at the last knot once the spacing is below `CLOSURE_TOL`
//!   (1 Pa along the segment) or after `MAX_FAILS` failures. The held shape is that last
//!   knot's, and near the collision the shape moves like the square root of the distance to
//!   it, so the rolling stage needs it located finely (stopping at 40 Pa instead of 1 Pa moves
//!   the level stride by −0.27 mm, measured). The failures are kept cheap: from the first one
//!   on, every solve starts from one fresh Jacobian at the last knot, may not recompute it, and
//!   has at most 6 iterations; a predictor that does not close fails at its first residual.
//! # What it gives on the paper schedule (defaults, 5 ms samples)
//! Construction frame, mm (corner 1 at the origin): 0 s and 5 s undeformed, CoM (100, −57.7),
//! r_p 81.65; 1 s and 4 s (edge 1 at 0.06 MPa, an arc turning 73°) corner 2 (186.7, 0), corner 3
//! (93.4, −176.9), CoM (93.4, −65.7), r_p 75.87; 1.5 s and 3.5 s (edge 2 at 0.1 MPa, in contact)
//! corners (198.9, 0), (150.5, −128.6), CoM (102.4, −42.6), r_p 67.85. Edge 2's curl pushes edges
//! 1 and 3 outwards (their turning goes to −101° and −126°) and the triangle of chords
//! flattens: at p₂ ≈ 0.19 MPa (t = 1.875 s) corner 3 reaches the line through corners 1 and 2
//! (corners (167.5, 0), (158.0, −0.0); edge 2 turns 366°, its corners 9.6 mm apart; CoM
//! (102.1, −0.8), r_p 57.0) and closure is lost until the release brings p₂ back below that
//! (t = 3.15 s); the path is reversible (1 s and 4 s agree to 1e-8 m). Largest penetration
//! 0.48 mm, largest node move between samples 2.9 mm.
//!
//! # Cost
//! Sample by sample the paper table (1001 samples) took 8.7k residual evaluations (≈ 1.4 s,
//! 0.9–1.5 s as measured across schedules). Counted with a residual counter on the paper
//! schedule, defaults:
//!
//! | | before (branches, differenced Jacobian) | now |
//! |---|---|---|
//! | residuals | 4325 (phase 1: 155, phase 2: 4136, phase 5: 34) | 1232 (44, 1116, 72) |
//! | of which in Jacobians | 2760 (23 × 120) | none (12 Jacobians of 120 shapes each) |
//! | locating lost closure | ≈ 2000 residuals, 14 Jacobians | ≈ 280 residuals, 1 Jacobian |
//! | knots of phase 2 | 241 | 139 |
//! | `sorofit simulate rolling` (wall, median of 7) | 0.40 s | 0.16 s |
//!
//! The last row is `farm-bench -n 7 --vs '<before> simulate rolling --out r.csv' -- sorofit
//! simulate rolling --out r.csv`, paired runs on this shared 2-core machine at a load average
//! of ≈ 1.4 (the 5-s roll itself is ≈ 40 ms of it). In a loop at a contact state (0.06,
//! 0.15, 0) MPa on the same machine: a shape ≈ 9 µs, the contact search ≈ 40 µs, a residual
//! ≈ 45 µs (≈ 140 µs before: three trigonometric calls per sample, a closest-point search
//! in index order and per-call allocations), a Jacobian ≈ 1.8 ms and its inverse ≈ 1.5 ms.
//! The table alone (`cargo bench --bench rolling -- deformation`) takes 79 ms (75–86) at a
//! load average of 1.5, 114 ms at 3. So the 60-ms process is not reached: the contact search
//! dominates a residual, phase 2 still needs ≈ 6 residuals a knot, and each Jacobian with its
//! inverse costs ≈ 70 residuals. The branch table is more accurate than before, not less: nodes agree
//! with sample-by-sample continuation to 2.4 µm where both are feasible (41 µm before, where
//! the knots straddled the onset of contact; tested,
//! `branch_table_matches_sample_by_sample_continuation`), with the same feasibility flags; the
//! held shapes differ by 23 µm, the sample-by-sample one stopping short of the collision. The
//! level stride is 102.84 mm (102.92 before), the 8° one 25.52 mm (25.51).
//!
//! # Layout
//! This module holds the entry points, [`shape_at`] and [`deformation_table`] with its phases;
//! `shape` builds a profile from the curvatures and finds its edge–edge contacts, `residual` is
//! the segments' constitutive law and the equations' residual, Jacobian and Newton–Broyden
//! solve, and `branch` the continuation in pressure.
//!
//! # Why hand-written
//! The residual is non-smooth (the contact set changes, the law has kinks) and cheap to evaluate
//! but not to differentiate by hand; the system is small (120 unknowns), so a dense Newton–Broyden
//! loop on nalgebra's LU is simpler than wiring argmin's solvers, which take no warm Jacobian.

mod branch;
mod residual;
mod shape;

use nalgebra::DMatrix;

use branch::Branch;
use shape::System;

use super::schedule::Schedule;
use super::{Point, Rolling, ShapeTable, NODES_PER_EDGE};
use crate::error::{Error, Result};

/// Largest pressure change (Pa) in one continuation piece.
pub const MAX_STEP: f64 = 5e3;
/// Target of a branch knot's predictor error (1/m of segment curvature).
const KNOT_TOL: f64 = 2e-3;

const K: usize = NODES_PER_EDGE;
/// Contact samples per segment.
const SUB: usize = 4;
/// Samples per edge, both ends included.
const FINE: usize = K * SUB + 1;
/// Unknowns: one curvature per segment.
const N: usize = 3 * K;
/// Segments per culling box when searching for the closest point.
const CHUNK: usize = 8;
/// Culling boxes per edge.
const CHUNKS: usize = (FINE - 1).div_ceil(CHUNK);
/// Newton iterations per solve.
const MAX_ITER: usize = 40;
/// Newton iterations per branch knot: from the predictor a knot converges in a few; one that
/// does not is cheaper retried at half the spacing (near lost closure that saves ≈ 5k
/// residuals a table).
const BRANCH_ITER: usize = 12;
/// Newton iterations per branch knot once a knot has failed.
const LOCATE_ITER: usize = 6;
/// Step halvings in the line search.
const MAX_HALVINGS: usize = 12;
/// Resolution (Pa along the segment) to which a branch locates where closure is lost.
const CLOSURE_TOL: f64 = 1.0;
/// Failed solves a branch may spend locating where closure is lost (halving a 5-kPa step to
/// 1 Pa takes 13).
const MAX_FAILS: usize = 16;
/// Halvings of a pressure increment before giving up.
const MAX_SPLITS: usize = 4;

/// A solved deformation: the pressures, the curvatures, and the Jacobian for the next warm start.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    pressures: [f64; 3],
    kappa: Vec<f64>,
    jacobian: Option<DMatrix<f64>>,
    /// The pressure increment that could not be followed, while closure is lost.
    blocked: Option<[f64; 3]>,
}

impl State {
    /// The undeformed robot at zero pressure.
    pub fn undeformed() -> Self {
        State {
            pressures: [0.0; 3],
            kappa: vec![0.0; N],
            jacobian: None,
            blocked: None,
        }
    }

    /// The pressures this state was solved at (Pa); behind the requested ones when closure was
    /// lost.
    pub fn pressures(&self) -> [f64; 3] {
        self.pressures
    }

    /// Segment curvatures (1/m), K per edge, edges 1, 2, 3 in turn.
    pub fn curvatures(&self) -> &[f64] {
        &self.kappa
    }
}

/// The shape at `pressures` (Pa), continued from `warm` (from the undeformed robot at zero
/// pressure when `None`): the profile's `3·K` nodes, the state for the next call, and whether
/// the target was reached. When it was not (closure impossible), the nodes and state are the
/// last feasible ones on the way.
///
/// # Errors
/// [`Error::Invalid`] for an unphysical model or a pressure that is not finite and ≥ 0.
pub fn shape_at(
    model: &Rolling,
    pressures: [f64; 3],
    warm: Option<&State>,
) -> Result<(Vec<Point>, State, bool)> {
    model.check()?;
    if pressures.iter().any(|p| !(p.is_finite() && *p >= 0.0)) {
        return Err(Error::Invalid(format!(
            "rolling: pressures must be finite and ≥ 0 Pa, got {pressures:?}"
        )));
    }
    let sys = System::new(model);
    let start = warm.cloned().unwrap_or_else(State::undeformed);
    let (state, reached) = sys.continue_to(start, pressures);
    let geo = sys.geometry(&state.kappa).ok_or_else(|| {
        Error::Invalid("rolling: the warm-start state does not close".to_string())
    })?;
    Ok((geo.nodes(), state, reached))
}

/// Shapes every `dt` (≈ 5 ms; adjusted so that samples fall on 0 and the end) along `schedule`,
/// by continuation from the undeformed robot.
///
/// Each phase moves the pressures along one straight segment and the shape is quasi-static, so
/// a phase's shapes are one continuation branch κ(w) over the ramp weight w (module doc,
/// "Table: one branch per phase"), solved once at adaptive knots ([`Branch`]) and interpolated at the samples. A phase
/// that retraces the previous one's segment backwards (a release after a bend) reuses its
/// branch reversed; a hold repeats the shape.
///
/// # Errors
/// [`Error::Invalid`] for a `dt` that is not finite and > 0, more than 10⁶ samples, or an
/// unphysical model.
pub fn deformation_table(model: &Rolling, schedule: &Schedule, dt: f64) -> Result<ShapeTable> {
    model.check()?;
    let duration = schedule.duration();
    if !(dt.is_finite() && dt > 0.0) {
        return Err(Error::Invalid(format!(
            "deformation table: dt must be finite and > 0 s, got {dt}"
        )));
    }
    let steps = (duration / dt).ceil();
    if steps > 1e6 {
        return Err(Error::Invalid(format!(
            "deformation table: {steps} samples of {dt} s over {duration} s exceed 10⁶"
        )));
    }
    let steps = (steps as usize).max(1);
    let sys = System::new(model);
    let mut table = ShapeTable {
        t: Vec::with_capacity(steps + 1),
        nodes: Vec::with_capacity(steps + 1),
        feasible: Vec::with_capacity(steps + 1),
        pressures: Vec::with_capacity(steps + 1),
    };
    let mut branches: Vec<Branch> = Vec::new();
    // How the current phase's shapes are found, and which branch end (index, at its end) the
    // state at the phase's start is.
    let mut phase: Option<(usize, Source)> = None;
    let mut state = State::undeformed();
    let mut origin: Option<(usize, bool)> = None;
    for k in 0..=steps {
        let t = duration * k as f64 / steps as f64;
        let (i, w) = schedule.phase_at(t);
        let p = schedule.pressures(t);
        if phase.as_ref().is_none_or(|(j, _)| *j != i) {
            // Leaving phase j: the state at its end becomes the next one's start.
            if let Some((_, src)) = phase.take() {
                (state, origin) = src.end(&branches, state, origin);
            }
            let (from, to) = (schedule.start_of(i), schedule.phases()[i].targets);
            let src = if from == to {
                Source::Hold
            } else {
                match origin {
                    Some((b, true)) if branches[b].from == to && branches[b].to == from => {
                        Source::Reversed(b)
                    }
                    Some((b, false)) if branches[b].from == from && branches[b].to == to => {
                        Source::Forward(b)
                    }
                    _ if state.blocked.is_none() => {
                        // The ramp weights of this phase's samples, where the table reads it.
                        let mut grid: Vec<f64> = (k..=steps)
                            .map(|q| schedule.phase_at(duration * q as f64 / steps as f64))
                            .take_while(|(j, _)| *j == i)
                            .map(|(_, w)| w)
                            .collect();
                        grid.dedup();
                        branches.push(sys.branch(&state, from, to, &grid));
                        Source::Forward(branches.len() - 1)
                    }
                    _ => Source::Samples,
                }
            };
            phase = Some((i, src));
        }
        let (kappa, reached) = match phase.as_ref().map(|(_, s)| s) {
            Some(Source::Forward(b)) => branches[*b].at(w),
            Some(Source::Reversed(b)) => branches[*b].at(1.0 - w),
            Some(Source::Samples) => {
                let (next, reached) = sys.continue_to(state.clone(), p);
                state = next;
                (state.kappa.clone(), reached)
            }
            _ => (state.kappa.clone(), state.blocked.is_none()),
        };
        let geo = sys.geometry(&kappa).ok_or_else(|| {
            Error::Invalid(format!("deformation table: no closed shape at t = {t} s"))
        })?;
        table.t.push(t);
        table.nodes.push(geo.nodes());
        table.feasible.push(reached);
        table.pressures.push(p);
    }
    Ok(table)
}

/// How a phase's shapes are found.
enum Source {
    /// Pressures held: the phase's starting shape throughout.
    Hold,
    /// Branch `b` read forwards, w = λ.
    Forward(usize),
    /// Branch `b` read backwards, λ = 1 − w (the phase retraces its segment).
    Reversed(usize),
    /// Sample by sample from a held shape whose segment is not retraced (continuation from it
    /// to each sample's pressures, as [`shape_at`] does).
    Samples,
}

impl Source {
    /// The state at the phase's end from the state at its start, and which branch end it is.
    fn end(
        &self,
        branches: &[Branch],
        state: State,
        origin: Option<(usize, bool)>,
    ) -> (State, Option<(usize, bool)>) {
        match self {
            Source::Hold => (state, origin),
            Source::Forward(b) => (branches[*b].last.clone(), Some((*b, true))),
            Source::Reversed(b) => (branches[*b].first.clone(), Some((*b, false))),
            Source::Samples => (state, None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robots::rolling::model::mass_properties;
    use crate::robots::rolling::model::schedule::Phase;
    use std::f64::consts::PI;

    /// The paper's robot.
    pub(super) fn model() -> Rolling {
        Rolling::paper().unwrap()
    }

    /// κ = f⁻¹(p) (1/m) for `p` in MPa, solved independently of the crate by bisection on the
    /// paper's cubic (κ in 1/mm there; p above c0 = 0.041 MPa).
    fn paper_curvature(p: f64) -> f64 {
        let f = |k: f64| 0.041 + 3.374 * k - 70.241 * k * k + 1359.551 * k * k * k - p;
        let (mut lo, mut hi) = (0.0, 0.02);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 {
                hi = mid
            } else {
                lo = mid
            }
        }
        0.5 * (lo + hi) * 1e3
    }

    #[test]
    fn zero_pressure_is_the_equilateral_triangle() {
        let m = model();
        let (nodes, _, ok) = shape_at(&m, [0.0; 3], None).unwrap();
        assert!(ok);
        assert_eq!(nodes.len(), 3 * K);
        let l = 0.2;
        let c = [nodes[0], nodes[K], nodes[2 * K]];
        let expect = [[0.0, 0.0], [l, 0.0], [l / 2.0, -l * 3f64.sqrt() / 2.0]];
        for (a, b) in c.iter().zip(expect) {
            assert!(
                (a[0] - b[0]).abs() < 1e-14 && (a[1] - b[1]).abs() < 1e-14,
                "{a:?} vs {b:?}"
            );
        }
        let (g, rp) = mass_properties(&nodes);
        assert!((g[0] - 0.1).abs() < 1e-14 && (g[1] + 0.057_735_026_918_962_58).abs() < 1e-14);
        assert!((rp - l / 6f64.sqrt()).abs() < 1e-14);
    }

    /// Circle through three points: (centre, radius).
    fn circle(a: Point, b: Point, c: Point) -> (Point, f64) {
        let d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]));
        let sq = |p: Point| p[0] * p[0] + p[1] * p[1];
        let ux = (sq(a) * (b[1] - c[1]) + sq(b) * (c[1] - a[1]) + sq(c) * (a[1] - b[1])) / d;
        let uy = (sq(a) * (c[0] - b[0]) + sq(b) * (a[0] - c[0]) + sq(c) * (b[0] - a[0])) / d;
        ([ux, uy], (a[0] - ux).hypot(a[1] - uy))
    }

    #[test]
    fn single_edge_is_an_arc_of_the_free_curvature() {
        let m = model();
        let (nodes, state, ok) = shape_at(&m, [0.06e6, 0.0, 0.0], None).unwrap();
        assert!(ok);
        let kappa = paper_curvature(0.06);
        assert!((kappa - 6.34).abs() < 0.05, "κ = {kappa} 1/m");
        // Edge 1's nodes (and the far corner) all lie on one circle of radius 1/κ.
        let mut pts: Vec<Point> = nodes[0..K].to_vec();
        pts.push(nodes[K]);
        let (c, r) = circle(pts[0], pts[K / 2], pts[K]);
        assert!(
            (r - 1.0 / kappa).abs() < 1e-9 / kappa,
            "r = {r} vs {}",
            1.0 / kappa
        );
        for p in &pts {
            assert!(((p[0] - c[0]).hypot(p[1] - c[1]) - r).abs() < 1e-12);
        }
        // Bowed inwards (below the chord), the other edges straight (no contact at 0.06 MPa).
        assert!(pts[K / 2][1] < 0.0);
        assert!(state.curvatures()[K..].iter().all(|&k| k == 0.0));
        // Chord of an arc: 2·sin(κL/2)/κ.
        let chord = 2.0 * (kappa * 0.1).sin() / kappa;
        assert!((nodes[K][0] - chord).abs() < 1e-12);
    }

    /// Total turning of each edge (degrees).
    pub(super) fn turning(state: &State) -> [f64; 3] {
        let h = 0.2 / K as f64;
        [0, 1, 2]
            .map(|i| state.curvatures()[i * K..(i + 1) * K].iter().sum::<f64>() * h * 180.0 / PI)
    }

    /// The profile's edges as closed polylines of nodes, corners included at both ends.
    pub(super) fn edges(nodes: &[Point]) -> [Vec<Point>; 3] {
        [0, 1, 2].map(|i| (0..=K).map(|j| nodes[(i * K + j) % (3 * K)]).collect())
    }

    fn cross(a: Point, b: Point, c: Point) -> f64 {
        (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    }

    /// Whether segments ab and cd cross properly: each pair of ends strictly on both sides of
    /// the other segment, by more than 1e-12 m² (a 5-mm segment 0.2 nm off the line), so that
    /// round-off on a straight edge's collinear segments is no crossing.
    fn crosses(a: Point, b: Point, c: Point, d: Point) -> bool {
        let (d1, d2) = (cross(a, b, c), cross(a, b, d));
        let (d3, d4) = (cross(c, d, a), cross(c, d, b));
        let apart = |x: f64, y: f64| x * y < 0.0 && x.abs().min(y.abs()) > 1e-12;
        apart(d1, d2) && apart(d3, d4)
    }

    /// Number of proper crossings between non-adjacent segments of one edge.
    pub(super) fn self_crossings(e: &[Point]) -> usize {
        let mut n = 0;
        for a in 0..e.len() - 1 {
            for b in a + 2..e.len() - 1 {
                n += usize::from(crosses(e[a], e[a + 1], e[b], e[b + 1]));
            }
        }
        n
    }

    /// Brute-force penetration depth of the nodes into the other edges: distance to the closest
    /// segment of the other edge when on its exterior (left) side, no culling, no cutoff.
    pub(super) fn max_depth(nodes: &[Point]) -> f64 {
        let e = edges(nodes);
        let mut worst: f64 = 0.0;
        for i in 0..3 {
            for &p in &e[i][1..K] {
                for j in (0..3).filter(|&j| j != i) {
                    let (mut best, mut side) = (f64::INFINITY, 0.0);
                    for s in 0..K {
                        let (a, b) = (e[j][s], e[j][s + 1]);
                        let t = [b[0] - a[0], b[1] - a[1]];
                        let u = ((p[0] - a[0]) * t[0] + (p[1] - a[1]) * t[1])
                            / (t[0] * t[0] + t[1] * t[1]);
                        if !(0.0..=1.0).contains(&u) {
                            continue;
                        }
                        let d = (p[0] - a[0] - u * t[0]).hypot(p[1] - a[1] - u * t[1]);
                        if d < best {
                            best = d;
                            side = cross(a, b, p);
                        }
                    }
                    if side > 0.0 && best < 0.02 {
                        worst = worst.max(best);
                    }
                }
            }
        }
        worst
    }

    #[test]
    fn paper_schedule_table() {
        let m = model();
        let s = Schedule::paper();
        let started = std::time::Instant::now();
        let table = deformation_table(&m, &s, 5e-3).unwrap();
        eprintln!("table built in {:.2?} (not asserted)", started.elapsed());
        assert_eq!(table.t.len(), 1001);
        assert!((table.t[1000] - 5.0).abs() < 1e-12);
        for k in (0..=1000).step_by(100) {
            let n = &table.nodes[k];
            let (g, rp) = mass_properties(n);
            let mm = |p: Point| format!("({:.1}, {:.1})", p[0] * 1e3, p[1] * 1e3);
            eprintln!(
                "t = {:.1} s feasible {} corners {} {} {} CoM {} r_p {:.2} mm",
                table.t[k],
                table.feasible[k],
                mm(n[0]),
                mm(n[K]),
                mm(n[2 * K]),
                mm(g),
                rp * 1e3
            );
        }
        // Start and end undeformed, and the stiffened edge alone at 1 s and 4 s.
        for k in [0, 1000] {
            let (g, rp) = mass_properties(&table.nodes[k]);
            assert!((g[0] - 0.1).abs() < 1e-12 && (rp - 0.2 / 6f64.sqrt()).abs() < 1e-12);
        }
        // No hysteresis: 1 s and 4 s (edge 1 alone at 0.06 MPa) agree to the solver tolerance.
        for (a, b) in table.nodes[200].iter().zip(&table.nodes[800]) {
            assert!((a[0] - b[0]).hypot(a[1] - b[1]) < 1e-8);
        }
        // Closure is lost only around the peak of edge 2's pressure, never in the stiffening
        // phase or the final release.
        let lost: Vec<f64> = table
            .t
            .iter()
            .zip(&table.feasible)
            .filter(|(_, f)| !**f)
            .map(|(t, _)| *t)
            .collect();
        eprintln!(
            "closure lost on {} samples, {:?} … {:?} s",
            lost.len(),
            lost.first(),
            lost.last()
        );
        assert!(lost.iter().all(|&t| t > 1.5 && t < 3.5));
        // No interpenetration beyond the penalty's: ≤ 1 mm (L/200), none inside an edge.
        let mut worst: f64 = 0.0;
        for (k, n) in table.nodes.iter().enumerate() {
            worst = worst.max(max_depth(n));
            for (i, e) in edges(n).iter().enumerate() {
                assert_eq!(self_crossings(e), 0, "t = {} edge {i}", table.t[k]);
            }
        }
        eprintln!("largest penetration {:.3} mm", worst * 1e3);
        assert!(worst < 1e-3, "penetration {worst} m");
        // Continuity: no sample-to-sample move much larger than its neighbours' (a snap), and
        // none over 5 mm per 5 ms.
        let step: Vec<f64> = table
            .nodes
            .windows(2)
            .map(|w| {
                w[0].iter()
                    .zip(&w[1])
                    .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
                    .fold(0.0, f64::max)
            })
            .collect();
        let biggest = step.iter().copied().fold(0.0, f64::max);
        eprintln!("largest node move per sample {:.3} mm", biggest * 1e3);
        assert!(biggest < 5e-3);
        for k in 1..step.len() - 1 {
            let around = step[k - 1].max(step[k + 1]);
            assert!(
                step[k] <= 3.0 * around + 2e-4,
                "jump at t = {}: {} vs {}",
                table.t[k],
                step[k],
                around
            );
        }
    }

    #[test]
    fn a_ramped_edge_follows_its_free_arcs() {
        // Edge 1 alone ramped to 0.06 MPa (cosine over 0.2 s, no contact): the samples between
        // the branch's knots are interpolated, and every shape must still be the free arc,
        // κ = f⁻¹(P), here by bisection on the paper's cubic (1/mm, MPa), to the interpolation's
        // tolerance on arcs of κ < 6.4 1/m: KNOT_TOL/8 in κ where the knots are spaced by the
        // predictor's error, ≈ 2× that in the interval after the threshold's kink, where the
        // one-sided slope of the new piece is coarser (5.6e-4 1/m measured).
        let m = model();
        let s = Schedule::new(vec![Phase::new(0.2, [0.06e6, 0.0, 0.0])]).unwrap();
        let table = deformation_table(&m, &s, 0.01).unwrap();
        let mut arcs = 0;
        for (nodes, p) in table.nodes.iter().zip(&table.pressures) {
            let target = p[0] / 1e6;
            if target <= 0.0415 {
                continue;
            }
            let kappa = paper_curvature(target);
            let (_, r) = circle(nodes[0], nodes[K / 2], nodes[K]);
            assert!(
                (1.0 / r - kappa).abs() < KNOT_TOL / 2.0,
                "P = {target} MPa: 1/r = {}, κ = {kappa}",
                1.0 / r
            );
            arcs += 1;
        }
        assert!(arcs > 5, "{arcs} samples above the threshold");
    }

    #[test]
    fn schedule_phase_new_is_used() {
        let s = Schedule::new(vec![Phase::new(0.1, [0.0; 3])]).unwrap();
        let t = deformation_table(&model(), &s, 0.05).unwrap();
        assert_eq!(t.t, vec![0.0, 0.05, 0.1]);
    }

    /// A coarse table takes bigger pressure steps through the stretch where closure is lost;
    /// the first release from the held shape can then fail to converge. It must still regain
    /// closure later in the release and end the cycle undeformed (the cycles are chained on
    /// that), losing closure over the same stretch as the fine table (1.875–3.15 s).
    #[test]
    fn a_coarse_table_regains_closure_and_ends_undeformed() {
        let t = deformation_table(&model(), &Schedule::paper(), 0.05).unwrap();
        let last = t.nodes.len() - 1;
        let gap = t.nodes[last]
            .iter()
            .zip(&t.nodes[0])
            .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
            .fold(0.0, f64::max);
        assert!(gap < 1e-9, "end shape {gap:e} m from the start");
        let lost: Vec<f64> =
            t.t.iter()
                .zip(&t.feasible)
                .filter(|(_, f)| !**f)
                .map(|(t, _)| *t)
                .collect();
        assert!(!lost.is_empty());
        assert!(lost[0] > 1.8 && *lost.last().unwrap() < 3.3, "{lost:?}");
    }
}
