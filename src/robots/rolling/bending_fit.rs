//! The rolling robot's free-bending law from free-bending data (docs/models.md §3): flat up to
//! the knee c0, the monotone cubic `P = c0 + c1·κ + c2·κ² + c3·κ³` above it, by constrained least
//! squares ([`crate::robots::rolling::cubic::fit_cubic`], a clarabel QP with f′(κ) ≥ ε on the data range).
//!
//! An experiment with `model = "rolling"` and `free-bending` datasets fits `c1`…`c3`, and `c0`
//! too when it is free (a table in `[params]`): the knee is then chosen by the data, with a
//! profile interval. A fixed `c0` imposes the knee. Points at or below the knee (exact zeros and
//! creep readings) bound it and are not cubic residuals. c0 < 0 is an actuator curved at rest
//! (`κ_rest = f⁻¹(0)`), not a knee. Several datasets are pooled.
//!
//! # Loading and unloading
//! Each trial (the `trial` column, or the whole file) is read in file order. Its turning points
//! are where the pressure has moved back by more than 5 % of the trial's range from its running
//! extreme (a zig-zag filter, so a reading noise smaller than that does not make a turn). Rows on
//! a rising run are the loading branch, rows on a falling run the unloading branch; the peak
//! belongs to the loading branch. A trial with both is a hysteresis loop: only its loading rows
//! are fitted (the law the rolling model uses is the one met while inflating). A trial with one
//! direction only is fitted whole, so an unloading branch can be fitted by giving it as its own
//! file. The hysteresis width of a loop is the largest `|P_unloading(κ) − P_loading(κ)|` at equal
//! curvature, each branch interpolated linearly in κ, over the curvatures both branches reach
//! above the knee's creep (below it a pressure at equal curvature is not defined); the curvature
//! gap is the largest `|κ_unloading(P) − κ_loading(P)|` at equal pressure.
//!
//! # Output
//! The [`FitResult`] JSON every fit writes, in the units `sorofit models` reports (MPa, MPa·mm,
//! …), with `params.c0.profile_interval` when the knee was profiled, and three keys added at the
//! top ([`BendingFit::json`]): `knee` (`{pressure, ci95, unit: "kPa", points_below, creep_max,
//! creep_unit: "1/m", method}` or null), `rest_curvature` (`{kappa, unit: "1/m"}` or null) and
//! `hysteresis` (`{fitted_branch, unloading_rows_excluded, width, unit: "kPa", trials: […]}` or
//! null).

use std::time::Instant;

use serde::Serialize;

use crate::data::{Data, Dataset, Kind};
use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::fit::{
    load_datasets, BlockResult, DatasetProvenance, FitResult, NamedMatrix, ParamResult,
    ProfileInterval, Provenance, SigmaSource,
};
use crate::robots::rolling::cubic::{fit_cubic, CubicFit, CubicOptions};

const COEFFS: [&str; 4] = ["c0", "c1", "c2", "c3"];

/// A trial's turn from rising to falling pressure, or back, is a move of more than this fraction
/// of the trial's pressure range from the running extreme.
const TURN_FRACTION: f64 = 0.05;

/// The branch a row of a free-bending trial belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Branch {
    /// Reached while the pressure rises (the peak included).
    Loading,
    /// Reached while the pressure falls.
    Unloading,
}

/// One trial whose pressure went up and came back down.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Loop {
    /// The dataset's path as written in the experiment.
    pub dataset: String,
    /// The trial label (`""` without a `trial` column).
    pub trial: String,
    /// Rows on the loading branch.
    pub loading_rows: usize,
    /// Rows on the unloading branch (not fitted).
    pub unloading_rows: usize,
    /// Largest pressure difference between the branches at equal curvature (kPa), when both
    /// reach a common curvature above the creep.
    pub width: Option<f64>,
    /// The curvature where it occurs (1/m).
    pub width_at_curvature: Option<f64>,
    /// Largest curvature difference between the branches at equal pressure (1/m).
    pub curvature_gap: Option<f64>,
    /// The pressure where it occurs (kPa).
    pub gap_at_pressure: Option<f64>,
}

/// A free-bending fit: the JSON-able result, the law (SI), the data and their branches.
#[derive(Debug, Clone)]
pub struct BendingFit {
    /// The result every fit writes.
    pub result: FitResult,
    /// The fitted law.
    pub cubic: CubicFit,
    /// The datasets (pressure Pa, curvature 1/m).
    pub sets: Vec<Dataset>,
    /// Per dataset, per row: whether the row was fitted (loading branch or one-way trial).
    pub fitted: Vec<Vec<bool>>,
    /// The hysteresis loops found.
    pub loops: Vec<Loop>,
}

impl BendingFit {
    /// The fit JSON: [`FitResult`] with `knee`, `rest_curvature` and `hysteresis` added at the
    /// top (module docs).
    ///
    /// # Errors
    /// [`Error::Invalid`] when serialisation fails.
    pub fn json(&self) -> Result<serde_json::Value> {
        let ser = |e: serde_json::Error| Error::Invalid(e.to_string());
        let mut v = serde_json::to_value(&self.result).map_err(ser)?;
        let knee = self.cubic.knee.as_ref().map(|k| {
            serde_json::json!({
                "pressure": k.pressure / 1e3,
                "ci95": k.ci95.map(|(a, b)| [a / 1e3, b / 1e3]),
                "unit": "kPa",
                "points_below": k.points_below,
                "creep_max": k.creep_max,
                "creep_unit": "1/m",
                "method": k.method,
            })
        });
        let rest = self
            .cubic
            .kappa_rest
            .map(|k| serde_json::json!({ "kappa": k, "unit": "1/m" }));
        let hysteresis = (!self.loops.is_empty()).then(|| {
            serde_json::json!({
                "fitted_branch": "loading",
                "unloading_rows_excluded": self.loops.iter().map(|l| l.unloading_rows).sum::<usize>(),
                "width": self.width(),
                "unit": "kPa",
                "trials": self.loops,
            })
        });
        if let Some(obj) = v.as_object_mut() {
            obj.insert("knee".into(), knee.into());
            obj.insert("rest_curvature".into(), rest.into());
            obj.insert("hysteresis".into(), hysteresis.into());
        }
        Ok(v)
    }

    /// The largest hysteresis width over the loops (kPa), when any could be measured.
    pub fn width(&self) -> Option<f64> {
        max_width(&self.loops)
    }
}

/// The largest hysteresis width over `loops` (kPa), when any could be measured.
fn max_width(loops: &[Loop]) -> Option<f64> {
    loops.iter().filter_map(|l| l.width).reduce(f64::max)
}

/// The branch of each row of one trial's pressures, in file order (module docs).
pub fn branches(pressure: &[f64]) -> Vec<Branch> {
    let n = pressure.len();
    let (lo, hi) = pressure
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &p| {
            (a.min(p), b.max(p))
        });
    let tol = TURN_FRACTION * (hi - lo);
    let mut labels = vec![Branch::Loading; n];
    if n < 2 || tol.is_nan() || tol <= 0.0 {
        return labels;
    }
    // Before the first turn: the running minimum and maximum, to learn the first direction.
    let (mut imin, mut imax) = (0, 0);
    let mut dir: Option<Branch> = None;
    let mut ext = 0;
    let mut seg_start = 0;
    for j in 1..n {
        let p = pressure[j];
        match dir {
            None => {
                if p < pressure[imin] {
                    imin = j;
                }
                if p > pressure[imax] {
                    imax = j;
                }
                if pressure[imax] - pressure[imin] > tol {
                    let up = imax > imin;
                    dir = Some(if up {
                        Branch::Loading
                    } else {
                        Branch::Unloading
                    });
                    ext = if up { imax } else { imin };
                }
            }
            Some(Branch::Loading) => {
                if p >= pressure[ext] {
                    ext = j;
                } else if pressure[ext] - p > tol {
                    labels[seg_start..=ext].fill(Branch::Loading);
                    seg_start = ext + 1;
                    dir = Some(Branch::Unloading);
                    ext = j;
                }
            }
            Some(Branch::Unloading) => {
                if p <= pressure[ext] {
                    ext = j;
                } else if p - pressure[ext] > tol {
                    labels[seg_start..=ext].fill(Branch::Unloading);
                    seg_start = ext + 1;
                    dir = Some(Branch::Loading);
                    ext = j;
                }
            }
        }
    }
    labels[seg_start..].fill(dir.unwrap_or(Branch::Loading));
    labels
}

/// `y(x)` by linear interpolation on `pts` (any order), `None` outside their x range.
fn interpolate(pts: &[(f64, f64)], x: f64) -> Option<f64> {
    let mut s: Vec<(f64, f64)> = pts.to_vec();
    s.sort_by(|a, b| a.0.total_cmp(&b.0));
    if s.is_empty() || x < s[0].0 || x > s[s.len() - 1].0 {
        return None;
    }
    if s.len() == 1 {
        return Some(s[0].1);
    }
    let i = s.partition_point(|p| p.0 < x).clamp(1, s.len() - 1);
    let (a, b) = (s[i - 1], s[i]);
    if b.0 == a.0 {
        return Some(0.5 * (a.1 + b.1));
    }
    Some(a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0))
}

/// The largest `|ya(x) − yb(x)|` over the nodes of either branch where both are defined and
/// `x > x_min`: (difference, x).
fn largest_gap(a: &[(f64, f64)], b: &[(f64, f64)], x_min: f64) -> Option<(f64, f64)> {
    a.iter()
        .chain(b)
        .map(|p| p.0)
        .filter(|&x| x > x_min)
        .filter_map(|x| Some(((interpolate(a, x)? - interpolate(b, x)?).abs(), x)))
        .fold(None, |m: Option<(f64, f64)>, g| match m {
            Some(m) if m.0 >= g.0 => Some(m),
            _ => Some(g),
        })
}

/// Fits the free-bending law of a `rolling` experiment (module docs).
///
/// # Errors
/// Loader errors; [`Error::Config`] when `c1`…`c3` are not all free, a prior or a `sigma` is
/// given;
/// [`Error::Invalid`] from the QP (too few points above the knee, solver failure).
pub fn fit(exp: &Experiment) -> Result<BendingFit> {
    let start = Instant::now();
    let sets = load_datasets(exp, &[Kind::FreeBending])?;
    let cfg = |key: &str, message: &str| Error::Config {
        path: exp.path.clone(),
        key: key.into(),
        message: message.into(),
    };
    for spec in &exp.data {
        spec.check_keys(&exp.path, &[])?;
        // The cubic's weights are relative (σ is estimated from the residuals), so a stated noise
        // would change nothing: refused rather than silently ignored.
        if spec.sigma.is_some() {
            return Err(cfg(
                &format!("data[{}].sigma", spec.index),
                "the free-bending fit does not use `sigma` (its noise is estimated from the \
                 residuals, as its weights are relative); remove it",
            ));
        }
    }
    for c in &COEFFS[1..] {
        if !exp.params.param(c)?.vary {
            return Err(cfg(
                &format!("params.{c}"),
                "the free-bending fit fits c1, c2 and c3 together: give each as a table",
            ));
        }
    }
    if !exp.priors.is_empty() {
        return Err(cfg(
            "params",
            "priors are not supported by the free-bending fit",
        ));
    }
    let c0 = exp.params.param("c0")?;
    let (mut pressure, mut curvature) = (Vec::new(), Vec::new());
    let (mut all_branches, mut all_fitted) = (Vec::new(), Vec::new());
    // Per loop: (dataset index, trial, row indices).
    let mut loop_rows: Vec<(usize, String, Vec<usize>)> = Vec::new();
    for (d, ds) in sets.iter().enumerate() {
        let Data::FreeBending(fb) = &ds.data else {
            all_branches.push(Vec::new());
            all_fitted.push(Vec::new());
            continue;
        };
        let n = fb.pressure.len();
        let mut br = vec![Branch::Loading; n];
        let mut fitted = vec![true; n];
        let mut trials: Vec<&str> = Vec::new();
        for t in &fb.trial {
            if !trials.contains(&t.as_str()) {
                trials.push(t);
            }
        }
        for t in trials {
            let rows: Vec<usize> = (0..n).filter(|&i| fb.trial[i] == t).collect();
            let p: Vec<f64> = rows.iter().map(|&i| fb.pressure[i]).collect();
            let labels = branches(&p);
            let both = labels.contains(&Branch::Loading) && labels.contains(&Branch::Unloading);
            for (&i, &b) in rows.iter().zip(&labels) {
                br[i] = b;
                fitted[i] = !both || b == Branch::Loading;
            }
            if both {
                loop_rows.push((d, t.to_string(), rows));
            }
        }
        for ((&p, &k), _) in fb
            .pressure
            .iter()
            .zip(&fb.curvature)
            .zip(&fitted)
            .filter(|(_, f)| **f)
        {
            pressure.push(p);
            curvature.push(k);
        }
        all_branches.push(br);
        all_fitted.push(fitted);
    }
    let opts = CubicOptions {
        c0: (!c0.vary).then_some(c0.value),
        ..CubicOptions::default()
    };
    let cubic = fit_cubic(&pressure, &curvature, &opts)?;
    let creep = cubic.knee.as_ref().map_or(0.0, |k| k.creep_max);
    let loops: Vec<Loop> = loop_rows
        .iter()
        .map(|(d, trial, rows)| {
            let mut lo = Vec::new();
            let mut un = Vec::new();
            if let Data::FreeBending(fb) = &sets[*d].data {
                for &i in rows {
                    let pt = (fb.curvature[i], fb.pressure[i] / 1e3);
                    match all_branches[*d][i] {
                        Branch::Loading => lo.push(pt),
                        Branch::Unloading => un.push(pt),
                    }
                }
            }
            let width = largest_gap(&lo, &un, creep);
            let swap = |v: &[(f64, f64)]| v.iter().map(|&(k, p)| (p, k)).collect::<Vec<_>>();
            let gap = largest_gap(&swap(&lo), &swap(&un), f64::NEG_INFINITY);
            Loop {
                dataset: exp.data[*d].path_as_written.clone(),
                trial: trial.clone(),
                loading_rows: lo.len(),
                unloading_rows: un.len(),
                width: width.map(|w| w.0),
                width_at_curvature: width.map(|w| w.1),
                curvature_gap: gap.map(|g| g.0),
                gap_at_pressure: gap.map(|g| g.1),
            }
        })
        .collect();
    let mut params = serde_json::Map::new();
    let mut free = Vec::new();
    for p in exp.params.iter() {
        let k = COEFFS.iter().position(|c| *c == p.name);
        let (value, stderr, ci95) = match k {
            Some(k) => (
                p.to_display(cubic.c[k]),
                cubic.stderr[k].map(|s| p.to_display(s)),
                cubic.ci95[k].map(|(a, b)| [p.to_display(a), p.to_display(b)]),
            ),
            None => (p.display_value(), None, None),
        };
        if let (Some(k), true) = (k, p.vary) {
            free.push((k, p.name, p.to_si));
        }
        let mut r = serde_json::to_value(ParamResult {
            value,
            unit: p.unit.to_string(),
            stderr,
            ci95,
            vary: p.vary && k.is_some(),
            initial: p.display_value(),
            min: Some(p.to_display(p.min)).filter(|v| v.is_finite()),
            max: Some(p.to_display(p.max)).filter(|v| v.is_finite()),
        })
        .map_err(|e| Error::Invalid(e.to_string()))?;
        // The profiled knee's interval, where the report's parameter table looks for one.
        let profiled = cubic
            .knee
            .as_ref()
            .and_then(|kn| kn.ci95.map(|ci| (ci, kn)));
        if let (Some(0), true, Some(((a, b), kn))) = (k, p.vary, profiled) {
            if a.is_finite() && b.is_finite() {
                let iv = ProfileInterval {
                    lower: p.to_display(a),
                    upper: p.to_display(b),
                    flat_below: kn.ci95_at_limit.0,
                    flat_above: kn.ci95_at_limit.1,
                };
                if let Some(obj) = r.as_object_mut() {
                    obj.insert(
                        "profile_interval".into(),
                        serde_json::to_value(iv).map_err(|e| Error::Invalid(e.to_string()))?,
                    );
                }
            }
        }
        params.insert(p.name.to_string(), r);
    }
    let names: Vec<String> = free.iter().map(|f| f.1.to_string()).collect();
    let covariance = cubic.covariance.map(|cov| NamedMatrix {
        names: names.clone(),
        matrix: free
            .iter()
            .map(|(i, _, si)| {
                free.iter()
                    .map(|(j, _, sj)| cov[*i][*j] / (si * sj))
                    .collect()
            })
            .collect(),
    });
    let correlation = cubic.covariance.map(|cov| NamedMatrix {
        names,
        matrix: free
            .iter()
            .map(|(i, _, _)| {
                free.iter()
                    .map(|(j, _, _)| cov[*i][*j] / (cov[*i][*i] * cov[*j][*j]).sqrt())
                    .collect()
            })
            .collect(),
    });
    let n = cubic.n_used;
    // The QP already says which constraints are active and what that does to the intervals.
    let mut warnings = cubic.warnings.clone();
    // What the loader noticed in the files (repeated rows) stays with the fit that used them.
    warnings.extend(sets.iter().flat_map(|d| d.warnings.iter().cloned()));
    let excluded: usize = loops.iter().map(|l| l.unloading_rows).sum();
    if excluded > 0 {
        let width = max_width(&loops);
        warnings.push(format!(
            "hysteresis: {} trial(s) go up and back down; their {excluded} unloading row(s) are \
             not fitted (loading branch only){}",
            loops.len(),
            width.map_or(String::new(), |w| format!(
                "; width up to {w:.2} kPa at equal curvature"
            ))
        ));
    }
    // Are the cubic's residuals (the points above the knee, the ones it follows) noise along
    // curvature? Points below the knee only bound it: they are not the cubic's residuals.
    let (kappa, resid): (Vec<f64>, Vec<f64>) = (curvature.iter().zip(&pressure))
        .zip(&cubic.below)
        .filter(|(_, below)| !**below)
        .map(|((k, p), _)| (*k, cubic.pressure(*k) - p))
        .unzip();
    let fitted = free.len().saturating_sub(cubic.active_constraints);
    let (adequacy, notes) =
        crate::fit::adequacy::along_curvature(&exp.data, &kappa, &resid, fitted);
    warnings.extend(notes);
    let result = FitResult {
        model: exp.model.to_string(),
        name: exp.name.clone(),
        params,
        // Residuals are normalised by the σ the fit estimates (σ² = SSR/(n − p)), so the cost is
        // n − p and the RMS normalised residual √((n − p)/n), as for every other fit.
        cost: n.saturating_sub(free.len()) as f64,
        rmse: (n.saturating_sub(free.len()) as f64 / n.max(1) as f64).sqrt(),
        n_data: n,
        n_free: free.len(),
        termination: "solved (clarabel QP)".into(),
        converged: true,
        evaluations: 1,
        failed_evaluations: 0,
        warnings,
        adequacy,
        correlation,
        covariance,
        identifiability: serde_json::Map::new(),
        condition_number: None,
        datasets: sets
            .iter()
            .zip(&exp.data)
            .zip(&all_fitted)
            .map(|((_, spec), fitted)| BlockResult {
                path: spec.path_as_written.clone(),
                kind: spec.kind.to_string(),
                n: fitted.iter().filter(|f| **f).count(),
                rmse: cubic.rmse / 1e3,
                sigma: cubic.rmse / 1e3,
                unit: "kPa (pooled over datasets)".into(),
                sigma_source: SigmaSource::Estimated,
            })
            .collect(),
        provenance: Provenance {
            sorofit_version: env!("CARGO_PKG_VERSION").to_string(),
            config_sha256: exp.sha256.clone(),
            datasets: sets
                .iter()
                .zip(&exp.data)
                .map(|(ds, spec)| DatasetProvenance {
                    path: spec.path_as_written.clone(),
                    sha256: ds.sha256.clone(),
                    rows: ds.rows,
                    synthetic: ds.synthetic.clone(),
                })
                .collect(),
            seed: exp.seed,
        },
        elapsed_s: start.elapsed().as_secs_f64(),
    };
    Ok(BendingFit {
        result,
        cubic,
        sets,
        fitted: all_fitted,
        loops,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use Branch::{Loading as L, Unloading as U};

    #[test]
    fn loading_then_unloading_is_split_at_the_peak() {
        // Up to 100 kPa with a 2 kPa dip on the way (under 5 % of the range), then down.
        let p = [
            0.0, 20.0, 40.0, 38.0, 60.0, 80.0, 100.0, 99.0, 70.0, 40.0, 10.0,
        ];
        let b = branches(&p);
        assert_eq!(b, [L, L, L, L, L, L, L, U, U, U, U]);
        // One way only: every row loading, or every row unloading.
        assert!(branches(&[0.0, 10.0, 9.0, 30.0]).iter().all(|&x| x == L));
        assert!(branches(&[30.0, 20.0, 10.0]).iter().all(|&x| x == U));
        // Two cycles.
        let b = branches(&[0.0, 50.0, 100.0, 50.0, 0.0, 50.0, 100.0, 0.0]);
        assert_eq!(b, [L, L, L, U, U, L, L, U]);
        // Degenerate inputs do not panic.
        assert!(branches(&[]).is_empty());
        assert_eq!(branches(&[5.0, 5.0]), [L, L]);
    }

    #[test]
    fn width_is_the_largest_pressure_gap_at_equal_curvature() {
        // Loading P = 10 + 2κ kPa, unloading 3 kPa lower up to κ = 10, then closing linearly.
        let load: Vec<(f64, f64)> = (0..=20)
            .map(|i| (i as f64, 10.0 + 2.0 * i as f64))
            .collect();
        let unload: Vec<(f64, f64)> = (0..=20)
            .map(|i| {
                let k = i as f64;
                let gap = if k <= 10.0 {
                    3.0
                } else {
                    3.0 * (20.0 - k) / 10.0
                };
                (k, 10.0 + 2.0 * k - gap)
            })
            .collect();
        let (w, at) = largest_gap(&load, &unload, 0.5).unwrap();
        assert!(
            (w - 3.0).abs() < 1e-12 && (1.0..=10.0).contains(&at),
            "{w} at {at}"
        );
        // Nothing above the creep limit in common: no width.
        assert!(largest_gap(&load, &unload, 25.0).is_none());
        assert_eq!(interpolate(&[(0.0, 1.0), (2.0, 3.0)], 0.5), Some(1.5));
        assert_eq!(interpolate(&[(0.0, 1.0), (2.0, 3.0)], 2.5), None);
    }
}
