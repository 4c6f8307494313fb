//! Analytic Jacobians equal central finite differences (relative 1e-6,
//! column by column) at random parameters, weighted and not: the parameter
//! pieces of every closed form, and of the general formulation for several
//! tables; for the formulations with the pose as a latent (M-II and the
//! general one), at a fixed pose, with the pose derivatives too, and the
//! reduced gradient against differences of the cost with the pose
//! eliminated.

use crate::common;

use hexcal::calib::blocks::{ConfigWork, Eval};
use hexcal::calib::forms::general::General;
use hexcal::calib::forms::m2::M2;
use hexcal::calib::forms::{Formulation, Weighting};
use hexcal::calib::model::CalibModel;
use hexcal::calib::setup::formulation;
use hexcal::calib::Route;
use hexcal::io::table::Dataset;
use hexcal::method::{DeviceKind, JointStatus, Method, MethodSpec};
use hexcal::params::{param_name, param_unit, Unit, N_PARAMS};
use hexcal::robot::{example_robot, Pose, Robot};
use hexcal::rotation::exp_so3;
use hexcal::sensors::NoiseModel;
use nalgebra::Vector3;

/// Generic parameters: everything perturbed, with U-joint defects large
/// enough (d ~ 2 mm, beta ~ 0.5 deg) that every column, including the
/// leg-frame angles in M-I, is well above finite-difference rounding.
fn truth(nominal: &Robot) -> Robot {
    let mut amp = hexcal::sim::amplitudes(&nominal.geometry);
    for i in 0..6 {
        amp[i * 15 + 13] = 0.5f64.to_radians();
        amp[i * 15 + 14] = 2.0;
    }
    let mut t = nominal.clone();
    let keep = vec![false; amp.len()];
    t.geometry = hexcal::sim::perturb(&nominal.geometry, &amp, &keep, &mut hexcal::sim::rng(21));
    t
}

fn step(p: usize) -> f64 {
    match param_unit(p) {
        Unit::Deg => 1e-5,
        Unit::Mm => 1e-3,
        Unit::One => 1e-7,
    }
}

/// Compare the pieces of configuration `k` with central differences of
/// `eval(params)` (whitened residuals).
fn compare_pieces(
    label: &str,
    at: &[f64],
    work: &ConfigWork,
    mut eval: impl FnMut(&[f64]) -> Vec<f64>,
) {
    let mut largest = [0.0f64; 3];
    let mut cols = Vec::new();
    for g in &work.groups {
        for p in g.pieces.clone() {
            let piece = work.pieces[p];
            let len = piece.block.len();
            for c in 0..len {
                let i = piece.block.offset() + c;
                let col: Vec<f64> = (0..g.rows)
                    .map(|r| work.jac[piece.at + r * len + c])
                    .collect();
                let n = col.iter().map(|x| x * x).sum::<f64>().sqrt();
                largest[param_unit(i) as usize] = largest[param_unit(i) as usize].max(n);
                cols.push((g.start, g.rows, i, col));
            }
        }
    }
    // The whitening scale of each row (whitened over unweighted residual).
    let scale: Vec<f64> = work
        .r
        .iter()
        .zip(&work.raw)
        .map(|(r, raw)| if *raw != 0.0 { (r / raw).abs() } else { 1.0 })
        .collect();
    for (start, rows, i, an) in cols {
        let h = step(i);
        // Central differences cannot resolve less than the rounding of the
        // quantities subtracted (leg lengths and positions up to 1000 mm,
        // whitened like the residual): 1000 * scale * 1e-15 / h.
        let floor = (start..start + rows)
            .map(|r| 1e3 * scale[r] * 1e-15 / h)
            .fold(0.0, f64::max);
        let (mut vp, mut vm) = (at.to_vec(), at.to_vec());
        vp[i] += h;
        vm[i] -= h;
        let (rp, rm) = (eval(&vp), eval(&vm));
        let fd: Vec<f64> = (0..rows)
            .map(|r| (rp[start + r] - rm[start + r]) / (2.0 * h))
            .collect();
        let norm = fd.iter().map(|x| x * x).sum::<f64>().sqrt();
        let err = fd
            .iter()
            .zip(&an)
            .map(|(f, a)| (f - a).powi(2))
            .sum::<f64>()
            .sqrt();
        // Relative 1e-6 of the column, or 1e-9 of the block's largest
        // column of the same unit for columns that are nearly or exactly
        // zero (beta_i, ra_i.ax in M-I), where central differences only
        // see rounding.
        let big = largest[param_unit(i) as usize];
        assert!(
            err <= 1e-6 * norm.max(1e-3 * big) + floor,
            "{label}: column {} (rows {start}..+{rows}, largest {big:e}): |analytic - fd| = {err:e}, |fd| = {norm:e}",
            param_name(i)
        );
    }
}

fn data_and_point(nominal: &Robot) -> (Robot, Dataset, Vec<f64>) {
    let t = truth(nominal);
    let data = common::dataset(&t, &common::poses(&t, 4, 5), &NoiseModel::paper(), 9);
    // Evaluate away from the truth so residuals are not zero.
    let at = common::actual(&t, 22, &[]).geometry.to_vector();
    (t, data, at)
}

fn check_closed(method: Method, weighted: bool) {
    let nominal = example_robot();
    let (_, data, at) = data_and_point(&nominal);
    let base = nominal.geometry.to_vector();
    let w = || weighted.then(|| Weighting::new(NoiseModel::paper(), &base));
    let space = nominal.geometry.space();
    let home = nominal.workspace.home();
    let (form, _) = formulation(&method.spec(), Route::Auto, &data, w(), &space, home).unwrap();
    let mut work = ConfigWork::default();
    for k in 0..form.configs() {
        form.eval(&CalibModel::new(&at), k, &mut work, Eval::WithJacobian)
            .unwrap();
        let mut scratch = ConfigWork::default();
        compare_pieces(
            &format!("{} weighted={weighted} config {k}", method.name()),
            &at,
            &work,
            |v| {
                form.eval(&CalibModel::new(v), k, &mut scratch, Eval::Residuals)
                    .unwrap();
                scratch.r.clone()
            },
        );
    }
}

#[test]
fn m1_jacobian_matches_finite_differences() {
    check_closed(Method::M1, false);
    check_closed(Method::M1, true);
}

#[test]
fn m2_distance_jacobian_matches_finite_differences() {
    check_closed(Method::M2Distance, false);
    check_closed(Method::M2Distance, true);
}

#[test]
fn m3_jacobian_matches_finite_differences() {
    check_closed(Method::M3, false);
    check_closed(Method::M3, true);
}

fn table(device: DeviceKind, leg: [JointStatus; 3]) -> MethodSpec {
    MethodSpec {
        name: "test table".into(),
        device,
        joints: [leg; 6],
        builtin: None,
    }
}

/// The general formulation's pieces at a fixed pose, and its pose
/// derivatives, against central differences.
fn check_general(spec: &MethodSpec, nominal: &Robot, weighted: bool) {
    let (_, data, at) = data_and_point(nominal);
    let base = nominal.geometry.to_vector();
    let w = weighted.then(|| Weighting::new(NoiseModel::paper(), &base));
    let pts = nominal.geometry.target.points.len();
    let form = General::new(spec, &data, w, pts, nominal.workspace.home()).unwrap();
    let model = CalibModel::new(&at);
    let mut work = ConfigWork::default();
    for k in 0..form.configs() {
        let (pose, locks) = form.fitted(&model, k).unwrap();
        form.rows_at(&model, k, &pose, &locks, &mut work, Eval::WithJacobian)
            .unwrap();
        let label = format!(
            "{:?} {:?} weighted={weighted} config {k}",
            spec.device, spec.joints[0]
        );
        let mut scratch = ConfigWork::default();
        compare_pieces(&label, &at, &work, |v| {
            form.rows_at(
                &CalibModel::new(v),
                k,
                &pose,
                &locks,
                &mut scratch,
                Eval::Residuals,
            )
            .unwrap();
            scratch.r.clone()
        });
        compare_pose_derivatives(&label, &work, &pose, |x| {
            form.rows_at(&model, k, x, &locks, &mut scratch, Eval::Residuals)
                .unwrap();
            scratch.r.clone()
        });
    }
}

/// The latent derivatives `work.jz` (pose `(p + dp, exp(dw) R)`) against
/// central differences of `eval(pose)`.
fn compare_pose_derivatives(
    label: &str,
    work: &ConfigWork,
    pose: &Pose,
    mut eval: impl FnMut(&Pose) -> Vec<f64>,
) {
    for z in 0..6 {
        // Steps well above the rounding of the residuals: 600 mm
        // predictions, and device orientations whitened by 5e-5 rad
        // (their rounding, 1e-16 rad, becomes 2e-12, which a 1e-6 rad
        // step would turn into a 1e-6 error on a derivative of about 2).
        // The truncation error of a 1e-5 rad step is about 1e-10.
        let h = if z < 3 { 1e-4 } else { 1e-5 };
        let moved = |s: f64| {
            let mut d = Vector3::zeros();
            d[z % 3] = s * h;
            if z < 3 {
                Pose {
                    r: pose.r,
                    p: pose.p + d,
                }
            } else {
                Pose {
                    r: exp_so3(&d) * pose.r,
                    p: pose.p,
                }
            }
        };
        let (rp, rm) = (eval(&moved(1.0)), eval(&moved(-1.0)));
        for row in 0..work.m() {
            let fd = (rp[row] - rm[row]) / (2.0 * h);
            let an = work.jz[row * 6 + z];
            assert!(
                (fd - an).abs() <= 1e-6 * fd.abs().max(an.abs()).max(1e-3),
                "{label}: row {row} pose coordinate {z}: {an} vs {fd}"
            );
        }
    }
}

/// M-II's pieces at its fitted pose (held), and its pose derivatives.
fn check_m2_rows(weighted: bool) {
    let nominal = example_robot();
    let (_, data, at) = data_and_point(&nominal);
    let base = nominal.geometry.to_vector();
    let w = weighted.then(|| Weighting::new(NoiseModel::paper(), &base));
    let form = M2::new(
        data.legs.as_deref().unwrap(),
        data.encoders.as_deref().unwrap(),
        w,
    );
    let model = CalibModel::new(&at);
    let mut work = ConfigWork::default();
    let mut scratch = ConfigWork::default();
    for k in 0..form.configs() {
        let pose = form.fitted(&model, k).unwrap();
        form.rows_at(&model, k, &pose, &mut work, Eval::WithJacobian)
            .unwrap();
        let label = format!("m2 weighted={weighted} config {k}");
        compare_pieces(&label, &at, &work, |v| {
            form.rows_at(&CalibModel::new(v), k, &pose, &mut scratch, Eval::Residuals)
                .unwrap();
            scratch.r.clone()
        });
        compare_pose_derivatives(&label, &work, &pose, |x| {
            form.rows_at(&model, k, x, &mut scratch, Eval::Residuals)
                .unwrap();
            scratch.r.clone()
        });
    }
}

/// The reduced gradient `J^T M r` of a method (its latent eliminated at
/// the fitted pose) equals half the central difference of the cost with
/// the pose fitted again at every point: within 1e-6 of the largest
/// component, at the nominal parameters against a perturbed robot's data.
fn check_reduced_gradient(method: Method, route: Route, weighted: bool) {
    use hexcal::calib::setup::Setup;
    use hexcal::calib::CalibrationOptions;
    let nominal = example_robot();
    let t = truth(&nominal);
    let data = common::dataset(&t, &common::poses(&t, 12, 5), &NoiseModel::paper(), 9);
    let mut o = CalibrationOptions::new(method);
    o.route = route;
    if !weighted {
        o.weights = None;
    }
    let setup = Setup::new(&nominal, &data, &o).unwrap();
    let p = setup.problem(setup.all()).unwrap();
    let x = vec![0.0; p.dim()];
    let n = p.normal(&x, Eval::WithJacobian).unwrap();
    let cost = |v: &[f64]| p.normal(v, Eval::Residuals).unwrap().cost;
    let largest = n.jtr.amax();
    assert!(largest > 0.0);
    for j in 0..p.dim() {
        let h = 1e-4;
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[j] += h;
        xm[j] -= h;
        let fd = (cost(&xp) - cost(&xm)) / (4.0 * h);
        assert!(
            (fd - n.jtr[j]).abs() <= 1e-6 * largest,
            "{} {route:?} weighted={weighted}: gradient {j}: {} vs {fd} (largest {largest:e})",
            method.name(),
            n.jtr[j]
        );
    }
}

#[test]
fn m2_rows_and_reduced_gradient_match_finite_differences() {
    check_m2_rows(false);
    check_m2_rows(true);
    for route in [Route::Auto, Route::General] {
        check_reduced_gradient(Method::M2, route, false);
        check_reduced_gradient(Method::M2, route, true);
    }
}

#[test]
fn general_formulation_jacobians_match_finite_differences() {
    use JointStatus::*;
    let robot = example_robot();
    let mut tracker = example_robot();
    tracker.geometry.target.points = vec![
        Vector3::new(150.0, 20.0, 40.0),
        Vector3::new(-90.0, 120.0, 35.0),
        Vector3::new(-60.0, -140.0, 50.0),
    ];
    for weighted in [false, true] {
        check_general(
            &table(DeviceKind::Pose, [Free, Free, Measured]),
            &robot,
            weighted,
        );
        check_general(&table(DeviceKind::Pose, [Measured; 3]), &robot, weighted);
        check_general(&table(DeviceKind::None, [Measured; 3]), &robot, weighted);
        check_general(
            &table(DeviceKind::None, [Free, Measured, Measured]),
            &robot,
            weighted,
        );
        check_general(
            &table(DeviceKind::Points, [Free, Free, Measured]),
            &tracker,
            weighted,
        );
        let mut locked = table(DeviceKind::None, [Free, Free, Measured]);
        locked.joints[0][0] = Constrained;
        check_general(&locked, &robot, weighted);
    }
    assert_eq!(N_PARAMS, 102);
}
