//! The robot models and their parameter schemas.
//!
//! Each model lives in its own module and publishes a `SCHEMA` of [`ParamSpec`]s (names, units,
//! defaults and ranges, documented with the models in docs/models.md). [`schema`] is the
//! registry the CLI, the experiment reader and `sorofit models` go through.

pub mod dual;
pub mod inchworm;
pub mod rolling;
pub mod snake;

use crate::error::{Error, Result};
use crate::params::{ParamSet, ParamSpec};

/// The names of the models sorofit knows, in the order `sorofit models` lists them.
pub const MODELS: &[&str] = &["inchworm", "snake", "rolling"];

/// The parameter schema of `model`.
///
/// # Errors
/// [`Error::UnknownModel`] for a name not in [`MODELS`].
pub fn schema(model: &str) -> Result<&'static [ParamSpec]> {
    match model {
        "inchworm" => Ok(inchworm::SCHEMA),
        "snake" => Ok(snake::SCHEMA),
        "rolling" => Ok(rolling::SCHEMA),
        _ => Err(Error::UnknownModel(model.to_string())),
    }
}

/// The default parameters of `model`, all fixed.
///
/// # Errors
/// [`Error::UnknownModel`] for a name not in [`MODELS`].
pub fn defaults(model: &str) -> Result<ParamSet> {
    let name = MODELS
        .iter()
        .find(|m| **m == model)
        .ok_or_else(|| Error::UnknownModel(model.to_string()))?;
    ParamSet::from_schema(name, schema(model)?)
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_schema_is_consistent() {
        for m in super::MODELS {
            super::defaults(m).unwrap();
        }
    }
}
