//! Synthetic replicates of a least-squares fit's data (`sorofit validate`): every dataset
//! redrawn from the fitted model's predictions with the noise the fit weighted it by (each
//! point's noise scale times its block's fitted scale), so refitting the replicates shows how
//! often the fit's intervals hold the values they were drawn from. A CoM track its objective
//! compares relative to each trial's first frame is redrawn about that frame, so the refit's
//! own first frame (noisy, as a tracker's is) sets its origin.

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
            let offset = shift(b).ok_or_else(|| {
                Error::Invalid(format!(
                    "{}: this fit compares something derived from the {} data, not its values \
                     point by point, so its replicates cannot be drawn from the predictions",
                    b.spec.path_as_written, b.dataset.kind
                ))
            })?;
            let mean: Vec<f64> = pred.iter().zip(&offset).map(|(p, o)| p + o).collect();
            let se: Vec<f64> = b.point_sigma.iter().map(|s| s * scale).collect();
            b.dataset.replicate(&mean, &se, rng)
        })
        .collect()
}

/// What the block's observations are shifted by from its dataset's cells (residual order):
/// zero when the objective compares the cells themselves; for a CoM track compared relative to
/// each trial's first frame (the snake's objective), that frame's x and y, constant through the
/// trial. `None` when the observations are anything else (one Fréchet distance per track).
fn shift(b: &super::Block) -> Option<Vec<f64>> {
    let cells = b.dataset.observations()?;
    if cells.len() != b.observed.len() {
        return None;
    }
    let offset: Vec<f64> = cells.iter().zip(&b.observed).map(|(c, o)| c - o).collect();
    if offset.iter().all(|o| *o == 0.0) {
        return Some(offset);
    }
    let crate::data::Data::ComTrack(ct) = &b.dataset.data else {
        return None;
    };
    // Each trial's x offsets (even places) and y offsets (odd places) must each be one value,
    // to rounding: the trial's own first frame.
    let mut i = 0;
    for t in &ct.trials {
        let n = 2 * t.t.len();
        let part = offset.get(i..i + n)?;
        for (k, first) in [(0, t.x[0]), (1, t.y[0])] {
            let tol = 1e-9 * (first.abs() + 1e-3);
            if part
                .iter()
                .skip(k)
                .step_by(2)
                .any(|o| (o - first).abs() > tol)
            {
                return None;
            }
        }
        i += n;
    }
    Some(offset)
}
