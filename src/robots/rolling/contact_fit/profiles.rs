//! What the contact fit can vouch for without a likelihood: the noise floor of the fitted
//! tracks, the 1-D profile of `F` over each free parameter's bounds (the others held at the
//! optimum) and the indifference range where the profile stays within the floor (the parent
//! module's docs give the criteria).
//!
//! Hand-written because these criteria are the project's own; no crate defines them.

use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::Serialize;

use super::objective::{aligned_distance, Axis, Comparison, ContactObjective};
use super::NOISE_REALISATIONS;
use crate::error::{Error, Result};
use crate::metrics::Point;
use crate::params::ParamSet;

/// One free parameter's profile and what it says.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Profile {
    /// The parameter.
    pub name: String,
    /// Profile values (reporting unit), ascending, the optimum among them.
    pub values: Vec<f64>,
    /// `F` at each value (sum of normalised distances, in %); NaN where the model failed.
    pub objective: Vec<f64>,
    /// The indifference range (reporting unit).
    pub indifference: [f64; 2],
    /// Fraction of the bounds (optimiser coordinates) the range covers.
    pub coverage: f64,
    /// The range covers more than half of the bounds.
    pub poorly_determined: bool,
}

/// `v` with four significant digits.
fn sig(v: f64) -> String {
    format!("{v:.3e}")
}

/// The indifference range on profile `(u, F)` (sorted by `u`) around index `best`: where `F`
/// stays ≤ `threshold`, interpolated linearly at the crossings, to the bound when it never
/// crosses. Returns the range in coordinates.
fn indifference(u: &[f64], f: &[f64], best: usize, threshold: f64) -> (f64, f64) {
    let crossing = |i: usize, j: usize| -> f64 {
        // i is inside, j outside (or failed: take the inside point).
        if f[j].is_finite() && f[j] > f[i] {
            u[i] + (u[j] - u[i]) * ((threshold - f[i]) / (f[j] - f[i])).clamp(0.0, 1.0)
        } else {
            u[i]
        }
    };
    let mut lo = u[best];
    let mut i = best;
    loop {
        if i == 0 {
            lo = u[0].min(lo);
            break;
        }
        if f[i - 1].is_finite() && f[i - 1] <= threshold {
            i -= 1;
            lo = u[i];
        } else {
            lo = crossing(i, i - 1);
            break;
        }
    }
    let mut hi = u[best];
    let mut i = best;
    while i + 1 < u.len() {
        if f[i + 1].is_finite() && f[i + 1] <= threshold {
            i += 1;
            hi = u[i];
        } else {
            hi = crossing(i, i + 1);
            break;
        }
    }
    (lo, hi)
}

/// The noise floor: the fitted tracks against themselves plus fresh noise of each track's σ,
/// aligned as the data.
pub(super) struct NoiseFloor {
    /// Per track, the normalised distance of each realisation.
    pub(super) per_track: Vec<Vec<f64>>,
    /// Mean over the realisations of the sum over tracks.
    pub(super) mean: f64,
    /// Standard deviation of that sum over the realisations.
    pub(super) sd: f64,
}

/// The noise floor of `comparisons` (the tracks at the optimum), [`NOISE_REALISATIONS`]
/// realisations per track drawn from `rng`.
///
/// # Errors
/// The errors of [`aligned_distance`].
pub(super) fn noise_floor(
    objective: &ContactObjective,
    comparisons: &[Comparison],
    rng: &mut StdRng,
) -> Result<NoiseFloor> {
    let normal = Normal::new(0.0, 1.0).map_err(|e| Error::Invalid(e.to_string()))?;
    let mut noise: Vec<Vec<Vec<Point>>> = Vec::new();
    for (c, tr) in comparisons.iter().zip(&objective.tracks) {
        noise.push(
            (0..NOISE_REALISATIONS)
                .map(|_| {
                    c.path
                        .iter()
                        .map(|p| {
                            [
                                p[0] + tr.sigma * normal.sample(rng),
                                p[1] + tr.sigma * normal.sample(rng),
                            ]
                        })
                        .collect()
                })
                .collect(),
        );
    }
    let floors: Vec<Vec<f64>> = comparisons
        .par_iter()
        .zip(&noise)
        .zip(&objective.tracks)
        .map(|((c, reals), tr)| {
            reals
                .iter()
                .map(|noisy| Ok(aligned_distance(&c.path, noisy)?.0 / tr.scale))
                .collect::<Result<Vec<f64>>>()
        })
        .collect::<Result<_>>()?;
    let sums: Vec<f64> = (0..NOISE_REALISATIONS)
        .map(|r| floors.iter().map(|f| f[r]).sum())
        .collect();
    let n_r = NOISE_REALISATIONS as f64;
    let floor_mean = sums.iter().sum::<f64>() / n_r;
    let floor_sd =
        (sums.iter().map(|s| (s - floor_mean).powi(2)).sum::<f64>() / (n_r - 1.0)).sqrt();
    Ok(NoiseFloor {
        per_track: floors,
        mean: floor_mean,
        sd: floor_sd,
    })
}

/// The profiles of every free parameter over its whole bounds (`points` values each plus the
/// optimum), the other parameters held at the optimum `best` = (coordinates, `F`); `at` is `F`
/// at box coordinates, NaN where the model failed. Pushes a warning for each poorly determined
/// parameter and each one at a bound of its box.
///
/// # Errors
/// [`crate::error::Error::UnknownParam`] when `fitted` lacks a free parameter.
pub(super) fn profiles(
    axes: &[Axis],
    at: &(dyn Fn(&[f64]) -> f64 + Sync),
    points: usize,
    best: (&[f64], f64),
    fitted: &ParamSet,
    threshold: f64,
    warnings: &mut Vec<String>,
) -> Result<Vec<Profile>> {
    let (u_best, f_best) = best;
    let dim = axes.len();
    let mut jobs: Vec<(usize, f64)> = Vec::new();
    for j in 0..dim {
        for i in 0..points {
            jobs.push((j, i as f64 / (points - 1) as f64));
        }
    }
    let values: Vec<f64> = jobs
        .par_iter()
        .map(|&(j, uj)| {
            let mut u = u_best.to_vec();
            u[j] = uj;
            at(&u)
        })
        .collect();
    let mut profiles = Vec::new();
    for (j, axis) in axes.iter().enumerate() {
        let mut prof: Vec<(f64, f64)> = jobs
            .iter()
            .zip(&values)
            .filter(|((k, _), _)| *k == j)
            .map(|((_, u), f)| (*u, *f))
            .collect();
        prof.push((u_best[j], f_best));
        prof.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (u, f): (Vec<f64>, Vec<f64>) = prof.into_iter().unzip();
        let best_i = u.iter().position(|v| *v == u_best[j]).unwrap_or(0);
        let (lo, hi) = indifference(&u, &f, best_i, threshold);
        let p = fitted.param(axis.name)?;
        let coverage = hi - lo;
        let poorly = coverage > 0.5;
        let range = [p.to_display(axis.value(lo)), p.to_display(axis.value(hi))];
        if poorly {
            warnings.push(format!(
                "`{}` is poorly determined: the objective stays within the noise floor over \
                 [{}, {}] {}, {:.0} % of its bounds{} (profile with the other parameters held at \
                 the optimum)",
                axis.name,
                sig(range[0]),
                sig(range[1]),
                p.unit,
                100.0 * coverage,
                if axis.log { " in log scale" } else { "" }
            ));
        }
        if u_best[j] <= 1e-3 || u_best[j] >= 1.0 - 1e-3 {
            warnings.push(format!("`{}` is at a bound of its search box", axis.name));
        }
        profiles.push(Profile {
            name: axis.name.to_string(),
            values: u.iter().map(|v| p.to_display(axis.value(*v))).collect(),
            objective: f.iter().map(|v| 100.0 * v).collect(),
            indifference: range,
            coverage,
            poorly_determined: poorly,
        });
    }
    Ok(profiles)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indifference_interpolates_the_crossings_and_runs_to_a_flat_bound() {
        let u = [0.0, 0.25, 0.5, 0.75, 1.0];
        // Crossings of 2.0 at u = 0.125 (between 3 and 1) and none on the right.
        let f = [3.0, 1.0, 0.5, 1.5, 1.9];
        assert_eq!(indifference(&u, &f, 2, 2.0), (0.125, 1.0));
        // A failed point bounds the range at the last good one.
        let f = [0.9, 1.0, 0.5, f64::NAN, 1.9];
        assert_eq!(indifference(&u, &f, 2, 2.0), (0.0, 0.5));
    }
}
