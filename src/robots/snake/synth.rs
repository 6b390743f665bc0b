//! The snake's synthetic lab campaign: CoM tracks at several gaits and a speed sweep from
//! stated true parameters (see `crate::synth` for what every synthetic file says).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

use crate::error::{Error, Result};
use crate::io::write_atomic;
use crate::params::ParamSet;
use crate::synth::{com_track_rows, header, mean_sd};

/// The design of the snake's synthetic lab campaign.
#[derive(Debug, Clone)]
pub struct SnakeCampaign {
    /// Track gaits: pressures (Pa) × frequencies (Hz), one file each.
    pub pressures: Vec<f64>,
    /// Track frequencies (Hz).
    pub frequencies: Vec<f64>,
    /// Track length (s) and frame rate (1/s).
    pub duration: f64,
    /// Frames per second of the "video".
    pub fps: f64,
    /// Tracker noise on x and y (m).
    pub track_noise: f64,
    /// Sweep: pressure (Pa) and frequencies (Hz), repeats per point, noise `relative·v + absolute`.
    pub sweep_pressure: f64,
    /// Sweep frequencies (Hz).
    pub sweep_frequencies: Vec<f64>,
    /// Repeats per sweep point.
    pub repeats: usize,
    /// Speed noise of one run (relative, m/s).
    pub speed_noise: (f64, f64),
    /// Trials of sine gaits, pressure amplitude (Pa) and frequency (Hz), filmed with the valve
    /// commands logged on every frame, all in `sine_logged.csv` (empty: no such file).
    pub logged_sine: Vec<(f64, f64)>,
}

impl Default for SnakeCampaign {
    /// The 3 × 3 grid ({1/6, 1/4, 1/3} Hz × {3.5, 4.5, 5} psi), 12 s at 30 fps with
    /// 1 mm tracker noise, and a 4.5-psi sweep over 0.1–0.5 Hz (3 repeats, 5 % + 0.5 mm/s).
    fn default() -> Self {
        let psi = crate::robots::snake::model::PSI;
        SnakeCampaign {
            pressures: vec![3.5 * psi, 4.5 * psi, 5.0 * psi],
            frequencies: vec![1.0 / 6.0, 0.25, 1.0 / 3.0],
            duration: 12.0,
            fps: 30.0,
            track_noise: 1e-3,
            sweep_pressure: 4.5 * psi,
            sweep_frequencies: vec![0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5],
            repeats: 3,
            speed_noise: (0.05, 0.5e-3),
            logged_sine: vec![
                (3.5 * psi, 1.0 / 6.0),
                (4.5 * psi, 0.25),
                (5.0 * psi, 1.0 / 3.0),
            ],
        }
    }
}

/// The file name of the track at a gait, e.g. `track_4.5psi_0.250Hz.csv`.
pub fn snake_track_name(pressure: f64, frequency: f64) -> String {
    format!(
        "track_{}psi_{:.3}Hz.csv",
        pressure / crate::robots::snake::model::PSI,
        frequency
    )
}

/// Writes the snake's CoM tracks (one file per gait), `speed_sweep.csv` and, when the campaign
/// has logged-sine trials, `sine_logged.csv` into `dir`.
///
/// # Errors
/// Model errors for the given parameters, [`Error::Io`] when a file cannot be written.
pub fn campaign(
    params: &ParamSet,
    campaign: &SnakeCampaign,
    seed: u64,
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    use crate::robots::snake::model::{Gait, Snake, PSI};
    use rayon::prelude::*;
    let model = Snake::from_params(params)?;
    let lag = params.get("phase_lag")?;
    let gaits: Vec<(f64, f64)> = campaign
        .pressures
        .iter()
        .flat_map(|p| campaign.frequencies.iter().map(move |f| (*p, *f)))
        .collect();
    let runs = gaits
        .par_iter()
        .map(|(p, f)| {
            model.simulate(
                Gait::new(*p, *f, lag)?,
                campaign.duration,
                1.0 / campaign.fps,
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let speeds = campaign
        .sweep_frequencies
        .par_iter()
        .map(|f| {
            model.mean_speed(
                Gait::new(campaign.sweep_pressure, *f, lag)?,
                campaign.duration,
            )
        })
        .collect::<Result<Vec<f64>>>()?;
    // Noise is drawn serially in a fixed order, so the files do not depend on thread timing.
    let mut rng = StdRng::seed_from_u64(seed);
    let std_normal = Normal::new(0.0, 1.0).map_err(|e| Error::Invalid(e.to_string()))?;
    let mut written = Vec::new();
    for ((p, f), run) in gaits.iter().zip(&runs) {
        let mut csv = String::new();
        header(
            &mut csv,
            &format!("CoM track at {} psi, {:.4} Hz", p / PSI, f),
            "snake",
            seed,
            params,
            &format!(
                "x, y + N(0, {} mm) each; {} fps; starts at rest, straight along +x",
                campaign.track_noise * 1e3,
                campaign.fps
            ),
        );
        com_track_rows(
            &mut csv,
            (&run.t, &run.x, &run.y),
            campaign.track_noise,
            &std_normal,
            &mut rng,
        );
        let path = dir.join(snake_track_name(*p, *f));
        write_atomic(&path, csv.as_bytes())?;
        written.push(path);
    }
    let mut sw = String::new();
    let (rel, abs) = campaign.speed_noise;
    header(
        &mut sw,
        "speed sweep",
        "snake",
        seed,
        params,
        &format!(
            "each of {} runs of {} s per point: mean CoM speed + N(0, {}%·v + {} mm/s); mean, sample std and n written",
            campaign.repeats,
            campaign.duration,
            rel * 100.0,
            abs * 1e3
        ),
    );
    sw.push_str("pressure [psi],frequency [Hz],speed [mm/s],speed_std [mm/s],n\n");
    for (f, truth) in campaign.sweep_frequencies.iter().zip(&speeds) {
        let runs: Vec<f64> = (0..campaign.repeats)
            .map(|_| truth + (rel * truth.abs() + abs) * std_normal.sample(&mut rng))
            .collect();
        let (mean, sd) = mean_sd(&runs);
        let _ = writeln!(
            sw,
            "{},{},{:.3},{:.3},{}",
            campaign.sweep_pressure / PSI,
            f,
            mean * 1e3,
            sd * 1e3,
            runs.len()
        );
    }
    let path = dir.join("speed_sweep.csv");
    write_atomic(&path, sw.as_bytes())?;
    written.push(path);
    if !campaign.logged_sine.is_empty() {
        // Drawn after every other file's noise, so adding it left those files as they were.
        let path = dir.join("sine_logged.csv");
        let csv = logged_sine(&model, params, campaign, seed, &path, &std_normal, &mut rng)?;
        write_atomic(&path, csv.as_bytes())?;
        written.push(path);
    }
    Ok(written)
}

/// The text of `sine_logged.csv`: one trial per logged-sine gait, each frame's CoM with tracker
/// noise and the commands p1 … p{N−1} as written (kPa to 6 decimals, times to 1 µs), ramping
/// linearly between frames. The runs are driven by exactly those written commands, the drive
/// the fit will read back.
fn logged_sine(
    model: &crate::robots::snake::model::Snake,
    params: &ParamSet,
    campaign: &SnakeCampaign,
    seed: u64,
    path: &Path,
    std_normal: &Normal<f64>,
    rng: &mut StdRng,
) -> Result<String> {
    use crate::data::{Channel, Commands, Interpolation};
    use crate::robots::snake::model::{Drive, Gait, Schedule, Wave, PSI};
    use crate::units::Dimension;
    use rayon::prelude::*;
    let n_seg = model.n_links() - 1;
    let frames = (campaign.duration * campaign.fps).round() as usize;
    let lag = params.get("phase_lag")?;
    let trials = campaign
        .logged_sine
        .par_iter()
        .map(|&(p, f)| {
            let gait = Gait::new(p, f, lag)?.with_wave(Wave::Sine);
            let t: Vec<String> = (0..=frames)
                .map(|i| format!("{:.6}", i as f64 / campaign.fps))
                .collect();
            let cells: Vec<Vec<String>> = (0..n_seg)
                .map(|k| {
                    t.iter()
                        .map(|ti| {
                            format!("{:.6}", gait.command(k, ti.parse().unwrap_or(0.0)) / 1e3)
                        })
                        .collect()
                })
                .collect();
            let number = |c: &String| c.parse::<f64>().unwrap_or(f64::NAN);
            let commands = Commands {
                path: path.to_path_buf(),
                interpolation: Interpolation::Linear,
                directive_line: 0,
                header_line: 0,
                t: t.iter().map(number).collect(),
                lines: vec![0; t.len()],
                channels: cells
                    .iter()
                    .enumerate()
                    .map(|(k, col)| Channel {
                        name: format!("p{}", k + 1),
                        dimension: Dimension::Pressure,
                        unit: "kPa".into(),
                        field: k + 5,
                        values: col.iter().map(|c| number(c) * 1e3).collect(),
                    })
                    .collect(),
            };
            let drive = Drive::from(Schedule::new(&commands, model.n_links())?);
            let run = model.simulate(drive, campaign.duration, 1.0 / campaign.fps)?;
            Ok((p, f, t, cells, run))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut csv = String::new();
    let gaits: Vec<String> = campaign
        .logged_sine
        .iter()
        .map(|(p, f)| format!("{} psi at {f:.4} Hz", p / PSI))
        .collect();
    header(
        &mut csv,
        &format!(
            "CoM tracks of sine gaits ({}) with the valve commands logged on every frame",
            gaits.join(", ")
        ),
        "snake",
        seed,
        params,
        &format!(
            "x, y + N(0, {} mm) each; {} fps; starts at rest, straight along +x; commands \
             P0·sin(2π·f·t + k·phase_lag) for segment k (p1 the tail's), exact as written",
            campaign.track_noise * 1e3,
            campaign.fps
        ),
    );
    csv.push_str("# interpolate: linear\ntrial,t [s],x [mm],y [mm]");
    for k in 1..=n_seg {
        let _ = write!(csv, ",p{k} [kPa]");
    }
    csv.push('\n');
    for (p, f, t, cells, run) in &trials {
        let label = format!("sine_{}psi_{f:.3}Hz", p / PSI);
        for (i, ti) in t.iter().enumerate() {
            let nx = campaign.track_noise * std_normal.sample(rng);
            let ny = campaign.track_noise * std_normal.sample(rng);
            let (x, y) = (run.x[i] + nx, run.y[i] + ny);
            let _ = write!(csv, "{label},{ti},{:.3},{:.3}", x * 1e3, y * 1e3);
            for col in cells {
                let _ = write!(csv, ",{}", col[i]);
            }
            csv.push('\n');
        }
    }
    Ok(csv)
}
