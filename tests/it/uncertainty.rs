//! Reported standard deviations agree with the spread of the estimates over
//! 200 Monte-Carlo repetitions of the paper's sensor noise (16 poses).
//! Measured when written: median ratio reported/observed 0.968 (M-I),
//! 0.962 (M-II), 0.981 (M-III); all ratios within 0.86 to 1.09. M-II's
//! residual variance counts the 6 pose degrees of freedom eliminated per
//! configuration (without that the median was 0.72).

use crate::common;

use hexcal::calib::{calibrate, CalibrationOptions, Method};
use hexcal::robot::example_robot;
use hexcal::sim::NoiseModel;

fn monte_carlo(method: Method, keep_exact: &[&str]) -> (f64, f64, f64) {
    let nominal = example_robot();
    let truth = common::actual(&nominal, 61, keep_exact);
    let poses = common::poses(&truth, 16, 62);
    let reps = 200;
    let mut values: Vec<Vec<f64>> = vec![];
    let mut stds: Vec<Vec<f64>> = vec![];
    for rep in 0..reps {
        let data = common::dataset(&truth, &poses, &NoiseModel::paper(), 1000 + rep);
        let cal = calibrate(&nominal, &data, &CalibrationOptions::new(method)).unwrap();
        assert!(cal.lm.termination.converged());
        let moved: Vec<_> = cal
            .parameters
            .iter()
            .filter(|p| p.identified() && p.std > 1e-12)
            .collect();
        values.push(moved.iter().map(|p| p.value).collect());
        stds.push(moved.iter().map(|p| p.std).collect());
    }
    let np = values[0].len();
    let mut ratios: Vec<f64> = (0..np)
        .map(|j| {
            let mean = values.iter().map(|v| v[j]).sum::<f64>() / reps as f64;
            let spread = (values.iter().map(|v| (v[j] - mean).powi(2)).sum::<f64>()
                / (reps - 1) as f64)
                .sqrt();
            let reported = stds.iter().map(|s| s[j]).sum::<f64>() / reps as f64;
            reported / spread
        })
        .collect();
    ratios.sort_by(|a, b| a.total_cmp(b));
    (ratios[np / 2], ratios[0], ratios[np - 1])
}

fn check(method: Method, keep_exact: &[&str]) {
    let (median, lo, hi) = monte_carlo(method, keep_exact);
    assert!(
        (0.8..=1.25).contains(&median),
        "{}: median ratio {median}",
        method.name()
    );
    assert!(
        lo >= 0.5 && hi <= 2.0,
        "{}: ratios from {lo} to {hi}",
        method.name()
    );
}

#[test]
fn m1_reported_std_matches_monte_carlo_spread() {
    check(Method::M1, &["d*", "beta*"]);
}

#[test]
fn m2_reported_std_matches_monte_carlo_spread() {
    check(Method::M2, &["theta*.1"]);
}

#[test]
fn m3_reported_std_matches_monte_carlo_spread() {
    check(Method::M3, &["theta*.1"]);
}

/// The named covariance's diagonal is the reported variance of every
/// parameter that moves (M-III, 16 noisy poses), it is symmetric, and a
/// parameter held by the gauge (`b3.z` of the planar platform) is not in it.
#[test]
fn named_covariance_diagonal_is_the_reported_variance() {
    let nominal = example_robot();
    let truth = common::actual(&nominal, 61, &[]);
    let poses = common::poses(&truth, 16, 62);
    let data = common::dataset(&truth, &poses, &NoiseModel::paper(), 7);
    let cal = calibrate(&nominal, &data, &CalibrationOptions::new(Method::M3)).unwrap();
    let cov = cal
        .covariance
        .as_ref()
        .expect("full rank: a regular covariance");
    let mut checked = 0;
    for p in &cal.parameters {
        match cov.names.iter().position(|n| *n == p.name) {
            Some(k) => {
                let s = cov.matrix[(k, k)].sqrt();
                assert!((s - p.std).abs() <= 1e-9 * p.std.max(1e-12), "{}", p.name);
                checked += 1;
            }
            None => assert!(!p.identified() || p.std == 0.0, "{} moves", p.name),
        }
    }
    assert_eq!(checked, cov.names.len());
    assert!(!cov.names.iter().any(|n| n == "b3.z"));
    let asym = (&cov.matrix - cov.matrix.transpose()).abs().max();
    assert!(asym <= 1e-12 * cov.matrix.abs().max(), "asymmetry {asym}");
    // The noise model's covariance is the same matrix divided by s^2, its
    // diagonal the reported std_model; both are in the report as rows.
    let model = cal.covariance_model.as_ref().expect("weighted");
    assert_eq!(model.names, cov.names);
    let diff = (&model.matrix * cal.s2 - &cov.matrix).abs().max();
    assert!(diff <= 1e-12 * cov.matrix.abs().max(), "{diff}");
    for p in cal.parameters.iter().filter(|p| p.std_model.is_some()) {
        if let Some(k) = model.names.iter().position(|n| *n == p.name) {
            let s = model.matrix[(k, k)].sqrt();
            assert!(
                (s - p.std_model.unwrap()).abs() <= 1e-9 * s.max(1e-12),
                "{}",
                p.name
            );
        }
    }
    let summary = cal.summary(&Default::default());
    let json: serde_json::Value =
        serde_json::from_str(&hexcal::report::json_text(&summary)).unwrap();
    let rows = json["covariance"]["matrix"].as_array().unwrap();
    assert_eq!(rows.len(), cov.names.len());
    assert_eq!(rows[3][5].as_f64().unwrap(), cov.matrix[(3, 5)]);
    assert_eq!(
        json["covariance_model"]["names"].as_array().unwrap().len(),
        cov.names.len()
    );
}
