//! The real `sorofit` binary on real files: the CLI contract of the issues (commands, flags,
//! exit codes, error format, output columns and JSON keys).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sorofit(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sorofit"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run sorofit")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// The real Marchese et al. (2015) measurements shipped in `datasets/marchese2015`.
fn marchese_data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/marchese2015")
}

#[test]
fn check_accepts_the_real_free_bending_files() {
    let dir = tempfile::tempdir().unwrap();
    for f in ["free_bending_pleated.csv", "free_bending_ribbed.csv"] {
        let p = marchese_data().join(f);
        let o = sorofit(
            &["check", p.to_str().unwrap(), "--kind", "free-bending"],
            dir.path(),
        );
        let (out, err) = text(&o);
        assert_eq!(o.status.code(), Some(0), "{f}: {err}");
        assert!(out.contains("pressure") && out.contains("kPa"), "{out}");
        assert!(out.contains("curvature") && out.contains("1/m"), "{out}");
    }
}

#[test]
fn models_lists_every_parameter_with_unit_and_range() {
    let dir = tempfile::tempdir().unwrap();
    let o = sorofit(&["models", "--json"], dir.path());
    assert_eq!(o.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let worm = v["inchworm"].as_array().unwrap();
    let beta = worm.iter().find(|p| p["name"] == "beta").unwrap();
    assert_eq!(beta["unit"], "N/kV²");
    assert_eq!(beta["default"], 2.2e-3);
    assert_eq!(beta["min"], 1e-5);
    let o = sorofit(&["models"], dir.path());
    let (out, _) = text(&o);
    assert!(out.contains("rest_span") && out.contains("mm"), "{out}");
}

#[test]
fn simulate_writes_the_contract_columns_and_prints_the_speed() {
    let dir = tempfile::tempdir().unwrap();
    let o = sorofit(
        &[
            "simulate",
            "inchworm",
            "--voltage",
            "9",
            "--frequency",
            "16",
            "--duration",
            "2",
            "--out",
            "sim.csv",
        ],
        dir.path(),
    );
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    let csv = std::fs::read_to_string(dir.path().join("sim.csv")).unwrap();
    assert_eq!(
        csv.lines().next().unwrap(),
        "t [s],x_front [mm],x_hind [mm],voltage [kV],x_com [mm]"
    );
    assert!(csv.lines().count() > 1900, "2 s at 1 ms");
    let speed: f64 = out
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .next()
        .unwrap();
    assert!(speed > 100.0 && speed < 250.0, "{out}");
    // The written file is itself a valid com-track-like table: sorofit reads its own output.
    let last = csv.lines().last().unwrap();
    let v: Vec<f64> = last.split(',').map(|c| c.parse().unwrap()).collect();
    assert_eq!(v.len(), 5);
    // The CoM lies between the feet, nearer the heavier hind feet (3.5 g against 1.5 g).
    assert!(v[2] < v[4] && v[4] < v[1], "{v:?}");
    assert!(
        (v[4] - (1.5 * v[1] + 3.5 * v[2]) / 5.0).abs() < 1e-5,
        "{v:?}"
    );
}

/// Synthetic data, fit, optimise: the whole chain through the binary, with the JSON contract.
#[test]
fn synth_fit_optimise_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = sorofit(
        &[
            "synth",
            "inchworm",
            "--seed",
            "11",
            "--set",
            "k=30",
            "--out-dir",
            "data",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o).1);
    std::fs::write(
        d.join("e.toml"),
        r#"name = "worm"
model = "inchworm"
seed = 3
[[data]]
kind = "force-span"
path = "data/force_span.csv"
[[data]]
kind = "speed-sweep"
path = "data/speed_sweep.csv"
[params]
k = { value = 20.0, min = 1.0, max = 200.0 }
rest_span = { value = 35.0 }
beta = { value = 1.5e-3 }
mu_static = { value = 1.3 }
body_damping = { value = 0.08 }
"#,
    )
    .unwrap();
    let o = sorofit(&["--quiet", "fit", "e.toml"], d);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    let fit: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("worm.json")).unwrap()).unwrap();
    for key in [
        "model",
        "name",
        "params",
        "cost",
        "rmse",
        "n_data",
        "n_free",
        "termination",
        "evaluations",
        "warnings",
        "correlation",
        "provenance",
        "elapsed_s",
    ] {
        assert!(fit.get(key).is_some(), "missing key {key}");
    }
    let k = &fit["params"]["k"];
    for key in ["value", "unit", "stderr", "ci95", "vary"] {
        assert!(k.get(key).is_some(), "params.k lacks {key}");
    }
    let [lo, hi] = [
        k["ci95"][0].as_f64().unwrap(),
        k["ci95"][1].as_f64().unwrap(),
    ];
    assert!(lo < 30.0 && 30.0 < hi, "true k = 30 outside [{lo}, {hi}]");
    let prov = &fit["provenance"];
    assert_eq!(prov["seed"], 3);
    assert_eq!(prov["datasets"].as_array().unwrap().len(), 2);
    assert_eq!(prov["datasets"][0]["sha256"].as_str().unwrap().len(), 64);
    for f in ["index.html", "residuals.svg", "feet.svg", "summary.json"] {
        assert!(d.join("reports/worm").join(f).is_file(), "{f}");
    }
    assert!(d.join("reports/index.html").is_file());

    // Identical inputs give identical JSON apart from elapsed_s.
    let o = sorofit(&["--quiet", "fit", "e.toml", "--out", "again.json"], d);
    assert_eq!(o.status.code(), Some(0));
    let strip = |p: &str| {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join(p)).unwrap()).unwrap();
        v.as_object_mut().unwrap().remove("elapsed_s");
        v
    };
    assert_eq!(strip("worm.json"), strip("again.json"));

    // A bare `--report NAME` (no folder) writes the report and lists it in ./index.html.
    let o = sorofit(
        &[
            "--quiet",
            "fit",
            "e.toml",
            "--out",
            "bare.json",
            "--report",
            "bare",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o).1);
    assert!(d.join("bare/summary.json").is_file());
    assert!(std::fs::read_to_string(d.join("index.html"))
        .unwrap()
        .contains("bare"));

    std::fs::write(
        d.join("p.toml"),
        "name = \"fast\"\nmodel = \"inchworm\"\nfit = \"worm.json\"\n[limits]\nvoltage_max = 8.0\nfrequency = [2.0, 30.0]\n",
    )
    .unwrap();
    let o = sorofit(&["--quiet", "optimise", "p.toml"], d);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    let opt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("fast.json")).unwrap()).unwrap();
    let v = opt["schedule"]["voltage"]["value"].as_f64().unwrap();
    let f = opt["schedule"]["frequency"]["value"].as_f64().unwrap();
    assert!(v <= 8.0 + 1e-9, "voltage {v} kV above the 8 kV limit");
    assert!((2.0..=30.0).contains(&f), "frequency {f}");
    assert!(opt["predicted"]["speed"]["stderr"].as_f64().unwrap() > 0.0);
}

#[test]
fn simulate_snake_and_frechet_between_tracks() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (f, out) in [("0.25", "a.csv"), ("0.2", "b.csv")] {
        let o = sorofit(
            &[
                "simulate",
                "snake",
                "--pressure",
                "4.5",
                "--frequency",
                f,
                "--duration",
                "6",
                "--out",
                out,
            ],
            d,
        );
        let (stdout, err) = text(&o);
        assert_eq!(o.status.code(), Some(0), "{err}");
        assert!(stdout.contains("mm/s"), "{stdout}");
    }
    let csv = std::fs::read_to_string(d.join("a.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.starts_with("t [s],x [mm],y [mm],heading [rad],link0_x [mm]"),
        "{header}"
    );
    assert_eq!(header.split(',').count(), 4 + 3 * 5, "five links' poses");
    let last_number = |o: &Output| -> f64 {
        text(o)
            .0
            .split_whitespace()
            .last()
            .and_then(|w| w.parse().ok())
            .unwrap()
    };
    // A track against itself is at distance 0; two different gaits are not, and the raw
    // distance is in mm while the normalised one is in percent of the measured track's diagonal.
    let same = sorofit(&["frechet", "a.csv", "a.csv"], d);
    assert_eq!(last_number(&same), 0.0);
    let raw = sorofit(&["frechet", "b.csv", "a.csv", "--normalise", "none"], d);
    let pct = sorofit(&["frechet", "b.csv", "a.csv"], d);
    let (raw, pct) = (last_number(&raw), last_number(&pct));
    assert!(raw > 0.0 && pct > 0.0, "{raw} {pct}");
    let ds = sorofit(&["check", "a.csv", "--kind", "com-track"], d);
    assert_eq!(ds.status.code(), Some(0));
    let bad = sorofit(&["frechet", "a.csv", "missing.csv"], d);
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn simulate_rolling_writes_the_contract_columns() {
    let dir = tempfile::tempdir().unwrap();
    let o = sorofit(&["simulate", "rolling", "--out", "roll.csv"], dir.path());
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(out.contains("stride") && out.contains("mm"), "{out}");
    let csv = std::fs::read_to_string(dir.path().join("roll.csv")).unwrap();
    assert_eq!(
        csv.lines().next().unwrap(),
        "t [s],x [mm],y [mm],phi [rad],p1 [MPa],p2 [MPa],p3 [MPa]"
    );
    // The paper schedule lasts 5 s: the last row is at its end, with every edge vented again.
    let last: Vec<f64> = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!((last[0] - 5.0).abs() < 1e-9, "{last:?}");
    assert!(last[4..].iter().all(|p| p.abs() < 1e-9), "{last:?}");
    let bad = sorofit(
        &[
            "simulate",
            "rolling",
            "--ground-edge",
            "4",
            "--out",
            "x.csv",
        ],
        dir.path(),
    );
    assert_eq!(bad.status.code(), Some(2));

    // Two cycles: one line per cycle, 10 s of samples, and in cycle 2 the roles have moved on
    // (edge 2 stiffened, edge 3 bent, edge 1 free), as the robot now rests on edge 3.
    let o = sorofit(
        &[
            "simulate", "rolling", "--cycles", "2", "--dt", "0.1", "--out", "two.csv",
        ],
        dir.path(),
    );
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(
        out.contains("cycle 1:") && out.contains("cycle 2:"),
        "{out}"
    );
    let rows: Vec<Vec<f64>> = std::fs::read_to_string(dir.path().join("two.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert!((rows.last().unwrap()[0] - 10.0).abs() < 1e-9);
    let at = rows.iter().find(|r| (r[0] - 6.5).abs() < 1e-6).unwrap();
    assert!(
        at[4].abs() < 1e-9 && (at[5] - 0.06).abs() < 1e-9 && at[6] > 0.05,
        "{at:?}"
    );
}

/// The free-bending fit of the rolling model on the real Marchese et al. (2015) data: a monotone
/// cubic with intervals, a report with the knee, and the JSON every fit writes.
#[test]
fn free_bending_fit_on_real_data() {
    let dir = tempfile::tempdir().unwrap();
    let data = marchese_data().join("free_bending_pleated.csv");
    std::fs::write(
        dir.path().join("b.toml"),
        format!(
            "name = \"bend\"\nmodel = \"rolling\"\n[[data]]\nkind = \"free-bending\"\npath = \"{}\"\n[params]\nc0 = {{ value = 0.0 }}\nc1 = {{ value = 3.0 }}\nc2 = {{ value = -50.0 }}\nc3 = {{ value = 1000.0 }}\n",
            data.display()
        ),
    )
    .unwrap();
    let o = sorofit(&["--quiet", "fit", "b.toml"], dir.path());
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    let fit: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("bend.json")).unwrap())
            .unwrap();
    let c: Vec<f64> = ["c0", "c1", "c2", "c3"]
        .iter()
        .map(|k| fit["params"][k]["value"].as_f64().unwrap())
        .collect();
    // MPa with κ in 1/mm: f′(κ) = c1 + 2c2κ + 3c3κ² must stay positive on the data range
    // (0 .. 17.91 1/m = 0.01791 1/mm).
    for i in 0..=100 {
        let k = 0.01791 * f64::from(i) / 100.0;
        assert!(
            c[1] + 2.0 * c[2] * k + 3.0 * c[3] * k * k > 0.0,
            "f′ ≤ 0 at κ = {k} 1/mm: {c:?}"
        );
    }
    assert!(fit["params"]["c1"]["ci95"].is_array());
    assert!(dir.path().join("reports/bend/free_bending.svg").is_file());
    // The knee is profiled from the data: the straight reading at 0 kPa lies below it.
    let knee = &fit["knee"];
    assert_eq!(knee["unit"], "kPa");
    assert!(knee["points_below"].as_u64().unwrap() >= 1, "{knee}");
    let ci = knee["ci95"].as_array().unwrap();
    let kp = knee["pressure"].as_f64().unwrap();
    assert!(ci[0].as_f64().unwrap() <= kp && kp <= ci[1].as_f64().unwrap());
    assert!(fit["rest_curvature"].is_null() && fit["hysteresis"].is_null());

    // Loading to 60 kPa and back, the unloading branch 4 kPa lower at equal curvature: only
    // the loading rows are fitted and the width is reported.
    let mut csv = String::from("pressure [kPa],curvature [1/m]\n");
    for i in 0..=12 {
        let p = 5.0 * f64::from(i);
        csv.push_str(&format!("{p},{}\n", 0.3 * p));
    }
    for i in (0..12).rev() {
        let p = 5.0 * f64::from(i);
        csv.push_str(&format!("{p},{}\n", 0.3 * (p + 4.0)));
    }
    std::fs::write(dir.path().join("loop.csv"), csv).unwrap();
    std::fs::write(
        dir.path().join("h.toml"),
        "name = \"loop\"\nmodel = \"rolling\"\n[[data]]\nkind = \"free-bending\"\npath = \"loop.csv\"\n[params]\nc0 = { value = 0.0 }\nc1 = { value = 3.0 }\nc2 = { value = -50.0 }\nc3 = { value = 1000.0 }\n",
    )
    .unwrap();
    let o = sorofit(&["--quiet", "fit", "h.toml"], dir.path());
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    let fit: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("loop.json")).unwrap())
            .unwrap();
    let h = &fit["hysteresis"];
    assert_eq!(h["fitted_branch"], "loading");
    assert_eq!(h["unloading_rows_excluded"], 12);
    let w = h["width"].as_f64().unwrap();
    assert!((w - 4.0).abs() < 1e-9, "width {w} kPa");
    // The 13 loading rows are either below the knee or cubic residuals.
    let below = fit["knee"]["points_below"].as_u64().unwrap_or(0);
    assert_eq!(fit["n_data"].as_u64().unwrap() + below, 13);
    assert!(fit["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .any(|w| w.as_str().unwrap().starts_with("hysteresis:")));
}
