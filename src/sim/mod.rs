//! Time integration of the models' ordinary differential equations.
//!
//! One integrator, [`Dopri5`]: the Dormand–Prince 5(4) embedded Runge–Kutta pair (Dormand &
//! Prince 1980; coefficients and step-size controller as in Hairer, Nørsett & Wanner, *Solving
//! Ordinary Differential Equations I*, 2nd ed., §II.4–II.5 and their `dopri5` code), with a PI
//! step-size controller (Gustafsson's, β = 0.04) and first-same-as-last reuse of the last stage.
//!
//! Why this one, hand-written:
//! - The models are piecewise smooth: their inputs (valve states, voltages) switch at known times.
//!   The caller integrates between switches ([`Dopri5::integrate`]) and calls [`Dopri5::reset`]
//!   after each, so no step straddles a discontinuity and no event location is needed. The
//!   `ode_solvers` crate has no such restart without rebuilding the solver, no error type of its
//!   own for step underflow, and a wrong dense-output endpoint (DEPS.md); the scheme itself is 80
//!   lines, so we keep it here, tested on problems with exact solutions.
//! - The snake's regularised Coulomb friction adds real, negative eigenvalues up to
//!   g·U/v_eps ≈ 3.3e3 1/s, so an explicit method is limited to steps of about 3.3/3.3e3 ≈ 1 ms
//!   while a link sticks. That is only *moderately* stiff: 12 s need ≈ 1.2e4 steps, ≈ 7e4
//!   right-hand-side evaluations of a few hundred flops each. An implicit or Rosenbrock method
//!   could take ≈ 10 ms steps but needs a (4N+2)² Jacobian and an LU per step (about 22
//!   evaluations' worth for N = 5 if done by differences), so it gains only where the friction
//!   is stiff, and needs an analytic Jacobian to gain much. Measured (snake module doc): the explicit steps are stability-limited
//!   up to rtol ≈ 1e-6 and the work scales as 1/v_eps, so an implicit or Rosenbrock–W method
//!   with an analytic friction Jacobian is the next step if runs must get faster.
//!
//! Outputs are taken at the ends of integration intervals (the caller clips to sample times);
//! clipping a step does not shrink the controller's proposal for the next one.

mod dopri5;
mod rosw;

pub use dopri5::{Dopri5, Stats, Tolerances};
pub use rosw::{Ros34pw2, WSystem};

use crate::error::Result;

/// A first-order system y' = f(t, y) of fixed dimension.
pub trait OdeSystem {
    /// The dimension of y.
    fn dim(&self) -> usize;
    /// Writes f(t, y) into `dy` (both of length [`OdeSystem::dim`]).
    ///
    /// # Errors
    /// Whatever the model reports for a state it cannot evaluate (e.g. a singular mass matrix);
    /// the integrator passes it on.
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<()>;
}
