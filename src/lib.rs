//! sorofit: calibrated models and better gaits for soft robots from lab measurements.
//!
//! Three robots, documented with their equations, parameters, paper errata and headline numbers
//! in `docs/models.md`: a dielectric-elastomer inchworm, a pressure-operated soft snake and a
//! triangular rolling robot. A guided tour, in the order data flows through the crate:
//!
//! 1. **Data.** [`data`] loads the four kinds of lab CSV (CoM tracks, force–span pull tests,
//!    free-bending curves, speed sweeps), converting the unit in each header ([`units`]) to SI on
//!    load and reporting every defect as `file:line:column: what was found, what was expected`
//!    ([`error`]).
//! 2. **Parameters.** [`params`]: every model publishes a schema of named parameters with unit,
//!    default and range ([`models::schema`], printed by `sorofit models`), held in a checked
//!    [`params::ParamSet`]; nothing outside a solver is a bare `p[0]`.
//! 3. **Experiments.** [`experiment`] reads an experiment file: the model, its datasets with their
//!    settings (drive, pressure, slope, noise), which parameters are free within which bounds,
//!    priors, and fit settings.
//! 4. **Models.** [`crate::robots::inchworm::model`] (two masses with one-way hooked feet, solved event by event
//!    in closed form), [`crate::robots::snake::model`] (N links and constant-curvature segments under
//!    anisotropic friction) and [`crate::robots::rolling::model`] (its free-bending law,
//!    [`crate::robots::rolling::model::bending`], a quasi-static deformation stage,
//!    [`crate::robots::rolling::model::deform`], driving a rigid-body rolling stage with distributed ground
//!    contact, [`crate::robots::rolling::model::dynamics`], over whole schedule cycles,
//!    [`crate::robots::rolling::model::simulate`]).
//! 5. **Time-stepping.** Each dynamic model owns its step, because each is a different convex
//!    problem: the snake's exact anisotropic Coulomb friction as a Moreau midpoint step with a box
//!    QP per step ([`crate::robots::snake::model`]), the rolling robot's contact as a SAP-style convex step in
//!    the velocities ([`crate::robots::rolling::model::dynamics`]); docs/models.md §2 and §3 say why.
//! 6. **Metrics.** [`metrics`]: the discrete Fréchet distance between tracks, its optimal
//!    coupling, arc-length resampling and the normalisations reports state.
//! 7. **Fitting.** [`fit`] picks a route by model and data: bounded Levenberg–Marquardt
//!    ([`fit::lsq`]) on weighted residuals for the inchworm and the snake, with covariance,
//!    Student-t intervals, correlations and warnings ([`fit::uncertainty`]), profiles for gating
//!    and confounded parameters, and [`fit::propagate`] to carry the covariance to predictions;
//!    the monotone free-bending cubic as a clarabel QP ([`robots::rolling::cubic`], [`crate::robots::rolling::bending_fit`]); and the
//!    rolling robot's contact law by Fréchet distance and multistart Nelder–Mead, with profiles and
//!    indifference ranges instead of intervals ([`crate::robots::rolling::contact_fit`]).
//! 8. **Optimisation.** [`optimise`] reads a problem file (a fit, limits, an objective) and
//!    searches the actuation within the actuators' limits: drive voltage, frequency and duty for
//!    the inchworm, gait frequency, pressure and phase lag for the snake ([`optimise::search`]),
//!    phase durations and pressures for the rolling robot ([`crate::robots::rolling::optimise`]).
//! 9. **Reports.** [`report`] draws SVG figures and tables of fit against data and of each optimum,
//!    and keeps `reports/index.html` over every report folder.
//! 10. **Jobs.** [`pipeline`] holds the jobs as library functions ([`pipeline::fit_file`],
//!     [`pipeline::optimise_file`]); the binary (`src/main.rs` and its `cli` module) parses the
//!     command line, runs the jobs and `sorofit all` with progress bars, and maps errors to exit
//!     codes (0 success, 1 not converged, 2 bad input).
//!
//! Every output file is written through [`io`] ([`io::Output`], [`io::write_atomic`],
//! [`io::write_json`]): atomically (temporary file, then rename) onto regular files, through a
//! symlink to its target, in place onto a device or FIFO, and never with a write error dropped.
//! [`synth`] makes the labelled synthetic datasets the shipped fits and the tests recover known
//! parameters from.

pub mod cli;
mod config;
pub mod data;
pub mod error;
pub mod experiment;
pub mod fit;
pub mod io;
pub mod metrics;
pub mod numeric;
pub mod optimise;
pub mod params;
pub mod pipeline;
pub mod report;
pub mod robot;
pub mod robots;
pub mod sim;
pub mod synth;
pub mod units;

pub use error::{Error, Result};
