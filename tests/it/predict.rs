//! Predicted pose accuracy against a Monte-Carlo of calibrations: the
//! prediction (noise-model covariance at the robot file's parameters,
//! propagated through FK's derivative) agrees with the RMS pose error that
//! 400 simulated M-I calibrations leave, pose by pose.

use crate::common;
use hexcal::calib::{calibrate, CalibrationOptions, Method};
use hexcal::design::predict::{
    grid, plan_covariance, predict, Frame, PlanCovariance, PredictOptions,
};
use hexcal::kinematics::fk::{newton, NewtonOptions};
use hexcal::kinematics::Kinematics;
use hexcal::robot::Robot;
use hexcal::sensors::NoiseModel;
use nalgebra::Vector3;

/// Campaigns of the Monte-Carlo.
const RUNS: usize = 400;

/// Per evaluation pose, the RMS over `RUNS` calibrations (30 poses, the
/// paper's noise, truth = the robot file) of the platform position error:
/// FK of the calibrated robot from the true leg readings against the pose,
/// in the base frame the gauge fixes and in the device frame.
fn monte_carlo(
    nominal: &Robot,
    o: &CalibrationOptions,
    at: &[hexcal::robot::Pose],
) -> (Vec<f64>, Vec<f64>) {
    let poses = common::poses(nominal, 30, 5);
    let kin = Kinematics::new(nominal);
    let legs: Vec<[f64; 6]> = at
        .iter()
        .map(|x| kin.readings(&kin.inverse(x).unwrap()).legs)
        .collect();
    let (mut base, mut device) = (vec![0.0; at.len()], vec![0.0; at.len()]);
    for run in 0..RUNS {
        let data = common::dataset(nominal, &poses, &NoiseModel::paper(), 9000 + run as u64);
        let cal = calibrate(nominal, &data, o).unwrap();
        let kc = Kinematics::new(&cal.robot);
        for (k, x) in at.iter().enumerate() {
            let fk = newton(&kc, &legs[k], x, &NewtonOptions::default())
                .unwrap()
                .pose;
            base[k] += (fk.p - x.p).norm_squared();
            let seen = kc.a0.inverse().compose(&fk).p;
            let truth = kin.a0.inverse().compose(x).p;
            device[k] += (seen - truth).norm_squared();
        }
    }
    let rms = |v: Vec<f64>| v.iter().map(|s| (s / RUNS as f64).sqrt()).collect();
    (rms(base), rms(device))
}

#[test]
fn m1_predicted_position_error_matches_400_calibrations() {
    // The sampling standard deviation of an RMS over 400 runs is at most
    // 1/sqrt(2 * 400) = 3.5 % of it (one axis dominating); the prediction
    // must agree within 3.5 of those at every pose.
    let nominal = hexcal::robot::example_robot();
    let o = CalibrationOptions::new(Method::M1);
    let poses = common::poses(&nominal, 30, 5);
    let PlanCovariance::Bounded(cov) = plan_covariance(&nominal, &o, &poses).unwrap() else {
        panic!("M-I identifies its unknowns on 30 poses");
    };
    let at = grid(&nominal, 2);
    let opts = PredictOptions {
        frame: Frame::Base,
        tool: Vector3::zeros(),
        leg_sigma: 0.004,
    };
    let p = predict(&nominal, &cov, &at, &opts).unwrap();
    let (pred, with_noise, unreachable) = (p.calibration, p.with_sensor_noise, p.unreachable);
    assert!(unreachable.is_empty(), "{unreachable:?}");
    let device = PredictOptions {
        frame: Frame::Device,
        ..opts
    };
    let pred_dev = predict(&nominal, &cov, &at, &device).unwrap().calibration;
    let (mc, mc_dev) = monte_carlo(&nominal, &o, &at);
    let tol = 3.5 / (2.0 * RUNS as f64).sqrt();
    // The base frame as the gauge fixes it (A1..A3) moves by millimetres
    // between calibrations; the device's frame sees micrometres.
    for (frame, pred, mc) in [("base", &pred, &mc), ("device", &pred_dev, &mc_dev)] {
        for (k, (p, m)) in pred.iter().zip(mc).enumerate() {
            let ratio = p.position_mm / m;
            eprintln!(
                "{frame} pose {k}: predicted {:.5} mm, Monte-Carlo {m:.5} mm, ratio {ratio:.3}",
                p.position_mm
            );
            assert!(
                (ratio - 1.0).abs() < tol,
                "{frame} pose {k}: {} against {m}",
                p.position_mm
            );
        }
    }
    for k in 0..at.len() {
        assert!(with_noise[k].position_mm > pred[k].position_mm);
        // In the device frame the platform origin is known to its frame's
        // own uncertainty (0.40 mm, the same at every pose); in the base
        // frame the gauge adds millimetres (3.9 to 4.9 mm).
        assert!(pred[k].position_mm > 5.0 * pred_dev[k].position_mm);
    }
}

#[test]
fn predict_reports_its_keys_and_an_unbounded_plan_names_what_it_lacks() {
    use crate::common::run::{hexcal, stderr, tmpdir};
    let d = tmpdir("predict-cli");
    let ok = |args: &[&str]| {
        let o = hexcal(args, &d);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    ok(&["example-robot", "--out", "r.toml"]);
    ok(&[
        "poses", "--robot", "r.toml", "--count", "30", "--seed", "5", "--out", "p.csv",
    ]);
    ok(&[
        "poses", "--robot", "r.toml", "--count", "3", "--seed", "5", "--out", "p3.csv",
    ]);
    let text = ok(&[
        "predict", "--robot", "r.toml", "--method", "m1", "--poses", "p.csv", "--grid", "3",
        "--report", "p.json",
    ]);
    assert!(text.contains("27 evaluation poses"), "{text}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("p.json")).unwrap()).unwrap();
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 27);
    for key in ["pose", "position_mm", "orientation_deg", "position_axes_mm"] {
        assert!(!points[0][key].is_null(), "{key}");
    }
    for key in ["mean", "max", "p95"] {
        assert!(v["summary"]["position_mm"][key].as_f64().unwrap() > 0.0);
        assert!(
            v["with_sensor_noise"]["summary"]["orientation_deg"][key]
                .as_f64()
                .unwrap()
                > 0.0
        );
    }
    // One pose cannot identify M-I's unknowns: no finite number, and the
    // unidentifiable parameters named.
    ok(&[
        "predict", "--robot", "r.toml", "--method", "m1", "--poses", "p3.csv", "--grid", "2",
        "--report", "u.json",
    ]);
    let u: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("u.json")).unwrap()).unwrap();
    assert!(!u["unbounded"].as_array().unwrap().is_empty());
    assert!(u["points"][0]["position_mm"].is_null());
    assert!(u.get("summary").is_none());
    // --counts plans each count: more poses, a smaller predicted error.
    let table = ok(&[
        "predict", "--robot", "r.toml", "--method", "m1", "--counts", "8,30", "--grid", "2",
        "--report", "c.json",
    ]);
    assert!(table.contains("by planned pose count"), "{table}");
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("c.json")).unwrap()).unwrap();
    let mean = |k: usize| {
        c["counts"][k]["summary"]["position_mm"]["mean"]
            .as_f64()
            .unwrap()
    };
    assert_eq!(c["counts"][1]["count"], 30);
    assert!(mean(0) > mean(1), "{} then {}", mean(0), mean(1));
}
