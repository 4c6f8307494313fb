//! Time one pass of the normal equations (`Problem::normal`) at the start:
//! `cargo run --release --example pass -- m1 100000 [j|r]` prints the
//! fastest and the median of 20 passes (this VM is noisy).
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
        let reps = 20;
        let mut times: Vec<f64> = (0..reps)
            .map(|_| {
                let t = std::time::Instant::now();
                std::hint::black_box(p.normal(&x, mode).unwrap());
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        times.sort_by(f64::total_cmp);
        println!(
            "{:?}: {:.2} ms per pass (fastest of {reps}; median {:.2} ms)",
            mode,
            times[0],
            times[reps / 2]
        );
    }
}
