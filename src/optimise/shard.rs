//! Sharded sweeps: a problem's design split into N disjoint slices that are evaluated anywhere
//! (`sorofit sweep PROBLEM.toml --shard I/N --out DIR`, one SLURM array task each), written as
//! part files, and combined by `sorofit merge DIR --out FILE.json`, which runs the refinement
//! and gives the same answer as one `sorofit optimise`.
//!
//! # The design and its slices
//! An optimisation evaluates its *design* first — every point it scores before it refines: the
//! grid of [`super::search::Grid`] (inchworm, snake, the crawler example), flattened as
//! `(i0·n1 + i1)·n2 + i2`, or the rolling robot's Latin-hypercube sample with the paper schedule
//! first — then refines from the best points ([`Design`], [`crate::robot::Robot`]'s
//! `design_size`, `evaluate_design` and `optimise_from`). Shard `I/N` (1-based, as
//! `SLURM_ARRAY_TASK_ID` with `--array=1-N`) takes the flattened indices `k` with
//! `k mod N = I − 1`: round-robin, not N contiguous blocks, because a point's cost follows its
//! place in the design (the snake's simulations slow down with frequency and pressure, the
//! grid's first axes; the inchworm's stick–slip cycles with frequency), so blocks would hand one
//! shard the whole slow corner. Interleaving gives every shard the same number of points (±1)
//! and the same mix of cheap and slow ones, so an array's tasks end together.
//!
//! # Part files
//! One JSON file per shard, `NAME.KIND.I-of-N.json` in the sweep's folder. Every part says what
//! it is: `kind` (`optimise`; `merge` dispatches on it and refuses kinds it does not know) and
//! `shard` (`"I/N"`) for every kind ([`read_parts`], [`check_complete`]); an `optimise` part
//! ([`OptimisePart`]) adds the problem file's path as given and its SHA-256, the fit file's
//! SHA-256, the design's size, the seconds its evaluation took and its points, each with its
//! index and what the robot recorded there (`null` where the evaluation failed). The numbers are
//! JSON numbers: serde_json writes the shortest decimal that reads back to the same `f64`, and
//! reads it back exactly (its `float_roundtrip` parsing, which this build enables; a test
//! checks), so a merged design is bit for bit the design one process would have evaluated. A
//! value that is not finite (JSON has no NaN) is written as the string `"NaN"`, `"inf"` or
//! `"-inf"`.
//!
//! # What merge refuses
//! An empty folder; a file that is not a part; parts of different kinds, problems, problem
//! contents, fits, sorofit versions or N; a shard missing or given twice (each named); a problem
//! or fit file changed since the sweep (its SHA-256 differs); a design of another size than the
//! problem's now (limits edited, another version).

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::Problem;
use crate::error::{Error, Result};

/// The kind of part an optimisation sweep writes.
pub const OPTIMISE: &str = "optimise";

/// The part kinds `merge` combines.
pub const KINDS: &[&str] = &[OPTIMISE];

/// The `I`-th of `N` slices of a design, 1-based (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Shard {
    /// `I`, in `1..=N`.
    pub index: usize,
    /// `N`, at least 1.
    pub count: usize,
}

impl Shard {
    /// Shard `index` of `count`.
    ///
    /// # Errors
    /// [`Error::Invalid`] unless `1 ≤ index ≤ count`.
    pub fn new(index: usize, count: usize) -> Result<Shard> {
        if count == 0 || index == 0 || index > count {
            return Err(Error::Invalid(format!(
                "shard {index}/{count}: expected I/N with 1 ≤ I ≤ N (shards are 1-based, as \
                 SLURM_ARRAY_TASK_ID with --array=1-N)"
            )));
        }
        Ok(Shard { index, count })
    }

    /// The flattened indices of a design of `size` points this shard evaluates: every `N`-th,
    /// from `I − 1` (module doc).
    pub fn points(&self, size: usize) -> Vec<usize> {
        (self.index - 1..size).step_by(self.count).collect()
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = Error;
    fn from_str(s: &str) -> Result<Shard> {
        let whole = |t: &str| t.trim().parse::<usize>().ok();
        match s.split_once('/').map(|(i, n)| (whole(i), whole(n))) {
            Some((Some(i), Some(n))) => Shard::new(i, n),
            _ => Err(Error::Invalid(format!(
                "shard `{s}`: expected I/N, two whole numbers with 1 ≤ I ≤ N (e.g. 2/8)"
            ))),
        }
    }
}

impl Serialize for Shard {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Shard {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Shard, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// What a robot recorded at one design point (its own numbers: the objective and what its
/// report draws), or `None` where the evaluation failed and the robot scores it infeasible.
pub type Evaluated = Option<Vec<f64>>;

/// A whole evaluated design, the input of the refinement (`Robot::optimise_from`).
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// Every point's record, by flattened index.
    pub points: Vec<Evaluated>,
    /// Seconds its evaluation took (summed over the shards of a merge), which the result's
    /// `elapsed_s` includes.
    pub elapsed_s: f64,
}

/// One point of a part file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartPoint {
    /// Its flattened index in the design.
    pub index: usize,
    /// Its record, finite numbers as numbers and others as strings (module doc); `null` where
    /// the evaluation failed.
    pub values: Option<Vec<Value>>,
}

/// The part file of one shard of an optimisation's design (module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimisePart {
    /// [`OPTIMISE`].
    pub kind: String,
    /// This shard.
    pub shard: Shard,
    /// The version that evaluated it.
    pub sorofit_version: String,
    /// The problem file, as given to `sweep`.
    pub problem: String,
    /// SHA-256 of the problem file.
    pub problem_sha256: String,
    /// SHA-256 of the fit file the problem reads, if it reads one.
    pub fit_sha256: Option<String>,
    /// Points of the whole design.
    pub design_size: usize,
    /// Seconds this shard's evaluation took.
    pub elapsed_s: f64,
    /// This shard's points, in index order.
    pub points: Vec<PartPoint>,
}

/// `x` as a part file writes it: a number, or a string when not finite.
fn to_json(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or_else(|| Value::String(x.to_string()), Value::Number)
}

/// A number of a part file back.
fn from_json(v: &Value) -> Option<f64> {
    match v {
        Value::Number(n) => n.as_f64(),
        Value::String(s) => s.parse().ok().filter(|x: &f64| !x.is_finite()),
        _ => None,
    }
}

/// SHA-256 of the fit file `problem` reads, if any.
fn fit_sha256(problem: &Problem) -> Result<Option<String>> {
    let Some((rel, _)) = &problem.fit else {
        return Ok(None);
    };
    let path = problem.path.parent().unwrap_or(Path::new(".")).join(rel);
    let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, &e))?;
    Ok(Some(crate::io::sha256_hex(&bytes)))
}

impl OptimisePart {
    /// The part of `shard` of `problem`'s design of `design_size` points, evaluated at
    /// `indices` (= `shard.points(design_size)`) as `points`, in `elapsed_s` seconds.
    ///
    /// # Errors
    /// [`Error::Io`] when the problem's fit file cannot be read for its hash.
    pub fn new(
        problem: &Problem,
        shard: Shard,
        design_size: usize,
        indices: &[usize],
        points: Vec<Evaluated>,
        elapsed_s: f64,
    ) -> Result<OptimisePart> {
        Ok(OptimisePart {
            kind: OPTIMISE.into(),
            shard,
            sorofit_version: env!("CARGO_PKG_VERSION").into(),
            problem: problem.path.to_string_lossy().into_owned(),
            problem_sha256: problem.sha256.clone(),
            fit_sha256: fit_sha256(problem)?,
            design_size,
            elapsed_s,
            points: indices
                .iter()
                .zip(points)
                .map(|(&index, values)| PartPoint {
                    index,
                    values: values.map(|v| v.into_iter().map(to_json).collect()),
                })
                .collect(),
        })
    }

    /// The file name of this part in its folder: `NAME.optimise.I-of-N.json`.
    pub fn file_name(problem_name: &str, shard: Shard) -> String {
        format!(
            "{problem_name}.{OPTIMISE}.{}-of-{}.json",
            shard.index, shard.count
        )
    }
}

/// A part file as read: its path, kind, shard and whole JSON (parsed further by its kind).
#[derive(Debug, Clone)]
pub struct PartFile {
    /// The file.
    pub path: PathBuf,
    /// Its `kind`.
    pub kind: String,
    /// Its `shard`.
    pub shard: Shard,
    /// The whole file.
    pub json: Value,
}

/// Reads every `*.json` file in `dir` as a part, sorted by name, and checks they are parts of
/// one kind, one of [`KINDS`].
///
/// # Errors
/// [`Error::Io`] when `dir` cannot be read or has no `*.json` file; [`Error::Invalid`] naming a
/// file that is not a part, of an unknown kind, or of another kind than the first.
pub fn read_parts(dir: &Path) -> Result<Vec<PartFile>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, &e))?
        .map(|e| e.map(|e| e.path()).map_err(|e| Error::io(dir, &e)))
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "json") && p.is_file())
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(Error::Io {
            path: dir.to_path_buf(),
            message: "no part files (*.json) in this folder: run `sorofit sweep … --out` into it \
                      first"
                .into(),
        });
    }
    let mut parts: Vec<PartFile> = Vec::with_capacity(paths.len());
    for path in paths {
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, &e))?;
        let json: Value = serde_json::from_str(&text).map_err(|e| Error::Io {
            path: path.clone(),
            message: format!("not a part file: {e}"),
        })?;
        let field = |k: &str| json.get(k).and_then(Value::as_str).map(str::to_string);
        let (Some(kind), Some(shard)) = (field("kind"), field("shard")) else {
            return Err(Error::Io {
                path,
                message: "not a part file: expected the string keys `kind` and `shard`".into(),
            });
        };
        if !KINDS.contains(&kind.as_str()) {
            return Err(Error::Io {
                path,
                message: format!(
                    "unknown part kind `{kind}` (this sorofit merges: {})",
                    KINDS.join(", ")
                ),
            });
        }
        if let Some(first) = parts.first().filter(|f| f.kind != kind) {
            return Err(Error::Invalid(format!(
                "{} is a `{kind}` part but {} is a `{}` part: merge one kind at a time",
                path.display(),
                first.path.display(),
                first.kind
            )));
        }
        let shard = shard.parse().map_err(|e: Error| Error::Io {
            path: path.clone(),
            message: format!("`shard`: {e}"),
        })?;
        parts.push(PartFile {
            path,
            kind,
            shard,
            json,
        });
    }
    Ok(parts)
}

/// Checks that `parts` (read from `dir`) are shards `1/N` … `N/N` of one `N`, each once, and
/// returns `N`.
///
/// # Errors
/// [`Error::Invalid`] naming parts of different N, a shard given twice (both files) and the
/// shards missing.
pub fn check_complete(dir: &Path, parts: &[PartFile]) -> Result<usize> {
    let Some(first) = parts.first() else {
        return Err(Error::Invalid(format!("no parts in {}", dir.display())));
    };
    let n = first.shard.count;
    let mut seen: BTreeMap<usize, &Path> = BTreeMap::new();
    for p in parts {
        if p.shard.count != n {
            return Err(Error::Invalid(format!(
                "parts of different N in {}: {} is shard {} but {} is shard {}",
                dir.display(),
                first.path.display(),
                first.shard,
                p.path.display(),
                p.shard
            )));
        }
        if let Some(other) = seen.insert(p.shard.index, &p.path) {
            return Err(Error::Invalid(format!(
                "shard {} is in {} twice: {} and {}",
                p.shard,
                dir.display(),
                other.display(),
                p.path.display()
            )));
        }
    }
    let missing: Vec<String> = (1..=n)
        .filter(|i| !seen.contains_key(i))
        .map(|i| format!("{i}/{n}"))
        .collect();
    match missing.as_slice() {
        [] => Ok(n),
        [one] => Err(Error::Invalid(format!(
            "shard {one} is missing from {}",
            dir.display()
        ))),
        many => Err(Error::Invalid(format!(
            "shards {} are missing from {}",
            many.join(", "),
            dir.display()
        ))),
    }
}

/// The `optimise` parts of one sweep, checked against each other and complete.
#[derive(Debug, Clone)]
pub struct OptimiseParts {
    dir: PathBuf,
    parts: Vec<(PathBuf, OptimisePart)>,
}

impl OptimiseParts {
    /// Parses `parts` (of kind [`OPTIMISE`], read from `dir`) and checks they are of one problem
    /// by this sorofit, then that they are one complete sweep ([`check_complete`]).
    ///
    /// # Errors
    /// [`Error::Io`] naming a part that does not parse; [`Error::Invalid`] naming two parts
    /// that disagree, or a part of another sorofit version.
    pub fn new(dir: &Path, parts: &[PartFile]) -> Result<OptimiseParts> {
        let mut out: Vec<(PathBuf, OptimisePart)> = Vec::with_capacity(parts.len());
        for p in parts {
            let part: OptimisePart =
                serde_json::from_value(p.json.clone()).map_err(|e| Error::Io {
                    path: p.path.clone(),
                    message: format!("not an `{OPTIMISE}` part: {e}"),
                })?;
            let version = env!("CARGO_PKG_VERSION");
            if part.sorofit_version != version {
                return Err(Error::Invalid(format!(
                    "{} was written by sorofit {}, this is {version}: sweep it again",
                    p.path.display(),
                    part.sorofit_version
                )));
            }
            if let Some((first, f)) = out.first() {
                let differs = [
                    ("problem file", &f.problem, &part.problem),
                    ("problem SHA-256", &f.problem_sha256, &part.problem_sha256),
                ]
                .into_iter()
                .find(|(_, a, b)| a != b)
                .map(|(what, a, b)| (what, a.clone(), b.clone()))
                .or_else(|| {
                    (f.fit_sha256 != part.fit_sha256).then(|| {
                        let s = |h: &Option<String>| h.clone().unwrap_or_else(|| "none".into());
                        ("fit SHA-256", s(&f.fit_sha256), s(&part.fit_sha256))
                    })
                })
                .or_else(|| {
                    (f.design_size != part.design_size).then(|| {
                        (
                            "design size",
                            f.design_size.to_string(),
                            part.design_size.to_string(),
                        )
                    })
                });
                if let Some((what, a, b)) = differs {
                    return Err(Error::Invalid(format!(
                        "the parts are not of one problem: {what} {a} in {} but {b} in {}",
                        first.display(),
                        p.path.display()
                    )));
                }
            }
            out.push((p.path.clone(), part));
        }
        // After the problems are compared: two sweeps' parts in one folder are two problems,
        // not shards given twice.
        check_complete(dir, parts)?;
        out.sort_by_key(|(_, p)| p.shard.index);
        Ok(OptimiseParts {
            dir: dir.to_path_buf(),
            parts: out,
        })
    }

    /// The problem file the sweep was run on, as given to it.
    pub fn problem(&self) -> PathBuf {
        self.parts
            .first()
            .map_or_else(PathBuf::new, |(_, p)| PathBuf::from(&p.problem))
    }

    /// The whole design of `problem` (read again from [`OptimiseParts::problem`]), whose robot
    /// now makes it `design_size` points, from the parts.
    ///
    /// # Errors
    /// [`Error::Invalid`] when the problem or its fit changed since the sweep, the design's
    /// size differs, or a part's points are not its shard's.
    pub fn design(&self, problem: &Problem, design_size: usize) -> Result<Design> {
        let Some((path0, first)) = self.parts.first() else {
            return Err(Error::Invalid(format!(
                "no parts in {}",
                self.dir.display()
            )));
        };
        let changed = |what: &str| {
            Error::Invalid(format!(
                "{} changed since the sweep ({what} differs from {}'s): sweep it again",
                problem.path.display(),
                path0.display()
            ))
        };
        if problem.sha256 != first.problem_sha256 {
            return Err(changed("its SHA-256"));
        }
        if fit_sha256(problem)? != first.fit_sha256 {
            return Err(changed("the SHA-256 of its fit file"));
        }
        if design_size != first.design_size {
            return Err(changed(&format!(
                "its design's size, now {design_size} points against {}",
                first.design_size
            )));
        }
        let mut points: Vec<Evaluated> = vec![None; design_size];
        let mut elapsed_s = 0.0;
        for (path, part) in &self.parts {
            let indices: Vec<usize> = part.points.iter().map(|p| p.index).collect();
            if indices != part.shard.points(design_size) {
                return Err(Error::Io {
                    path: path.clone(),
                    message: format!(
                        "its points are not those of shard {} of {design_size}",
                        part.shard
                    ),
                });
            }
            for p in &part.points {
                points[p.index] = match &p.values {
                    None => None,
                    Some(v) => Some(
                        v.iter()
                            .map(|x| {
                                from_json(x).ok_or_else(|| Error::Io {
                                    path: path.clone(),
                                    message: format!("point {}: `{x}` is not a number", p.index),
                                })
                            })
                            .collect::<Result<Vec<f64>>>()?,
                    ),
                };
            }
            elapsed_s += part.elapsed_s;
        }
        Ok(Design { points, elapsed_s })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_are_one_based_and_parsed_strictly() {
        assert_eq!("2/4".parse::<Shard>().unwrap(), Shard::new(2, 4).unwrap());
        assert_eq!(Shard::new(4, 4).unwrap().to_string(), "4/4");
        for bad in ["0/4", "5/4", "a/b", "1/0", "3", "", "-1/4", "1/4/2"] {
            let e = bad.parse::<Shard>().unwrap_err().to_string();
            assert!(e.contains("expected I/N"), "{bad}: {e}");
        }
    }

    #[test]
    fn shards_are_disjoint_balanced_and_cover_the_design() {
        for (size, n) in [(10, 3), (2000, 4), (2, 5), (0, 2), (3555, 8)] {
            let mut all: Vec<usize> = Vec::new();
            let mut lens = Vec::new();
            for i in 1..=n {
                let p = Shard::new(i, n).unwrap().points(size);
                lens.push(p.len());
                all.extend(p);
            }
            all.sort_unstable();
            assert_eq!(all, (0..size).collect::<Vec<_>>(), "{size}/{n}");
            let (lo, hi) = (lens.iter().min().unwrap(), lens.iter().max().unwrap());
            assert!(hi - lo <= 1, "{lens:?}");
        }
    }

    #[test]
    fn part_numbers_read_back_bit_for_bit() {
        // Hard cases for a decimal round trip: a subnormal, the largest, 0.1 + 0.2, arbitrary
        // bits needing 17 significant digits; and the non-finite ones, as strings.
        let xs = [
            0.1 + 0.2,
            f64::MIN_POSITIVE / 3.0,
            f64::MAX,
            -0.0,
            1.0 / 3.0,
            2.0f64.sqrt() * 1e-300,
            f64::from_bits(0x3FB5_9F4C_7C2A_1B3D),
            9_007_199_254_740_993.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        let text =
            serde_json::to_string(&xs.iter().map(|&x| to_json(x)).collect::<Vec<_>>()).unwrap();
        let back: Vec<Value> = serde_json::from_str(&text).unwrap();
        for (x, v) in xs.iter().zip(&back) {
            let y = from_json(v).unwrap();
            assert!(
                y.to_bits() == x.to_bits() || (x.is_nan() && y.is_nan()),
                "{x:e} read back as {y:e}"
            );
        }
        // A finite number written as a string is not a part's number.
        assert_eq!(from_json(&Value::String("1.5".into())), None);
    }

    /// Part files of `shards` (of N) in a new folder, as a sweep of a problem of `size` points
    /// would write them.
    fn parts(shards: &[Shard], size: usize) -> (tempfile::TempDir, Vec<PartFile>) {
        let d = tempfile::tempdir().unwrap();
        for (k, s) in shards.iter().enumerate() {
            let idx = s.points(size);
            let part = OptimisePart {
                kind: OPTIMISE.into(),
                shard: *s,
                sorofit_version: env!("CARGO_PKG_VERSION").into(),
                problem: "p.toml".into(),
                problem_sha256: "abc".into(),
                fit_sha256: None,
                design_size: size,
                elapsed_s: 1.0,
                points: idx
                    .iter()
                    .map(|&index| PartPoint {
                        index,
                        values: Some(vec![to_json(index as f64)]),
                    })
                    .collect(),
            };
            let f = d
                .path()
                .join(format!("{k}-{}", OptimisePart::file_name("p", *s)));
            crate::io::write_json(&part, &f).unwrap();
        }
        let read = read_parts(d.path()).unwrap();
        (d, read)
    }

    fn shard(i: usize, n: usize) -> Shard {
        Shard::new(i, n).unwrap()
    }

    #[test]
    fn a_missing_or_twice_given_shard_is_named() {
        let (d, p) = parts(&[shard(1, 4), shard(2, 4), shard(4, 4)], 10);
        let e = check_complete(d.path(), &p).unwrap_err().to_string();
        assert!(e.contains("shard 3/4 is missing from"), "{e}");
        let (d, p) = parts(&[shard(1, 3), shard(2, 3), shard(2, 3), shard(3, 3)], 10);
        let e = check_complete(d.path(), &p).unwrap_err().to_string();
        assert!(e.contains("shard 2/3 is in") && e.contains("twice"), "{e}");
        let (d, p) = parts(&[shard(1, 3), shard(2, 4)], 10);
        let e = check_complete(d.path(), &p).unwrap_err().to_string();
        assert!(e.contains("parts of different N"), "{e}");
        let (d, p) = parts(&[shard(1, 2), shard(2, 2)], 10);
        assert_eq!(check_complete(d.path(), &p).unwrap(), 2);
        let sweep = OptimiseParts::new(d.path(), &p).unwrap();
        assert_eq!(sweep.problem(), PathBuf::from("p.toml"));
        // Two sweeps' parts in one folder are two problems, not shards given twice.
        let (d, mut p) = parts(&[shard(1, 2), shard(1, 2)], 10);
        p[1].json["problem"] = "q.toml".into();
        let e = OptimiseParts::new(d.path(), &p).unwrap_err().to_string();
        assert!(
            e.contains("not of one problem: problem file p.toml in"),
            "{e}"
        );
    }

    #[test]
    fn folders_without_parts_and_unknown_kinds_are_refused() {
        let d = tempfile::tempdir().unwrap();
        let e = read_parts(d.path()).unwrap_err().to_string();
        assert!(e.contains("no part files"), "{e}");
        std::fs::write(
            d.path().join("a.json"),
            "{\"kind\": \"dance\", \"shard\": \"1/1\"}",
        )
        .unwrap();
        let e = read_parts(d.path()).unwrap_err().to_string();
        assert!(e.contains("unknown part kind `dance`"), "{e}");
        std::fs::write(d.path().join("a.json"), "[1, 2]").unwrap();
        let e = read_parts(d.path()).unwrap_err().to_string();
        assert!(e.contains("a.json") && e.contains("not a part file"), "{e}");
    }
}
