//! A safeguarded scalar root finder: Newton's method inside a bracket, falling back to
//! bisection (Numerical Recipes' `rtsafe`).
//!
//! Written by hand: the callers already hold the bracket and the exact function values at its
//! ends (a velocity that has just left zero is exactly 0, not a rounding of it), and the shipped
//! outputs depend on the last bit of the root, so the iteration is fixed here, step rule and
//! stopping rule included, rather than left to a general root-finding crate.
//!
//! Callers with another safeguard keep their own loop, because their outputs would move in the
//! last digit: the bending law's inverse (`crate::robots::rolling::model::bending`) updates its bracket
//! before each step and stops on the bracket width, and the rolling contact step's line search
//! (`crate::robots::rolling::model::dynamics`) works on a fixed step interval with a tolerance relative
//! to the initial slope.

/// The root of `f` in `[a, b]` where it changes sign: `fa = f(a)` and `fb = f(b)` have opposite
/// signs or one is zero (an end that is a root is returned as it is). `f` returns the value and
/// the derivative; it should be monotone on the bracket, which is what makes a Newton step that
/// stays inside it safe.
///
/// Safeguarded Newton (Numerical Recipes `rtsafe`): from the midpoint, a Newton step is taken
/// while it lands inside the bracket and at least halves the step before last; otherwise the
/// bracket is bisected. The bracket shrinks on every evaluation, so the iteration cannot escape
/// or cycle. It stops when a step is below `4·ε·|x| + 1e-16`, at an exact zero, or after 200
/// iterations.
pub fn rtsafe(mut f: impl FnMut(f64) -> (f64, f64), a: f64, b: f64, fa: f64, fb: f64) -> f64 {
    if fa == 0.0 {
        return a;
    }
    if fb == 0.0 {
        return b;
    }
    // Orient so that f(lo) < 0 < f(hi).
    let (mut lo, mut hi) = if fa < 0.0 { (a, b) } else { (b, a) };
    let mut x = 0.5 * (a + b);
    let mut dx_old = (b - a).abs();
    let mut dx = dx_old;
    let (mut fx, mut dfx) = f(x);
    for _ in 0..200 {
        let newton = x - fx / dfx;
        let inside = (newton - lo) * (newton - hi) < 0.0;
        if !inside || (2.0 * fx).abs() > (dx_old * dfx).abs() || !newton.is_finite() {
            dx_old = dx;
            dx = 0.5 * (hi - lo);
            x = lo + dx;
        } else {
            dx_old = dx;
            dx = fx / dfx;
            x = newton;
        }
        if dx.abs() <= 4.0 * f64::EPSILON * x.abs() + 1e-16 {
            return x;
        }
        (fx, dfx) = f(x);
        if fx == 0.0 {
            return x;
        }
        if fx < 0.0 {
            lo = x;
        } else {
            hi = x;
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::rtsafe;

    #[test]
    fn cube_root_to_a_few_ulps_from_either_orientation() {
        let f = |x: f64| (x * x * x - 2.0, 3.0 * x * x);
        let want = 2f64.cbrt();
        for (a, b) in [(0.0, 2.0), (2.0, 0.0)] {
            let x = rtsafe(f, a, b, f(a).0, f(b).0);
            assert!(
                (x - want).abs() <= 4.0 * f64::EPSILON * want,
                "{x} vs {want}"
            );
        }
        // Decreasing through the root: the bracket is oriented by the signs, not by a < b.
        let g = |x: f64| (2.0 - x * x * x, -3.0 * x * x);
        let x = rtsafe(g, 0.0, 2.0, 2.0, -6.0);
        assert!((x - want).abs() <= 4.0 * f64::EPSILON * want, "{x}");
    }

    #[test]
    fn a_zero_end_is_returned_exactly() {
        let f = |x: f64| (x - 1.0, 1.0);
        assert_eq!(rtsafe(f, 1.0, 3.0, 0.0, 2.0), 1.0);
        assert_eq!(rtsafe(f, -1.0, 1.0, -2.0, 0.0), 1.0);
    }

    #[test]
    fn newton_steps_that_leave_the_bracket_fall_back_to_bisection() {
        // atan's Newton iteration diverges from |x| > 1.39; the bracket must keep it in.
        let f = |x: f64| ((x - 0.3).atan(), 1.0 / (1.0 + (x - 0.3) * (x - 0.3)));
        let (a, b) = (-20.0, 30.0);
        let x = rtsafe(f, a, b, f(a).0, f(b).0);
        assert!((x - 0.3).abs() < 1e-15, "{x}");
        // A flat derivative (Newton step infinite) bisects too.
        let step = |x: f64| (if x < 0.7 { -1.0 } else { 1.0 }, 0.0);
        let x = rtsafe(step, 0.0, 1.0, -1.0, 1.0);
        assert!((x - 0.7).abs() < 1e-12, "{x}");
    }
}
