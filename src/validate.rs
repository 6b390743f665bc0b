//! `sorofit validate`: does a fit's 95 % interval hold the value it was drawn from 95 % of the
//! time? The fit checks its own intervals on data whose truth it knows.
//!
//! 1. The experiment is fitted as `sorofit fit` would (the *nominal* fit); its values are the
//!    truth of the replicates.
//! 2. Each of N replicates redraws every dataset from the nominal model with the nominal fit's
//!    noise ([`crate::robot::Fitted::replicate`]), seeded by the replicate's own seed
//!    ([`replicate_seed`]), so replicate r is the same on any machine and thread count.
//! 3. Each replicate is refitted from the experiment's starting values, in parallel (rayon);
//!    the results are kept in replicate order.
//! 4. For every free parameter and every interval method the refits report (`ci95`, the
//!    reported one, whichever method backs it; `covariance`; `profile`; `bootstrap`), the
//!    coverage is the fraction of converged refits whose interval holds the truth, with its
//!    Clopper–Pearson 95 % interval. A refit that fails is counted in `failed`, one that does
//!    not converge in `not_converged`; neither counts towards coverage, and both are listed.
//!
//! The verdict per parameter reads the binomial interval of the `ci95` coverage: below 95 % the
//! reported interval under-covers, and the page names the method whose coverage is nearest
//! 95 % among those that do not under-cover.

use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::fit::{FitResult, IntervalMethod, Provenance};
use crate::robot::Robot;

/// The interval methods coverage is measured for, in the order the JSON and the page list them.
pub const METHODS: [&str; 4] = ["ci95", "covariance", "profile", "bootstrap"];

/// The most replicates one validation draws: their datasets are held in memory together (a
/// snake campaign's tracks are about 0.2 MB a replicate).
pub const MAX_REPLICATES: usize = 10_000;

/// Nominal coverage of every interval sorofit reports.
pub const NOMINAL: f64 = 0.95;

/// One refit of one replicate: what it reported of each free parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Refit {
    /// 1-based replicate number.
    pub replicate: usize,
    /// The seed its data were drawn with.
    pub seed: u64,
    /// Whether the refit converged; `None` when it failed.
    pub converged: Option<bool>,
    /// The error of a failed refit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Its RMS weighted residual.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rmse: Option<f64>,
    /// Each free parameter's value, the method behind its `ci95`, and its intervals by method
    /// (reporting units).
    #[serde(default)]
    pub params: Map<String, Value>,
}

/// A coverage count with its binomial interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Coverage {
    /// Refits whose interval held the truth.
    pub covered: usize,
    /// Converged refits that reported the interval.
    pub of: usize,
    /// `covered / of`.
    pub fraction: f64,
    /// Clopper–Pearson 95 % interval of the fraction.
    pub interval: [f64; 2],
}

/// The result of `sorofit validate`, as written to its JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Validation {
    /// Experiment name.
    pub name: String,
    /// Model.
    pub model: String,
    /// Replicates drawn.
    pub replicates: usize,
    /// The seed of the whole validation (each replicate's is derived from it).
    pub seed: u64,
    /// Refits that failed (errors), listed in `refits`.
    pub failed: usize,
    /// Refits that did not converge.
    pub not_converged: usize,
    /// The nominal fit's values of the free parameters (the replicates' truth), with units.
    pub truth: Map<String, Value>,
    /// `{PARAM: {METHOD: fraction}}`: the fraction of converged refits whose interval holds the
    /// truth, per method the refits reported.
    pub coverage: Map<String, Value>,
    /// `{PARAM: {METHOD: {covered, of, fraction, interval}}}`: the counts behind `coverage`
    /// with the Clopper–Pearson 95 % interval of each fraction.
    pub coverage_detail: Map<String, Value>,
    /// `{PARAM: {METHOD: refits}}`: which method backed the reported `ci95`, how often.
    pub ci95_methods: Map<String, Value>,
    /// One sentence per parameter: whether its reported interval holds, and which to trust.
    pub verdicts: Map<String, Value>,
    /// The nominal fit's provenance (experiment and dataset hashes).
    pub provenance: Provenance,
    /// Every refit, in replicate order.
    pub refits: Vec<Refit>,
    /// Wall time (s).
    pub elapsed_s: f64,
}

impl Validation {
    /// Whether any parameter's reported 95 % interval is shown to under-cover: the binomial
    /// interval of its `ci95` coverage lies wholly below 95 %.
    pub fn under_covers(&self) -> bool {
        self.coverage_detail.values().any(|m| {
            m.get("ci95")
                .and_then(|c| serde_json::from_value::<Coverage>(c.clone()).ok())
                .is_some_and(|c| c.interval[1] < NOMINAL)
        })
    }
}

/// The seed of replicate `r` (1-based) of a validation seeded `seed`: SplitMix64 of the pair,
/// so neighbouring replicates' noise streams are unrelated and any one can be redrawn alone.
pub fn replicate_seed(seed: u64, r: usize) -> u64 {
    let mut z = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(r as u64);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Validates the intervals of `exp`'s fit with `replicates` replicates seeded by `seed`.
/// `progress` is told the refits finished so far.
///
/// # Errors
/// The nominal fit's errors; [`Error::Invalid`] when no replicate or more than
/// [`MAX_REPLICATES`] are asked for, or the robot's fit cannot draw replicates.
pub fn validate(
    exp: &Experiment,
    robot: &dyn Robot,
    replicates: usize,
    seed: u64,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Validation> {
    let start = Instant::now();
    if replicates == 0 {
        return Err(Error::Invalid("--replicates must be at least 1".into()));
    }
    if replicates > MAX_REPLICATES {
        return Err(Error::Invalid(format!(
            "--replicates {replicates}: at most {MAX_REPLICATES} (every replicate's data are drawn \
             before the refits and held in memory; 200 already give each coverage to ±3 %)"
        )));
    }
    let nominal = robot.fit(exp, &|_| {})?;
    let truth_fit = nominal.result().clone();
    // Drawn one after another (one model evaluation each): the refits are what costs.
    let draws: Vec<(usize, u64, Experiment)> = (1..=replicates)
        .map(|r| {
            let s = replicate_seed(seed, r);
            let sets = nominal.replicate(s)?;
            let mut e = exp.clone();
            for (spec, d) in e.data.iter_mut().zip(sets) {
                spec.replicate = Some(std::sync::Arc::new(d));
            }
            Ok((r, s, e))
        })
        .collect::<Result<_>>()?;
    let done = std::sync::atomic::AtomicUsize::new(0);
    let refits: Vec<Refit> = draws
        .par_iter()
        .map(|(r, s, e)| {
            let refit = refit(robot, *r, *s, e, &truth_fit);
            progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
            refit
        })
        .collect();
    Ok(summarise(
        &truth_fit,
        replicates,
        seed,
        refits,
        start.elapsed().as_secs_f64(),
    ))
}

/// Fits one replicate and keeps what it reported of the nominal fit's free parameters.
fn refit(robot: &dyn Robot, r: usize, seed: u64, exp: &Experiment, nominal: &FitResult) -> Refit {
    let mut out = Refit {
        replicate: r,
        seed,
        converged: None,
        error: None,
        rmse: None,
        params: Map::new(),
    };
    let result = match robot.fit(exp, &|_| {}) {
        Ok(f) => f.result().clone(),
        Err(e) => {
            out.error = Some(e.to_string());
            return out;
        }
    };
    out.converged = Some(result.converged);
    out.rmse = Some(result.rmse);
    for name in free_names(nominal) {
        let Some(p) = result.param(&name) else {
            continue;
        };
        let mut intervals = Map::new();
        for m in METHODS {
            if let Some(iv) = interval(&result, &name, m) {
                intervals.insert(m.into(), serde_json::json!(iv));
            }
        }
        let method = result
            .ci95_method(&name)
            .map(|m| serde_json::to_value(m).unwrap_or(Value::Null));
        out.params.insert(
            name,
            serde_json::json!({"value": p.value, "ci95_method": method, "intervals": intervals}),
        );
    }
    out
}

/// The free parameters of a fit, in schema order.
fn free_names(fit: &FitResult) -> Vec<String> {
    fit.params
        .keys()
        .filter(|k| fit.param(k).is_some_and(|p| p.vary))
        .cloned()
        .collect()
}

/// The interval `method` (one of [`METHODS`]) a fit reports for `name`, reporting units.
fn interval(fit: &FitResult, name: &str, method: &str) -> Option<[f64; 2]> {
    match method {
        "ci95" => fit.param(name)?.ci95,
        "covariance" => fit.covariance_interval(name),
        "profile" => match fit.ci95_method(name) {
            // A gating parameter's scan is its profile, at the scan's resolution.
            Some(IntervalMethod::ProfileScan) => fit.param(name)?.ci95,
            _ => fit.profile_interval(name).map(|p| [p.lower, p.upper]),
        },
        "bootstrap" => fit
            .params
            .get(name)?
            .get("bootstrap_interval")
            .and_then(|v| serde_json::from_value(v.clone()).ok()),
        _ => None,
    }
}

/// Aggregates the refits into coverages, counts and verdicts.
pub fn summarise(
    nominal: &FitResult,
    replicates: usize,
    seed: u64,
    refits: Vec<Refit>,
    elapsed_s: f64,
) -> Validation {
    let names = free_names(nominal);
    let mut truth = Map::new();
    let mut coverage = Map::new();
    let mut detail = Map::new();
    let mut methods = Map::new();
    let mut verdicts = Map::new();
    let converged: Vec<&Refit> = refits
        .iter()
        .filter(|r| r.converged == Some(true))
        .collect();
    for name in &names {
        let Some(p) = nominal.param(name) else {
            continue;
        };
        truth.insert(
            name.clone(),
            serde_json::json!({"value": p.value, "unit": p.unit}),
        );
        let mut cov = Map::new();
        let mut det = Map::new();
        let mut by: Vec<(&str, Coverage)> = Vec::new();
        for m in METHODS {
            let ivs: Vec<[f64; 2]> = converged
                .iter()
                .filter_map(|r| r.params.get(name)?.get("intervals")?.get(m))
                .filter_map(|v| serde_json::from_value(v.clone()).ok())
                .collect();
            if ivs.is_empty() {
                continue;
            }
            let covered = ivs
                .iter()
                .filter(|[a, b]| *a <= p.value && p.value <= *b)
                .count();
            let c = coverage_of(covered, ivs.len());
            cov.insert(m.into(), serde_json::json!(c.fraction));
            det.insert(m.into(), serde_json::to_value(c).unwrap_or(Value::Null));
            by.push((m, c));
        }
        let mut counts = Map::new();
        for r in &converged {
            if let Some(m) = r
                .params
                .get(name)
                .and_then(|v| v.get("ci95_method"))
                .and_then(Value::as_str)
            {
                let n = counts.get(m).and_then(Value::as_u64).unwrap_or(0);
                counts.insert(m.to_string(), serde_json::json!(n + 1));
            }
        }
        verdicts.insert(name.clone(), Value::String(verdict(name, &by)));
        coverage.insert(name.clone(), Value::Object(cov));
        detail.insert(name.clone(), Value::Object(det));
        methods.insert(name.clone(), Value::Object(counts));
    }
    Validation {
        name: nominal.name.clone(),
        model: nominal.model.clone(),
        replicates,
        seed,
        failed: refits.iter().filter(|r| r.converged.is_none()).count(),
        not_converged: refits.iter().filter(|r| r.converged == Some(false)).count(),
        truth,
        coverage,
        coverage_detail: detail,
        ci95_methods: methods,
        verdicts,
        provenance: nominal.provenance.clone(),
        refits,
        elapsed_s,
    }
}

/// `covered` of `of` with its Clopper–Pearson 95 % interval (exact: the beta quantiles).
pub fn coverage_of(covered: usize, of: usize) -> Coverage {
    use statrs::distribution::{Beta, ContinuousCDF};
    let (k, n) = (covered as f64, of as f64);
    let q = |p: f64, a: f64, b: f64| Beta::new(a, b).map_or(f64::NAN, |d| d.inverse_cdf(p));
    let lo = if covered == 0 {
        0.0
    } else {
        q(0.025, k, n - k + 1.0)
    };
    let hi = if covered == of {
        1.0
    } else {
        q(0.975, k + 1.0, n - k)
    };
    Coverage {
        covered,
        of,
        fraction: if of == 0 { f64::NAN } else { k / n },
        interval: [lo, hi],
    }
}

/// What the coverages `by` (the reported `ci95` first) say of `name`'s intervals.
fn verdict(name: &str, by: &[(&str, Coverage)]) -> String {
    let pct = |c: &Coverage| {
        format!(
            "{:.0} % ({} of {}, 95 % interval {:.0}–{:.0} %)",
            100.0 * c.fraction,
            c.covered,
            c.of,
            100.0 * c.interval[0],
            100.0 * c.interval[1]
        )
    };
    let Some((_, reported)) = by.iter().find(|(m, _)| *m == "ci95") else {
        return format!("`{name}` has no reported 95 % interval to check");
    };
    if reported.interval[1] < NOMINAL {
        // The method to trust: the one nearest 95 % among those not shown to under-cover.
        let better = by
            .iter()
            .filter(|(m, c)| *m != "ci95" && c.interval[1] >= NOMINAL)
            .min_by(|a, b| {
                (a.1.fraction - NOMINAL)
                    .abs()
                    .total_cmp(&(b.1.fraction - NOMINAL).abs())
            });
        let advice = match better {
            Some((m, c)) => format!("trust its {m} interval instead, which covers {}", pct(c)),
            None => "no interval method computed covers it: widen the data or profile it \
                     (`[fit] profiles = \"all\"`)"
                .into(),
        };
        format!(
            "`{name}`: the reported 95 % interval under-covers, {}; {advice}",
            pct(reported)
        )
    } else if reported.interval[0] > NOMINAL {
        format!(
            "`{name}`: the reported 95 % interval is conservative (wider than it needs to be), \
             covering {}",
            pct(reported)
        )
    } else {
        format!(
            "`{name}`: the reported 95 % interval holds, covering {}",
            pct(reported)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clopper_pearson_matches_its_tables() {
        // 190 of 200: R's binom.test gives 0.9100 – 0.9758.
        let c = coverage_of(190, 200);
        assert!((c.interval[0] - 0.9100).abs() < 5e-4, "{c:?}");
        assert!((c.interval[1] - 0.9758).abs() < 5e-4, "{c:?}");
        // All covered: the upper end is 1 and the lower (α/2)^(1/n).
        let all = coverage_of(20, 20);
        assert_eq!(all.interval[1], 1.0);
        assert!((all.interval[0] - 0.025f64.powf(1.0 / 20.0)).abs() < 1e-9);
        assert_eq!(coverage_of(0, 5).interval[0], 0.0);
    }

    #[test]
    fn replicate_seeds_differ_and_repeat() {
        let s: Vec<u64> = (1..=100).map(|r| replicate_seed(7, r)).collect();
        let mut u = s.clone();
        u.sort_unstable();
        u.dedup();
        assert_eq!(u.len(), 100);
        assert_eq!(replicate_seed(7, 3), s[2]);
        assert_ne!(replicate_seed(8, 3), s[2]);
    }

    #[test]
    fn the_verdict_names_the_method_to_trust_when_the_reported_one_under_covers() {
        let by = [
            ("ci95", coverage_of(160, 200)),
            ("covariance", coverage_of(160, 200)),
            ("profile", coverage_of(189, 200)),
        ];
        let v = verdict("body_damping", &by);
        assert!(v.contains("under-covers, 80 % (160 of 200"), "{v}");
        assert!(v.contains("trust its profile interval instead"), "{v}");
        let ok = verdict("k", &[("ci95", coverage_of(189, 200))]);
        assert!(ok.contains("holds"), "{ok}");
    }
}
