//! The χ² tail that tells a local minimum from noise ([`chi2_sf`]), and the Student-t quantile
//! behind every 95 % interval the crate reports (least-squares
//! confidence intervals, their F-test profile thresholds, the cubic's intervals and the reports'
//! bands), in one place so that they cannot drift apart.
//!
//! A thin guard over statrs' `StudentsT::inverse_cdf`, which asserts (panics) on a probability
//! outside [0, 1] and is undefined for no degrees of freedom: here both are `None`, so a fit
//! with as many parameters as data says it has no interval instead of stopping. How a caller
//! treats `dof < 1` (no interval, or clamping to one) stays its own decision.

use statrs::distribution::{ChiSquared, ContinuousCDF, StudentsT};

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

/// The upper tail `P(X > x)` of a χ² distribution with `dof` degrees of freedom, `None` when
/// `dof` is not positive: how surprising a weighted residual sum of squares `x` is when the
/// noise scales are right.
pub fn chi2_sf(x: f64, dof: f64) -> Option<f64> {
    let d = ChiSquared::new(dof).ok()?;
    Some(d.sf(x.max(0.0)))
}

#[cfg(test)]
mod tests {
    use super::{chi2_sf, t_quantile};

    #[test]
    fn chi2_tail_matches_tables() {
        // Tables: χ²₀.₉₅(10) = 18.307, χ²₀.₉₉₉(10) = 29.588, χ²₀.₉₉(1) = 6.635.
        assert!((chi2_sf(18.307, 10.0).unwrap() - 0.05).abs() < 1e-4);
        assert!((chi2_sf(29.588, 10.0).unwrap() - 0.001).abs() < 1e-5);
        assert!((chi2_sf(6.635, 1.0).unwrap() - 0.01).abs() < 1e-4);
        assert!(chi2_sf(1.0, 0.0).is_none());
    }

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
