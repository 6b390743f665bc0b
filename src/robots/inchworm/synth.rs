//! The inchworm's synthetic lab campaign: pull tests and speed sweeps from stated true
//! parameters, with the noise of the campaign (see `crate::synth` for what every
//! synthetic file says).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

use super::model::{Drive, Inchworm};
use crate::error::{Error, Result};
use crate::io::write_atomic;
use crate::params::ParamSet;
use crate::synth::{header, mean_sd};

/// The design of the inchworm's synthetic lab campaign.
#[derive(Debug, Clone)]
pub struct InchwormCampaign {
    /// Sweep voltages (V).
    pub voltages: Vec<f64>,
    /// Sweep frequencies (Hz).
    pub frequencies: Vec<f64>,
    /// Repeats per sweep point (their mean, std and count are written).
    pub repeats: usize,
    /// Speed noise of one run: `relative·v + absolute` (m/s) standard deviation.
    pub speed_noise: (f64, f64),
    /// Pull-test spans relative to the rest span (m).
    pub pull_offsets: Vec<f64>,
    /// Pull-test trials.
    pub pull_trials: usize,
    /// Force noise (N) standard deviation.
    pub force_noise: f64,
}

impl Default for InchwormCampaign {
    /// 7, 8, 9 kV × 15 frequencies in 1–40 Hz × 3 repeats; 5 % + 2 mm/s on speed; two pull
    /// trials from −5 to +15 mm in 1-mm steps with 2 mN on force (the noise levels).
    fn default() -> Self {
        InchwormCampaign {
            voltages: vec![7e3, 8e3, 9e3],
            frequencies: vec![
                1.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0, 25.0, 30.0, 35.0, 40.0,
            ],
            repeats: 3,
            speed_noise: (0.05, 2e-3),
            pull_offsets: (-5..=15).map(|i| f64::from(i) * 1e-3).collect(),
            pull_trials: 2,
            force_noise: 2e-3,
        }
    }
}

/// Writes `force_span.csv` and `speed_sweep.csv` for the inchworm into `dir`.
///
/// # Errors
/// Model errors for the given parameters, [`Error::Io`] when a file cannot be written.
pub fn campaign(
    params: &ParamSet,
    campaign: &InchwormCampaign,
    seed: u64,
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    let model = Inchworm::from_params(params)?;
    let mut rng = StdRng::seed_from_u64(seed);
    let std_normal = Normal::new(0.0, 1.0).map_err(|e| Error::Invalid(e.to_string()))?;

    let mut fs = String::new();
    header(
        &mut fs,
        "pull test (force–span)",
        "inchworm",
        seed,
        params,
        &format!(
            "force + N(0, {} mN); feet held, no voltage; F = k·(span − rest_span)",
            campaign.force_noise * 1e3
        ),
    );
    fs.push_str("trial,span [mm],force [mN]\n");
    for trial in 1..=campaign.pull_trials {
        for off in &campaign.pull_offsets {
            let span = model.rest_span + off;
            let force = model.k * off + campaign.force_noise * std_normal.sample(&mut rng);
            let _ = writeln!(fs, "{trial},{:.3},{:.3}", span * 1e3, force * 1e3);
        }
    }

    let mut sw = String::new();
    let (rel, abs) = campaign.speed_noise;
    header(
        &mut sw,
        "speed sweep",
        "inchworm",
        seed,
        params,
        &format!(
            "each of {} runs per point: steady speed + N(0, {}%·v + {} mm/s); square wave, duty 0.5; mean, sample std and n written",
            campaign.repeats,
            rel * 100.0,
            abs * 1e3
        ),
    );
    sw.push_str("voltage [kV],frequency [Hz],speed [mm/s],speed_std [mm/s],n\n");
    for v in &campaign.voltages {
        for f in &campaign.frequencies {
            let truth = model.steady_speed(&Drive::new(*v, *f, 0.5)?)?;
            let runs: Vec<f64> = (0..campaign.repeats)
                .map(|_| truth + (rel * truth.abs() + abs) * std_normal.sample(&mut rng))
                .collect();
            let (mean, sd) = mean_sd(&runs);
            let _ = writeln!(
                sw,
                "{},{},{:.2},{:.2},{}",
                v / 1e3,
                f,
                mean * 1e3,
                sd * 1e3,
                runs.len()
            );
        }
    }
    let a = dir.join("force_span.csv");
    let b = dir.join("speed_sweep.csv");
    write_atomic(&a, fs.as_bytes())?;
    write_atomic(&b, sw.as_bytes())?;
    Ok(vec![a, b])
}
