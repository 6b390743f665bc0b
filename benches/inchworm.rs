//! Inchworm benchmarks: one 10-s run at the paper's operating point (9 kV, 16 Hz, defaults), and
//! the full fit of the shipped experiment `fits/inchworm.toml` (pull test + 45-point speed sweep).
use criterion::{criterion_group, criterion_main, Criterion};
use sorofit::experiment::Experiment;
use sorofit::fit;
use sorofit::params::ParamSet;
use sorofit::robots::inchworm::fit::InchwormObjective;
use sorofit::robots::inchworm::model::{Drive, Inchworm, SCHEMA};
use std::hint::black_box;

fn inchworm(c: &mut Criterion) {
    let p = ParamSet::from_schema("inchworm", SCHEMA).expect("schema");
    let m = Inchworm::from_params(&p).expect("defaults");
    let d = Drive::new(9e3, 16.0, 0.5).expect("drive");
    c.bench_function("inchworm/simulate/10s_9kV_16Hz_dt1ms", |b| {
        b.iter(|| m.simulate(black_box(&d), 10.0, 1e-3).expect("run"))
    });
    c.bench_function("inchworm/steady_speed/9kV_16Hz", |b| {
        b.iter(|| m.steady_speed(black_box(&d)).expect("speed"))
    });
    let visc = Inchworm {
        foot_viscous: 0.1,
        ..m
    };
    c.bench_function("inchworm/steady_speed/9kV_16Hz_viscous0.1", |b| {
        b.iter(|| visc.steady_speed(black_box(&d)).expect("speed"))
    });
}

fn inchworm_fit(c: &mut Criterion) {
    let toml = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fits/inchworm.toml");
    let exp =
        Experiment::read(&toml, &sorofit::robots::registry().catalogue()).expect("experiment");
    let obj = InchwormObjective::new(&exp).expect("datasets");
    let mut g = c.benchmark_group("inchworm/fit");
    g.sample_size(10);
    g.bench_function("shipped_experiment_87_points_5_free", |b| {
        b.iter(|| fit::run(black_box(&exp), &obj, &|_| {}).expect("fit"))
    });
    g.finish();
}

criterion_group!(benches, inchworm, inchworm_fit);
criterion_main!(benches);
