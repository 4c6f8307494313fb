//! The residuals a pass of the normal equations records (what the solve
//! stage reads its normalised residuals from) equal, to the bit, those of
//! evaluating every configuration again, for every formulation, a
//! rejected configuration included.

use crate::common;

use hexcal::calib::blocks::Eval;
use hexcal::calib::setup::Setup;
use hexcal::calib::{CalibrationOptions, PoseStatus, Route};
use hexcal::method::{DeviceKind, JointStatus, Method, MethodSpec};
use hexcal::robot::{example_robot, Robot};
use hexcal::sensors::NoiseModel;
use nalgebra::Vector3;

/// Records against evaluation at a point off the start (every unknown
/// moved), with configuration 3 rejected and configuration 5 down-weighted.
fn check(nominal: &Robot, o: &CalibrationOptions, configs: usize, label: &str) {
    let truth = common::actual(nominal, 11, &["d*", "beta*"]);
    let data = common::dataset(
        &truth,
        &common::poses(&truth, configs, 12),
        &NoiseModel::paper(),
        13,
    );
    let setup = Setup::new(nominal, &data, o).unwrap();
    let mut status = vec![PoseStatus::Used; configs];
    status[3] = PoseStatus::Rejected;
    status[5] = PoseStatus::Downweighted(0.25);
    let p = setup
        .problem(setup.all())
        .unwrap()
        .with_status(status)
        .with_residual_records();
    let x: Vec<f64> = (0..p.dim())
        .map(|j| 1e-3 * ((j % 7) as f64 - 3.0))
        .collect();
    let evaluated = p.config_residuals(&x);
    for mode in [Eval::WithJacobian, Eval::Residuals] {
        let n = p.normal(&x, mode).unwrap();
        let recorded = n
            .records
            .expect("the problem records residuals")
            .config_residuals(configs)
            .expect("every configuration recorded once");
        assert_eq!(recorded.len(), configs);
        for (k, (a, b)) in recorded.iter().zip(&evaluated).enumerate() {
            let (a, b) = (a.as_ref().unwrap(), b.as_ref().unwrap());
            assert_eq!(
                a.sum_squares.to_bits(),
                b.sum_squares.to_bits(),
                "{label} {mode:?} configuration {k}: {} vs {}",
                a.sum_squares,
                b.sum_squares
            );
            assert!(a.sum_squares > 0.0, "{label}: a residual off the solution");
            assert_eq!(a.raw.len(), b.raw.len(), "{label} configuration {k}");
            assert!(
                a.raw
                    .iter()
                    .zip(&b.raw)
                    .all(|(u, v)| u.to_bits() == v.to_bits()),
                "{label} {mode:?} configuration {k}: residuals differ"
            );
        }
    }
    // Without the flag, a pass records nothing.
    let plain = setup.problem(setup.all()).unwrap();
    assert!(plain
        .normal(&x, Eval::WithJacobian)
        .unwrap()
        .records
        .is_none());
}

#[test]
fn recorded_residuals_equal_evaluated_ones_for_every_formulation() {
    let nominal = example_robot();
    for method in [Method::M1, Method::M2, Method::M2Distance, Method::M3] {
        for route in [Route::Auto, Route::General] {
            for weighted in [true, false] {
                let mut o = CalibrationOptions::new(method);
                o.route = route;
                if !weighted {
                    o.weights = None;
                }
                let label = format!("{} {route:?} weighted={weighted}", method.name());
                check(&nominal, &o, 40, &label);
            }
        }
    }
    // Three laser-tracker reflectors (points, U-joints free).
    let mut tracker = example_robot();
    tracker.geometry.target.points = vec![
        Vector3::new(150.0, 20.0, 40.0),
        Vector3::new(-90.0, 120.0, 35.0),
        Vector3::new(-60.0, -140.0, 50.0),
    ];
    use JointStatus::*;
    let spec = MethodSpec {
        name: "tracker".into(),
        device: DeviceKind::Points,
        joints: [[Free, Free, Measured]; 6],
        builtin: None,
    };
    check(&tracker, &CalibrationOptions::for_spec(spec), 40, "tracker");
}

/// Over several chunks of configurations (2,048 each), the chunks'
/// records come back in configuration order.
#[test]
fn recorded_residuals_span_chunks_in_order() {
    let nominal = example_robot();
    check(
        &nominal,
        &CalibrationOptions::new(Method::M3),
        4500,
        "M-III, 4,500",
    );
}
