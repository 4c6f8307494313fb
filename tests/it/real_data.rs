//! Real-campaign features: outlier rejection and robust losses, sensor
//! gains, priors.

use crate::common;

use hexcal::calib::robust::Loss;
use hexcal::calib::{calibrate, Calibration, CalibrationOptions, Method};
use hexcal::calib::{OutlierPolicy, PoseStatus};
use hexcal::kinematics::Kinematics;
use hexcal::params::{ParamSet, Tolerance};
use hexcal::robot::{example_robot, Pose, Robot};
use hexcal::rotation::exp_so3;
use hexcal::sim::{self, NoiseModel};
use nalgebra::Vector3;

/// 40 poses of M-I data with gross errors at poses 5, 12 (2 mm on leg 3)
/// and 21, 33 (0.5 deg in the measured orientation).
fn corrupted() -> (
    Robot,
    hexcal::io::table::Dataset,
    hexcal::io::table::Dataset,
) {
    let nominal = example_robot();
    let truth = common::actual(&nominal, 91, &["d*", "beta*"]);
    let clean = common::dataset(
        &truth,
        &common::poses(&truth, 40, 92),
        &NoiseModel::paper(),
        93,
    );
    let mut bad = clean.clone();
    for k in [5, 12] {
        bad.legs.as_mut().unwrap()[k][2] += 2.0;
    }
    for k in [21, 33] {
        let d = &mut bad.device.as_mut().unwrap()[k];
        d.r = exp_so3(&(Vector3::new(1.0, 1.0, 0.0).normalize() * 0.5f64.to_radians())) * d.r;
    }
    (nominal, clean, bad)
}

fn set(pattern: &str) -> ParamSet {
    ParamSet::parse([pattern]).unwrap()
}

fn within_std(a: &Calibration, b: &Calibration) -> f64 {
    a.parameters
        .iter()
        .zip(&b.parameters)
        .filter(|(p, _)| p.identified() && p.std > 0.0)
        .map(|(p, q)| (p.value - q.value).abs() / p.std)
        .fold(0.0, f64::max)
}

#[test]
fn reject_removes_exactly_the_gross_errors() {
    let (nominal, clean, bad) = corrupted();
    let o = CalibrationOptions::new(Method::M1);
    let reference = calibrate(&nominal, &clean, &o).unwrap();
    // Without rejection the report's residuals show the four.
    let plain = calibrate(&nominal, &bad, &o).unwrap();
    let mut order: Vec<usize> = (0..40).collect();
    order.sort_by(|&a, &b| {
        plain.poses[b]
            .normalised_residual
            .total_cmp(&plain.poses[a].normalised_residual)
    });
    let mut top: Vec<usize> = order[..4].to_vec();
    top.sort();
    assert_eq!(top, vec![5, 12, 21, 33]);
    let mut r = o.clone();
    r.outliers = OutlierPolicy::Reject(3.0);
    let cal = calibrate(&nominal, &bad, &r).unwrap();
    let rejected: Vec<usize> = cal
        .poses
        .iter()
        .filter(|p| p.status == PoseStatus::Rejected)
        .map(|p| p.index - 1)
        .collect();
    assert_eq!(rejected, vec![5, 12, 21, 33]);
    let dev = within_std(&reference, &cal);
    assert!(dev < 1.0, "largest deviation from the clean fit: {dev} std");
}

#[test]
fn robust_losses_down_weight_the_gross_errors() {
    let (nominal, clean, bad) = corrupted();
    let o = CalibrationOptions::new(Method::M1);
    let reference = calibrate(&nominal, &clean, &o).unwrap();
    let plain = calibrate(&nominal, &bad, &o).unwrap();
    for loss in [Loss::Cauchy(3.0), Loss::Huber(3.0)] {
        let mut r = o.clone();
        r.outliers = OutlierPolicy::Robust(loss);
        let cal = calibrate(&nominal, &bad, &r).unwrap();
        for k in [5, 12, 21, 33] {
            assert!(
                matches!(cal.poses[k].status, PoseStatus::Downweighted(_)),
                "{loss:?} pose {k}"
            );
            assert!(
                cal.poses[k].weight() < 0.1,
                "{loss:?} pose {k} weight {}",
                cal.poses[k].weight()
            );
        }
        let dev = within_std(&reference, &cal);
        match loss {
            // Cauchy's influence vanishes for gross errors.
            Loss::Cauchy(_) => assert!(
                dev < 1.0,
                "{loss:?}: largest deviation from the clean fit: {dev} std"
            ),
            // Huber's stays bounded (c per configuration): closer to the
            // clean fit than ordinary least squares, not as close as Cauchy.
            _ => assert!(
                dev < within_std(&reference, &plain) / 10.0,
                "{loss:?}: {dev} std"
            ),
        }
    }
}

#[test]
fn leg_gains_in_motor_revolutions_are_identified() {
    // Leg sensors counting motor revolutions: about 75 mm per revolution.
    let mut nominal = example_robot();
    for leg in nominal.geometry.legs.iter_mut() {
        leg.gain = 75.0;
    }
    let mut truth = common::actual(&nominal, 95, &["d*", "beta*"]);
    for (i, leg) in truth.geometry.legs.iter_mut().enumerate() {
        leg.gain = 75.0 * (1.0 + 0.002 * (i as f64 - 2.5));
    }
    let data = common::dataset(
        &truth,
        &common::poses(&truth, 20, 96),
        &NoiseModel::none(),
        97,
    );
    assert!(
        data.legs.as_ref().unwrap()[0][0] < 10.0,
        "readings are in revolutions"
    );
    let mut o = CalibrationOptions::new(Method::M1);
    o.free = set("gain*");
    let cal = calibrate(&nominal, &data, &o).unwrap();
    assert_eq!(cal.observability.rank, 48);
    for (i, leg) in truth.geometry.legs.iter().enumerate() {
        let p = cal
            .parameters
            .iter()
            .find(|p| p.name == format!("gain{}", i + 1))
            .unwrap();
        assert!(
            ((p.value - leg.gain) / leg.gain).abs() < 1e-9,
            "gain{}: {} vs {}",
            i + 1,
            p.value,
            leg.gain
        );
    }
}

/// Poses moving only in x, y and about z (the platform stays level at the
/// home height): the heights of the base points are not identifiable.
fn planar_poses(robot: &Robot, n: usize, seed: u64) -> Vec<Pose> {
    let kin = Kinematics::new(robot);
    let mut ws = robot.workspace.clone();
    ws.xyz[2] = [0.0, 0.0];
    ws.angles[1] = [0.0, 0.0];
    ws.angles[2] = [0.0, 0.0];
    sim::random_poses(&kin, &ws, n, &mut sim::rng(seed)).unwrap()
}

#[test]
fn priors_decide_what_planar_data_cannot_identify() {
    let nominal = example_robot();
    let truth = common::actual(&nominal, 98, &["d*", "beta*"]);
    let data = common::dataset(
        &truth,
        &planar_poses(&truth, 30, 99),
        &NoiseModel::paper(),
        100,
    );
    let o = CalibrationOptions::new(Method::M1);
    let plain = calibrate(&nominal, &data, &o).unwrap();
    // Without priors the heights of the base points are not identifiable:
    // held as dependent, or flagged with a standard deviation above 10 mm.
    for q in plain
        .parameters
        .iter()
        .filter(|q| ["a4.z", "a5.z", "a6.z"].contains(&q.name.as_str()))
    {
        assert!(
            q.is_dependent() || (q.is_flagged() && q.std > 10.0),
            "{}: std {} mm",
            q.name,
            q.std
        );
    }
    let mut p = o.clone();
    p.priors = vec![
        (set("a[1-6].*"), Tolerance::Absolute(1.0)),
        (set("b[1-6].*"), Tolerance::Absolute(1.0)),
    ];
    let cal = calibrate(&nominal, &data, &p).unwrap();
    assert_eq!(
        cal.observability.rank, 42,
        "the priors make the problem regular"
    );
    for r in cal
        .priors
        .iter()
        .filter(|r| r.name.starts_with('a') && r.name.ends_with(".z") && r.name != "a1.z")
    {
        assert!(
            r.decided_by_prior,
            "{}: prior share {}",
            r.name, r.prior_share
        );
        assert!(
            r.pull_sigmas.abs() < 3.0,
            "{} pulled {} sigma",
            r.name,
            r.pull_sigmas
        );
    }
    for q in cal
        .parameters
        .iter()
        .filter(|q| q.name.starts_with('a') && q.name.ends_with(".z"))
    {
        assert!(
            (q.value - q.nominal).abs() < 3.0,
            "{} moved {} mm",
            q.name,
            q.value - q.nominal
        );
    }
}

#[test]
fn hard_bounds_are_never_left() {
    let nominal = example_robot();
    let truth = common::actual(&nominal, 101, &["theta*.1"]);
    let data = common::dataset(
        &truth,
        &common::poses(&truth, 16, 102),
        &NoiseModel::paper(),
        103,
    );
    let mut o = CalibrationOptions::new(Method::M2);
    let free = calibrate(&nominal, &data, &o).unwrap();
    let outside = free
        .parameters
        .iter()
        .filter(|p| p.name.starts_with('d') && p.value.abs() > 0.002)
        .count();
    assert!(outside > 0, "without bounds some d_i leave [-0.002, 0.002]");
    o.bounds = vec![(set("d*"), [-0.002, 0.002]), (set("l1"), [-0.3, 0.3])];
    let cal = calibrate(&nominal, &data, &o).unwrap();
    for p in cal
        .parameters
        .iter()
        .filter(|p| p.name.starts_with('d') || p.name == "l1")
    {
        let b = if p.name == "l1" { 0.3 } else { 0.002 };
        assert!(
            p.value.abs() <= b + 1e-15,
            "{} = {} outside its bound {b}",
            p.name,
            p.value
        );
    }
    // A bound on a gauge point that moves along a line not parallel to an
    // axis (second geometry) is refused with the reason.
    let other = common::other_robot();
    let odata = common::dataset(
        &other,
        &common::poses(&other, 16, 104),
        &NoiseModel::paper(),
        105,
    );
    o.bounds = vec![(set("a2.y"), [-1000.0, 1000.0])];
    let err = calibrate(&other, &odata, &o)
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("gauge line or plane"), "{err}");
    // On the example robot a2 moves along y only: a bound on a2.y works.
    o.bounds = vec![(set("a2.y"), [69.0, 69.5])];
    let cal = calibrate(&nominal, &data, &o).unwrap();
    let a2y = cal
        .parameters
        .iter()
        .find(|p| p.name == "a2.y")
        .unwrap()
        .value;
    assert!((69.0..=69.5).contains(&a2y), "a2.y = {a2y}");
}
