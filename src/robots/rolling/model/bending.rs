//! The free-bending law of a fluidic elastomer actuator: pressure as a cubic in curvature,
//! `f(κ) = c0 + c1·κ + c2·κ² + c3·κ³` (docs/models.md §3.1), and its inverse `κ = f⁻¹(P)` on the
//! increasing branch.
//!
//! The law belongs to the robot: the deformation stage evaluates it thousands of times per table.
//! Fitting it to a free-bending test is the fit layer's job (`robots::rolling::cubic`), which builds on this
//! module and never the other way round.

/// Factors from the paper's units (MPa, MPa·mm, MPa·mm², MPa·mm³) to SI (Pa, Pa·m, Pa·m², Pa·m³).
const PAPER_TO_SI: [f64; 4] = [1e6, 1e3, 1.0, 1e-3];

/// The cubic law with coefficients `c` (SI: Pa, Pa·m, Pa·m², Pa·m³), inverted on its increasing
/// branch from κ = 0; `kappa_max` (1/m) is the largest curvature it is known to be increasing up
/// to (a fit's data range, or 0 for a law given by its coefficients alone), and bounds the first
/// bracket of the inversion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BendingLaw {
    /// Coefficients c0…c3 in Pa, Pa·m, Pa·m², Pa·m³.
    pub c: [f64; 4],
    /// Largest curvature of the data behind the law (1/m), 0 when there is none.
    pub kappa_max: f64,
}

impl BendingLaw {
    /// The law with coefficients `c` (SI) known to increase up to `kappa_max` (1/m).
    pub fn new(c: [f64; 4], kappa_max: f64) -> Self {
        BendingLaw { c, kappa_max }
    }

    /// The cubic `f(κ)` in Pa for κ in 1/m (the cubic itself, also outside the data range).
    pub fn pressure(&self, kappa: f64) -> f64 {
        let [c0, c1, c2, c3] = self.c;
        c0 + kappa * (c1 + kappa * (c2 + kappa * c3))
    }

    /// The slope `f′(κ)` in Pa·m.
    pub fn slope(&self, kappa: f64) -> f64 {
        let [_, c1, c2, c3] = self.c;
        c1 + kappa * (2.0 * c2 + 3.0 * kappa * c3)
    }

    /// The free-bending curvature `f⁻¹(P)` in 1/m for a pressure in Pa: 0 at and below c0.
    ///
    /// Above c0 it is the root of `f(κ) = P` on the increasing branch `[0, monotone_limit()]`,
    /// found by Newton's method safeguarded by bisection. Beyond the data range the cubic is
    /// extrapolated; where no increasing branch reaches `P` (or `P` is NaN) the result is NaN.
    pub fn curvature(&self, p: f64) -> f64 {
        if p.is_nan() {
            return f64::NAN;
        }
        if p <= self.c[0] {
            return 0.0;
        }
        let limit = self.monotone_limit();
        let mut hi = if self.kappa_max > 0.0 {
            self.kappa_max.min(limit)
        } else {
            1.0_f64.min(limit)
        };
        // Expand the bracket along the increasing branch; 1100 doublings exceed f64's range.
        let mut doublings = 0;
        while self.pressure(hi) < p {
            if hi >= limit || doublings > 1100 {
                return f64::NAN;
            }
            hi = (2.0 * hi).min(limit);
            doublings += 1;
        }
        self.safeguarded_newton(p, 0.0, hi)
    }

    /// The smallest κ ≥ `kappa_max` where `f′` falls to 0 (1/m), or ∞ when `f` keeps increasing:
    /// the end of the branch on which [`BendingLaw::curvature`] inverts `f`.
    pub fn monotone_limit(&self) -> f64 {
        let [_, c1, c2, c3] = self.c;
        // f′(κ) = a·κ² + b·κ + c with a = 3c3, b = 2c2, c = c1.
        let (a, b, c) = (3.0 * c3, 2.0 * c2, c1);
        let roots: Vec<f64> = if a == 0.0 {
            if b == 0.0 {
                Vec::new()
            } else {
                vec![-c / b]
            }
        } else {
            let disc = b * b - 4.0 * a * c;
            if disc < 0.0 {
                Vec::new()
            } else {
                // Numerically stable pair of roots (no cancellation between b and √disc).
                let q = -0.5 * (b + b.signum() * disc.sqrt());
                if q == 0.0 {
                    vec![0.0]
                } else {
                    vec![q / a, c / q]
                }
            }
        };
        roots
            .into_iter()
            .filter(|&r| r.is_finite() && r >= self.kappa_max)
            .fold(f64::INFINITY, f64::min)
    }

    /// Root of `f(κ) = p` in `[lo, hi]` given `f(lo) < p ≤ f(hi)` and `f` increasing there.
    fn safeguarded_newton(&self, p: f64, mut lo: f64, mut hi: f64) -> f64 {
        let mut x = 0.5 * (lo + hi);
        for _ in 0..200 {
            let fx = self.pressure(x) - p;
            if fx == 0.0 {
                return x;
            }
            if fx < 0.0 {
                lo = x;
            } else {
                hi = x;
            }
            let d = self.slope(x);
            let newton = x - fx / d;
            // Newton unless it leaves the bracket (or the slope vanishes): then bisect.
            let next = if d > 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            let converged = (next - x).abs() <= 4.0 * f64::EPSILON * x.abs().max(f64::MIN_POSITIVE)
                || hi - lo <= 4.0 * f64::EPSILON * hi.abs();
            x = next;
            if converged {
                break;
            }
        }
        x
    }
}

/// The paper's cubic in SI (c0 = 0.041 MPa, c1 = 3.374 MPa·mm, c2 = −70.241 MPa·mm²,
/// c3 = 1359.551 MPa·mm³).
pub fn paper_cubic() -> [f64; 4] {
    paper_to_si([0.041, 3.374, -70.241, 1359.551])
}

/// Converts coefficients from MPa, MPa·mm, MPa·mm², MPa·mm³ to Pa, Pa·m, Pa·m², Pa·m³.
pub fn paper_to_si(c: [f64; 4]) -> [f64; 4] {
    [
        c[0] * PAPER_TO_SI[0],
        c[1] * PAPER_TO_SI[1],
        c[2] * PAPER_TO_SI[2],
        c[3] * PAPER_TO_SI[3],
    ]
}

/// Converts coefficients from Pa, Pa·m, Pa·m², Pa·m³ to MPa, MPa·mm, MPa·mm², MPa·mm³.
pub fn si_to_paper(c: [f64; 4]) -> [f64; 4] {
    [
        c[0] / PAPER_TO_SI[0],
        c[1] / PAPER_TO_SI[1],
        c[2] / PAPER_TO_SI[2],
        c[3] / PAPER_TO_SI[3],
    ]
}

/// Exact minimum of `f′(κ) = c1 + 2c2κ + 3c3κ²` on `[0, kappa_max]`: (κ at the minimum, `f′` there).
///
/// `f′` is a quadratic: its minimum is at the vertex `−c2/(3c3)` when `c3 > 0` and the vertex is
/// inside, otherwise at the end with the smaller value (ties go to κ = 0).
pub fn slope_minimum(c: &[f64; 4], kappa_max: f64) -> (f64, f64) {
    let fp = |k: f64| c[1] + k * (2.0 * c[2] + 3.0 * k * c[3]);
    if let Some(v) = interior_vertex(c, kappa_max) {
        return (v, fp(v));
    }
    let (at0, at_max) = (fp(0.0), fp(kappa_max));
    if at_max < at0 {
        (kappa_max, at_max)
    } else {
        (0.0, at0)
    }
}

/// The minimiser of `f′` inside `(0, kappa_max)` when `f′` is convex there (`c3 > 0`).
pub(crate) fn interior_vertex(c: &[f64; 4], kappa_max: f64) -> Option<f64> {
    if c[3] > 0.0 {
        let v = -c[2] / (3.0 * c[3]);
        (v > 0.0 && v < kappa_max).then_some(v)
    } else {
        None
    }
}
