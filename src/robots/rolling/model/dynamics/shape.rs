//! A shape table prepared for the dynamics (module docs of [`super`], "Shape"): cubic Hermite
//! interpolation of the nodes relative to the CoM, and the inertia and the shape's angular
//! momentum as exact quadratic forms in the Hermite basis.

use crate::error::{Error, Result};
use crate::robots::rolling::model::{Point, ShapeTable};

/// A shape table prepared for the dynamics: node positions and Hermite slopes relative to the
/// CoM, and per-interval coefficients of the inertia I(t) and the shape's angular momentum h(t).
#[derive(Debug, Clone)]
pub struct RollShape {
    pub(super) t: Vec<f64>,
    pub(super) n: usize,
    pub(super) mass: f64,
    // At knot k, node i: position relative to the CoM and its time slope (index k·n + i).
    pub(super) rel: Vec<Point>,
    pub(super) rel_slope: Vec<Point>,
    // Interval k: I = Σ_{q≤r} G_qr·B_q·B_r (off-diagonal entries doubled), pairs in SYM order.
    pub(super) gram: Vec<[f64; 10]>,
    // Interval k: h = (1/Δ)·Σ_{q<r} K_qr·(B_q·B'_r − B_r·B'_q), pairs in SKEW order.
    pub(super) skew: Vec<[f64; 6]>,
    // Length of profile each node stands for in the ground contact (m): half of each adjacent
    // segment in the first shape, the same material share as its mass.
    pub(super) support: Vec<f64>,
    // Largest node distance from the CoM over the table (m).
    pub(super) reach: f64,
}

const SYM: [(usize, usize); 10] = [
    (0, 0),
    (0, 1),
    (0, 2),
    (0, 3),
    (1, 1),
    (1, 2),
    (1, 3),
    (2, 2),
    (2, 3),
    (3, 3),
];
const SKEW: [(usize, usize); 6] = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];

pub(super) fn dot(a: Point, b: Point) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

pub(super) fn cross(a: Point, b: Point) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

pub(super) fn sub(a: Point, b: Point) -> Point {
    [a[0] - b[0], a[1] - b[1]]
}

/// Cubic Hermite basis on τ ∈ [0, 1] (values, then d/dτ) for the data (p_k, Δ·m_k, p_k+1, Δ·m_k+1).
pub(super) fn hermite(tau: f64) -> ([f64; 4], [f64; 4]) {
    let t2 = tau * tau;
    let t3 = t2 * tau;
    (
        [
            2.0 * t3 - 3.0 * t2 + 1.0,
            t3 - 2.0 * t2 + tau,
            -2.0 * t3 + 3.0 * t2,
            t3 - t2,
        ],
        [
            6.0 * t2 - 6.0 * tau,
            3.0 * t2 - 4.0 * tau + 1.0,
            -6.0 * t2 + 6.0 * tau,
            3.0 * t2 - 2.0 * tau,
        ],
    )
}

impl RollShape {
    /// Prepares `table` for a body of `mass` (kg).
    ///
    /// Each segment (node i → i+1, and the last node → the first) keeps the mass it has in the
    /// first shape (uniform line density there); a closing node that repeats the first is a
    /// zero-length, massless segment.
    ///
    /// # Errors
    /// [`Error::Invalid`] for fewer than two times, times not strictly increasing, a shape count
    /// that differs from the time count, shapes of differing node counts or fewer than three
    /// nodes, non-finite coordinates, a first shape of zero length, or a mass that is not
    /// positive and finite.
    pub fn new(table: &ShapeTable, mass: f64) -> Result<Self> {
        let t = &table.t;
        let m = t.len();
        if m < 2 || table.nodes.len() != m {
            return Err(Error::Invalid(format!(
                "rolling: the shape table needs ≥ 2 times and one shape per time (got {} times, {} shapes)",
                m,
                table.nodes.len()
            )));
        }
        if let Some(w) = t
            .windows(2)
            .find(|w| !(w[0].is_finite() && w[1].is_finite() && w[1] > w[0]))
        {
            return Err(Error::Invalid(format!(
                "rolling: shape table times must be finite and increasing (found {} then {})",
                w[0], w[1]
            )));
        }
        if !(mass.is_finite() && mass > 0.0) {
            return Err(Error::Invalid(format!(
                "rolling: mass must be positive (got {mass} kg)"
            )));
        }
        let n = table.nodes[0].len();
        if n < 3 {
            return Err(Error::Invalid(format!(
                "rolling: a shape needs ≥ 3 nodes (got {n})"
            )));
        }
        for (k, shape) in table.nodes.iter().enumerate() {
            if shape.len() != n {
                return Err(Error::Invalid(format!(
                    "rolling: shape {k} (t = {} s) has {} nodes, shape 0 has {n}",
                    t[k],
                    shape.len()
                )));
            }
            if let Some(i) = shape
                .iter()
                .position(|p| !(p[0].is_finite() && p[1].is_finite()))
            {
                return Err(Error::Invalid(format!(
                    "rolling: shape {k} (t = {} s) has a non-finite node {i}",
                    t[k]
                )));
            }
        }
        let first = &table.nodes[0];
        let lens: Vec<f64> = (0..n)
            .map(|j| {
                let d = sub(first[(j + 1) % n], first[j]);
                d[0].hypot(d[1])
            })
            .collect();
        let total: f64 = lens.iter().sum();
        if total.is_nan() || total <= 0.0 {
            return Err(Error::Invalid(
                "rolling: the first shape has zero length".into(),
            ));
        }
        let seg_mass: Vec<f64> = lens.iter().map(|l| mass * l / total).collect();
        // The CoM of fixed segment masses is a fixed linear combination of the nodes.
        let weight: Vec<f64> = (0..n)
            .map(|i| (seg_mass[(i + n - 1) % n] + seg_mass[i]) / (2.0 * mass))
            .collect();

        let slope_at = |k: usize, i: usize| -> Point {
            let p = |k: usize| table.nodes[k][i];
            let secant = |k: usize| {
                let h = t[k + 1] - t[k];
                let d = sub(p(k + 1), p(k));
                [d[0] / h, d[1] / h]
            };
            // Three-point (quadratic-exact) slopes, one-sided at the ends.
            if m == 2 {
                return secant(0);
            }
            let mix = |a: Point, wa: f64, b: Point, wb: f64| {
                [wa * a[0] + wb * b[0], wa * a[1] + wb * b[1]]
            };
            let (a, wa, b, wb) = crate::robots::rolling::model::slope_weights(t, k);
            mix(secant(a), wa, secant(b), wb)
        };

        let mut rel = Vec::with_capacity(m * n);
        let mut rel_slope = Vec::with_capacity(m * n);
        let mut slopes = vec![[0.0; 2]; n];
        for k in 0..m {
            let nodes = &table.nodes[k];
            let (mut c, mut cd) = ([0.0; 2], [0.0; 2]);
            for i in 0..n {
                slopes[i] = slope_at(k, i);
                for d in 0..2 {
                    c[d] += weight[i] * nodes[i][d];
                    cd[d] += weight[i] * slopes[i][d];
                }
            }
            for i in 0..n {
                rel.push(sub(nodes[i], c));
                rel_slope.push(sub(slopes[i], cd));
            }
        }

        let mut gram = Vec::with_capacity(m - 1);
        let mut skew = Vec::with_capacity(m - 1);
        for k in 0..m - 1 {
            let dt = t[k + 1] - t[k];
            let e = |i: usize| -> [Point; 4] {
                let (a, b) = (k * n + i, (k + 1) * n + i);
                let (sa, sb) = (rel_slope[a], rel_slope[b]);
                [
                    rel[a],
                    [dt * sa[0], dt * sa[1]],
                    rel[b],
                    [dt * sb[0], dt * sb[1]],
                ]
            };
            let mut g = [0.0; 10];
            let mut h = [0.0; 6];
            let mut ea = e(0);
            for (j, &mj) in seg_mass.iter().enumerate() {
                let eb = e((j + 1) % n);
                // Segment j: ρ(σ) = (1−σ)·a + σ·b, so ∫|ρ|² dm = mj/3·(a·a + a·b + b·b) and
                // ∫ρ×ρ̇ dm = mj/6·(2a×ȧ + a×ḃ + b×ȧ + 2b×ḃ).
                for (slot, &(q, r)) in g.iter_mut().zip(&SYM) {
                    let v = dot(ea[q], ea[r])
                        + 0.5 * (dot(ea[q], eb[r]) + dot(eb[q], ea[r]))
                        + dot(eb[q], eb[r]);
                    let twice = if q == r { 1.0 } else { 2.0 };
                    *slot += twice * mj / 3.0 * v;
                }
                for (slot, &(q, r)) in h.iter_mut().zip(&SKEW) {
                    let v = 2.0 * cross(ea[q], ea[r])
                        + cross(ea[q], eb[r])
                        + cross(eb[q], ea[r])
                        + 2.0 * cross(eb[q], eb[r]);
                    *slot += mj / 6.0 * v;
                }
                ea = eb;
            }
            gram.push(g);
            skew.push(h);
        }
        let support = (0..n)
            .map(|i| 0.5 * (lens[(i + n - 1) % n] + lens[i]))
            .collect();
        let reach = rel.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max);
        Ok(RollShape {
            t: t.clone(),
            n,
            mass,
            rel,
            rel_slope,
            gram,
            skew,
            support,
            reach,
        })
    }

    /// I(t) = m·r_p(t)² on interval `k` at basis values `b`.
    pub(super) fn inertia(&self, k: usize, b: &[f64; 4]) -> f64 {
        self.gram[k]
            .iter()
            .zip(&SYM)
            .map(|(g, &(q, r))| g * b[q] * b[r])
            .sum()
    }

    /// h(t) = ∫ρ×ρ̇ dm on interval `k` at basis values `b`, `db` (d/dτ).
    pub(super) fn spin(&self, k: usize, b: &[f64; 4], db: &[f64; 4]) -> f64 {
        let dt = self.t[k + 1] - self.t[k];
        self.skew[k]
            .iter()
            .zip(&SKEW)
            .map(|(c, &(q, r))| c * (b[q] * db[r] - b[r] * db[q]))
            .sum::<f64>()
            / dt
    }

    /// Node `i`'s position relative to the CoM (body axes) on interval `k` at basis values `b`.
    pub(super) fn node(&self, k: usize, i: usize, b: &[f64; 4]) -> Point {
        let n = self.n;
        let dt = self.t[k + 1] - self.t[k];
        let (ra, rb) = (self.rel[k * n + i], self.rel[(k + 1) * n + i]);
        let (sa, sb) = (self.rel_slope[k * n + i], self.rel_slope[(k + 1) * n + i]);
        let (b1, b3) = (b[1] * dt, b[3] * dt);
        [
            b[0] * ra[0] + b1 * sa[0] + b[2] * rb[0] + b3 * sb[0],
            b[0] * ra[1] + b1 * sa[1] + b[2] * rb[1] + b3 * sb[1],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{rigid, triangle, L, MASS};
    use super::*;
    use crate::robots::rolling::model::mass_properties;

    #[test]
    fn mass_properties_of_the_prepared_table() {
        let shape = RollShape::new(&rigid(1.0), MASS).unwrap();
        let (b, db) = hermite(0.3);
        // L/√6 is the exact gyration radius of the equilateral triangle (docs/models.md §3.2).
        let i_exact = MASS * L * L / 6.0;
        assert!((shape.inertia(0, &b) - i_exact).abs() < 1e-12 * i_exact);
        assert!(shape.spin(0, &b, &db).abs() < 1e-15);
        let (c, rp) = mass_properties(&triangle(40));
        assert!((c[0] - 0.1).abs() < 1e-12 && (c[1] + L / (2.0 * 3f64.sqrt())).abs() < 1e-12);
        assert!((rp - L / 6f64.sqrt()).abs() < 1e-12);
        // Every node stands for its share of the profile: 3L in all.
        assert!((shape.support.iter().sum::<f64>() - 3.0 * L).abs() < 1e-15);
    }
}
