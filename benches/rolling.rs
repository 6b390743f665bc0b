//! Rolling-robot benchmarks: one 5-s roll on a synthetic morphing table (5-ms knots, 3 × 40
//! segments), the default contact law (docs/models.md §3), level ground, the default 1-ms step; and the
//! deformation table of the paper schedule at 5-ms samples (1001 shapes) with the default model.
use criterion::{criterion_group, criterion_main, Criterion};
use sorofit::robots::rolling::model::deform::deformation_table;
use sorofit::robots::rolling::model::dynamics::{roll, Contact, RollOptions, RollShape};
use sorofit::robots::rolling::model::schedule::Schedule;
use sorofit::robots::rolling::model::{Point, Rolling, ShapeTable};

/// Equilateral triangle (L = 200 mm) whose edge 1 bows inward, skewed toward corner 2, by up to
/// 40 mm and back over 5 s.
fn morphing_table() -> ShapeTable {
    let (l, k, knots) = (0.2, 40, 1001);
    let corners: [Point; 3] = [[0.0, 0.0], [l, 0.0], [l / 2.0, -l * 3f64.sqrt() / 2.0]];
    let t: Vec<f64> = (0..knots)
        .map(|i| 5.0 * i as f64 / (knots - 1) as f64)
        .collect();
    let nodes = t
        .iter()
        .map(|&t| {
            let amp = 0.04 * (std::f64::consts::PI * t / 5.0).sin().powi(2);
            let mut nodes = Vec::with_capacity(3 * k);
            for e in 0..3 {
                let (a, b) = (corners[e], corners[(e + 1) % 3]);
                for i in 0..k {
                    let s = i as f64 / k as f64;
                    let mut p = [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])];
                    if e == 0 {
                        p[1] -= amp * (std::f64::consts::PI * s).sin() * (0.5 + s);
                    }
                    nodes.push(p);
                }
            }
            nodes
        })
        .collect();
    ShapeTable {
        feasible: vec![true; knots],
        pressures: vec![[0.0; 3]; knots],
        t,
        nodes,
    }
}

fn roll_5s(c: &mut Criterion) {
    let table = morphing_table();
    let (contact, opts) = (Contact::paper(), RollOptions::default());
    let run = roll(&table, 0.11, &contact, &opts).unwrap();
    eprintln!(
        "rolling: {} steps, {} Newton iterations, stride {:.2} mm, max penetration {:.3} mm",
        run.steps,
        run.newton_iterations,
        1e3 * (run.x[run.x.len() - 1] - run.x[0]),
        1e3 * run.max_penetration
    );
    c.bench_function("rolling/roll_5s/nodes=120/knots=1001", |b| {
        b.iter(|| roll(std::hint::black_box(&table), 0.11, &contact, &opts).unwrap())
    });
    let shape = RollShape::new(&table, 0.11).unwrap();
    c.bench_function("rolling/prepare/nodes=120/knots=1001", |b| {
        b.iter(|| RollShape::new(std::hint::black_box(&table), 0.11).unwrap())
    });
    c.bench_function("rolling/roll_prepared_5s/nodes=120/knots=1001", |b| {
        b.iter(|| shape.roll(&contact, std::hint::black_box(&opts)).unwrap())
    });
}

fn deformation(c: &mut Criterion) {
    let (model, schedule) = (Rolling::paper().unwrap(), Schedule::paper());
    c.bench_function("rolling/deformation_table/paper/samples=1001", |b| {
        b.iter(|| deformation_table(&model, std::hint::black_box(&schedule), 5e-3).unwrap())
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = roll_5s, deformation
}
criterion_main!(benches);
