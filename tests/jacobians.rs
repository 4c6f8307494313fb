//! Analytic Jacobians of every method equal central finite differences
//! (relative 1e-6, column by column) at random parameters, weighted and not.

mod common;

use hexcal::calib::calibrate::equations;
use hexcal::calib::equations::{Block, MeasurementNoise, Weighting};
use hexcal::calib::model::CalibModel;
use hexcal::calib::Method;
use hexcal::params::{param_name, param_unit, Unit, N_PARAMS};
use hexcal::robot::example_robot;
use hexcal::sim::NoiseModel;

fn check(method: Method, weighted: bool) {
    let nominal = example_robot();
    // Generic parameters: everything perturbed, with U-joint defects large
    // enough (d ~ 2 mm, beta ~ 0.5 deg) that every column, including the
    // leg-frame angles in M-I, is well above finite-difference rounding.
    let mut amp = hexcal::sim::paper_amplitudes();
    for i in 0..6 {
        amp[i * 15 + 13] = 0.5f64.to_radians();
        amp[i * 15 + 14] = 2.0;
    }
    let mut truth = nominal.clone();
    truth.geometry = hexcal::sim::perturb(
        &nominal.geometry,
        &amp,
        &[false; N_PARAMS],
        &mut hexcal::sim::rng(21),
    );
    let data = common::dataset(
        &truth,
        &common::poses(&truth, 4, 5),
        &NoiseModel::paper(),
        9,
    );
    // Evaluate away from the truth so residuals are not zero.
    let at = common::actual(&truth, 22, &[]).geometry.to_vector();
    let weights = weighted.then(|| Weighting {
        noise: MeasurementNoise::from_model(&NoiseModel::paper()),
        reference: CalibModel::new(&nominal.geometry.to_vector()),
    });
    let eqs = equations(method, &data, weights);
    let mut block = Block::new();
    let mut bp = Block::new();
    let mut bm = Block::new();
    let model = CalibModel::new(&at);
    for k in 0..eqs.poses() {
        eqs.eval(&model, k, &mut block, true).unwrap();
        let m = block.m;
        let mut largest = [0.0f64; 3];
        for p in 0..N_PARAMS {
            let n = (0..m).map(|a| block.jac[a][p].powi(2)).sum::<f64>().sqrt();
            let u = param_unit(p) as usize;
            largest[u] = largest[u].max(n);
        }
        for p in 0..N_PARAMS {
            let h = match param_unit(p) {
                Unit::Deg => 1e-5,
                Unit::Mm => 1e-3,
                Unit::One => 1e-7,
            };
            let (mut vp, mut vm) = (at, at);
            vp[p] += h;
            vm[p] -= h;
            eqs.eval(&CalibModel::new(&vp), k, &mut bp, false).unwrap();
            eqs.eval(&CalibModel::new(&vm), k, &mut bm, false).unwrap();
            let fd: Vec<f64> = (0..m).map(|a| (bp.r[a] - bm.r[a]) / (2.0 * h)).collect();
            let an: Vec<f64> = (0..m).map(|a| block.jac[a][p]).collect();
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
            let big = largest[param_unit(p) as usize];
            assert!(
                err <= 1e-6 * norm.max(1e-3 * big),
                "{} weighted={weighted} pose {k} column {}: |analytic - fd| = {err:e}, |fd| = {norm:e}",
                method.name(),
                param_name(p)
            );
        }
    }
}

#[test]
fn m1_jacobian_matches_finite_differences() {
    check(Method::M1, false);
    check(Method::M1, true);
}

#[test]
fn m2_jacobian_matches_finite_differences() {
    check(Method::M2, false);
    check(Method::M2, true);
}

#[test]
fn m2_distance_jacobian_matches_finite_differences() {
    check(Method::M2Distance, false);
    check(Method::M2Distance, true);
}

#[test]
fn m3_jacobian_matches_finite_differences() {
    check(Method::M3, false);
    check(Method::M3, true);
}
