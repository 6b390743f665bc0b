//! The inchworm's drive: a unipolar square wave of voltage.

use crate::error::{Error, Result};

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
