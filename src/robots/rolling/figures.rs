//! What the rolling robot's fit reports show of the fitted models, computed right after each fit
//! so the reports only draw ([`report_fit`](super::report_fit)).
//!
//! - Free bending ([`bending`]): the data split into the points above the knee (with the
//!   cubic's residuals), the points at or below it and the unloading rows not fitted, and the
//!   fitted law's inverse across the measured pressures.
//! - Contact law ([`contact`]): per track the optimal Fréchet coupling between the simulated and
//!   the measured CoM path (the pairs drawn, the longest, the distance of each measured sample
//!   to its coupled one), and the numbers the labels need (cycle period, axes' scales).
//! - Tracks of both reports: arrows along a path for the direction of time ([`time_arrows`]).

use crate::data::Data;
use crate::error::Result;
use crate::experiment::Experiment;
use crate::metrics::frechet_coupling;
use crate::robots::rolling::bending_fit::BendingFit;
use crate::robots::rolling::contact_fit::{ContactObjective, ContactOutcome};

/// A point `(x, y)` of a chart, in the unit it is drawn in.
pub type Xy = (f64, f64);

/// One dataset's fitted points above the knee and their residuals.
#[derive(Debug, Clone, PartialEq)]
pub struct BendingSet {
    /// The dataset's index in the experiment.
    pub dataset: usize,
    /// The points above the knee: (pressure MPa, curvature 1/m).
    pub above: Vec<Xy>,
    /// Their residuals: (curvature 1/m, f(κ) − P in kPa).
    pub residuals: Vec<Xy>,
}

/// What the free-bending report shows.
#[derive(Debug, Clone, PartialEq)]
pub struct BendingFigures {
    /// The measured pressures' range with 0 included (Pa).
    pub pressure: (f64, f64),
    /// The largest measured curvature, 0 included (1/m).
    pub kappa_max: f64,
    /// The free-bending datasets, in experiment order.
    pub sets: Vec<BendingSet>,
    /// The fitted points at or below the knee, every dataset: (pressure MPa, curvature 1/m).
    pub below: Vec<Xy>,
    /// The unloading rows not fitted, likewise.
    pub unloading: Vec<Xy>,
    /// The fitted law's inverse: pressures (Pa) across the measured ones.
    pub law_pressure: Vec<f64>,
    /// And its curvature at each (1/m).
    pub law_curvature: Vec<f64>,
}

/// Computes the free-bending report's figures of `fit`.
pub fn bending(exp: &Experiment, fit: &BendingFit) -> BendingFigures {
    let (cubic, sets) = (&fit.cubic, &fit.sets);
    let (mut pmin, mut pmax, mut kmax): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for ds in sets {
        if let Data::FreeBending(fb) = &ds.data {
            pmin = fb.pressure.iter().fold(pmin, |a, p| a.min(*p));
            pmax = fb.pressure.iter().fold(pmax, |a, p| a.max(*p));
            kmax = fb.curvature.iter().fold(kmax, |a, k| a.max(*k));
        }
    }
    // The fit saw the fitted rows of every dataset in order: `below` follows them.
    let mut below = cubic.below.iter();
    let mut creep_pts = Vec::new();
    let mut unloading = Vec::new();
    let mut out = Vec::new();
    for (i, ((ds, _), fitted)) in sets.iter().zip(&exp.data).zip(&fit.fitted).enumerate() {
        let Data::FreeBending(fb) = &ds.data else {
            continue;
        };
        let (mut above, mut res) = (Vec::new(), Vec::new());
        for j in 0..fb.pressure.len() {
            // MPa, the unit of the fitted coefficients on the same page.
            let pt = (fb.pressure[j] / 1e6, fb.curvature[j]);
            if !fitted.get(j).copied().unwrap_or(true) {
                unloading.push(pt);
            } else if below.next().copied().unwrap_or(false) {
                creep_pts.push(pt);
            } else {
                above.push(pt);
                res.push((
                    fb.curvature[j],
                    (cubic.pressure(fb.curvature[j]) - fb.pressure[j]) / 1e3,
                ));
            }
        }
        out.push(BendingSet {
            dataset: i,
            above,
            residuals: res,
        });
    }
    // The inverse of the fitted law across the measured pressures: κ = 0 up to c0 (the knee),
    // then f⁻¹(P) on the increasing branch (from κ_rest at P = 0 when c0 < 0).
    let ps: Vec<f64> = (0..=240)
        .map(|i| pmin.min(0.0) + (pmax - pmin.min(0.0)) * f64::from(i) / 240.0)
        .collect();
    let ks: Vec<f64> = ps.iter().map(|p| cubic.curvature(*p)).collect();
    BendingFigures {
        pressure: (pmin, pmax),
        kappa_max: kmax,
        sets: out,
        below: creep_pts,
        unloading,
        law_pressure: ps,
        law_curvature: ks,
    }
}

/// A line from one point to another.
pub type Segment = (Xy, Xy);

/// Up to `n` arrows along the path `(x, y)` showing the direction of time: each from the sample
/// at an even fraction of the path's length (so slow parts of a run do not crowd them) to the
/// first later sample at least `len` away (data units), so each arrow follows the path and is
/// long enough for its head to show.
pub fn time_arrows(x: &[f64], y: &[f64], n: usize, len: f64) -> Vec<Segment> {
    let m = x.len().min(y.len());
    let mut along = Vec::with_capacity(m);
    let mut total = 0.0;
    for i in 0..m {
        if i > 0 {
            let d = (x[i] - x[i - 1]).hypot(y[i] - y[i - 1]);
            total += if d.is_finite() { d } else { 0.0 };
        }
        along.push(total);
    }
    (0..n)
        .filter_map(|k| {
            let target = total * (k as f64 + 0.5) / n as f64;
            let i = along.iter().position(|&a| a >= target)?;
            let tail = (x[i], y[i]);
            let j = (i + 1..m).find(|&j| (x[j] - tail.0).hypot(y[j] - tail.1) >= len)?;
            Some((tail, (x[j], y[j])))
        })
        .collect()
}

/// A track's optimal Fréchet coupling with the simulation at the optimum (mm).
#[derive(Debug, Clone, PartialEq)]
pub struct Coupling {
    /// The Fréchet distance: the longest coupled pair's length (mm).
    pub distance: f64,
    /// One pair in `step` is drawn.
    pub step: usize,
    /// The pairs drawn, simulated point to measured point.
    pub segments: Vec<Segment>,
    /// The longest pair.
    pub longest: Segment,
    /// Its measured point's time (s).
    pub longest_t: f64,
}

/// What the contact-fit report shows beside the outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactFigures {
    /// Per track, in the experiment's order.
    pub couplings: Vec<Coupling>,
    /// Duration of one schedule cycle (s).
    pub period: f64,
    /// Per free parameter, in the profiles' order: whether its axis is logarithmic.
    pub log_axes: Vec<bool>,
}

/// Coupling segments drawn per track at most (the rest are thinned evenly; the longest is always
/// drawn).
const MAX_SEGMENTS: usize = 120;

/// Computes the contact-fit report's figures of `outcome`.
///
/// # Errors
/// Metric errors (a coupling too large to compute).
pub fn contact(objective: &ContactObjective, outcome: &ContactOutcome) -> Result<ContactFigures> {
    let couplings = objective
        .tracks
        .iter()
        .zip(&outcome.comparisons)
        .map(|(track, cmp)| {
            let (d, pairs) = frechet_coupling(&cmp.path, &track.path)?;
            let gap = |&(i, j): &(usize, usize)| {
                let (a, b) = (cmp.path[i], track.path[j]);
                (a[0] - b[0]).hypot(a[1] - b[1])
            };
            let longest = pairs
                .iter()
                .copied()
                .max_by(|a, b| gap(a).total_cmp(&gap(b)))
                .unwrap_or((0, 0));
            let step = pairs.len().div_ceil(MAX_SEGMENTS).max(1);
            let seg = |&(i, j): &(usize, usize)| {
                let (a, b) = (cmp.path[i], track.path[j]);
                ((a[0], a[1]), (b[0], b[1]))
            };
            Ok(Coupling {
                distance: d,
                step,
                segments: pairs.iter().step_by(step).map(seg).collect(),
                longest: seg(&longest),
                longest_t: track.t[longest.1],
            })
        })
        .collect::<Result<_>>()?;
    Ok(ContactFigures {
        couplings,
        period: objective.period(),
        log_axes: objective.axes.iter().map(|a| a.log).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrows_point_forward_in_time_along_the_path() {
        let x: Vec<f64> = (0..100).map(f64::from).collect();
        let y: Vec<f64> = x.iter().map(|x| 0.5 * x).collect();
        let arrows = time_arrows(&x, &y, 4, 5.0);
        assert_eq!(arrows.len(), 4);
        for ((x0, y0), (x1, y1)) in arrows {
            assert!(x1 > x0 && y1 > y0);
            assert!((x1 - x0).hypot(y1 - y0) >= 5.0);
        }
        // A path that never moves far enough gives no arrow rather than a headless dot.
        assert!(time_arrows(&[0.0; 10], &[0.0; 10], 3, 1.0).is_empty());
    }
}
