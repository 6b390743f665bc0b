//! The `sorofit` binary: the command line of [`sorofit::cli::main`] on the built-in robots.

use std::process::ExitCode;

fn main() -> ExitCode {
    sorofit::cli::main(sorofit::robots::registry())
}
