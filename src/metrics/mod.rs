//! Metrics that compare a simulated trajectory with a measured one.
//!
//! [`frechet`]: the discrete Fréchet distance between 2-D tracks (the rolling robot's centre of
//! mass), its optimal coupling for plots, arc-length resampling and the normalisation reports use.

pub mod frechet;

pub use frechet::{
    discrete_frechet, frechet_coupling, normalised_frechet, resample_arclength, Normalise, Point,
};
