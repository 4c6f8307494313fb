//! Predicted pose accuracy against a Monte-Carlo of calibrations: the
//! prediction (noise-model covariance at the robot file's parameters,
//! propagated through FK's derivative) agrees with the RMS pose error that
//! 400 simulated calibrations leave, pose by pose: M-I, M-III and three
//! reflectors, on the example robot and on the tracker cell.

use crate::common;
use hexcal::calib::{calibrate, CalibrationOptions, Method};
use hexcal::design::predict::{
    grid, plan_covariance, predict, Frame, PlanCovariance, PosePrediction, PredictOptions,
};
use hexcal::kinematics::fk::{newton, NewtonOptions};
use hexcal::kinematics::Kinematics;
use hexcal::robot::{Pose, Robot};
use nalgebra::Vector3;

/// Campaigns of the Monte-Carlo.
const RUNS: usize = 400;

/// Per evaluation pose, the RMS over `RUNS` calibrations at `poses` (the
/// noise of `o`'s weights, truth = the robot file) of the platform
/// position error: FK of the calibrated robot from the true leg readings
/// against the pose, in the base frame the gauge fixes and in the device
/// frame.
fn monte_carlo(
    nominal: &Robot,
    o: &CalibrationOptions,
    poses: &[Pose],
    at: &[Pose],
) -> (Vec<f64>, Vec<f64>) {
    let mc = monte_carlo_with_legs(nominal, o, poses, at);
    (mc.base, mc.device)
}

/// Per evaluation pose, RMS errors over the Monte-Carlo's calibrations.
struct MonteCarlo {
    /// Platform position, base frame (mm).
    base: Vec<f64>,
    /// Platform position, device frame (mm).
    device: Vec<f64>,
    /// The measurement target's position in the device frame (mm).
    target: Vec<f64>,
    /// The leg readings (times the gains) the calibrated robot needs at
    /// the pose against the true ones, RMS over the legs: base-frame pose,
    /// then device-frame target pose (mm).
    legs: (Vec<f64>, Vec<f64>),
}

/// The readings robot `k` needs at `x`, times `gains` (mm).
fn lengths(k: &Kinematics, x: &Pose, gains: &Kinematics) -> [f64; 6] {
    let r = k.readings(&k.inverse(x).unwrap()).legs;
    std::array::from_fn(|i| gains.legs[i].gain * r[i])
}

/// [`monte_carlo`] with the leg lengths.
fn monte_carlo_with_legs(
    nominal: &Robot,
    o: &CalibrationOptions,
    poses: &[Pose],
    at: &[Pose],
) -> MonteCarlo {
    let noise = o.weights.expect("weighted");
    let kin = Kinematics::new(nominal);
    let legs: Vec<[f64; 6]> = at
        .iter()
        .map(|x| kin.readings(&kin.inverse(x).unwrap()).legs)
        .collect();
    let n = at.len();
    let (mut base, mut device) = (vec![0.0; n], vec![0.0; n]);
    let (mut lb, mut ld, mut tg) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for run in 0..RUNS {
        let data = common::dataset(nominal, poses, &noise, 9000 + run as u64);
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
            let truth_legs = lengths(&kin, x, &kin);
            let target = kin.a0.inverse().compose(x).compose(&kin.b0);
            tg[k] += (kc.a0.inverse().compose(&fk).compose(&kc.b0).p - target.p).norm_squared();
            let xd = kc.a0.compose(&target).compose(&kc.b0.inverse());
            for (sum, y) in [(&mut lb[k], *x), (&mut ld[k], xd)] {
                let l = lengths(&kc, &y, &kin);
                *sum += (0..6).map(|i| (l[i] - truth_legs[i]).powi(2)).sum::<f64>() / 6.0;
            }
        }
    }
    let rms = |v: Vec<f64>| v.iter().map(|s| (s / RUNS as f64).sqrt()).collect();
    MonteCarlo {
        base: rms(base),
        device: rms(device),
        target: rms(tg),
        legs: (rms(lb), rms(ld)),
    }
}

/// The predicted position error at the 8 grid poses (base frame, then
/// device frame), checked against `RUNS` calibrations: the sampling
/// standard deviation of an RMS over 400 runs is at most 1/sqrt(2 * 400)
/// = 3.5 % of it (one axis dominating), and the prediction must agree
/// within 3.5 of those at every pose. Returns the two predictions.
fn predicted_matches_monte_carlo(
    what: &str,
    nominal: &Robot,
    o: &CalibrationOptions,
    poses: &[Pose],
) -> (Vec<PosePrediction>, Vec<PosePrediction>) {
    let PlanCovariance::Bounded(cov) = plan_covariance(nominal, o, poses).unwrap() else {
        panic!("{what}: the plan identifies its unknowns");
    };
    let at = grid(nominal, 2);
    let opts = PredictOptions {
        frame: Frame::Base,
        tool: Vector3::zeros(),
        leg_sigma: 0.004,
    };
    let p = predict(nominal, &cov, &at, &opts).unwrap();
    assert!(p.unreachable.is_empty(), "{what}: {:?}", p.unreachable);
    let device = PredictOptions {
        frame: Frame::Device,
        ..opts
    };
    let pred_dev = predict(nominal, &cov, &at, &device).unwrap().calibration;
    let target = PredictOptions {
        frame: Frame::Target,
        ..opts
    };
    let pred_target = predict(nominal, &cov, &at, &target).unwrap().calibration;
    let mc = monte_carlo_with_legs(nominal, o, poses, &at);
    let tol = 3.5 / (2.0 * RUNS as f64).sqrt();
    for (frame, pred, mc, legs) in [
        ("base", &p.calibration, &mc.base, &mc.legs.0),
        ("device", &pred_dev, &mc.device, &mc.legs.1),
        ("target", &pred_target, &mc.target, &mc.legs.1),
    ] {
        for (k, p) in pred.iter().enumerate() {
            let (m, l) = (mc[k], legs[k]);
            let (ratio, leg_ratio) = (p.position_mm / m, p.leg_rms_mm / l);
            eprintln!(
                "{what}, {frame} pose {k}: predicted {:.5} mm, Monte-Carlo {m:.5} mm, ratio {ratio:.3}; legs {:.5} against {l:.5} mm, ratio {leg_ratio:.3}",
                p.position_mm, p.leg_rms_mm
            );
            assert!(
                (ratio - 1.0).abs() < tol,
                "{what}, {frame} pose {k}: {} against {m}",
                p.position_mm
            );
            // Six legs, each with its own error: at least as many degrees
            // of freedom as one dominating axis.
            assert!(
                (leg_ratio - 1.0).abs() < tol,
                "{what}, {frame} pose {k}: legs {} against {l}",
                p.leg_rms_mm
            );
        }
    }
    for (a, b) in p.calibration.iter().zip(&p.with_sensor_noise) {
        assert!(
            b.position_mm > a.position_mm,
            "{what}: the legs' noise adds"
        );
    }
    (p.calibration, pred_dev)
}

/// A second robot: the tracker cell of examples/tracker (base joints on a
/// 155 mm radius, platform on 95 mm, home 520 mm), with the example
/// robot's target frames and three reflectors.
fn tracker_cell() -> Robot {
    let mut d = hexcal::generate::example_design();
    d.name = "tracker cell".into();
    d.base_radius = 155.0;
    d.platform_radius = 95.0;
    d.home_height = 520.0;
    d.stroke = [430.0, 690.0];
    d.xyz = [[-15.0, 15.0], [-15.0, 15.0], [-20.0, 20.0]];
    d.rotations = [[-8.0, 8.0]; 3];
    d.target.points = vec![
        Vector3::new(80.0, 0.0, 30.0),
        Vector3::new(-40.0, 69.3, 25.0),
        Vector3::new(-40.0, -69.3, 40.0),
    ];
    hexcal::generate::robot(&d).unwrap()
}

/// The three-reflector method of examples/tracker (legs measured, U-joint
/// angles free).
fn three_reflectors() -> CalibrationOptions {
    use hexcal::method::{DeviceKind, JointStatus::*};
    CalibrationOptions::for_spec(crate::general::table(
        DeviceKind::Points,
        [Free, Free, Measured],
    ))
}

#[test]
fn m1_predicted_position_error_matches_400_calibrations() {
    let nominal = hexcal::robot::example_robot();
    let o = CalibrationOptions::new(Method::M1);
    let poses = common::poses(&nominal, 30, 5);
    let (pred, pred_dev) = predicted_matches_monte_carlo("m1", &nominal, &o, &poses);
    for k in 0..pred.len() {
        // In the device frame the platform origin is known to its frame's
        // own uncertainty (0.40 mm, the same at every pose); in the base
        // frame the gauge adds millimetres (3.9 to 4.9 mm).
        assert!(pred[k].position_mm > 5.0 * pred_dev[k].position_mm);
    }
}

#[test]
fn m3_predicted_position_error_matches_400_calibrations() {
    let nominal = hexcal::robot::example_robot();
    let poses = common::poses(&nominal, 30, 5);
    predicted_matches_monte_carlo("m3", &nominal, &CalibrationOptions::new(Method::M3), &poses);
}

#[test]
fn three_reflector_predicted_position_error_matches_400_calibrations() {
    let mut nominal = hexcal::robot::example_robot();
    nominal.geometry.target.points = tracker_cell().geometry.target.points;
    let poses = common::poses(&nominal, 30, 5);
    predicted_matches_monte_carlo("three reflectors", &nominal, &three_reflectors(), &poses);
}

#[test]
fn predictions_on_the_tracker_cell_match_400_calibrations_per_method() {
    let nominal = tracker_cell();
    let poses = common::poses(&nominal, 30, 6);
    for (what, o) in [
        ("tracker cell, m1", CalibrationOptions::new(Method::M1)),
        ("tracker cell, m3", CalibrationOptions::new(Method::M3)),
        ("tracker cell, three reflectors", three_reflectors()),
    ] {
        predicted_matches_monte_carlo(what, &nominal, &o, &poses);
    }
}

#[test]
fn predict_reports_its_keys_and_an_unbounded_plan_names_what_it_lacks() {
    use crate::common::run::{stderr, tmpdir};
    let d = tmpdir("predict-cli");
    let ok = |args: &[&str]| crate::common::run::ok(args, &d);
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
    // The HTML: three slices of 15 x 15 cells through home, one colour
    // scale, whose two ends (the smallest and the largest cell) appear
    // once beyond the three legends each.
    ok(&[
        "predict", "--robot", "r.toml", "--method", "m1", "--poses", "p.csv", "--html", "p.html",
    ]);
    let page = std::fs::read_to_string(d.join("p.html")).unwrap();
    assert_eq!(page.matches("class=\"plot\"").count(), 3);
    for slice in ["x-y slice", "x-z slice", "y-z slice"] {
        assert!(page.contains(slice), "{slice}");
    }
    assert!(page.matches("<rect").count() >= 3 * 225);
    assert!(page.matches("#D73027").count() >= 4 && page.matches("#3182BD").count() >= 4);
    assert!(page.contains("planned pose"));
    // An --at pose out of reach is named (1-based) and left out.
    std::fs::write(
        d.join("at.csv"),
        "x,y,z,rz,ry,rx\n0,0,600,0,0,0\n0,0,5000,0,0,0\n10,0,610,0,0,0\n",
    )
    .unwrap();
    let o = crate::common::run::hexcal(
        &[
            "predict", "--robot", "r.toml", "--method", "m1", "--poses", "p.csv", "--at", "at.csv",
            "--report", "at.json",
        ],
        &d,
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 evaluation poses not reachable, skipped: [2]"),
        "{}",
        stderr(&o)
    );
    let at: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("at.json")).unwrap()).unwrap();
    assert_eq!(at["unreachable"], serde_json::json!([2]));
    assert_eq!(at["points"].as_array().unwrap().len(), 2);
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

/// The mean over `at` of `position_mm^2 + (rho * orientation_rad)^2`
/// predicted for a plan (the `i` criterion, mm^2), and the mean and
/// maximum position error (mm).
fn criterion_of(robot: &Robot, o: &CalibrationOptions, poses: &[Pose], at: &[Pose]) -> [f64; 3] {
    let PlanCovariance::Bounded(cov) = plan_covariance(robot, o, poses).unwrap() else {
        panic!("the plan identifies its unknowns");
    };
    let opts = PredictOptions {
        frame: Frame::Base,
        tool: Vector3::zeros(),
        leg_sigma: 0.0,
    };
    let p = predict(robot, &cov, at, &opts).unwrap().calibration;
    let rho = hexcal::design::criteria::platform_radius(robot);
    let n = p.len() as f64;
    let i = p
        .iter()
        .map(|x| x.position_mm.powi(2) + (rho * x.orientation_deg.to_radians()).powi(2))
        .sum::<f64>()
        / n;
    let mean = p.iter().map(|x| x.position_mm).sum::<f64>() / n;
    let max = p.iter().map(|x| x.position_mm).fold(0.0, f64::max);
    [i, mean, max]
}

#[test]
fn criterion_i_plans_lower_the_predicted_and_monte_carlo_error_of_d() {
    use hexcal::design::criteria::Criterion;
    use hexcal::design::{plan, PlanOptions};
    let robot = hexcal::robot::example_robot();
    let o = CalibrationOptions::new(Method::M1);
    let at = grid(&robot, 3);
    let plan_by = |c: Criterion| {
        let mut p = PlanOptions::new(o.clone(), 30);
        p.criterion = c;
        p.at = at.clone();
        plan(&robot, &p, &mut |_| {}).unwrap()
    };
    let (d, i, g) = (
        plan_by(Criterion::D),
        plan_by(Criterion::I),
        plan_by(Criterion::G),
    );
    let [di, dmean, dmax] = criterion_of(&robot, &o, &d.poses, &at);
    let [ii, imean, _] = criterion_of(&robot, &o, &i.poses, &at);
    let [_, _, gmax] = criterion_of(&robot, &o, &g.poses, &at);
    // The planner's criterion (candidate blocks at the file's parameters)
    // is the one the calibration's covariance predicts.
    let t = i.test_poses.as_ref().unwrap();
    assert!(
        (t.value / ii - 1.0).abs() < 1e-3,
        "{} against {ii}",
        t.value
    );
    assert!(
        (t.start / di - 1.0).abs() < 1e-3,
        "{} against {di}",
        t.start
    );
    assert!(g.test_poses.as_ref().unwrap().criterion == Criterion::G);
    // Measured: mean 1.43 -> 0.97 mm (grid of 5, examples/plan_criteria).
    assert!(imean < 0.8 * dmean, "i {imean} against d {dmean}");
    assert!(gmax < 0.8 * dmax, "g {gmax} against d {dmax}");
    // And the calibrations agree: the Monte-Carlo means over the grid,
    // each within 3.5 % sampling error.
    let mc = |poses: &[Pose]| {
        let (base, _) = monte_carlo(&robot, &o, poses, &at);
        base.iter().sum::<f64>() / base.len() as f64
    };
    let (mc_d, mc_i) = (mc(&d.poses), mc(&i.poses));
    eprintln!("predicted d {dmean:.4} i {imean:.4}; Monte-Carlo d {mc_d:.4} i {mc_i:.4} mm");
    assert!(mc_i < 0.8 * mc_d, "Monte-Carlo i {mc_i} against d {mc_d}");
}

#[test]
fn plan_criterion_flags() {
    use crate::common::run::{hexcal, stderr, tmpdir};
    let d = tmpdir("plan-criterion");
    let run = |args: &[&str]| hexcal(args, &d);
    assert_eq!(
        run(&["example-robot", "--out", "r.toml"]).status.code(),
        Some(0)
    );
    let o = run(&[
        "plan",
        "--robot",
        "r.toml",
        "--method",
        "m1",
        "--count",
        "20",
        "--criterion",
        "i",
        "--grid",
        "3",
        "--candidates",
        "2000",
        "--out",
        "p.csv",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("--criterion i: the mean over 27 evaluation poses"),
        "{err}"
    );
    let head = std::fs::read_to_string(d.join("p.csv")).unwrap();
    assert!(
        head.starts_with(
            "# hexcal plan --method m1 --count 20 --candidates 2000 --seed 1 --criterion i:"
        ),
        "{head}"
    );
    // --at belongs to i and g.
    let o = run(&[
        "plan", "--robot", "r.toml", "--method", "m1", "--count", "20", "--at", "p.csv", "--out",
        "q.csv",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--at: the evaluation poses are those of --criterion i or g"));
}

#[test]
fn calibration_report_predicts_its_accuracy_and_where_home_lands() {
    use crate::common::run::tmpdir;
    let d = tmpdir("predict-calibration");
    let ok = |args: &[&str]| crate::common::run::ok(args, &d);
    let json = |f: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join(f)).unwrap()).unwrap()
    };
    ok(&["example-robot", "--out", "n.toml"]);
    ok(&[
        "perturb", "--robot", "n.toml", "--seed", "1", "--keep", "d*", "beta*", "--out", "a.toml",
    ]);
    ok(&[
        "poses", "--robot", "a.toml", "--count", "30", "--seed", "2", "--out", "p.csv",
    ]);
    for (truth, data, noise) in [("a.toml", "da.csv", "paper"), ("n.toml", "dn.csv", "none")] {
        ok(&[
            "simulate", "--robot", truth, "--poses", "p.csv", "--method", "m1", "--noise", noise,
            "--seed", "3", "--out", data,
        ]);
    }
    let text = ok(&[
        "calibrate",
        "--robot",
        "n.toml",
        "--data",
        "da.csv",
        "--method",
        "m1",
        "--out",
        "c.toml",
        "--report",
        "c.json",
        "--html",
        "c.html",
    ]);
    assert!(
        text.contains("predicted accuracy (covariance s^2"),
        "{text}"
    );
    let r = json("c.json");
    let acc = &r["predicted_accuracy"];
    assert_eq!(acc["evaluation_poses"], 125);
    assert_eq!(acc["frames"][0]["frame"], "base");
    assert_eq!(acc["frames"][1]["frame"], "device");
    assert_eq!(acc["frames"][2]["frame"], "target");
    // The same figure as `predict --calibration` on the report's covariance
    // (read back from the JSON text).
    ok(&[
        "predict",
        "--robot",
        "c.toml",
        "--calibration",
        "c.json",
        "--report",
        "pc.json",
    ]);
    let mean = acc["frames"][0]["position_mm"]["mean"].as_f64().unwrap();
    let again = json("pc.json")["summary"]["position_mm"]["mean"]
        .as_f64()
        .unwrap();
    assert!((mean / again - 1.0).abs() < 1e-9, "{mean} against {again}");
    let home = &acc["home"];
    home_is_fk_of_the_file_home_legs(&d, home);
    // The perturbed robot's home lands millimetres away; the calibration
    // of exact data from the file itself lands on the file's home.
    assert!(home["distance_mm"].as_f64().unwrap() > 0.5, "{home}");
    let html = std::fs::read_to_string(d.join("c.html")).unwrap();
    assert!(html.contains("Predicted accuracy") && html.contains("Home: from the start file"));
    ok(&[
        "calibrate",
        "--robot",
        "n.toml",
        "--data",
        "dn.csv",
        "--method",
        "m1",
        "--out",
        "cn.toml",
        "--report",
        "cn.json",
    ]);
    let exact = json("cn.json");
    let dist = exact["predicted_accuracy"]["home"]["distance_mm"]
        .as_f64()
        .unwrap();
    assert!(dist < 1e-6, "{dist}");
}

/// The report's home: its legs are the nominal file's IK at its home, and
/// `fk` of the calibrated robot (`c.toml` in `d`) from them is the
/// reported pose.
fn home_is_fk_of_the_file_home_legs(d: &std::path::Path, home: &serde_json::Value) {
    let ok = |args: &[&str]| crate::common::run::ok(args, d);
    // Home: the legs are the nominal file's IK at its home, and `fk` of the
    // calibrated robot from them is the reported pose.
    let legs: Vec<f64> = (0..6).map(|i| home["legs"][i].as_f64().unwrap()).collect();
    let kin = Kinematics::new(&hexcal::robot::example_robot());
    let want = kin
        .readings(
            &kin.inverse(&hexcal::robot::example_robot().workspace.home())
                .unwrap(),
        )
        .legs;
    for i in 0..6 {
        assert!(
            (legs[i] - want[i]).abs() < 1e-9,
            "leg {i}: {} against {}",
            legs[i],
            want[i]
        );
    }
    let row: Vec<String> = legs.iter().map(|l| format!("{l:.12}")).collect();
    std::fs::write(
        d.join("home.csv"),
        format!("L1,L2,L3,L4,L5,L6\n{}\n", row.join(",")),
    )
    .unwrap();
    ok(&[
        "fk", "--robot", "c.toml", "--data", "home.csv", "--out", "fk.csv",
    ]);
    let fk = std::fs::read_to_string(d.join("fk.csv")).unwrap();
    let last: Vec<f64> = fk
        .lines()
        .last()
        .unwrap()
        .split(',')
        .filter_map(|v| v.trim().parse().ok())
        .collect();
    let pose: Vec<f64> = (0..6)
        .map(|i| home["calibrated_pose"][i].as_f64().unwrap())
        .collect();
    for k in 0..3 {
        assert!(
            (last[k] - pose[k]).abs() < 1e-6,
            "axis {k}: fk {} against {}",
            last[k],
            pose[k]
        );
    }
}
