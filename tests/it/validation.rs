//! Validation by forward kinematics and cross-evaluation.

use crate::common;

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

/// Table III on noise-free data: every method recovers the actual a_i,
/// b_i, l_i, so every entry, off the diagonal too, is 100 %. The diagonal
/// is 100 % by construction (a criterion compared with its own minimum);
/// the off-diagonal entries are not: they need the three methods to reach
/// the same parameters in the same frame convention. (Without U-joint
/// defects: M-I's model has none, and with them its own minimum is not 0.)
#[test]
fn cross_evaluation_is_100_percent_everywhere_on_exact_data() {
    let nominal = example_robot();
    let truth = common::actual(&nominal, 81, &["theta*.1", "d*", "beta*"]);
    let data = common::dataset(
        &truth,
        &common::poses(&truth, 16, 82),
        &NoiseModel::none(),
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
    for row in &table {
        assert!(row.cost_own < 1e-12 * row.cost_nominal, "{row:?}");
        for p in &row.percent {
            assert!(
                (p - 100.0).abs() < 1e-6,
                "{:?}: {:?}",
                row.criterion,
                row.percent
            );
        }
    }
}

/// A method's parameters moved off its fit score below 100 % on its own
/// criterion: 0.2 mm on a1.x and b4.y of the M-I result (against errors
/// of about 1 mm on 42 parameters from the nominal robot) lose 0.6 % of the
/// way from the nominal robot; carrying nothing over would give 100 %.
#[test]
fn cross_evaluation_drops_when_parameters_leave_the_fit() {
    let nominal = example_robot();
    let truth = common::actual(&nominal, 81, &["theta*.1"]);
    let data = common::dataset(
        &truth,
        &common::poses(&truth, 16, 82),
        &NoiseModel::paper(),
        83,
    );
    let base = CalibrationOptions::new(Method::M1);
    let fit = calibrate(&nominal, &data, &base).unwrap().robot;
    let mut moved = fit.clone();
    moved.geometry.legs[0].a[0] += 0.2;
    moved.geometry.legs[3].b[1] -= 0.2;
    let runs = vec![(Method::M1, fit, &data), (Method::M1, moved, &data)];
    let table = cross_evaluate(&nominal, &runs, &base).unwrap();
    let own = table[0].percent[0];
    let off = table[0].percent[1];
    assert!((own - 100.0).abs() < 1e-9, "{own}");
    assert!(off < 99.9 && off > 90.0, "moved parameters score {off} %");
}
