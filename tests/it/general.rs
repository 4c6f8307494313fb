//! The general measured / constrained / free formulation: equal to the
//! paper's closed forms on their tables, position-only devices, encoders on
//! one axis, locked joints, and tables that identify nothing.

use crate::common;

use hexcal::calib::blocks::{ConfigWork, Eval};
use hexcal::calib::forms::general::General;
use hexcal::calib::forms::{Formulation, Weighting};
use hexcal::calib::gauge::to_gauge;
use hexcal::calib::model::CalibModel;
use hexcal::calib::{calibrate, observe, CalibError, Calibration, CalibrationOptions, Route};
use hexcal::method::{DeviceKind, JointStatus, Method, MethodSpec};
use hexcal::params::{param_index, param_unit, ParamSet};
use hexcal::robot::{example_robot, Pose, Robot};
use hexcal::rotation::{angle_between, exp_so3};
use hexcal::sensors::NoiseModel;
use nalgebra::{Matrix6, Vector3, Vector6};

fn general(method: Method) -> CalibrationOptions {
    let mut o = CalibrationOptions::new(method);
    o.route = Route::General;
    o
}

fn free(o: &mut CalibrationOptions, patterns: &[&str]) {
    o.free = ParamSet::parse(patterns).unwrap();
}

/// Largest difference between two calibrations' identified parameters
/// (file units: mm, deg).
fn largest_difference(a: &Calibration, b: &Calibration) -> (f64, String) {
    a.parameters
        .iter()
        .zip(&b.parameters)
        .filter(|(p, _)| p.identified())
        .map(|(p, q)| ((p.value - q.value).abs(), p.name.clone()))
        .fold((0.0, String::new()), |m, x| if x.0 > m.0 { x } else { m })
}

/// Largest error of the identified parameters against the actual robot in
/// the nominal gauge (file units).
fn largest_error(cal: &Calibration, truth: &Robot, nominal: &Robot) -> (f64, String) {
    let expected = to_gauge(&truth.geometry, &nominal.geometry).to_vector();
    cal.parameters
        .iter()
        .filter(|p| p.identified())
        .map(|p| {
            let i = param_index(&p.name).unwrap();
            let want = expected[i] * param_unit(i).to_file();
            ((p.value - want).abs(), p.name.clone())
        })
        .fold((0.0, String::new()), |m, x| if x.0 > m.0 { x } else { m })
}

fn noise_free(truth: &Robot, n: usize, seed: u64) -> hexcal::io::table::Dataset {
    common::dataset(
        truth,
        &common::poses(truth, n, seed),
        &NoiseModel::none(),
        seed,
    )
}

/// On noise-free data the general formulation reaches the same parameters
/// as the closed form of each paper table (and the actual ones).
fn same_as_closed_form(method: Method, keep_exact: &[&str], nominal: &Robot, seed: u64) {
    let truth = common::actual(nominal, seed, keep_exact);
    let data = noise_free(&truth, 16, seed + 1);
    let closed = calibrate(nominal, &data, &CalibrationOptions::new(method)).unwrap();
    let gen = calibrate(nominal, &data, &general(method)).unwrap();
    assert_eq!(gen.route, Route::General);
    assert!(gen.lm.termination.converged(), "{:?}", gen.lm.termination);
    assert_eq!(gen.observability.rank, closed.observability.rank);
    let (d, name) = largest_difference(&gen, &closed);
    assert!(
        d < 1e-9,
        "{}: general and closed form differ by {d:e} on {name}",
        method.name()
    );
    let (e, name) = largest_error(&gen, &truth, nominal);
    assert!(e < 1e-9, "{}: error {e:e} on {name}", method.name());
}

#[test]
fn general_path_equals_the_closed_forms_on_noise_free_data() {
    let r = example_robot();
    same_as_closed_form(Method::M1, &["d*", "beta*"], &r, 301);
    same_as_closed_form(Method::M2, &["theta*.1"], &r, 302);
    same_as_closed_form(Method::M3, &["theta*.1"], &r, 303);
    let o = common::other_robot();
    same_as_closed_form(Method::M1, &["d*", "beta*"], &o, 304);
    same_as_closed_form(Method::M2, &["theta*.1"], &o, 305);
    same_as_closed_form(Method::M3, &["theta*.1"], &o, 306);
}

fn rank(nominal: &Robot, o: &CalibrationOptions, poses: usize, seed: u64) -> (usize, usize) {
    let truth = common::actual(nominal, seed, &[]);
    let data = common::dataset(
        &truth,
        &common::poses(&truth, poses, seed + 1),
        &NoiseModel::paper(),
        seed,
    );
    let (obs, _) = observe(&truth, &data, o).unwrap();
    (obs.parameters, obs.rank)
}

#[test]
fn general_path_gives_table_ii_ranks() {
    for r in [example_robot(), common::other_robot()] {
        assert_eq!(rank(&r, &general(Method::M1), 16, 311), (42, 42));
        let mut m2 = general(Method::M2);
        free(&mut m2, &["theta*.1"]);
        assert_eq!(rank(&r, &m2, 16, 312), (72, 66));
        let mut m3 = general(Method::M3);
        free(&mut m3, &["theta*.1"]);
        assert_eq!(rank(&r, &m3, 16, 313), (84, 78));
    }
}

pub fn table(device: DeviceKind, leg: [JointStatus; 3]) -> MethodSpec {
    MethodSpec {
        name: "test table".into(),
        device,
        joints: [leg; 6],
        builtin: None,
    }
    .recognised()
}

/// The example robot with three laser-tracker reflectors on its platform.
pub fn tracker_robot(points: usize) -> Robot {
    let mut r = example_robot();
    let all = [
        Vector3::new(150.0, 20.0, 40.0),
        Vector3::new(-90.0, 120.0, 35.0),
        Vector3::new(-60.0, -140.0, 50.0),
    ];
    r.geometry.target.points = all[..points].to_vec();
    r
}

#[test]
fn three_reflectors_identify_45_parameters_and_recover_them() {
    use JointStatus::*;
    let nominal = tracker_robot(3);
    let o = CalibrationOptions::for_spec(table(DeviceKind::Points, [Free, Free, Measured]));
    assert_eq!(rank(&nominal, &o, 16, 321), (45, 45));
    let truth = common::actual(&nominal, 322, &["d*", "beta*"]);
    let data = noise_free(&truth, 16, 323);
    let cal = calibrate(&nominal, &data, &o).unwrap();
    assert!(cal.lm.termination.converged(), "{:?}", cal.lm.termination);
    assert!(cal
        .parameters
        .iter()
        .any(|p| p.name == "t3.z" && p.identified()));
    let (e, name) = largest_error(&cal, &truth, &nominal);
    assert!(e < 1e-6, "error {e:e} on {name}");
}

#[test]
fn q2_encoders_only_identify_60_of_66_with_beta_up_to_its_sign() {
    use JointStatus::*;
    let nominal = example_robot();
    let o = CalibrationOptions::for_spec(table(DeviceKind::None, [Free, Measured, Measured]));
    // At generic (perturbed) parameters.
    let truth = common::actual(&nominal, 331, &["theta*.1"]);
    // beta_i enters as beta_i^2: 100 poses make it well conditioned.
    let data = noise_free(&truth, 100, 332);
    let (obs, labels) = observe(&truth, &data, &o).unwrap();
    assert_eq!((obs.parameters, obs.rank), (66, 60));
    let held: Vec<&str> = obs
        .dependent
        .iter()
        .map(|d| labels[d.coordinate].as_str())
        .collect();
    assert_eq!(
        held,
        ["ra1.ax", "ra2.ax", "ra3.ax", "ra4.ax", "ra5.ax", "ra6.ax"]
    );
    assert!(
        obs.dependent.iter().all(|d| d.tied_to.is_empty()),
        "no effect on the readings"
    );
    // From the nominal robot (beta = 0 in the file): the start is moved off
    // beta = 0, so the rank is still 60 (54 at beta = 0).
    let (obs0, _) = observe(&nominal, &data, &o).unwrap();
    assert_eq!(obs0.rank, 60);
    let cal = calibrate(&nominal, &data, &o).unwrap();
    assert!(cal.lm.termination.converged(), "{:?}", cal.lm.termination);
    let expected = to_gauge(&truth.geometry, &nominal.geometry).to_vector();
    let mut worst = (0.0f64, String::new());
    for p in cal.parameters.iter().filter(|p| p.identified()) {
        let i = param_index(&p.name).unwrap();
        let want = expected[i] * param_unit(i).to_file();
        // The readings carry beta_i^2, not beta_i: a 3e-4 deg beta is
        // resolved as its square (to 1e-12 rad^2 here), which is only
        // 2e-6 deg on beta itself. Compare squares in rad^2, scaled to
        // stay comparable with the 1e-6 of the other parameters.
        let (value, want) = if p.kind == hexcal::params::ParamKind::Beta {
            assert_eq!(
                p.flag,
                Some(hexcal::calib::ParamFlag::SignUndetermined),
                "{}",
                p.name
            );
            let sq = |deg: f64| deg.to_radians().powi(2) * 1e6;
            (sq(p.value), sq(want))
        } else {
            (p.value, want)
        };
        if (value - want).abs() > worst.0 {
            worst = ((value - want).abs(), p.name.clone());
        }
    }
    assert!(worst.0 < 1e-6, "error {:e} on {}", worst.0, worst.1);
}

#[test]
fn flipping_the_sign_of_beta_leaves_every_residual_unchanged() {
    use hexcal::calib::blocks::{ConfigWork, Eval};
    use hexcal::calib::forms::{general::General, Formulation, Weighting};
    use hexcal::calib::model::CalibModel;
    use JointStatus::*;
    let spec = table(DeviceKind::None, [Free, Measured, Measured]);
    let truth = common::actual(&example_robot(), 335, &[]);
    let data = common::dataset(
        &truth,
        &common::poses(&truth, 8, 336),
        &NoiseModel::paper(),
        337,
    );
    let mut flipped = truth.clone();
    flipped.geometry.legs[2].beta = -truth.geometry.legs[2].beta;
    let w = || {
        Some(Weighting::new(
            NoiseModel::paper(),
            &truth.geometry.to_vector(),
        ))
    };
    let home = truth.workspace.home();
    let (fa, fb) = (
        General::new(&spec, &data, w(), 0, home).unwrap(),
        General::new(&spec, &data, w(), 0, home).unwrap(),
    );
    let (ma, mb) = (
        CalibModel::new(&truth.geometry.to_vector()),
        CalibModel::new(&flipped.geometry.to_vector()),
    );
    let (mut wa, mut wb) = (ConfigWork::default(), ConfigWork::default());
    for k in 0..fa.configs() {
        fa.eval(&ma, k, &mut wa, Eval::Residuals).unwrap();
        fb.eval(&mb, k, &mut wb, Eval::Residuals).unwrap();
        assert!(wa.sum_squares() > 1.0, "noisy residuals are not zero");
        for (a, b) in wa.r.iter().zip(&wb.r) {
            assert!(
                (a - b).abs() <= 1e-9 * a.abs().max(1.0),
                "config {k}: {a} vs {b}"
            );
        }
    }
}

#[test]
fn a_locked_passive_joint_self_calibrates_and_names_its_tied_group() {
    use JointStatus::*;
    let nominal = example_robot();
    let mut spec = table(DeviceKind::None, [Free, Free, Measured]);
    spec.joints[0][0] = Constrained;
    // Legs 2..6 have free U-joints: like M-I, the model takes them perfect,
    // so the actual robot keeps d, beta exact there (leg 1's are unknowns).
    let truth = common::actual(&nominal, 341, &["theta*", "d[2-6]", "beta[2-6]"]);
    let kin = hexcal::kinematics::Kinematics::new(&truth);
    let ws = truth.workspace.clone();
    let (poses, ids) = hexcal::sim::constrained_poses(
        &kin,
        &ws,
        &[(0, 0)],
        120,
        8,
        &mut hexcal::sim::rng(342),
        |rng| hexcal::sim::random_box_pose(&ws, rng),
    )
    .unwrap();
    let locked: Vec<f64> = poses
        .iter()
        .map(|p| kin.leg_inverse(0, p).unwrap()[0])
        .collect();
    for e in 0..15 {
        let v = &locked[8 * e..8 * e + 8];
        assert!(
            v.iter().all(|x| (x - v[0]).abs() < 1e-11),
            "experiment {e} is locked"
        );
    }
    let mut data = common::dataset(&truth, &poses, &NoiseModel::none(), 343);
    data.experiment = Some(ids);
    data.columns.push("experiment".into());
    let o = CalibrationOptions::for_spec(spec);
    let cal = calibrate(&nominal, &data, &o).unwrap();
    assert!(cal.lm.termination.converged(), "{:?}", cal.lm.termination);
    let held: Vec<&str> = cal
        .start_dependent
        .iter()
        .map(|d| cal.coordinates[d.coordinate].as_str())
        .collect();
    assert!(
        held.contains(&"ra1.ax"),
        "the lock values absorb ra1.ax: {held:?}"
    );
    let (e, name) = largest_error(&cal, &truth, &nominal);
    assert!(e < 1e-6, "error {e:e} on {name}");
    assert!(cal.identified >= 30, "{} identified", cal.identified);
}

#[test]
fn legs_only_identify_nothing_and_are_refused() {
    use JointStatus::*;
    let r = example_robot();
    let data = noise_free(&r, 20, 351);
    let o = CalibrationOptions::for_spec(table(DeviceKind::None, [Free, Free, Measured]));
    match calibrate(&r, &data, &o) {
        Err(CalibError::Data(e)) => {
            let msg = e.to_string();
            assert!(
                msg.contains("identifies nothing") && msg.contains("6 readings per configuration"),
                "{msg}"
            );
        }
        Err(e) => panic!("wrong error: {e}"),
        Ok(_) => panic!("legs only were accepted"),
    }
}

/// Median and extremes of reported over observed standard deviation over
/// `reps` noisy repetitions.
fn monte_carlo(
    o: &CalibrationOptions,
    nominal: &Robot,
    keep: &[&str],
    reps: u64,
) -> (f64, f64, f64) {
    let truth = common::actual(nominal, 361, keep);
    let poses = common::poses(&truth, 16, 362);
    let mut values: Vec<Vec<f64>> = vec![];
    let mut stds: Vec<Vec<f64>> = vec![];
    for rep in 0..reps {
        let noise = o.weights.expect("weighted");
        let data = common::dataset(&truth, &poses, &noise, 2000 + rep);
        let cal = calibrate(nominal, &data, o).unwrap();
        assert!(cal.lm.termination.converged());
        let moved: Vec<_> = cal
            .parameters
            .iter()
            .filter(|p| p.identified() && p.std > 1e-12)
            .collect();
        values.push(moved.iter().map(|p| p.value).collect());
        stds.push(moved.iter().map(|p| p.std).collect());
    }
    let n = reps as f64;
    let mut ratios: Vec<f64> = (0..values[0].len())
        .map(|j| {
            let mean = values.iter().map(|v| v[j]).sum::<f64>() / n;
            let spread =
                (values.iter().map(|v| (v[j] - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            stds.iter().map(|s| s[j]).sum::<f64>() / n / spread
        })
        .collect();
    ratios.sort_by(|a, b| a.total_cmp(b));
    let k = ratios.len();
    (ratios[k / 2], ratios[k / 20], ratios[k - 1 - k / 20])
}

/// Reported standard deviations of the general path match the spread of
/// 100 repetitions: the median ratio within 15 %, and 90 % of the
/// parameters within the sampling error of 100 repetitions (about 7 % per
/// standard deviation, so 25 % at 3.5 sigma).
#[test]
fn general_path_standard_deviations_match_monte_carlo() {
    use JointStatus::*;
    let r = example_robot();
    let cases: Vec<(&str, CalibrationOptions, Robot, &[&str])> = vec![
        ("m1 table", general(Method::M1), r.clone(), &["d*", "beta*"]),
        ("m2 table", general(Method::M2), r.clone(), &["theta*.1"]),
        ("m3 table", general(Method::M3), r.clone(), &["theta*.1"]),
        (
            "three reflectors",
            CalibrationOptions::for_spec(table(DeviceKind::Points, [Free, Free, Measured])),
            tracker_robot(3),
            &["d*", "beta*"],
        ),
    ];
    for (name, o, nominal, keep) in cases {
        let (median, lo, hi) = monte_carlo(&o, &nominal, keep, 100);
        eprintln!("{name}: median reported/observed {median:.3}, 5-95 % from {lo:.3} to {hi:.3}");
        assert!(
            (0.85..=1.15).contains(&median),
            "{name}: median ratio {median}"
        );
        assert!(lo >= 0.75 && hi <= 1.25, "{name}: ratios from {lo} to {hi}");
    }
}

/// The least cost of configuration `k` over its pose by ten Gauss-Newton
/// steps from `pose` (the fit's own stopping rule not used), and the pose
/// reached.
fn least_cost(form: &General, model: &CalibModel, k: usize, pose: &Pose) -> (f64, Pose) {
    let mut x = *pose;
    let mut work = ConfigWork::default();
    let mut least = f64::INFINITY;
    for _ in 0..10 {
        form.rows_at(model, k, &x, &[], &mut work, Eval::Residuals)
            .unwrap();
        least = least.min(work.sum_squares());
        let mut h = Matrix6::<f64>::zeros();
        let mut g = Vector6::<f64>::zeros();
        for (row, r) in work.r.iter().enumerate() {
            let u = Vector6::from_column_slice(&work.jz[row * 6..(row + 1) * 6]);
            h += u * u.transpose();
            g += u * *r;
        }
        let d = -h.cholesky().unwrap().solve(&g);
        x = Pose {
            r: exp_so3(&Vector3::new(d[3], d[4], d[5])) * x.r,
            p: x.p + Vector3::new(d[0], d[1], d[2]),
        };
    }
    (least, x)
}

/// A pose fit stops within 1e-12 of its configuration's least cost over
/// the pose.
/// * Far from the solution (the nominal parameters against a perturbed
///   robot's data: residuals of hundreds of standard deviations, where
///   Gauss-Newton contracts slowest) the cost is 1e6 to 1e7, and the
///   excess is checked on the cost: 5.0e-14 here. With the fit's
///   threshold at 1e-6 instead of 1e-12 it is 6.6e-10, and this fails
///   (checked).
/// * At the solution the cost is a few units, and rounding makes it wander
///   by about 1e-10 under further steps (millimetre coordinates divided by
///   micrometre noise), so the check is on the pose: the fitted pose is
///   the least-squares one to 1e-9 mm and 1e-11 rad (4.9e-13 mm and
///   9.7e-15 rad here).
#[test]
fn pose_fits_stop_within_1e_12_of_the_least_cost() {
    use JointStatus::*;
    let nominal = tracker_robot(3);
    let truth = common::actual(&nominal, 331, &[]);
    let poses = common::poses(&truth, 24, 332);
    let data = common::dataset(&truth, &poses, &NoiseModel::paper(), 333);
    let spec = table(DeviceKind::Points, [Free, Free, Measured]);
    let base = nominal.geometry.to_vector();
    let home = nominal.workspace.home();
    for (far, at) in [(true, base.clone()), (false, truth.geometry.to_vector())] {
        let weights = Weighting::new(NoiseModel::paper(), &base);
        let form = General::new(&spec, &data, Some(weights), 3, home).unwrap();
        let model = CalibModel::new(&at);
        let mut work = ConfigWork::default();
        let (mut excess, mut dp, mut dw, mut least_rms): (f64, f64, f64, f64) =
            (0.0, 0.0, 0.0, f64::MAX);
        for k in 0..form.configs() {
            let (pose, _) = form.fitted(&model, k).unwrap();
            form.rows_at(&model, k, &pose, &[], &mut work, Eval::Residuals)
                .unwrap();
            let cost = work.sum_squares();
            let (least, refined) = least_cost(&form, &model, k, &pose);
            excess = excess.max((cost - least) / least);
            dp = dp.max((refined.p - pose.p).norm());
            dw = dw.max(angle_between(&refined.r, &pose.r));
            least_rms = least_rms.min((cost / work.m() as f64).sqrt());
        }
        if far {
            assert!(least_rms > 30.0, "smallest RMS residual {least_rms}");
            assert!(excess <= 1e-12, "relative excess cost {excess:e}");
        } else {
            assert!(
                dp <= 1e-9 && dw <= 1e-11,
                "pose off by {dp:e} mm, {dw:e} rad"
            );
        }
    }
}
