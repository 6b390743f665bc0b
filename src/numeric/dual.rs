//! Forward-mode dual numbers with a fixed number of tangent lanes, and the [`Real`] trait the
//! snake's kinematics and assembly are written over, so that one source gives both the plain
//! `f64` evaluation and its exact directional derivatives.
//!
//! Why dual numbers rather than hand-written derivatives: the parts of a snake step that must be
//! differentiated (the chain kinematics with its sinc series, the mass matrix, the
//! velocity-quadratic forces, the contact rows, the actuators' closed form) are a few hundred
//! lines of nested products; written over [`Real`], the derivative of each is the same code run
//! on [`Dual`], and cannot drift from the value it differentiates. The `f64` instantiation
//! performs the same operations in the same order as before, so plain runs are unchanged to the
//! bit.
//!
//! Hand-written rather than taken from `num-dual` or `hyperdual`: their vector duals are built
//! on nalgebra versions other than the crate's 0.34 (num-dual 0.9 on 0.32, hyperdual 1.5 pinned
//! to =0.35), so either would compile a second nalgebra for what is here a few hundred lines of
//! fixed-width arithmetic with the handful of functions the snake uses.

use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// Tangent lanes per dual number: the parameters one sensitivity run differentiates at once.
/// Four is the shipped snake fit's free-parameter count; more parameters take more runs.
pub const LANES: usize = 4;

/// A scalar the snake's smooth step functions can be evaluated over.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + Add<f64, Output = Self>
{
    /// A constant (no tangent).
    fn cst(x: f64) -> Self;
    /// The value.
    fn re(self) -> f64;
    fn sqrt(self) -> Self;
    fn exp(self) -> Self;
    fn sin_cos(self) -> (Self, Self);
}

impl Real for f64 {
    #[inline(always)]
    fn cst(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn re(self) -> f64 {
        self
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        f64::exp(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
}

/// x + Σ_j d_j·ε_j with ε_i·ε_j = 0: the value and its derivatives along [`LANES`] directions.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Dual {
    /// The value.
    pub v: f64,
    /// The derivatives.
    pub d: [f64; LANES],
}

impl Dual {
    /// A value with the given tangents.
    pub fn new(v: f64, d: [f64; LANES]) -> Self {
        Dual { v, d }
    }

    /// The variable of lane `lane`: value `v`, derivative 1 in that lane.
    pub fn seed(v: f64, lane: usize) -> Self {
        let mut d = [0.0; LANES];
        if let Some(x) = d.get_mut(lane) {
            *x = 1.0;
        }
        Dual { v, d }
    }

    /// f(x) from f(v) and f'(v).
    #[inline(always)]
    fn chain(self, f: f64, df: f64) -> Self {
        Dual {
            v: f,
            d: self.d.map(|x| x * df),
        }
    }
}

impl Add for Dual {
    type Output = Dual;
    #[inline(always)]
    fn add(self, o: Dual) -> Dual {
        let mut d = self.d;
        for (a, b) in d.iter_mut().zip(o.d) {
            *a += b;
        }
        Dual { v: self.v + o.v, d }
    }
}

impl Sub for Dual {
    type Output = Dual;
    #[inline(always)]
    fn sub(self, o: Dual) -> Dual {
        let mut d = self.d;
        for (a, b) in d.iter_mut().zip(o.d) {
            *a -= b;
        }
        Dual { v: self.v - o.v, d }
    }
}

impl Mul for Dual {
    type Output = Dual;
    #[inline(always)]
    fn mul(self, o: Dual) -> Dual {
        let mut d = [0.0; LANES];
        for ((x, a), b) in d.iter_mut().zip(self.d).zip(o.d) {
            *x = a * o.v + self.v * b;
        }
        Dual { v: self.v * o.v, d }
    }
}

impl Div for Dual {
    type Output = Dual;
    #[inline(always)]
    fn div(self, o: Dual) -> Dual {
        let q = self.v / o.v;
        let mut d = [0.0; LANES];
        for ((x, a), b) in d.iter_mut().zip(self.d).zip(o.d) {
            *x = (a - q * b) / o.v;
        }
        Dual { v: q, d }
    }
}

impl Neg for Dual {
    type Output = Dual;
    #[inline(always)]
    fn neg(self) -> Dual {
        Dual {
            v: -self.v,
            d: self.d.map(|x| -x),
        }
    }
}

impl Mul<f64> for Dual {
    type Output = Dual;
    #[inline(always)]
    fn mul(self, k: f64) -> Dual {
        Dual {
            v: self.v * k,
            d: self.d.map(|x| x * k),
        }
    }
}

impl Div<f64> for Dual {
    type Output = Dual;
    #[inline(always)]
    fn div(self, k: f64) -> Dual {
        Dual {
            v: self.v / k,
            d: self.d.map(|x| x / k),
        }
    }
}

impl Add<f64> for Dual {
    type Output = Dual;
    #[inline(always)]
    fn add(self, k: f64) -> Dual {
        Dual {
            v: self.v + k,
            d: self.d,
        }
    }
}

impl AddAssign for Dual {
    #[inline(always)]
    fn add_assign(&mut self, o: Dual) {
        *self = *self + o;
    }
}

impl SubAssign for Dual {
    #[inline(always)]
    fn sub_assign(&mut self, o: Dual) {
        *self = *self - o;
    }
}

impl MulAssign for Dual {
    #[inline(always)]
    fn mul_assign(&mut self, o: Dual) {
        *self = *self * o;
    }
}

impl Real for Dual {
    #[inline(always)]
    fn cst(x: f64) -> Self {
        Dual {
            v: x,
            d: [0.0; LANES],
        }
    }
    #[inline(always)]
    fn re(self) -> f64 {
        self.v
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        self.chain(s, 0.5 / s)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        let e = self.v.exp();
        self.chain(e, e)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.v.sin_cos();
        (self.chain(s, c), self.chain(c, -s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_of_a_composite_match_the_closed_form() {
        // f(x, y) = exp(x)·sin(y)/sqrt(x + y²) at (0.3, 1.2), lanes 0 and 1.
        let (x, y) = (Dual::seed(0.3, 0), Dual::seed(1.2, 1));
        let (s, c) = y.sin_cos();
        let r = (x + y * y).sqrt();
        let f = x.exp() * s / r;
        let (xv, yv) = (0.3f64, 1.2f64);
        let rv = (xv + yv * yv).sqrt();
        let fv = xv.exp() * yv.sin() / rv;
        assert!((f.v - fv).abs() < 1e-15);
        let dfx = fv - fv * 0.5 / (rv * rv);
        let dfy = xv.exp() * yv.cos() / rv - fv * yv / (rv * rv);
        assert!((f.d[0] - dfx).abs() < 1e-14, "{} vs {dfx}", f.d[0]);
        assert!((f.d[1] - dfy).abs() < 1e-14, "{} vs {dfy}", f.d[1]);
        assert!(f.d[2] == 0.0 && f.d[3] == 0.0);
        assert_eq!(c.d[1], -yv.sin());
        assert_eq!((-(x * 2.0 + 1.0)).d[0], -2.0);
    }
}
