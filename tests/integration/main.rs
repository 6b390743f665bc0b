//! sorofit's integration tests, in one test binary (`cargo test --test integration`): each file
//! here used to be its own binary, linking the library and the dependencies again; as modules of
//! one they link once (the layout ripgrep uses, with `autotests = false` in Cargo.toml so that
//! cargo does not also build each file alone). A new test file is added as a `mod` line below.
//!
//! Most run the real `sorofit` binary (`CARGO_BIN_EXE_sorofit`) on real or synthetic files; the
//! recovery tests call the library directly.

mod bad_input;
mod cli;
mod determinism;
mod inchworm_recovery;
mod pages;
mod rolling_contact;
mod rolling_optimise;
mod schedules;
mod shard;
mod snake_recovery;
mod validate;
