//! The contact fit's search: bounded Nelder–Mead from the experiment's initial values and
//! Latin-hypercube starts, run in parallel, then the noise floor, the profiles and the outcome
//! of the best start (the parent module's docs say why derivative-free and why multistart).
//!
//! Hand-written around the shared [`crate::numeric::nelder_mead`]: no crate fits a
//! penalty-contact simulation to a path metric.

use std::time::Instant;

use rand::rngs::StdRng;
use rand::SeedableRng;
use rayon::prelude::*;

use super::objective::{cost_at, ContactObjective};
use super::outcome::{
    blocks, objective_summary, param_results, provenance, track_results, ContactOutcome,
};
use super::profiles::{noise_floor, profiles};
use super::FAILED_COST;
use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::fit::FitResult;
use crate::numeric::design::{latin_hypercube, Draws};
use crate::numeric::nelder_mead::{self, minimise, Counter, Failure, Options};

/// Fits the contact law of a `rolling` experiment with `com-track` data.
///
/// `progress` is called with the number of objective evaluations so far.
///
/// # Errors
/// The errors of [`ContactObjective::new`]; [`Error::Invalid`] when the model cannot be
/// evaluated at the optimum found (every start failed).
pub fn fit(
    exp: &Experiment,
    objective: &ContactObjective,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<ContactOutcome> {
    let start = Instant::now();
    let counter = Counter::with_progress(progress);
    let cost = |u: &[f64]| cost_at(objective, u);
    // A step outside the box is charged its distance; a failed evaluation far more than any sum
    // of normalised distances.
    let options = Options {
        step: 0.15,
        sd_tolerance: 5e-4,
        max_iters: exp.fit.max_evals as u64,
        outside_weight: 1.0,
        failure: Failure::Charge(FAILED_COST),
        budget: None,
    };
    let dim = objective.axes.len();
    let mut rng = StdRng::seed_from_u64(exp.seed);
    let n_starts = exp.fit.starts.unwrap_or(4).max(1);
    let mut starts = vec![objective.coords(&exp.params)?];
    starts.extend(latin_hypercube(
        n_starts - 1,
        dim,
        Draws::CellsFirst,
        &mut rng,
    ));
    let runs: Vec<(Vec<f64>, f64, String, bool)> = starts
        .par_iter()
        .map(|u0| -> Result<(Vec<f64>, f64, String, bool)> {
            let run = minimise(&cost, &counter, u0, &options)?;
            // Every start is inside the box, as the clamped best is.
            let u = run.best.unwrap_or_else(|| u0.clone());
            Ok((u, run.cost, run.reason, run.converged))
        })
        .collect::<Result<_>>()?;
    let best = runs
        .iter()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .ok_or_else(|| Error::Invalid("no start ran".into()))?;
    let (u_best, reason, converged) = (best.0.clone(), best.2.clone(), best.3);
    let fitted = objective.params_at(&u_best)?;
    let comparisons = objective.compare(&fitted).map_err(|e| {
        Error::Invalid(format!(
            "{}: the model cannot be evaluated at the best point found: {e}",
            exp.path.display()
        ))
    })?;
    let f_best: f64 = comparisons.iter().map(|c| c.distance).sum();
    // Noise floor: the fitted tracks against themselves plus fresh noise, aligned as the data.
    let floor = noise_floor(objective, &comparisons, &mut rng)?;
    let threshold = f_best.max(floor.mean) + 2.0 * floor.sd;

    // Profiles, the other parameters held at the optimum.
    let points = exp.fit.profile_points.max(2);
    let at = |u: &[f64]| match nelder_mead::cost(&cost, &counter, &options, u) {
        Ok(c) if c < FAILED_COST => c,
        _ => f64::NAN,
    };
    let mut warnings = objective.load_warnings.clone();
    let profiles = profiles(
        &objective.axes,
        &at,
        points,
        (&u_best, f_best),
        &fitted,
        threshold,
        &mut warnings,
    )?;
    warnings.push(format!(
        "no confidence intervals: a Fréchet objective has no likelihood; each free parameter has \
         an indifference range instead, where its profile stays below {:.3} % = max(optimum, \
         noise floor {:.3} %) + 2 × {:.3} % (the noise floor's spread)",
        100.0 * threshold,
        100.0 * floor.mean,
        100.0 * floor.sd
    ));
    let n_failed = counter.failed();
    if n_failed > 0 {
        let first = counter.first_failure().unwrap_or_default();
        warnings.push(format!(
            "{n_failed} evaluations failed and were charged {FAILED_COST} (the first: {first})"
        ));
    }
    if !converged {
        warnings.push(format!(
            "the best start's Nelder–Mead stopped without converging ({reason}); the values are \
             the best found"
        ));
    }

    let mut params = param_results(exp, &fitted)?;
    // Each profile's indifference range goes into the common result beside the parameter, as
    // a least-squares fit's profile interval does, so every route's result holds its intervals.
    for prof in &profiles {
        if let Some(p) = params.get_mut(&prof.name).and_then(|p| p.as_object_mut()) {
            p.insert("indifference".into(), serde_json::json!(prof.indifference));
            p.insert("coverage".into(), serde_json::json!(prof.coverage));
            p.insert(
                "poorly_determined".into(),
                serde_json::json!(prof.poorly_determined),
            );
            p.insert(
                "profile".into(),
                serde_json::json!({ "values": prof.values, "objective_pct": prof.objective }),
            );
        }
    }
    let tracks = track_results(objective, &comparisons, &floor);
    let n_tracks = tracks.len();
    let summary = objective_summary(f_best, &floor, threshold, starts.len());
    let result = FitResult {
        model: exp.model.to_string(),
        name: exp.name.clone(),
        params,
        cost: f_best,
        rmse: (comparisons.iter().map(|c| c.distance.powi(2)).sum::<f64>() / n_tracks as f64)
            .sqrt(),
        n_data: n_tracks,
        n_free: dim,
        termination: format!("Nelder–Mead, best of {} starts: {reason}", starts.len()),
        converged,
        evaluations: counter.evaluations(),
        failed_evaluations: n_failed,
        warnings,
        // One Fréchet distance per track, not residuals per observation: nothing to order.
        adequacy: Vec::new(),
        correlation: None,
        covariance: None,
        identifiability: serde_json::Map::new(),
        condition_number: None,
        datasets: blocks(objective, &tracks),
        provenance: provenance(exp, objective),
        elapsed_s: start.elapsed().as_secs_f64(),
    };
    Ok(ContactOutcome {
        result,
        params: fitted,
        comparisons,
        profiles,
        tracks,
        summary,
    })
}
