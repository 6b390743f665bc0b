//! The finished contact fit: the per-track summaries, the objective's summary and the fit JSON
//! (the common [`FitResult`] with the contact fit's own keys added).
//!
//! Hand-written because the JSON layout is the project's own.

use serde::Serialize;

use super::objective::{Comparison, ContactObjective};
use super::profiles::{NoiseFloor, Profile};
use super::{NOISE_REALISATIONS, NORMALISE, SHIFT_RANGE};
use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::fit::{BlockResult, DatasetProvenance, FitResult, ParamResult, Provenance, SigmaSource};
use crate::params::ParamSet;

/// One track's outcome at the optimum.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackResult {
    /// The path as written in the experiment.
    pub path: String,
    /// Slope (degrees).
    pub slope_deg: f64,
    /// Cycles simulated.
    pub cycles: usize,
    /// Normalised Fréchet distance (%).
    pub frechet_pct: f64,
    /// Mean noise floor of this track (%).
    pub noise_floor_pct: f64,
    /// Tracker σ (mm).
    pub sigma_mm: f64,
    /// Where σ came from.
    pub sigma_source: SigmaSource,
    /// x offset applied to the simulation (mm).
    pub shift_mm: f64,
    /// Per cycle: measured stride (mm).
    pub measured_stride_mm: Vec<f64>,
    /// Per cycle: simulated stride (mm).
    pub simulated_stride_mm: Vec<f64>,
    /// Per cycle: whether the simulation rolled.
    pub rolled: Vec<bool>,
}

/// How the objective and its noise floor were formed (the JSON's `objective` key).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectiveSummary {
    /// What is minimised.
    pub kind: String,
    /// Normalisation of each distance.
    pub normalise: String,
    /// How the simulated path is aligned with the measured one.
    pub alignment: String,
    /// How profiles treat the other parameters.
    pub profiles: String,
    /// `F` at the optimum (%).
    pub optimum_pct: f64,
    /// Σ over tracks of the mean noise floor (%).
    pub noise_floor_pct: f64,
    /// Standard deviation of that sum over the realisations (%).
    pub noise_floor_sd_pct: f64,
    /// The profile level that bounds the indifference ranges (%).
    pub threshold_pct: f64,
    /// Starts run (in parallel).
    pub starts: usize,
}

/// A finished contact fit: the JSON-able result and what the report needs.
pub struct ContactOutcome {
    /// The result, the common fit JSON: each free parameter carries its `indifference` range,
    /// `coverage`, `poorly_determined` and `profile`; `objective` and `tracks` are added when
    /// written ([`ContactOutcome::json`]).
    pub result: FitResult,
    /// Fitted parameters.
    pub params: ParamSet,
    /// The tracks at the optimum.
    pub comparisons: Vec<Comparison>,
    /// The profiles, one per free parameter.
    pub profiles: Vec<Profile>,
    /// Per-track summaries.
    pub tracks: Vec<TrackResult>,
    /// The objective's summary.
    pub summary: ObjectiveSummary,
}

impl ContactOutcome {
    /// The fit JSON: [`FitResult`] with the keys `objective` and `tracks` added at the top and
    /// `indifference`, `coverage`, `poorly_determined`, `profile` added to each free parameter.
    ///
    /// # Errors
    /// [`Error::Invalid`] when serialisation fails.
    pub fn json(&self) -> Result<serde_json::Value> {
        let ser = |e: serde_json::Error| Error::Invalid(e.to_string());
        let mut v = serde_json::to_value(&self.result).map_err(ser)?;
        if let Some(obj) = v.as_object_mut() {
            obj.insert(
                "objective".into(),
                serde_json::to_value(&self.summary).map_err(ser)?,
            );
            obj.insert(
                "tracks".into(),
                serde_json::to_value(&self.tracks).map_err(ser)?,
            );
        }
        Ok(v)
    }
}

/// Mean of the samples of `v` at times within 0.1 s of `time`: a cycle boundary's position with
/// the tracker noise averaged down (the robot is at rest between cycles).
fn settled(t: &[f64], v: &[f64], time: f64) -> f64 {
    let (s, n) = t
        .iter()
        .zip(v)
        .filter(|(ti, _)| (**ti - time).abs() <= 0.1 + 1e-9)
        .fold((0.0, 0usize), |(s, n), (_, x)| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// Every parameter of `fitted` as the fit JSON lists it (no standard errors or intervals: a
/// Fréchet objective has no likelihood).
///
/// # Errors
/// [`Error::UnknownParam`] when the experiment lacks a parameter of `fitted`;
/// [`Error::Invalid`] when serialisation fails.
pub(super) fn param_results(
    exp: &Experiment,
    fitted: &ParamSet,
) -> Result<serde_json::Map<String, serde_json::Value>> {
    let mut params = serde_json::Map::new();
    for p in fitted.iter() {
        let r = ParamResult {
            value: p.display_value(),
            unit: p.unit.to_string(),
            stderr: None,
            ci95: None,
            vary: p.vary,
            initial: exp.params.param(p.name)?.display_value(),
            min: Some(p.to_display(p.min)).filter(|v| v.is_finite()),
            max: Some(p.to_display(p.max)).filter(|v| v.is_finite()),
        };
        params.insert(
            p.name.to_string(),
            serde_json::to_value(r).map_err(|e| Error::Invalid(e.to_string()))?,
        );
    }
    Ok(params)
}

/// Each track's outcome at the optimum: its distance, noise floor and per-cycle strides.
pub(super) fn track_results(
    objective: &ContactObjective,
    comparisons: &[Comparison],
    floor: &NoiseFloor,
) -> Vec<TrackResult> {
    let n_r = NOISE_REALISATIONS as f64;
    let period = objective.period();
    objective
        .tracks
        .iter()
        .zip(comparisons)
        .zip(&floor.per_track)
        .map(|((tr, c), fl)| {
            let xs: Vec<f64> = tr.path.iter().map(|p| p[0]).collect();
            TrackResult {
                path: tr.spec.path_as_written.clone(),
                slope_deg: tr.slope.to_degrees(),
                cycles: tr.cycles,
                frechet_pct: 100.0 * c.distance,
                noise_floor_pct: 100.0 * fl.iter().sum::<f64>() / n_r,
                sigma_mm: tr.sigma,
                sigma_source: tr.sigma_source,
                shift_mm: c.shift,
                measured_stride_mm: (0..tr.cycles)
                    .map(|k| {
                        settled(&tr.t, &xs, (k + 1) as f64 * period)
                            - settled(&tr.t, &xs, k as f64 * period)
                    })
                    .collect(),
                simulated_stride_mm: c.trajectory.cycles.iter().map(|y| y.stride * 1e3).collect(),
                rolled: c.trajectory.cycles.iter().map(|y| y.rolled).collect(),
            }
        })
        .collect()
}

/// How the objective was formed and where it ended: `F` at the optimum `f_best`, the noise
/// floor, the profiles' `threshold` and the number of `starts`.
pub(super) fn objective_summary(
    f_best: f64,
    floor: &NoiseFloor,
    threshold: f64,
    starts: usize,
) -> ObjectiveSummary {
    ObjectiveSummary {
        kind: "sum over tracks of the discrete Fréchet distance between measured and simulated \
               CoM paths, each normalised"
            .into(),
        normalise: format!("{NORMALISE} (bounding-box diagonal of the measured track)"),
        alignment: format!(
            "simulated x shifted by the measured first sample's x, then the remaining offset \
             profiled over ±{SHIFT_RANGE} mm (golden section); y not shifted"
        ),
        profiles: "1-D over the whole bounds, the other parameters held at the optimum".into(),
        optimum_pct: 100.0 * f_best,
        noise_floor_pct: 100.0 * floor.mean,
        noise_floor_sd_pct: 100.0 * floor.sd,
        threshold_pct: 100.0 * threshold,
        starts,
    }
}

/// The fit JSON's per-dataset blocks: each track's distance and noise floor (%).
pub(super) fn blocks(objective: &ContactObjective, tracks: &[TrackResult]) -> Vec<BlockResult> {
    objective
        .tracks
        .iter()
        .zip(tracks)
        .map(|(tr, r)| BlockResult {
            path: tr.spec.path_as_written.clone(),
            kind: tr.spec.kind.to_string(),
            n: tr.path.len(),
            rmse: r.frechet_pct,
            sigma: r.noise_floor_pct,
            unit: "% (normalised Fréchet distance, diag; sigma = its noise floor)".into(),
            sigma_source: tr.sigma_source,
        })
        .collect()
}

/// Where the fit came from: the version, the experiment's and the tracks' hashes, the seed.
pub(super) fn provenance(exp: &Experiment, objective: &ContactObjective) -> Provenance {
    Provenance {
        sorofit_version: env!("CARGO_PKG_VERSION").to_string(),
        config_sha256: exp.sha256.clone(),
        datasets: objective
            .tracks
            .iter()
            .map(|tr| DatasetProvenance {
                path: tr.spec.path_as_written.clone(),
                sha256: tr.sha256.clone(),
                rows: tr.path.len(),
                synthetic: tr.synthetic.clone(),
            })
            .collect(),
        seed: exp.seed,
    }
}
