//! Closed-form damped oscillators and event location on them.
//!
//! Between events, piecewise-linear dynamics with constant coefficients are damped oscillators
//! `m·ü + c·u̇ + k·u = G`, solved exactly rather than time-stepped. Writing the homogeneous
//! part as `z(τ) = z0·E(τ) + (z0' + α·z0)·Q(τ)` (under-, over- and critically damped bases, the
//! over-damped one through `exp_m1` so it neither overflows nor cancels near critical damping),
//! every event function is `c0 + c1·τ + z(τ)` ([`Lin`]). Its monotone pieces are bounded by the
//! zeros of its derivative, again of this form one level down, which end in zeros of a pure
//! oscillator known in closed form (`atan`/`atanh`, [`Hom::zeros`]); the first sign change in
//! the wanted direction ([`first_crossing`]) is polished by [`rtsafe`], so an event is located
//! to a few ulps without a step size that could jump over a grazing contact.
//!
//! Hand-written because no crate does event location on closed-form piecewise-linear
//! dynamics (`ode_solvers` has no event location at all; docs/models.md §4).

use crate::numeric::roots::rtsafe;

/// The damped oscillator `ü + 2α·u̇ + ω0²·u = 0` and its two fundamental solutions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Osc {
    /// The decay rate `α = c/(2m)`.
    pub alpha: f64,
    /// `ω0² = k/m`.
    pub w0sq: f64,
    /// Under-, over- or critically damped, with the rates its basis needs.
    pub kind: Kind,
}

/// The damping regime of an [`Osc`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// `ω = √(ω0² − α²)`.
    Under {
        /// The damped angular frequency ω.
        w: f64,
    },
    /// `γ = √(α² − ω0²)` and the slow root `λ1 = −α + γ`, computed without cancellation.
    Over {
        /// γ.
        g: f64,
        /// λ1.
        l1: f64,
    },
    /// `α = ω0`.
    Critical,
}

impl Osc {
    /// `m·ü + c·u̇ + k·u = 0`.
    pub fn new(m: f64, c: f64, k: f64) -> Self {
        let alpha = c / (2.0 * m);
        let w0sq = k / m;
        let w0 = w0sq.sqrt();
        // Factored to keep the discriminant accurate near critical damping.
        let d = (alpha - w0) * (alpha + w0);
        let kind = if d < 0.0 {
            Kind::Under { w: (-d).sqrt() }
        } else if d > 0.0 {
            let g = d.sqrt();
            Kind::Over {
                g,
                l1: -w0sq / (alpha + g),
            }
        } else {
            Kind::Critical
        };
        Osc { alpha, w0sq, kind }
    }

    /// `(E, Q)` at `τ`: the solutions with `(E, Ė) = (1, −α)` and `(Q, Q̇) = (0, 1)` at 0.
    pub fn basis(&self, t: f64) -> (f64, f64) {
        match self.kind {
            Kind::Under { w } => {
                let ea = (-self.alpha * t).exp();
                let (s, c) = (w * t).sin_cos();
                (ea * c, ea * s / w)
            }
            Kind::Over { g, l1 } => {
                let e1 = (l1 * t).exp();
                let em = (-2.0 * g * t).exp();
                (
                    0.5 * e1 * (1.0 + em),
                    e1 * -(-2.0 * g * t).exp_m1() / (2.0 * g),
                )
            }
            Kind::Critical => {
                let ea = (-self.alpha * t).exp();
                (ea, t * ea)
            }
        }
    }
}

/// A solution of the homogeneous oscillator, given by its value and slope at `τ = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hom {
    /// Value at 0.
    pub z0: f64,
    /// Slope at 0.
    pub z1: f64,
}

impl Hom {
    /// `s` times the solution.
    pub fn scale(self, s: f64) -> Hom {
        Hom {
            z0: s * self.z0,
            z1: s * self.z1,
        }
    }

    /// The sum of two solutions.
    pub fn plus(self, o: Hom) -> Hom {
        Hom {
            z0: self.z0 + o.z0,
            z1: self.z1 + o.z1,
        }
    }

    /// The derivative, itself a homogeneous solution.
    pub fn deriv(self, o: &Osc) -> Hom {
        Hom {
            z0: self.z1,
            z1: -2.0 * o.alpha * self.z1 - o.w0sq * self.z0,
        }
    }

    /// Value and derivative at `τ`.
    pub fn eval(self, o: &Osc, t: f64) -> (f64, f64) {
        let (e, q) = o.basis(t);
        (
            self.z0 * e + (self.z1 + o.alpha * self.z0) * q,
            self.z1 * e - (o.w0sq * self.z0 + o.alpha * self.z1) * q,
        )
    }

    /// The zeros in `τ > 0`, in closed form: the first one and, when under-damped, the spacing
    /// `π/ω` of the others.
    pub fn zeros(self, o: &Osc) -> HomZeros {
        let p = self.z0;
        let q = self.z1 + o.alpha * self.z0;
        let none = HomZeros {
            next: None,
            step: None,
        };
        if p == 0.0 && q == 0.0 {
            return none;
        }
        match o.kind {
            Kind::Under { w } => {
                // p·cos θ + (q/ω)·sin θ = 0 with θ = ωτ; atan keeps a small first root accurate.
                let theta = if q == 0.0 {
                    std::f64::consts::FRAC_PI_2
                } else {
                    let base = (-p * w / q).atan();
                    if base > 0.0 {
                        base
                    } else {
                        base + std::f64::consts::PI
                    }
                };
                HomZeros {
                    next: Some(theta / w),
                    step: Some(std::f64::consts::PI / w),
                }
            }
            Kind::Over { g, .. } => {
                // p·cosh γτ + (q/γ)·sinh γτ = 0  ⇔  tanh γτ = −p·γ/q.
                if q == 0.0 {
                    return none;
                }
                let x = -p * g / q;
                if x > 0.0 && x < 1.0 {
                    HomZeros {
                        next: Some(x.atanh() / g),
                        step: None,
                    }
                } else {
                    none
                }
            }
            Kind::Critical => {
                if q == 0.0 {
                    return none;
                }
                let t = -p / q;
                HomZeros {
                    next: (t > 0.0).then_some(t),
                    step: None,
                }
            }
        }
    }
}

/// The increasing zeros of a [`Hom`].
#[derive(Debug, Clone, Copy)]
pub struct HomZeros {
    next: Option<f64>,
    step: Option<f64>,
}

impl Iterator for HomZeros {
    type Item = f64;
    fn next(&mut self) -> Option<f64> {
        let t = self.next?;
        self.next = self.step.map(|s| t + s);
        Some(t)
    }
}

/// An event function `c0 + c1·τ + z(τ)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lin {
    /// Constant term.
    pub c0: f64,
    /// Slope of the linear term.
    pub c1: f64,
    /// The oscillating part.
    pub z: Hom,
}

impl Lin {
    /// Value and derivative at `τ`.
    pub fn eval(&self, o: &Osc, t: f64) -> (f64, f64) {
        let (z, dz) = self.z.eval(o, t);
        (self.c0 + self.c1 * t + z, self.c1 + dz)
    }
}

/// The sign changes of a [`Lin`] on `(0, t_max]`, in order, each with whether it rises. The
/// pieces between consecutive `breaks` (zeros of the derivative) are monotone, so a sign change
/// inside a piece is a single root.
struct Crossings<'a, B> {
    osc: &'a Osc,
    g: Lin,
    t_max: f64,
    a: f64,
    ga: f64,
    breaks: B,
    done: bool,
}

impl<'a, B: Iterator<Item = f64>> Crossings<'a, B> {
    fn new(osc: &'a Osc, g: Lin, g0: f64, t_max: f64, breaks: B) -> Self {
        Crossings {
            osc,
            g,
            t_max,
            a: 0.0,
            ga: g0,
            breaks,
            done: false,
        }
    }
}

impl<B: Iterator<Item = f64>> Iterator for Crossings<'_, B> {
    type Item = (f64, bool);
    fn next(&mut self) -> Option<(f64, bool)> {
        while !self.done {
            let b = match self.breaks.next() {
                Some(b) if b < self.t_max => b.max(self.a),
                _ => {
                    self.done = true;
                    self.t_max
                }
            };
            let gb = self.g.eval(self.osc, b).0;
            let (a, ga) = (self.a, self.ga);
            self.a = b;
            self.ga = gb;
            let rising = ga <= 0.0 && gb > 0.0;
            if rising || (ga > 0.0 && gb <= 0.0) {
                let (g, o) = (self.g, self.osc);
                let t = rtsafe(|t| g.eval(o, t), a, b, ga, gb);
                return Some((t, rising));
            }
        }
        None
    }
}

/// The first crossing of `g` on `(0, t_max]` in the wanted direction; `g0` is its exact value at
/// 0 (a velocity of a foot that has just broken loose is exactly 0, not a rounding of it).
pub fn first_crossing(o: &Osc, g: Lin, g0: f64, t_max: f64, rising: bool) -> Option<f64> {
    let dz = g.z.deriv(o);
    let want = |&(_, r): &(f64, bool)| r == rising;
    if g.c1 == 0.0 {
        Crossings::new(o, g, g0, t_max, dz.zeros(o))
            .find(want)
            .map(|c| c.0)
    } else {
        let dg = Lin {
            c0: g.c1,
            c1: 0.0,
            z: dz,
        };
        let inner = Crossings::new(o, dg, dg.eval(o, 0.0).0, t_max, dz.deriv(o).zeros(o));
        Crossings::new(o, g, g0, t_max, inner.map(|c| c.0))
            .find(want)
            .map(|c| c.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn oscillator_basis_is_continuous_through_critical_damping() {
        // ω0² = 100, α = 10 is critical; either side must agree with τ·e^{−ατ} to O(δ).
        let crit = Osc::new(1.0, 20.0, 100.0);
        assert_eq!(crit.kind, Kind::Critical);
        for c in [20.0 * (1.0 + 1e-9), 20.0 * (1.0 - 1e-9)] {
            let o = Osc::new(1.0, c, 100.0);
            for t in [0.01, 0.1, 1.0] {
                let (e, q) = o.basis(t);
                let ea = (-10.0 * t).exp();
                assert!((e - ea).abs() < 1e-7 * ea && (q - t * ea).abs() < 1e-7 * t * ea);
            }
        }
        // Strong over-damping must neither overflow nor lose the slow mode.
        let o = Osc::new(1e-4, 10.0, 1.0);
        let (e, q) = o.basis(1.0);
        let l1 = -0.1; // slow root ≈ −k/c
        assert!(e.is_finite() && q.is_finite());
        assert!((q - (l1 * 1.0f64).exp() / (10.0 / 1e-4)).abs() < 1e-3 * q);
    }

    #[test]
    fn oscillator_zeros_are_zeros() {
        for (m, c, k) in [(1.0, 0.5, 100.0), (1.0, 30.0, 100.0), (1.0, 20.0, 100.0)] {
            let o = Osc::new(m, c, k);
            for (z0, z1) in [(1.0, -3.0), (-0.2, 5.0), (0.0, 1.0), (1.0, -40.0)] {
                let h = Hom { z0, z1 };
                // Independent check: scan for sign changes on a fine grid.
                let mut scan = Vec::new();
                let n = 200_000;
                let mut prev = h.eval(&o, 0.0).0;
                for i in 1..=n {
                    let t = 2.0 * i as f64 / n as f64;
                    let v = h.eval(&o, t).0;
                    if (prev > 0.0) != (v > 0.0) && i > 1 {
                        scan.push(t);
                    }
                    prev = v;
                }
                let zs: Vec<f64> = h.zeros(&o).take_while(|t| *t < 2.0).collect();
                assert_eq!(
                    zs.len(),
                    scan.len(),
                    "{m} {c} {k} {z0} {z1}: {zs:?} vs {scan:?}"
                );
                for (a, b) in zs.iter().zip(&scan) {
                    assert!((a - b).abs() < 2.0 * 2.0 / n as f64);
                    assert!(h.eval(&o, *a).0.abs() < 1e-12 * (z0.abs() + z1.abs()));
                }
            }
        }
    }
}
