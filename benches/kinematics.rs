//! Kinematics benchmarks: inverse kinematics, Newton forward kinematics
//! (from a nearby start, tracking with a prepared start, from home),
//! closed-form forward kinematics.

use criterion::{criterion_group, criterion_main, Criterion};
use hexcal::kinematics::{fk, Kinematics};
use hexcal::robot::{example_robot, Pose};
use hexcal::rotation::exp_so3;
use hexcal::sim;
use nalgebra::Vector3;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let robot = example_robot();
    let kin = Kinematics::new(&robot);
    let poses = sim::random_poses(&kin, &robot.workspace, 256, &mut sim::rng(1)).unwrap();
    let readings: Vec<_> = poses
        .iter()
        .map(|p| kin.readings(&kin.inverse(p).unwrap()))
        .collect();
    let near: Vec<Pose> = poses
        .iter()
        .map(|p| Pose {
            r: exp_so3(&Vector3::new(1e-4, -2e-4, 1e-4)) * p.r,
            p: p.p + Vector3::new(0.01, -0.02, 0.015),
        })
        .collect();
    let opts = fk::NewtonOptions::default();
    let mut k = 0;
    c.bench_function("ik_per_pose", |b| {
        b.iter(|| {
            k = (k + 1) % poses.len();
            black_box(kin.inverse(black_box(&poses[k])).unwrap())
        })
    });
    c.bench_function("fk_newton_nearby_start", |b| {
        b.iter(|| {
            k = (k + 1) % poses.len();
            black_box(fk::newton(&kin, &readings[k].legs, &near[k], &opts).unwrap())
        })
    });
    // A controller following a trajectory: the start (the previous row's
    // solution) comes prepared, and each solve prepares its solution.
    let prepared: Vec<fk::Prepared> = near
        .iter()
        .map(|p| fk::Prepared::new(&kin, p).unwrap())
        .collect();
    c.bench_function("fk_newton_tracking", |b| {
        b.iter(|| {
            k = (k + 1) % poses.len();
            black_box(fk::newton_from(&kin, &readings[k].legs, &prepared[k], &opts).unwrap())
        })
    });
    c.bench_function("fk_newton_from_home", |b| {
        b.iter(|| {
            k = (k + 1) % poses.len();
            black_box(fk::newton(&kin, &readings[k].legs, &kin.home, &opts).unwrap())
        })
    });
    c.bench_function("fk_closed_form_encoders", |b| {
        b.iter(|| {
            k = (k + 1) % poses.len();
            black_box(fk::closed_form(&kin, &readings[k].legs, &readings[k].phi).unwrap())
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
