//! Adequacy: are a fit's residuals noise, or does the model family miss the data's shape?
//!
//! A least-squares interval is only as good as the model family: when the curve cannot follow
//! the data, the misfit is counted as noise, the parameters settle on a compromise and their
//! intervals describe the scatter around the wrong curve. Nothing in the cost or the RMS says so,
//! because a poor model and noisy data look alike there. What differs is the *order* of the
//! residuals: noise changes sign at random along the independent variable, a missed shape in
//! long stretches. Each dataset (block) of a fit is tested in one of two ways:
//!
//! - **Lack-of-fit F test**, where the block has replicates (several points at exactly the same
//!   value of the independent variable, as read from the file) with at least
//!   [`MIN_PURE_ERROR_DOF`] pure-error degrees of freedom. The scatter of the replicates about
//!   their own mean is pure error, free of any model; the rest of the residual sum of squares is
//!   lack of fit (Draper & Smith, *Applied Regression Analysis*, 3rd ed. 1998, ch. 2, "Lack of
//!   fit and pure error"):
//!   `F = (SS_lof / (m − p)) / (SS_pe / (n − m))` for n points at m distinct values and p
//!   parameters, compared with F(m − p, n − m). It uses the magnitudes, so it is the stronger
//!   test when replicates exist. Sums are weighted as the fit weights them. In a joint fit the
//!   block shares its parameters with others, so p is the block's share of them: the sum of its
//!   leverages (the diagonal of the hat matrix J(JᵀJ)⁻¹Jᵀ over its rows), which is exactly 2
//!   for a straight line fitted to that block alone.
//! - **Wald–Wolfowitz runs test** otherwise, on the signs of the residuals in order of the
//!   independent variable (Wald & Wolfowitz 1940; Swed & Eisenhart 1943 tabulate it; the NIST
//!   *Engineering Statistics Handbook* §1.3.5.13). With n₊ positive and n₋ negative residuals
//!   (exact zeros dropped) the number of runs R has, if the order is random, mean
//!   `1 + 2n₊n₋/N` and variance `2n₊n₋(2n₊n₋ − N) / (N²(N − 1))`. A block whose order is only
//!   defined within groups (a speed sweep: frequency within each voltage; a CoM track: time
//!   within each trial, x and y apart) is a stratified test: R is summed over the groups and its
//!   distribution is the convolution of theirs. The p-value is exact (that convolution of the
//!   closed-form distributions) up to [`EXACT_UP_TO`] residuals, beyond which the normal
//!   approximation with continuity correction is within 10⁻³ of it. Only *too few* runs count
//!   (one-sided): too many, an alternating pattern, is not a shape the model misses.
//!
//! # Level
//! A fit has several blocks, so it makes several tests. Their p-values are corrected by Holm's
//! step-down method (Holm 1979) and a block is called systematic when its adjusted p-value is
//! below [`ALPHA`] = 0.05: the chance of any false warning in a fit whose model family is
//! right is then at most 5 %, however many datasets it has. 0.05 rather than 0.01 because the
//! runs test is weak on the 15–20 points of a free-bending curve or a sweep at one voltage (with
//! 7 positive and 7 negative residuals, p < 0.01 needs at most 3 runs, p < 0.05 at most 4), and
//! a warning that can never fire there is no use; the p-value is printed, so a reader can apply a
//! stricter level. Measured through the real fits on synthetic data (the tests below, 1000
//! seeds each): the right model family was flagged in 2.1 % (pull test, runs), 4.9 % (pull
//! test with replicates, lack of fit) and 0.8 % (free-bending cubic, runs) of the seeds, the
//! wrong one in 100 %, 100 % and 99.9 %.
//!
//! # What it cannot see
//! - An offset of a whole block (all residuals of one sign): the runs test is conditional on
//!   the sign counts.
//! - A misfit in magnitude that keeps changing sign (too large an oscillation amplitude).
//! - Much at small n: fewer than 8 residuals never reach p < 0.05 (4 + 3 signs in the fewest
//!   possible runs, 2, still have p = 2/35 = 0.057), and with 15–20 only a gross misfit does.
//!   No warning is not proof that the model family is right.
//! - Correlated noise is reported as systematic: tracker drift along a CoM track gives long
//!   runs too. The conclusion for the intervals is the same (they assume independent errors and
//!   understate the error), but it need not be the model family's fault.
//! - In a joint fit the tests are approximate: the leverage share is linearised, and parameters
//!   searched by profile (the gating ones) are not counted in p.
//! - Blocks whose residuals are not one per observation (the Fréchet track objective: one
//!   distance per trial, all positive) are not tested.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, FisherSnedecor, Normal};
use statrs::function::factorial::ln_binomial;

use crate::data::Data;
use crate::experiment::DataSpec;

/// Family-wise significance level of a fit's adequacy tests (module doc: why 0.05).
pub const ALPHA: f64 = 0.05;

/// Largest number of residuals for which the runs test's p-value is the exact convolution (its
/// cost grows as the square of the count); beyond, the normal approximation.
pub const EXACT_UP_TO: usize = 2000;

/// Fewest pure-error degrees of freedom (replicates beyond the first at each value) for the
/// lack-of-fit F test; with fewer its denominator is too uncertain and the runs test is used.
pub const MIN_PURE_ERROR_DOF: usize = 3;

/// Which test a block had.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Test {
    /// Wald–Wolfowitz runs test on the residual signs.
    #[serde(rename = "runs")]
    Runs,
    /// Lack-of-fit F test against the replicates' pure error.
    #[serde(rename = "lack-of-fit F")]
    LackOfFit,
}

/// One block's adequacy test, as stored in the fit JSON's `adequacy` list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adequacy {
    /// The dataset's path as written in the experiment file.
    pub dataset: String,
    /// Which test.
    pub test: Test,
    /// The independent variable the residuals were ordered or grouped by.
    pub along: String,
    /// Residuals tested (exact zeros excluded from the runs test).
    pub n: usize,
    /// The number of runs, or the F statistic.
    pub statistic: f64,
    /// The expected number of runs under random order (runs test only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expected: Option<f64>,
    /// Degrees of freedom (lack of fit, pure error) of the F test.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub df: Option<[f64; 2]>,
    /// The test's own p-value.
    pub p_value: f64,
    /// The p-value after Holm's correction over all the fit's adequacy tests.
    pub p_adjusted: f64,
    /// The family-wise level `p_adjusted` is compared with.
    pub alpha: f64,
    /// `p_adjusted < alpha`: the residuals are systematic, not noise.
    pub systematic: bool,
}

/// The outcome of [`runs_test`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunsTest {
    /// Runs counted, summed over the sequences.
    pub runs: usize,
    /// Their expectation under random order.
    pub expected: f64,
    /// Positive and negative residuals.
    pub signs: (usize, usize),
    /// P(R ≤ runs) under random order: small when the residuals come in long stretches.
    pub p_value: f64,
}

/// Wald–Wolfowitz runs test (one-sided, too few runs) on residuals given as `sequences`, each in
/// order of the independent variable; runs are counted within each and summed. Exact zeros are
/// dropped. `None` when no sequence has both signs (the runs are then fixed, nothing to test).
pub fn runs_test(sequences: &[Vec<f64>]) -> Option<RunsTest> {
    let mut runs = 0;
    let (mut mean, mut var) = (0.0, 0.0);
    let (mut pos, mut neg) = (0, 0);
    let mut counts = Vec::new();
    for s in sequences {
        let signs: Vec<bool> = s.iter().filter(|r| **r != 0.0).map(|r| *r > 0.0).collect();
        if signs.is_empty() {
            continue;
        }
        runs += 1 + signs.windows(2).filter(|w| w[0] != w[1]).count();
        let n1 = signs.iter().filter(|s| **s).count();
        let n2 = signs.len() - n1;
        let (a, n) = ((n1 * n2) as f64, signs.len() as f64);
        mean += 1.0 + 2.0 * a / n;
        if n > 1.0 {
            var += 2.0 * a * (2.0 * a - n) / (n * n * (n - 1.0));
        }
        pos += n1;
        neg += n2;
        counts.push((n1, n2));
    }
    if var <= 0.0 {
        return None;
    }
    let p_value = if pos + neg <= EXACT_UP_TO {
        // The distribution of the summed runs: the convolution of each sequence's.
        let mut dist = vec![1.0];
        for &(n1, n2) in &counts {
            let one = runs_distribution(n1, n2);
            let mut next = vec![0.0; dist.len() + one.len() - 1];
            for (i, a) in dist.iter().enumerate().filter(|(_, a)| **a > 0.0) {
                for (j, b) in one.iter().enumerate() {
                    next[i + j] += a * b;
                }
            }
            dist = next;
        }
        dist.iter().take(runs + 1).sum::<f64>().min(1.0)
    } else {
        Normal::standard().cdf((runs as f64 + 0.5 - mean) / var.sqrt())
    };
    Some(RunsTest {
        runs,
        expected: mean,
        signs: (pos, neg),
        p_value,
    })
}

/// P(R = r) for r = 0…n₁+n₂ when n₁ positive and n₂ negative signs are in random order
/// (Swed & Eisenhart 1943): with k runs of each sign, R = 2k has probability
/// 2·C(n₁−1, k−1)·C(n₂−1, k−1)/C(N, n₁), and R = 2k+1 has
/// (C(n₁−1, k)·C(n₂−1, k−1) + C(n₁−1, k−1)·C(n₂−1, k))/C(N, n₁).
fn runs_distribution(n1: usize, n2: usize) -> Vec<f64> {
    let n = n1 + n2;
    let mut p = vec![0.0; n + 1];
    if n1 == 0 || n2 == 0 {
        p[1] = 1.0;
        return p;
    }
    let total = ln_binomial(n as u64, n1 as u64);
    // C(a, b) in logs, −∞ where b < 0 or b > a.
    let c = |a: usize, b: i64| -> f64 {
        if b < 0 {
            f64::NEG_INFINITY
        } else {
            ln_binomial(a as u64, b as u64)
        }
    };
    let (a, b) = (n1 - 1, n2 - 1);
    for (r, pr) in p.iter_mut().enumerate().skip(2) {
        let k = (r / 2) as i64;
        *pr = if r % 2 == 0 {
            2.0 * (c(a, k - 1) + c(b, k - 1) - total).exp()
        } else {
            (c(a, k) + c(b, k - 1) - total).exp() + (c(a, k - 1) + c(b, k) - total).exp()
        };
    }
    p
}

/// The outcome of [`lack_of_fit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LackOfFit {
    /// The F statistic (SS_lof/(m − p)) / (SS_pe/(n − m)).
    pub f: f64,
    /// Degrees of freedom of the lack of fit, m − p.
    pub df_lack: f64,
    /// Degrees of freedom of the pure error, n − m.
    pub df_pure: usize,
    /// P(F(m − p, n − m) ≥ f).
    pub p_value: f64,
}

/// Lack-of-fit F test of residuals `model − data` with fit weights `weight` (1/σ²), where
/// `level[i]` names the distinct value of the independent variable point i was taken at, and
/// `params` parameters (possibly fractional: a block's leverage share) were fitted. `None` when
/// the replicates give fewer than [`MIN_PURE_ERROR_DOF`] pure-error degrees of freedom, when
/// fewer than one degree of freedom is left for lack of fit, or when the replicates agree
/// exactly (no pure error to compare with).
pub fn lack_of_fit(
    level: &[usize],
    residual: &[f64],
    weight: &[f64],
    params: f64,
) -> Option<LackOfFit> {
    let n = residual.len();
    let mut groups: Vec<(usize, f64, f64)> = Vec::new(); // (level, Σw, Σw·r)
    for ((l, r), w) in level.iter().zip(residual).zip(weight) {
        match groups.iter_mut().find(|g| g.0 == *l) {
            Some(g) => {
                g.1 += w;
                g.2 += w * r;
            }
            None => groups.push((*l, *w, w * r)),
        }
    }
    let m = groups.len();
    let df_pure = n - m;
    let df_lack = m as f64 - params;
    if df_pure < MIN_PURE_ERROR_DOF || df_lack < 1.0 {
        return None;
    }
    // The model predicts the same at every replicate of a level, so the replicates' scatter
    // about their weighted mean is the data's alone.
    let pure: f64 = level
        .iter()
        .zip(residual)
        .zip(weight)
        .map(|((l, r), w)| {
            let g = groups
                .iter()
                .find(|g| g.0 == *l)
                .map_or((0, 1.0, 0.0), |g| *g);
            w * (r - g.2 / g.1).powi(2)
        })
        .sum();
    let total: f64 = residual.iter().zip(weight).map(|(r, w)| w * r * r).sum();
    if !(pure > 0.0 && pure.is_finite() && total.is_finite()) {
        return None;
    }
    let lack = (total - pure).max(0.0);
    let f = (lack / df_lack) / (pure / df_pure as f64);
    let p_value = FisherSnedecor::new(df_lack, df_pure as f64)
        .ok()
        .map(|d| d.sf(f))?;
    Some(LackOfFit {
        f,
        df_lack,
        df_pure,
        p_value,
    })
}

/// How a block's residuals are ordered and which of them are replicates.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// The independent variable, as the warning names it.
    pub along: String,
    /// Residual indices of each sequence, in order of the independent variable.
    pub sequences: Vec<Vec<usize>>,
    /// The distinct value of the independent variable (an id) of each residual.
    pub levels: Vec<usize>,
}

impl Layout {
    /// One sequence ordered by `x` (ties in file order), replicates where `x` is equal.
    pub fn along(name: &str, x: &[f64]) -> Layout {
        Layout::grouped(name, &vec![0.0; x.len()], x)
    }

    /// One sequence per distinct `group` value (in order of first appearance), each ordered by
    /// `x`; replicates where both are equal.
    fn grouped(name: &str, group: &[f64], x: &[f64]) -> Layout {
        let mut groups: Vec<f64> = Vec::new();
        let mut sequences: Vec<Vec<usize>> = Vec::new();
        for (i, g) in group.iter().enumerate() {
            match groups.iter().position(|h| h == g) {
                Some(k) => sequences[k].push(i),
                None => {
                    groups.push(*g);
                    sequences.push(vec![i]);
                }
            }
        }
        for s in &mut sequences {
            s.sort_by(|a, b| x[*a].total_cmp(&x[*b]));
        }
        let mut seen: Vec<(f64, f64)> = Vec::new();
        let levels = group
            .iter()
            .zip(x)
            .map(
                |(g, v)| match seen.iter().position(|s| s.0 == *g && s.1 == *v) {
                    Some(k) => k,
                    None => {
                        seen.push((*g, *v));
                        seen.len() - 1
                    }
                },
            )
            .collect();
        Layout {
            along: name.to_string(),
            sequences,
            levels,
        }
    }

    /// The layout of a least-squares block of `data` with `n` residuals, as the models'
    /// objectives write them: one per point of a pull test (along span) or a speed sweep (along
    /// frequency within each amplitude); two per CoM-track sample (x then y, samples in time
    /// order, trials one after another: along time within each trial and coordinate). `None`
    /// when `n` does not match (the residuals are not one per observation, as with the Fréchet
    /// track objective) and for free-bending data, whose cubic fit assesses its own residuals.
    pub fn of(data: &Data, n: usize) -> Option<Layout> {
        let layout = match data {
            Data::ForceSpan(fs) => Layout::along("span", &fs.span),
            Data::SpeedSweep(sw) => Layout::grouped(
                match sw.amplitude_kind {
                    crate::data::Amplitude::Voltage => "frequency (within each voltage)",
                    crate::data::Amplitude::Pressure => "frequency (within each pressure)",
                },
                &sw.amplitude,
                &sw.frequency,
            ),
            Data::ComTrack(ct) => {
                let mut sequences = Vec::new();
                let mut start = 0;
                for tr in &ct.trials {
                    let m = tr.t.len();
                    sequences.push((0..m).map(|i| start + 2 * i).collect());
                    sequences.push((0..m).map(|i| start + 2 * i + 1).collect());
                    start += 2 * m;
                }
                // Samples of different trials at equal times are not independent repeats (a
                // trial's deviation drifts smoothly), so there are no replicates here.
                Layout {
                    along: "time (within each trial, x and y apart)".into(),
                    sequences,
                    levels: (0..start).collect(),
                }
            }
            Data::FreeBending(_) => return None,
        };
        (layout.levels.len() == n).then_some(layout)
    }
}

/// Tests one block: lack of fit where its replicates allow (see [`lack_of_fit`]), else the runs
/// test along `layout`. `residual` is `model − data`, `weight` the fit's 1/σ² per point and
/// `params` the block's share of the fitted parameters. The adjusted p-value and the verdict
/// are filled in by [`conclude`]. `None` when neither test applies.
pub fn assess(
    dataset: &str,
    layout: &Layout,
    residual: &[f64],
    weight: &[f64],
    params: f64,
) -> Option<Adequacy> {
    let entry = |test, n, statistic, expected, df, p_value| Adequacy {
        dataset: dataset.to_string(),
        test,
        along: layout.along.clone(),
        n,
        statistic,
        expected,
        df,
        p_value,
        p_adjusted: p_value,
        alpha: ALPHA,
        systematic: false,
    };
    if let Some(l) = lack_of_fit(&layout.levels, residual, weight, params) {
        return Some(entry(
            Test::LackOfFit,
            residual.len(),
            l.f,
            None,
            Some([l.df_lack, l.df_pure as f64]),
            l.p_value,
        ));
    }
    let sequences: Vec<Vec<f64>> = layout
        .sequences
        .iter()
        .map(|s| s.iter().filter_map(|&i| residual.get(i).copied()).collect())
        .collect();
    let r = runs_test(&sequences)?;
    Some(entry(
        Test::Runs,
        r.signs.0 + r.signs.1,
        r.runs as f64,
        Some(r.expected),
        None,
        r.p_value,
    ))
}

/// The adequacy of a free-bending cubic `P = f(κ)`: its pooled residuals `f(κᵢ) − Pᵢ` (unit
/// weights) over the datasets `specs`, in order of curvature, replicates where κ is equal;
/// `fitted` coefficients (the free ones less the active constraints). One test, so no
/// correction: returns it (when it applies) and its warning.
pub fn along_curvature(
    specs: &[DataSpec],
    kappa: &[f64],
    residual: &[f64],
    fitted: usize,
) -> (Vec<Adequacy>, Vec<String>) {
    let label = specs
        .iter()
        .map(|s| s.path_as_written.as_str())
        .collect::<Vec<_>>()
        .join(" + ");
    let layout = Layout::along("curvature", kappa);
    let weight = vec![1.0; residual.len()];
    conclude(
        assess(&label, &layout, residual, &weight, fitted as f64)
            .into_iter()
            .collect(),
    )
}

/// Holm's step-down correction over one fit's tests, the verdicts, and a warning for each
/// block found systematic (what it means for the user, with the numbers).
pub fn conclude(mut tests: Vec<Adequacy>) -> (Vec<Adequacy>, Vec<String>) {
    let m = tests.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|a, b| tests[*a].p_value.total_cmp(&tests[*b].p_value));
    let mut running: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * tests[i].p_value).min(1.0));
        tests[i].p_adjusted = running;
        tests[i].systematic = running < ALPHA;
    }
    let warnings = tests
        .iter()
        .filter(|t| t.systematic)
        .map(|t| warning(t, m))
        .collect();
    (tests, warnings)
}

/// The warning for a block found systematic among `m` tests.
fn warning(t: &Adequacy, m: usize) -> String {
    let p = if m > 1 {
        format!(
            "p = {}, {} after Holm's correction over {m} datasets",
            p_text(t.p_value),
            p_text(t.p_adjusted)
        )
    } else {
        format!("p = {}", p_text(t.p_value))
    };
    let what = match (t.test, t.df) {
        (Test::LackOfFit, Some([d1, d2])) => format!(
            "lack-of-fit F = {:.2} on {d1:.1} and {d2} dof, {p}: the means of repeated points \
             miss the model by more than the repeats scatter",
            t.statistic
        ),
        _ => format!(
            "runs test: {} runs of the residual signs, {:.1} expected, {p}",
            t.statistic,
            t.expected.unwrap_or(f64::NAN)
        ),
    };
    format!(
        "{}: residuals are systematic along {} ({what}): the model family misses the data's \
         shape, so the intervals understate the error",
        t.dataset, t.along
    )
}

/// A p-value to two significant figures.
fn p_text(p: f64) -> String {
    if p < 1e-3 {
        format!("{p:.1e}")
    } else {
        format!("{p:.2}")
    }
}

/// The leverages h_ii (diagonal of the hat matrix J(JᵀJ)⁺Jᵀ) of the rows of `jac`: how much of
/// the fitted parameters each residual uses; they sum to the rank of `jac`. The hat matrix
/// depends only on the column space, so the columns are scaled to unit norm first: in SI a
/// muscle gain's column is 10¹⁰ times a stiffness's, and the rank cut-off would drop it.
pub fn leverages(jac: &nalgebra::DMatrix<f64>) -> Vec<f64> {
    if jac.ncols() == 0 || jac.nrows() == 0 {
        return vec![0.0; jac.nrows()];
    }
    let mut scaled = jac.clone();
    for mut c in scaled.column_iter_mut() {
        let norm = c.norm();
        if norm > 0.0 && norm.is_finite() {
            c /= norm;
        }
    }
    let svd = scaled.svd(true, false);
    let (Some(u), s) = (svd.u, svd.singular_values) else {
        return vec![0.0; jac.nrows()];
    };
    let tol = s.max() * 1e-10 * jac.nrows().max(jac.ncols()) as f64;
    (0..jac.nrows())
        .map(|i| {
            (0..s.len())
                .filter(|&k| s[k] > tol)
                .map(|k| u[(i, k)].powi(2))
                .sum()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::Experiment;
    use rand::rngs::StdRng;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal as Gauss};
    use std::fmt::Write as _;
    use std::path::Path;

    /// Every arrangement of n₁ `true` and n₂ `false`, counted by runs: the distribution by
    /// enumeration, independent of the closed form.
    fn enumerated(n1: usize, n2: usize) -> Vec<f64> {
        let n = n1 + n2;
        let mut count = vec![0.0; n + 1];
        let mut total = 0.0;
        for mask in 0u32..(1 << n) {
            if mask.count_ones() as usize != n1 {
                continue;
            }
            let bits: Vec<bool> = (0..n).map(|i| mask >> i & 1 == 1).collect();
            count[1 + bits.windows(2).filter(|w| w[0] != w[1]).count()] += 1.0;
            total += 1.0;
        }
        count.iter().map(|c| c / total).collect()
    }

    #[test]
    fn runs_distribution_is_the_enumerated_one() {
        // n₁ = n₂ = 2 by hand: ++−− and −−++ have 2 runs, +−−+ and −++− 3, +−+− and −+−+ 4.
        let third = 1.0 / 3.0;
        for (got, want) in runs_distribution(2, 2)
            .iter()
            .zip([0.0, 0.0, third, third, third])
        {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        for (n1, n2) in [(1, 1), (1, 5), (3, 4), (5, 5), (2, 9), (7, 6)] {
            let (got, want) = (runs_distribution(n1, n2), enumerated(n1, n2));
            for (r, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!((g - w).abs() < 1e-12, "({n1}, {n2}) R = {r}: {g} vs {w}");
            }
        }
        assert_eq!(runs_distribution(0, 4)[1], 1.0);
    }

    /// Swed & Eisenhart (1943), Table II, the one-sided 0.025 lower critical values: R ≤ 6 for
    /// n₁ = n₂ = 10, R ≤ 14 for n₁ = n₂ = 20, R ≤ 3 for n₁ = 4, n₂ = 8.
    #[test]
    fn lower_critical_values_match_swed_and_eisenhart() {
        for (n1, n2, critical) in [(10, 10, 6), (20, 20, 14), (4, 8, 3)] {
            let d = runs_distribution(n1, n2);
            let cdf = |r: usize| d.iter().take(r + 1).sum::<f64>();
            assert!(
                cdf(critical) <= 0.025 && cdf(critical + 1) > 0.025,
                "({n1}, {n2}): P(R ≤ {critical}) = {}, P(R ≤ {}) = {}",
                cdf(critical),
                critical + 1,
                cdf(critical + 1)
            );
        }
    }

    #[test]
    fn the_runs_test_counts_signs_and_sums_sequences() {
        // + + − − − + : 3 runs of n₁ = 3, n₂ = 3 (zeros dropped); E = 1 + 2·9/6 = 4.
        let r = runs_test(&[vec![1.0, 2.0, 0.0, -1.0, -0.5, -2.0, 3.0]]).unwrap();
        assert_eq!((r.runs, r.signs), (3, (3, 3)));
        assert!((r.expected - 4.0).abs() < 1e-12);
        // P(R ≤ 3) for (3, 3): (2 + 8)/20, enumerated.
        let e = enumerated(3, 3);
        assert!((r.p_value - (e[2] + e[3])).abs() < 1e-12, "{}", r.p_value);
        // Two sequences: the distribution of the sum is the convolution, checked by enumerating
        // both at once; a one-signed sequence adds exactly one run.
        let (a, b) = (enumerated(2, 3), enumerated(3, 1));
        let r = runs_test(&[
            vec![1.0, 1.0, -1.0, -1.0, -1.0],
            vec![-1.0, 1.0, 1.0, 1.0],
            vec![5.0, 5.0],
        ])
        .unwrap();
        assert_eq!(r.runs, 2 + 2 + 1);
        let mut want = 0.0;
        for (i, p) in a.iter().enumerate() {
            for (j, q) in b.iter().enumerate() {
                if i + j < r.runs {
                    want += p * q;
                }
            }
        }
        assert!((r.p_value - want).abs() < 1e-12, "{} vs {want}", r.p_value);
        assert!(runs_test(&[vec![1.0, 2.0], vec![-1.0]]).is_none());
    }

    #[test]
    fn the_normal_approximation_takes_over_within_a_thousandth() {
        // At the switch-over size, the exact tail and the continuity-corrected normal one.
        let (n1, n2) = (EXACT_UP_TO / 2, EXACT_UP_TO / 2);
        let d = runs_distribution(n1, n2);
        let n = (n1 + n2) as f64;
        let a = (n1 * n2) as f64;
        let (mean, var) = (
            1.0 + 2.0 * a / n,
            2.0 * a * (2.0 * a - n) / (n * n * (n - 1.0)),
        );
        for z in [-3.0, -2.0, -1.0, 0.0] {
            let r = (mean + z * var.sqrt()).floor() as usize;
            let exact: f64 = d.iter().take(r + 1).sum();
            let normal = Normal::standard().cdf((r as f64 + 0.5 - mean) / var.sqrt());
            assert!(
                (exact - normal).abs() < 1e-3,
                "R = {r}: {exact} vs {normal}"
            );
        }
    }

    /// x = 1, 1, 2, 2, 3, 3 and y = 1, 3, 4, 6, 3, 5 against the least-squares line
    /// ŷ = 5/3 + x, by hand: SS_pe = 2 + 2 + 2 = 6 on 3 dof, SSR = 34/3, so SS_lof = 16/3 on
    /// 3 − 2 = 1 dof and F = (16/3)/2 = 8/3. F(1, 3) is the square of t(3), whose CDF is closed
    /// form: P(F > f) = 1 − (2/π)(θ + sin θ cos θ) with θ = atan(√(f/3)).
    #[test]
    fn lack_of_fit_by_hand() {
        let x = [1.0, 1.0, 2.0, 2.0, 3.0, 3.0];
        let y = [1.0, 3.0, 4.0, 6.0, 3.0, 5.0];
        let r: Vec<f64> = x.iter().zip(&y).map(|(x, y)| 5.0 / 3.0 + x - y).collect();
        let layout = Layout::along("x", &x);
        assert_eq!(layout.levels, vec![0, 0, 1, 1, 2, 2]);
        let l = lack_of_fit(&layout.levels, &r, &[1.0; 6], 2.0).unwrap();
        assert!((l.f - 8.0 / 3.0).abs() < 1e-12, "{}", l.f);
        assert_eq!((l.df_lack, l.df_pure), (1.0, 3));
        let theta = (8.0f64 / 9.0).sqrt().atan();
        let p = 1.0 - 2.0 / std::f64::consts::PI * (theta + theta.sin() * theta.cos());
        assert!((l.p_value - p).abs() < 1e-9, "{} vs {p}", l.p_value);
        // Weights scale both sums alike: the same F.
        let w = lack_of_fit(&layout.levels, &r, &[4.0; 6], 2.0).unwrap();
        assert!((w.f - l.f).abs() < 1e-12);
        // Too few replicates (2 pure-error dof), or no dof left for lack of fit.
        assert!(lack_of_fit(&[0, 0, 1, 1, 2], &r[..5], &[1.0; 5], 2.0).is_none());
        assert!(lack_of_fit(&layout.levels, &r, &[1.0; 6], 2.5).is_none());
    }

    #[test]
    fn holm_adjusts_in_step_down_order() {
        let t = |p| Adequacy {
            dataset: "d".into(),
            test: Test::Runs,
            along: "x".into(),
            n: 10,
            statistic: 3.0,
            expected: Some(5.0),
            df: None,
            p_value: p,
            p_adjusted: p,
            alpha: ALPHA,
            systematic: false,
        };
        // Sorted 0.01, 0.03, 0.04 → 3·0.01, max(0.03, 2·0.03), max(0.06, 0.04).
        let (tests, warnings) = conclude(vec![t(0.01), t(0.04), t(0.03)]);
        let adj: Vec<f64> = tests.iter().map(|t| t.p_adjusted).collect();
        for (a, b) in adj.iter().zip([0.03, 0.06, 0.06]) {
            assert!((a - b).abs() < 1e-12, "{adj:?}");
        }
        assert_eq!(
            tests.iter().map(|t| t.systematic).collect::<Vec<_>>(),
            [true, false, false]
        );
        assert_eq!(warnings.len(), 1);
        assert!(
            warnings[0].contains("3 runs")
                && warnings[0].contains("5.0 expected")
                && warnings[0].contains("p = 0.01, 0.03 after Holm's correction over 3 datasets")
                && warnings[0].contains("intervals understate the error"),
            "{}",
            warnings[0]
        );
    }

    #[test]
    fn leverages_of_a_straight_line() {
        // h_i = 1/n + (x_i − x̄)²/Sxx, summing to 2.
        let x = [0.0, 1.0, 2.0, 4.0, 8.0];
        let jac = nalgebra::DMatrix::from_fn(5, 2, |i, j| if j == 0 { 1.0 } else { x[i] });
        let (mean, sxx) = (3.0, 9.0 + 4.0 + 1.0 + 1.0 + 25.0);
        for (h, x) in leverages(&jac).iter().zip(x) {
            assert!((h - (0.2 + (x - mean) * (x - mean) / sxx)).abs() < 1e-12);
        }
        // A repeated column adds nothing (rank 2 still); a column 10¹² times another still counts.
        let dup = nalgebra::DMatrix::from_fn(5, 3, |i, j| if j == 0 { 1.0 } else { x[i] });
        assert!((leverages(&dup).iter().sum::<f64>() - 2.0).abs() < 1e-9);
        let wide = nalgebra::DMatrix::from_fn(5, 2, |i, j| if j == 0 { 1e-6 } else { 1e6 * x[i] });
        assert!((leverages(&wide).iter().sum::<f64>() - 2.0).abs() < 1e-9);
    }

    #[test]
    fn a_sweep_is_ordered_by_frequency_within_each_amplitude() {
        let csv = "voltage [kV],frequency [Hz],speed [mm/s]\n8,4,1\n7,2,1\n8,1,1\n7,1,1\n8,4,2\n";
        let ds = crate::data::load_bytes(
            Path::new("s.csv"),
            csv.as_bytes(),
            crate::data::Kind::SpeedSweep,
            &Default::default(),
        )
        .unwrap();
        let l = Layout::of(&ds.data, 5).unwrap();
        assert_eq!(l.sequences, vec![vec![2, 0, 4], vec![3, 1]]);
        assert_eq!(l.levels, vec![0, 1, 2, 3, 0]);
        assert!(Layout::of(&ds.data, 4).is_none());
    }

    /// The com-track layout is the snake objective's own: each sequence, read from the block's
    /// observations, is one coordinate's displacement from the trial's first sample, in time
    /// order. Trials are interleaved in the file and times deliberately uneven.
    #[test]
    fn a_com_track_is_ordered_by_time_within_each_trial_and_coordinate() {
        let dir = tempfile::tempdir().unwrap();
        let rows = [
            ("a", 0.0, 10.0, 5.0),
            ("b", 0.0, 100.0, 50.0),
            ("a", 0.1, 11.0, 7.0),
            ("b", 0.2, 103.0, 49.0),
            ("a", 0.3, 15.0, 4.0),
            ("b", 0.5, 104.0, 45.0),
        ];
        let mut csv = String::from("trial,t [s],x [mm],y [mm]\n");
        for (tr, t, x, y) in rows {
            writeln!(csv, "{tr},{t},{x},{y}").unwrap();
        }
        std::fs::write(dir.path().join("track.csv"), csv).unwrap();
        let mut toml = String::from("name = \"t\"\nmodel = \"snake\"\n");
        toml.push_str("[[data]]\nkind = \"com-track\"\npath = \"track.csv\"\n");
        toml.push_str("pressure = 4.5\nfrequency = 0.25\n");
        std::fs::write(dir.path().join("e.toml"), &toml).unwrap();
        let exp = Experiment::read(
            &dir.path().join("e.toml"),
            &crate::robots::registry().catalogue(),
        )
        .unwrap();
        let obj = crate::robots::snake::fit::SnakeObjective::new(&exp).unwrap();
        let b = &crate::fit::Objective::blocks(&obj)[0];
        let l = Layout::of(&b.dataset.data, b.observed.len()).unwrap();
        let seen: Vec<Vec<f64>> = l
            .sequences
            .iter()
            .map(|s| s.iter().map(|&i| (b.observed[i] * 1e3).round()).collect())
            .collect();
        assert_eq!(
            seen,
            vec![
                vec![0.0, 1.0, 5.0],
                vec![0.0, 2.0, -1.0],
                vec![0.0, 3.0, 4.0],
                vec![0.0, -1.0, -5.0]
            ]
        );
        assert_eq!(l.levels, (0..12).collect::<Vec<_>>());
        // The Fréchet objective has one residual a trial: nothing to order.
        toml.push_str("[fit]\nobjective = \"frechet\"\n");
        std::fs::write(dir.path().join("e.toml"), &toml).unwrap();
        let exp = Experiment::read(
            &dir.path().join("e.toml"),
            &crate::robots::registry().catalogue(),
        )
        .unwrap();
        let obj = crate::robots::snake::fit::SnakeObjective::new(&exp).unwrap();
        let b = &crate::fit::Objective::blocks(&obj)[0];
        assert!(Layout::of(&b.dataset.data, b.observed.len()).is_none());
    }

    /// Fits a pull test of `trials` trials over spans 30…50 mm (1-mm steps), force
    /// `22·(s − 38 mm) + q·(s − 38 mm)²` N with q in N/m² plus N(0, 2 mN) noise from `seed`,
    /// through the inchworm's objective and the generic fit (k and rest_span free).
    fn pull_fit(dir: &Path, trials: usize, q: f64, seed: u64) -> crate::fit::FitResult {
        let mut rng = StdRng::seed_from_u64(seed);
        let noise = Gauss::new(0.0, 2.0).unwrap();
        let mut csv = String::from("trial,span [mm],force [mN]\n");
        for tr in 0..trials {
            for i in 0..=20 {
                let d = (30.0 + i as f64 - 38.0) * 1e-3;
                let f = (22.0 * d + q * d * d) * 1e3 + noise.sample(&mut rng);
                writeln!(csv, "{tr},{},{f}", 30 + i).unwrap();
            }
        }
        std::fs::write(dir.join("pull.csv"), csv).unwrap();
        let toml = "name = \"p\"\nmodel = \"inchworm\"\n[[data]]\nkind = \"force-span\"\n\
                    path = \"pull.csv\"\n[params]\nk = { value = 20.0, min = 1.0, max = 200.0 }\n\
                    rest_span = { value = 35.0, min = 5.0, max = 200.0 }\n";
        std::fs::write(dir.join("e.toml"), toml).unwrap();
        let exp =
            Experiment::read(&dir.join("e.toml"), &crate::robots::registry().catalogue()).unwrap();
        let obj = crate::robots::inchworm::fit::InchwormObjective::new(&exp).unwrap();
        crate::fit::run(&exp, &obj, &|_| {}).unwrap().result
    }

    /// A linear spring fitted to a pull test whose force is quadratic in the span (q = 300 N/m²:
    /// 19 mN at the ends against 2 mN noise) is flagged, by the runs test on one trial and by
    /// the lack-of-fit F test on two (replicated spans); the same spring on linear data is not.
    /// Measured over seeds 0…999: the linear data were flagged 2.1 % of the time with one trial
    /// (median p 0.68) and 4.9 % with two (median p 0.49), against the level of 5 %; the
    /// quadratic data 100 % of the time with either. Seed 0 is typical: p = 0.68 and 0.48 on
    /// the linear data.
    #[test]
    fn a_linear_spring_on_quadratic_pull_data_is_flagged_and_on_linear_data_not() {
        let dir = tempfile::tempdir().unwrap();
        for (trials, test) in [(1, Test::Runs), (2, Test::LackOfFit)] {
            let wrong = pull_fit(dir.path(), trials, 300.0, 0);
            let a = &wrong.adequacy[0];
            assert_eq!(a.test, test, "{a:?}");
            assert!(a.systematic, "{a:?}");
            let w = wrong
                .warnings
                .iter()
                .find(|w| w.contains("systematic along span"));
            assert!(
                w.is_some_and(|w| w.starts_with("pull.csv: ")),
                "{:?}",
                wrong.warnings
            );
            let right = pull_fit(dir.path(), trials, 0.0, 0);
            let a = &right.adequacy[0];
            assert_eq!(a.test, test, "{a:?}");
            assert!(!a.systematic, "{a:?}");
            assert!(!right.warnings.iter().any(|w| w.contains("systematic")));
        }
    }

    /// Fits a free-bending test of 30 curvatures 1…30 1/m (one trial) with pressure `law(κ)` kPa
    /// plus N(0, 0.5 kPa) noise from `seed`, through the rolling model's cubic fit.
    fn bending_fit(dir: &Path, law: fn(f64) -> f64, seed: u64) -> crate::fit::FitResult {
        let mut rng = StdRng::seed_from_u64(seed);
        let noise = Gauss::new(0.0, 0.5).unwrap();
        let mut csv = String::from("pressure [kPa],curvature [1/m]\n");
        for i in 1..=30 {
            let k = i as f64;
            writeln!(csv, "{},{k}", law(k) + noise.sample(&mut rng)).unwrap();
        }
        std::fs::write(dir.join("fb.csv"), csv).unwrap();
        let toml = "name = \"b\"\nmodel = \"rolling\"\n[[data]]\nkind = \"free-bending\"\n\
                    path = \"fb.csv\"\n[params]\nc0 = { value = 0.0 }\nc1 = { value = 3.0 }\n\
                    c2 = { value = -50.0 }\nc3 = { value = 1000.0 }\n";
        std::fs::write(dir.join("e.toml"), toml).unwrap();
        let exp =
            Experiment::read(&dir.join("e.toml"), &crate::robots::registry().catalogue()).unwrap();
        crate::robots::rolling::bending_fit::fit(&exp)
            .unwrap()
            .result
    }

    /// A monotone cubic.
    fn cubic(k: f64) -> f64 {
        5.0 + 2.0 * k - 0.08 * k * k + 0.0015 * k * k * k
    }

    /// A pressure that jumps by 10 kPa over a few 1/m around κ = 12 and is flat elsewhere (a
    /// snap-through): increasing, but no cubic follows it.
    fn step(k: f64) -> f64 {
        10.0 + 5.0 * ((k - 12.0) / 1.5).tanh() + 0.1 * k
    }

    /// The monotone cubic fitted to a snap-through is flagged; fitted to a cubic, not. Measured
    /// over seeds 0…999: the cubic data were flagged 0.8 % of the time (median p 0.72; the
    /// level is 5 %, and the residuals of a 4-parameter fit to 30 points alternate a little
    /// more than independent noise would, which makes the one-sided test conservative), the
    /// snap-through 99.9 % (median p 1.3e-4). Seed 7 is typical: p = 0.58 on the cubic.
    #[test]
    fn the_cubic_on_a_snap_through_is_flagged_and_on_a_cubic_not() {
        let dir = tempfile::tempdir().unwrap();
        let wrong = bending_fit(dir.path(), step, 7);
        let a = &wrong.adequacy[0];
        assert_eq!((a.test, a.along.as_str()), (Test::Runs, "curvature"));
        assert!(a.systematic, "{a:?}");
        assert!(
            wrong
                .warnings
                .iter()
                .any(|w| w.starts_with("fb.csv: residuals are systematic along curvature")),
            "{:?}",
            wrong.warnings
        );
        let right = bending_fit(dir.path(), cubic, 7);
        let a = &right.adequacy[0];
        assert!(!a.systematic, "{a:?}");
        assert!(!right.warnings.iter().any(|w| w.contains("systematic")));
    }
}
