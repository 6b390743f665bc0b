//! The inchworm's drive: a unipolar square wave of voltage, or a schedule of held voltages.

use crate::data::{Commands, Interpolation};
use crate::error::{Error, Result};
use crate::units::Dimension;

/// The unipolar square-wave drive: `voltage` for the first `duty` fraction of each period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// Amplitude (V).
    pub voltage: f64,
    /// Frequency (Hz).
    pub frequency: f64,
    /// Fraction of the period the voltage is on, in (0, 1).
    pub duty: f64,
}

impl Drive {
    /// A checked drive.
    ///
    /// # Errors
    /// [`Error::Invalid`] unless `voltage` is finite and ≥ 0, `frequency` finite and > 0 and
    /// `0 < duty < 1`.
    pub fn new(voltage: f64, frequency: f64, duty: f64) -> Result<Self> {
        let d = Drive {
            voltage,
            frequency,
            duty,
        };
        d.check()?;
        Ok(d)
    }

    pub(super) fn check(&self) -> Result<()> {
        if !(self.voltage.is_finite() && self.voltage >= 0.0) {
            return Err(Error::Invalid(format!(
                "drive voltage must be finite and ≥ 0 V, got {}",
                self.voltage
            )));
        }
        if !(self.frequency.is_finite() && self.frequency > 0.0) {
            return Err(Error::Invalid(format!(
                "drive frequency must be finite and > 0 Hz, got {}",
                self.frequency
            )));
        }
        if !(self.duty > 0.0 && self.duty < 1.0) {
            return Err(Error::Invalid(format!(
                "drive duty must lie in (0, 1), got {}",
                self.duty
            )));
        }
        Ok(())
    }

    /// The period (s).
    pub(super) fn period(&self) -> f64 {
        1.0 / self.frequency
    }
}

/// A voltage schedule: `voltage[i]` (V) holds from `t[i]` until the next row (the last to the
/// end of the run).
#[derive(Debug, Clone, PartialEq)]
pub struct VoltageSchedule {
    /// Row times (s), strictly increasing from 0.
    pub t: Vec<f64>,
    /// The voltage of each row (V).
    pub voltage: Vec<f64>,
}

impl VoltageSchedule {
    /// The schedule of `commands`: one column `v1` (voltage), held between rows. Ramps are
    /// refused: the closed-form events need a constant muscle force between switches, and a
    /// ramp of V makes the force β·V² a quadratic in time.
    ///
    /// # Errors
    /// As [`Commands::require`].
    pub fn new(commands: &Commands) -> Result<Self> {
        let wanted = [("v1".to_string(), Dimension::Voltage)];
        let channels = commands.require(
            "inchworm",
            &wanted,
            &[Interpolation::Hold],
            "its events are solved in closed form for a constant muscle force between \
             switches, and a ramp of V makes the force β·V² vary; write each step as a row",
        )?;
        Ok(VoltageSchedule {
            t: commands.t.clone(),
            voltage: channels[0].values.clone(),
        })
    }

    /// The time of the last row (s).
    pub fn end(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }
}
