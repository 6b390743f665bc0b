//! Parameter recovery for the snake: synthetic CoM tracks and a speed sweep from known
//! parameters (a seed other than the shipped one), fitted from other starting values, must give
//! intervals that contain the truth.
//! Truth and fit use the model's defaults, the exact-Coulomb time-stepping at its default step.

use sorofit::experiment::Experiment;
use sorofit::fit::{self, snake::SnakeObjective};
use sorofit::models;
use sorofit::synth::{self, SnakeCampaign};

#[test]
fn recovers_friction_lag_and_gain_from_tracks() {
    let dir = tempfile::tempdir().unwrap();
    let truth = [("Ut", 0.09), ("Un", 0.6), ("tau_a", 0.8), ("dS", 1.1)];
    let mut p = models::defaults("snake").unwrap();
    for (n, v) in truth {
        p.set_display(n, v).unwrap();
    }
    let campaign = SnakeCampaign::default();
    synth::snake(&p, &campaign, 6, dir.path()).unwrap();
    let mut toml = String::from("name = \"snake_recovery\"\nmodel = \"snake\"\n");
    for pr in &campaign.pressures {
        for f in &campaign.frequencies {
            toml.push_str(&format!(
                "[[data]]\nkind = \"com-track\"\npath = \"{}\"\npressure = {}\nfrequency = {f:?}\nsigma = 1.0\n",
                synth::snake_track_name(*pr, *f),
                pr / sorofit::models::snake::PSI
            ));
        }
    }
    toml.push_str("[[data]]\nkind = \"speed-sweep\"\npath = \"speed_sweep.csv\"\n");
    toml.push_str(
        "[params]\nUt = { value = 0.11, prior = [0.09, 0.005] }\nUn = { value = 0.5, prior = [0.6, 0.03] }\ntau_a = { value = 1.0 }\ndS = { value = 0.9 }\n",
    );
    let path = dir.path().join("e.toml");
    std::fs::write(&path, toml).unwrap();
    let exp = Experiment::read(&path).unwrap();
    let obj = SnakeObjective::new(&exp).unwrap();
    let out = fit::run(&exp, &obj, &|_| {}).unwrap();
    assert!(out.result.converged, "{}", out.result.termination);
    for (name, v) in truth {
        let r = out.result.param(name).unwrap();
        let [lo, hi] = r.ci95.unwrap();
        assert!(
            lo <= v && v <= hi,
            "true {name} = {v} outside [{lo}, {hi}] (fitted {})",
            r.value
        );
    }
    // The noise model (1 mm on every frame) is right, so the normalised residual is ≈ 1.
    assert!(
        (0.9..1.1).contains(&out.result.rmse),
        "rmse {}",
        out.result.rmse
    );
}
