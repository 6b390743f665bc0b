//! The search every actuation problem uses: a parallel grid over a box of three schedule
//! variables, then the shared bounded Nelder–Mead ([`crate::numeric::nelder_mead`]) from the best
//! three grid points in box-normalised coordinates.
//!
//! Why grid first: the objectives (a ratchet's steady speed, a snake's mean speed) are only
//! piecewise smooth — stick–slip regimes switch inside the box — so a local method from one start
//! stalls on a kink or in a regime's local optimum; the grid also is the speed map the reports
//! draw. A variable whose bounds coincide is fixed and not searched.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::numeric::nelder_mead::{minimise, Counter, Failure, Options};

/// The objective: value to maximise and the constraint violation (> 0 = infeasible) at `x`.
pub type Objective<'a> = dyn Fn([f64; 3]) -> Result<(f64, f64)> + Sync + 'a;

/// The answer of [`maximise`].
#[derive(Debug, Clone)]
pub struct Maximum {
    /// The best feasible point.
    pub x: [f64; 3],
    /// Its value.
    pub value: f64,
    /// Objective evaluations.
    pub evaluations: usize,
    /// The grid's axes.
    pub axes: [Vec<f64>; 3],
    /// Grid values (NaN where infeasible), index `(i0·n1 + i1)·n2 + i2`.
    pub values: Vec<f64>,
}

impl Maximum {
    /// The grid values over axes 0 and 1 at the axis-2 node nearest the optimum:
    /// `map[i0][i1]` (a speed map).
    pub fn slice01(&self) -> Vec<Vec<f64>> {
        let [a0, a1, a2] = &self.axes;
        let k = a2
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - self.x[2]).abs().total_cmp(&(b.1 - self.x[2]).abs()))
            .map_or(0, |(i, _)| i);
        (0..a0.len())
            .map(|i| {
                (0..a1.len())
                    .map(|j| self.values[(i * a1.len() + j) * a2.len() + k])
                    .collect()
            })
            .collect()
    }
}

/// `n` points from `lo` to `hi` inclusive (one point when the range is empty).
pub fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if n <= 1 || hi <= lo {
        return vec![lo];
    }
    (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect()
}

/// Maximises `f` over the box `[lo, hi]` with `grid` nodes per axis, then refines.
///
/// `progress` is called with the number of grid points evaluated so far.
///
/// # Errors
/// The errors of `f`; [`Error::Invalid`] when no grid point is feasible.
pub fn maximise(
    lo: [f64; 3],
    hi: [f64; 3],
    grid: [usize; 3],
    f: &Objective,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Maximum> {
    let axes = [
        linspace(lo[0], hi[0], grid[0]),
        linspace(lo[1], hi[1], grid[1]),
        linspace(lo[2], hi[2], grid[2]),
    ];
    let points: Vec<[f64; 3]> = axes[0]
        .iter()
        .flat_map(|&a| {
            let axes = &axes;
            axes[1]
                .iter()
                .flat_map(move |&b| axes[2].iter().map(move |&c| [a, b, c]))
        })
        .collect();
    let free: Vec<usize> = (0..3).filter(|&i| hi[i] > lo[i]).collect();
    // The point at normalised coordinates `u` (inside the box) of the free variables, the fixed
    // ones at their bound.
    let at = |u: &[f64]| {
        let mut x = lo;
        for (k, &i) in free.iter().enumerate() {
            x[i] = lo[i] + (hi[i] - lo[i]) * u[k];
        }
        x
    };
    let counter = Counter::new();
    let done = std::sync::atomic::AtomicU64::new(0);
    let scored = points
        .par_iter()
        .map(|x| {
            let r = counter.evaluate(|| f(*x));
            progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
            r.map(|(v, over)| if over > 0.0 { f64::NAN } else { v })
        })
        .collect::<Result<Vec<f64>>>()?;
    let mut ranked: Vec<usize> = (0..points.len())
        .filter(|&i| scored[i].is_finite())
        .collect();
    if ranked.is_empty() {
        return Err(Error::Invalid(
            "no point of the search box satisfies the constraints".into(),
        ));
    }
    ranked.sort_by(|&a, &b| scored[b].total_cmp(&scored[a]).then(a.cmp(&b)));
    let (mut best, mut best_v) = (points[ranked[0]], scored[ranked[0]]);
    if !free.is_empty() {
        // A violation costs far more than any gain, 1e3 per unit; a step outside the box 1 per
        // unit of normalised distance. A failed evaluation is the search's error.
        let cost = |u: &[f64]| -> Result<f64> {
            let (v, over) = f(at(u))?;
            Ok(-v + over * 1e3)
        };
        let options = Options {
            step: 0.03,
            sd_tolerance: 1e-7,
            max_iters: 150,
            outside_weight: 1.0,
            failure: Failure::Abort,
            budget: None,
        };
        for &i in ranked.iter().take(3) {
            let x = points[i];
            let u0: Vec<f64> = free
                .iter()
                .map(|&k| (x[k] - lo[k]) / (hi[k] - lo[k]))
                .collect();
            let run = minimise(&cost, &counter, &u0, &options)?;
            if let Some(u) = run.best {
                let x = at(&u);
                let (v, over) = counter.evaluate(|| f(x))?;
                if over <= 0.0 && v > best_v {
                    (best, best_v) = (x, v);
                }
            }
        }
    }
    Ok(Maximum {
        x: best,
        value: best_v,
        evaluations: counter.evaluations(),
        axes,
        values: scored,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_constrained_maximum_off_the_grid() {
        // Maximise −(x−0.37)² − (y−0.61)² subject to x + y ≤ 0.9: the optimum is the projection
        // of (0.37, 0.61) onto the line, (0.33, 0.57); the third variable is fixed.
        let f = |x: [f64; 3]| -> Result<(f64, f64)> {
            Ok((
                -(x[0] - 0.37).powi(2) - (x[1] - 0.61).powi(2),
                (x[0] + x[1] - 0.9).max(0.0),
            ))
        };
        let m = maximise([0.0, 0.0, 2.0], [1.0, 1.0, 2.0], [11, 11, 1], &f, &|_| {}).unwrap();
        assert!(
            (m.x[0] - 0.33).abs() < 2e-3 && (m.x[1] - 0.57).abs() < 2e-3,
            "{:?}",
            m.x
        );
        assert_eq!(m.x[2], 2.0);
        assert_eq!(m.slice01().len(), 11);
        // Infeasible grid points are NaN in the map.
        assert!(m.values[10 * 11 + 10].is_nan());
    }

    #[test]
    fn an_empty_feasible_set_is_an_error() {
        let f = |_: [f64; 3]| -> Result<(f64, f64)> { Ok((1.0, 1.0)) };
        assert!(maximise([0.0; 3], [1.0; 3], [3, 3, 3], &f, &|_| {}).is_err());
    }
}
