//! The same JSON for any thread count: real fits and an optimisation, run through the binary
//! with `RAYON_NUM_THREADS=1` and `=2`, single and all together under `all` (whose jobs then run
//! at once), compared field by field but for the wall times.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A copy of the shipped experiment files `fits` and problem files `problems`, with the
/// datasets they read, in a temporary folder laid out as the repository is.
fn project(fits: &[&str], problems: &[&str]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let opt = dir.path().join("fits/optimise");
    std::fs::create_dir_all(&opt).unwrap();
    for f in fits {
        std::fs::copy(root().join("fits").join(f), dir.path().join("fits").join(f)).unwrap();
    }
    for p in problems {
        std::fs::copy(root().join("fits/optimise").join(p), opt.join(p)).unwrap();
    }
    for d in ["inchworm", "marchese2015"] {
        let to = dir.path().join("datasets").join(d);
        std::fs::create_dir_all(&to).unwrap();
        for e in std::fs::read_dir(root().join("datasets").join(d)).unwrap() {
            let e = e.unwrap();
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
    dir
}

fn sorofit(args: &[&str], cwd: &Path, threads: usize) {
    let o = Command::new(env!("CARGO_BIN_EXE_sorofit"))
        .args(args)
        .current_dir(cwd)
        .env("RAYON_NUM_THREADS", threads.to_string())
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{args:?} with {threads} threads: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The JSON at `path` with its wall times (`elapsed_s`, wherever they are) removed: the only
/// fields a run may honestly change.
fn json(path: &Path) -> serde_json::Value {
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.retain(|k, _| k != "elapsed_s");
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    strip(&mut v);
    v
}

/// Every JSON a run wrote under `dir` (reports' summaries included; the input datasets' truth
/// files are not outputs), by path relative to it.
fn jsons(dir: &Path) -> Vec<(PathBuf, serde_json::Value)> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                if !p.ends_with("datasets") {
                    todo.push(p);
                }
            } else if p.extension().is_some_and(|x| x == "json") {
                out.push((p.strip_prefix(dir).unwrap().to_path_buf(), json(&p)));
            }
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

const FITS: [&str; 2] = ["inchworm.toml", "marchese_pleated.toml"];
const PROBLEMS: [&str; 1] = ["inchworm_fastest.toml"];

#[test]
fn a_fit_writes_the_same_json_on_one_thread_and_two() {
    let runs: Vec<serde_json::Value> = [1, 2]
        .map(|threads| {
            let dir = project(&FITS[..1], &[]);
            sorofit(
                &["--quiet", "fit", "fits/inchworm.toml"],
                dir.path(),
                threads,
            );
            json(&dir.path().join("fits/inchworm.json"))
        })
        .into();
    assert_eq!(runs[0], runs[1]);
}

#[test]
fn all_writes_the_same_jsons_on_one_thread_and_two_as_the_jobs_alone() {
    let all: Vec<Vec<(PathBuf, serde_json::Value)>> = [1, 2]
        .map(|threads| {
            let dir = project(&FITS, &PROBLEMS);
            sorofit(&["--quiet", "all"], dir.path(), threads);
            jsons(dir.path())
        })
        .into();
    // Three results, three report summaries.
    assert_eq!(
        all[0].len(),
        6,
        "{:?}",
        all[0].iter().map(|j| &j.0).collect::<Vec<_>>()
    );
    assert_eq!(all[0], all[1]);
    // The jobs one by one, the optimisation reading the fit just written, as `all` must.
    let dir = project(&FITS, &PROBLEMS);
    for f in FITS {
        sorofit(&["--quiet", "fit", &format!("fits/{f}")], dir.path(), 2);
    }
    sorofit(
        &["--quiet", "optimise", "fits/optimise/inchworm_fastest.toml"],
        dir.path(),
        2,
    );
    assert_eq!(jsons(dir.path()), all[1]);
}
