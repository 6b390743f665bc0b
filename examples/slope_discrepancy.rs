//! The rolling robot's slope discrepancy, searched with sorofit's own model.
//!
//! Wang, Fei & Liu report three numbers for the paper's 5-s schedule: a 106 mm level stride, a
//! 65 mm stride on 8°, and rolling up to 8° but not 9°. At the defaults sorofit rolls 102.8 mm
//! level but only 25.5 mm on 8°, and still rolls on 12° (docs/models.md §3). The outward
//! compliance `k_out` is the formulation's dominant free shape constant, and the contact law
//! (`mu`, `cn`) sets how a corner grips and lands, so this program scans the three over
//! physical ranges, with every other parameter at its default, and prints the settings that
//! come closest to all three numbers at once.
//!
//! Mismatch = √(e₀² + e₈² + eθ²), with e₀ and e₈ the level and 8° strides' relative errors and
//! eθ = (θ_max − 8°)/8°, θ_max the steepest whole-degree slope up to which every slope rolls
//! (0° when even level ground fails).
//!
//! Run with `cargo run --release --example slope_discrepancy` (a few minutes on two cores).

use rayon::prelude::*;
use sorofit::robots::rolling::model::schedule::Schedule;
use sorofit::robots::rolling::model::simulate::{contact, Prepared, Setup};
use sorofit::robots::rolling::model::Rolling;

/// One point of the scan.
struct Outcome {
    k_out: f64,
    mu: f64,
    cn: f64,
    level: f64,
    eight: f64,
    max_slope: f64,
}

impl Outcome {
    fn mismatch(&self) -> f64 {
        let e0 = (self.level - 106.0) / 106.0;
        let e8 = (self.eight - 65.0) / 65.0;
        let et = (self.max_slope - 8.0) / 8.0;
        (e0 * e0 + e8 * e8 + et * et).sqrt()
    }
}

fn main() -> sorofit::Result<()> {
    // MPa·mm, –, N·s/mm²: the schema's units.
    let k_outs = [1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0];
    let mus = [0.3, 0.5, 0.7, 1.0, 1.5];
    let cns = [5e-4, 2e-3, 5e-3, 1e-2];
    let schedule = Schedule::paper();
    let mut outcomes = Vec::new();
    for &k_out in &k_outs {
        // One deformation table per k_out: the contact law does not change the shapes.
        let mut model = Rolling::paper()?;
        model.k_out = k_out * 1e3; // MPa·mm → Pa·m
        let prepared = match Prepared::new(&model, &schedule, 1) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("k_out = {k_out} MPa·mm: no table ({e})");
                continue;
            }
        };
        let grid: Vec<(f64, f64)> = mus
            .iter()
            .flat_map(|&mu| cns.iter().map(move |&cn| (mu, cn)))
            .collect();
        let found: Vec<Outcome> = grid
            .par_iter()
            .filter_map(|&(mu, cn)| {
                let mut m = model;
                m.mu = mu;
                m.cn = cn * 1e6; // N·s/mm² → N·s/m²
                let c = contact(&m);
                let stride = |deg: f64| -> Option<(f64, bool)> {
                    let setup = Setup {
                        slope: deg.to_radians(),
                        ..Setup::default()
                    };
                    let run = prepared.run(&c, &setup).ok()?;
                    Some((run.cycles[0].stride * 1e3, run.cycles[0].rolled))
                };
                let (level, _) = stride(0.0)?;
                let (eight, _) = stride(8.0)?;
                let mut max_slope = 0.0;
                for deg in 0..=20 {
                    match stride(f64::from(deg)) {
                        Some((_, true)) => max_slope = f64::from(deg),
                        _ => break,
                    }
                }
                Some(Outcome {
                    k_out,
                    mu,
                    cn,
                    level,
                    eight,
                    max_slope,
                })
            })
            .collect();
        outcomes.extend(found);
    }
    outcomes.sort_by(|a, b| a.mismatch().total_cmp(&b.mismatch()));
    println!(
        "{:>8} {:>5} {:>8} {:>9} {:>9} {:>8} {:>9}",
        "k_out", "mu", "cn", "level", "8°", "max", "mismatch"
    );
    println!(
        "{:>8} {:>5} {:>8} {:>9} {:>9} {:>8} {:>9}",
        "MPa·mm", "–", "N·s/mm²", "mm", "mm", "deg", ""
    );
    let row = |o: &Outcome| {
        println!(
            "{:>8} {:>5} {:>8.0e} {:>9.1} {:>9.1} {:>8} {:>9.3}",
            o.k_out,
            o.mu,
            o.cn,
            o.level,
            o.eight,
            o.max_slope,
            o.mismatch()
        );
    };
    println!("closest ten of {} settings:", outcomes.len());
    outcomes.iter().take(10).for_each(row);
    println!("closest per k_out:");
    for &k in &k_outs {
        if let Some(o) = outcomes.iter().find(|o| o.k_out == k) {
            row(o);
        }
    }
    println!(
        "largest ratio of the 8° stride to the level one (paper 65/106 = 0.61), level > 10 mm:"
    );
    if let Some(o) = outcomes
        .iter()
        .filter(|o| o.level > 10.0)
        .max_by(|a, b| (a.eight / a.level).total_cmp(&(b.eight / b.level)))
    {
        row(o);
        println!("ratio {:.3}", o.eight / o.level);
    }
    println!("largest 8° stride anywhere:");
    if let Some(o) = outcomes.iter().max_by(|a, b| a.eight.total_cmp(&b.eight)) {
        row(o);
    }
    Ok(())
}
