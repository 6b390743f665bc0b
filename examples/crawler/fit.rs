//! The crawler's residuals for sorofit's least-squares route, mirroring the inchworm's
//! (`sorofit::fit::inchworm`): a pull test pins `k` and `rest_span`, speed sweeps at several
//! pressures pin `gain` and `tau` (the shape of speed against frequency) and the friction
//! (the loss `(F_f + F_h)/k` grows with frequency as `f·loss`, independently of pressure).
//!
//! Only the *sum* of the feet's friction reaches the speed (module doc of [`crate::model`]), so
//! an experiment frees one coefficient and fixes the other at a separate measurement (a tilt
//! test).

use sorofit::data::{Amplitude, Data, Kind};
use sorofit::error::{Error, Result};
use sorofit::experiment::Experiment;
use sorofit::fit::lsq::EvalError;
use sorofit::fit::{load_datasets, Block, Objective, SigmaSource};
use sorofit::params::ParamSet;

use crate::model::{Crawler, Drive};

/// What one block compares.
#[derive(Debug, Clone)]
enum Target {
    /// Spans (m) of a pull test.
    Pull { span: Vec<f64> },
    /// Drives of a speed sweep.
    Sweep { drives: Vec<Drive> },
}

/// The crawler's objective over an experiment's datasets.
#[derive(Debug, Clone)]
pub struct CrawlerObjective {
    blocks: Vec<Block>,
    targets: Vec<Target>,
    notes: Vec<String>,
}

impl CrawlerObjective {
    /// Loads and checks the experiment's datasets.
    ///
    /// # Errors
    /// Loader errors; [`Error::Config`] for a sweep driven by voltage; too few rows.
    pub fn new(exp: &Experiment) -> Result<Self> {
        let sets = load_datasets(exp, &[Kind::ForceSpan, Kind::SpeedSweep])?;
        let mut blocks = Vec::new();
        let mut targets = Vec::new();
        for (i, (spec, ds)) in exp.data.iter().zip(sets).enumerate() {
            let sweep = spec.kind == Kind::SpeedSweep;
            spec.check_keys(&exp.path, if sweep { &["duty"] } else { &[] })?;
            // A given `sigma` is every point's noise; otherwise each block's noise is estimated
            // from its own residuals (the route's two passes).
            let (sigma, source) = match spec.sigma {
                Some(s) => (s, SigmaSource::Given),
                None => (1.0, SigmaSource::Estimated),
            };
            let (observed, target, unit) = match &ds.data {
                Data::ForceSpan(fs) => {
                    ds.require_rows(2, "a force–span fit (slope and intercept)")?;
                    let target = Target::Pull {
                        span: fs.span.clone(),
                    };
                    (fs.force.clone(), target, ("mN", 1e-3))
                }
                Data::SpeedSweep(sw) => {
                    if sw.amplitude_kind != Amplitude::Pressure {
                        return Err(Error::Config {
                            path: exp.path.clone(),
                            key: format!("data[{i}]"),
                            message: format!(
                                "{}: the crawler is driven by pressure; this sweep's amplitude \
                                 is a voltage",
                                spec.path.display()
                            ),
                        });
                    }
                    ds.require_rows(3, "a speed-sweep fit")?;
                    let duty = spec.get("duty").unwrap_or(0.5);
                    let drives = sw
                        .amplitude
                        .iter()
                        .zip(&sw.frequency)
                        .map(|(p, f)| Drive::new(*p, *f, duty))
                        .collect::<Result<Vec<_>>>()?;
                    (sw.speed.clone(), Target::Sweep { drives }, ("mm/s", 1e-3))
                }
                _ => {
                    return Err(Error::Invalid(format!(
                        "{}: the crawler uses only force-span and speed-sweep data",
                        spec.path.display()
                    )))
                }
            };
            blocks.push(Block {
                spec: spec.clone(),
                dataset: ds,
                point_sigma: vec![sigma; observed.len()],
                source,
                unit,
                observed,
            });
            targets.push(target);
        }
        // Both coefficients free and neither pinned by a prior: only their sum is determined.
        let pinned = |name: &str| {
            exp.params.param(name).is_ok_and(|p| !p.vary)
                || exp.priors.iter().any(|q| q.name == name)
        };
        let notes = if pinned("mu_front") || pinned("mu_hind") {
            Vec::new()
        } else {
            vec![
                "mu_front and mu_hind are both free: speed sees only their sum, so fix one or \
                 give it a prior"
                    .into(),
            ]
        };
        Ok(CrawlerObjective {
            blocks,
            targets,
            notes,
        })
    }
}

impl Objective for CrawlerObjective {
    fn blocks(&self) -> &[Block] {
        &self.blocks
    }

    fn notes(&self) -> Vec<String> {
        self.notes.clone()
    }

    fn raw_residuals(&self, p: &ParamSet, out: &mut [f64]) -> std::result::Result<(), EvalError> {
        let model = Crawler::from_params(p).map_err(|e| EvalError(e.to_string()))?;
        let mut i = 0;
        for (b, t) in self.blocks.iter().zip(&self.targets) {
            let dst = &mut out[i..i + b.observed.len()];
            match t {
                Target::Pull { span } => {
                    for ((r, s), f) in dst.iter_mut().zip(span).zip(&b.observed) {
                        *r = model.k * (s - model.rest_span) - f;
                    }
                }
                Target::Sweep { drives } => {
                    for ((r, d), v) in dst.iter_mut().zip(drives).zip(&b.observed) {
                        *r = model.steady_speed(d) - v;
                    }
                }
            }
            i += b.observed.len();
        }
        Ok(())
    }
}
