//! sorofit: calibrated models and better gaits for soft robots from lab measurements.

pub mod data;
pub mod error;
pub mod fit;
pub mod io;
pub mod models;
pub mod params;
pub mod report;
pub mod sim;
pub mod units;

pub use error::{Error, Result};
