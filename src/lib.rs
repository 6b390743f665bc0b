//! sorofit: calibrated models and better gaits for soft robots from lab measurements.
//!
//! Three robots are built in, documented with their equations, parameters, paper errata and
//! headline numbers in `docs/models.md`: a dielectric-elastomer inchworm, a pressure-operated soft
//! snake and a triangular rolling robot. A lab adds its own by implementing one trait
//! ([`robot::Robot`]) in its own crate and running [`cli::main`] with it registered
//! (`examples/crawler`). A guided tour, in the order data flows through the crate:
//!
//! 1. **Data.** [`data`] loads the four kinds of lab CSV (CoM tracks, force–span pull tests,
//!    free-bending curves, speed sweeps), converting the unit in each header ([`units`]) to SI on
//!    load and reporting every defect as `file:line:column: what was found, what was expected`
//!    ([`error`]).
//! 2. **Parameters.** [`params`]: every robot publishes a schema of named parameters with unit,
//!    default and range (printed by `sorofit models`), held in a checked [`params::ParamSet`];
//!    nothing outside a solver is a bare `p[0]`.
//! 3. **Robots.** [`robot::Robot`] is everything sorofit needs of a robot: schema, the data kinds
//!    it fits and how, its drive variables and simulation settings, simulation, a synthetic
//!    campaign, its optimisation problems and report figures. [`robot::Registry`] is the only list
//!    of robots by name ([`robots::registry`] holds the built-in ones), and every command, reader
//!    and error message goes through it. Each robot is one folder under [`robots`]: its physics
//!    in `model` (importing no fit, optimise or report code), then its objectives, optimisation,
//!    report figures and synthetic campaign.
//! 4. **Experiments.** [`experiment`] reads an experiment file: the model, its datasets with their
//!    settings (drive, pressure, slope, noise), which parameters are free within which bounds,
//!    priors, and fit settings.
//! 5. **Models.** [`robots::inchworm::model`] (two masses with one-way hooked feet, solved event by
//!    event in closed form on [`sim`]), [`robots::snake::model`] (N links and constant-curvature
//!    segments under exact anisotropic Coulomb friction, a Moreau midpoint step with a box QP per
//!    step) and [`robots::rolling::model`] (its free-bending law, a quasi-static deformation stage
//!    driving a rigid-body rolling stage with distributed ground contact as a SAP-style convex
//!    step in the velocities); docs/models.md §2 and §3 say why each owns its step.
//! 6. **Metrics.** [`metrics`]: the discrete Fréchet distance between tracks, its optimal
//!    coupling, arc-length resampling and the normalisations reports state.
//! 7. **Fitting.** [`fit`] is the generic least-squares route a robot hands its residuals to:
//!    bounded Levenberg–Marquardt ([`fit::lsq`]) on weighted residuals, with covariance, Student-t
//!    intervals, correlations and warnings ([`fit::uncertainty`]), profiles for gating and
//!    confounded parameters, adequacy tests, and [`fit::propagate`] to carry the covariance to
//!    predictions. The rolling robot adds its own routes: the monotone free-bending cubic as a
//!    clarabel QP ([`robots::rolling::cubic`]) and its contact law by Fréchet distance and
//!    multistart Nelder–Mead ([`robots::rolling::contact_fit`]).
//! 8. **Optimisation.** [`optimise`] reads a problem file (a fit, limits, an objective); each
//!    robot searches its actuation within the actuators' limits, on [`optimise::search`] (a grid,
//!    then Nelder–Mead) or its own design (the rolling robot's schedules), with the shared
//!    pieces of [`numeric`].
//! 9. **Reports.** [`report`] draws SVG figures and tables and keeps `reports/index.html` over
//!    every report folder; each robot assembles its own figures from them.
//! 10. **Jobs.** [`pipeline`] holds the jobs as library functions ([`pipeline::fit_file`],
//!     [`pipeline::optimise_file`]); [`cli`] parses the command line, runs the jobs and
//!     `sorofit all` with progress bars, and maps errors to exit codes (0 success, 1 not
//!     converged, 2 bad input); the binary is `cli::main` on the built-in robots.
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
pub mod validate;

pub use error::{Error, Result};
