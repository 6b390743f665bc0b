//! Where each residual of a least-squares block lies along its data's independent variable, so
//! a report can plot residuals against span, frequency, time or pressure instead of against
//! their index.
//!
//! The order is the one every least-squares objective writes (and the adequacy tests assume,
//! `crate::fit::adequacy::Layout::of`): one residual per row of a pull test, a speed sweep or a
//! free-bending file, in file order; two per CoM-track sample, x then y, samples in time order
//! and trials one after another. It lives beside the data kinds because it depends only on
//! them, not on any robot.

use super::{Data, Dataset};
use crate::units::parse_unit;

/// One run of residuals that belong together: a trial's x (or y) along time, or a sweep's
/// points at one amplitude.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    /// The trial it belongs to (`""` when the file has no `trial` column): a panel of its own
    /// for CoM tracks, whose x and y share it.
    pub trial: String,
    /// What tells it from the other sequences of its trial: `x` or `y` of a track, the
    /// amplitude of a sweep (`8 kV`), the trial of a pull test; `""` when it is the only one.
    pub label: String,
    /// Indices of its residuals within the block, in order of the independent variable.
    pub residuals: Vec<usize>,
}

/// The independent variable of a block's residuals and how they group into sequences.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualLayout {
    /// The variable's name as a figure labels it (`span`, `frequency`, `time`, `pressure`).
    pub variable: &'static str,
    /// The unit the file writes it in (its SI unit when the header gives none).
    pub unit: String,
    /// The abscissa of each residual, in `unit`.
    pub x: Vec<f64>,
    /// The sequences, in order of first appearance.
    pub sequences: Vec<Sequence>,
    /// Whether consecutive residuals of a sequence are a time series (CoM tracks), for which
    /// their autocorrelation means something.
    pub time_series: bool,
}

impl Dataset {
    /// The layout of a least-squares block of this dataset with `n` residuals (module doc), or
    /// `None` when `n` is not one residual per observation (a Fréchet objective's one distance
    /// per trial, or a fit that leaves rows out).
    pub fn residual_layout(&self, n: usize) -> Option<ResidualLayout> {
        let (column, variable) = match &self.data {
            Data::ComTrack(_) => ("t", "time"),
            Data::ForceSpan(_) => ("span", "span"),
            Data::FreeBending(_) => ("pressure", "pressure"),
            Data::SpeedSweep(_) => ("frequency", "frequency"),
        };
        let (unit, back) = self.file_unit(column);
        let mut layout = ResidualLayout {
            variable,
            unit,
            x: Vec::new(),
            sequences: Vec::new(),
            time_series: false,
        };
        match &self.data {
            Data::ComTrack(ct) => {
                layout.time_series = true;
                for tr in &ct.trials {
                    let start = layout.x.len();
                    let t0 = tr.t.first().copied().unwrap_or(0.0);
                    // The objectives compare times from each trial's start.
                    layout
                        .x
                        .extend(tr.t.iter().flat_map(|t| [back(t - t0), back(t - t0)]));
                    for (c, name) in ["x", "y"].into_iter().enumerate() {
                        layout.sequences.push(Sequence {
                            trial: tr.label.clone(),
                            label: name.into(),
                            residuals: (0..tr.t.len()).map(|i| start + 2 * i + c).collect(),
                        });
                    }
                }
            }
            Data::ForceSpan(fs) => {
                layout.x = fs.span.iter().map(|v| back(*v)).collect();
                layout.sequences = group(&fs.trial, trial_label);
            }
            Data::FreeBending(fb) => {
                layout.x = fb.pressure.iter().map(|v| back(*v)).collect();
                layout.sequences = group(&fb.trial, trial_label);
            }
            Data::SpeedSweep(sw) => {
                layout.x = sw.frequency.iter().map(|v| back(*v)).collect();
                let name = match sw.amplitude_kind {
                    super::Amplitude::Voltage => "voltage",
                    super::Amplitude::Pressure => "pressure",
                };
                let (unit, to) = self.file_unit(name);
                let labels: Vec<String> = sw
                    .amplitude
                    .iter()
                    .map(|a| format!("{} {unit}", short(to(*a))))
                    .collect();
                layout.sequences = group(&labels, |l| l.to_string());
            }
        }
        let x = &layout.x;
        for s in &mut layout.sequences {
            s.residuals.sort_by(|a, b| x[*a].total_cmp(&x[*b]));
        }
        (layout.x.len() == n).then_some(layout)
    }

    /// The unit the file writes column `name` in and the conversion from SI to it (SI itself
    /// when the column has no unit sorofit knows).
    fn file_unit(&self, name: &str) -> (String, Box<dyn Fn(f64) -> f64>) {
        let col = self.columns.iter().find(|c| c.name == name);
        match col.and_then(|c| parse_unit(&c.unit)) {
            Some(u) => (u.symbol.to_string(), Box::new(move |v| u.from_si(v))),
            None => (
                col.map_or("", |c| c.si_unit).to_string(),
                Box::new(|v: f64| v),
            ),
        }
    }
}

/// One sequence per distinct label (in order of first appearance) over rows labelled `labels`;
/// the sequence's label is `name(label)`, its trial empty (these kinds share one panel).
fn group(labels: &[String], name: impl Fn(&str) -> String) -> Vec<Sequence> {
    let mut out: Vec<Sequence> = Vec::new();
    for (i, l) in labels.iter().enumerate() {
        let label = name(l);
        match out.iter_mut().find(|s| s.label == label) {
            Some(s) => s.residuals.push(i),
            None => out.push(Sequence {
                trial: String::new(),
                label,
                residuals: vec![i],
            }),
        }
    }
    out
}

/// `trial L`, or `""` for the one trial of a file without a `trial` column.
fn trial_label(l: &str) -> String {
    if l.is_empty() {
        String::new()
    } else {
        format!("trial {l}")
    }
}

/// `v` with at most three decimals and no trailing zeros (`8`, `4.5`, `0.167`).
fn short(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use crate::data::{load_bytes, Kind, LoadOptions};
    use std::path::Path;

    fn load(text: &str, kind: Kind) -> crate::data::Dataset {
        load_bytes(
            Path::new("t.csv"),
            text.as_bytes(),
            kind,
            &LoadOptions::default(),
        )
        .unwrap()
    }

    #[test]
    fn a_track_gives_x_then_y_per_sample_along_time_from_its_start() {
        let ds = load(
            "trial,t [ms],x [mm],y [mm]\na,100,0,0\na,200,1,0\nb,0,0,0\nb,50,0,1\nb,100,0,2\n",
            Kind::ComTrack,
        );
        let l = ds.residual_layout(10).unwrap();
        assert_eq!((l.variable, l.unit.as_str()), ("time", "ms"));
        assert_eq!(
            l.x,
            [0.0, 0.0, 100.0, 100.0, 0.0, 0.0, 50.0, 50.0, 100.0, 100.0]
        );
        assert_eq!(l.sequences.len(), 4);
        assert_eq!(l.sequences[1].trial, "a");
        assert_eq!(l.sequences[1].label, "y");
        assert_eq!(l.sequences[1].residuals, [1, 3]);
        assert_eq!(l.sequences[2].residuals, [4, 6, 8]);
        assert!(l.time_series);
        // One distance per trial (a Fréchet objective) is not one residual per observation.
        assert!(ds.residual_layout(2).is_none());
    }

    #[test]
    fn a_sweep_groups_by_amplitude_in_the_files_units_sorted_by_frequency() {
        let ds = load(
            "voltage [kV],frequency [Hz],speed [mm/s]\n8,20,1\n8,10,2\n9,10,3\n",
            Kind::SpeedSweep,
        );
        let l = ds.residual_layout(3).unwrap();
        assert_eq!((l.variable, l.unit.as_str()), ("frequency", "Hz"));
        assert_eq!(l.x, [20.0, 10.0, 10.0]);
        let labels: Vec<&str> = l.sequences.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(labels, ["8 kV", "9 kV"]);
        assert_eq!(l.sequences[0].residuals, [1, 0]);
        assert!(!l.time_series);
    }

    #[test]
    fn a_pull_test_is_along_span_in_mm() {
        let ds = load("span [mm],force [mN]\n33,1\n34,2\n", Kind::ForceSpan);
        let l = ds.residual_layout(2).unwrap();
        assert_eq!((l.variable, l.unit.as_str()), ("span", "mm"));
        assert!((l.x[1] - 34.0).abs() < 1e-12);
        assert_eq!(l.sequences[0].label, "");
    }
}
