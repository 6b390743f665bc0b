//! Experiment files: which model, which datasets, which parameters to fit.
//!
//! ```toml
//! name = "inchworm"
//! model = "inchworm"
//! seed = 1
//! [[data]]
//! kind = "force-span"
//! path = "../datasets/inchworm/force_span.csv"
//! [[data]]
//! kind = "speed-sweep"
//! path = "../datasets/inchworm/speed_sweep.csv"
//! [params]            # values in the unit `sorofit models` reports; omitted = default, fixed
//! k = { value = 20.0, min = 1.0, max = 200.0 }
//! friction = { value = 0.09, vary = false }
//! ```
//!
//! A parameter given as a table is free unless it says `vary = false`; a bare number fixes it at
//! that value. Paths are relative to the experiment file. Every key is checked: an unknown key, an
//! unknown parameter, a wrong type, min > max, a bound that is not finite or lies outside the
//! model's range, min = max on a free parameter, or a value outside its bounds is an error that
//! names the key (`params.k.min`), so a typo never silently falls back to a default. A dataset
//! listed twice with the same settings is refused (it would count twice). `sigma` is either
//! `"3 mN"` (any unit of the observed quantity's dimension, [`sigma_column`]) or a bare number in
//! the unit of that column of the data file.
//!
//! The file is read and walked by the helpers of the private `config` module, shared with the
//! optimisation problem files.

use std::path::{Path, PathBuf};

use crate::config::{boolean, cfg, number, only_keys, read_table, string};
use crate::data::{self, Dataset, Kind, LoadOptions};
use crate::error::{Error, Result};
use crate::params::{Catalogue, ParamSet};
use crate::units::{did_you_mean, parse_unit, split_quantity, Dimension};

/// One dataset entry of an experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct DataSpec {
    /// The data kind (`kind = "speed-sweep"`).
    pub kind: Kind,
    /// The path as written in the file (relative to it), for provenance.
    pub path_as_written: String,
    /// The resolved path.
    pub path: PathBuf,
    /// Parse numbers with a decimal comma.
    pub decimal_comma: bool,
    /// The measurement noise of the dataset's observed quantity (SI), when the user knows it;
    /// otherwise estimated. Written `sigma = "3 mN"` with a unit of the observed quantity's
    /// dimension ([`sigma_column`]), or as a bare number in the unit of that column of the data
    /// file.
    pub sigma: Option<f64>,
    /// Position of the entry in the file (`data[index]` in messages).
    pub index: usize,
    /// Model-specific numeric settings of the dataset (the inchworm's `duty`, the snake's
    /// `pressure` and `frequency`, the rolling robot's `slope`), checked by the model's objective
    /// through [`DataSpec::check_keys`], so a typo is still an error that names the key.
    pub extra: Vec<(String, f64)>,
    /// A dataset held in memory that stands in for the file: a synthetic replicate drawn from a
    /// fit (`sorofit validate`), refitted with everything else of the experiment unchanged.
    pub replicate: Option<std::sync::Arc<Dataset>>,
}

impl DataSpec {
    /// Loads the dataset (or returns its in-memory [`DataSpec::replicate`]), naming this entry of
    /// `experiment` in any error (`fits/x.toml: data[2].path: datasets/x.csv:12:3: …`), so a bad
    /// cell points at both files.
    ///
    /// # Errors
    /// The errors of [`data::load`], wrapped in [`Error::Config`] with the key `data[i].path`.
    pub fn load(&self, experiment: &Path) -> Result<Dataset> {
        if let Some(d) = &self.replicate {
            return Ok(Dataset::clone(d));
        }
        data::load(&self.path, self.kind, &Experiment::load_options(self)).map_err(|e| {
            cfg(
                experiment,
                format!("data[{}].path", self.index),
                e.to_string(),
            )
        })
    }

    /// The model-specific setting `key`, if given.
    pub fn get(&self, key: &str) -> Option<f64> {
        self.extra.iter().find(|(k, _)| k == key).map(|(_, v)| *v)
    }

    /// Checks that every model-specific setting is one the model knows.
    ///
    /// # Errors
    /// [`Error::Config`] naming `data[i].KEY` and the keys the model accepts.
    pub fn check_keys(&self, experiment: &Path, allowed: &[&str]) -> Result<()> {
        match self
            .extra
            .iter()
            .find(|(k, _)| !allowed.contains(&k.as_str()))
        {
            Some((k, _)) => Err(cfg(
                experiment,
                format!("data[{}].{k}", self.index),
                format!(
                    "unknown key for this model (expected kind, path, decimal_comma, sigma{}{})",
                    if allowed.is_empty() { "" } else { ", " },
                    allowed.join(", ")
                ),
            )),
            None => Ok(()),
        }
    }

    /// The model-specific setting `key`, required.
    ///
    /// # Errors
    /// [`Error::Config`] naming `data[i].KEY` when it is missing.
    pub fn require(&self, experiment: &Path, key: &str, what: &str) -> Result<f64> {
        self.get(key).ok_or_else(|| {
            cfg(
                experiment,
                format!("data[{}].{key}", self.index),
                format!("missing: {what}"),
            )
        })
    }
}

/// An independent measurement of a parameter (a friction pull test, a datasheet value), added
/// to the fit as the residual `(value − mean)/sd`. Numbers SI.
#[derive(Debug, Clone, PartialEq)]
pub struct Prior {
    /// The parameter.
    pub name: &'static str,
    /// Measured value.
    pub mean: f64,
    /// Its standard deviation.
    pub sd: f64,
}

/// How CoM tracks are compared with the model (`[fit] objective`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TrackObjective {
    /// Frame by frame: two residuals (x, y) a frame, in mm (`"lsq"`, the default).
    #[default]
    LeastSquares,
    /// One residual a trial: the discrete Fréchet distance between the simulated and measured
    /// paths, normalised by the measured path's bounding-box diagonal (`"frechet"`). Insensitive
    /// to timing, as a comparison of path shapes should be; its intervals rest on a linearisation
    /// of a min–max, so they are indicative only.
    Frechet,
}

/// Solver settings of an experiment (`[fit]` table).
#[derive(Debug, Clone, PartialEq)]
pub struct FitSettings {
    /// Maximum residual evaluations of one least-squares run.
    pub max_evals: usize,
    /// Starting points of the search: the given values plus `starts − 1` seeded random points
    /// within a factor of 3 of them (gating parameters anywhere in their bounds); each is
    /// refined by least squares and the best goes on to the profile search. `None` = the
    /// model's choice (8 when it has gating parameters, else 1).
    pub starts: Option<usize>,
    /// How CoM tracks are compared.
    pub objective: TrackObjective,
    /// Scan points of the profile that searches and bounds a parameter the residuals are locally
    /// flat in (a zero Jacobian column, as the inchworm's static friction ratio is).
    pub profile_points: usize,
    /// `profiles = "all"`: profile every free smooth parameter, not only those whose
    /// linearised interval is suspect (confounded, rough, or carrying a gating parameter's
    /// uncertainty), and report the profile as its 95 % interval.
    pub profile_all: bool,
}

impl Default for FitSettings {
    fn default() -> Self {
        FitSettings {
            max_evals: 2000,
            profile_points: 21,
            profile_all: false,
            starts: None,
            objective: TrackObjective::LeastSquares,
        }
    }
}

/// A parsed, checked experiment file.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// The experiment file.
    pub path: PathBuf,
    /// The experiment's name (names the fit JSON and the report folder).
    pub name: String,
    /// The model name.
    pub model: &'static str,
    /// The seed of every random choice the fit makes.
    pub seed: u64,
    /// Datasets to fit jointly.
    pub data: Vec<DataSpec>,
    /// Initial values, bounds and free/fixed flags.
    pub params: ParamSet,
    /// The parameters the file's `[params]` table names; every other one is at the model's
    /// default (reports say where each fixed value came from).
    pub set_in_file: Vec<&'static str>,
    /// Independent measurements of free parameters (`prior = [mean, sd]`).
    pub priors: Vec<Prior>,
    /// Solver settings.
    pub fit: FitSettings,
    /// SHA-256 of the file's bytes, for provenance.
    pub sha256: String,
}

impl Experiment {
    /// Reads and checks an experiment file. Datasets are not loaded here (see
    /// [`crate::data::load`]); their paths are resolved against the file's folder.
    ///
    /// # Errors
    /// [`Error::Io`] when unreadable, [`Error::Config`] naming the key for any bad key or value,
    /// [`Error::UnknownModel`], and the parameter errors of [`ParamSet::configure`] wrapped in
    /// [`Error::Config`] with the key `params.NAME`.
    pub fn read(path: &Path, models: &Catalogue) -> Result<Experiment> {
        let (table, sha256) = read_table(path)?;
        only_keys(
            path,
            "",
            &table,
            &["name", "model", "seed", "data", "params", "fit"],
        )?;
        let req = |k: &str| {
            table
                .get(k)
                .ok_or_else(|| cfg(path, k, "missing (required)"))
        };
        let name = string(path, "name", req("name")?)?.to_string();
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(cfg(
                path,
                "name",
                format!("`{name}` must be non-empty letters, digits, `_` or `-` (it names files)"),
            ));
        }
        let model_name = string(path, "model", req("model")?)?;
        let mut params = models
            .defaults(model_name)
            .map_err(|e| cfg(path, "model", e.to_string()))?;
        let model = params.model();
        let seed = match table.get("seed") {
            None => 0,
            Some(v) => v
                .as_integer()
                .filter(|i| *i >= 0)
                .map(|i| i as u64)
                .ok_or_else(|| cfg(path, "seed", "expected a non-negative integer"))?,
        };
        let base = path.parent().unwrap_or(Path::new("."));
        let data = match table.get("data") {
            None => return Err(cfg(path, "data", "missing: at least one [[data]] entry")),
            Some(toml::Value::Array(items)) if !items.is_empty() => items
                .iter()
                .enumerate()
                .map(|(i, item)| data_spec(path, base, i, item))
                .collect::<Result<Vec<_>>>()?,
            Some(_) => {
                return Err(cfg(
                    path,
                    "data",
                    "expected one or more [[data]] tables with `kind` and `path`",
                ))
            }
        };
        check_no_duplicates(path, &data)?;
        let mut priors: Vec<Prior> = Vec::new();
        let mut set_in_file = Vec::new();
        if let Some(p) = table.get("params") {
            let p = p
                .as_table()
                .ok_or_else(|| cfg(path, "params", "expected a table"))?;
            for (pname, v) in p {
                let key = format!("params.{pname}");
                let wrap = |e: Error| cfg(path, &key, e.to_string());
                set_in_file.push(params.param(pname).map_err(wrap)?.name);
                match v {
                    toml::Value::Table(t) => {
                        only_keys(
                            path,
                            &format!("{key}."),
                            t,
                            &["value", "min", "max", "vary", "prior"],
                        )?;
                        if let Some(pr) = t.get("prior") {
                            let k = format!("{key}.prior");
                            let pair = pr.as_array().filter(|a| a.len() == 2).ok_or_else(|| {
                                cfg(path, &k, "expected [mean, sd] in the parameter's unit")
                            })?;
                            let (m, sd) =
                                (number(path, &k, &pair[0])?, number(path, &k, &pair[1])?);
                            if !(m.is_finite() && sd.is_finite() && sd > 0.0) {
                                return Err(cfg(
                                    path,
                                    &k,
                                    format!("[{m}, {sd}]: expected a finite mean and sd > 0"),
                                ));
                            }
                            let p = params.param(pname).map_err(wrap)?;
                            priors.push(Prior {
                                name: p.name,
                                mean: m * p.to_si,
                                sd: sd * p.to_si,
                            });
                        }
                        let get = |k: &str| {
                            t.get(k)
                                .map(|v| number(path, &format!("{key}.{k}"), v))
                                .transpose()
                        };
                        let vary = t
                            .get("vary")
                            .map(|v| boolean(path, &format!("{key}.vary"), v))
                            .transpose()?
                            .unwrap_or(true);
                        params
                            .configure(pname, get("value")?, get("min")?, get("max")?, Some(vary))
                            .map_err(wrap)?;
                    }
                    other => {
                        let v = number(path, &key, other)?;
                        params
                            .configure(pname, Some(v), None, None, Some(false))
                            .map_err(wrap)?;
                    }
                }
            }
        }
        if let Some(p) = priors
            .iter()
            .find(|p| !params.free_names().contains(&p.name))
        {
            return Err(cfg(
                path,
                format!("params.{}.prior", p.name),
                "a prior on a fixed parameter changes nothing: make it free or drop the prior",
            ));
        }
        let mut fit = FitSettings::default();
        if let Some(f) = table.get("fit") {
            let f = f
                .as_table()
                .ok_or_else(|| cfg(path, "fit", "expected a table"))?;
            only_keys(
                path,
                "fit.",
                f,
                &[
                    "max_evals",
                    "profile_points",
                    "starts",
                    "objective",
                    "profiles",
                ],
            )?;
            if let Some(v) = f.get("profiles") {
                fit.profile_all = match string(path, "fit.profiles", v)? {
                    "all" => true,
                    "auto" => false,
                    other => {
                        return Err(cfg(
                            path,
                            "fit.profiles",
                            format!("`{other}`: expected \"all\" or \"auto\""),
                        ))
                    }
                };
            }
            if let Some(v) = f.get("objective") {
                fit.objective = match string(path, "fit.objective", v)? {
                    "lsq" => TrackObjective::LeastSquares,
                    "frechet" => TrackObjective::Frechet,
                    other => {
                        return Err(cfg(
                            path,
                            "fit.objective",
                            format!("`{other}`: expected \"lsq\" or \"frechet\""),
                        ))
                    }
                };
            }
            let count = |k: &str, max: i64| -> Result<Option<usize>> {
                f.get(k)
                    .map(|v| {
                        v.as_integer()
                            .filter(|i| *i > 0 && *i <= max)
                            .map(|i| i as usize)
                            .ok_or_else(|| {
                                cfg(
                                    path,
                                    format!("fit.{k}"),
                                    format!("expected an integer from 1 to {max}"),
                                )
                            })
                    })
                    .transpose()
            };
            if let Some(n) = count("max_evals", 1_000_000)? {
                fit.max_evals = n;
            }
            if let Some(n) = count("starts", 1_000)? {
                fit.starts = Some(n);
            }
            if let Some(n) = count("profile_points", 1_000)? {
                fit.profile_points = n.max(2);
            }
        }
        Ok(Experiment {
            path: path.to_path_buf(),
            name,
            model,
            seed,
            data,
            params,
            set_in_file,
            priors,
            fit,
            sha256,
        })
    }

    /// The load options of dataset `i`.
    pub fn load_options(spec: &DataSpec) -> LoadOptions {
        LoadOptions {
            decimal_comma: spec.decimal_comma,
        }
    }
}

fn data_spec(path: &Path, base: &Path, i: usize, item: &toml::Value) -> Result<DataSpec> {
    let prefix = format!("data[{i}].");
    let t = item
        .as_table()
        .ok_or_else(|| cfg(path, format!("data[{i}]"), "expected a table"))?;
    let key = |k: &str| format!("{prefix}{k}");
    let mut extra = Vec::new();
    for (k, v) in t {
        if !["kind", "path", "decimal_comma", "sigma"].contains(&k.as_str()) {
            extra.push((k.clone(), number(path, &key(k), v)?));
        }
    }
    let kind_s = string(
        path,
        &key("kind"),
        t.get("kind")
            .ok_or_else(|| cfg(path, key("kind"), "missing (required)"))?,
    )?;
    let kind: Kind = kind_s.parse().map_err(|_| {
        cfg(
            path,
            key("kind"),
            format!("`{kind_s}`: expected com-track, force-span, free-bending or speed-sweep"),
        )
    })?;
    let rel = string(
        path,
        &key("path"),
        t.get("path")
            .ok_or_else(|| cfg(path, key("path"), "missing (required)"))?,
    )?;
    let decimal_comma = t
        .get("decimal_comma")
        .map(|v| boolean(path, &key("decimal_comma"), v))
        .transpose()?
        .unwrap_or(false);
    let full = base.join(rel);
    let opts = LoadOptions { decimal_comma };
    let sigma = t
        .get("sigma")
        .map(|v| sigma_si(path, i, v, kind, &full, &opts))
        .transpose()?;
    for (k, v) in &extra {
        check_setting(path, &key(k), k, *v)?;
    }
    Ok(DataSpec {
        kind,
        path_as_written: rel.to_string(),
        path: full,
        decimal_comma,
        sigma,
        index: i,
        extra,
        replicate: None,
    })
}

/// Checks a model setting of a `[[data]]` entry whose meaning is the same in every model that
/// takes it, so a nonsense value is refused with its key when the file is read, not later by a
/// model's constructor that cannot name it. Which keys a model takes is its objective's business
/// ([`DataSpec::check_keys`]); the rolling robot's `slope` and `cycles` depend on the track and are
/// checked there.
fn check_setting(path: &Path, key: &str, name: &str, v: f64) -> Result<()> {
    let (ok, expected) = match name {
        "duty" => (v > 0.0 && v < 1.0, "0 < duty < 1"),
        "pressure" => (v.is_finite() && v >= 0.0, "a pressure ≥ 0 psi"),
        "frequency" => (v.is_finite() && v > 0.0, "a frequency > 0 Hz"),
        "phase_lag" => (
            (0.0..=std::f64::consts::PI).contains(&v),
            "a phase lag in [0, π] rad",
        ),
        "duration" => (v.is_finite() && v > 0.0, "a duration > 0 s"),
        _ => (v.is_finite(), "a finite number"),
    };
    if ok {
        Ok(())
    } else {
        Err(cfg(path, key, format!("{v}: expected {expected}")))
    }
}

/// The column whose noise `sigma` is for each data kind (the observed quantity the residuals are
/// in), and its dimension: force for a pull test, speed for a sweep, position (`x`, and `y` in
/// the same unit) for a track, pressure for free bending (the cubic is P(κ)).
pub fn sigma_column(kind: Kind) -> (&'static str, Dimension) {
    match kind {
        Kind::ForceSpan => ("force", Dimension::Force),
        Kind::SpeedSweep => ("speed", Dimension::Velocity),
        Kind::ComTrack => ("x", Dimension::Length),
        Kind::FreeBending => ("pressure", Dimension::Pressure),
    }
}

/// `sigma` of `data[i]` in SI: `"3 mN"` through the units table, checked against the kind's
/// dimension; a bare number in the unit of the data file's column, which is read for it (a
/// number is then in the unit the user sees in the file, whatever the file uses).
fn sigma_si(
    path: &Path,
    i: usize,
    v: &toml::Value,
    kind: Kind,
    file: &Path,
    opts: &LoadOptions,
) -> Result<f64> {
    let key = format!("data[{i}].sigma");
    let (column, dim) = sigma_column(kind);
    let (value, to_si) = match v {
        toml::Value::String(text) => {
            let (x, symbol) = split_quantity(text).ok_or_else(|| {
                cfg(
                    path,
                    &key,
                    format!("`{text}`: expected a number and a unit, e.g. \"3 mN\""),
                )
            })?;
            let unit = match parse_unit(symbol) {
                Some(u) if u.dimension == dim => u,
                Some(u) => {
                    return Err(cfg(
                        path,
                        &key,
                        format!(
                            "`{text}`: `{symbol}` is {}, but a {kind} dataset's sigma is {} \
                             ({})",
                            u.dimension.with_article(),
                            dim.with_article(),
                            dim.symbols()
                        ),
                    ))
                }
                None if symbol.is_empty() => {
                    return Err(cfg(
                        path,
                        &key,
                        format!(
                            "`{text}`: no unit; write a bare number (the unit of the file's \
                             `{column}` column) or a number with {} unit ({})",
                            dim.with_article(),
                            dim.symbols()
                        ),
                    ))
                }
                None => {
                    return Err(cfg(
                        path,
                        &key,
                        format!(
                            "`{text}`: unknown unit `{symbol}`, expected {} ({}){}",
                            dim.with_article(),
                            dim.symbols(),
                            did_you_mean(symbol, dim)
                        ),
                    ))
                }
            };
            (x, unit.to_si)
        }
        other => {
            let x = number(path, &key, other)?;
            let ds = data::load(file, kind, opts).map_err(|e| {
                cfg(
                    path,
                    format!("data[{i}].path"),
                    format!("{e} (read for the unit of a bare `sigma`)"),
                )
            })?;
            let to_si = ds
                .columns
                .iter()
                .find(|c| c.name == column)
                .and_then(|c| parse_unit(&c.unit))
                .map_or(1.0, |u| u.to_si);
            (x, to_si)
        }
    };
    if !(value.is_finite() && value > 0.0) {
        return Err(cfg(
            path,
            &key,
            format!("{value}: expected a positive, finite noise level"),
        ));
    }
    Ok(value * to_si)
}

/// Refuses a dataset listed twice with the same settings: it would be counted twice, and the
/// fit's intervals would shrink by √2 for data that were measured once. Paths are compared
/// canonicalised (`a/../b.csv` is `b.csv`), so a different spelling does not hide a repeat.
fn check_no_duplicates(path: &Path, data: &[DataSpec]) -> Result<()> {
    let canonical: Vec<PathBuf> = data
        .iter()
        .map(|d| std::fs::canonicalize(&d.path).unwrap_or_else(|_| d.path.clone()))
        .collect();
    let settings = |d: &DataSpec| {
        let mut extra = d.extra.clone();
        extra.sort_by(|a, b| a.0.cmp(&b.0));
        (d.kind, d.decimal_comma, d.sigma, extra)
    };
    for (j, dj) in data.iter().enumerate() {
        if let Some(i) =
            (0..j).find(|&i| canonical[i] == canonical[j] && settings(&data[i]) == settings(dj))
        {
            return Err(cfg(
                path,
                format!("data[{j}]"),
                format!(
                    "`{}` is listed twice with the same settings (data[{i}] and data[{j}]): it \
                     would be counted twice and the intervals would shrink; list it once",
                    dj.path_as_written
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reads an experiment file against the built-in robots.
    fn read_exp(path: &Path) -> Result<Experiment> {
        Experiment::read(path, &crate::robots::registry().catalogue())
    }

    fn write(dir: &Path, text: &str) -> PathBuf {
        let p = dir.join("e.toml");
        std::fs::write(&p, text).unwrap();
        p
    }

    const GOOD: &str = r#"
name = "inchworm"
model = "inchworm"
seed = 1
[[data]]
kind = "force-span"
path = "fs.csv"
[params]
k = { value = 20.0, min = 1.0, max = 200.0 }
friction = { value = 0.09, vary = false }
rest_span = 41
"#;

    #[test]
    fn reads_a_good_file() {
        let d = tempfile::tempdir().unwrap();
        let e = read_exp(&write(d.path(), GOOD)).unwrap();
        assert_eq!(e.model, "inchworm");
        assert_eq!(e.params.free_names(), vec!["k"]);
        assert!((e.params.get("rest_span").unwrap() - 0.041).abs() < 1e-15);
        assert_eq!(e.data[0].path, d.path().join("fs.csv"));
        assert_eq!(e.sha256.len(), 64);
        assert_eq!(e.fit.objective, TrackObjective::LeastSquares);
        let f = read_exp(&write(
            d.path(),
            &format!("{GOOD}[fit]\nobjective = \"frechet\"\nstarts = 3\n"),
        ))
        .unwrap();
        assert_eq!(
            (f.fit.objective, f.fit.starts),
            (TrackObjective::Frechet, Some(3))
        );
    }

    fn err_of(text: &str) -> String {
        let d = tempfile::tempdir().unwrap();
        read_exp(&write(d.path(), text)).unwrap_err().to_string()
    }

    #[test]
    fn every_bad_key_is_named() {
        assert!(err_of(&GOOD.replace("seed = 1", "sed = 1")).contains("`sed`: unknown key"));
        assert!(
            err_of(&GOOD.replace("path = \"fs.csv\"", "path = \"fs.csv\"\nduty = \"x\""))
                .contains("`data[0].duty`: expected a number")
        );
        assert!(err_of(&GOOD.replace("k = {", "k = { prior = [20.0, -1.0],")).contains("sd > 0"));
        assert!(err_of(&format!("{GOOD}[fit]\nobjective = \"l2\"\n")).contains("`fit.objective`"));
        assert!(
            err_of(&GOOD.replace("vary = false", "vary = false, prior = [0.1, 0.01]"))
                .contains("fixed parameter")
        );
        assert!(err_of(&GOOD.replace("k = {", "kk = {")).contains("`params.kk`"));
        assert!(err_of(&GOOD.replace("min = 1.0", "min = 300.0")).contains("greater than max"));
        assert!(err_of(&GOOD.replace("value = 20.0", "value = 250.0")).contains("outside"));
        assert!(err_of(&GOOD.replace("max = 200.0", "maxx = 200.0")).contains("`params.k.maxx`"));
        assert!(err_of(&GOOD.replace("force-span", "force")).contains("`data[0].kind`"));
        assert!(err_of(&GOOD.replace("\"inchworm\"\nseed", "\"worm\"\nseed")).contains("`model`"));
        assert!(
            err_of(&GOOD.replace("value = 20.0", "value = \"a\"")).contains("expected a number")
        );
        assert!(err_of("name = \"x\"\nmodel = \"inchworm\"\n").contains("`data`"));
        assert!(err_of("name = [").contains("(syntax)"));
        for (setting, needle) in [
            ("duty = 1.0", "`data[0].duty`: 1: expected 0 < duty < 1"),
            (
                "pressure = -3.5",
                "`data[0].pressure`: -3.5: expected a pressure ≥ 0 psi",
            ),
            (
                "frequency = 0",
                "`data[0].frequency`: 0: expected a frequency > 0 Hz",
            ),
            (
                "phase_lag = 4.0",
                "`data[0].phase_lag`: 4: expected a phase lag in [0, π]",
            ),
            ("duration = -1", "`data[0].duration`"),
            (
                "slope = nan",
                "`data[0].slope`: NaN: expected a finite number",
            ),
        ] {
            let text = GOOD.replace(
                "path = \"fs.csv\"",
                &format!("path = \"fs.csv\"\n{setting}"),
            );
            let e = err_of(&text);
            assert!(e.contains(needle), "{setting}: {e}");
        }
        let e = err_of(&GOOD.replace("min = 1.0", "min = -inf"));
        assert!(
            e.contains("`params.k`") && e.contains("not a finite number"),
            "{e}"
        );
        let e = err_of(&GOOD.replace("min = 1.0", "min = 0.5"));
        assert!(e.contains("outside the model's range [1, 500]"), "{e}");
        let e = err_of(&GOOD.replace("min = 1.0, max = 200.0", "min = 20.0, max = 20.0"));
        assert!(e.contains("vary = false"), "{e}");
        assert!(err_of(&GOOD.replace("value = 20.0", "value = nan")).contains("not a finite"));
    }

    #[test]
    fn every_shipped_experiment_reads_and_its_data_load() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fits");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let e = read_exp(&path).unwrap_or_else(|e| panic!("{e}"));
                for spec in &e.data {
                    let ds = spec.load(&path).unwrap_or_else(|e| panic!("{e}"));
                    assert!(ds.warnings.is_empty(), "{:?}", ds.warnings);
                }
                n += 1;
            }
        }
        assert!(n >= 7, "{n} experiment files");
    }

    const FORCE: &str = "span [mm],force [N]\n40,0.1\n41,0.2\n";

    #[test]
    fn a_dataset_listed_twice_is_refused() {
        let d = tempfile::tempdir().unwrap();
        std::fs::create_dir(d.path().join("sub")).unwrap();
        std::fs::write(d.path().join("fs.csv"), FORCE).unwrap();
        let entry = "[[data]]\nkind = \"force-span\"\npath = \"fs.csv\"\n";
        let other = "[[data]]\nkind = \"force-span\"\npath = \"sub/../fs.csv\"\n";
        let text = format!("name = \"x\"\nmodel = \"inchworm\"\n{entry}{entry}{other}");
        let e = read_exp(&write(d.path(), &text)).unwrap_err().to_string();
        assert!(
            e.contains("`data[1]`") && e.contains("(data[0] and data[1])"),
            "{e}"
        );
        // The same file under another spelling is the same file.
        let text = format!("name = \"x\"\nmodel = \"inchworm\"\n{entry}{other}");
        let e = read_exp(&write(d.path(), &text)).unwrap_err().to_string();
        assert!(e.contains("(data[0] and data[1])"), "{e}");
        // Different settings are different datasets.
        let text = format!(
            "name = \"x\"\nmodel = \"inchworm\"\n{entry}{}",
            entry.replace("fs.csv\"", "fs.csv\"\nsigma = \"2 mN\"")
        );
        assert_eq!(read_exp(&write(d.path(), &text)).unwrap().data.len(), 2);
    }

    #[test]
    fn sigma_carries_a_unit_or_takes_the_columns() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("fs.csv"), FORCE).unwrap();
        let with = |sigma: &str| {
            let text = format!(
                "name = \"x\"\nmodel = \"inchworm\"\n[[data]]\nkind = \"force-span\"\n\
                 path = \"fs.csv\"\nsigma = {sigma}\n"
            );
            read_exp(&write(d.path(), &text)).map(|e| e.data[0].sigma.unwrap())
        };
        assert!((with("\"3 mN\"").unwrap() - 3e-3).abs() < 1e-15);
        assert!((with("\"0.5N\"").unwrap() - 0.5).abs() < 1e-15);
        // A bare number is in the file's unit: this file's force column is in N.
        assert!((with("0.002").unwrap() - 0.002).abs() < 1e-15);
        let e = with("\"3 mm\"").unwrap_err().to_string();
        assert!(
            e.contains("`data[0].sigma`") && e.contains("is a length"),
            "{e}"
        );
        let e = with("\"3 mn\"").unwrap_err().to_string();
        assert!(e.contains("did you mean `mN`?"), "{e}");
        assert!(with("\"3\"").unwrap_err().to_string().contains("no unit"));
        assert!(with("\"mN\"")
            .unwrap_err()
            .to_string()
            .contains("a number and a unit"));
        assert!(with("-1").unwrap_err().to_string().contains("positive"));
        assert!(with("\"0 mN\"")
            .unwrap_err()
            .to_string()
            .contains("positive"));
        std::fs::remove_file(d.path().join("fs.csv")).unwrap();
        let e = with("1").unwrap_err().to_string();
        assert!(
            e.contains("`data[0].path`") && e.contains("bare `sigma`"),
            "{e}"
        );
    }

    #[test]
    fn data_errors_name_the_experiment_and_the_entry() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("fs.csv"), "span [mm],force [N]\n40,x\n").unwrap();
        let e = read_exp(&write(d.path(), GOOD)).unwrap();
        let msg = e.data[0].load(&e.path).unwrap_err().to_string();
        assert!(msg.contains("e.toml: `data[0].path`: "), "{msg}");
        assert!(msg.contains("fs.csv:2:2:"), "{msg}");
    }
}
