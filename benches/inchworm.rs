//! Inchworm benchmarks: one 10-s run at the paper's operating point (9 kV, 16 Hz, defaults).
use criterion::{criterion_group, criterion_main, Criterion};
use sorofit::models::inchworm::{Drive, Inchworm, SCHEMA};
use sorofit::params::ParamSet;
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

criterion_group!(benches, inchworm);
criterion_main!(benches);
