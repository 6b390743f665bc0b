//! Generic machinery for simulating piecewise-linear dynamics event by event.
//!
//! A hybrid model whose modes are linear with constant coefficients (a stick–slip contact, a
//! clutch) is solved exactly between events instead of time-stepped: a mode that reduces to a
//! damped oscillator has a closed form whose events are located to a few ulps
//! ([`events`]), and a coupled mode is propagated by its matrix exponential ([`expm`]). Neither
//! knows any robot: the models build on this layer, which imports none of the model, fit,
//! optimise or report layers.

pub mod events;
pub mod expm;
