//! Triangular closed-chain rolling robot (MODELS.md §3; Wang, Fei & Liu, Mechatronics 2019).
//!
//! Placeholder for the merge: this branch carries only the rigid-body rolling stage
//! ([`dynamics`]) and the two shared types it consumes, defined identically by the deformation
//! stage's branch.

pub mod dynamics;

/// A point (x, y) in metres.
pub type Point = [f64; 2];

/// Closed profile: the three edges as one polyline of nodes in the construction frame
/// (corner 1 at the origin, corner 2 on the +x axis, the triangle below the x axis); mass uniform
/// per unit length along it.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeTable {
    /// Sample times (s), increasing.
    pub t: Vec<f64>,
    /// The profile at each time: the same number of nodes every time (m).
    pub nodes: Vec<Vec<Point>>,
    /// Whether the shape at each time closed; otherwise it repeats the last feasible one.
    pub feasible: Vec<bool>,
    /// Edge pressures at each time (Pa).
    pub pressures: Vec<[f64; 3]>,
}

/// CoM and gyration radius of the closed polyline `nodes` (segments i → i+1 and last → first)
/// for uniform line density, by the exact segment integrals (paper eqs. 11–12).
pub fn mass_properties(nodes: &[Point]) -> (Point, f64) {
    let n = nodes.len();
    let seg = |i: usize| (nodes[i], nodes[(i + 1) % n]);
    let len = |a: Point, b: Point| (b[0] - a[0]).hypot(b[1] - a[1]);
    let (mut total, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (a, b) = seg(i);
        let l = len(a, b);
        total += l;
        cx += l * (a[0] + b[0]) / 2.0;
        cy += l * (a[1] + b[1]) / 2.0;
    }
    if total <= 0.0 {
        return (nodes.first().copied().unwrap_or([0.0, 0.0]), 0.0);
    }
    let c = [cx / total, cy / total];
    let mut second = 0.0;
    for i in 0..n {
        let (a, b) = seg(i);
        let (a, b) = ([a[0] - c[0], a[1] - c[1]], [b[0] - c[0], b[1] - c[1]]);
        let dot = |u: Point, v: Point| u[0] * v[0] + u[1] * v[1];
        second += len(a, b) / 3.0 * (dot(a, a) + dot(a, b) + dot(b, b));
    }
    (c, (second / total).sqrt())
}
