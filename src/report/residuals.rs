//! The misfit figures of every fit report, drawn so that they cannot mislead.
//!
//! - **Least squares**: the normalised residuals `(model − data)/σ` against each block's
//!   physical independent variable (span, frequency, time, pressure, in the file's unit; from
//!   [`crate::data::Dataset::residual_layout`]), one small panel per dataset (per trial for CoM
//!   tracks, with x and y as two lines), over shaded ±1σ and ±2σ bands, all panels on one y
//!   scale so they compare at a glance (`residuals.svg`); a normal QQ plot of all of them
//!   (`residuals_qq.svg`); and for CoM tracks the residuals' autocorrelation against lag with
//!   the white-noise band ±1.96/√N, as MATLAB's `resid()` draws it (`residuals_acf.svg`).
//!   Against the data index, as before, a reader cannot see a trend in frequency or a drift in
//!   time, and repeating colours per file could not be told apart.
//! - **Fréchet fits** have one distance per track and no likelihood, so normalised residuals
//!   and their RMS would be numbers without a meaning: each track's distance is drawn against
//!   its noise floor instead (`frechet.svg`), and the page's goodness names that measure.
//!
//! Dense sequences are decimated so that every SVG stays far below 200 KB: a sequence of more
//! than [`DENSE`] residuals is drawn as the min–max envelope and mean of [`BINS`] bins of equal
//! count, and the QQ plot keeps every point in its tails but only every k-th in between. Each
//! figure's caption says what it decimated.

use std::path::Path;

use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use statrs::distribution::{ContinuousCDF, Normal as StdNormal};

use super::basic::{chart, series, write_svg};
use super::{chart_svg, panel_grid, text_width, Axis, Chart, SeriesKind, Shape};
use crate::data::Data;
use crate::error::Result;
use crate::fit::Block;
use crate::metrics::{normalised_frechet, Normalise};

/// A sequence with more residuals than this is drawn binned.
pub const DENSE: usize = 400;
/// The bins of a binned sequence.
pub const BINS: usize = 200;
/// The QQ plot draws at most this many points.
const QQ_POINTS: usize = 400;
/// Points kept at each end of the QQ plot, where departures from normality show.
const QQ_TAIL: usize = 25;
/// Lags of the autocorrelation, at most (and at most a quarter of the shortest sequence).
const MAX_LAG: usize = 60;
/// Noise realisations per track for a Fréchet noise floor computed here.
const FLOOR_REALISATIONS: usize = 20;
/// Seed of those realisations (fixed, so reports do not change between runs).
const FLOOR_SEED: u64 = 11;
/// Size of one residual panel (pixels), widened for long titles.
const PANEL_W: u32 = 540;
const PANEL_H: u32 = 330;

/// One run of residuals in a panel: a track's x or y, a sweep's amplitude, a pull test's trial.
#[derive(Debug, Clone, PartialEq)]
struct Run {
    /// Legend text (`""` when the panel has only this run).
    label: String,
    /// Abscissae in the panel's unit, ascending.
    x: Vec<f64>,
    /// Normalised residuals.
    r: Vec<f64>,
}

/// One panel: a dataset, or one trial of a CoM track.
#[derive(Debug, Clone, PartialEq)]
struct Panel {
    /// The file name (not its path), with the trial when the file has several.
    name: String,
    /// Axis label with unit, e.g. `time [s]`.
    x_label: String,
    /// Abscissa unit, for the autocorrelation's lag.
    x_unit: String,
    runs: Vec<Run>,
    /// Consecutive residuals of a run are a time series.
    time_series: bool,
}

/// One track of a Fréchet fit: its distance at the fit and its noise floor, in % of the
/// track's bounding-box diagonal.
#[derive(Debug, Clone, PartialEq)]
pub struct FrechetTrack {
    /// The file (its path is shown by name), with the trial when the file has several.
    pub name: String,
    /// Normalised Fréchet distance at the fit (%).
    pub distance: f64,
    /// The distance noise alone gives (%): its mean over realisations.
    pub floor: f64,
    /// The floor's standard deviation over the realisations (%), when known.
    pub floor_sd: Option<f64>,
}

/// What a fit report shows of its misfit: residual panels for least-squares data, Fréchet
/// distances against their floors for tracks fitted by path shape.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Residuals {
    panels: Vec<Panel>,
    frechet: Vec<FrechetTrack>,
    /// How the Fréchet floors were obtained, for the caption.
    floor_how: String,
    /// Datasets whose residuals could not be placed along their variable.
    unplaced: Vec<String>,
}

/// The file name of `path` as written in an experiment.
fn file_name(path: &str) -> String {
    Path::new(path)
        .file_name()
        .map_or_else(|| path.to_string(), |n| n.to_string_lossy().into_owned())
}

impl Residuals {
    /// The residual figures of least-squares `blocks` with predictions `pred` (SI, per block)
    /// and block noise scales `block_sigma`: `(model − data)/(point σ × block scale)` placed
    /// along each dataset's independent variable. A CoM-track block with one residual per trial
    /// is compared by Fréchet distance (its residuals are the distances, whose target is 0):
    /// its tracks go to the Fréchet figure, each with a noise floor computed here from the
    /// measured track (see [`frechet_floor`]).
    pub fn of_blocks(blocks: &[Block], pred: &[Vec<f64>], block_sigma: &[f64]) -> Residuals {
        let mut out = Residuals::default();
        for (bi, (b, pr)) in blocks.iter().zip(pred).enumerate() {
            let scale = block_sigma.get(bi).copied().unwrap_or(1.0);
            let r: Vec<f64> = pr
                .iter()
                .zip(&b.observed)
                .zip(&b.point_sigma)
                .map(|((p, o), s)| (p - o) / (s * scale))
                .collect();
            let name = file_name(&b.spec.path_as_written);
            if let Data::ComTrack(ct) = &b.dataset.data {
                if r.len() == ct.trials.len() && b.observed.iter().all(|o| *o == 0.0) {
                    for (tr, d) in ct.trials.iter().zip(pr) {
                        let floor = frechet_floor(&tr.x, &tr.y);
                        let to_unit = |v: f64| v / b.unit.1;
                        out.frechet.push(FrechetTrack {
                            name: with_trial(&name, &tr.label, ct.trials.len()),
                            distance: to_unit(*d),
                            floor: floor.map_or(f64::NAN, |f| to_unit(f.0)),
                            floor_sd: floor.map(|f| to_unit(f.1)),
                        });
                    }
                    out.floor_how = format!(
                        "noise floor: the Fréchet distance between each measured track and itself \
                         plus fresh Gaussian noise of its tracker σ (estimated as \
                         1.4826·median|Δ²| / √6 over x and y), mean over {FLOOR_REALISATIONS} \
                         realisations"
                    );
                    continue;
                }
            }
            let Some(layout) = b.dataset.residual_layout(r.len()) else {
                out.unplaced.push(name);
                continue;
            };
            let x_label = format!("{} [{}]", layout.variable, layout.unit);
            let mut trials: Vec<&str> = Vec::new();
            for s in &layout.sequences {
                if !trials.contains(&s.trial.as_str()) {
                    trials.push(&s.trial);
                }
            }
            for t in &trials {
                let runs: Vec<Run> = layout
                    .sequences
                    .iter()
                    .filter(|s| s.trial == *t)
                    .map(|s| Run {
                        label: s.label.clone(),
                        x: s.residuals.iter().map(|&i| layout.x[i]).collect(),
                        r: s.residuals.iter().map(|&i| r[i]).collect(),
                    })
                    .collect();
                out.panels.push(Panel {
                    name: with_trial(&name, t, trials.len()),
                    x_label: x_label.clone(),
                    x_unit: layout.unit.clone(),
                    runs,
                    time_series: layout.time_series,
                });
            }
        }
        out
    }

    /// The residual figures of a fit whose σ is estimated from its own residuals: `sets` are
    /// each dataset's `(path as written, abscissae, raw residuals)`, along `x_label` (with its
    /// unit), normalised by σ̂ = √(Σr² / `dof`) pooled over all sets (the free-bending cubic).
    pub fn estimated(sets: Vec<(String, Vec<f64>, Vec<f64>)>, x_label: &str, dof: f64) -> Self {
        let ss: f64 = sets.iter().flat_map(|s| &s.2).map(|r| r * r).sum();
        let sigma = (ss / dof).sqrt();
        let panels = sets
            .into_iter()
            .map(|(path, x, raw)| {
                let mut idx: Vec<usize> = (0..x.len().min(raw.len())).collect();
                idx.sort_by(|a, b| x[*a].total_cmp(&x[*b]));
                Panel {
                    name: file_name(&path),
                    x_label: x_label.to_string(),
                    x_unit: String::new(),
                    runs: vec![Run {
                        label: String::new(),
                        x: idx.iter().map(|&i| x[i]).collect(),
                        r: idx.iter().map(|&i| raw[i] / sigma).collect(),
                    }],
                    time_series: false,
                }
            })
            .collect();
        Residuals {
            panels,
            ..Residuals::default()
        }
    }

    /// The Fréchet figure of a fit by path shape: `tracks` with their floors as the fit
    /// computed them (`floor_how` says how, for the caption).
    pub fn frechet(tracks: Vec<FrechetTrack>, floor_how: &str) -> Self {
        let named = tracks.into_iter().map(|t| FrechetTrack {
            name: file_name(&t.name),
            ..t
        });
        Residuals {
            frechet: named.collect(),
            floor_how: floor_how.to_string(),
            ..Residuals::default()
        }
    }

    /// Every normalised residual of the panels.
    fn all(&self) -> impl Iterator<Item = f64> + '_ {
        self.panels
            .iter()
            .flat_map(|p| &p.runs)
            .flat_map(|r| r.r.iter().copied())
            .filter(|v| v.is_finite())
    }

    /// The number of tracks when the fit has nothing but Fréchet distances.
    pub fn tracks_only(&self) -> Option<usize> {
        (self.panels.is_empty() && !self.frechet.is_empty()).then_some(self.frechet.len())
    }

    /// The goodness measure that fits the objective, with its name: the RMS normalised residual
    /// `rmse` of a least-squares fit; for a Fréchet fit the tracks' mean distance against their
    /// mean floor (and the other data's RMS normalised residual when there are any).
    pub fn goodness(&self, rmse: f64) -> String {
        if self.frechet.is_empty() {
            return format!("RMS normalised residual {rmse:.3}");
        }
        let k = self.frechet.len() as f64;
        let d = self.frechet.iter().map(|t| t.distance).sum::<f64>() / k;
        let f = self.frechet.iter().map(|t| t.floor).sum::<f64>() / k;
        let mut s = format!(
            "Fréchet distance {d:.2} % vs noise floor {f:.2} % (of the diagonal, mean of {} \
             track{})",
            self.frechet.len(),
            if self.frechet.len() == 1 { "" } else { "s" }
        );
        let (n, ss) = self
            .all()
            .fold((0usize, 0.0), |(n, s), r| (n + 1, s + r * r));
        if n > 0 {
            s.push_str(&format!(
                "; other {n} data RMS normalised residual {:.3}",
                (ss / n as f64).sqrt()
            ));
        }
        s
    }

    /// Writes the figures into `dir` and lists them in `figures`: `residuals.svg`,
    /// `residuals_qq.svg` and (for CoM tracks) `residuals_acf.svg` when there are residual
    /// panels; `frechet.svg` when there are Fréchet tracks.
    ///
    /// # Errors
    /// Chart errors; [`crate::Error::Io`].
    pub fn write(&self, dir: &Path, figures: &mut Vec<String>) -> Result<()> {
        for (name, svg) in self.svgs()? {
            write_svg(dir, &name, &svg, figures)?;
        }
        Ok(())
    }

    /// The figures' file names and documents.
    fn svgs(&self) -> Result<Vec<(String, String)>> {
        let mut out = Vec::new();
        if !self.panels.is_empty() {
            out.push(("residuals.svg".into(), self.panels_svg()?));
            out.push((
                "residuals_qq.svg".into(),
                chart_svg(&self.qq_chart(), 760, 480)?,
            ));
            if let Some(c) = self.acf_chart() {
                out.push(("residuals_acf.svg".into(), chart_svg(&c, 760, 480)?));
            }
        }
        if !self.frechet.is_empty() {
            // Taller than the other charts: one legend entry per track.
            out.push((
                "frechet.svg".into(),
                chart_svg(&self.frechet_chart(), 760, 600)?,
            ));
        }
        Ok(out)
    }

    /// The residual panels tiled two to a row, on one shared y scale.
    fn panels_svg(&self) -> Result<String> {
        let top = self.all().fold(0.0f64, |m, r| m.max(r.abs()));
        let lim = 1.08 * top.max(2.5);
        let titles: Vec<String> = self.panels.iter().map(panel_title).collect();
        let widest = titles
            .iter()
            .map(|t| text_width(t, 16.0))
            .fold(0.0, f64::max);
        let w = PANEL_W.max((widest + 60.0).min(900.0).ceil() as u32);
        let mut svgs = Vec::new();
        for (p, title) in self.panels.iter().zip(&titles) {
            let mut c = chart(title, &p.x_label, "(model − data) / σ");
            c.y_range = Some((-lim, lim));
            c.series.push(series("", 7, span(-2.0, 2.0)));
            c.series
                .push(series("±1σ (dark) and ±2σ bands", 7, span(-1.0, 1.0)));
            let many = p.runs.len() > 1;
            for (k, run) in p.runs.iter().enumerate() {
                let rms = rms(&run.r);
                let label = match (many, run.label.is_empty()) {
                    (true, _) | (false, false) => format!("{} (RMS {rms:.2})", run.label),
                    (false, true) => String::new(),
                };
                c.series.extend(run_series(run, label, k, p.time_series));
            }
            if let Some(note) = binned_note(p) {
                c.note = Some(note);
            }
            svgs.push(chart_svg(&c, w, PANEL_H)?);
        }
        let cols = if svgs.len() == 1 { 1 } else { 2 };
        panel_grid(&svgs, cols, w, PANEL_H)
    }

    /// The normal QQ plot of every normalised residual.
    fn qq_chart(&self) -> Chart {
        let mut r: Vec<f64> = self.all().collect();
        r.sort_by(f64::total_cmp);
        let n = r.len();
        let q = normal_quantiles(n);
        let keep = qq_subset(n);
        let mut c = chart(
            &format!("Normal QQ plot of the normalised residuals (n = {n})"),
            "standard normal quantile",
            "sample quantile (model − data) / σ",
        );
        let ends = q.first().copied().unwrap_or(-1.0).min(-2.0)
            ..=q.last().copied().unwrap_or(1.0).max(2.0);
        c.series.push(series(
            "y = x (normal noise of the assumed σ)",
            7,
            SeriesKind::Line {
                x: vec![*ends.start(), *ends.end()],
                y: vec![*ends.start(), *ends.end()],
                dashed: true,
            },
        ));
        c.series.push(series(
            "residuals",
            0,
            SeriesKind::Points {
                x: keep.iter().map(|&i| q[i]).collect(),
                y: keep.iter().map(|&i| r[i]).collect(),
                yerr: None,
            },
        ));
        let beyond = r.iter().filter(|v| v.abs() > 2.0).count();
        let mut note = format!(
            "Theoretical quantiles at (i − 0.5)/n. {beyond} of {n} residuals ({:.1} %) lie beyond \
             ±2σ; normal noise of the assumed σ puts 4.6 % there.",
            100.0 * beyond as f64 / n.max(1) as f64
        );
        if keep.len() < n {
            note.push_str(&format!(
                " Drawn: {} of the {n} points (all {QQ_TAIL} at each end, evenly spaced ranks \
                 between).",
                keep.len()
            ));
        }
        c.note = Some(note);
        c
    }

    /// The autocorrelation of the CoM tracks' residuals, pooled over trials per coordinate;
    /// `None` without tracks.
    fn acf_chart(&self) -> Option<Chart> {
        let tracks: Vec<&Panel> = self.panels.iter().filter(|p| p.time_series).collect();
        let first = tracks.first()?;
        let shortest = tracks
            .iter()
            .flat_map(|p| &p.runs)
            .map(|r| r.r.len())
            .min()?;
        let lags = MAX_LAG.min(shortest / 4);
        if lags == 0 {
            return None;
        }
        let mut steps: Vec<f64> = tracks
            .iter()
            .flat_map(|p| &p.runs)
            .flat_map(|r| r.x.windows(2).map(|w| w[1] - w[0]))
            .collect();
        steps.sort_by(f64::total_cmp);
        let dt = steps.get(steps.len() / 2).copied().unwrap_or(1.0);
        let mut c = chart(
            "Autocorrelation of the CoM tracks' normalised residuals",
            &format!("lag [{}]", first.x_unit),
            "autocorrelation",
        );
        let mut labels: Vec<&str> = Vec::new();
        for r in tracks.iter().flat_map(|p| &p.runs) {
            if !labels.contains(&r.label.as_str()) {
                labels.push(&r.label);
            }
        }
        let mut band = 0.0;
        let mut outside = Vec::new();
        for (k, label) in labels.iter().enumerate() {
            let runs: Vec<&[f64]> = tracks
                .iter()
                .flat_map(|p| &p.runs)
                .filter(|r| r.label == *label)
                .map(|r| r.r.as_slice())
                .collect();
            let n: usize = runs.iter().map(|r| r.len()).sum();
            band = 1.96 / (n as f64).sqrt();
            let acf = pooled_acf(&runs, lags);
            let x: Vec<f64> = (0..=lags).map(|l| l as f64 * dt).collect();
            outside.push((
                label.to_string(),
                acf.iter().skip(1).filter(|a| a.abs() > band).count(),
                acf.get(1).copied().unwrap_or(f64::NAN),
            ));
            c.series.push(series(
                format!("{label} (N = {n})"),
                k,
                SeriesKind::Line {
                    x: x.clone(),
                    y: acf.clone(),
                    dashed: false,
                },
            ));
            c.series.push(series(
                "",
                k,
                SeriesKind::Symbols {
                    x,
                    y: acf,
                    shape: [Shape::Disc, Shape::Square][k % 2],
                },
            ));
        }
        c.series.insert(
            0,
            series(
                format!("±1.96/√N = ±{band:.3}: white noise, 95 %"),
                7,
                span(-band, band),
            ),
        );
        let counts: Vec<String> = outside
            .iter()
            .map(|(l, k, r1)| {
                format!(
                    "{l}: lag-1 autocorrelation {}, {k} of {lags} lags outside",
                    two(*r1)
                )
            })
            .collect();
        c.note = Some(format!(
            "Pooled over {} trial{} per coordinate (each demeaned); lag step {} {} (the median \
             sampling step). {}.",
            tracks.len(),
            if tracks.len() == 1 { "" } else { "s" },
            (dt * 1e4).round() / 1e4,
            first.x_unit,
            counts.join("; ")
        ));
        Some(c)
    }

    /// Each track's Fréchet distance against its noise floor: one marker per track (with the
    /// floor's ±2 sd as a horizontal bar when known) and the line where the two are equal.
    fn frechet_chart(&self) -> Chart {
        let mut c = chart(
            "Fréchet distance of each track at the fit, against its noise floor",
            "noise floor [% of diagonal]",
            "Fréchet distance [% of diagonal]",
        );
        let top = self
            .frechet
            .iter()
            .flat_map(|t| [t.distance, t.floor + 2.0 * t.floor_sd.unwrap_or(0.0)])
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let top = 1.1 * top.max(1e-9);
        (c.x_range, c.y_range) = (Some((0.0, top)), Some((0.0, top)));
        c.series.push(series(
            "distance = floor (as close as noise alone)",
            7,
            SeriesKind::Line {
                x: vec![0.0, top],
                y: vec![0.0, top],
                dashed: true,
            },
        ));
        for (i, t) in self.frechet.iter().enumerate() {
            if let Some(sd) = t.floor_sd {
                let (lo, hi) = (t.floor - 2.0 * sd, t.floor + 2.0 * sd);
                c.series.push(series(
                    "",
                    colour(i),
                    SeriesKind::Segments {
                        pairs: vec![((lo, t.distance), (hi, t.distance))],
                    },
                ));
            }
            c.series.push(series(
                t.name.clone(),
                colour(i),
                SeriesKind::Symbols {
                    x: vec![t.floor],
                    y: vec![t.distance],
                    // The larger shapes first: a disc would hide under the dashed line.
                    shape: SHAPES[(i + 1) % SHAPES.len()],
                },
            ));
        }
        let with_sd = self.frechet.iter().any(|t| t.floor_sd.is_some());
        let above = self
            .frechet
            .iter()
            .filter(|t| t.distance > t.floor + 2.0 * t.floor_sd.unwrap_or(0.0))
            .count();
        let list: Vec<String> = self
            .frechet
            .iter()
            .map(|t| format!("{} {:.2}", t.name, t.distance / t.floor))
            .collect();
        c.note = Some(format!(
            "Distances and floors in % of each measured track's bounding-box diagonal. {}{}. \
             {above} of {} tracks lie above {}. Distance / floor: {}.",
            capitalise(&self.floor_how),
            if with_sd {
                " (bars: floor ± 2 sd)"
            } else {
                ""
            },
            self.frechet.len(),
            if with_sd {
                "floor + 2 sd"
            } else {
                "their floor"
            },
            list.join("; ")
        ));
        c
    }
}

/// `name`, with `trial` when the file has several trials.
fn with_trial(name: &str, trial: &str, trials: usize) -> String {
    if trials > 1 && !trial.is_empty() {
        format!("{name}, trial {trial}")
    } else {
        name.to_string()
    }
}

/// `v` to two decimals, without a minus sign on zero.
fn two(v: f64) -> String {
    let s = format!("{v:.2}");
    if s == "-0.00" {
        "0.00".into()
    } else {
        s
    }
}

/// `s` with its first letter upper case.
fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map_or(String::new(), |f| f.to_uppercase().chain(c).collect())
}

/// A panel's title: its name, residual count and RMS normalised residual.
fn panel_title(p: &Panel) -> String {
    let r: Vec<f64> = p.runs.iter().flat_map(|r| r.r.iter().copied()).collect();
    format!("{}: n = {}, RMS {:.2}", p.name, r.len(), rms(&r))
}

/// The root mean square of the finite values of `r` (NaN when there are none).
fn rms(r: &[f64]) -> f64 {
    let (n, s) = r
        .iter()
        .filter(|v| v.is_finite())
        .fold((0usize, 0.0), |(n, s), v| (n + 1, s + v * v));
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

/// A horizontal strip `from ≤ y ≤ to` across the plot.
fn span(from: f64, to: f64) -> SeriesKind {
    SeriesKind::Span {
        axis: Axis::Y,
        from,
        to,
    }
}

/// The palette colour of the `k`-th run or track: Okabe–Ito without its yellow, which a
/// single small marker on white does not show.
fn colour(k: usize) -> usize {
    [0, 1, 2, 3, 4, 5, 7][k % 7]
}

/// The marker shapes of a panel's runs, so that they differ by more than colour.
const SHAPES: [Shape; 6] = [
    Shape::Disc,
    Shape::Square,
    Shape::Triangle,
    Shape::Diamond,
    Shape::Ring,
    Shape::Cross,
];

/// The series of the `k`-th run of a panel ([`colour`]): a line for a time series, markers otherwise,
/// or, for more than [`DENSE`] residuals, the min–max envelope and mean of [`BINS`] bins.
fn run_series(run: &Run, label: String, k: usize, time_series: bool) -> Vec<super::Series> {
    let c = colour(k);
    if run.r.len() > DENSE {
        let b = bins(&run.x, &run.r, BINS);
        return vec![
            series(
                format!("{label} min–max per bin").trim().to_string(),
                c,
                SeriesKind::Band {
                    x: b.iter().map(|b| b.0).collect(),
                    lo: b.iter().map(|b| b.1).collect(),
                    hi: b.iter().map(|b| b.2).collect(),
                },
            ),
            series(
                "",
                c,
                SeriesKind::Line {
                    x: b.iter().map(|b| b.0).collect(),
                    y: b.iter().map(|b| b.3).collect(),
                    dashed: false,
                },
            ),
        ];
    }
    let kind = if time_series {
        SeriesKind::Line {
            x: run.x.clone(),
            y: run.r.clone(),
            dashed: false,
        }
    } else {
        SeriesKind::Symbols {
            x: run.x.clone(),
            y: run.r.clone(),
            shape: SHAPES[k % SHAPES.len()],
        }
    };
    vec![series(label, c, kind)]
}

/// The caption of a panel with binned runs, `None` when nothing was binned.
fn binned_note(p: &Panel) -> Option<String> {
    let n: Vec<usize> = p
        .runs
        .iter()
        .map(|r| r.r.len())
        .filter(|n| *n > DENSE)
        .collect();
    let most = *n.iter().max()?;
    Some(format!(
        "Decimated: runs of more than {DENSE} residuals (up to {most}) drawn as the min–max \
         envelope and mean of {BINS} bins of about {} each.",
        most.div_ceil(BINS)
    ))
}

/// `(mean x, min r, max r, mean r)` of `bins` consecutive bins of near-equal count over
/// `(x, r)` (sorted by x).
fn bins(x: &[f64], r: &[f64], bins: usize) -> Vec<(f64, f64, f64, f64)> {
    let n = x.len().min(r.len());
    let bins = bins.clamp(1, n.max(1));
    (0..bins)
        .filter_map(|b| {
            let (lo, hi) = (b * n / bins, (b + 1) * n / bins);
            let (xs, rs) = (x.get(lo..hi)?, r.get(lo..hi)?);
            if xs.is_empty() {
                return None;
            }
            let m = xs.len() as f64;
            Some((
                xs.iter().sum::<f64>() / m,
                rs.iter().copied().fold(f64::INFINITY, f64::min),
                rs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                rs.iter().sum::<f64>() / m,
            ))
        })
        .collect()
}

/// Standard normal quantiles at the plotting positions (i − 0.5)/n, i = 1..n.
fn normal_quantiles(n: usize) -> Vec<f64> {
    let Ok(z) = StdNormal::new(0.0, 1.0) else {
        return vec![f64::NAN; n];
    };
    (1..=n)
        .map(|i| z.inverse_cdf((i as f64 - 0.5) / n as f64))
        .collect()
}

/// The ranks a QQ plot of `n` points draws: all of them up to [`QQ_POINTS`], else the
/// [`QQ_TAIL`] at each end and evenly spaced ranks between.
fn qq_subset(n: usize) -> Vec<usize> {
    if n <= QQ_POINTS {
        return (0..n).collect();
    }
    let inner = QQ_POINTS - 2 * QQ_TAIL;
    let (a, b) = (QQ_TAIL, n - QQ_TAIL);
    let mut keep: Vec<usize> = (0..a).collect();
    keep.extend((0..inner).map(|j| a + j * (b - a) / inner));
    keep.extend(b..n);
    keep.dedup();
    keep
}

/// The autocorrelation at lags 0..=`lags` pooled over `runs`, each demeaned: Σ eₜeₜ₊ₖ over
/// all runs divided by Σ eₜ² over all runs (1 at lag 0).
fn pooled_acf(runs: &[&[f64]], lags: usize) -> Vec<f64> {
    let centred: Vec<Vec<f64>> = runs
        .iter()
        .map(|r| {
            let m = r.iter().sum::<f64>() / r.len().max(1) as f64;
            r.iter().map(|v| v - m).collect()
        })
        .collect();
    let lag = |k: usize| -> f64 {
        centred
            .iter()
            .map(|e| {
                e.iter()
                    .zip(e.iter().skip(k))
                    .map(|(a, b)| a * b)
                    .sum::<f64>()
            })
            .sum()
    };
    let c0 = lag(0);
    (0..=lags)
        .map(|k| if c0 > 0.0 { lag(k) / c0 } else { f64::NAN })
        .collect()
}

/// The noise floor of a measured track `(x, y)` for its normalised Fréchet distance (a
/// fraction of its bounding-box diagonal): mean and standard deviation, over
/// [`FLOOR_REALISATIONS`] seeded realisations, of the distance between the track and itself
/// plus fresh Gaussian noise of its tracker σ ([`crate::metrics::noise_sigma`]). It needs no model: the
/// distance a perfect model would leave is that of one realisation of the noise. `None` when σ
/// cannot be estimated.
pub fn frechet_floor(x: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let sigma = Some(crate::metrics::noise_sigma(x, y)).filter(|s| s.is_finite() && *s > 0.0)?;
    let normal = Normal::new(0.0, sigma).ok()?;
    let mut rng = StdRng::seed_from_u64(FLOOR_SEED);
    let measured: Vec<[f64; 2]> = x.iter().zip(y).map(|(a, b)| [*a, *b]).collect();
    let d: Vec<f64> = (0..FLOOR_REALISATIONS)
        .filter_map(|_| {
            let noisy: Vec<[f64; 2]> = measured
                .iter()
                .map(|p| {
                    [
                        p[0] + normal.sample(&mut rng),
                        p[1] + normal.sample(&mut rng),
                    ]
                })
                .collect();
            normalised_frechet(&noisy, &measured, Normalise::Diagonal, None).ok()
        })
        .collect();
    let n = d.len() as f64;
    if d.len() < 2 {
        return None;
    }
    let mean = d.iter().sum::<f64>() / n;
    let sd = (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    Some((mean, sd))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{load_bytes, Kind, LoadOptions};
    use crate::experiment::DataSpec;
    use crate::fit::SigmaSource;
    use crate::report::chart::tests::texts;

    /// A block of `kind` read from `csv` as `dir/name`, its observed values SI, every point's
    /// σ 1 (SI) and its residuals in `unit`.
    fn block(
        name: &str,
        kind: Kind,
        csv: &str,
        observed: Vec<f64>,
        unit: (&'static str, f64),
    ) -> Block {
        let path = format!("../datasets/lab/{name}");
        let dataset = load_bytes(
            Path::new(&path),
            csv.as_bytes(),
            kind,
            &LoadOptions::default(),
        )
        .unwrap();
        Block {
            spec: DataSpec {
                kind,
                path_as_written: path.clone(),
                path: path.into(),
                decimal_comma: false,
                sigma: None,
                index: 0,
                extra: Vec::new(),
                replicate: None,
            },
            dataset,
            point_sigma: vec![1.0; observed.len()],
            source: SigmaSource::Given,
            unit,
            observed,
        }
    }

    /// A pull test (two trials), a two-voltage sweep and a two-trial CoM track, with their
    /// predictions: each observation plus `0.5·(i mod 3) − 0.5` times its block's σ.
    fn three_blocks() -> (Vec<Block>, Vec<Vec<f64>>, Vec<f64>) {
        let pull = block(
            "pull.csv",
            Kind::ForceSpan,
            "trial,span [mm],force [mN]\n1,30,1\n1,31,2\n2,30,1.5\n",
            vec![1e-3, 2e-3, 1.5e-3],
            ("mN", 1e-3),
        );
        let sweep = block(
            "sweep.csv",
            Kind::SpeedSweep,
            "voltage [kV],frequency [Hz],speed [mm/s]\n8,20,1\n8,10,2\n9,10,3\n",
            vec![1e-3, 2e-3, 3e-3],
            ("mm/s", 1e-3),
        );
        // Two trials of eight samples: a from t = 1 s every second, b from 0 every 0.5 s.
        let mut track_csv = String::from("trial,t [s],x [mm],y [mm]\n");
        for i in 0..8 {
            track_csv.push_str(&format!("a,{},{i},0\n", i + 1));
        }
        for i in 0..8 {
            track_csv.push_str(&format!("b,{},0,{i}\n", f64::from(i) * 0.5));
        }
        let track = block(
            "track.csv",
            Kind::ComTrack,
            &track_csv,
            vec![0.0; 32],
            ("mm", 1e-3),
        );
        let blocks = vec![pull, sweep, track];
        let sigma = vec![2.0, 0.5, 1.0];
        let pred = blocks
            .iter()
            .zip(&sigma)
            .map(|(b, s)| {
                b.observed
                    .iter()
                    .enumerate()
                    .map(|(i, o)| o + s * (0.5 * (i % 3) as f64 - 0.5))
                    .collect()
            })
            .collect();
        (blocks, pred, sigma)
    }

    #[test]
    fn one_panel_per_block_or_trial_along_the_files_variable() {
        let (blocks, pred, sigma) = three_blocks();
        let r = Residuals::of_blocks(&blocks, &pred, &sigma);
        let names: Vec<&str> = r.panels.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "pull.csv",
                "sweep.csv",
                "track.csv, trial a",
                "track.csv, trial b"
            ]
        );
        let labels: Vec<&str> = r.panels.iter().map(|p| p.x_label.as_str()).collect();
        assert_eq!(
            labels,
            ["span [mm]", "frequency [Hz]", "time [s]", "time [s]"]
        );
        // Pull test: trial 1 at 30 and 31 mm, residuals −0.5 and 0 (σ × scale = 2 × 1).
        let t1 = &r.panels[0].runs[0];
        assert_eq!(t1.label, "trial 1");
        assert!((t1.x[0] - 30.0).abs() < 1e-9 && (t1.x[1] - 31.0).abs() < 1e-9);
        assert_eq!(t1.r, [-0.5, 0.0]);
        // Sweep: 8 kV sorted by frequency (row 2 at 10 Hz first), 9 kV apart.
        let s = &r.panels[1].runs;
        assert_eq!((s[0].label.as_str(), s[1].label.as_str()), ("8 kV", "9 kV"));
        assert_eq!(s[0].x, [10.0, 20.0]);
        assert_eq!(s[0].r, [0.0, -0.5]);
        // Track trial a: times from its start, x then y.
        let a = &r.panels[2].runs;
        assert_eq!((a[0].label.as_str(), a[1].label.as_str()), ("x", "y"));
        assert_eq!(a[0].x[..3], [0.0, 1.0, 2.0]);
        assert_eq!(a[0].r[..3], [-0.5, 0.5, 0.0]);
        assert_eq!(r.panels[3].runs[1].x[1], 0.5);
        assert!(r.panels[2].time_series && !r.panels[1].time_series);
        assert!(r
            .goodness(0.98)
            .starts_with("RMS normalised residual 0.980"));
    }

    #[test]
    fn the_figures_have_titles_bands_and_units() {
        let (blocks, pred, sigma) = three_blocks();
        let figs = Residuals::of_blocks(&blocks, &pred, &sigma).svgs().unwrap();
        let names: Vec<&str> = figs.iter().map(|f| f.0.as_str()).collect();
        assert_eq!(
            names,
            ["residuals.svg", "residuals_qq.svg", "residuals_acf.svg"]
        );
        let t = texts(&figs[0].1);
        // File names, not paths; n and RMS of each panel.
        assert!(t.iter().any(|s| s == "pull.csv: n = 3, RMS 0.41"), "{t:?}");
        assert!(!t.iter().any(|s| s.contains("../datasets")));
        assert_eq!(
            t.iter()
                .filter(|s| *s == "±1σ (dark) and ±2σ bands")
                .count(),
            4
        );
        assert_eq!(t.iter().filter(|s| *s == "time [s]").count(), 2);
        // The ±1σ and ±2σ strips: two shaded rectangles in each panel's clipped data layer.
        let doc = roxmltree::Document::parse(&figs[0].1).unwrap();
        let strips = doc
            .descendants()
            .filter(|n| n.has_tag_name("rect") && n.attribute("opacity") == Some("0.15"))
            .filter(|n| n.ancestors().any(|a| a.attribute("clip-path").is_some()))
            .count();
        assert_eq!(strips, 8);
        let acf = texts(&figs[2].1);
        assert!(acf.iter().any(|s| s == "lag [s]"));
        assert!(acf.iter().any(|s| s.starts_with("±1.96/√N = ±")));
    }

    #[test]
    fn qq_quantiles_of_a_known_sample() {
        // Φ⁻¹ at (i − 0.5)/4: 0.125, 0.375, 0.625, 0.875.
        let q = normal_quantiles(4);
        for (got, want) in q.iter().zip([-1.150349, -0.318639, 0.318639, 1.150349]) {
            assert!((got - want).abs() < 1e-5, "{q:?}");
        }
        let mut r = Residuals::default();
        r.panels.push(Panel {
            name: "a.csv".into(),
            x_label: "span [mm]".into(),
            x_unit: "mm".into(),
            runs: vec![Run {
                label: String::new(),
                x: vec![1.0, 2.0, 3.0, 4.0],
                r: vec![3.0, -1.0, 0.5, -2.5],
            }],
            time_series: false,
        });
        let c = r.qq_chart();
        let SeriesKind::Points { x, y, .. } = &c.series[1].kind else {
            panic!("{:?}", c.series[1]);
        };
        assert_eq!(y, &[-2.5, -1.0, 0.5, 3.0]);
        assert!((x[0] + 1.150349).abs() < 1e-5);
        assert!(c
            .note
            .as_deref()
            .unwrap()
            .contains("2 of 4 residuals (50.0 %) lie beyond ±2σ"));
        // Dense: the tails whole, at most QQ_POINTS in all.
        let keep = qq_subset(10_000);
        assert!(keep.len() <= QQ_POINTS);
        assert_eq!(&keep[..QQ_TAIL], &(0..QQ_TAIL).collect::<Vec<_>>()[..]);
        assert_eq!(keep.last(), Some(&9_999));
    }

    #[test]
    fn autocorrelation_is_one_at_lag_zero() {
        let alternating: Vec<f64> = (0..100)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let smooth: Vec<f64> = (0..100).map(|i| (f64::from(i) / 10.0).sin()).collect();
        let acf = pooled_acf(&[&alternating, &smooth], 5);
        assert_eq!(acf.len(), 6);
        assert!((acf[0] - 1.0).abs() < 1e-12);
        // The alternating run dominates the pooled sum (its variance is about twice the
        // sine's): negative at odd lags.
        assert!(acf[1] < -0.2 && acf[2] > 0.2, "{acf:?}");
        assert!(pooled_acf(&[&[0.0, 0.0]], 1)[0].is_nan());
    }

    #[test]
    fn a_ten_thousand_point_block_stays_small() {
        let n = 5_000;
        let mut csv = String::from("t [s],x [mm],y [mm]\n");
        for i in 0..n {
            csv.push_str(&format!("{},{},{}\n", f64::from(i) / 30.0, i, 0));
        }
        let b = block(
            "long.csv",
            Kind::ComTrack,
            &csv,
            vec![0.5e-3; 2 * n as usize],
            ("mm", 1e-3),
        );
        let pred: Vec<f64> = (0..2 * n).map(|i| 1e-3 * f64::from(i % 7) / 3.0).collect();
        let r = Residuals::of_blocks(&[b], &[pred], &[1e-3]);
        assert_eq!(r.panels[0].runs[0].r.len(), n as usize);
        for (name, svg) in r.svgs().unwrap() {
            assert!(svg.len() < 200_000, "{name}: {} bytes", svg.len());
            roxmltree::Document::parse(&svg).unwrap();
        }
        let t = texts(&r.panels_svg().unwrap());
        assert!(
            t.iter()
                .any(|s| s.starts_with("Decimated: runs of more than 400")),
            "{t:?}"
        );
        assert!(
            t.iter().any(|s| s == "x (RMS 0.83) min–max per bin"),
            "{t:?}"
        );
    }

    #[test]
    fn frechet_fits_show_distances_against_floors_not_residuals() {
        // One distance per trial, target 0: the snake's Fréchet block.
        let mut csv = String::from("t [s],x [mm],y [mm]\n");
        for i in 0..200 {
            let t = f64::from(i) / 30.0;
            let wobble = if i % 2 == 0 { 0.8 } else { -0.8 };
            csv.push_str(&format!("{t},{},{}\n", 20.0 * t, 5.0 * t.sin() + wobble));
        }
        let b = block(
            "walk.csv",
            Kind::ComTrack,
            &csv,
            vec![0.0],
            ("% of the track's diagonal", 1e-2),
        );
        let r = Residuals::of_blocks(&[b], &[vec![0.02]], &[1.0]);
        assert_eq!(r.tracks_only(), Some(1));
        let t = &r.frechet[0];
        assert_eq!(t.name, "walk.csv");
        assert!((t.distance - 2.0).abs() < 1e-12);
        assert!(
            t.floor > 0.0 && t.floor < 5.0 && t.floor_sd.unwrap() > 0.0,
            "{t:?}"
        );
        let g = r.goodness(0.02);
        assert!(
            g.starts_with("Fréchet distance 2.00 % vs noise floor"),
            "{g}"
        );
        assert!(!g.contains("RMS"));
        let figs = r.svgs().unwrap();
        assert_eq!(figs.len(), 1);
        assert_eq!(figs[0].0, "frechet.svg");
        let text = texts(&figs[0].1);
        assert!(text.iter().any(|s| s == "walk.csv"));
        assert!(text.iter().any(|s| s == "noise floor [% of diagonal]"));
        // A fit that computed its floors names them as given.
        let given = Residuals::frechet(
            vec![FrechetTrack {
                name: "../datasets/rolling/track_level.csv".into(),
                distance: 1.7,
                floor: 1.68,
                floor_sd: None,
            }],
            "noise floor: as the fit computed it",
        );
        assert_eq!(given.frechet[0].name, "track_level.csv");
        let note = given.frechet_chart().note.unwrap();
        assert!(
            note.contains("1 of 1 tracks lie above their floor"),
            "{note}"
        );
    }
}
