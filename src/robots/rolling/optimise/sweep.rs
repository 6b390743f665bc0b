//! The reported slope sweep: the first cycle's stride on every slope of a grid, run to the end
//! of the grid so a non-monotone roll/no-roll outcome shows.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::evaluate::all_rolled;
use crate::error::Result;
use crate::robots::rolling::model::dynamics::Contact;
use crate::robots::rolling::model::simulate::{Prepared, Setup};

/// One point of a slope sweep, as written to JSON.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SweepPoint {
    /// Slope (°).
    pub slope_deg: f64,
    /// First cycle's stride (mm).
    pub stride_mm: f64,
    /// First cycle's body rotation (°).
    pub turn_deg: f64,
    /// Whether every cycle rolled.
    pub rolled: bool,
}

/// Strides at slopes `0, step, …, ≤ max` (rad), in parallel, every slope run (not stopped at
/// the first failure, so a non-monotone outcome shows).
///
/// # Errors
/// The errors of [`Prepared::run`].
pub fn slope_sweep(
    prep: &Prepared,
    contact: &Contact,
    step: f64,
    max: f64,
) -> Result<Vec<SweepPoint>> {
    let n = (max / step + 1e-9).floor() as usize;
    (0..=n)
        .into_par_iter()
        .map(|k| {
            let slope = k as f64 * step;
            let run = prep.run(
                contact,
                &Setup {
                    slope,
                    ..Setup::default()
                },
            )?;
            let c = run.cycles.first().copied();
            Ok(SweepPoint {
                slope_deg: slope.to_degrees(),
                stride_mm: c.map_or(0.0, |c| c.stride * 1e3),
                turn_deg: c.map_or(0.0, |c| c.turn.to_degrees()),
                rolled: all_rolled(&run),
            })
        })
        .collect()
}

/// The largest slope (°) of `sweep` up to which every point rolled; `None` if level fails.
pub fn sweep_max_slope(sweep: &[SweepPoint]) -> Option<f64> {
    sweep
        .iter()
        .take_while(|p| p.rolled)
        .last()
        .map(|p| p.slope_deg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweep_maximum_stops_at_the_first_failure() {
        let p = |s: f64, rolled| SweepPoint {
            slope_deg: s,
            stride_mm: 1.0,
            turn_deg: -120.0,
            rolled,
        };
        assert_eq!(
            sweep_max_slope(&[p(0.0, true), p(1.0, true), p(2.0, false), p(3.0, true)]),
            Some(1.0)
        );
        assert_eq!(sweep_max_slope(&[p(0.0, false)]), None);
    }
}
