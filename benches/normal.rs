//! The accumulation itself: one pass of the normal equations
//! (`Problem::normal`: residual blocks, whitening, elimination of the
//! per-configuration unknowns, `J^T J` by block signatures) at 1,000
//! configurations, for the closed forms and the general formulation of a
//! three-reflector laser tracker. `examples/pass.rs` times it at 100,000.
//! Then the dense algebra on M-III's 78 unknowns that a small calibration
//! spends its time in: the covariance's inverse (hexcal's and nalgebra's),
//! the damped step's Cholesky and the eigenvalues.

use criterion::{criterion_group, criterion_main, Criterion};
use hexcal::calib::blocks::Eval;
use hexcal::calib::setup::Setup;
use hexcal::calib::{CalibrationOptions, Method};
use hexcal::robot::example_robot;
use hexcal::sim::{self, NoiseModel};
use hexcal::study::{tracker_method, REFLECTORS};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut nominal = example_robot();
    nominal.geometry.target.points = REFLECTORS
        .iter()
        .map(|p| nalgebra::Vector3::from(*p))
        .collect();
    let (_, s) = sim::campaign(&nominal, 1000, 1, &NoiseModel::paper()).unwrap();
    let data = sim::dataset(&s, "simulated");
    let mut g = c.benchmark_group("normal_1000_configurations");
    g.sample_size(20);
    let specs = [
        ("m1", Method::M1.spec()),
        ("m2", Method::M2.spec()),
        ("m3", Method::M3.spec()),
        ("tracker-3-general", tracker_method(3)),
    ];
    for (name, spec) in specs {
        let o = CalibrationOptions::for_spec(spec);
        let setup = Setup::new(&nominal, &data, &o).unwrap();
        let problem = setup.problem(setup.all()).unwrap();
        let x = vec![0.0; problem.dim()];
        for (mode, label) in [
            (Eval::WithJacobian, "jacobian"),
            (Eval::Residuals, "residuals"),
        ] {
            g.bench_function(format!("{name}_{label}"), |b| {
                b.iter(|| black_box(problem.normal(&x, mode).unwrap()))
            });
        }
    }
    g.finish();
    dense(c, &nominal, &data);
}

/// The dense routines on M-III's `J^T J` (78 unknowns), scaled to a unit
/// diagonal as the analysis scales it.
fn dense(crit: &mut Criterion, nominal: &hexcal::robot::Robot, data: &hexcal::io::table::Dataset) {
    let o = CalibrationOptions::for_spec(Method::M3.spec());
    let setup = Setup::new(nominal, data, &o).unwrap();
    let problem = setup.problem(setup.all()).unwrap();
    let x = vec![0.0; problem.dim()];
    let jtj = problem.normal(&x, Eval::WithJacobian).unwrap().jtj;
    let s: Vec<f64> = (0..jtj.nrows()).map(|i| 1.0 / jtj[(i, i)].sqrt()).collect();
    let c = nalgebra::DMatrix::from_fn(jtj.nrows(), jtj.ncols(), |i, j| jtj[(i, j)] * s[i] * s[j]);
    let mut g = crit.benchmark_group(format!("dense_{}_unknowns", c.nrows()));
    g.bench_function("inverse_hexcal", |b| {
        b.iter(|| black_box(hexcal::calib::dense::spd_inverse(c.clone()).unwrap()))
    });
    g.bench_function("inverse_nalgebra", |b| {
        b.iter(|| black_box(c.clone().cholesky().unwrap().inverse()))
    });
    g.bench_function("cholesky_nalgebra", |b| {
        b.iter(|| black_box(c.clone().cholesky().unwrap()))
    });
    g.bench_function("eigenvalues_nalgebra", |b| {
        b.iter(|| black_box(c.symmetric_eigenvalues()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
