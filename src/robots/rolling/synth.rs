//! The rolling robot's synthetic lab campaign: a free-bending test and CoM tracks on several
//! slopes from stated true parameters (see `crate::synth` for what every synthetic file says).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

use crate::error::{Error, Result};
use crate::io::write_atomic;
use crate::params::ParamSet;
use crate::synth::{com_track_rows, header};

/// The design of the rolling robot's synthetic lab campaign.
#[derive(Debug, Clone)]
pub struct RollingCampaign {
    /// Ground slopes of the CoM tracks (rad), one file each.
    pub slopes: Vec<f64>,
    /// Schedule cycles per track (the paper's 5-s cycle).
    pub cycles: usize,
    /// Frames per second of the "video".
    pub fps: f64,
    /// Tracker noise on x and y (m).
    pub track_noise: f64,
    /// Largest time step the truth is simulated with (s).
    pub step: f64,
    /// Nominal pressures of the free-bending test (Pa), each held once per trial.
    pub bending_pressures: Vec<f64>,
    /// Free-bending trials.
    pub bending_trials: usize,
    /// Noise of the pressure sensor in the free-bending test (Pa).
    pub pressure_noise: f64,
}

impl Default for RollingCampaign {
    /// The paper's two tracks (level and 8°), two cycles each at 30 fps with 1 mm tracker noise,
    /// the truth at the rolling stage's default step, the fit's own discretisation (the step is
    /// first order, so a finer truth would be a slightly different model to the fit:
    /// docs/models.md §3.3); free bending at 0, 5, …, 200 kPa in two trials with 1.5 kPa on the
    /// pressure reading.
    fn default() -> Self {
        RollingCampaign {
            slopes: vec![0.0, 8f64.to_radians()],
            cycles: 2,
            fps: 30.0,
            track_noise: 1e-3,
            step: crate::robots::rolling::model::dynamics::DEFAULT_STEP,
            bending_pressures: (0..=40).map(|i| f64::from(i) * 5e3).collect(),
            bending_trials: 2,
            pressure_noise: 1.5e3,
        }
    }
}

/// The file name of the rolling robot's track on a slope (rad): `track_level.csv`,
/// `track_8deg.csv`.
pub fn rolling_track_name(slope: f64) -> String {
    let deg = slope.to_degrees();
    if deg.abs() < 1e-9 {
        "track_level.csv".into()
    } else {
        format!("track_{}deg.csv", sig_deg(deg))
    }
}

/// Degrees without trailing zeros (8 → "8", 2.5 → "2.5").
fn sig_deg(deg: f64) -> String {
    let s = format!("{deg:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Writes the rolling robot's free-bending test (`free_bending.csv`) and one CoM track per slope
/// of `campaign` into `dir`.
///
/// The free-bending test holds each nominal pressure and reads the curvature of the free
/// actuator exactly (κ = f⁻¹(P), 0 below the threshold c0: the knee) and the pressure with the
/// sensor's Gaussian noise, so the noise sits on the regressand of the cubic `P = f(κ)`. The
/// tracks are [`Prepared::run`](crate::robots::rolling::model::simulate::Prepared::run) of the paper's
/// schedule from rest with Gaussian noise on x and y.
///
/// # Errors
/// Model errors for the given parameters, [`Error::Io`] when a file cannot be written.
pub fn campaign(
    params: &ParamSet,
    campaign: &RollingCampaign,
    seed: u64,
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    use crate::robots::rolling::model::schedule::Schedule;
    use crate::robots::rolling::model::simulate::{contact, Prepared, Setup};
    use crate::robots::rolling::model::Rolling;
    use rayon::prelude::*;
    let model = Rolling::from_params(params)?;
    let prepared = Prepared::new(&model, &Schedule::paper(), campaign.cycles)?;
    let law = contact(&model);
    let runs = campaign
        .slopes
        .par_iter()
        .map(|&slope| {
            prepared.run(
                &law,
                &Setup {
                    slope,
                    sample_dt: 1.0 / campaign.fps,
                    step: campaign.step,
                    ..Setup::default()
                },
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let mut rng = StdRng::seed_from_u64(seed);
    let std_normal = Normal::new(0.0, 1.0).map_err(|e| Error::Invalid(e.to_string()))?;
    let mut written = Vec::new();

    let law_fb = model.free_bending();
    let mut fb = String::new();
    header(
        &mut fb,
        "free-bending test",
        "rolling",
        seed,
        params,
        &format!(
            "pressure reading + N(0, {} kPa); curvature exact, κ = f⁻¹(P) above c0 and 0 below \
             (the knee); {} trials over {}–{} kPa",
            campaign.pressure_noise / 1e3,
            campaign.bending_trials,
            campaign.bending_pressures.first().copied().unwrap_or(0.0) / 1e3,
            campaign.bending_pressures.last().copied().unwrap_or(0.0) / 1e3
        ),
    );
    fb.push_str("trial,pressure [kPa],curvature [1/m]\n");
    for trial in 1..=campaign.bending_trials {
        for &p in &campaign.bending_pressures {
            let kappa = law_fb.curvature(p);
            let read = p + campaign.pressure_noise * std_normal.sample(&mut rng);
            let _ = writeln!(fb, "{trial},{:.3},{:.4}", read / 1e3, kappa);
        }
    }
    let path = dir.join("free_bending.csv");
    write_atomic(&path, fb.as_bytes())?;
    written.push(path);

    for (slope, run) in campaign.slopes.iter().zip(&runs) {
        let mut csv = String::new();
        header(
            &mut csv,
            &format!(
                "CoM track on {}° ground, {} cycles of the paper's schedule",
                sig_deg(slope.to_degrees()),
                campaign.cycles
            ),
            "rolling",
            seed,
            params,
            &format!(
                "x, y + N(0, {} mm) each; {} fps; from rest with edge 2 down, rolling towards +x \
                 (uphill on a slope); x along the ground from the starting CoM, y the CoM height \
                 above the ground line; truth stepped at {} ms",
                campaign.track_noise * 1e3,
                campaign.fps,
                campaign.step * 1e3
            ),
        );
        com_track_rows(
            &mut csv,
            (&run.t, &run.x, &run.y),
            campaign.track_noise,
            &std_normal,
            &mut rng,
        );
        let path = dir.join(rolling_track_name(*slope));
        write_atomic(&path, csv.as_bytes())?;
        written.push(path);
    }
    Ok(written)
}
