//! Parameter recovery for the snake: synthetic CoM tracks and a speed sweep from known
//! parameters (a seed other than the shipped one), fitted from other starting values, must give
//! intervals that contain the truth.
//! Truth and fit use the model's defaults, the exact-Coulomb time-stepping at its default step.

use sorofit::experiment::Experiment;
use sorofit::fit::lsq::EvalError;
use sorofit::fit::{self, Block, Objective};
use sorofit::params::ParamSet;
use sorofit::robots::snake::fit::SnakeObjective;
use sorofit::robots::snake::synth::{self, SnakeCampaign};

/// The snake's objective without its sensitivities: the fit falls back to forward differences,
/// the route it took before them.
struct Differenced<'a>(&'a SnakeObjective);

impl Objective for Differenced<'_> {
    fn blocks(&self) -> &[Block] {
        self.0.blocks()
    }
    fn raw_residuals(&self, p: &ParamSet, out: &mut [f64]) -> Result<(), EvalError> {
        self.0.raw_residuals(p, out)
    }
}

#[test]
fn shipped_fit_with_sensitivities_agrees_with_finite_differences() {
    // The bound: values and 95 % intervals move by at most 5 % of their interval widths
    // when the Jacobian comes from forward sensitivities instead of forward differences.
    let toml = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fits/snake.toml");
    let exp = Experiment::read(&toml, &sorofit::robots::registry().catalogue()).unwrap();
    let obj = SnakeObjective::new(&exp).unwrap();
    let sens = fit::run(&exp, &obj, &|_| {}).unwrap().result;
    let diff = fit::run(&exp, &Differenced(&obj), &|_| {}).unwrap().result;
    assert!(sens.converged && diff.converged);
    for name in ["Ut", "Un", "tau_a", "dS"] {
        let (a, b) = (&sens.params[name], &diff.params[name]);
        let ci = |v: &serde_json::Value| -> [f64; 3] {
            let c = v["ci95"].as_array().unwrap();
            [
                v["value"].as_f64().unwrap(),
                c[0].as_f64().unwrap(),
                c[1].as_f64().unwrap(),
            ]
        };
        let (a, b) = (ci(a), ci(b));
        let width = b[2] - b[1];
        for k in 0..3 {
            assert!(
                (a[k] - b[k]).abs() <= 0.05 * width,
                "{name}: {a:?} with sensitivities vs {b:?} by differences"
            );
        }
    }
    // The sensitivities replace p runs per Jacobian by one.
    assert!(
        sens.evaluations < diff.evaluations,
        "{} vs {}",
        sens.evaluations,
        diff.evaluations
    );
}

#[test]
fn recovers_friction_lag_and_gain_from_tracks() {
    let dir = tempfile::tempdir().unwrap();
    let truth = [("Ut", 0.09), ("Un", 0.6), ("tau_a", 0.8), ("dS", 1.1)];
    let mut p = sorofit::robots::registry().defaults("snake").unwrap();
    for (n, v) in truth {
        p.set_display(n, v).unwrap();
    }
    let campaign = SnakeCampaign::default();
    synth::campaign(&p, &campaign, 6, dir.path()).unwrap();
    let mut toml = String::from("name = \"snake_recovery\"\nmodel = \"snake\"\n");
    for pr in &campaign.pressures {
        for f in &campaign.frequencies {
            toml.push_str(&format!(
                "[[data]]\nkind = \"com-track\"\npath = \"{}\"\npressure = {}\nfrequency = {f:?}\nsigma = 1.0\n",
                synth::snake_track_name(*pr, *f),
                pr / sorofit::robots::snake::model::PSI
            ));
        }
    }
    toml.push_str("[[data]]\nkind = \"speed-sweep\"\npath = \"speed_sweep.csv\"\n");
    toml.push_str(
        "[params]\nUt = { value = 0.11, prior = [0.09, 0.005] }\nUn = { value = 0.5, prior = [0.6, 0.03] }\ntau_a = { value = 1.0 }\ndS = { value = 0.9 }\n",
    );
    let path = dir.path().join("e.toml");
    std::fs::write(&path, toml).unwrap();
    let exp = Experiment::read(&path, &sorofit::robots::registry().catalogue()).unwrap();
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
