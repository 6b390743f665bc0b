//! The Student-t quantile behind every 95 % interval the crate reports (least-squares
//! confidence intervals, their F-test profile thresholds, the cubic's intervals and the reports'
//! bands), in one place so that they cannot drift apart.
//!
//! A thin guard over statrs' `StudentsT::inverse_cdf`, which asserts (panics) on a probability
//! outside [0, 1] and is undefined for no degrees of freedom: here both are `None`, so a fit
//! with as many parameters as data says it has no interval instead of stopping. How a caller
//! treats `dof < 1` (no interval, or clamping to one) stays its own decision.

use statrs::distribution::{ContinuousCDF, StudentsT};

/// The `p` quantile of the standard Student t distribution with `dof` degrees of freedom
/// (`t_quantile(0.975, dof)` is the half-width factor of a two-sided 95 % interval).
///
/// `None` when `dof` is not positive (or NaN), `p` is not strictly between 0 and 1, or the
/// quantile is not finite.
pub fn t_quantile(p: f64, dof: f64) -> Option<f64> {
    if !(p > 0.0 && p < 1.0) {
        return None;
    }
    let t = StudentsT::new(0.0, 1.0, dof).ok()?.inverse_cdf(p);
    t.is_finite().then_some(t)
}

#[cfg(test)]
mod tests {
    use super::t_quantile;

    #[test]
    fn t_quantile_matches_tables() {
        // Student's t tables: t(0.975, 10) = 2.228139, t(0.975, 1) = 12.706205, t(0.975, 30) = 2.042272.
        assert!((t_quantile(0.975, 10.0).unwrap() - 2.228139).abs() < 1e-6);
        assert!((t_quantile(0.975, 1.0).unwrap() - 12.706205).abs() < 1e-5);
        assert!((t_quantile(0.975, 30.0).unwrap() - 2.042272).abs() < 1e-6);
        // Symmetric about the median.
        assert!((t_quantile(0.025, 10.0).unwrap() + 2.228139).abs() < 1e-6);
        assert!(t_quantile(0.975, 0.0).is_none());
        assert!(t_quantile(0.975, f64::NAN).is_none());
        assert!(t_quantile(1.0, 10.0).is_none());
        assert!(t_quantile(-0.5, 10.0).is_none());
    }
}
