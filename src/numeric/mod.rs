//! Small numerical pieces several layers share, each written once: the bounded Nelder–Mead
//! driver the rolling contact fit and the optimisers run ([`nelder_mead`]), Latin-hypercube
//! designs ([`design`]), a safeguarded scalar root finder ([`roots`]) and the Student-t quantile
//! of the 95 % intervals ([`stats`]). They sit below the model, fit and optimise layers and
//! import none of them.

pub mod design;
pub mod dual;
pub mod nelder_mead;
pub mod roots;
pub mod stats;
