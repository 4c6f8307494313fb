//! The general formulation scales linearly with the configurations: one
//! normal-equations pass (per-configuration poses eliminated by the Schur
//! complement; the first one fits every pose from its first guess, later
//! ones at the same parameters reuse them) and one whole calibration of the three-reflector laser
//! tracker at 1,000, 10,000 and 100,000 configurations:
//! `cargo run --release --example lm_scaling [SIZES...]`.

use hexcal::calib::blocks::Eval;
use hexcal::calib::setup::Setup;
use hexcal::calib::{calibrate, CalibrationOptions};
use hexcal::robot::example_robot;
use hexcal::sim::{self, NoiseModel};
use hexcal::study::{tracker_method, REFLECTORS};

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![1_000, 10_000, 100_000]
    } else {
        sizes
    };
    let mut nominal = example_robot();
    nominal.geometry.target.points = REFLECTORS
        .iter()
        .map(|p| nalgebra::Vector3::from(*p))
        .collect();
    let o = CalibrationOptions::for_spec(tracker_method(3));
    println!(
        "configurations | first pass (ms) | cached pass (ms) | per 1,000 (ms) | calibration (s) | iterations | rank"
    );
    for n in sizes {
        let (_, s) = sim::campaign(&nominal, n, 1, &NoiseModel::paper()).unwrap();
        let data = sim::dataset(&s, "simulated");
        let setup = Setup::new(&nominal, &data, &o).unwrap();
        let problem = setup.problem(setup.all()).unwrap();
        let x = vec![0.0; problem.dim()];
        let t = std::time::Instant::now();
        std::hint::black_box(problem.normal(&x, Eval::WithJacobian).unwrap());
        let cold = t.elapsed().as_secs_f64() * 1e3;
        let reps = (100_000 / n).clamp(1, 20);
        let t = std::time::Instant::now();
        for _ in 0..reps {
            std::hint::black_box(problem.normal(&x, Eval::WithJacobian).unwrap());
        }
        let pass = t.elapsed().as_secs_f64() * 1e3 / reps as f64;
        let t = std::time::Instant::now();
        let cal = calibrate(&nominal, &data, &o).unwrap();
        let total = t.elapsed().as_secs_f64();
        println!(
            "{n:>14} | {cold:>15.2} | {pass:>16.2} | {:>14.3} | {total:>15.3} | {:>10} | {}",
            pass * 1000.0 / n as f64,
            cal.lm.iterations,
            cal.observability.rank
        );
    }
}
