//! Robots driven by command schedules from files, through the `sorofit` binary: a schedule
//! that writes out a parametric gait reproduces its run (snake, inchworm, rolling), and CoM
//! tracks of a synthetic snake driven by sinusoidal valve commands, logged beside the track,
//! give back the parameters they were made with.

use std::f64::consts::PI;
use std::path::Path;
use std::process::{Command, Output};

use rand::{rngs::StdRng, SeedableRng};
use rand_distr::{Distribution, Normal};

fn sorofit(args: &[&str], cwd: &Path) -> Output {
    let o = Command::new(env!("CARGO_BIN_EXE_sorofit"))
        .args(args)
        .arg("--quiet")
        .current_dir(cwd)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "sorofit {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// The numeric rows of a CSV written by `simulate`, after its header.
fn rows(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect()
}

#[test]
fn a_schedule_writing_out_the_square_wave_gives_the_parametric_track() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The default snake: four segments, phase lag π/2; 4.5 psi at 1/4 Hz for 12 s.
    let (psi, f, lag, duration) = (4.5, 0.25, PI / 2.0, 12.0);
    let omega = 2.0 * PI * f;
    // Every valve switch: the zeros of sin(ωt + kΔφ).
    let mut times = vec![0.0];
    for k in 0..4 {
        let shift = k as f64 * lag;
        for j in 0..=((omega * duration + shift) / PI).ceil() as i64 {
            let t = (j as f64 * PI - shift) / omega;
            if t > 0.0 && t < duration {
                times.push(t);
            }
        }
    }
    times.sort_by(f64::total_cmp);
    times.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    let mut csv = String::from("# interpolate: hold\nt [s],p1 [psi],p2 [psi],p3 [psi],p4 [psi]\n");
    for (i, t) in times.iter().enumerate() {
        let next = times.get(i + 1).copied().unwrap_or(duration);
        let mid = 0.5 * (t + next);
        csv.push_str(&format!("{t:?}"));
        for k in 0..4 {
            let s = (omega * mid + k as f64 * lag).sin();
            csv.push_str(&format!(",{}", psi * s.signum()));
        }
        csv.push('\n');
    }
    std::fs::write(d.join("square.csv"), csv).unwrap();
    sorofit(
        &[
            "simulate",
            "snake",
            "--schedule",
            "square.csv",
            "--duration",
            "12",
            "--out",
            "a.csv",
        ],
        d,
    );
    sorofit(
        &[
            "simulate",
            "snake",
            "--pressure",
            "4.5",
            "--frequency",
            "0.25",
            "--duration",
            "12",
            "--out",
            "b.csv",
        ],
        d,
    );
    let (a, b) = (rows(&d.join("a.csv")), rows(&d.join("b.csv")));
    assert_eq!(a.len(), b.len());
    let worst = a
        .iter()
        .zip(&b)
        .flat_map(|(ra, rb)| ra.iter().zip(rb).map(|(x, y)| (x - y).abs()))
        .fold(0.0, f64::max);
    // Equal to the printed precision (1e-4 mm, 1e-6 rad).
    assert!(worst < 2e-4, "largest difference {worst}");
    // And not trivially: the snake went somewhere.
    let last = a.last().unwrap();
    assert!(
        last[1] - a[0][1] > 200.0,
        "x moved {} mm",
        last[1] - a[0][1]
    );
}

#[test]
fn tracks_with_logged_sine_commands_give_back_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let truth = [("Ut", 0.09), ("Un", 0.6), ("tau_a", 0.8), ("dS", 1.1)];
    let set: Vec<String> = truth.iter().map(|(n, v)| format!("{n}={v}")).collect();
    // Three trials of proportional valves: k1 = sin(ωt), k2 = sin(ωt + π/2), … at 30 frames a
    // second, the commands logged on every frame (ramping linearly between them).
    let trials = [(4.5, 0.25), (3.5, 1.0 / 6.0), (5.0, 1.0 / 3.0)];
    let (frames, sigma_mm) = (30.0, 1.0);
    let n = (12.0 * frames) as usize;
    let mut rng = StdRng::seed_from_u64(2026);
    let noise = Normal::new(0.0, sigma_mm).unwrap();
    let mut track = String::from(
        "# SYNTHETIC: the sorofit snake driven by logged sine commands (test data)\n\
         # interpolate: linear\n\
         trial,t [s],x [mm],y [mm],p1 [kPa],p2 [kPa],p3 [kPa],p4 [kPa]\n",
    );
    for (i, (psi, f)) in trials.iter().enumerate() {
        let commands = |t: f64| -> Vec<String> {
            (0..4)
                .map(|k| {
                    let p = psi * 6.894757 * (2.0 * PI * f * t + k as f64 * PI / 2.0).sin();
                    format!("{p:.6}")
                })
                .collect()
        };
        let mut sched =
            String::from("# interpolate: linear\nt [s],p1 [kPa],p2 [kPa],p3 [kPa],p4 [kPa]\n");
        let times: Vec<String> = (0..=n)
            .map(|j| format!("{:.6}", j as f64 / frames))
            .collect();
        for t in &times {
            sched.push_str(&format!("{t},{}\n", commands(t.parse().unwrap()).join(",")));
        }
        let name = format!("sched{i}.csv");
        std::fs::write(d.join(&name), sched).unwrap();
        let out = format!("run{i}.csv");
        let mut args = vec!["simulate", "snake", "--schedule", &name, "--out", &out];
        args.extend(["--dt", "0.03333333333333333"]);
        for s in &set {
            args.extend(["--set", s]);
        }
        sorofit(&args, d);
        let run = rows(&d.join(&out));
        assert_eq!(run.len(), n + 1);
        for (row, t) in run.iter().zip(&times) {
            assert!((row[0] - t.parse::<f64>().unwrap()).abs() < 1e-6);
            let (x, y) = (
                row[1] + noise.sample(&mut rng),
                row[2] + noise.sample(&mut rng),
            );
            track.push_str(&format!(
                "sine{i},{t},{x:.4},{y:.4},{}\n",
                commands(t.parse().unwrap()).join(",")
            ));
        }
    }
    std::fs::write(d.join("track.csv"), track).unwrap();
    let check = sorofit(&["check", "track.csv", "--kind", "com-track"], d);
    let summary = String::from_utf8_lossy(&check.stdout).to_string();
    assert!(summary.contains("3 trials"), "{summary}");
    // The starting values of the square-wave recovery test. From them a single start stops in
    // a local minimum where the actuation has all but vanished (RMS 51 mm, tau_a at its bound):
    // sine-driven tracks make a rougher cost than square ones, so the fit takes four starts.
    std::fs::write(
        d.join("e.toml"),
        "name = \"sine\"\nmodel = \"snake\"\n\
         [[data]]\nkind = \"com-track\"\npath = \"track.csv\"\nsigma = 1.0\n\
         [fit]\nstarts = 4\n\
         [params]\nUt = { value = 0.11, prior = [0.09, 0.005] }\n\
         Un = { value = 0.5, prior = [0.6, 0.03] }\ntau_a = { value = 1.0 }\ndS = { value = 0.9 }\n",
    )
    .unwrap();
    sorofit(
        &["fit", "e.toml", "--out", "fit.json", "--report", "rep"],
        d,
    );
    let fit: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("fit.json")).unwrap()).unwrap();
    assert_eq!(fit["converged"], true, "{fit}");
    for (name, v) in truth {
        let p = &fit["params"][name];
        let ci = p["ci95"].as_array().unwrap();
        let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
        assert!(
            lo <= v && v <= hi,
            "true {name} = {v} outside [{lo}, {hi}] (fitted {})",
            p["value"]
        );
        // Tight enough to mean something: the tracks pin each to a few per cent.
        assert!(hi - lo < 0.2 * v, "{name}: [{lo}, {hi}]");
    }
}

#[test]
fn inchworm_and_rolling_schedules_reproduce_their_parametric_runs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The inchworm's 8-Hz, 9-kV square wave at duty 0.5 as held voltages: switch times are
    // multiples of 1/16 s, exact in binary, so the runs agree to the bit.
    let mut csv = String::from("# interpolate: hold\nt [s],v1 [kV]\n");
    for n in 0..8 {
        csv.push_str(&format!(
            "{:?},9\n{:?},0\n",
            n as f64 / 8.0,
            (n as f64 + 0.5) / 8.0
        ));
    }
    std::fs::write(d.join("v.csv"), csv).unwrap();
    let run = |args: &[&str], out: &str| {
        let mut a = args.to_vec();
        a.extend(["--out", out]);
        let o = sorofit(&a, d);
        let text = std::fs::read_to_string(d.join(out)).unwrap();
        (String::from_utf8_lossy(&o.stdout).to_string(), text)
    };
    let (_, from_file) = run(
        &[
            "simulate",
            "inchworm",
            "--schedule",
            "v.csv",
            "--duration",
            "1",
        ],
        "a.csv",
    );
    let (_, gait) = run(
        &[
            "simulate",
            "inchworm",
            "--voltage",
            "9",
            "--frequency",
            "8",
            "--duration",
            "1",
        ],
        "b.csv",
    );
    assert_eq!(from_file, gait);
    assert!(from_file.lines().count() > 900);
    // The rolling robot's phase format with linear ramps and the same phases as command rows.
    std::fs::write(
        d.join("rows.csv"),
        "# interpolate: linear\nt [s],p1 [kPa],p2 [kPa],p3 [kPa]\n\
         0,0,0,0\n1,60,0,0\n2,60,200,0\n3,60,200,0\n4,60,0,0\n5,0,0,0\n",
    )
    .unwrap();
    std::fs::write(
        d.join("phases.csv"),
        "duration [s],p1 [kPa],p2 [kPa],p3 [kPa],ramp\n1,60,0,0,linear\n\
         1,60,200,0,linear\n1,60,200,0,linear\n1,60,0,0,linear\n1,0,0,0,linear\n",
    )
    .unwrap();
    let (said_rows, rows) = run(&["simulate", "rolling", "--schedule", "rows.csv"], "r.csv");
    let (said_phases, phases) = run(
        &["simulate", "rolling", "--schedule", "phases.csv"],
        "p.csv",
    );
    assert_eq!((said_rows.clone(), rows), (said_phases, phases));
    assert!(said_rows.contains("(rolled)"), "{said_rows}");
}

/// The stderr of `sorofit fit e.toml` in `d`, which must refuse it (exit 2).
fn refused_fit(d: &Path) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_sorofit"))
        .args(["fit", "e.toml", "--quiet"])
        .current_dir(d)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{err}");
    err
}

#[test]
fn a_nominal_gait_beside_logged_commands_is_refused() {
    // The fit would drive the trials with their logged commands and ignore the gait.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let track = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/snake/sine_logged.csv");
    std::fs::write(
        d.join("e.toml"),
        format!(
            "name = \"x\"\nmodel = \"snake\"\n[[data]]\nkind = \"com-track\"\npath = {:?}\n\
             pressure = 4.5\nfrequency = 0.25\n",
            track.display().to_string()
        ),
    )
    .unwrap();
    let err = refused_fit(d);
    assert!(
        err.contains("data[0].pressure") && err.contains("logs the commands"),
        "{err}"
    );
}

#[test]
fn the_rolling_contact_fit_refuses_logged_commands_it_would_ignore() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let track = std::fs::read_to_string(root.join("datasets/rolling/track_level.csv")).unwrap();
    // The shipped track with a logged pressure column beside it.
    let mut logged = String::from("# interpolate: linear\n");
    let mut header_seen = false;
    for line in track.lines() {
        if line.starts_with('#') || line.trim().is_empty() {
            logged.push_str(line);
        } else if !header_seen {
            header_seen = true;
            logged.push_str(&format!("{line},p1 [kPa]"));
        } else {
            logged.push_str(&format!("{line},0"));
        }
        logged.push('\n');
    }
    std::fs::write(d.join("track.csv"), logged).unwrap();
    let toml = std::fs::read_to_string(root.join("fits/rolling_contact.toml")).unwrap();
    let toml = toml
        .replace("../datasets/rolling/track_level.csv", "track.csv")
        .replace("../datasets/", &format!("{}/datasets/", root.display()));
    std::fs::write(d.join("e.toml"), toml).unwrap();
    let err = refused_fit(d);
    assert!(err.contains("logs commands (p1)"), "{err}");
}
