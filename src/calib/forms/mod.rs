//! Formulations: per configuration, the residual blocks of one method
//! ([`crate::calib::blocks::ConfigWork`]) with analytic Jacobian pieces
//! (checked against finite differences in `tests/it/jacobians.rs`).
//!
//! The closed forms eliminate the free joint variables of the paper's
//! tables: `m1` (inverse-kinematics residuals), `m2` (Procrustes
//! elimination of the platform pose), `m2_distance` (the paper's pairwise
//! distances), `m3` (loop closure through the measurement chain). The
//! general formulation (`general`) handles any measured / constrained /
//! free table with the platform pose of each configuration as a latent
//! unknown.
//!
//! Residuals are weighted by the sensor-noise model when one is given. The
//! weights are evaluated at fixed reference parameters, so that the cost
//! function does not change during a fit and the analytic Jacobian stays
//! exact. Sensor noise that is independent per row group is whitened in
//! the group. The device's noise, shared by all legs of a configuration,
//! is either whitened with the legs' full covariance, computed once per
//! configuration (M-I, six rows), or a latent with a prior, eliminated
//! with the pose (M-III and the general formulation; the Woodbury
//! identity: the same cost as whitening by the full covariance).

pub mod general;
pub mod m1;
pub mod m2;
pub mod m2_distance;
pub mod m3;

use super::blocks::{ConfigWork, Eval, MAX_LATENT};
use super::model::CalibModel;
use crate::kinematics::leg::LegInverseError;
use crate::robot::Pose;
use crate::sensors::{DevicePoseNoise, NoiseModel};
use nalgebra::{Matrix3, Matrix6, Vector3};

/// Why a configuration's residuals cannot be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EvalFailure {
    /// A leg's inverse failed.
    #[error("leg {leg}: {source}")]
    Leg {
        /// Leg 1..6.
        leg: usize,
        /// Why.
        source: LegInverseError,
    },
    /// The same at the reference parameters of the weights.
    #[error("leg {leg} at the reference parameters of the weights: {source}")]
    LegAtReference {
        /// Leg 1..6.
        leg: usize,
        /// Why.
        source: LegInverseError,
    },
    /// No pose can be fitted to collinear points.
    #[error("platform or leg points are degenerate (collinear): no pose can be fitted")]
    DegeneratePoints,
    /// The pose fit's normal matrix is singular.
    #[error("the pose fit is singular at these parameters")]
    SingularPoseFit,
    /// A covariance from the noise model is singular.
    #[error("the residual covariance from the noise model is singular (a sensor the method uses has zero noise); give it a standard deviation")]
    SingularCovariance,
    /// A residual is not finite.
    #[error("a residual is not finite")]
    NonFinite,
    /// The pose fit with the parameters held does not converge.
    #[error("the platform pose cannot be fitted to the readings at these parameters")]
    PoseFitDiverged,
    /// An experiment's lock values are not determined by its data.
    #[error("the lock values of this configuration's experiment are not determined by its data (give every experiment at least two configurations that differ)")]
    SingularLocks,
}

/// A configuration whose residuals cannot be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("configuration {config}: {failure}")]
pub struct EvalError {
    /// 0-based configuration index.
    pub config: usize,
    /// What failed.
    #[source]
    pub failure: EvalFailure,
}

impl EvalFailure {
    /// This failure at configuration `config`.
    pub fn at(self, config: usize) -> EvalError {
        EvalError {
            config,
            failure: self,
        }
    }
}

/// Configurations sharing per-experiment lock unknowns: `groups[e]` lists
/// the configurations of experiment `e`, each with `slots` lock values.
#[derive(Clone, Debug, PartialEq)]
pub struct Experiments {
    /// The experiment numbers as in the data, in group order.
    pub ids: Vec<i64>,
    /// Configurations of each experiment.
    pub groups: Vec<Vec<usize>>,
    /// Lock values per experiment.
    pub slots: usize,
}

/// What a formulation's rows are, for reports.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RowInfo {
    /// Short label (`leg 1`, `L3`, `phi2.1`, `x`, `p1.y`, ...).
    pub label: String,
    /// Leg 1..6 the row belongs to, if any.
    pub leg: Option<usize>,
    /// Unit of the unweighted residual.
    pub unit: &'static str,
}

/// Three rows per leg (`leg i x`, `y`, `z`), in mm: the point residuals of
/// M-II and M-III.
pub fn leg_point_rows() -> Vec<RowInfo> {
    (1..=6)
        .flat_map(|i| {
            ["x", "y", "z"].map(|c| RowInfo {
                label: format!("leg {i} {c}"),
                leg: Some(i),
                unit: "mm",
            })
        })
        .collect()
}

/// The residuals of one method over a data set.
pub trait Formulation: Sync {
    /// Number of configurations.
    fn configs(&self) -> usize;
    /// The rows of every configuration, for reports.
    fn rows(&self) -> Vec<RowInfo>;
    /// Degrees of freedom each configuration's residuals lose to
    /// eliminated unknowns (6 for a fitted platform pose), so that the
    /// residual variance `s^2 = cost / dof` uses the right count.
    fn eliminated_per_config(&self) -> usize {
        0
    }
    /// Experiments with lock unknowns, if the method constrains joints.
    fn experiments(&self) -> Option<&Experiments> {
        None
    }
    /// Write configuration `k`'s residual blocks at the parameters of
    /// `model`.
    fn eval(
        &self,
        model: &CalibModel,
        k: usize,
        work: &mut ConfigWork,
        mode: Eval,
    ) -> Result<(), EvalError>;
}

/// Weighting of the residuals: the noise model and the reference
/// parameters at which measurement Jacobians (and so the weights) are
/// evaluated.
pub struct Weighting {
    /// Sensor standard deviations.
    pub noise: NoiseModel,
    /// Covariance of a device pose reading.
    pub device: DevicePoseNoise,
    /// Parameters of the weights.
    pub reference: CalibModel,
}

impl Weighting {
    /// Weights from a noise model at reference parameters `reference`.
    pub fn new(noise: NoiseModel, reference: &[f64]) -> Weighting {
        Weighting {
            noise,
            device: noise.device_pose(),
            reference: CalibModel::new(reference),
        }
    }

    /// The covariance of leg `i`'s point `P_i` from its leg and encoder
    /// noise at readings `length`, `phi` (reference parameters).
    pub fn leg_point_covariance(&self, i: usize, length: f64, phi: [f64; 2]) -> Matrix3<f64> {
        let d = self.reference.leg_point(i, length, phi).dmeas;
        d[0] * d[0].transpose() * self.noise.leg.powi(2)
            + (d[1] * d[1].transpose() + d[2] * d[2].transpose()) * self.noise.encoder.powi(2)
    }

    /// Set the prior of a device-noise latent (position in `a0`, small
    /// rotation `R0 <- exp(w) R0`) for a reading with rotation `r0`: the
    /// inverse of its covariance.
    pub fn device_prior(&self, r0: &Matrix3<f64>, work: &mut ConfigWork) {
        let q = MAX_LATENT;
        let inv = Vector3::from(self.device.rotation).map(|v| 1.0 / v);
        let rot_inv = r0 * Matrix3::from_diagonal(&inv) * r0.transpose();
        for a in 0..3 {
            work.prior[a * q + a] = 1.0 / self.device.position;
            for b in 0..3 {
                work.prior[(3 + a) * q + 3 + b] = rot_inv[(a, b)];
            }
        }
    }

    /// The covariance of a device reading with rotation `r0` in the
    /// latent's coordinates (position in `a0`, small rotation): the
    /// inverse of [`Self::device_prior`].
    pub fn device_covariance(&self, r0: &Matrix3<f64>) -> Matrix6<f64> {
        let mut cov = Matrix6::zeros();
        let rot = self.device.rotation_in_a0(r0);
        for a in 0..3 {
            cov[(a, a)] = self.device.position;
            for b in 0..3 {
                cov[(3 + a, 3 + b)] = rot[(a, b)];
            }
        }
        cov
    }
}

/// The lower Cholesky factor's inverse of a 3x3 covariance, row-major, or
/// `None` if it is not positive definite.
pub fn inverse_cholesky3(c: &Matrix3<f64>) -> Option<[f64; 9]> {
    let l = c.cholesky()?.l();
    let inv = l.try_inverse()?;
    let mut out = [0.0; 9];
    for a in 0..3 {
        for b in 0..3 {
            out[a * 3 + b] = inv[(a, b)];
        }
    }
    Some(out)
}

/// A value computed once per configuration (in parallel, in configuration
/// order), with `failed` in the slots where it cannot be computed and why,
/// in configuration order: the formulations' caches of what depends only
/// on the data and the fixed reference parameters.
pub fn per_config<T: Copy + Send + Sync>(
    configs: usize,
    failed: T,
    value: impl Fn(usize) -> Result<T, EvalFailure> + Sync,
) -> (Vec<T>, Vec<(usize, EvalFailure)>) {
    // Written in place, chunk by chunk: no chunk vectors to copy into the
    // whole (each a second round of fresh pages and a copy).
    const SIZE: usize = 4096;
    let mut values = vec![failed; configs];
    let Ok(parts) = crate::parallel::fill_chunks(&mut values, SIZE, |c, chunk| {
        let mut failures = Vec::new();
        for (i, slot) in chunk.iter_mut().enumerate() {
            let k = c * SIZE + i;
            match value(k) {
                Ok(v) => *slot = v,
                Err(f) => failures.push((k, f)),
            }
        }
        Ok::<_, std::convert::Infallible>(failures)
    });
    let failures = parts.into_iter().flatten().collect();
    (values, failures)
}

/// Why configuration `k`'s cached value failed, from the failures that
/// [`per_config`] recorded.
pub fn failure_of(failures: &[(usize, EvalFailure)], k: usize) -> EvalFailure {
    let i = failures
        .binary_search_by_key(&k, |(c, _)| *c)
        .expect("a failed cache slot has its failure recorded");
    failures[i].1.clone()
}

/// The device reading of configuration `k` (the data were checked to
/// have one).
pub fn device_at(device: Option<&[Pose]>, k: usize) -> &Pose {
    &device.expect("device readings checked when the formulation was built")[k]
}

/// What the formulations' unit tests share.
#[cfg(test)]
pub(crate) mod test_support {
    use super::{EvalFailure, Formulation, Weighting};
    use crate::calib::blocks::{ConfigWork, Eval};
    use crate::calib::model::CalibModel;
    use crate::io::table::Dataset;
    use crate::robot::example_robot;
    use crate::sim::{self, NoiseModel};

    /// Three simulated configurations of the example robot, its parameter
    /// vector, and weights whose leg sensors have zero noise (a covariance
    /// that cannot be whitened).
    pub fn zero_leg_noise() -> (Dataset, Vec<f64>, Weighting) {
        let robot = example_robot();
        let (_, s) = sim::campaign(&robot, 3, 1, &NoiseModel::paper()).unwrap();
        let params = robot.geometry.to_vector();
        let noise = NoiseModel {
            leg: 0.0,
            ..NoiseModel::paper()
        };
        let w = Weighting::new(noise, &params);
        (sim::dataset(&s, "test"), params, w)
    }

    /// `weighted` fails configuration 2 with its index and
    /// `SingularCovariance` in either evaluation mode; `plain` evaluates it
    /// to `rows` residuals.
    pub fn assert_fails_weighted_only(
        weighted: &dyn Formulation,
        plain: &dyn Formulation,
        params: &[f64],
        rows: usize,
    ) {
        let model = CalibModel::new(params);
        let mut work = ConfigWork::default();
        for mode in [Eval::Residuals, Eval::WithJacobian] {
            let err = weighted.eval(&model, 2, &mut work, mode).unwrap_err();
            assert_eq!(err, EvalFailure::SingularCovariance.at(2));
        }
        plain
            .eval(&model, 2, &mut work, Eval::WithJacobian)
            .unwrap();
        assert_eq!(work.m(), rows);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values land in their configuration's slot and failures come back
    /// in configuration order, over three chunks, with 1 and 3 threads.
    #[test]
    fn per_config_fills_every_slot_and_keeps_failures_in_order() {
        for threads in [1, 3] {
            let (values, failures) = crate::parallel::with_threads(threads, || {
                per_config(10_000, -1.0, |k| {
                    if k % 3_001 == 7 {
                        Err(EvalFailure::NonFinite)
                    } else {
                        Ok(k as f64 * 0.5)
                    }
                })
            });
            assert_eq!(values.len(), 10_000);
            let failed: Vec<usize> = failures.iter().map(|(k, _)| *k).collect();
            assert_eq!(failed, vec![7, 3_008, 6_009, 9_010], "{threads} threads");
            for (k, v) in values.iter().enumerate() {
                let want = if failed.contains(&k) {
                    -1.0
                } else {
                    k as f64 * 0.5
                };
                assert_eq!(*v, want, "slot {k}, {threads} threads");
            }
        }
    }
}
