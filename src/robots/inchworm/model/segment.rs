//! The closed-form motion of each contact mode (module docs of [`super`], "Why closed form")
//! and the first contact event that ends it.

use super::{Contact, Event, Foot, Inchworm, Kin, State};
use crate::numeric::roots::rtsafe;
use crate::sim::events::{first_crossing, Hom, Lin, Osc};
use crate::sim::expm::{expm, mat_mul, mat_vec, Mat};

/// A matrix over the viscous two-foot mode's state `[u, vF, vH, xH, 1]`.
type M5 = Mat<5>;

/// The closed-form motion of one mode from a start state.
#[derive(Debug, Clone)]
pub(super) struct Segment {
    start: State,
    /// The drive voltage over the segment (V).
    pub(super) voltage: f64,
    mode: Mode,
}

#[derive(Debug, Clone)]
enum Mode {
    /// Both feet stuck: nothing moves.
    Still,
    /// One foot slipping, the other stuck: `u = ustar + ũ`, `ũ` homogeneous.
    One {
        foot: Foot,
        osc: Osc,
        ustar: f64,
        du: Hom,
    },
    /// Both slipping, no viscous friction: uniform deceleration of the centre of mass plus the
    /// span oscillator.
    Two {
        osc: Osc,
        ustar: f64,
        du: Hom,
        v_cm: f64,
        acc: f64,
        /// `(m_H/M, m_F/M)`: the front and hind shares of a change of relative velocity.
        shares: (f64, f64),
    },
    /// Both slipping with viscous friction: exact matrix exponential.
    Viscous { a: M5 },
}

impl Segment {
    /// The motion from `st` under `voltage` and its muscle force `force`.
    pub(super) fn new(m: &Inchworm, st: State, voltage: f64, force: f64) -> Self {
        let (sf, sh) = (st.front.sign(), st.hind.sign());
        let (ff, fh) = (m.f_front(), m.f_hind());
        let c = m.body_damping;
        let mode = match (st.front, st.hind) {
            (Contact::Stick, Contact::Stick) => Mode::Still,
            (_, Contact::Stick) => {
                let osc = Osc::new(m.m_front, c + m.foot_viscous, m.k);
                let ustar = (force - sf * ff) / m.k;
                Mode::One {
                    foot: Foot::Front,
                    osc,
                    ustar,
                    du: Hom {
                        z0: st.u - ustar,
                        z1: st.vf,
                    },
                }
            }
            (Contact::Stick, _) => {
                let osc = Osc::new(m.m_hind, c + m.foot_viscous, m.k);
                let ustar = (force + sh * fh) / m.k;
                Mode::One {
                    foot: Foot::Hind,
                    osc,
                    ustar,
                    du: Hom {
                        z0: st.u - ustar,
                        z1: -st.vh,
                    },
                }
            }
            _ if m.foot_viscous > 0.0 => {
                let (mf, mh, cv) = (m.m_front, m.m_hind, m.foot_viscous);
                let a = [
                    [0.0, 1.0, -1.0, 0.0, 0.0],
                    [
                        -m.k / mf,
                        -(c + cv) / mf,
                        c / mf,
                        0.0,
                        (force - sf * ff) / mf,
                    ],
                    [
                        m.k / mh,
                        c / mh,
                        -(c + cv) / mh,
                        0.0,
                        (-force - sh * fh) / mh,
                    ],
                    [0.0, 0.0, 1.0, 0.0, 0.0],
                    [0.0; 5],
                ];
                Mode::Viscous { a }
            }
            _ => {
                let (mf, mh) = (m.m_front, m.m_hind);
                let mt = mf + mh;
                let mu = mf * mh / mt;
                let osc = Osc::new(mu, c, m.k);
                let ustar = (force - mu * (sf * ff / mf - sh * fh / mh)) / m.k;
                Mode::Two {
                    osc,
                    ustar,
                    du: Hom {
                        z0: st.u - ustar,
                        z1: st.vf - st.vh,
                    },
                    v_cm: (mf * st.vf + mh * st.vh) / mt,
                    acc: (sf * ff + sh * fh) / mt,
                    shares: (mh / mt, mf / mt),
                }
            }
        };
        Segment {
            start: st,
            voltage,
            mode,
        }
    }

    /// The kinematic state `τ` after the start.
    pub(super) fn at(&self, t: f64) -> Kin {
        let s = &self.start;
        match &self.mode {
            Mode::Still => Kin {
                xh: s.xh,
                u: s.u,
                vf: 0.0,
                vh: 0.0,
            },
            Mode::One {
                foot,
                osc,
                ustar,
                du,
            } => {
                let (z, dz) = du.eval(osc, t);
                let u = ustar + z;
                match foot {
                    Foot::Front => Kin {
                        xh: s.xh,
                        u,
                        vf: dz,
                        vh: 0.0,
                    },
                    Foot::Hind => Kin {
                        xh: s.xh + (s.u - u),
                        u,
                        vf: 0.0,
                        vh: -dz,
                    },
                }
            }
            Mode::Two {
                osc,
                ustar,
                du,
                v_cm,
                acc,
                shares: (rf, rh),
            } => {
                let (z, w) = du.eval(osc, t);
                let u = ustar + z;
                let v = v_cm - acc * t;
                Kin {
                    xh: s.xh + v_cm * t - 0.5 * acc * t * t - rh * (u - s.u),
                    u,
                    vf: v + rf * w,
                    vh: v - rh * w,
                }
            }
            Mode::Viscous { a } => {
                let y = mat_vec(&expm(a, t), &[s.u, s.vf, s.vh, s.xh, 1.0]);
                Kin {
                    u: y[0],
                    vf: y[1],
                    vh: y[2],
                    xh: y[3],
                }
            }
        }
    }

    /// The first contact event within `horizon` (the time left to the next voltage switch).
    pub(super) fn next_event(
        &self,
        m: &Inchworm,
        horizon: f64,
        force: f64,
    ) -> Option<(f64, Event)> {
        let s = &self.start;
        let first = |a: Option<(f64, Event)>, b: Option<(f64, Event)>| match (a, b) {
            (Some(x), Some(y)) => Some(if y.0 < x.0 { y } else { x }),
            (x, None) => x,
            (None, y) => y,
        };
        match &self.mode {
            Mode::Still => None,
            Mode::One {
                foot,
                osc,
                ustar,
                du,
            } => {
                let dudt = du.deriv(osc);
                // σ·u̇ is the slipping foot's velocity in its sliding direction.
                let (sigma, stuck, f_stuck, kc, z, p0) = match foot {
                    Foot::Front => (
                        s.front.sign(),
                        Foot::Hind,
                        m.f_hind(),
                        m.k * ustar - force,
                        du.scale(m.k).plus(dudt.scale(m.body_damping)),
                        -push_front(m, s, force),
                    ),
                    Foot::Hind => (
                        -s.hind.sign(),
                        Foot::Front,
                        m.f_front(),
                        force - m.k * ustar,
                        du.scale(-m.k).plus(dudt.scale(-m.body_damping)),
                        push_front(m, s, force),
                    ),
                };
                let stop = dudt
                    .scale(sigma)
                    .zeros(osc)
                    .next()
                    .filter(|t| *t < horizon)
                    .map(|t| (t, Event::Stop(*foot)));
                let limit = m.mu_static * f_stuck;
                let fwd = Lin {
                    c0: kc - limit,
                    c1: 0.0,
                    z,
                };
                let brk = first_crossing(osc, fwd, p0 - limit, horizon, true)
                    .map(|t| (t, Event::Break(stuck, Contact::Forward)));
                let back = if m.hooked {
                    None
                } else {
                    let g = Lin {
                        c0: -kc - limit,
                        c1: 0.0,
                        z: z.scale(-1.0),
                    };
                    first_crossing(osc, g, -p0 - limit, horizon, true)
                        .map(|t| (t, Event::Break(stuck, Contact::Backward)))
                };
                first(first(stop, brk), back)
            }
            Mode::Two {
                osc,
                du,
                v_cm,
                acc,
                shares: (rf, rh),
                ..
            } => {
                let w = du.deriv(osc);
                let (sf, sh) = (s.front.sign(), s.hind.sign());
                let gf = Lin {
                    c0: sf * v_cm,
                    c1: -sf * acc,
                    z: w.scale(sf * rf),
                };
                let gh = Lin {
                    c0: sh * v_cm,
                    c1: -sh * acc,
                    z: w.scale(-sh * rh),
                };
                let stop_f = first_crossing(osc, gf, sf * s.vf, horizon, false)
                    .map(|t| (t, Event::Stop(Foot::Front)));
                let stop_h = first_crossing(osc, gh, sh * s.vh, horizon, false)
                    .map(|t| (t, Event::Stop(Foot::Hind)));
                first(stop_f, stop_h)
            }
            Mode::Viscous { a } => viscous_stop(m, a, s, horizon),
        }
    }
}

/// The push `P_F` on the front foot in state `s` (`P_H = −P_F`).
pub(super) fn push_front(m: &Inchworm, s: &State, force: f64) -> f64 {
    -m.k * s.u - m.body_damping * (s.vf - s.vh) + force
}

/// The first stop of a foot in the viscous two-foot mode. The exact propagator marches the
/// state in steps that start at a quarter of the fastest rate's time (`0.25/‖A‖`, so a strongly
/// damped velocity that rises and falls back right after breaking loose is resolved) and double,
/// by squaring the propagator, up to a sixth of the span's half oscillation, so that a velocity
/// has at most one extremum per step. A sign change, or a minimum inside a step found from the
/// slopes, brackets the stop, which is then polished on the exact matrix exponential.
fn viscous_stop(m: &Inchworm, a: &M5, s: &State, horizon: f64) -> Option<(f64, Event)> {
    let mu = m.m_front * m.m_hind / (m.m_front + m.m_hind);
    let h_max = (std::f64::consts::PI / (6.0 * (m.k / mu).sqrt())).min(horizon);
    // 1-norm of the dynamic 3×3 block (the forcing column is not a rate).
    let rate = (0..3)
        .map(|j| (0..3).map(|i| a[i][j].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let mut h = (0.25 / rate).min(h_max);
    let mut phi = expm(a, h);
    let a2 = mat_mul(a, a);
    let feet = [
        (Foot::Front, 1, s.front.sign()),
        (Foot::Hind, 2, s.hind.sign()),
    ];
    let mut ta = 0.0;
    let mut ya = [s.u, s.vf, s.vh, s.xh, 1.0];
    let mut ga = [s.front.sign() * s.vf, s.hind.sign() * s.vh];
    loop {
        let tb = (ta + h).min(horizon);
        let yb = if tb - ta == h {
            mat_vec(&phi, &ya)
        } else {
            mat_vec(&expm(a, tb - ta), &ya)
        };
        let (da, db) = (mat_vec(a, &ya), mat_vec(a, &yb));
        let mut best: Option<(f64, Event)> = None;
        for (n, &(foot, i, sign)) in feet.iter().enumerate() {
            let gb = sign * yb[i];
            let along = |mat: &M5, t: f64| -> (f64, f64) {
                let y = mat_vec(&expm(a, t - ta), &ya);
                let d = mat_vec(mat, &y);
                (sign * y[i], sign * d[i])
            };
            let deriv = |t: f64| {
                let y = mat_vec(&expm(a, t - ta), &ya);
                (sign * mat_vec(a, &y)[i], sign * mat_vec(&a2, &y)[i])
            };
            let root = if ga[n] > 0.0 && gb <= 0.0 {
                Some(rtsafe(|t| along(a, t), ta, tb, ga[n], gb))
            } else if ga[n] == 0.0 && gb <= 0.0 && sign * da[i] > 0.0 && sign * db[i] < 0.0 {
                // Just broken loose and already back: the velocity peaked inside the step.
                let tm = rtsafe(deriv, ta, tb, sign * da[i], sign * db[i]);
                let gm = along(a, tm).0;
                (gm > 0.0).then(|| rtsafe(|t| along(a, t), tm, tb, gm, gb))
            } else if ga[n] > 0.0 && gb > 0.0 && sign * da[i] < 0.0 && sign * db[i] > 0.0 {
                // g' goes from − to +: a minimum inside the step, possibly below zero.
                let tm = rtsafe(deriv, ta, tb, sign * da[i], sign * db[i]);
                let gm = along(a, tm).0;
                (gm <= 0.0).then(|| rtsafe(|t| along(a, t), ta, tm, ga[n], gm))
            } else {
                None
            };
            if let Some(t) = root {
                if best.is_none_or(|b| t < b.0) {
                    best = Some((t, Event::Stop(foot)));
                }
            }
            ga[n] = gb;
        }
        if best.is_some() {
            return best.filter(|b| b.0 < horizon);
        }
        if tb >= horizon {
            return None;
        }
        ta = tb;
        ya = yb;
        if 2.0 * h <= h_max {
            h *= 2.0;
            phi = mat_mul(&phi, &phi);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::model;
    use super::super::Drive;
    use super::*;

    /// Right-hand side of the hybrid ODE with the contacts frozen, `y = [xF, vF, xH, vH]`.
    fn rhs(m: &Inchworm, front: Contact, hind: Contact, force: f64, y: [f64; 4]) -> [f64; 4] {
        let u = y[0] - y[2] - m.rest_span;
        let pf = -m.k * u - m.body_damping * (y[1] - y[3]) + force;
        let acc = |c: Contact, p: f64, f: f64, v: f64, mass: f64| match c {
            Contact::Stick => 0.0,
            _ => (p - c.sign() * f - m.foot_viscous * v) / mass,
        };
        [
            y[1],
            acc(front, pf, m.f_front(), y[1], m.m_front),
            y[3],
            acc(hind, -pf, m.f_hind(), y[3], m.m_hind),
        ]
    }

    /// Classical RK4 with a fixed step: the independent method the closed forms are checked on.
    fn rk4(m: &Inchworm, st: &State, force: f64, t: f64, n: usize) -> [f64; 4] {
        let mut y = [st.xh + m.rest_span + st.u, st.vf, st.xh, st.vh];
        let h = t / n as f64;
        let f = |y: [f64; 4]| rhs(m, st.front, st.hind, force, y);
        let add = |y: [f64; 4], k: [f64; 4], s: f64| {
            [
                y[0] + s * k[0],
                y[1] + s * k[1],
                y[2] + s * k[2],
                y[3] + s * k[3],
            ]
        };
        for _ in 0..n {
            let k1 = f(y);
            let k2 = f(add(y, k1, h / 2.0));
            let k3 = f(add(y, k2, h / 2.0));
            let k4 = f(add(y, k3, h));
            for i in 0..4 {
                y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        y
    }

    fn state(u: f64, vf: f64, vh: f64, front: Contact, hind: Contact) -> State {
        State {
            t: 0.0,
            xh: 0.01,
            u,
            vf,
            vh,
            front,
            hind,
        }
    }

    /// Compares a segment's closed form with RK4 at several times (positions to 1e-9 of the
    /// rest span, velocities to 1e-9 of 1 m/s).
    fn check_segment(m: &Inchworm, st: State, force: f64) {
        let seg = Segment::new(m, st, 9e3, force);
        for t in [0.003, 0.011, 0.02] {
            let k = seg.at(t);
            let y = rk4(m, &st, force, t, 20_000);
            let got = [k.xh + m.rest_span + k.u, k.vf, k.xh, k.vh];
            for i in 0..4 {
                assert!(
                    (got[i] - y[i]).abs() < 1e-9 * if i % 2 == 0 { m.rest_span } else { 1.0 },
                    "{:?} t={t} component {i}: closed {} vs rk4 {}",
                    seg.mode,
                    got[i],
                    y[i]
                );
            }
        }
    }

    #[test]
    fn closed_form_segments_match_rk4() {
        let m = model();
        let f = 0.178;
        use Contact::{Backward, Forward, Stick};
        check_segment(&m, state(0.002, 0.3, 0.0, Forward, Stick), f);
        check_segment(&m, state(0.008, 0.0, 0.2, Stick, Forward), 0.0);
        check_segment(&m, state(0.004, 0.5, 0.1, Forward, Forward), f);
        check_segment(&m, state(-0.003, -0.2, 0.4, Backward, Forward), 0.05);
        // Over-damped span (ζ ≈ 2.5) and undamped body.
        let over = Inchworm {
            body_damping: 1.0,
            ..m
        };
        check_segment(&over, state(0.002, 0.3, 0.0, Forward, Stick), f);
        check_segment(&over, state(0.004, 0.5, 0.1, Forward, Forward), f);
        let undamped = Inchworm {
            body_damping: 0.0,
            ..m
        };
        check_segment(&undamped, state(0.004, 0.5, 0.1, Forward, Forward), f);
        // Viscous feet: the coupled matrix-exponential mode and the one-foot closed form.
        let visc = Inchworm {
            foot_viscous: 0.3,
            ..m
        };
        check_segment(&visc, state(0.004, 0.5, 0.1, Forward, Forward), f);
        check_segment(&visc, state(0.008, 0.0, 0.2, Stick, Forward), 0.0);
    }

    #[test]
    fn viscous_break_that_falls_back_is_a_stop() {
        // Found by proptest: at the off-switch the hind foot breaks loose, but the heavily
        // damped front decelerates so fast that the hind velocity returns to zero within
        // ~0.1 ms; missing that stop let the hooked hind foot slide backward (speed < 0).
        let m = Inchworm {
            m_front: 0.005787057736691851,
            m_hind: 0.007190624456002591,
            k: 1.0,
            rest_span: 0.005,
            beta: 8.762111727390636e-8,
            friction: 0.4033539499075641,
            mu_static: 1.0,
            body_damping: 4.053304163905452,
            foot_viscous: 4.317521213945398,
            capacitance: 35e-12,
            hooked: true,
        };
        let d = Drive::new(2698.6092859062264, 1.0, 0.8432719879322786).unwrap();
        assert!(m.steady_speed(&d).unwrap() >= 0.0);
        let run = m.simulate(&d, 3.0, 1e-4).unwrap();
        assert!(run.x_hind.windows(2).all(|w| w[1] >= w[0] - 1e-15));
    }
}
