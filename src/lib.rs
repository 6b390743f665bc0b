//! sorofit: calibrated models and better gaits for soft robots from lab measurements.
//!
//! A guided tour of the pipeline, in the order data flows through it:
//!
//! 1. [`data`] loads lab CSVs (CoM tracks, force–span curves, free-bending and speed sweeps),
//!    converting the units in their headers ([`units`]) to SI and reporting every defect as
//!    `file:line:column: what was found, what was expected`.
//! 2. [`models`] holds the robots (the dielectric-elastomer inchworm in [`models::inchworm`]),
//!    each with a parameter schema of names, units, defaults and ranges ([`params`]).
//! 3. [`experiment`] reads an experiment file: which model, which datasets, which parameters are
//!    free and within which bounds.
//! 4. [`fit`] turns datasets into weighted residuals and fits them with bounded
//!    Levenberg–Marquardt ([`fit::lsq`]), then reports covariance, standard errors, Student-t
//!    intervals, correlations and warnings ([`fit::uncertainty`]).
//! 5. [`optimise`] searches the actuation (voltage, frequency, duty) within the actuators' limits
//!    and propagates the fit's uncertainty to the predicted performance.
//! 6. [`report`] draws SVG figures of fit against data and writes the HTML index.
//! 7. [`pipeline`] strings these together for the CLI; [`synth`] makes labelled synthetic data.
//!
//! Every output file is written atomically ([`io::write_atomic`]).

mod config;
pub mod data;
pub mod error;
pub mod experiment;
pub mod fit;
pub mod io;
pub mod metrics;
pub mod models;
pub mod optimise;
pub mod params;
pub mod pipeline;
pub mod report;
pub mod sim;
pub mod synth;
pub mod units;

pub use error::{Error, Result};
