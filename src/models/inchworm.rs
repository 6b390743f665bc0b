//! Dielectric-elastomer inchworm (MODELS.md §1). Placeholder: the model is being written.

use crate::params::ParamSpec;

const fn spec(
    name: &'static str,
    unit: &'static str,
    to_si: f64,
    default: f64,
    min: f64,
    max: f64,
    meaning: &'static str,
) -> ParamSpec {
    ParamSpec {
        name,
        unit,
        to_si,
        default,
        min,
        max,
        meaning,
    }
}

/// Parameters of the inchworm (MODELS.md §1 table).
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
