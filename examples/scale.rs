//! One calibration on a large simulated campaign, with time and peak memory:
//! `cargo run --release --example scale -- m1 100000`. A third argument
//! repeats the calibration that many times and prints the fastest and the
//! median (for small campaigns: `scale m3 16 500`).

use hexcal::calib::{calibrate, CalibrationOptions, Method};
use hexcal::robot::example_robot;
use hexcal::sim::{self, NoiseModel};

fn peak_rss_mib() -> f64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|kb| kb.parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(method) = args.get(1).and_then(|s| s.parse::<Method>().ok()) else {
        eprintln!("usage: scale m1|m2|m2-distance|m3 POSES");
        std::process::exit(2);
    };
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let nominal = example_robot();
    let (_, s) = sim::campaign(&nominal, n, 1, &NoiseModel::paper()).unwrap();
    let data = sim::dataset(&s, "simulated");
    drop(s);
    let repeats: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1).max(1);
    let before = peak_rss_mib();
    let opts = CalibrationOptions::new(method);
    let timed = || {
        let t0 = std::time::Instant::now();
        let cal = calibrate(&nominal, &data, &opts).unwrap();
        (cal, t0.elapsed().as_secs_f64())
    };
    let (cal, first) = timed();
    let mut times: Vec<f64> = std::iter::once(first)
        .chain((1..repeats).map(|_| timed().1))
        .collect();
    times.sort_by(f64::total_cmp);
    let dt = times[0];
    if repeats > 1 {
        println!(
            "{} {} poses, {repeats} runs: fastest {:.3} ms, median {:.3} ms",
            method.name(),
            n,
            times[0] * 1e3,
            times[repeats / 2] * 1e3
        );
    }
    println!(
        "{} {} poses: {:.3} s, {} iterations, {:?}, rank {}; peak RSS {:.1} MiB after data, {:.1} MiB after calibration",
        method.name(),
        n,
        dt,
        cal.lm.iterations,
        cal.lm.termination,
        cal.observability.rank,
        before,
        peak_rss_mib()
    );
}
