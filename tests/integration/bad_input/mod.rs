//! Bad input, in one place: every way a user's file, flag or output path can be wrong, run through
//! the real `sorofit` binary. Each case must end in a clear error (exit 2, naming the file, line,
//! column or key and what was expected) or a stated warning, never a panic, a silent wrong answer
//! or a damaged output.
//!
//! - `inputs`: data files, experiment and problem files, units and bounds;
//! - `outputs`: where results are written (symlinks, devices, directories, foreign index pages,
//!   write errors) and the flags of the command line.

use std::path::Path;
use std::process::{Command, Output};

mod inputs;
mod outputs;

/// Runs the real binary in `cwd`.
pub fn sorofit(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sorofit"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run sorofit")
}

/// Stdout and stderr as text.
pub fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Asserts exit 2 with `needle` on stderr, and no panic.
pub fn refused(o: &Output, needle: &str) {
    let (out, err) = text(o);
    assert_eq!(o.status.code(), Some(2), "stdout:\n{out}\nstderr:\n{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains(needle), "expected `{needle}` in:\n{err}");
}
