//! Synthetic replicates of a loaded dataset: the same rows, drives and times, with its observed
//! values redrawn around a model's predictions, for `sorofit validate` (does a fit's 95 %
//! interval hold the value it was drawn from 95 % of the time?).
//!
//! The observed values are taken in the order every least-squares block writes its residuals
//! ([`super::ResidualLayout`]: one per row, two per CoM-track sample, x then y), so a fit's
//! predictions and noise scales map onto the cells without knowing the robot. A speed sweep that
//! records its repeats (`speed_std` and `n`) is redrawn repeat by repeat, so the replicate's
//! `speed_std` column scatters as a real one would and the refit's noise model is re-estimated
//! from it, exactly as the original fit's was.

use rand::Rng;
use rand_distr::StandardNormal;

use super::{Data, Dataset};
use crate::error::{Error, Result};

impl Dataset {
    /// The observed values in residual order, or `None` for a dataset whose observations are
    /// not one number per cell (a free-bending file: its fit is a constrained cubic, not a
    /// residual block).
    pub fn observations(&self) -> Option<Vec<f64>> {
        match &self.data {
            Data::ForceSpan(f) => Some(f.force.clone()),
            Data::SpeedSweep(s) => Some(s.speed.clone()),
            Data::ComTrack(c) => Some(
                c.trials
                    .iter()
                    .flat_map(|t| t.x.iter().zip(&t.y).flat_map(|(x, y)| [*x, *y]))
                    .collect(),
            ),
            Data::FreeBending(_) => None,
        }
    }

    /// This dataset with its observations redrawn as `mean + se·z` (SI, residual order), `z`
    /// standard normal from `rng`; `se` is the standard error of each observed value. A
    /// speed-sweep row with `n ≥ 2` repeats draws them one by one (each with sd `se·√n`) and
    /// writes their mean and sample standard deviation. The replicate is labelled synthetic and
    /// carries no file hash (it never was a file).
    ///
    /// # Errors
    /// [`Error::Invalid`] when `mean` or `se` do not have one value per observation, or the
    /// dataset has none ([`Dataset::observations`]).
    pub fn replicate(&self, mean: &[f64], se: &[f64], rng: &mut impl Rng) -> Result<Dataset> {
        let n_obs = self.observations().map(|o| o.len());
        if n_obs != Some(mean.len()) || mean.len() != se.len() {
            return Err(Error::Invalid(format!(
                "{}: cannot draw a replicate of {} {} observations from {} predictions",
                self.path.display(),
                n_obs.map_or("its".to_string(), |n| n.to_string()),
                self.kind,
                mean.len()
            )));
        }
        let mut normal = || -> f64 { rng.sample(StandardNormal) };
        let mut out = self.clone();
        match &mut out.data {
            Data::ForceSpan(f) => {
                for (v, (m, s)) in f.force.iter_mut().zip(mean.iter().zip(se)) {
                    *v = m + s * normal();
                }
            }
            Data::SpeedSweep(s) => {
                let repeats: Vec<usize> = match (&s.n, &s.speed_std) {
                    (Some(n), Some(_)) => n.iter().map(|n| *n as usize).collect(),
                    _ => vec![1; s.speed.len()],
                };
                for (i, (m, e)) in mean.iter().zip(se).enumerate() {
                    let k = repeats[i];
                    if k < 2 {
                        s.speed[i] = m + e * normal();
                        continue;
                    }
                    let sd = e * (k as f64).sqrt();
                    let runs: Vec<f64> = (0..k).map(|_| m + sd * normal()).collect();
                    let avg = runs.iter().sum::<f64>() / k as f64;
                    let var = runs.iter().map(|r| (r - avg).powi(2)).sum::<f64>() / (k - 1) as f64;
                    s.speed[i] = avg;
                    if let Some(std) = &mut s.speed_std {
                        std[i] = var.sqrt();
                    }
                }
            }
            Data::ComTrack(c) => {
                let mut it = mean.iter().zip(se);
                for t in &mut c.trials {
                    for (x, y) in t.x.iter_mut().zip(t.y.iter_mut()) {
                        for v in [x, y] {
                            if let Some((m, s)) = it.next() {
                                *v = m + s * normal();
                            }
                        }
                    }
                }
            }
            // Unreachable past the size check: a free-bending file has no observations.
            Data::FreeBending(_) => {}
        }
        out.sha256 = String::new();
        out.warnings.clear();
        out.synthetic = Some("replicate drawn from a fit".into());
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use rand::rngs::StdRng;
    use rand::SeedableRng;

    use crate::data::{load_bytes, Data, Kind, LoadOptions};

    fn sweep() -> crate::data::Dataset {
        let csv = "voltage [kV],frequency [Hz],speed [mm/s],speed_std [mm/s],n\n\
                   7,1,1.0,0.5,3\n7,2,2.0,0.5,3\n7,3,3.0,0.5,1\n";
        load_bytes(
            "s.csv".as_ref(),
            csv.as_bytes(),
            Kind::SpeedSweep,
            &LoadOptions::default(),
        )
        .unwrap()
    }

    #[test]
    fn a_sweep_replicate_redraws_repeats_and_their_spread() {
        let d = sweep();
        let mean = [1e-3, 2e-3, 3e-3];
        let se = [1e-4, 1e-4, 1e-4];
        let mut rng = StdRng::seed_from_u64(3);
        let r = d.replicate(&mean, &se, &mut rng).unwrap();
        let Data::SpeedSweep(s) = &r.data else {
            panic!("kind changed")
        };
        let Data::SpeedSweep(orig) = &d.data else {
            unreachable!()
        };
        assert_eq!(s.frequency, orig.frequency);
        assert_ne!(s.speed, orig.speed);
        // Rows with repeats get a new spread; the single run keeps the file's.
        let std = s.speed_std.as_ref().unwrap();
        assert_ne!(std[0], 0.5e-3);
        assert_eq!(std[2], 0.5e-3);
        assert!(r.synthetic.is_some() && r.sha256.is_empty());
        // The same seed gives the same replicate.
        let again = d
            .replicate(&mean, &se, &mut StdRng::seed_from_u64(3))
            .unwrap();
        assert_eq!(again, r);
    }

    #[test]
    fn the_spread_of_replicates_is_the_standard_error_given() {
        let d = sweep();
        let (mean, se) = ([1e-3, 2e-3, 3e-3], [1e-4, 2e-4, 3e-4]);
        let mut rng = StdRng::seed_from_u64(11);
        let draws: Vec<Vec<f64>> = (0..4000)
            .map(|_| {
                d.replicate(&mean, &se, &mut rng)
                    .unwrap()
                    .observations()
                    .unwrap()
            })
            .collect();
        for i in 0..3 {
            let m = draws.iter().map(|d| d[i]).sum::<f64>() / 4000.0;
            let sd = (draws.iter().map(|d| (d[i] - m).powi(2)).sum::<f64>() / 3999.0).sqrt();
            assert!(
                (m - mean[i]).abs() < 4.0 * se[i] / 4000f64.sqrt(),
                "{i}: {m}"
            );
            assert!((sd / se[i] - 1.0).abs() < 0.05, "{i}: sd {sd} vs {}", se[i]);
        }
    }

    #[test]
    fn a_replicate_needs_one_prediction_per_observation() {
        let d = sweep();
        let e = d
            .replicate(&[1.0], &[1.0], &mut StdRng::seed_from_u64(1))
            .unwrap_err();
        assert!(
            e.to_string().contains("3 speed-sweep observations from 1"),
            "{e}"
        );
    }
}
