//! Every assembly mode: one `fk --all` solve (40 paths and the alpha test)
//! of Dietmaier's platform (40 real postures) and of the example robot at
//! home (16 real, 12 complex, 12 paths to infinity), single-threaded.

use criterion::{criterion_group, criterion_main, Criterion};
use hexcal::kinematics::assembly::{dietmaier, modes, solve};
use hexcal::kinematics::Kinematics;
use hexcal::robot::example_robot;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let (model, lengths) = dietmaier();
    c.bench_function("fk_all_dietmaier", |b| {
        b.iter(|| black_box(solve(black_box(&model), black_box(&lengths)).unwrap()))
    });
    let kin = Kinematics::new(&example_robot());
    let home = kin.home;
    let readings: [f64; 6] =
        std::array::from_fn(|i| kin.legs[i].reading_from_q3(kin.leg_length(i, &home).unwrap()));
    c.bench_function("fk_all_example_robot_home", |b| {
        b.iter(|| black_box(modes(&kin, black_box(&readings), &home).unwrap()))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
