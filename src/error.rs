//! The crate's one error type.
//!
//! Every variant carries the numbers a user needs to fix the input (file, line, column, the value
//! and its bounds), so the binary can print it as is. Dependency errors are turned into strings at
//! the boundary: they never appear in the public API.

use std::path::PathBuf;

/// Everything that can go wrong in sorofit that is the caller's to fix (bad file, bad value) or a
/// numerical failure worth reporting.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A CSV file is malformed. `line` and `column` are 1-based; `column` 0 means the whole line.
    #[error("{}:{line}:{column}: {message}", path.display())]
    Csv {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    /// A file could not be read or written.
    #[error("{}: {message}", path.display())]
    Io { path: PathBuf, message: String },
    /// A configuration file (experiment or problem TOML) has a bad key or value.
    #[error("{}: `{key}`: {message}", path.display())]
    Config {
        path: PathBuf,
        key: String,
        message: String,
    },
    /// A parameter value lies outside its bounds (all numbers in `unit`).
    #[error("parameter `{name}` = {value} {unit} is outside its range [{min}, {max}] {unit}")]
    OutOfBounds {
        name: String,
        value: f64,
        min: f64,
        max: f64,
        unit: String,
    },
    /// A parameter name that the model does not have.
    #[error("model `{model}` has no parameter `{name}` (see `sorofit models`)")]
    UnknownParam { model: String, name: String },
    /// A model name that sorofit does not know.
    #[error("unknown model `{name}` (known: {known})")]
    UnknownModel {
        /// The name given.
        name: String,
        /// The names known, comma separated.
        known: String,
    },
    /// The numerical integration of a model failed.
    #[error("integration failed at t = {t} s: {reason}")]
    Integration { t: f64, reason: String },
    /// Any other invalid argument, with what was expected.
    #[error("{0}")]
    Invalid(String),
}

/// `Result` with sorofit's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An [`Error::Io`] for `path` from an `std::io::Error`.
    pub fn io(path: impl Into<PathBuf>, err: &std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            message: err.to_string(),
        }
    }
}
