//! Sharded sweeps through the `sorofit` binary: `sweep --shard I/3` three times then `merge`
//! gives what one `optimise` gives, byte for byte apart from the wall times (`elapsed_s`), side
//! files included (inchworm_fastest, rolling_steepest; snake_fastest takes too long for a test:
//! its grid is 2000 simulations); a shard missing or given twice, parts of another problem or of
//! a changed one, and a bad `--shard` are errors that name what is wrong.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `sorofit ARGS --quiet` in `cwd`.
fn run(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sorofit"))
        .args(args)
        .arg("--quiet")
        .current_dir(cwd)
        .output()
        .unwrap()
}

/// [`run`], which must succeed.
fn ok(args: &[&str], cwd: &Path) -> Output {
    let o = run(args, cwd);
    assert!(
        o.status.success(),
        "sorofit {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// [`run`], which must fail with exit code 2; its standard error.
fn fails(args: &[&str], cwd: &Path) -> String {
    let o = run(args, cwd);
    assert_eq!(o.status.code(), Some(2), "sorofit {args:?} should fail");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A folder holding the shipped problem `name` and the fit it reads, as `fits/` lays them out;
/// returns the folder and the problem's path inside it.
fn problem(name: &str, fit: &str) -> (tempfile::TempDir, String) {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(d.path().join("fits/optimise")).unwrap();
    for f in [format!("optimise/{name}.toml"), fit.to_string()] {
        std::fs::copy(repo.join("fits").join(&f), d.path().join("fits").join(&f)).unwrap();
    }
    for out in ["one", "two"] {
        std::fs::create_dir(d.path().join(out)).unwrap();
    }
    (d, format!("fits/optimise/{name}.toml"))
}

/// `path`'s text without its lines holding a wall time.
fn untimed(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.contains("\"elapsed_s\""), "{}", path.display());
    text.lines()
        .filter(|l| !l.trim_start().starts_with("\"elapsed_s\""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Sweeps `toml` (in `d`) in `n` shards into `d/parts`.
fn sweep(d: &Path, toml: &str, n: usize) -> PathBuf {
    for i in 1..=n {
        ok(
            &[
                "sweep",
                toml,
                "--shard",
                &format!("{i}/{n}"),
                "--out",
                "parts",
            ],
            d,
        );
    }
    d.join("parts")
}

/// Optimises problem `name` once and in three shards merged, and checks the two write the same
/// JSON and the same `side` files.
fn merged_equals_unsharded(name: &str, fit: &str, side: &[String]) {
    let (dir, toml) = problem(name, fit);
    let d = dir.path();
    let json = format!("{name}.json");
    ok(
        &[
            "optimise",
            &toml,
            "--out",
            &format!("one/{json}"),
            "--report",
            "one/report",
        ],
        d,
    );
    let parts = sweep(d, &toml, 3);
    assert_eq!(std::fs::read_dir(&parts).unwrap().count(), 3);
    let o = ok(
        &[
            "merge",
            "parts",
            "--out",
            &format!("two/{json}"),
            "--report",
            "two/report",
        ],
        d,
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("merged 3 parts"));
    let (one, two) = (d.join("one"), d.join("two"));
    assert_eq!(
        untimed(&one.join(&json)),
        untimed(&two.join(&json)),
        "{name}"
    );
    for f in side {
        let (a, b) = (
            std::fs::read(one.join(f)).unwrap(),
            std::fs::read(two.join(f)),
        );
        assert_eq!(a, b.unwrap(), "{f}");
    }
}

#[test]
fn three_inchworm_shards_merged_equal_one_optimisation() {
    merged_equals_unsharded("inchworm_fastest", "inchworm.json", &[]);
}

#[test]
fn three_rolling_shards_merged_equal_one_optimisation_with_its_schedule() {
    merged_equals_unsharded(
        "rolling_steepest",
        "rolling_contact.json",
        &["rolling_steepest_schedule.csv".into()],
    );
}

#[test]
fn a_missing_or_twice_given_shard_and_a_changed_problem_are_named() {
    let (dir, toml) = problem("inchworm_fastest", "inchworm.json");
    let d = dir.path();
    let merge = ["merge", "parts", "--out", "two/m.json"];
    let parts = sweep(d, &toml, 4);
    let part = |i: usize| parts.join(format!("inchworm_fastest.optimise.{i}-of-4.json"));
    // Twice: a copy of shard 2/4 under another name.
    std::fs::copy(part(2), parts.join("copy.json")).unwrap();
    let e = fails(&merge, d);
    assert!(e.contains("shard 2/4 is in parts twice"), "{e}");
    assert!(e.contains("copy.json") && e.contains("2-of-4.json"), "{e}");
    std::fs::remove_file(parts.join("copy.json")).unwrap();
    // Missing.
    let third = std::fs::read(part(3)).unwrap();
    std::fs::remove_file(part(3)).unwrap();
    let e = fails(&merge, d);
    assert!(e.contains("shard 3/4 is missing from parts"), "{e}");
    // A part of another N.
    ok(&["sweep", &toml, "--shard", "3/5", "--out", "parts"], d);
    let e = fails(&merge, d);
    assert!(e.contains("parts of different N"), "{e}");
    std::fs::remove_file(parts.join("inchworm_fastest.optimise.3-of-5.json")).unwrap();
    std::fs::write(part(3), &third).unwrap();
    // The problem edited since the sweep.
    let p = d.join(&toml);
    let text = std::fs::read_to_string(&p).unwrap();
    std::fs::write(&p, format!("{text}\n# edited\n")).unwrap();
    let e = fails(&merge, d);
    assert!(e.contains("changed since the sweep"), "{e}");
    std::fs::write(&p, text).unwrap();
    ok(&merge, d);
    assert!(d.join("two/m.json").is_file());
    // A part of another kind, and an empty folder.
    std::fs::write(
        parts.join("x.json"),
        "{\"kind\": \"validate2\", \"shard\": \"1/1\"}",
    )
    .unwrap();
    let e = fails(&merge, d);
    assert!(e.contains("unknown part kind `validate2`"), "{e}");
    std::fs::create_dir(d.join("empty")).unwrap();
    let e = fails(&["merge", "empty", "--out", "two/m.json"], d);
    assert!(e.contains("no part files"), "{e}");
}

#[test]
fn a_bad_shard_is_an_error_before_anything_runs() {
    let (dir, toml) = problem("inchworm_fastest", "inchworm.json");
    let d = dir.path();
    for bad in ["0/4", "5/4", "a/b", "4", "1/0"] {
        let e = fails(&["sweep", &toml, "--shard", bad, "--out", "parts"], d);
        assert!(
            e.contains("--shard") && e.contains("expected I/N"),
            "{bad}: {e}"
        );
    }
    assert!(!d.join("parts").exists());
}
