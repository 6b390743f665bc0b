//! Noise scales of speed sweeps, shared by every model that fits them.

use super::SigmaSource;
use crate::data::SpeedSweep;

/// The per-point noise of a sweep and where it came from: `given` (the experiment's `sigma`,
/// SI) for every point; else the pooled standard errors of [`standard_errors`] when the file has
/// `speed_std`; else 1 for every point, to be estimated from the fit's residuals.
pub(crate) fn sweep_sigma(sw: &SpeedSweep, given: Option<f64>) -> (Vec<f64>, SigmaSource) {
    let n = sw.speed.len();
    match (&sw.speed_std, given) {
        (_, Some(g)) => (vec![g; n], SigmaSource::Given),
        (Some(sd), None) => {
            let counts = sw.n.clone().unwrap_or_else(|| vec![1.0; sd.len()]);
            (standard_errors(&sw.speed, sd, &counts), SigmaSource::Data)
        }
        (None, None) => (vec![1.0; n], SigmaSource::Estimated),
    }
}

/// Standard errors of the sweep's means from its spreads, through a variance function.
///
/// A spread from three repeats is itself uncertain by ±50 %, and weighting each point by its own
/// spread lets the luckiest points dominate and understates the parameters' uncertainty (Carroll
/// & Ruppert 1988, *Transformation and Weighting in Regression*, ch. 2). So the spreads are
/// pooled through the noise model a lab tracker has, `sd = a + b·|speed|` (a, b ≥ 0, least
/// squares), and each mean gets `(a + b·|speed|)/√n`. When the model degenerates (all spreads
/// zero) the raw `sd/√n` is used, floored at a tenth of its median so no weight is infinite.
pub(crate) fn standard_errors(speed: &[f64], sd: &[f64], n: &[f64]) -> Vec<f64> {
    let m = speed.len() as f64;
    let (sx, sy) = (
        speed.iter().map(|v| v.abs()).sum::<f64>(),
        sd.iter().sum::<f64>(),
    );
    let sxx: f64 = speed.iter().map(|v| v * v).sum();
    let sxy: f64 = speed.iter().zip(sd).map(|(v, s)| v.abs() * s).sum();
    let det = m * sxx - sx * sx;
    let (mut a, mut b) = if det > 0.0 {
        ((sxx * sy - sx * sxy) / det, (m * sxy - sx * sy) / det)
    } else {
        (sy / m.max(1.0), 0.0)
    };
    if b < 0.0 {
        (a, b) = (sy / m.max(1.0), 0.0);
    }
    if a < 0.0 {
        (a, b) = (0.0, if sxx > 0.0 { sxy / sxx } else { 0.0 });
    }
    let model: Vec<f64> = speed
        .iter()
        .zip(n)
        .map(|(v, n)| (a + b * v.abs()) / n.max(1.0).sqrt())
        .collect();
    if model.iter().all(|s| *s > 0.0 && s.is_finite()) {
        return model;
    }
    let se: Vec<f64> = sd
        .iter()
        .zip(n)
        .map(|(s, n)| s / n.max(1.0).sqrt())
        .collect();
    let mut sorted: Vec<f64> = se.iter().copied().filter(|s| *s > 0.0).collect();
    sorted.sort_by(f64::total_cmp);
    let floor = 0.1 * sorted.get(sorted.len() / 2).copied().unwrap_or(1e-3);
    se.iter().map(|s| s.max(floor)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spreads_are_pooled_through_the_noise_model() {
        // Spreads exactly 2 mm/s + 5 % of speed: the pooled model reproduces them.
        let v = [0.0, 0.05, 0.1, 0.15];
        let sd: Vec<f64> = v.iter().map(|v| 2e-3 + 0.05 * v).collect();
        let se = standard_errors(&v, &sd, &[4.0; 4]);
        for (s, d) in se.iter().zip(&sd) {
            assert!((s - d / 2.0).abs() < 1e-12, "{s} vs {}", d / 2.0);
        }
        // A noisy spread is replaced by the model's value, not taken at face value.
        let mut noisy = sd.clone();
        noisy[1] = 1e-5;
        let se = standard_errors(&v, &noisy, &[4.0; 4]);
        assert!(se[1] > 1e-3, "{}", se[1]);
    }

    #[test]
    fn zero_spreads_fall_back_to_a_floor() {
        let se = standard_errors(&[0.1, 0.2], &[0.0, 0.0], &[3.0, 3.0]);
        assert!(se.iter().all(|s| *s > 0.0 && s.is_finite()));
    }
}
