//! `plan --criterion d` against `--criterion i` (and `g`): for M-I, M-III
//! and three reflectors on the example robot, 30 poses from 10,000
//! candidates (seed 1), the predicted mean and maximum platform position
//! error over the workspace grid of 5 (125 poses, base frame), and the
//! Monte-Carlo mean over RUNS simulated calibrations (truth = the robot
//! file, the method's noise model, seeds 7000..):
//! `cargo run --release --example plan_criteria -- [RUNS [METHOD]]`
//! (default 200 runs, every method; 1600 for BENCHMARKS.md).

use hexcal::calib::{calibrate, CalibrationOptions, Method};
use hexcal::design::criteria::Criterion;
use hexcal::design::predict::{
    grid, plan_covariance, predict, Frame, PlanCovariance, PredictOptions,
};
use hexcal::design::{plan, PlanOptions};
use hexcal::kinematics::fk::{newton, NewtonOptions};
use hexcal::kinematics::Kinematics;
use hexcal::method::{DeviceKind, JointStatus, MethodSpec};
use hexcal::robot::{example_robot, Pose, Robot};
use nalgebra::Vector3;

/// The Monte-Carlo mean over `at` of the RMS platform position error
/// (base frame) of `runs` calibrations at `poses`.
fn monte_carlo(
    robot: &Robot,
    o: &CalibrationOptions,
    poses: &[Pose],
    at: &[Pose],
    runs: usize,
) -> f64 {
    let noise = o.weights.expect("weighted");
    let kin = Kinematics::new(robot);
    let legs: Vec<[f64; 6]> = at
        .iter()
        .map(|x| kin.readings(&kin.inverse(x).expect("grid in reach")).legs)
        .collect();
    let mut sq = vec![0.0; at.len()];
    for run in 0..runs {
        let mut rng = hexcal::sim::rng(7000 + run as u64);
        let samples: Vec<_> = poses
            .iter()
            .map(|p| hexcal::sim::simulate_pose(&kin, p, &noise, &mut rng).expect("planned"))
            .collect();
        let data = hexcal::sim::dataset(&samples, "simulated");
        let cal = calibrate(robot, &data, o).expect("calibrates");
        let kc = Kinematics::new(&cal.robot);
        for (k, x) in at.iter().enumerate() {
            let fk = newton(&kc, &legs[k], x, &NewtonOptions::default())
                .expect("FK")
                .pose;
            sq[k] += (fk.p - x.p).norm_squared();
        }
    }
    sq.iter().map(|s| (s / runs as f64).sqrt()).sum::<f64>() / at.len() as f64
}

fn main() {
    let runs: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    let only = std::env::args().nth(2);
    let mut tracker = example_robot();
    tracker.geometry.target.points = vec![
        Vector3::new(150.0, 20.0, 40.0),
        Vector3::new(-90.0, 120.0, 35.0),
        Vector3::new(-60.0, -140.0, 50.0),
    ];
    let points = MethodSpec {
        name: "three reflectors".into(),
        device: DeviceKind::Points,
        joints: [[JointStatus::Free, JointStatus::Free, JointStatus::Measured]; 6],
        builtin: None,
    }
    .recognised();
    let cases = [
        ("m1", example_robot(), CalibrationOptions::new(Method::M1)),
        ("m3", example_robot(), CalibrationOptions::new(Method::M3)),
        (
            "three reflectors",
            tracker,
            CalibrationOptions::for_spec(points),
        ),
    ];
    println!("method | criterion | plan s | predicted mean mm | predicted max mm | Monte-Carlo mean mm ({runs} runs)");
    for (name, robot, calib) in cases {
        if only.as_ref().is_some_and(|o| o != name) {
            continue;
        }
        let at = grid(&robot, 5);
        for criterion in [Criterion::D, Criterion::I, Criterion::G] {
            let mut o = PlanOptions::new(calib.clone(), 30);
            o.criterion = criterion;
            o.at = at.clone();
            let t0 = std::time::Instant::now();
            let p = plan(&robot, &o, &mut |_| {}).expect("plan");
            let secs = t0.elapsed().as_secs_f64();
            let PlanCovariance::Bounded(cov) =
                plan_covariance(&robot, &calib, &p.poses).expect("covariance")
            else {
                panic!("{name}: the plan identifies its unknowns");
            };
            let opts = PredictOptions {
                frame: Frame::Base,
                tool: Vector3::zeros(),
                leg_sigma: 0.0,
            };
            let pr = predict(&robot, &cov, &at, &opts)
                .expect("predict")
                .calibration;
            let mean = pr.iter().map(|x| x.position_mm).sum::<f64>() / pr.len() as f64;
            let max = pr.iter().map(|x| x.position_mm).fold(0.0, f64::max);
            let mc = monte_carlo(&robot, &calib, &p.poses, &at, runs);
            println!("{name} | {criterion:?} | {secs:.2} | {mean:.4} | {max:.4} | {mc:.4}");
        }
    }
}
