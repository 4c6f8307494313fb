//! Newton FK of 1,000,000 rows from home in one batch (parallel chunks),
//! the Rust side of python/benches/fk_1m.py:
//! `cargo run --release --example fk_batch`. Prints the median of 5 runs.

use hexcal::kinematics::{fk, Kinematics};
use hexcal::robot::example_robot;
use hexcal::sim;

fn main() {
    let robot = example_robot();
    let kin = Kinematics::new(&robot);
    let poses = sim::random_poses(&kin, &robot.workspace, 10_000, &mut sim::rng(1))
        .expect("the example robot reaches random poses");
    let legs: Vec<[f64; 6]> = (0..100)
        .flat_map(|_| poses.iter())
        .map(|p| {
            kin.readings(&kin.inverse_checked(p).expect("reachable"))
                .legs
        })
        .collect();
    let opts = fk::NewtonOptions::default();
    let mut times = Vec::new();
    for _ in 0..5 {
        let t = std::time::Instant::now();
        let sols = fk::batch(&kin, &legs, fk::Starts::Home, &opts).expect("every row converges");
        times.push(t.elapsed().as_secs_f64());
        std::hint::black_box(sols);
    }
    times.sort_by(f64::total_cmp);
    let m = times[2];
    println!(
        "rust fk::batch, 1,000,000 rows from home: median {m:.3} s, {:.3} us per pose",
        m * 1e6 / legs.len() as f64
    );
}
