//! The event loop: segment after segment, each ended by its first contact event or by the next
//! voltage switch, with the transition the event implies applied directly.

use super::segment::{push_front, Segment};
use super::{Contact, Event, Foot, Inchworm, State, EVENTS_PER_PERIOD};
use crate::error::{Error, Result};

/// The event loop over one model run.
pub(super) struct Engine<'a> {
    m: &'a Inchworm,
    /// Drive periods (or schedule rows) per second, which scale the event budget.
    frequency: f64,
    /// The state at the end of the last segment.
    pub(super) st: State,
    /// Contact events so far.
    pub(super) events: usize,
}

impl<'a> Engine<'a> {
    /// At rest: both feet stuck, `xH = 0`, span `rest_span`, under a drive that switches
    /// `frequency` times a second (its budget of events per period).
    pub(super) fn new(m: &'a Inchworm, frequency: f64) -> Self {
        Engine {
            m,
            frequency,
            st: State {
                t: 0.0,
                xh: 0.0,
                u: 0.0,
                vf: 0.0,
                vh: 0.0,
                front: Contact::Stick,
                hind: Contact::Stick,
            },
            events: 0,
        }
    }

    /// Runs under `voltage` (V) until `t_end`, handing every segment with its time span to
    /// `observe` (`last` marks the end of the whole run).
    pub(super) fn advance(
        &mut self,
        t_end: f64,
        voltage: f64,
        last: bool,
        observe: &mut (impl FnMut(&Segment, f64, f64, bool) + ?Sized),
    ) -> Result<()> {
        let force = self.m.beta * voltage * voltage;
        loop {
            self.resolve(force);
            let seg = Segment::new(self.m, self.st, voltage, force);
            let t0 = self.st.t;
            let horizon = t_end - t0;
            let event = if horizon > 0.0 {
                seg.next_event(self.m, horizon, force)
            } else {
                None
            };
            let (tau, t1) = match event {
                Some((tau, _)) => (tau, t0 + tau),
                None => (horizon.max(0.0), t_end),
            };
            observe(&seg, t0, t1, last && event.is_none());
            let k = seg.at(tau);
            self.st = State {
                t: t1,
                xh: k.xh,
                u: k.u,
                vf: k.vf,
                vh: k.vh,
                ..self.st
            };
            let Some((_, ev)) = event else {
                return Ok(());
            };
            match ev {
                Event::Stop(Foot::Front) => {
                    self.st.vf = 0.0;
                    self.st.front = Contact::Stick;
                }
                Event::Stop(Foot::Hind) => {
                    self.st.vh = 0.0;
                    self.st.hind = Contact::Stick;
                }
                Event::Break(Foot::Front, c) => self.st.front = c,
                Event::Break(Foot::Hind, c) => self.st.hind = c,
            }
            self.events += 1;
            let budget = (t1 * self.frequency + 1.0) * EVENTS_PER_PERIOD as f64;
            if self.events as f64 > budget {
                return Err(Error::Integration {
                    t: t1,
                    reason: format!(
                        "inchworm contacts chatter: more than {EVENTS_PER_PERIOD} stick/slip events per drive period"
                    ),
                });
            }
        }
    }

    /// Breaks loose every stuck foot whose push strictly exceeds its static limit.
    fn resolve(&mut self, force: f64) {
        let m = self.m;
        let pf = push_front(m, &self.st, force);
        let (lf, lh) = (m.mu_static * m.f_front(), m.mu_static * m.f_hind());
        let pick = |p: f64, limit: f64| {
            if p > limit {
                Contact::Forward
            } else if !m.hooked && p < -limit {
                Contact::Backward
            } else {
                Contact::Stick
            }
        };
        if self.st.front == Contact::Stick {
            self.st.front = pick(pf, lf);
        }
        if self.st.hind == Contact::Stick {
            self.st.hind = pick(-pf, lh);
        }
    }
}
