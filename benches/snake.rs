//! Snake benchmarks: one 12-s run from rest (N = 5, defaults) at 4.5 psi, 1/4 Hz, plain and with
//! the forward sensitivities of the shipped fit's four free parameters, and the full fit of the
//! shipped experiment `fits/snake.toml` (nine CoM tracks, a sweep, two priors).
use criterion::{criterion_group, criterion_main, Criterion};
use sorofit::experiment::Experiment;
use sorofit::fit;
use sorofit::robots::snake::fit::SnakeObjective;
use sorofit::robots::snake::model;

fn simulate_12s(c: &mut Criterion) {
    let s =
        model::Snake::from_params(&sorofit::robots::registry().defaults("snake").unwrap()).unwrap();
    let gait = s.gait(4.5 * model::PSI, 0.25).unwrap();
    c.bench_function("snake/simulate_12s/N=5/4.5psi/0.25Hz", |b| {
        b.iter(|| s.simulate(std::hint::black_box(&gait), 12.0, 0.1).unwrap())
    });
    let free = ["Ut", "Un", "tau_a", "dS"];
    c.bench_function(
        "snake/simulate_12s_sensitivities/N=5/4.5psi/0.25Hz/4",
        |b| {
            b.iter(|| {
                s.simulate_with_sensitivities(std::hint::black_box(&gait), 12.0, 0.1, &free)
                    .unwrap()
            })
        },
    );
}

fn fit_shipped(c: &mut Criterion) {
    let toml = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fits/snake.toml");
    let exp =
        Experiment::read(&toml, &sorofit::robots::registry().catalogue()).expect("experiment");
    let obj = SnakeObjective::new(&exp).expect("datasets");
    let mut g = c.benchmark_group("snake/fit");
    g.sample_size(10);
    g.bench_function("shipped_9_tracks_sweep_4_free", |b| {
        b.iter(|| fit::run(std::hint::black_box(&exp), &obj, &|_| {}).expect("fit"))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = simulate_12s, fit_shipped
}
criterion_main!(benches);
