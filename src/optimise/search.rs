//! The search every grid-searched actuation problem uses: a parallel grid over a box of three
//! named drive variables ([`Space`], [`Grid`]), then the shared bounded Nelder–Mead
//! ([`crate::numeric::nelder_mead`]) from the best three grid points in box-normalised
//! coordinates. The two stages are separate calls ([`Grid::evaluate`], [`Grid::maximise`]) so
//! that the grid can be evaluated in shards on other machines and refined once
//! ([`crate::optimise::shard`]).
//!
//! Why grid first: the objectives (a ratchet's steady speed, a snake's mean speed) are only
//! piecewise smooth — stick–slip regimes switch inside the box — so a local method from one start
//! stalls on a kink or in a regime's local optimum; the grid also is the speed map the reports
//! draw. A variable whose bounds coincide is fixed and not searched.
//!
//! Points are read by name ([`Point::get`]): an objective builds its drive from
//! `x.get("frequency")`, never from a position, so reordering a box cannot swap two variables.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::numeric::nelder_mead::{minimise, Counter, Failure, Options};
use crate::optimise::shard::{Design, Evaluated};

/// One variable of a search box: its name (as the result's drive names it) and its bounds, in
/// the units the objective takes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Var {
    /// The name.
    pub name: &'static str,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound (equal to `lo`: the variable is fixed).
    pub hi: f64,
}

impl Var {
    /// The variable `name` in `[lo, hi]`.
    pub fn new(name: &'static str, (lo, hi): (f64, f64)) -> Var {
        Var { name, lo, hi }
    }
}

/// A box of named variables, in the order of the grid's axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Space {
    vars: Vec<Var>,
}

impl Space {
    /// The box of `vars`, in this order.
    pub fn new(vars: Vec<Var>) -> Space {
        Space { vars }
    }

    /// The variables, in order.
    pub fn vars(&self) -> &[Var] {
        &self.vars
    }

    /// The variable `name`.
    ///
    /// # Errors
    /// [`Error::Invalid`] when the box has no such variable.
    pub fn var(&self, name: &str) -> Result<Var> {
        self.vars
            .iter()
            .find(|v| v.name == name)
            .copied()
            .ok_or_else(|| unknown(name, self.vars.iter().map(|v| v.name)))
    }

    /// The point with values `x`, one per variable in order.
    pub fn point(&self, x: Vec<f64>) -> Point {
        Point {
            names: self.vars.iter().map(|v| v.name).collect(),
            x,
        }
    }

    /// The point at the lower bounds.
    pub fn lower(&self) -> Point {
        self.point(self.vars.iter().map(|v| v.lo).collect())
    }

    /// The point at box-normalised coordinates `u` (0 at `lo`, 1 at `hi`), one per variable.
    pub fn at_unit(&self, u: &[f64]) -> Point {
        self.point(
            self.vars
                .iter()
                .zip(u)
                .map(|(v, &u)| v.lo + (v.hi - v.lo) * u)
                .collect(),
        )
    }

    /// `x` with every variable clamped into its bounds.
    pub fn clamp(&self, x: &Point) -> Point {
        self.point(
            self.vars
                .iter()
                .zip(&x.x)
                .map(|(v, &xi)| xi.clamp(v.lo, v.hi))
                .collect(),
        )
    }

    /// Positions of the variables that are free (`hi > lo`).
    pub fn free(&self) -> Vec<usize> {
        (0..self.vars.len())
            .filter(|&i| self.vars[i].hi > self.vars[i].lo)
            .collect()
    }
}

/// A point of a [`Space`], read by name.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    names: Vec<&'static str>,
    x: Vec<f64>,
}

impl Point {
    /// The value of variable `name`.
    ///
    /// # Errors
    /// [`Error::Invalid`] when the point has no such variable.
    pub fn get(&self, name: &str) -> Result<f64> {
        self.names
            .iter()
            .position(|n| *n == name)
            .map(|i| self.x[i])
            .ok_or_else(|| unknown(name, self.names.iter().copied()))
    }

    /// Sets variable `name` to `value`.
    ///
    /// # Errors
    /// [`Error::Invalid`] when the point has no such variable.
    pub fn set(&mut self, name: &str, value: f64) -> Result<()> {
        match self.names.iter().position(|n| *n == name) {
            Some(i) => {
                self.x[i] = value;
                Ok(())
            }
            None => Err(unknown(name, self.names.iter().copied())),
        }
    }

    /// The values, in the order of the space's variables.
    pub fn values(&self) -> &[f64] {
        &self.x
    }

    /// Names and values, in order.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, f64)> + '_ {
        self.names.iter().copied().zip(self.x.iter().copied())
    }
}

/// The error for a variable a box does not have: a programming error of the caller, reported
/// rather than panicking.
fn unknown<'a>(name: &str, known: impl Iterator<Item = &'a str>) -> Error {
    Error::Invalid(format!(
        "no search variable `{name}` (the box has: {})",
        known.collect::<Vec<_>>().join(", ")
    ))
}

/// The objective: value to maximise and the constraint violation (> 0 = infeasible) at `x`.
pub type Objective<'a> = dyn Fn(&Point) -> Result<(f64, f64)> + Sync + 'a;

/// The answer of [`Grid::maximise`].
#[derive(Debug, Clone)]
pub struct Maximum {
    /// The best feasible point.
    pub x: Point,
    /// Its value.
    pub value: f64,
    /// Objective evaluations.
    pub evaluations: usize,
    /// The grid's axes, one per variable of the box.
    pub axes: [Vec<f64>; 3],
    /// Grid values (NaN where infeasible), index `(i0·n1 + i1)·n2 + i2`.
    pub values: Vec<f64>,
}

impl Maximum {
    /// The grid values over the first two variables at the third's node nearest the optimum:
    /// `map[i0][i1]` (a speed map).
    pub fn slice01(&self) -> Vec<Vec<f64>> {
        let [a0, a1, a2] = &self.axes;
        let x2 = self.x.values()[2];
        let k = a2
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - x2).abs().total_cmp(&(b.1 - x2).abs()))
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

/// What the grid keeps of one point: the objective's value and violation (the first two), then
/// whatever else the robot's report draws there (the snake's heading drift).
pub type Record<'a> = dyn Fn(&Point) -> Result<Vec<f64>> + Sync + 'a;

/// The grid of a search over a box of three variables: its axes and its points, flattened as
/// `(i0·n1 + i1)·n2 + i2` — the design that `sorofit sweep` shards
/// ([`crate::optimise::shard`]). A search is [`Grid::evaluate`] at every point, then
/// [`Grid::maximise`]; a sharded one evaluates the points in slices first.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    space: Space,
    axes: [Vec<f64>; 3],
}

impl Grid {
    /// The grid over `space` with `nodes` nodes along each variable, in the box's order (one
    /// along a fixed variable).
    ///
    /// # Errors
    /// [`Error::Invalid`] when the box has not three variables.
    pub fn new(space: &Space, nodes: [usize; 3]) -> Result<Grid> {
        let [v0, v1, v2] = space.vars() else {
            return Err(Error::Invalid(format!(
                "the grid search takes three variables, got {}",
                space.vars().len()
            )));
        };
        Ok(Grid {
            space: space.clone(),
            axes: [
                linspace(v0.lo, v0.hi, nodes[0]),
                linspace(v1.lo, v1.hi, nodes[1]),
                linspace(v2.lo, v2.hi, nodes[2]),
            ],
        })
    }

    /// Its points.
    pub fn len(&self) -> usize {
        self.axes.iter().map(Vec::len).product()
    }

    /// Whether it has no point (never: every axis has one at least).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The point at flattened index `k`.
    pub fn point(&self, k: usize) -> Point {
        let [a0, a1, a2] = &self.axes;
        let (n1, n2) = (a1.len(), a2.len());
        self.space
            .point(vec![a0[k / (n1 * n2)], a1[k / n2 % n1], a2[k % n2]])
    }

    /// `record` at the points `indices`, in parallel; `progress` is called with the number
    /// done so far.
    ///
    /// # Errors
    /// The errors of `record` (the first in index order).
    pub fn evaluate(
        &self,
        indices: &[usize],
        record: &Record,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Vec<Evaluated>> {
        let done = std::sync::atomic::AtomicU64::new(0);
        indices
            .par_iter()
            .map(|&k| {
                let r = record(&self.point(k));
                progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
                r.map(Some)
            })
            .collect()
    }

    /// Refines from the evaluated grid `design` (every point's record, [`Grid::evaluate`]):
    /// Nelder–Mead on `f` from the best three feasible points. The answer's evaluations count
    /// the grid's; `progress` is called with the refinement's so far.
    ///
    /// # Errors
    /// The errors of `f`; [`Error::Invalid`] when `design` is not this grid's (another size, a
    /// point without its value and violation) or no grid point is feasible.
    pub fn maximise(
        &self,
        design: &Design,
        f: &Objective,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Maximum> {
        if design.points.len() != self.len() {
            return Err(Error::Invalid(format!(
                "the design has {} points, the grid {}",
                design.points.len(),
                self.len()
            )));
        }
        let scored = design
            .points
            .iter()
            .enumerate()
            .map(|(k, r)| match r.as_deref() {
                Some([v, over, ..]) => Ok(if *over > 0.0 { f64::NAN } else { *v }),
                _ => Err(Error::Invalid(format!(
                    "grid point {k} has no value and violation: {r:?}"
                ))),
            })
            .collect::<Result<Vec<f64>>>()?;
        let space = &self.space;
        let vars = space.vars();
        let free = space.free();
        // The point at normalised coordinates `u` (inside the box) of the free variables, the
        // fixed ones at their bound.
        let at = |u: &[f64]| {
            let mut x = space.lower();
            for (k, &i) in free.iter().enumerate() {
                x.x[i] = vars[i].lo + (vars[i].hi - vars[i].lo) * u[k];
            }
            x
        };
        let told = |n: usize| progress(n as u64);
        let counter = Counter::with_progress(&told);
        let mut ranked: Vec<usize> = (0..scored.len())
            .filter(|&i| scored[i].is_finite())
            .collect();
        if ranked.is_empty() {
            return Err(Error::Invalid(
                "no point of the search box satisfies the constraints".into(),
            ));
        }
        ranked.sort_by(|&a, &b| scored[b].total_cmp(&scored[a]).then(a.cmp(&b)));
        let (mut best, mut best_v) = (self.point(ranked[0]), scored[ranked[0]]);
        if !free.is_empty() {
            // A violation costs far more than any gain, 1e3 per unit; a step outside the box 1
            // per unit of normalised distance. A failed evaluation is the search's error.
            let cost = |u: &[f64]| -> Result<f64> {
                let (v, over) = f(&at(u))?;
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
                let x = self.point(i).x;
                let u0: Vec<f64> = free
                    .iter()
                    .map(|&k| (x[k] - vars[k].lo) / (vars[k].hi - vars[k].lo))
                    .collect();
                let run = minimise(&cost, &counter, &u0, &options)?;
                if let Some(u) = run.best {
                    let x = at(&u);
                    let (v, over) = counter.evaluate(|| f(&x))?;
                    if over <= 0.0 && v > best_v {
                        (best, best_v) = (x, v);
                    }
                }
            }
        }
        Ok(Maximum {
            x: best,
            value: best_v,
            evaluations: self.len() + counter.evaluations(),
            axes: self.axes.clone(),
            values: scored,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The whole search: the grid evaluated at every point, then refined.
    fn maximise(space: &Space, nodes: [usize; 3], f: &Objective) -> Result<Maximum> {
        let grid = Grid::new(space, nodes)?;
        let all: Vec<usize> = (0..grid.len()).collect();
        let record = |x: &Point| f(x).map(|(v, over)| vec![v, over]);
        let points = grid.evaluate(&all, &record, &|_| {})?;
        grid.maximise(
            &Design {
                points,
                elapsed_s: 0.0,
            },
            f,
            &|_| {},
        )
    }

    fn space(lo: [f64; 3], hi: [f64; 3]) -> Space {
        Space::new(
            ["x", "y", "z"]
                .iter()
                .enumerate()
                .map(|(i, n)| Var::new(n, (lo[i], hi[i])))
                .collect(),
        )
    }

    #[test]
    fn finds_a_constrained_maximum_off_the_grid() {
        // Maximise −(x−0.37)² − (y−0.61)² subject to x + y ≤ 0.9: the optimum is the projection
        // of (0.37, 0.61) onto the line, (0.33, 0.57); the third variable is fixed.
        let f = |p: &Point| -> Result<(f64, f64)> {
            let (x, y) = (p.get("x")?, p.get("y")?);
            Ok((
                -(x - 0.37).powi(2) - (y - 0.61).powi(2),
                (x + y - 0.9).max(0.0),
            ))
        };
        let s = space([0.0, 0.0, 2.0], [1.0, 1.0, 2.0]);
        let m = maximise(&s, [11, 11, 1], &f).unwrap();
        let (x, y) = (m.x.get("x").unwrap(), m.x.get("y").unwrap());
        assert!(
            (x - 0.33).abs() < 2e-3 && (y - 0.57).abs() < 2e-3,
            "{:?}",
            m.x
        );
        assert_eq!(m.x.get("z").unwrap(), 2.0);
        assert_eq!(m.slice01().len(), 11);
        // Infeasible grid points are NaN in the map.
        assert!(m.values[10 * 11 + 10].is_nan());
    }

    #[test]
    fn an_empty_feasible_set_is_an_error() {
        let f = |_: &Point| -> Result<(f64, f64)> { Ok((1.0, 1.0)) };
        assert!(maximise(&space([0.0; 3], [1.0; 3]), [3, 3, 3], &f).is_err());
    }

    #[test]
    fn points_are_read_by_name() {
        let s = space([0.0, 1.0, 2.0], [1.0, 3.0, 2.0]);
        let mut p = s.at_unit(&[0.5, 0.5, 0.0]);
        assert_eq!((p.get("x").unwrap(), p.get("y").unwrap()), (0.5, 2.0));
        p.set("z", 7.0).unwrap();
        assert_eq!(s.clamp(&p).get("z").unwrap(), 2.0);
        assert!(p.get("w").unwrap_err().to_string().contains("`w`"));
        assert_eq!(s.free(), vec![0, 1]);
        let only_two = Space::new(s.vars()[..2].to_vec());
        let f = |_: &Point| -> Result<(f64, f64)> { Ok((1.0, 0.0)) };
        assert!(maximise(&only_two, [3, 3, 3], &f).is_err());
    }
}
