//! The speed-sweep block every locomotion fit builds the same way: one residual per row, the
//! model's mean speed at the row's amplitude and frequency against the measured speed (reported
//! in mm/s), weighted by [`sweep_sigma`]. The inchworm (voltage-driven) and the snake
//! (pressure-driven) differ only in the amplitude that drives them, in how many rows their fit
//! needs and in what a row's drive is, so those are the parameters.

use super::noise::sweep_sigma;
use super::Block;
use crate::data::{Amplitude, Data, Dataset};
use crate::error::{Error, Result};
use crate::experiment::{DataSpec, Experiment};

/// How a robot reads a speed sweep.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SweepDrive {
    /// The robot's name, for messages.
    pub robot: &'static str,
    /// The amplitude that drives it.
    pub amplitude: Amplitude,
    /// The fewest rows its fit takes (the loader already guarantees one).
    pub min_rows: usize,
}

fn name(a: Amplitude) -> &'static str {
    match a {
        Amplitude::Voltage => "voltage",
        Amplitude::Pressure => "pressure",
    }
}

/// The block of speed sweep `ds` (entry `spec` of `exp`) and one drive per row, in file order:
/// `drive(amplitude, frequency)` (SI).
///
/// # Errors
/// [`Error::Config`] when the sweep's amplitude does not drive the robot; [`Error::Csv`] for too
/// few rows; the errors of `drive`; [`Error::Invalid`] when `ds` is not a speed sweep.
pub(crate) fn block<T>(
    exp: &Experiment,
    spec: &DataSpec,
    ds: Dataset,
    how: &SweepDrive,
    drive: impl Fn(f64, f64) -> Result<T>,
) -> Result<(Block, Vec<T>)> {
    let Data::SpeedSweep(sw) = &ds.data else {
        return Err(Error::Invalid(format!(
            "{}: not a speed sweep",
            spec.path.display()
        )));
    };
    if sw.amplitude_kind != how.amplitude {
        return Err(Error::Config {
            path: exp.path.clone(),
            key: format!("data[{}]", spec.index),
            message: format!(
                "{}: the {} is driven by {}; this sweep's amplitude is a {}",
                spec.path.display(),
                how.robot,
                name(how.amplitude),
                name(sw.amplitude_kind)
            ),
        });
    }
    ds.require_rows(how.min_rows, "a speed-sweep fit")?;
    let drives = sw
        .amplitude
        .iter()
        .zip(&sw.frequency)
        .map(|(a, f)| drive(*a, *f))
        .collect::<Result<Vec<_>>>()?;
    let (point_sigma, source) = sweep_sigma(sw, spec.sigma);
    let observed = sw.speed.clone();
    let block = Block {
        spec: spec.clone(),
        dataset: ds,
        point_sigma,
        source,
        unit: ("mm/s", 1e-3),
        observed,
    };
    Ok((block, drives))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Kind;

    /// An experiment of model `model` with one speed sweep whose amplitude column is `column`.
    fn sweep(dir: &std::path::Path, column: &str, rows: &str) -> (Experiment, Dataset) {
        std::fs::write(
            dir.join("s.csv"),
            format!("{column},frequency [Hz],speed [mm/s]\n{rows}"),
        )
        .unwrap();
        std::fs::write(
            dir.join("e.toml"),
            "name = \"t\"\nmodel = \"inchworm\"\n[[data]]\nkind = \"speed-sweep\"\npath = \
             \"s.csv\"\n",
        )
        .unwrap();
        let exp =
            Experiment::read(&dir.join("e.toml"), &crate::robots::registry().catalogue()).unwrap();
        let ds = super::super::load_datasets(&exp, &[Kind::SpeedSweep])
            .unwrap()
            .remove(0);
        (exp, ds)
    }

    const VOLTS: SweepDrive = SweepDrive {
        robot: "inchworm",
        amplitude: Amplitude::Voltage,
        min_rows: 2,
    };

    #[test]
    fn one_drive_and_one_observation_per_row_in_si() {
        let d = tempfile::tempdir().unwrap();
        let (exp, ds) = sweep(d.path(), "voltage [kV]", "1,2,3\n4,5,6\n");
        let (b, drives) = block(&exp, &exp.data[0], ds, &VOLTS, |a, f| Ok((a, f))).unwrap();
        assert_eq!(drives, [(1e3, 2.0), (4e3, 5.0)]);
        assert_eq!(b.observed, [3e-3, 6e-3]);
        assert_eq!(b.point_sigma.len(), 2);
        assert_eq!(b.unit, ("mm/s", 1e-3));
    }

    #[test]
    fn the_wrong_amplitude_and_too_few_rows_are_errors() {
        let d = tempfile::tempdir().unwrap();
        let (exp, ds) = sweep(d.path(), "pressure [kPa]", "1,2,3\n4,5,6\n");
        let e = block(&exp, &exp.data[0], ds, &VOLTS, |a, f| Ok((a, f)))
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("the inchworm is driven by voltage; this sweep's amplitude is a pressure"),
            "{e}"
        );
        let (exp, ds) = sweep(d.path(), "voltage [kV]", "1,2,3\n");
        let e = block(&exp, &exp.data[0], ds, &VOLTS, |a, f| Ok((a, f)))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("needs at least 2 data rows"), "{e}");
    }
}
