//! Discrete Fréchet distance on fixed-seed random walks (steps uniform in [−1, 1] mm per axis),
//! at the sizes of a long measured track (2000 points) and a densely resampled one (10 000).
//! Targets: < 10 ms at n = m = 2000, < 0.3 s at n = m = 10 000.
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use sorofit::metrics::frechet::{discrete_frechet, frechet_coupling, Point};

fn random_walk(rng: &mut StdRng, n: usize) -> Vec<Point> {
    let mut p = [0.0, 0.0];
    (0..n)
        .map(|_| {
            p[0] += rng.random_range(-1.0..1.0);
            p[1] += rng.random_range(-1.0..1.0);
            p
        })
        .collect()
}

fn frechet(c: &mut Criterion) {
    let mut group = c.benchmark_group("discrete_frechet");
    group
        .sample_size(10)
        // Iterations take 5–500 ms: flat sampling fits 10 samples into the short time.
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    let mut rng = StdRng::seed_from_u64(20_261_213);
    for n in [2000, 10_000] {
        let a = random_walk(&mut rng, n);
        let b = random_walk(&mut rng, n);
        group.bench_with_input(BenchmarkId::new("distance", n), &n, |bench, _| {
            bench.iter(|| discrete_frechet(&a, &b))
        });
        group.bench_with_input(BenchmarkId::new("coupling", n), &n, |bench, _| {
            bench.iter(|| frechet_coupling(&a, &b))
        });
    }
    group.finish();
}

criterion_group!(benches, frechet);
criterion_main!(benches);
