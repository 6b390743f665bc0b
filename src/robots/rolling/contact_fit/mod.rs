//! The rolling robot's contact law from centre-of-mass tracks: μ, cn, ct (optionally kn,
//! k_out) by the sum of normalised discrete Fréchet distances between measured and simulated CoM
//! paths, several tracks (level and slopes, each with its own slope) in one fit.
//!
//! # Objective
//! `F(θ) = Σ_k d_k(θ)`, where `d_k` is [`normalised_frechet`] between track k's measured path
//! and the path [`Prepared::run`] simulates from rest on the track's slope, divided by the
//! measured path's bounding-box diagonal ([`Normalise::Diagonal`], the default of
//! docs/models.md §3; the paper does not say). Paths are compared in mm, simulated at the track's
//! own frame interval.
//!
//! - **Origin.** The simulation starts with its CoM at x = 0; the measured x may start anywhere.
//!   The simulated path is shifted by the measured first sample's x, then the remaining offset
//!   δ ∈ [−10, 10] mm is profiled out by golden-section search on `d_k` (the better of δ = 0 and
//!   the search's result is kept, so a noise-free track at the truth gives exactly 0). The height
//!   y is not shifted: a calibrated camera knows the ground line.
//! - **Slope and cycles per track.** `slope = 8` (degrees, uphill in the rolling direction) in the
//!   track's `[[data]]` table; `cycles = N`, default the track's duration over the schedule's
//!   period, rounded. The schedule is the paper's (Fig. 9). One deformation table per cycle count
//!   serves every evaluation (the table depends only on the shape parameters); a free `k_out`
//!   re-solves it per evaluation (≈ 2 s each), which is supported but not cheap.
//!
//! # Optimiser
//! Nelder–Mead ([`crate::numeric::nelder_mead`]) on box-normalised coordinates `u ∈ [0, 1]ⁿ`,
//! logarithmic in a parameter whose bounds are positive and span a factor ≥ 10 (cn, ct, kn),
//! linear otherwise; a step outside the box is clamped and charged its distance. Derivative-free because `F` is a min–max
//! (it has kinks wherever the maximising pair of the coupling changes) and bounded because the
//! contact law is unphysical outside. Starts: the experiment's initial values plus `starts − 1`
//! Latin-hypercube points of the box (seeded by the experiment's seed), run in parallel with
//! rayon; `[fit] max_evals` caps the Nelder–Mead iterations *per start*. An evaluation that fails
//! (the rolling stage does not integrate) costs [`FAILED_COST`] and is counted.
//!
//! # What the fit can vouch for
//! A Fréchet objective has no likelihood, so there is no covariance and no confidence interval.
//! Instead, per free parameter:
//! - a 1-D **profile** of `F` over the parameter's whole bounds (`profile_points` values, the
//!   other parameters **held at the optimum**, not re-optimised: re-optimising would multiply the
//!   cost by the Nelder–Mead budget);
//! - the **noise floor**: per track, the distance the same alignment gives between the fitted
//!   simulation and that simulation plus fresh Gaussian noise of the track's σ
//!   ([`NOISE_REALISATIONS`] realisations, seeded). σ is the dataset's `sigma` when given, else
//!   estimated from the measured track as 1.4826·median|Δ²x| / √6 over x and y (second
//!   differences of white noise have variance 6σ²; the median ignores the frames where the
//!   robot accelerates);
//! - the **indifference range**: where the profile stays below
//!   `max(F(θ̂), Σ floor mean) + 2·sd(Σ floor)`, i.e. where the model's tracks are as close to the
//!   data as noise alone would put the fitted track; interpolated linearly between profile
//!   points, and running to a bound when the profile never leaves it;
//! - **poorly determined** when that range covers more than half of the bounds (in the
//!   coordinates the optimiser uses).
//!
//! Hand-written around the shared bounded Nelder–Mead ([`crate::numeric::nelder_mead`]) because no crate fits a penalty-contact simulation
//! to a path metric; the profiles and the noise floor are the project's own criteria.
//!
//! # Layout
//! `objective` holds the tracks and `F`, `search` the multistart Nelder–Mead that [`fit`]
//! runs, `profiles` the noise floor, the profiles and their indifference ranges, and
//! `outcome` the result and its JSON.
//!
//! [`normalised_frechet`]: crate::metrics::normalised_frechet
//! [`Prepared::run`]: crate::robots::rolling::model::simulate::Prepared::run

mod objective;
mod outcome;
mod profiles;
mod search;

pub use objective::{aligned_distance, diagonal, Axis, Comparison, ContactObjective, Track};
pub use outcome::{ContactOutcome, ObjectiveSummary, TrackResult};
pub use profiles::Profile;
pub use search::fit;

use crate::metrics::Normalise;

/// Parameters the contact fit may vary.
pub const FITTABLE: [&str; 5] = ["mu", "cn", "ct", "kn", "k_out"];
/// Per-dataset keys of a CoM track in a rolling experiment.
pub const DATA_KEYS: [&str; 2] = ["slope", "cycles"];
/// Cost of an evaluation at which the model fails: far above any sum of normalised distances.
pub const FAILED_COST: f64 = 1e3;
/// Noise realisations per track for the noise floor.
pub const NOISE_REALISATIONS: usize = 16;
/// Half-width of the profiled x offset (mm).
const SHIFT_RANGE: f64 = 10.0;
/// The Fréchet normalisation of every contact fit.
pub const NORMALISE: Normalise = Normalise::Diagonal;
