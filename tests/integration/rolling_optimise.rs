//! The rolling-schedule optimiser: a small search improves on a deliberately slow start, the
//! box and the valves' 0.2 MPa limit are respected, and the optimum written by `sorofit optimise`
//! replays through `sorofit simulate rolling --schedule` to the stride the JSON reports.

use std::path::Path;
use std::process::Command;

use sorofit::robots::rolling::model::schedule::{Schedule, DEFAULT_LIMIT};
use sorofit::robots::rolling::model::Rolling;
use sorofit::robots::rolling::optimise::{search, Goal, Limits, Vars};

/// The paper's schedule with a slow last phase (release edge 1 over 2 s, a 6-s cycle); only that
/// duration is free, in [0.5, 2] s. The robot has rolled and settled before it starts (the roll
/// happens in the 2–3 s hold), so a shorter release keeps the ≈ 106-mm stride and the speed
/// rises like 1/period: the first simplex step alone (2 → 1.775 s) gives +4 %.
#[test]
fn a_small_search_beats_a_slow_start_within_the_box() {
    let model = Rolling::paper().unwrap();
    let start = Vars {
        durations: [1.0, 1.0, 1.0, 1.0, 2.0],
        ..Vars::paper()
    };
    let mut limits = Limits::default();
    (
        limits.design_points,
        limits.refine_starts,
        limits.refine_evaluations,
    ) = (0, 1, 6);
    for phase in ["stiffen", "bend", "hold", "release_bend"] {
        limits.set_range(phase, (1.0, 1.0)).unwrap();
    }
    limits.set_range("release_stiffen", (0.5, 2.0)).unwrap();
    limits.set_range("p1", (0.06e6, 0.06e6)).unwrap();
    limits.set_range("p2", (0.2e6, 0.2e6)).unwrap();
    let found = search(&model, &limits, Goal::Speed, Some(start), &|_| {}).unwrap();
    let start_value = found.design[0].1;
    // Independent expectation for the start: the paper's ≈ 106-mm stride over 6 s ≈ 17.7 mm/s.
    assert!(
        (start_value - 106.0 / 6.0).abs() < 2.0,
        "start {start_value} mm/s"
    );
    assert!(found.eval.rolled);
    assert!(
        found.eval.value > 1.01 * start_value,
        "{} mm/s vs start {start_value} mm/s",
        found.eval.value
    );
    assert!(found.evaluations <= 1 + limits.refine_evaluations);
    let b = found.best;
    assert_eq!(&b.durations[..4], &[1.0; 4]);
    assert!((0.5..=2.0).contains(&b.durations[4]));
    assert!(b.period() < 6.0);
    assert_eq!((b.p1, b.p2), (0.06e6, 0.2e6));
}

#[test]
fn pressure_limits_above_the_valves_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("p.toml");
    std::fs::write(
        &f,
        "name = \"x\"\nmodel = \"rolling\"\n[limits]\np2 = [0.0, 0.25]\n",
    )
    .unwrap();
    // Refused when the file is read, before any optimisation could start.
    let e = sorofit::robots::registry()
        .read_problem(&f)
        .map(|(p, _)| p)
        .unwrap_err();
    assert!(e.to_string().contains("`limits.p2`"), "{e}");
    std::fs::write(
        &f,
        "name = \"x\"\nmodel = \"rolling\"\n[limits]\nhold = 0.4\n",
    )
    .unwrap();
    let l = Limits::from_problem(
        &sorofit::robots::registry()
            .read_problem(&f)
            .map(|(p, _)| p)
            .unwrap(),
    )
    .unwrap();
    assert_eq!(l.range("hold").unwrap(), (0.4, 0.4));
    assert_eq!(l.range("p1").unwrap().1, DEFAULT_LIMIT);
    assert!(l.range("p3").is_err());
}

fn stride_printed(stdout: &str) -> f64 {
    let line = stdout
        .lines()
        .find(|l| l.starts_with("cycle 1: stride"))
        .unwrap_or_else(|| panic!("no stride line in {stdout}"));
    line.split_whitespace().nth(3).unwrap().parse().unwrap()
}

/// `sorofit optimise` on a tiny problem (two design points, no refinement): the JSON, the
/// schedule CSV and the report are written; the CSV is the JSON's schedule, within bounds, and
/// replays to the JSON's level stride.
#[test]
fn the_optimum_schedule_replays_through_simulate() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("tiny.toml"),
        "name = \"tiny\"\nmodel = \"rolling\"\nobjective = \"speed\"\n[limits]\n\
         stiffen = [0.8, 1.2]\nbend = [0.8, 1.2]\nhold = [0.8, 1.2]\n\
         release_bend = [0.4, 1.0]\nrelease_stiffen = [0.4, 1.0]\np1 = [0.05, 0.07]\n\
         p2 = [0.15, 0.2]\ndesign_points = 2\nrefine_starts = 0\nsweep_step = 2.0\n\
         sweep_max = 2.0\n",
    )
    .unwrap();
    let bin = env!("CARGO_BIN_EXE_sorofit");
    let run = |args: &[&str]| {
        let o = Command::new(bin)
            .args(args)
            .current_dir(d)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    run(&[
        "optimise",
        "tiny.toml",
        "--out",
        "tiny.json",
        "--report",
        "reports/rep",
    ]);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("tiny.json")).unwrap()).unwrap();
    assert_eq!(json["schedule_csv"], "tiny_schedule.csv");
    let sched = Schedule::read(&d.join("tiny_schedule.csv")).unwrap();
    let s = &json["schedule"];
    let keys = ["stiffen", "bend", "hold", "release_bend", "release_stiffen"];
    for (ph, k) in sched.phases().iter().zip(keys) {
        assert_eq!(ph.duration, s[k]["value"].as_f64().unwrap(), "{k}");
    }
    let p2 = s["p2"]["value"].as_f64().unwrap();
    assert!((sched.phases()[1].targets[1] / 1e6 - p2).abs() < 1e-12);
    for t in (0..=100).map(|k| sched.duration() * f64::from(k) / 100.0) {
        let p = sched.pressures(t);
        assert!(p.iter().all(|p| (0.0..=0.2e6).contains(p)), "{p:?}");
        assert!(p[0] <= 0.07e6 + 1e-9 && p[1] <= 0.2e6 && p[2] == 0.0);
    }
    for f in [
        "com_track.svg",
        "pressures.svg",
        "slope_sweep.svg",
        "snapshots_optimum.svg",
        "snapshots_paper.svg",
        "optimum.svg",
        "summary.json",
    ] {
        assert!(Path::new(&d.join("reports/rep").join(f)).is_file(), "{f}");
    }
    let out = run(&[
        "simulate",
        "rolling",
        "--schedule",
        "tiny_schedule.csv",
        "--out",
        "track.csv",
    ]);
    let stride = stride_printed(&out);
    let reported = json["predicted"]["level_stride"]["value"].as_f64().unwrap();
    assert!((stride - reported).abs() < 0.1, "{stride} vs {reported} mm");
}
