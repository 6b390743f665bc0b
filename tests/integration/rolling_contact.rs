//! Contact-law recovery for the rolling robot: synthetic CoM tracks (level and 8°, one cycle
//! each, 1 mm tracker noise, a seed other than the shipped one) from known μ and ct, fitted from
//! other starting values by the summed normalised Fréchet distance. μ must come back close to the
//! truth inside its indifference range; ct, which barely moves a track (docs/models.md §3), must be
//! flagged as poorly determined. cn is held at its true value to keep the test's cost modest.

use sorofit::experiment::Experiment;
use sorofit::robots::rolling::contact_fit::{self, ContactObjective};
use sorofit::robots::rolling::synth::{self, RollingCampaign};

#[test]
fn recovers_friction_and_flags_the_tangential_damping() {
    let dir = tempfile::tempdir().unwrap();
    let mut truth = sorofit::robots::registry().defaults("rolling").unwrap();
    truth.set_display("mu", 0.6).unwrap();
    truth.set_display("cn", 3e-3).unwrap();
    truth.set_display("ct", 5e-6).unwrap();
    let campaign = RollingCampaign {
        cycles: 1,
        ..RollingCampaign::default()
    };
    synth::campaign(&truth, &campaign, 11, dir.path()).unwrap();
    let mut toml = String::from("name = \"rolling_recovery\"\nmodel = \"rolling\"\nseed = 2\n");
    for s in &campaign.slopes {
        toml.push_str(&format!(
            "[[data]]\nkind = \"com-track\"\npath = \"{}\"\nslope = {}\n",
            synth::rolling_track_name(*s),
            s.to_degrees()
        ));
    }
    toml.push_str(
        "[params]\ncn = 3e-3\nmu = { value = 0.45, min = 0.2, max = 1.2 }\n\
         ct = { value = 1e-6, min = 1e-7, max = 1e-4 }\n\
         [fit]\nstarts = 2\nmax_evals = 15\nprofile_points = 9\n",
    );
    let path = dir.path().join("e.toml");
    std::fs::write(&path, toml).unwrap();
    let exp = Experiment::read(&path, &sorofit::robots::registry().catalogue()).unwrap();
    let obj = ContactObjective::new(&exp).unwrap();
    assert_eq!(obj.tracks.len(), 2);
    assert!(obj.tracks.iter().all(|t| t.cycles == 1));
    // The tracker noise is estimated from the tracks (no `sigma` given): within 25 % of 1 mm.
    for t in &obj.tracks {
        assert!((t.sigma - 1.0).abs() < 0.25, "σ = {} mm", t.sigma);
    }
    let out = contact_fit::fit(&exp, &obj, &|_| {}).unwrap();
    let mu = out.profiles.iter().find(|p| p.name == "mu").unwrap();
    let mu_fit = out.params.get("mu").unwrap();
    // One cycle per track leaves μ above ≈ 0.55 weakly determined (the level stride saturates,
    // docs/models.md §3: 106.2 → 109.4 mm from 0.5 to 0.65), so "close" is a factor of the noise
    // here.
    assert!((mu_fit - 0.6).abs() < 0.2, "μ = {mu_fit}, {mu:?}");
    assert!(
        mu.indifference[0] <= 0.6 && 0.6 <= mu.indifference[1],
        "{:?}",
        mu.indifference
    );
    assert!(!mu.poorly_determined, "{mu:?}");
    let ct = out.profiles.iter().find(|p| p.name == "ct").unwrap();
    assert!(ct.poorly_determined, "{ct:?}");
    assert!(out
        .result
        .warnings
        .iter()
        .any(|w| w.contains("`ct` is poorly determined")));
    // The search found a point at least as good as the truth: a fit stuck in a local minimum,
    // or one whose objective disagrees with an independent evaluation, fails this. (The
    // indifference threshold is built from the optimum, so comparing against it cannot fail.)
    let at_truth = 100.0 * obj.cost(&truth).unwrap();
    assert!(
        out.summary.optimum_pct <= at_truth * (1.0 + 1e-9),
        "optimum {} % > truth {at_truth} %",
        out.summary.optimum_pct
    );
    // And the optimum fits the tracks to the tracker noise: the sum of per-track distances is
    // within three standard deviations of the noise floor (the truth's own tracks against fresh
    // noise), not merely below the start's.
    let floor = out.summary.noise_floor_pct + 3.0 * out.summary.noise_floor_sd_pct;
    assert!(
        out.summary.optimum_pct <= floor,
        "optimum {} % above the noise floor {floor} %",
        out.summary.optimum_pct
    );
    let json = out.json().unwrap();
    assert!(json["params"]["mu"]["indifference"].is_array());
    assert_eq!(json["tracks"].as_array().unwrap().len(), 2);
}
