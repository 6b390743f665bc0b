//! Output paths, write errors and the flags of the command line.

use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use super::{refused, sorofit, text};

/// A shipped real dataset, by path inside the repository.
fn dataset(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("datasets")
        .join(rel)
}

/// Writes `dir/FILE.toml`: a free-bending fit on the real pleated-actuator data (fast), named
/// `name`.
fn bending_toml(dir: &Path, file: &str, name: &str) -> PathBuf {
    bending_toml_on(
        dir,
        file,
        name,
        &dataset("marchese2015/free_bending_pleated.csv"),
    )
}

/// As [`bending_toml`], on the data file `data`.
fn bending_toml_on(dir: &Path, file: &str, name: &str, data: &Path) -> PathBuf {
    let path = dir.join(file);
    fs::write(
        &path,
        format!(
            "name = \"{name}\"\nmodel = \"rolling\"\n[[data]]\nkind = \"free-bending\"\n\
             path = \"{}\"\n[params]\nc0 = {{ value = 0.0 }}\nc1 = {{ value = 3.0 }}\n\
             c2 = {{ value = -50.0 }}\nc3 = {{ value = 1000.0 }}\n",
            data.display()
        ),
    )
    .unwrap();
    path
}

/// A short inchworm run writing to `out`.
fn inchworm_to(out: &str) -> Vec<&str> {
    vec![
        "simulate",
        "inchworm",
        "--voltage",
        "9",
        "--frequency",
        "16",
        "--duration",
        "0.2",
        "--out",
        out,
    ]
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[cfg(unix)]
#[test]
fn out_dev_null_is_written_in_place_and_stays_a_device() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    let o = sorofit(&inchworm_to("/dev/null"), dir.path());
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    assert!(fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());
}

#[cfg(unix)]
#[test]
fn out_fifo_is_written_in_place_and_stays_a_fifo() {
    use std::io::Read;
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe.csv");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    let reader = {
        let fifo = fifo.clone();
        // Opening a FIFO for reading waits for its writer, so the reader runs beside sorofit.
        std::thread::spawn(move || {
            let mut s = String::new();
            File::open(&fifo).unwrap().read_to_string(&mut s).unwrap();
            s
        })
    };
    let o = sorofit(&inchworm_to(fifo.to_str().unwrap()), dir.path());
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    let csv = reader.join().unwrap();
    assert!(
        csv.starts_with("t [s],x_front [mm],x_hind [mm],voltage [kV],x_com [mm]\n"),
        "{csv:.200}"
    );
    assert_eq!(csv.lines().count(), 202, "header and 201 samples");
    assert!(fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
    assert_eq!(names(dir.path()), ["pipe.csv"]);
}

/// `/dev/stdout` is a chain of links the kernel resolves itself (`/proc/self/fd/1` →
/// `pipe:[…]`): it is written through, whatever stdout is.
#[cfg(target_os = "linux")]
#[test]
fn out_dev_stdout_reaches_stdout_whether_a_pipe_or_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let o = sorofit(&inchworm_to("/dev/stdout"), dir.path());
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    assert!(out.starts_with("t [s],x_front [mm]"), "{out:.200}");
    assert!(out.contains("\nmean speed "), "{err}");

    let file = dir.path().join("stdout.txt");
    let o = Command::new(env!("CARGO_BIN_EXE_sorofit"))
        .args(inchworm_to("/dev/stdout"))
        .current_dir(dir.path())
        .stdout(Stdio::from(File::create(&file).unwrap()))
        .output()
        .unwrap();
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    // The CSV and the line printed after it share stdout's offset: both there, in order.
    let got = fs::read_to_string(&file).unwrap();
    assert!(got.starts_with("t [s],x_front [mm]"), "{got:.200}");
    assert!(
        got.ends_with(" mm/s\n") && got.contains("\nmean speed "),
        "{got:.200}"
    );
    assert_eq!(names(dir.path()), ["stdout.txt"]);
}

#[cfg(unix)]
#[test]
fn out_symlink_stays_a_link_and_its_target_in_another_folder_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let (here, there) = (dir.path().join("here"), dir.path().join("there"));
    fs::create_dir(&here).unwrap();
    fs::create_dir(&there).unwrap();
    let target = there.join("run.csv");
    fs::write(&target, "old\n").unwrap();
    std::os::unix::fs::symlink(&target, here.join("link.csv")).unwrap();
    let o = sorofit(&inchworm_to("link.csv"), &here);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    let link = here.join("link.csv");
    assert!(fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(fs::read_link(&link).unwrap(), target);
    assert!(fs::read_to_string(&target).unwrap().starts_with("t [s],"));
    // No temporary file left in either folder.
    assert_eq!(names(&here), ["link.csv"]);
    assert_eq!(names(&there), ["run.csv"]);
}

#[cfg(target_os = "linux")]
#[test]
fn a_failed_write_is_exit_2_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    // To a file: /dev/full takes the open but refuses every byte.
    let o = sorofit(&inchworm_to("/dev/full"), dir.path());
    refused(&o, "/dev/full: No space left on device");
    // To stdout.
    let o = Command::new(env!("CARGO_BIN_EXE_sorofit"))
        .args(["models", "--json"])
        .current_dir(dir.path())
        .stdout(Stdio::from(File::create("/dev/full").unwrap()))
        .output()
        .unwrap();
    refused(&o, "writing to standard output: No space left on device");
    let o = Command::new(env!("CARGO_BIN_EXE_sorofit"))
        .args(["fit", "--help"])
        .current_dir(dir.path())
        .stdout(Stdio::from(File::create("/dev/full").unwrap()))
        .output()
        .unwrap();
    refused(&o, "writing the help text");
}

#[test]
fn a_reader_that_stops_listening_is_not_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_sorofit"))
        .arg("models")
        .current_dir(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Close the pipe before sorofit writes: every line then meets EPIPE.
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.is_empty(), "{err}");
}

#[test]
fn output_paths_are_checked_before_the_work_starts() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    fs::write(d.join("file.txt"), "x").unwrap();
    refused(
        &sorofit(&inchworm_to("."), d),
        ".: does not end in a file name",
    );
    refused(
        &sorofit(&inchworm_to(d.to_str().unwrap()), d),
        "is a folder; expected a file name",
    );
    refused(
        &sorofit(&inchworm_to("missing/sub/run.csv"), d),
        "missing/sub/run.csv: the folder missing/sub does not exist",
    );
    refused(
        &sorofit(&inchworm_to("run/"), d),
        "run/: does not end in a file name",
    );
    let long = "x".repeat(300);
    refused(&sorofit(&inchworm_to(&long), d), "300 bytes");
    refused(
        &sorofit(&["synth", "inchworm", "--out-dir", "file.txt/data"], d),
        "file.txt exists and is not a folder",
    );
    refused(
        &sorofit(&["all", "--fits", "fits", "--reports", "file.txt"], d),
        "file.txt: exists and is not a folder",
    );
    // Nothing was written on the way.
    assert_eq!(names(d), ["file.txt"]);
}

/// `optimise … --out SOMEDIR` used to run the whole search before failing on the rename.
#[test]
fn optimise_out_a_folder_is_refused_before_the_search_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let report = dir.path().join("rep");
    let o = sorofit(
        &[
            "--quiet",
            "optimise",
            "fits/optimise/inchworm_fastest.toml",
            "--out",
            dir.path().to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
        ],
        repo,
    );
    refused(&o, &format!("{}: is a folder", dir.path().display()));
    assert!(names(dir.path()).is_empty());
    // A rolling optimisation also writes its schedule CSV beside the JSON: with the JSON on a
    // device there is no folder for it (it would land in /dev), refused before the search.
    let o = sorofit(
        &[
            "--quiet",
            "optimise",
            "fits/optimise/rolling_fastest.toml",
            "--out",
            "/dev/null",
            "--report",
            report.to_str().unwrap(),
        ],
        repo,
    );
    refused(
        &o,
        "/dev/null: a rolling optimisation also writes NAME_schedule.csv",
    );
    assert!(!Path::new("/dev/rolling_fastest_schedule.csv").exists());
}

#[test]
fn report_never_overwrites_an_index_it_did_not_write() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let toml = bending_toml(d, "b.toml", "bend");
    let site = d.join("site");
    fs::create_dir(&site).unwrap();
    let page = "<!DOCTYPE html><html><title>My lab</title><body>mine</body></html>\n";
    fs::write(site.join("index.html"), page).unwrap();
    let o = sorofit(
        &[
            "--quiet",
            "fit",
            toml.to_str().unwrap(),
            "--out",
            "bend.json",
            "--report",
            "site/bend",
        ],
        d,
    );
    refused(&o, "site/index.html: exists and was not written by sorofit");
    assert_eq!(fs::read_to_string(site.join("index.html")).unwrap(), page);
    assert_eq!(names(&site), ["index.html"]);
    assert!(!d.join("bend.json").exists(), "refused before the fit");

    // sorofit's own index carries a generator line and is rebuilt on the next run.
    for _ in 0..2 {
        let o = sorofit(&["--quiet", "fit", "b.toml", "--report", "runs/bend"], d);
        let (out, err) = text(&o);
        assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    }
    let index = fs::read_to_string(d.join("runs/index.html")).unwrap();
    assert!(
        index.contains("<meta name=\"generator\" content=\"sorofit "),
        "{index:.400}"
    );
}

#[test]
fn all_goes_on_past_failing_jobs_and_reports_each() {
    let dir = tempfile::tempdir().unwrap();
    let fits = dir.path().join("fits");
    fs::create_dir(&fits).unwrap();
    // Sorted order: the failures come before and after the good job.
    fs::write(fits.join("a_broken.toml"), "name = \"broken\nmodel = \n").unwrap();
    bending_toml(&fits, "b_good.toml", "good");
    bending_toml_on(
        &fits,
        "c_missing.toml",
        "missing",
        &fits.join("no_such_file.csv"),
    );
    let o = sorofit(
        &["--quiet", "all", "--fits", "fits", "--reports", "reports"],
        dir.path(),
    );
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}\n{err}");
    assert!(!err.contains("panicked"), "{err}");
    let row = |start: &str| {
        out.lines()
            .find(|l| l.starts_with(start))
            .unwrap_or_else(|| panic!("no row `{start}` in:\n{out}"))
            .to_string()
    };
    assert!(row("a_broken.toml").contains("FAILED: "), "{out}");
    assert!(row("a_broken.toml").contains("a_broken.toml"), "{out}");
    let missing = row("c_missing.toml");
    assert!(
        missing.contains("FAILED: ") && missing.contains("no_such_file.csv"),
        "{out}"
    );
    assert!(!row("good ").contains("FAILED"), "{out}");
    assert!(err.contains("2 of 3 jobs failed"), "{err}");
    assert!(fits.join("good.json").is_file());
    let index = fs::read_to_string(dir.path().join("reports/index.html")).unwrap();
    assert!(index.contains("good"), "{index:.600}");
}

#[test]
fn cycles_that_would_exhaust_memory_are_refused_with_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    // Used to abort with an allocation failure (exit 134).
    let o = sorofit(
        &[
            "--quiet", "simulate", "rolling", "--cycles", "1000", "--dt", "1", "--out", "r.csv",
        ],
        dir.path(),
    );
    refused(&o, "at most 100 cycles of this schedule");
    let o = sorofit(
        &["simulate", "rolling", "--dt", "1e-7", "--out", "r.csv"],
        dir.path(),
    );
    refused(&o, "at most 5714285 samples");
    let o = sorofit(
        &[
            "simulate",
            "inchworm",
            "--voltage",
            "9",
            "--frequency",
            "16",
            "--duration",
            "3000",
            "--dt",
            "1e-5",
            "--out",
            "r.csv",
        ],
        dir.path(),
    );
    refused(&o, "at most 10000000 samples");
    assert!(names(dir.path()).is_empty());
}

#[test]
fn a_flag_of_another_model_is_refused_with_the_flags_the_model_takes() {
    let dir = tempfile::tempdir().unwrap();
    let mut args = inchworm_to("a.csv");
    args.extend(["--pressure", "3"]);
    let o = sorofit(&args, dir.path());
    refused(&o, "--pressure does not apply to the inchworm model");
    refused(&o, "it takes --voltage, --duty, --frequency, --duration");
    // Flags with defaults count as given only when given: `--cycles 1` is still refused.
    let o = sorofit(
        &[
            "simulate",
            "snake",
            "--pressure",
            "5",
            "--frequency",
            "0.25",
            "--duration",
            "1",
            "--cycles",
            "1",
            "--slope",
            "0",
            "--out",
            "s.csv",
        ],
        dir.path(),
    );
    refused(&o, "--slope, --cycles do not apply to the snake model");
    let o = sorofit(
        &[
            "simulate",
            "rolling",
            "--duration",
            "5",
            "--duty",
            "0.5",
            "--out",
            "r.csv",
        ],
        dir.path(),
    );
    refused(&o, "--duty, --duration do not apply to the rolling model");
    assert!(names(dir.path()).is_empty());
}

#[test]
fn negative_values_after_flags_are_values() {
    let dir = tempfile::tempdir().unwrap();
    // Parsed as −80°, then refused by the model's own range: not "unexpected argument '-8'".
    let o = sorofit(
        &["simulate", "rolling", "--slope", "-80", "--out", "r.csv"],
        dir.path(),
    );
    refused(&o, "under 60°, got -80.000°");
    let o = sorofit(
        &[
            "--quiet", "simulate", "rolling", "--slope", "-8", "--dt", "0.5", "--out", "r.csv",
        ],
        dir.path(),
    );
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    assert!(out.contains("cycle 1: stride"), "{out}");
    let mut args = inchworm_to("a.csv");
    args[5] = "-16";
    refused(&sorofit(&args, dir.path()), "frequency");
}

#[test]
fn frechet_on_long_tracks_warns_and_suggests_resample() {
    let dir = tempfile::tempdir().unwrap();
    let mut long = String::from("t [s],x [mm],y [mm]\n");
    for i in 0..20_001 {
        long.push_str(&format!(
            "{},{},0\n",
            f64::from(i) * 0.01,
            f64::from(i) * 0.1
        ));
    }
    fs::write(dir.path().join("long.csv"), long).unwrap();
    fs::write(
        dir.path().join("short.csv"),
        "t [s],x [mm],y [mm]\n0,0,0\n1,1000,0\n2,2000,0\n",
    )
    .unwrap();
    let o = sorofit(&["frechet", "long.csv", "short.csv"], dir.path());
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    assert!(
        err.contains("20001 × 3 points") && err.contains("O(n·m) time"),
        "{err}"
    );
    assert!(err.contains("--resample N"), "{err}");
    let o = sorofit(
        &["frechet", "long.csv", "short.csv", "--resample", "500"],
        dir.path(),
    );
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    assert!(!err.contains("warning"), "{err}");
}

#[test]
fn help_says_where_outputs_go() {
    let dir = tempfile::tempdir().unwrap();
    let (out, _) = text(&sorofit(&["fit", "--help"], dir.path()));
    assert!(
        out.contains("writes NAME.json beside the TOML (or --out) and reports/NAME/ (or --report)"),
        "{out}"
    );
    let (out, _) = text(&sorofit(&["simulate", "--help"], dir.path()));
    for unit in [
        "--slope <DEG>",
        "[deg]",
        "--duty <VALUE>",
        "(0 to 1; default 0.5)",
        "--cycles <N>",
    ] {
        assert!(out.contains(unit), "`{unit}` in:\n{out}");
    }
}

#[test]
fn usage_errors_exit_2_without_panicking() {
    let dir = tempfile::tempdir().unwrap();
    for args in [
        vec!["check"],
        vec!["check", "x.csv", "--kind", "nonsense"],
        vec!["check", "missing.csv", "--kind", "com-track"],
        vec!["fit", "missing.toml"],
        vec!["simulate", "inchworm", "--out", "a.csv"],
        vec![
            "simulate",
            "inchworm",
            "--voltage",
            "9",
            "--frequency",
            "-3",
            "--duration",
            "1",
            "--out",
            "a.csv",
        ],
        vec![
            "simulate",
            "inchworm",
            "--set",
            "k=1e9",
            "--voltage",
            "9",
            "--frequency",
            "16",
            "--duration",
            "1",
            "--out",
            "a.csv",
        ],
        vec!["simulate", "worm", "--out", "a.csv"],
        vec!["frobnicate"],
    ] {
        let o = sorofit(&args, dir.path());
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
