//! Contact-fit benchmark: one evaluation of the contact fit's objective on the shipped synthetic
//! tracks (level and 8°, two 5-s cycles each, 30 fps): two multi-cycle rolls and two aligned
//! Fréchet distances, the unit a fit spends its time in. The whole fit
//! (`time cargo run --release -- fit fits/rolling_contact.toml`) is too long for criterion's ten
//! samples; its evaluation count times this figure is its cost.
use criterion::{criterion_group, criterion_main, Criterion};
use sorofit::experiment::Experiment;
use sorofit::robots::rolling::contact_fit::ContactObjective;
use std::path::Path;
use std::time::Duration;

fn contact_objective(c: &mut Criterion) {
    let exp = Experiment::read(
        Path::new("fits/rolling_contact.toml"),
        &sorofit::robots::registry().catalogue(),
    )
    .unwrap();
    let obj = ContactObjective::new(&exp).unwrap();
    let p = exp.params.clone();
    eprintln!(
        "rolling_fit: objective at the start {:.3} %",
        100.0 * obj.cost(&p).unwrap()
    );
    c.bench_function("rolling_fit/objective/tracks=2/cycles=2/fps=30", |b| {
        b.iter(|| obj.cost(std::hint::black_box(&p)).unwrap())
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(Duration::from_secs(15));
    targets = contact_objective
}
criterion_main!(benches);
