//! Parameter recovery: synthetic inchworm data from known parameters with a seed other than the
//! shipped one, fitted from the defaults, must give intervals that contain the truth.

use sorofit::experiment::Experiment;
use sorofit::fit;
use sorofit::robots::inchworm::fit::InchwormObjective;
use sorofit::robots::inchworm::synth::{self, InchwormCampaign};

fn recover(seed: u64, truth: &[(&str, f64)]) {
    let dir = tempfile::tempdir().unwrap();
    let mut p = sorofit::robots::registry().defaults("inchworm").unwrap();
    for (n, v) in truth {
        p.set_display(n, *v).unwrap();
    }
    synth::campaign(&p, &InchwormCampaign::default(), seed, dir.path()).unwrap();
    let toml = dir.path().join("e.toml");
    std::fs::write(
        &toml,
        r#"name = "recovery"
model = "inchworm"
seed = 5
[[data]]
kind = "force-span"
path = "force_span.csv"
[[data]]
kind = "speed-sweep"
path = "speed_sweep.csv"
[params]
k = { value = 25.0, min = 1.0, max = 200.0 }
rest_span = { value = 40.0 }
beta = { value = 2.2e-3 }
mu_static = { value = 1.5, min = 1.0, max = 3.0 }
body_damping = { value = 0.097, max = 1.0 }
"#,
    )
    .unwrap();
    let exp = Experiment::read(&toml, &sorofit::robots::registry().catalogue()).unwrap();
    let obj = InchwormObjective::new(&exp).unwrap();
    let out = fit::run(&exp, &obj, &|_| {}).unwrap();
    assert!(out.result.converged, "{}", out.result.termination);
    for (name, v) in truth {
        let r = out.result.param(name).unwrap();
        let [lo, hi] = r.ci95.unwrap_or_else(|| panic!("{name} has no interval"));
        assert!(
            lo <= *v && *v <= hi,
            "seed {seed}: true {name} = {v} outside [{lo}, {hi}] (fitted {})",
            r.value
        );
        // An interval that contains the truth only by being uselessly wide does not count.
        assert!(
            hi - lo < 0.5 * v.abs(),
            "{name}: interval [{lo}, {hi}] is not informative"
        );
    }
}

#[test]
fn recovers_the_shipped_truth_from_another_seed() {
    recover(
        7,
        &[
            ("k", 22.0),
            ("rest_span", 38.0),
            ("beta", 2.0e-3),
            ("mu_static", 1.8),
            ("body_damping", 0.12),
        ],
    );
}

#[test]
fn recovers_the_defaults() {
    recover(
        99,
        &[
            ("k", 25.0),
            ("rest_span", 40.0),
            ("beta", 2.2e-3),
            ("mu_static", 1.5),
            ("body_damping", 0.097),
        ],
    );
}

/// The replicate the coverage study of issue 12 found stuck (seed 1001 of the shipped truths):
/// its multistart's best start, refined at its own random static-friction ratio, led every
/// profile point into a local minimum at 20 % low damping (RMS 1.27, mu_static 1.6). Fitting
/// each profile point also from the given values finds the right basin.
#[test]
fn the_multistart_escapes_the_local_minimum_of_seed_1001() {
    let dir = tempfile::tempdir().unwrap();
    let mut p = sorofit::robots::registry().defaults("inchworm").unwrap();
    for (n, v) in [
        ("k", 22.0),
        ("rest_span", 38.0),
        ("beta", 2.0e-3),
        ("mu_static", 1.8),
        ("body_damping", 0.12),
    ] {
        p.set_display(n, v).unwrap();
    }
    synth::campaign(&p, &InchwormCampaign::default(), 1001, dir.path()).unwrap();
    let shipped = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fits/inchworm.toml"),
    )
    .unwrap()
    .replace("../datasets/inchworm/", "");
    let toml = dir.path().join("e.toml");
    std::fs::write(&toml, shipped).unwrap();
    let exp = Experiment::read(&toml, &sorofit::robots::registry().catalogue()).unwrap();
    let obj = InchwormObjective::new(&exp).unwrap();
    let out = fit::run(&exp, &obj, &|_| {}).unwrap();
    let mu = out.result.param("mu_static").unwrap().value;
    assert!((mu - 1.8).abs() < 1e-9, "mu_static {mu}");
    assert!(out.result.rmse < 1.1, "RMS {}", out.result.rmse);
}
