//! The steady speed: the mean advance over whole periods after the start-up transient (module
//! docs of [`super`], "Steady speed"), with the periodic shortcut.

use super::engine::Engine;
use super::segment::Segment;
use super::{Drive, Inchworm, State};
use crate::error::Result;

/// Relative tolerance on the period-start state for declaring the motion periodic.
const PERIODIC_TOL: f64 = 1e-12;

impl Inchworm {
    /// Steady forward speed (m/s) under `drive`, without sampling: the mean hind-foot advance
    /// over whole periods after the transient (module docs, "Steady speed").
    ///
    /// # Errors
    /// [`Error::Invalid`] for a non-physical model or drive; [`Error::Integration`] when the
    /// contacts chatter beyond the event budget.
    ///
    /// [`Error::Invalid`]: crate::error::Error::Invalid
    /// [`Error::Integration`]: crate::error::Error::Integration
    pub fn steady_speed(&self, drive: &Drive) -> Result<f64> {
        self.check()?;
        drive.check()?;
        let (skip, end) = window(drive);
        let period = drive.period();
        let mut eng = Engine::new(self, drive.frequency);
        let mut none = |_: &Segment, _: f64, _: f64, _: bool| {};
        let mut prev = eng.st;
        let mut total = 0.0;
        for n in 0..end {
            eng.advance(
                (n as f64 + drive.duty) * period,
                drive.voltage,
                false,
                &mut none,
            )?;
            eng.advance((n + 1) as f64 * period, 0.0, false, &mut none)?;
            let advance = eng.st.xh - prev.xh;
            if n >= skip {
                total += advance;
            }
            if self.same_phase(&prev, &eng.st, drive) {
                // Periodic from here on: every remaining period advances by the same amount.
                let left = end - (n + 1).max(skip);
                total += advance * left as f64;
                break;
            }
            prev = eng.st;
        }
        Ok(total / ((end - skip) as f64 * period))
    }

    /// Whether two period-start states coincide up to a translation (periodic motion).
    fn same_phase(&self, a: &State, b: &State, drive: &Drive) -> bool {
        let vs = self.rest_span * drive.frequency;
        a.front == b.front
            && a.hind == b.hind
            && (a.u - b.u).abs() <= PERIODIC_TOL * self.rest_span
            && (a.vf - b.vf).abs() <= PERIODIC_TOL * vs
            && (a.vh - b.vh).abs() <= PERIODIC_TOL * vs
    }
}

/// The steady-speed window in whole periods: `[skip, end)`.
pub(super) fn window(drive: &Drive) -> (usize, usize) {
    let f = drive.frequency;
    // Clamped to keep a pathological frequency from asking for an unbounded run; the event
    // budget still applies.
    let skip = (f.ceil().min(1e9) as usize).max(5);
    let end = ((10.0 * f).floor().min(1e9) as usize).max(skip + 1);
    (skip, end)
}

#[cfg(test)]
mod tests {
    use super::super::tests::{in_range, model, speed};
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn headline_speed_at_9kv_16hz() {
        let v = speed(&model(), 9.0, 16.0);
        assert!((v - 0.161).abs() < 0.1 * 0.161, "{v}");
    }

    #[test]
    fn peak_frequency_at_9kv_lies_in_16_to_22_hz() {
        let m = model();
        let (f_best, _) = (8..=36)
            .map(|f| (f as f64, speed(&m, 9.0, f as f64)))
            .fold((0.0, 0.0), |b, x| if x.1 > b.1 { x } else { b });
        assert!((16.0..=22.0).contains(&f_best), "{f_best}");
    }

    #[test]
    fn low_frequency_distance_per_cycle_is_constant() {
        let m = model();
        let per_cycle: Vec<f64> = (1..=5)
            .map(|f| speed(&m, 9.0, f as f64) / f as f64)
            .collect();
        for d in &per_cycle {
            assert!((d - 0.0105).abs() < 0.1 * 0.0105, "{per_cycle:?}");
            assert!(
                (d - per_cycle[0]).abs() < 0.01 * per_cycle[0],
                "{per_cycle:?}"
            );
        }
    }

    #[test]
    fn speed_rises_with_voltage_and_7kv_stops_at_high_frequency() {
        let m = model();
        let (v7, v8, v9) = (
            speed(&m, 7.0, 16.0),
            speed(&m, 8.0, 16.0),
            speed(&m, 9.0, 16.0),
        );
        assert!(0.0 < v7 && v7 < v8 && v8 < v9, "{v7} {v8} {v9}");
        for f in [25.0, 30.0, 35.0, 40.0] {
            let v = speed(&m, 7.0, f);
            assert!(v <= 0.003, "7 kV {f} Hz: {v}");
        }
    }

    #[test]
    fn symmetric_friction_gives_no_net_motion() {
        let m = model();
        let sym = Inchworm { hooked: false, ..m };
        for f in [2.0, 5.0, 10.0, 16.0, 30.0] {
            let v = speed(&sym, 9.0, f);
            assert!(v.abs() < 1e-6, "{f} Hz: {v}");
            assert!(speed(&m, 9.0, f) > 0.01);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
        #[test]
        fn any_parameters_in_range_give_a_finite_speed(
            mf in in_range("m_front"), mh in in_range("m_hind"), k in in_range("k"),
            a in in_range("rest_span"), beta in in_range("beta"), fr in in_range("friction"),
            mus in in_range("mu_static"), c in in_range("body_damping"),
            cv in prop_oneof![Just(0.0), in_range("foot_viscous")],
            volt in 0.0..10e3, hz in 1.0..40.0, duty in 0.05..0.95, hooked in any::<bool>(),
        ) {
            let m = Inchworm {
                m_front: mf, m_hind: mh, k, rest_span: a, beta, friction: fr, mu_static: mus,
                body_damping: c, foot_viscous: cv, capacitance: 35e-12, hooked,
            };
            let d = Drive::new(volt, hz, duty).unwrap();
            let v = m.steady_speed(&d).unwrap();
            prop_assert!(v.is_finite());
            if hooked {
                prop_assert!(v >= 0.0);
                // A missed stop would let a hooked foot slide backward inside a segment.
                let run = m.simulate(&d, 1.5, 2e-4).unwrap();
                for x in [&run.x_front, &run.x_hind] {
                    let worst = x.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::min);
                    prop_assert!(worst >= -1e-12, "moved back by {}", worst);
                }
            }
        }
    }
}
