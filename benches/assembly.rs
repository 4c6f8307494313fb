//! Every assembly mode: one `fk --all` solve (40 paths and the alpha test)
//! of Dietmaier's platform (40 real postures) and of the example robot at
//! home (16 real, 12 complex, 12 paths to infinity), single-threaded.

use criterion::{criterion_group, criterion_main, Criterion};
use hexcal::kinematics::assembly::{modes, solve, PointModel};
use hexcal::kinematics::Kinematics;
use hexcal::robot::example_robot;
use nalgebra::Vector3;
use std::hint::black_box;

/// Dietmaier's platform (Advances in Robot Kinematics, 1998).
fn dietmaier() -> (PointModel, [f64; 6]) {
    let v = |x: f64, y: f64, z: f64| Vector3::new(x, y, z);
    let model = PointModel {
        base: [
            v(0.0, 0.0, 0.0),
            v(1.107915, 0.0, 0.0),
            v(0.549094, 0.756063, 0.0),
            v(0.735077, -0.223935, 0.525991),
            v(0.514188, -0.526063, -0.368418),
            v(0.590473, 0.094733, -0.205018),
        ],
        platform: [
            v(0.0, 0.0, 0.0),
            v(0.542805, 0.0, 0.0),
            v(0.956919, -0.528915, 0.0),
            v(0.665885, -0.353482, 1.402538),
            v(0.478359, 1.158742, 0.107672),
            v(-0.137087, -0.235121, 0.353913),
        ],
    };
    (
        model,
        [1.0, 0.645275, 1.086284, 1.503439, 1.281933, 0.771071],
    )
}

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
