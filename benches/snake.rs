//! Snake benchmark: one 12-s run from rest (N = 5, defaults) at 4.5 psi, 1/4 Hz.
use criterion::{criterion_group, criterion_main, Criterion};
use sorofit::models::{defaults, snake};

fn simulate_12s(c: &mut Criterion) {
    let s = snake::Snake::from_params(&defaults("snake").unwrap()).unwrap();
    let gait = s.gait(4.5 * snake::PSI, 0.25).unwrap();
    c.bench_function("snake/simulate_12s/N=5/4.5psi/0.25Hz", |b| {
        b.iter(|| s.simulate(std::hint::black_box(&gait), 12.0, 0.1).unwrap())
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = simulate_12s
}
criterion_main!(benches);
