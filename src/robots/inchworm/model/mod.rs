//! Dielectric-elastomer inchworm with hooked feet (docs/models.md §1), solved event by event in
//! closed form.
//!
//! # Model
//! Two point masses, the front foot F and the hind feet H, joined by a spring `k` and a damper
//! `body_damping` in parallel with the muscle. With the span extension `u = xF − xH − rest_span`
//! the internal force on the front mass is
//!
//! ```text
//! P_F = −k·u − body_damping·(vF − vH) + F(t),   P_H = −P_F,   F(t) = beta·Φ(t)²
//! ```
//!
//! (the muscle pushes the feet apart; the paper's eq. 3 has the spring sign wrong). `Φ(t)` is a
//! unipolar square wave: `V0` for the first `duty` fraction of each period, 0 after. Each foot is
//! a one-way clutch (hook): it sticks while its forward push `P_i ≤ mu_static·f_i`, it never moves
//! backward, and a slipping foot obeys `m_i·v̇_i = P_i − f_i − foot_viscous·v_i` until `v_i`
//! returns to 0 from above, where it sticks again. Friction is split `f_F = friction/3`,
//! `f_H = 2·friction/3` (one front hook, two hind hooks). Both feet may slide at once. With
//! `hooked = false` the clutch is symmetric: a foot breaks loose backward when `P_i <
//! −mu_static·f_i` and kinetic friction opposes the motion either way (used to show that the
//! hook bias, not the drive, makes the robot walk).
//!
//! # Why closed form, and why hand-written
//! Between events every mode is linear with constant coefficients, so it is solved exactly
//! rather than time-stepped (a smoothed clutch would make the ODE stiff, ~1e7 1/s, and could not
//! hold static > kinetic friction):
//! - one foot slipping, the other stuck: `m_i·ü + (body_damping + foot_viscous)·u̇ + k·u = G`,
//!   a damped oscillator about the anchor `G/k`;
//! - both slipping, `foot_viscous = 0`: the centre of mass decelerates uniformly,
//!   `M·V̇ = −(s_F·f_F + s_H·f_H)`, and the span is a damped oscillator with the reduced mass
//!   `μ = m_F·m_H/M`: `μ·ü + body_damping·u̇ + k·u = F − μ·(s_F·f_F/m_F − s_H·f_H/m_H)`;
//! - both slipping with `foot_viscous > 0`: the centre of mass and the span couple (unless the
//!   masses are equal), so the 4-state system `[u, vF, vH, xH]` (plus the constant forcing) is
//!   propagated with its exact matrix exponential (scaling and squaring of a Taylor series,
//!   Moler & Van Loan 1978/2003, method 3; [`crate::sim::expm`]).
//!
//! The oscillator is written as `z(τ) = z0·E(τ) + (z0' + α·z0)·Q(τ)` with `E = e^{−ατ}cos ωτ,
//! Q = e^{−ατ}sin(ωτ)/ω` (under-damped), `e^{−ατ}cosh γτ, e^{−ατ}sinh(γτ)/γ` (over-damped, through
//! `exp_m1` so it neither overflows nor cancels near critical damping) or `e^{−ατ}, τe^{−ατ}`
//! (critical). Every event function is then `c0 + c1·τ + z(τ)`: a velocity returning to zero, a
//! stuck foot's push reaching `±mu_static·f_i`, or a voltage switch at a known time. Its monotone
//! pieces are bounded by the zeros of its derivative, which are again of this form one level
//! down and end in zeros of a pure oscillator, known in closed form (`atan`/`atanh`). The first
//! sign change is then polished by safeguarded Newton (Numerical Recipes' `rtsafe`,
//! [`crate::numeric::roots::rtsafe`]), so events are located to a few ulps without any step
//! size that could jump over a grazing contact. No crate does event location on closed-form
//! piecewise-linear dynamics; `ode_solvers` has no event location at all (docs/models.md §4).
//! The oscillator, its zeros and the crossings are not specific to the inchworm and live in the
//! generic layer [`crate::sim::events`].
//!
//! Grazing and chattering: a foot breaks loose only when the push strictly exceeds the static
//! limit; an event found by root finding applies its transition directly instead of re-deriving
//! it from a rounded state; a foot that has just broken loose starts at exactly zero velocity, so
//! a rounding-level dip is never taken for a stop. A run that still exceeds [`EVENTS_PER_PERIOD`]
//! events per period returns [`Error::Integration`].
//!
//! # Steady speed
//! [`Inchworm::steady_speed`] follows the paper's 10-s runs but drops the start-up transient: it
//! discards the first `max(5 periods, 1 s)` (rounded up to whole periods) and averages the
//! hind-foot advance over the remaining whole periods up to 10 s (at least one period). When the
//! state at a period start (contacts, span, velocities) repeats the previous one to 1e-12, the
//! motion is periodic and the remaining periods are known without simulating them; this is exact
//! to that tolerance and deterministic. [`Run::mean_speed`] uses the same window when the run is
//! long enough.
//!
//! # Layout
//! This module holds the model, its parameters and the hybrid state; `drive` the square-wave
//! drive, `segment` the closed-form motion of each contact mode and its next event, `engine` the
//! event loop, `simulate` the sampled run and `steady` the steady speed with its periodic
//! shortcut.
//!
//! # Parameters
//! | name | unit | default | range | meaning |
//! |---|---|---|---|---|
//! | m_front | g | 1.5 | 0.1–10 | front mass |
//! | m_hind | g | 3.5 | 0.1–10 | hind mass |
//! | k | N/m | 25 | 1–500 | effective body stiffness along the span |
//! | rest_span | mm | 40 | 5–200 | span at rest (paper's a) |
//! | beta | N/kV² | 2.2e-3 | 1e-5–1e-1 | muscle force per squared voltage (paper eq. 1, with ε = 4e-11 F/m) |
//! | friction | N | 0.09 | 0.001–1 | total kinetic friction of the feet |
//! | mu_static | – | 1.5 | 1–5 | static/kinetic friction ratio |
//! | body_damping | N·s/m | 0.097 | 0–10 | damping in parallel with k (ζ≈0.3) |
//! | foot_viscous | N·s/m | 0 | 0–10 | viscous friction on a sliding foot |
//! | capacitance | pF | 35 | 1–1000 | muscle capacitance, for the power P = C·V²·f |
//!
//! Departures from the paper (errata in docs/models.md §1): ε = 4e-11 F/m rather than the
//! printed 4e-12, front 1.5 g / hind 3.5 g, and the spring sign of eq. 3.

mod drive;
mod engine;
mod segment;
mod simulate;
mod steady;

pub use drive::{Drive, VoltageSchedule};
pub use simulate::Run;

use crate::error::{Error, Result};
use crate::params::{spec, ParamSet, ParamSpec};

/// Parameters of the inchworm (the table of docs/models.md §1).
pub const SCHEMA: &[ParamSpec] = &[
    spec("m_front", "g", 1e-3, 1.5, 0.1, 10.0, "front mass"),
    spec("m_hind", "g", 1e-3, 3.5, 0.1, 10.0, "hind mass"),
    spec(
        "k",
        "N/m",
        1.0,
        25.0,
        1.0,
        500.0,
        "effective body stiffness along the span",
    ),
    spec(
        "rest_span",
        "mm",
        1e-3,
        40.0,
        5.0,
        200.0,
        "span at rest (paper's a)",
    ),
    spec(
        "beta",
        "N/kV²",
        1e-6,
        2.2e-3,
        1e-5,
        1e-1,
        "muscle force per squared voltage",
    ),
    spec(
        "friction",
        "N",
        1.0,
        0.09,
        0.001,
        1.0,
        "total kinetic friction of the feet",
    ),
    spec(
        "mu_static",
        "–",
        1.0,
        1.5,
        1.0,
        5.0,
        "static/kinetic friction ratio",
    ),
    spec(
        "body_damping",
        "N·s/m",
        1.0,
        0.097,
        0.0,
        10.0,
        "damping in parallel with k",
    ),
    spec(
        "foot_viscous",
        "N·s/m",
        1.0,
        0.0,
        0.0,
        10.0,
        "viscous friction on a sliding foot",
    ),
    spec(
        "capacitance",
        "pF",
        1e-12,
        35.0,
        1.0,
        1000.0,
        "muscle capacitance, for the power P = C·V²·f",
    ),
];

/// Event budget per drive period; beyond it a run is declared chattering.
pub const EVENTS_PER_PERIOD: usize = 2000;

/// The inchworm's physical parameters (SI) and its clutch kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inchworm {
    /// Front mass (kg).
    pub m_front: f64,
    /// Hind mass (kg).
    pub m_hind: f64,
    /// Body stiffness along the span (N/m).
    pub k: f64,
    /// Span at rest (m).
    pub rest_span: f64,
    /// Muscle force per squared voltage (N/V²).
    pub beta: f64,
    /// Total kinetic friction of the feet (N), split 1/3 front, 2/3 hind.
    pub friction: f64,
    /// Static/kinetic friction ratio (≥ 1).
    pub mu_static: f64,
    /// Damping in parallel with the spring (N·s/m).
    pub body_damping: f64,
    /// Viscous friction on a sliding foot (N·s/m).
    pub foot_viscous: f64,
    /// Muscle capacitance (F).
    pub capacitance: f64,
    /// `true`: hooked one-way feet; `false`: symmetric friction, feet may slide backward too.
    pub hooked: bool,
}

impl Inchworm {
    /// The model from a parameter set (SI values of the [`SCHEMA`] names), hooked feet.
    ///
    /// # Errors
    /// [`Error::UnknownParam`] when `p` lacks a schema name (it belongs to another model).
    pub fn from_params(p: &ParamSet) -> Result<Self> {
        Ok(Inchworm {
            m_front: p.get("m_front")?,
            m_hind: p.get("m_hind")?,
            k: p.get("k")?,
            rest_span: p.get("rest_span")?,
            beta: p.get("beta")?,
            friction: p.get("friction")?,
            mu_static: p.get("mu_static")?,
            body_damping: p.get("body_damping")?,
            foot_viscous: p.get("foot_viscous")?,
            capacitance: p.get("capacitance")?,
            hooked: true,
        })
    }

    /// Electrical power drawn by the muscle, `C·V²·f` (W).
    pub fn power(&self, drive: &Drive) -> f64 {
        self.capacitance * drive.voltage * drive.voltage * drive.frequency
    }

    fn check(&self) -> Result<()> {
        let positive = [
            ("m_front", self.m_front),
            ("m_hind", self.m_hind),
            ("k", self.k),
            ("rest_span", self.rest_span),
            ("friction", self.friction),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::Invalid(format!(
                    "inchworm: `{name}` must be finite and > 0, got {v}"
                )));
            }
        }
        let non_negative = [
            ("beta", self.beta),
            ("body_damping", self.body_damping),
            ("foot_viscous", self.foot_viscous),
            ("capacitance", self.capacitance),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::Invalid(format!(
                    "inchworm: `{name}` must be finite and ≥ 0, got {v}"
                )));
            }
        }
        if !(self.mu_static.is_finite() && self.mu_static >= 1.0) {
            return Err(Error::Invalid(format!(
                "inchworm: `mu_static` must be finite and ≥ 1, got {}",
                self.mu_static
            )));
        }
        Ok(())
    }

    fn f_front(&self) -> f64 {
        self.friction / 3.0
    }

    fn f_hind(&self) -> f64 {
        2.0 * self.friction / 3.0
    }
}

/// A foot's contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Contact {
    Stick,
    Forward,
    Backward,
}

impl Contact {
    /// Direction of sliding (+1 forward, −1 backward, 0 stuck).
    fn sign(self) -> f64 {
        match self {
            Contact::Stick => 0.0,
            Contact::Forward => 1.0,
            Contact::Backward => -1.0,
        }
    }
}

/// The state between events. The span extension `u` is kept rather than `xF` so that the
/// body's small deformation is never the difference of two large positions.
#[derive(Debug, Clone, Copy, PartialEq)]
struct State {
    t: f64,
    xh: f64,
    u: f64,
    vf: f64,
    vh: f64,
    front: Contact,
    hind: Contact,
}

/// The kinematic state at a time inside a segment.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Kin {
    xh: f64,
    u: f64,
    vf: f64,
    vh: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Foot {
    Front,
    Hind,
}

/// What ends a segment before the voltage switch.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Event {
    /// A slipping foot's velocity has returned to zero.
    Stop(Foot),
    /// A stuck foot breaks loose in the given direction.
    Break(Foot, Contact),
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The model at its schema defaults.
    pub(super) fn model() -> Inchworm {
        let p = ParamSet::from_schema("inchworm", SCHEMA).unwrap();
        Inchworm::from_params(&p).unwrap()
    }

    /// The steady speed at `kv` kV and `hz` Hz, duty 0.5.
    pub(super) fn speed(m: &Inchworm, kv: f64, hz: f64) -> f64 {
        m.steady_speed(&Drive::new(kv * 1e3, hz, 0.5).unwrap())
            .unwrap()
    }

    #[test]
    fn power_is_c_v2_f() {
        let m = model();
        let p = m.power(&Drive::new(9e3, 16.0, 0.5).unwrap());
        assert!((p - 35e-12 * 81e6 * 16.0).abs() < 1e-15);
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(Drive::new(-1.0, 16.0, 0.5).is_err());
        assert!(Drive::new(9e3, 0.0, 0.5).is_err());
        assert!(Drive::new(9e3, 16.0, 1.0).is_err());
        assert!(Drive::new(f64::NAN, 16.0, 0.5).is_err());
        let m = model();
        let d = Drive::new(9e3, 16.0, 0.5).unwrap();
        assert!(m.simulate(&d, 0.0, 1e-3).is_err());
        assert!(m.simulate(&d, 1.0, 0.0).is_err());
        let bad = Inchworm { m_front: 0.0, ..m };
        assert!(matches!(bad.steady_speed(&d), Err(Error::Invalid(_))));
        let bad = Inchworm {
            mu_static: 0.5,
            ..m
        };
        assert!(bad.simulate(&d, 1.0, 1e-3).is_err());
    }

    /// The SI range of the schema parameter `name`.
    pub(super) fn in_range(name: &str) -> std::ops::RangeInclusive<f64> {
        let s = SCHEMA.iter().find(|s| s.name == name).unwrap();
        (s.min * s.to_si)..=(s.max * s.to_si)
    }
}
