//! Full calibrations (checks, solve, rank, uncertainties) per method at 16
//! and 1,000 poses. The 100,000-pose runs, with peak memory, are
//! `cargo run --release --example scale -- METHOD 100000` (see BENCHMARKS.md).

use criterion::{criterion_group, criterion_main, Criterion};
use hexcal::calib::{calibrate, CalibrationOptions, Method};
use hexcal::io::table::Dataset;
use hexcal::kinematics::Kinematics;
use hexcal::params::N_PARAMS;
use hexcal::robot::example_robot;
use hexcal::sim::{self, NoiseModel};
use std::hint::black_box;

/// A simulated campaign of `n` poses (paper noise) on a perturbed example robot.
pub fn campaign(n: usize) -> (hexcal::robot::Robot, Dataset) {
    let nominal = example_robot();
    let mut actual = nominal.clone();
    actual.geometry = sim::perturb(
        &nominal.geometry,
        &sim::paper_amplitudes(),
        &[false; N_PARAMS],
        &mut sim::rng(1),
    );
    let kin = Kinematics::new(&actual);
    let poses = sim::random_poses(&kin, &actual.workspace, n, &mut sim::rng(2)).unwrap();
    let mut rng = sim::rng(3);
    let s: Vec<_> = poses
        .iter()
        .map(|p| sim::simulate_pose(&kin, p, &NoiseModel::paper(), &mut rng).unwrap())
        .collect();
    let data = sim::dataset(&s, "simulated");
    (nominal, data)
}

fn bench(c: &mut Criterion) {
    for n in [16usize, 1000] {
        let (nominal, data) = campaign(n);
        let mut g = c.benchmark_group(format!("calibrate_{n}_poses"));
        g.sample_size(if n > 100 { 10 } else { 50 });
        for m in [Method::M1, Method::M2, Method::M2Distance, Method::M3] {
            let o = CalibrationOptions::new(m);
            g.bench_function(m.name(), |b| {
                b.iter(|| black_box(calibrate(&nominal, &data, &o).unwrap()))
            });
        }
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
