//! Data files, experiment and problem files, units and bounds.

use std::path::{Path, PathBuf};

use super::{refused, sorofit, text};

/// The shipped datasets, by absolute path (the tests run in a temporary folder).
fn datasets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets")
}

/// Writes `name` with `contents` in `dir` and returns its name, for use as an argument.
fn put<'a>(dir: &Path, name: &'a str, contents: &str) -> &'a str {
    std::fs::write(dir.join(name), contents).unwrap();
    name
}

/// The shipped inchworm experiment with `params` as its `[params]` table.
fn inchworm(params: &str) -> String {
    let d = datasets();
    format!(
        "name = \"w\"\nmodel = \"inchworm\"\n\
         [[data]]\nkind = \"force-span\"\npath = {:?}\n\
         [[data]]\nkind = \"speed-sweep\"\npath = {:?}\n\
         [params]\n{params}\n",
        d.join("inchworm/force_span.csv"),
        d.join("inchworm/speed_sweep.csv"),
    )
}

const BETA: &str = "beta = { value = 1.5e-3, min = 1e-5, max = 1e-1 }\n";
const FREE: &str = "k = { value = 20.0, min = 1.0, max = 200.0 }\n\
                    beta = { value = 1.5e-3, min = 1e-5, max = 1e-1 }\n";

fn check(dir: &Path, file: &str, kind: &str) -> std::process::Output {
    sorofit(&["check", file, "--kind", kind], dir)
}

#[test]
fn bounds_must_be_finite_and_inside_the_models_range() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (params, needle) in [
        // An infinite bound used to fit with exit 0 and skip the gating profile.
        (
            "mu_static = { value = 1.3, min = -inf, max = 5.0 }",
            "`params.mu_static`: parameter `mu_static`: min = -inf is not a finite number",
        ),
        (
            "k = { value = 20.0, max = inf }",
            "max = inf is not a finite",
        ),
        (
            "k = { value = 20.0, min = nan }",
            "min = NaN is not a finite",
        ),
        ("k = { value = nan }", "value = NaN is not a finite"),
        (
            "k = { value = 20.0, min = 0.1 }",
            "min = 0.1 N/m is outside the model's range [1, 500] N/m",
        ),
        (
            "k = { value = 20.0, min = 20.0, max = 20.0 }",
            "min = max = 20 N/m leaves a free parameter no room; fix it with `vary = false`",
        ),
    ] {
        let f = put(d, "e.toml", &inchworm(&format!("{BETA}{params}")));
        refused(&sorofit(&["fit", f], d), needle);
    }
    // min = max is fine on a fixed parameter.
    let f = put(
        d,
        "e.toml",
        &inchworm("k = { value = 20.0, min = 20.0, max = 20.0, vary = false }"),
    );
    refused(&sorofit(&["fit", f], d), "no parameter is free");
}

#[test]
fn a_dataset_listed_twice_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let fs = datasets().join("inchworm/force_span.csv");
    let sw = datasets().join("inchworm/speed_sweep.csv");
    // The third entry names the first one's file by another path.
    let again = datasets().join("inchworm/../inchworm/force_span.csv");
    let entry = |kind: &str, p: &Path| format!("[[data]]\nkind = \"{kind}\"\npath = {p:?}\n");
    let text = format!(
        "name = \"w\"\nmodel = \"inchworm\"\n{}{}{}[params]\n{FREE}",
        entry("force-span", &fs),
        entry("speed-sweep", &sw),
        entry("force-span", &again)
    );
    let f = put(d, "e.toml", &text);
    let o = sorofit(&["fit", f], d);
    refused(&o, "e.toml: `data[2]`: ");
    refused(&o, "(data[0] and data[2])");
}

#[test]
fn problem_files_refuse_unknown_objectives_keys_and_reversed_limits() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (model, body, needle) in [
        (
            "inchworm",
            "objective = \"efficiency\"\n",
            "p.toml: `objective`: `efficiency` is not an objective of the inchworm model (expected: \"speed\")",
        ),
        (
            "snake",
            "objective = \"efficiency\"\n",
            "is not an objective of the snake model (expected: \"speed\")",
        ),
        (
            "rolling",
            "objective = \"efficiency\"\n",
            "(expected: \"speed\" or \"slope\")",
        ),
        (
            "inchworm",
            "[limits]\nvoltage_min = 5.0\nvoltage_max = 3.0\n",
            "`limits.voltage_min`: 5 kV is greater than voltage_max = 3 kV",
        ),
        (
            "snake",
            "[limits]\nfrequency = [0.6, 0.05]\n",
            "`limits.frequency`: min 0.6 is greater than max 0.05",
        ),
        (
            "rolling",
            "[limits]\np1 = [0.0, 0.3]\n",
            "`limits.p1`: (0.0, 0.3) MPa: expected within [0, 0.2] MPa",
        ),
        ("rolling", "[limits]\nstifen = [0.3, 2.0]\n", "`limits.stifen`: unknown limit"),
        ("snake", "[set]\nUt = 5.0\n", "`set.Ut`"),
        ("inchworm", "[sett]\nk = 5.0\n", "`sett`: unknown key"),
    ] {
        let f = put(d, "p.toml", &format!("name = \"p\"\nmodel = \"{model}\"\n{body}"));
        let o = sorofit(&["optimise", f, "--out", "o.json"], d);
        refused(&o, needle);
        assert!(!d.join("o.json").exists());
    }
}

#[test]
fn check_runs_the_value_checks_fit_runs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sweep = "voltage [kV],frequency [Hz],speed [mm/s]\n7,5,3\n7,-10,4\n8,5,3.5\n";
    let f = put(d, "sweep.csv", sweep);
    refused(
        &check(d, f, "speed-sweep"),
        "sweep.csv:3:2: column `frequency`: `-10`: expected a frequency > 0",
    );
    let fs = datasets().join("inchworm/force_span.csv");
    let exp = format!(
        "name = \"w\"\nmodel = \"inchworm\"\n[[data]]\nkind = \"force-span\"\npath = {fs:?}\n\
         [[data]]\nkind = \"speed-sweep\"\npath = \"sweep.csv\"\n[params]\n{FREE}"
    );
    let e = put(d, "e.toml", &exp);
    // `fit` refuses the same file at the same cell, and names the experiment's key too.
    let o = sorofit(&["fit", e], d);
    refused(&o, "e.toml: `data[1].path`: ");
    refused(&o, "sweep.csv:3:2: column `frequency`");
    for (text, kind, needle) in [
        (
            "voltage [kV],frequency [Hz],speed [mm/s]\n-7,5,3\n",
            "speed-sweep",
            "t.csv:2:1: column `voltage`: `-7`: expected a voltage amplitude >= 0",
        ),
        (
            "voltage [kV],frequency [Hz],speed [mm/s],speed_std [mm/s]\n7,5,3,-1\n",
            "speed-sweep",
            "t.csv:2:4: column `speed_std`: `-1`: expected a standard deviation >= 0",
        ),
        (
            "voltage [kV],frequency [Hz],speed [mm/s],n\n7,5,3,0\n",
            "speed-sweep",
            "t.csv:2:4: column `n`: `0` is not a positive integer",
        ),
        (
            "t [s],x [mm],y [mm]\n0,0,0\n0,1,1\n",
            "com-track",
            "t.csv:3:1: time not strictly increasing",
        ),
    ] {
        let f = put(d, "t.csv", text);
        refused(&check(d, f, kind), needle);
    }
}

#[test]
fn other_data_problems() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let f = put(d, "t.csv", "trial,span [mm],force [mN]\na,40,1\n,41,2\n");
    refused(
        &check(d, f, "force-span"),
        "t.csv:3:1: column `trial`: empty cell, expected the row's trial label",
    );
    let f = put(
        d,
        "t.csv",
        "trial,t [s],x [mm],y [mm]\na,0,0,0\nb,0,0,0\na,1,1,1\n",
    );
    refused(
        &check(d, f, "com-track"),
        "t.csv:3:0: trial `b` has one row: a com-track trial needs at least 2 samples",
    );
    let long = "9".repeat(40) + &"x".repeat(400);
    let f = put(d, "t.csv", &format!("span [mm],force [mN]\n40,{long}\n"));
    let o = check(d, f, "force-span");
    refused(&o, "t.csv:2:2: column `force`: `9999");
    let (_, err) = text(&o);
    assert!(err.contains("…") && !err.contains(&long), "{err}");
    // A repeated row is a warning, not an error.
    let f = put(d, "t.csv", "span [mm],force [mN]\n40,1\n41,2\n40,1\n");
    let o = check(d, f, "force-span");
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(
        out.contains("warning: t.csv:4:0: row repeats line 2 exactly"),
        "{out}"
    );
}

#[test]
fn units_excel_separator_and_near_misses() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let f = put(
        d,
        "t.csv",
        "sep=;\nt [s];x [µm];y [μm];theta [°]\n0;0;0;0\n1;1500;0;90\n",
    );
    let o = check(d, f, "com-track");
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(out.contains("x [µm]") && out.contains("1500"), "{out}");
    let f = put(d, "t.csv", "span [um],force [mN]\n40,1\n41,2\n");
    assert_eq!(check(d, f, "force-span").status.code(), Some(0));
    let f = put(d, "t.csv", "pressure [kpa],curvature [1/m]\n1,1\n");
    refused(
        &check(d, f, "free-bending"),
        "t.csv:1:1: column `pressure`: unknown unit `kpa`, expected a pressure (Pa, kPa, MPa, bar, psi); did you mean `kPa`?",
    );
    let f = put(d, "t.csv", "pressure [mPa],curvature [1/m]\n1,1\n");
    refused(
        &check(d, f, "free-bending"),
        "did you mean `MPa`, `Pa` or `kPa`?",
    );
}

#[test]
fn sigma_carries_a_unit_of_the_right_dimension() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let with_sigma = |sigma: &str| {
        inchworm(FREE).replacen(
            "kind = \"force-span\"\n",
            &format!("kind = \"force-span\"\nsigma = {sigma}\n"),
            1,
        )
    };
    let f = put(d, "e.toml", &with_sigma("\"3 mm/s\""));
    refused(
        &sorofit(&["fit", f], d),
        "e.toml: `data[0].sigma`: `3 mm/s`: `mm/s` is a velocity, but a force-span dataset's sigma is a force",
    );
    let f = put(d, "e.toml", &with_sigma("\"3 mn\""));
    refused(&sorofit(&["fit", f], d), "did you mean `mN`?");
    let f = put(d, "e.toml", &with_sigma("-3"));
    refused(
        &sorofit(&["fit", f], d),
        "`data[0].sigma`: -3: expected a positive",
    );
}

#[test]
fn check_rejects_bad_files_with_file_line_column() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.csv");
    std::fs::write(&p, "# a comment\nspan [mm],force [mN]\n40,1\n41,abc\n").unwrap();
    let o = sorofit(&["check", "bad.csv", "--kind", "force-span"], dir.path());
    refused(&o, "bad.csv:4:2:");
    refused(&o, "abc");
}

#[test]
fn sigma_on_free_bending_data_is_refused_not_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let data = datasets().join("marchese2015/free_bending_pleated.csv");
    let exp = format!(
        "name = \"b\"\nmodel = \"rolling\"\n[[data]]\nkind = \"free-bending\"\npath = {data:?}\n\
         sigma = \"1 kPa\"\n[params]\nc1 = {{ value = 3.0 }}\nc2 = {{ value = -50.0 }}\n\
         c3 = {{ value = 1000.0 }}\n"
    );
    let f = put(d, "e.toml", &exp);
    refused(
        &sorofit(&["fit", f], d),
        "e.toml: `data[0].sigma`: the free-bending fit does not use `sigma`",
    );
}

#[test]
fn rolling_track_cycles_beyond_the_memory_limit_are_refused_with_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let track = datasets().join("rolling/track_level.csv");
    let exp = format!(
        "name = \"r\"\nmodel = \"rolling\"\n[[data]]\nkind = \"com-track\"\npath = {track:?}\n\
         cycles = 101\n[params]\nmu = {{ value = 0.5, min = 0.2, max = 1.2 }}\n"
    );
    let f = put(d, "e.toml", &exp);
    refused(
        &sorofit(&["fit", f], d),
        "e.toml: `data[0].cycles`: 101: expected an integer from 1 to 100",
    );
}
