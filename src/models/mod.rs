//! The robot models: the physics of each robot, with its parameter schema (a `SCHEMA` of
//! [`crate::params::ParamSpec`]s: names, units, defaults and ranges, documented with the models
//! in docs/models.md). The list of robots by name is the registry's (`crate::robots`).

pub mod dual;
pub mod inchworm;
pub mod rolling;
pub mod snake;
