//! Validation by forward kinematics and cross-evaluation.

mod common;

use hexcal::calib::{calibrate, CalibrationOptions, Method};
use hexcal::crosseval::cross_evaluate;
use hexcal::robot::example_robot;
use hexcal::sim::NoiseModel;
use hexcal::validate::compare;

#[test]
fn noise_free_validation_improves_by_100_percent() {
    let nominal = example_robot();
    let truth = common::actual(&nominal, 71, &["theta*.1"]);
    let data = common::dataset(
        &truth,
        &common::poses(&truth, 16, 72),
        &NoiseModel::none(),
        73,
    );
    let val = common::dataset(
        &truth,
        &common::poses(&truth, 4, 74),
        &NoiseModel::none(),
        75,
    );
    let cal = calibrate(&nominal, &data, &CalibrationOptions::new(Method::M3)).unwrap();
    let c = compare(&nominal, &cal.robot, &val).unwrap();
    assert_eq!(c.poses.len(), 4);
    for ((b, a), (ip, io)) in c.poses.iter().zip(c.improvements()) {
        assert!(
            b.pose.position > 1.0,
            "the nominal robot is millimetres off"
        );
        assert!(
            (ip - 100.0).abs() < 1e-6 && (io - 100.0).abs() < 1e-6,
            "improvement {ip} / {io}"
        );
        assert!(a.leg_residuals.iter().all(|r| r.abs() < 1e-8));
    }
}

#[test]
fn cross_evaluation_diagonal_is_100_percent() {
    let nominal = example_robot();
    let truth = common::actual(&nominal, 81, &["theta*.1"]);
    let data = common::dataset(
        &truth,
        &common::poses(&truth, 16, 82),
        &NoiseModel::paper(),
        83,
    );
    let base = CalibrationOptions::new(Method::M1);
    let runs: Vec<_> = [Method::M1, Method::M2, Method::M3]
        .iter()
        .map(|&m| {
            let mut o = base.clone();
            o.method = m.spec();
            (m, calibrate(&nominal, &data, &o).unwrap().robot, &data)
        })
        .collect();
    let table = cross_evaluate(&nominal, &runs, &base).unwrap();
    for (i, row) in table.iter().enumerate() {
        assert!(
            (row.percent[i] - 100.0).abs() < 1e-6,
            "{:?}: {}",
            row.criterion,
            row.percent[i]
        );
        assert!(row.cost_own < row.cost_nominal);
        assert!(
            row.percent
                .iter()
                .all(|p| p.is_finite() && *p <= 100.0 + 1e-6),
            "{:?}",
            row.percent
        );
    }
}
