//! Synthetic replicates of a least-squares fit's data (`sorofit validate`): every dataset
//! redrawn from the fitted model's predictions with the noise the fit weighted it by (each
//! point's noise scale times its block's fitted scale), so refitting the replicates shows how
//! often the fit's intervals hold the values they were drawn from.

use rand::Rng;

use super::{FitOutcome, Objective};
use crate::data::Dataset;
use crate::error::{Error, Result};

/// One replicate of every block of `objective`, drawn around its predictions at the fitted
/// `outcome`.
///
/// # Errors
/// [`Error::Invalid`] when the model cannot be evaluated at the fitted values, or a block's
/// observations are not its dataset's cells in residual order (an objective that compares
/// something derived from the data, such as one Fréchet distance per track, cannot be redrawn
/// point by point).
pub fn replicate(
    objective: &dyn Objective,
    outcome: &FitOutcome,
    rng: &mut impl Rng,
) -> Result<Vec<Dataset>> {
    let predictions = objective
        .predictions(&outcome.params)
        .map_err(|e| Error::Invalid(format!("the fitted model cannot be evaluated: {e}")))?;
    objective
        .blocks()
        .iter()
        .zip(&predictions)
        .zip(&outcome.block_sigma)
        .map(|((b, pred), scale)| {
            if b.dataset.observations().as_ref() != Some(&b.observed) {
                return Err(Error::Invalid(format!(
                    "{}: this fit compares something derived from the {} data, not its values \
                     point by point, so its replicates cannot be drawn from the predictions",
                    b.spec.path_as_written, b.dataset.kind
                )));
            }
            let se: Vec<f64> = b.point_sigma.iter().map(|s| s * scale).collect();
            b.dataset.replicate(pred, &se, rng)
        })
        .collect()
}
