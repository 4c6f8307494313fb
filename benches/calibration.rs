//! Full calibrations (checks, solve, rank, uncertainties) per method at 16
//! and 1,000 poses. The 100,000-pose runs, with peak memory, are
//! `cargo run --release --example scale -- METHOD 100000` (see BENCHMARKS.md).

use criterion::{criterion_group, criterion_main, Criterion};
use hexcal::calib::{calibrate, CalibrationOptions, Method};
use hexcal::io::table::Dataset;
use hexcal::robot::example_robot;
use hexcal::sim::{self, NoiseModel};
use std::hint::black_box;

/// A simulated campaign of `n` poses (paper noise) on a perturbed example robot.
pub fn campaign(n: usize) -> (hexcal::robot::Robot, Dataset) {
    let nominal = example_robot();
    let (_, s) = sim::campaign(&nominal, n, 1, &NoiseModel::paper()).unwrap();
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
