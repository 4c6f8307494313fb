//! Time one pass of the normal equations (`Problem::normal`) at the start:
//! `cargo run --release --example pass -- m1 100000`.
use hexcal::calib::blocks::Eval;
use hexcal::calib::setup::Setup;
use hexcal::calib::CalibrationOptions;
use hexcal::robot::example_robot;
use hexcal::sim::{self, NoiseModel};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let method: hexcal::method::Method = args[1].parse().unwrap();
    let n: usize = args[2].parse().unwrap();
    let nominal = example_robot();
    let (_, s) = sim::campaign(&nominal, n, 1, &NoiseModel::paper()).unwrap();
    let data = sim::dataset(&s, "simulated");
    let o = CalibrationOptions::new(method);
    let setup = Setup::new(&nominal, &data, &o).unwrap();
    let p = setup.problem(setup.all()).unwrap();
    let x = vec![0.0; p.dim()];
    let modes: Vec<Eval> = match args.get(3).map(String::as_str) {
        Some("r") => vec![Eval::Residuals],
        Some("j") => vec![Eval::WithJacobian],
        _ => vec![Eval::WithJacobian, Eval::Residuals],
    };
    let form = setup.form.as_ref();
    let model = p.model(&x);
    let mut work = hexcal::calib::blocks::ConfigWork::default();
    for mode in [Eval::Residuals, Eval::WithJacobian] {
        let t = std::time::Instant::now();
        for k in 0..form.configs() {
            form.eval(&model, k, &mut work, mode).unwrap();
        }
        println!(
            "eval only {:?}: {:.1} ms (one thread)",
            mode,
            t.elapsed().as_secs_f64() * 1e3
        );
    }
    for mode in modes {
        let t = std::time::Instant::now();
        let reps = 20;
        for _ in 0..reps {
            std::hint::black_box(p.normal(&x, mode).unwrap());
        }
        println!(
            "{:?}: {:.1} ms per pass",
            mode,
            t.elapsed().as_secs_f64() * 1e3 / reps as f64
        );
    }
}
