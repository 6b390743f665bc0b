//! Triangular closed-chain soft rolling robot (docs/models.md §3; Wang, Fei & Liu, Mechatronics
//! 2019).
//!
//! A triangular prism of PVC membrane whose three edges (length L) each carry a curl pneumatic
//! muscle on the inner face. Two stages: a quasi-static deformation stage, pressures → shape
//! ([`deform`]), and a rigid-body rolling stage driven by the time-varying shape (`dynamics`).
//! The actuation is a piecewise pressure [`schedule`].
//!
//! # Geometry shared by both stages
//! A shape is one closed polyline of `3·K` nodes ([`NODES_PER_EDGE`] = K) in the *construction
//! frame*: corner 1 at the origin, corner 2 on the +x axis, the triangle below the x axis, so the
//! undeformed corners are (0, 0), (L, 0), (L/2, −L·√3/2). Edge 1 runs from corner 1 to corner 2
//! (nodes `0..K`), edge 2 from corner 2 to corner 3 (nodes `K..2K`), edge 3 from corner 3 back to
//! corner 1 (nodes `2K..3K`); node `i·K` is corner `i + 1` and the closing node is not repeated.
//! The traversal is clockwise, the interior on its right. Node `j` of an edge sits at arc length
//! `j·L/K` from its first corner, so shapes interpolate node-wise. All coordinates are metres.
//!
//! Mass is uniform per unit length along the profile (paper eqs. 11–12). [`mass_properties`]
//! integrates the closed polyline exactly: the undeformed triangle has its CoM at
//! (L/2, −L/(2√3)) and gyration radius exactly L/√6 (81.65 mm for L = 200 mm). The paper's 83.67 mm
//! (Table 2, row 1) comes from averaging 21 points per edge with the corners counted twice, a
//! +2.5 % discretisation bias that is not copied here.
//!
//! # Parameters
//! | name | unit | default | range | meaning |
//! |---|---|---|---|---|
//! | edge_length | mm | 200 | 50–500 | L |
//! | mass | g | 110 | 10–1000 | total mass |
//! | c0 | MPa | 0.041 | – | free-bending cubic: threshold |
//! | c1 | MPa·mm | 3.374 | – | free-bending cubic: linear coefficient |
//! | c2 | MPa·mm² | −70.241 | – | free-bending cubic: quadratic coefficient |
//! | c3 | MPa·mm³ | 1359.551 | – | free-bending cubic: cubic coefficient |
//! | k_out | MPa·mm | 2.5 | 0.5–20 | outward compliance below threshold (this project's addition) |
//! | contact_ratio | MPa/mm³ | 10/3612 | – | edge–edge penalty k_c/S_p |
//! | kn | N/mm² | 10 | 0.1–1000 | ground normal stiffness per mm of profile |
//! | cn | N·s/mm² | 2e-3 | 0–1 | ground normal damping per mm |
//! | mu | – | 0.5 | 0.05–2 | Coulomb friction |
//! | ct | N·s/mm² | 2e-6 | 0–1e-2 | tangential damping per mm |
//!
//! `contact_ratio` is the penalty stiffness k_c (MPa) over the section's static moment S_p (mm³).
//! Its unit was first specified as 1/mm³, but `M/S_p = contact_ratio·∬δ` is a pressure, so the
//! unit that makes the value 10/3612 mean k_c = 10 MPa, S_p = 3612 mm³ is MPa/mm³ (SI: Pa/m³;
//! docs/models.md §3).
//! Ranges marked – are unbounded (±∞).

pub mod bending;
pub mod deform;
pub mod dynamics;
pub mod schedule;
pub mod simulate;

use crate::error::{Error, Result};
use crate::params::{spec, ParamSet, ParamSpec};
use bending::{slope_minimum, BendingLaw};

/// Constant-curvature segments per edge (K): nodes per edge in a shape, corners included once.
pub const NODES_PER_EDGE: usize = 40;

const INF: f64 = f64::INFINITY;

/// Parameters of the rolling robot (the table of docs/models.md §3).
pub const SCHEMA: &[ParamSpec] = &[
    spec(
        "edge_length",
        "mm",
        1e-3,
        200.0,
        50.0,
        500.0,
        "edge length L",
    ),
    spec("mass", "g", 1e-3, 110.0, 10.0, 1000.0, "total mass"),
    spec(
        "c0",
        "MPa",
        1e6,
        0.041,
        -INF,
        INF,
        "free-bending cubic: threshold pressure",
    ),
    spec(
        "c1",
        "MPa·mm",
        1e3,
        3.374,
        -INF,
        INF,
        "free-bending cubic: κ coefficient",
    ),
    spec(
        "c2",
        "MPa·mm²",
        1.0,
        -70.241,
        -INF,
        INF,
        "free-bending cubic: κ² coefficient",
    ),
    spec(
        "c3",
        "MPa·mm³",
        1e-3,
        1359.551,
        -INF,
        INF,
        "free-bending cubic: κ³ coefficient",
    ),
    spec(
        "k_out",
        "MPa·mm",
        1e3,
        2.5,
        0.5,
        20.0,
        "outward compliance below threshold",
    ),
    spec(
        "contact_ratio",
        "MPa/mm³",
        1e15,
        10.0 / 3612.0,
        -INF,
        INF,
        "edge–edge penalty k_c/S_p",
    ),
    spec(
        "kn",
        "N/mm²",
        1e6,
        10.0,
        0.1,
        1000.0,
        "ground normal stiffness per mm of profile",
    ),
    spec(
        "cn",
        "N·s/mm²",
        1e6,
        2e-3,
        0.0,
        1.0,
        "ground normal damping per mm",
    ),
    spec("mu", "–", 1.0, 0.5, 0.05, 2.0, "Coulomb friction"),
    spec(
        "ct",
        "N·s/mm²",
        1e6,
        2e-6,
        0.0,
        1e-2,
        "tangential damping per mm",
    ),
];

/// The rolling robot's physical parameters, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rolling {
    /// Edge length L (m).
    pub edge_length: f64,
    /// Total mass (kg).
    pub mass: f64,
    /// Free-bending cubic c0…c3 (Pa, Pa·m, Pa·m², Pa·m³).
    pub cubic: [f64; 4],
    /// Outward compliance below threshold K_out (Pa·m): κ = −ΔP/K_out.
    pub k_out: f64,
    /// Edge–edge penalty k_c/S_p (Pa/m³).
    pub contact_ratio: f64,
    /// Ground normal stiffness per length of profile (N/m²).
    pub kn: f64,
    /// Ground normal damping per length of profile (N·s/m²).
    pub cn: f64,
    /// Coulomb friction coefficient.
    pub mu: f64,
    /// Tangential damping per length of profile (N·s/m²).
    pub ct: f64,
}

impl Rolling {
    /// The model from a parameter set of model `rolling`.
    ///
    /// # Errors
    /// [`Error::UnknownParam`] when a parameter is missing; [`Error::Invalid`] when the values are
    /// not physical (see [`Rolling::check`]).
    pub fn from_params(p: &ParamSet) -> Result<Self> {
        let m = Rolling {
            edge_length: p.get("edge_length")?,
            mass: p.get("mass")?,
            cubic: [p.get("c0")?, p.get("c1")?, p.get("c2")?, p.get("c3")?],
            k_out: p.get("k_out")?,
            contact_ratio: p.get("contact_ratio")?,
            kn: p.get("kn")?,
            cn: p.get("cn")?,
            mu: p.get("mu")?,
            ct: p.get("ct")?,
        };
        m.check()?;
        Ok(m)
    }

    /// The model at its defaults (docs/models.md §3: the paper's cubic and geometry).
    ///
    /// # Errors
    /// Only if the schema were inconsistent (a programming error).
    pub fn paper() -> Result<Self> {
        Self::from_params(&ParamSet::from_schema("rolling", SCHEMA)?)
    }

    /// Checks that the values are physical: positive length, mass and K_out, a
    /// non-negative penalty, damping and friction, and a free-bending cubic that increases on
    /// κ ≥ 0 (so that κ = f⁻¹(P) exists for every P > c0). c0 may be negative: an actuator
    /// curved at rest, `f(κ_rest) = 0` (docs/models.md §3).
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the offending value.
    pub fn check(&self) -> Result<()> {
        let positive = [
            ("edge_length", self.edge_length),
            ("mass", self.mass),
            ("k_out", self.k_out),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::Invalid(format!(
                    "rolling: `{name}` must be finite and > 0 (SI value {v})"
                )));
            }
        }
        let non_negative = [
            ("contact_ratio", self.contact_ratio),
            ("kn", self.kn),
            ("cn", self.cn),
            ("mu", self.mu),
            ("ct", self.ct),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::Invalid(format!(
                    "rolling: `{name}` must be finite and ≥ 0 (SI value {v})"
                )));
            }
        }
        let [c0, c1, c2, c3] = self.cubic;
        if !(c0.is_finite() && c1.is_finite() && c2.is_finite() && c3.is_finite()) {
            return Err(Error::Invalid(
                "rolling: free-bending coefficients c0…c3 must be finite".to_string(),
            ));
        }
        // f′ = c1 + 2c2·κ + 3c3·κ² must stay > 0 for all κ ≥ 0: c3 ≥ 0 (else it turns down) and
        // its minimum over [0, ∞) positive. The vertex lies at −c2/(3c3); a huge bound stands
        // in for ∞ in `slope_minimum`.
        let (_, min_slope) = slope_minimum(&self.cubic, 1e12);
        if c3 < 0.0 || min_slope.is_nan() || min_slope <= 0.0 {
            return Err(Error::Invalid(format!(
                "rolling: the free-bending cubic must increase for all κ ≥ 0 \
                 (c3 = {c3:e} Pa·m³, minimum slope {min_slope:e} Pa·m)"
            )));
        }
        Ok(())
    }

    /// The free-bending law `f`, for `f(κ)` and `f⁻¹(P)`.
    ///
    /// With c0 ≥ 0 the law is flat (κ = 0) up to the threshold c0; with c0 < 0 the actuator is
    /// curved unpressurised, `f⁻¹(0) = κ_rest > 0`, and `f⁻¹(P) ≥ κ_rest` for every P ≥ 0.
    pub fn free_bending(&self) -> BendingLaw {
        // No data range: `curvature` inverts on the increasing branch from κ = 0.
        BendingLaw::new(self.cubic, 0.0)
    }
}

/// A point of the plane (m), as the metrics measure tracks.
pub use crate::metrics::Point;

/// Quasi-static shapes sampled along a pressure schedule.
///
/// Closed profile: the three edges as one polyline of `3·K` nodes in the construction frame
/// (corner 1 at the origin, corner 2 on the +x axis, the triangle below the x axis: undeformed
/// corners (0, 0), (L, 0), (L/2, −L·√3/2)); mass uniform per unit length along it. Node layout as
/// in the module doc; all vectors have one entry per sample time.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeTable {
    /// Sample times (s), increasing, from 0 to the schedule's duration.
    pub t: Vec<f64>,
    /// The profile at each time: `3·K` nodes (m).
    pub nodes: Vec<Vec<Point>>,
    /// `false` where closure was impossible and the last feasible shape was kept.
    pub feasible: Vec<bool>,
    /// Edge pressures at each time (Pa).
    pub pressures: Vec<[f64; 3]>,
}

/// Centre of mass and gyration radius `r_p` of a closed polyline with uniform line density.
///
/// Exact for the polyline (the segment from the last node back to the first included):
/// `r_g = Σ ℓ_k·m_k / Σ ℓ_k` with `m_k` the segment midpoints, and
/// `r_p² = Σ ℓ_k·(|a−r_g|² + (a−r_g)·(b−r_g) + |b−r_g|²)/3 / Σ ℓ_k` for segments `a → b`.
/// Fewer than two distinct nodes give NaNs.
pub fn mass_properties(nodes: &[Point]) -> (Point, f64) {
    let n = nodes.len();
    let segments = || (0..n).map(move |k| (nodes[k], nodes[(k + 1) % n]));
    let (mut total, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for (a, b) in segments() {
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        total += len;
        sx += len * 0.5 * (a[0] + b[0]);
        sy += len * 0.5 * (a[1] + b[1]);
    }
    if total.is_nan() || total <= 0.0 {
        return ([f64::NAN; 2], f64::NAN);
    }
    let g = [sx / total, sy / total];
    let mut second = 0.0;
    for (a, b) in segments() {
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let (ax, ay, bx, by) = (a[0] - g[0], a[1] - g[1], b[0] - g[0], b[1] - g[1]);
        second += len * (ax * ax + ay * ay + ax * bx + ay * by + bx * bx + by * by) / 3.0;
    }
    (g, (second / total).sqrt())
}

/// The three-point (quadratic-exact) slope at knot `k` of the increasing knots `t`, as a mix of
/// the secant slopes of the intervals beside it: slope = `wa`·secant(`a`) + `wb`·secant(`b`),
/// secant(i) being the slope over `t[i]..t[i + 1]`, one-sided at the ends. The shape table's
/// time interpolation and the deformation branches' interpolation in λ share it. Needs at least
/// three knots.
pub(crate) fn slope_weights(t: &[f64], k: usize) -> (usize, f64, usize, f64) {
    let m = t.len();
    if k == 0 {
        let (h0, h1) = (t[1] - t[0], t[2] - t[1]);
        (0, (2.0 * h0 + h1) / (h0 + h1), 1, -h0 / (h0 + h1))
    } else if k == m - 1 {
        let (h0, h1) = (t[m - 2] - t[m - 3], t[m - 1] - t[m - 2]);
        (m - 2, (2.0 * h1 + h0) / (h0 + h1), m - 3, -h1 / (h0 + h1))
    } else {
        let (h0, h1) = (t[k] - t[k - 1], t[k + 1] - t[k]);
        (k - 1, h1 / (h0 + h1), k, h0 / (h0 + h1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn equilateral(l: f64) -> Vec<Point> {
        vec![[0.0, 0.0], [l, 0.0], [l / 2.0, -l * 3f64.sqrt() / 2.0]]
    }

    #[test]
    fn undeformed_triangle_mass_properties() {
        let (g, rp) = mass_properties(&equilateral(0.2));
        assert!((g[0] - 0.1).abs() < 1e-15);
        assert!((g[1] + 0.057_735_026_918_962_58).abs() < 1e-15);
        assert!((rp - 0.2 / 6f64.sqrt()).abs() < 1e-15);
        assert!((rp - 0.081_649_658).abs() < 1e-9);
    }

    #[test]
    fn subdivided_triangle_is_the_same() {
        // Extra collinear nodes change nothing for a line density.
        let c = equilateral(0.2);
        let mut fine = Vec::new();
        for k in 0..3 {
            let (a, b) = (c[k], c[(k + 1) % 3]);
            for j in 0..7 {
                let u = j as f64 / 7.0;
                fine.push([a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])]);
            }
        }
        let (g, rp) = mass_properties(&fine);
        assert!((g[0] - 0.1).abs() < 1e-15 && (g[1] + 0.057_735_026_918_962_58).abs() < 1e-15);
        assert!((rp - 0.2 / 6f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn square_and_rectangle_closed_forms() {
        // Square of side a centred at (1, 2): every side at distance a/2, r_p² = a²/4 + a²/12.
        let a = 0.3;
        let sq = [
            [1.0 - a / 2.0, 2.0 - a / 2.0],
            [1.0 + a / 2.0, 2.0 - a / 2.0],
            [1.0 + a / 2.0, 2.0 + a / 2.0],
            [1.0 - a / 2.0, 2.0 + a / 2.0],
        ];
        let (g, rp) = mass_properties(&sq);
        assert!((g[0] - 1.0).abs() < 1e-14 && (g[1] - 2.0).abs() < 1e-14);
        assert!((rp * rp - a * a / 3.0).abs() < 1e-15);
        // Rectangle w × h at the origin: sides of length w at distance h/2 and vice versa,
        // r_p² = [2w(h²/4 + w²/12) + 2h(w²/4 + h²/12)] / (2w + 2h).
        let (w, h) = (4.0, 1.0);
        let rect = [[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]];
        let (g, rp) = mass_properties(&rect);
        let expected = (2.0 * w * (h * h / 4.0 + w * w / 12.0)
            + 2.0 * h * (w * w / 4.0 + h * h / 12.0))
            / (2.0 * w + 2.0 * h);
        assert!((g[0] - 2.0).abs() < 1e-14 && (g[1] - 0.5).abs() < 1e-14);
        assert!((rp * rp - expected).abs() < 1e-13);
    }

    #[test]
    fn regular_polygon_tends_to_circle() {
        // A ring of radius R: CoM at the centre, r_p → R; the n-gon's r_p² = R²·(1 − (s/R)²/6)
        // with s/R = 2 sin(π/n) the side over the radius (side at distance R cos(π/n)).
        let (r, n) = (0.05, 400);
        let poly: Vec<Point> = (0..n)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                [3.0 + r * a.cos(), -1.0 + r * a.sin()]
            })
            .collect();
        let (g, rp) = mass_properties(&poly);
        let half = std::f64::consts::PI / n as f64;
        let d = r * half.cos();
        let side = 2.0 * r * half.sin();
        assert!((g[0] - 3.0).abs() < 1e-14 && (g[1] + 1.0).abs() < 1e-14);
        assert!((rp * rp - (d * d + side * side / 12.0)).abs() < 1e-15);
        assert!((rp - r).abs() < 3e-5 * r);
    }

    #[test]
    fn degenerate_inputs_are_nan() {
        assert!(mass_properties(&[]).1.is_nan());
        assert!(mass_properties(&[[1.0, 1.0]]).1.is_nan());
        assert!(mass_properties(&[[1.0, 1.0], [1.0, 1.0]]).0[0].is_nan());
    }

    #[test]
    fn defaults_build_in_si() {
        let m = Rolling::paper().unwrap();
        assert!((m.edge_length - 0.2).abs() < 1e-15);
        assert!((m.mass - 0.11).abs() < 1e-15);
        assert!((m.k_out - 2500.0).abs() < 1e-9);
        // 10 MPa / 3612 mm³ in Pa/m³.
        assert!((m.contact_ratio / (10e6 / 3612e-9) - 1.0).abs() < 1e-12);
        assert!((m.cubic[0] - 41_000.0).abs() < 1e-6);
        // f⁻¹(0.2 MPa) of the paper's cubic: f(κ) − 0.2 changes sign between 0.049 and 0.050 1/mm.
        let k = m.free_bending().curvature(0.2e6);
        assert!(k > 49.0 && k < 50.0, "{k}");
    }

    #[test]
    fn non_increasing_cubic_is_rejected() {
        let mut m = Rolling::paper().unwrap();
        m.cubic = [41e3, 3.374e3, -500.0, 1.0];
        assert!(m.check().is_err());
        m.cubic = [41e3, 3.374e3, 0.0, -1.0];
        assert!(m.check().is_err());
    }

    /// An actuator curved at rest: c0 < 0 with f(1.5 1/m) = 0. The model accepts it, the law's
    /// inverse starts at κ_rest for P = 0 and increases, and the deformation stage bends every
    /// unpressurised edge to κ_rest.
    #[test]
    fn rest_curvature_law_has_a_valid_inverse() {
        let mut m = Rolling::paper().unwrap();
        let kr: f64 = 1.5;
        let [_, c1, c2, c3] = m.cubic;
        m.cubic[0] = -(c1 * kr + c2 * kr * kr + c3 * kr.powi(3));
        m.check().unwrap();
        let law = m.free_bending();
        let rest = law.curvature(0.0);
        assert!((rest - kr).abs() < 1e-9, "κ_rest {rest}");
        let mut prev = rest;
        for i in 1..=200 {
            let k = law.curvature(200e3 * f64::from(i) / 200.0);
            assert!(k > prev, "not increasing at step {i}");
            prev = k;
        }
        let (_, state, ok) = deform::shape_at(&m, [0.0, 0.0, 0.0], None).unwrap();
        assert!(ok);
        let k = state.curvatures();
        assert!(
            k.iter().all(|&k| (k - kr).abs() < 0.05),
            "curvatures at rest {:?}",
            &k[..3]
        );
        let (_, state, ok) = deform::shape_at(&m, [30e3, 0.0, 0.0], Some(&state)).unwrap();
        assert!(ok);
        assert!(state.curvatures()[0] > kr);
    }
}
