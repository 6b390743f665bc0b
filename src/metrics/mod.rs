//! Metrics that compare a simulated trajectory with a measured one.
//!
//! [`frechet`]: the discrete Fréchet distance between 2-D tracks (the rolling robot's centre of
//! mass), its optimal coupling for plots, arc-length resampling and the normalisation reports use.
//! [`noise_sigma`]: a track's tracker noise, estimated from the track alone (the rolling contact
//! fit weights by it, and reports put a model-free noise floor under Fréchet distances with it).

pub mod frechet;

pub use frechet::{
    discrete_frechet, frechet_coupling, normalised_frechet, resample_arclength, Normalise, Point,
};

/// Tracker noise σ (the track's units) estimated from a track: 1.4826·median|Δ²| / √6 over x
/// and y (second differences of white noise have variance 6σ²; the median ignores where the robot
/// accelerates). NaN for a track shorter than three samples.
pub fn noise_sigma(x: &[f64], y: &[f64]) -> f64 {
    let mut d: Vec<f64> = [x, y]
        .iter()
        .flat_map(|v| v.windows(3).map(|w| (w[2] - 2.0 * w[1] + w[0]).abs()))
        .collect();
    if d.is_empty() {
        return f64::NAN;
    }
    d.sort_by(f64::total_cmp);
    1.4826 * d[d.len() / 2] / 6f64.sqrt()
}
