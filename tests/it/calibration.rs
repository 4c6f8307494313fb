//! The paper's Table II (ranks), exact recovery from noise-free data, the
//! M-II distance-form stall, and the refusals of bad data.

use crate::common;

use hexcal::calib::gauge::to_gauge;
use hexcal::calib::{calibrate, observe, CalibError, CalibrationOptions, Method};
use hexcal::params::param_index;
use hexcal::robot::{example_robot, Robot};
use hexcal::sim::NoiseModel;

fn opts(method: Method, free: &[&str]) -> CalibrationOptions {
    let mut o = CalibrationOptions::new(method);
    o.free = hexcal::params::ParamSet::parse(free).unwrap();
    o
}

fn rank_of(
    nominal: &Robot,
    method: Method,
    free: &[&str],
    poses: usize,
    seed: u64,
) -> (usize, usize) {
    let truth = common::actual(nominal, seed, &[]);
    let data = common::dataset(
        &truth,
        &common::poses(&truth, poses, seed + 100),
        &NoiseModel::paper(),
        seed,
    );
    // Evaluated at generic (perturbed) parameters, as in docs/model.md section 6.
    let (obs, _) = observe(&truth, &data, &opts(method, free)).unwrap();
    (obs.parameters, obs.rank)
}

#[test]
fn table_ii_ranks_example_robot() {
    let r = example_robot();
    assert_eq!(rank_of(&r, Method::M1, &[], 16, 1), (42, 42));
    assert_eq!(rank_of(&r, Method::M2, &["theta*.1"], 16, 2), (72, 66));
    assert_eq!(rank_of(&r, Method::M3, &["theta*.1"], 16, 3), (84, 78));
    assert_eq!(rank_of(&r, Method::M2, &[], 16, 4), (66, 66));
    assert_eq!(rank_of(&r, Method::M3, &[], 16, 5), (78, 78));
    assert_eq!(
        rank_of(&r, Method::M2Distance, &["theta*.1"], 16, 6),
        (72, 66)
    );
}

#[test]
fn table_ii_ranks_second_geometry() {
    let r = common::other_robot();
    assert_eq!(rank_of(&r, Method::M1, &[], 16, 11), (42, 42));
    assert_eq!(rank_of(&r, Method::M2, &["theta*.1"], 16, 12), (72, 66));
    assert_eq!(rank_of(&r, Method::M3, &["theta*.1"], 16, 13), (84, 78));
}

#[test]
fn minimal_pose_counts_reach_full_rank() {
    let r = example_robot();
    assert_eq!(rank_of(&r, Method::M1, &[], 7, 21), (42, 42));
    assert_eq!(rank_of(&r, Method::M2, &[], 6, 22), (66, 66));
    assert_eq!(rank_of(&r, Method::M3, &[], 5, 23), (78, 78));
}

#[test]
fn dependent_pairs_are_theta1_with_ra_ax() {
    let r = example_robot();
    let truth = common::actual(&r, 31, &[]);
    let data = common::dataset(
        &truth,
        &common::poses(&truth, 16, 32),
        &NoiseModel::paper(),
        33,
    );
    let (obs, labels) = observe(&truth, &data, &opts(Method::M2, &["theta*.1"])).unwrap();
    assert_eq!(obs.dependent.len(), 6);
    for (i, dep) in obs.dependent.iter().enumerate() {
        assert_eq!(labels[dep.coordinate], format!("theta{}.1", i + 1));
        assert_eq!(labels[dep.tied_to[0].0], format!("ra{}.ax", i + 1));
        assert!(
            (dep.tied_to[0].1.abs() - 1.0).abs() < 1e-6,
            "coefficient {}",
            dep.tied_to[0].1
        );
    }
}

fn too_few(method: Method) {
    let r = example_robot();
    let n = method.min_poses() - 1;
    let data = common::dataset(&r, &common::poses(&r, n, 1), &NoiseModel::none(), 1);
    match calibrate(&r, &data, &opts(method, &[])) {
        Err(CalibError::TooFewPoses { have, need, .. }) => assert_eq!((have, need), (n, n + 1)),
        Err(e) => panic!("wrong error {e}"),
        Ok(_) => panic!("accepted {n} poses"),
    }
}

#[test]
fn refuses_fewer_poses_than_the_minimum() {
    too_few(Method::M1);
    too_few(Method::M2);
    too_few(Method::M3);
}

#[test]
fn refuses_data_without_the_needed_columns() {
    let r = example_robot();
    let mut data = common::dataset(&r, &common::poses(&r, 10, 1), &NoiseModel::none(), 1);
    data.encoders = None;
    data.columns.retain(|c| !c.starts_with("phi"));
    let err = calibrate(&r, &data, &opts(Method::M3, &[]))
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("lacks phi1.1,phi1.2") && err.contains("phi6.2"),
        "{err}"
    );
}

/// Noise-free recovery: every identified parameter equals the actual one
/// (expressed in the nominal gauge) to 1e-6 mm / 1e-6 deg.
fn recovers(method: Method, keep_exact: &[&str], nominal: &Robot, seed: u64) {
    let truth = common::actual(nominal, seed, keep_exact);
    let data = common::dataset(
        &truth,
        &common::poses(&truth, 16, seed + 1),
        &NoiseModel::none(),
        seed,
    );
    let mut o = opts(method, &[]);
    o.restarts = 2;
    o.seed = seed;
    let cal = calibrate(nominal, &data, &o).unwrap();
    assert!(cal.lm.termination.converged(), "{:?}", cal.lm.termination);
    let expected = to_gauge(&truth.geometry, &nominal.geometry).to_vector();
    let mut worst = (0.0f64, String::new());
    let mut checked = 0;
    for p in &cal.parameters {
        if !p.identified() {
            continue;
        }
        checked += 1;
        let i = param_index(&p.name).unwrap();
        let want = expected[i] * hexcal::params::param_unit(i).to_file();
        let err = (p.value - want).abs();
        if err > worst.0 {
            worst = (err, p.name.clone());
        }
    }
    assert_eq!(
        checked,
        cal.identified + count_gauge_extra(&cal),
        "all unknowns checked"
    );
    assert!(
        worst.0 < 1e-6,
        "{}: worst error {:e} on {}",
        method.name(),
        worst.0,
        worst.1
    );
    assert!(cal.rms_mm < 1e-9, "rms {}", cal.rms_mm);
    for r in &cal.restarts {
        assert!(r.agrees, "restart disagrees: {r:?}");
    }
}

/// Gauge unknowns move three named parameters each.
fn count_gauge_extra(cal: &hexcal::calib::Calibration) -> usize {
    let gauge_params = cal
        .parameters
        .iter()
        .filter(|p| p.role == hexcal::calib::gauge::ParamRole::Gauge)
        .count();
    let gauge_coords = cal
        .coordinates
        .iter()
        .filter(|c| c.contains(" along ") || c.contains(" in plane "))
        .count();
    gauge_params - gauge_coords
}

#[test]
fn m1_recovers_actual_parameters_from_noise_free_data() {
    // M-I assumes perfect U-joints.
    recovers(Method::M1, &["d*", "beta*"], &example_robot(), 41);
    recovers(Method::M1, &["d*", "beta*"], &common::other_robot(), 42);
}

#[test]
fn m2_recovers_actual_parameters_from_noise_free_data() {
    recovers(Method::M2, &["theta*.1", "gain*"], &example_robot(), 43);
    recovers(Method::M2, &["theta*.1"], &common::other_robot(), 44);
}

#[test]
fn m3_recovers_actual_parameters_from_noise_free_data() {
    recovers(Method::M3, &["theta*.1"], &example_robot(), 45);
    recovers(Method::M3, &["theta*.1"], &common::other_robot(), 46);
}

/// docs/model.md section 4: from the planar nominal, the distance form's
/// Jacobian has three zero columns (b4.z, b5.z, b6.z: rank 63 of 66), so
/// Levenberg-Marquardt never moves them and stalls above zero cost (here
/// 6.8e-4 mm^2 on noise-free data; an independent check saw 1e-6 to 2e-5 mm^2 on its
/// own case), while the Procrustes form reaches the actual parameters.
#[test]
fn m2_distance_stalls_from_planar_nominal_and_procrustes_does_not() {
    let nominal = example_robot();
    let truth = common::actual(&nominal, 51, &["theta*.1"]);
    let data = common::dataset(
        &truth,
        &common::poses(&truth, 16, 52),
        &NoiseModel::none(),
        53,
    );
    let mut o = opts(Method::M2Distance, &[]);
    o.weights = None; // cost in mm^2, as in docs/model.md
    let dist = calibrate(&nominal, &data, &o).unwrap();
    assert_eq!(dist.start_rank, 63);
    let held: Vec<&str> = dist
        .start_dependent
        .iter()
        .map(|d| dist.coordinates[d.coordinate].as_str())
        .collect();
    assert_eq!(held, ["b4.z", "b5.z", "b6.z"]);
    assert!(
        dist.lm.cost > 1e-8,
        "distance form reached cost {:e}",
        dist.lm.cost
    );
    o.method = Method::M2.spec();
    let proc = calibrate(&nominal, &data, &o).unwrap();
    assert_eq!(proc.start_rank, 66);
    assert!(
        proc.lm.cost < 1e-18,
        "Procrustes form cost {:e}",
        proc.lm.cost
    );
}
