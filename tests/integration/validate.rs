//! `sorofit validate`: the coverage self-check's JSON contract, its determinism for a seed at
//! any thread count, a coverage that means something on a fit whose intervals are exact, and
//! the errors of what it cannot validate.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

fn sorofit(args: &[&str], cwd: &Path, threads: Option<&str>) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sorofit"));
    c.args(args).current_dir(cwd);
    if let Some(t) = threads {
        c.env("RAYON_NUM_THREADS", t);
    }
    c.output().expect("run sorofit")
}

/// A pull-test-only inchworm experiment on the shipped force–span file: a straight line, whose
/// linearised intervals are exact, so their coverage must come out near 95 %.
fn pull_test(dir: &Path) -> PathBuf {
    let toml = dir.join("pull.toml");
    let data = repo().join("datasets/inchworm/force_span.csv");
    std::fs::write(
        &toml,
        format!(
            "name = \"pull\"\nmodel = \"inchworm\"\n[[data]]\nkind = \"force-span\"\n\
             path = \"{}\"\n[params]\nk = {{ value = 20.0 }}\nrest_span = {{ value = 35.0 }}\n",
            data.display()
        ),
    )
    .unwrap();
    toml
}

fn without_timing(mut v: serde_json::Value) -> serde_json::Value {
    v.as_object_mut().unwrap().remove("elapsed_s");
    v
}

#[test]
fn coverage_json_has_the_issues_keys_and_is_the_same_at_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let toml = pull_test(dir.path());
    let mut runs = Vec::new();
    for (threads, name) in [("1", "one.json"), ("2", "two.json")] {
        let o = sorofit(
            &[
                "validate",
                toml.to_str().unwrap(),
                "--replicates",
                "120",
                "--seed",
                "4",
                "--out",
                name,
                "--report",
                "rep",
                "--quiet",
            ],
            dir.path(),
            Some(threads),
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.code() == Some(0), "{err}");
        let text = std::fs::read_to_string(dir.path().join(name)).unwrap();
        runs.push(serde_json::from_str::<serde_json::Value>(&text).unwrap());
    }
    let v = &runs[0];
    assert_eq!(v["replicates"], 120);
    assert_eq!(v["seed"], 4);
    assert_eq!(v["failed"], 0);
    assert!(v["provenance"]["config_sha256"].is_string());
    for p in ["k", "rest_span"] {
        for m in ["ci95", "covariance"] {
            let c = v["coverage"][p][m].as_f64().unwrap();
            // 120 refits of exact intervals: the binomial 99.9 % range of 95 % is 87–100 %.
            assert!((0.87..=1.0).contains(&c), "{p} {m}: {c}");
        }
        let detail = &v["coverage_detail"][p]["ci95"];
        let (lo, hi) = (
            detail["interval"][0].as_f64().unwrap(),
            detail["interval"][1].as_f64().unwrap(),
        );
        assert!(lo < detail["fraction"].as_f64().unwrap() && hi <= 1.0);
    }
    assert_eq!(v["refits"].as_array().unwrap().len(), 120);
    assert_eq!(
        without_timing(runs[0].clone()),
        without_timing(runs[1].clone()),
        "one thread and two differ"
    );
    // The report: a page and the intervals figure, listed in the index beside it.
    let page = std::fs::read_to_string(dir.path().join("rep/index.html")).unwrap();
    assert!(page.contains("Coverage of the 95 % intervals"), "{page}");
    assert!(dir.path().join("rep/intervals.svg").is_file());
}

#[test]
fn a_fit_that_cannot_draw_replicates_is_refused_with_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    let toml = repo().join("fits/rolling_bending.toml");
    let o = sorofit(
        &[
            "validate",
            toml.to_str().unwrap(),
            "--replicates",
            "5",
            "--out",
            "v.json",
            "--report",
            "rep",
        ],
        dir.path(),
        None,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("cannot draw replicates"), "{err}");
    assert!(!dir.path().join("v.json").exists());
}

#[test]
fn zero_or_too_many_replicates_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let toml = pull_test(dir.path());
    let o = sorofit(
        &["validate", toml.to_str().unwrap(), "--replicates", "0"],
        dir.path(),
        None,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--replicates must be at least 1"), "{err}");
    let o = sorofit(
        &[
            "validate",
            toml.to_str().unwrap(),
            "--replicates",
            "1000000000",
        ],
        dir.path(),
        None,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("at most 10000"), "{err}");
}

#[test]
fn snake_tracks_compared_from_their_first_frame_are_redrawn_about_it() {
    let dir = tempfile::tempdir().unwrap();
    let toml = repo().join("fits/snake.toml");
    let o = sorofit(
        &[
            "validate",
            toml.to_str().unwrap(),
            "--replicates",
            "1",
            "--out",
            "v.json",
            "--report",
            "rep",
            "--quiet",
        ],
        dir.path(),
        None,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(matches!(o.status.code(), Some(0 | 1)), "{err}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("v.json")).unwrap()).unwrap();
    assert_eq!(v["failed"], 0, "{}", v["refits"]);
    // A replicate refitted near the truth: its RMS normalised residual is of order one.
    let rmse = v["refits"][0]["rmse"].as_f64().unwrap();
    assert!((0.7..1.4).contains(&rmse), "rmse {rmse}");
}
