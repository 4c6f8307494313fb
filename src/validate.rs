//! Validation by forward kinematics (the paper's Table IV): for each pose of
//! a validation file, the pose computed by Newton forward kinematics from
//! the leg readings against the pose measured by the external device, with
//! the nominal and with the calibrated robot, and the leg-reading residuals.
//! Optionally the target frames are first re-identified on the validation
//! data (for a device moved between sessions).

use crate::calib::{calibrate, CalibError, CalibrationOptions, Method};
use crate::io::table::{Dataset, Group, MissingColumns};
use crate::kinematics::fk::{self, FkError, NewtonOptions};
use crate::kinematics::Kinematics;
use crate::params::{ParamKind, ParamSet};
use crate::robot::{Pose, Robot};
use crate::sensors::NoiseModel;

/// Position (mm) and orientation (rad) error of one pose.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PoseError {
    /// Position error (mm).
    pub position: f64,
    /// Orientation error (rad).
    pub orientation: f64,
}

/// The error of Newton forward kinematics (from home) of `kin` on leg
/// readings `legs`, against `reference`.
pub fn fk_error(kin: &Kinematics, legs: &[f64; 6], reference: &Pose) -> Result<PoseError, FkError> {
    let sol = fk::newton(kin, legs, &kin.home, &NewtonOptions::default())?;
    let (position, orientation) = sol.pose.distance(reference);
    Ok(PoseError {
        position,
        orientation,
    })
}

/// Accuracy improvement `1 - after / before` in percent.
pub fn improvement(before: f64, after: f64) -> f64 {
    100.0 * (1.0 - after / before)
}

/// Why a validation failed.
#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    /// Missing columns.
    #[error(transparent)]
    Columns(#[from] MissingColumns),
    /// Forward kinematics failed on a pose.
    #[error("{path}:{line}: forward kinematics with the {model} robot failed: {source}")]
    Fk {
        /// Data file.
        path: String,
        /// File line.
        line: usize,
        /// `nominal` or `calibrated`.
        model: &'static str,
        /// Why.
        source: FkError,
    },
    /// The device pose is not reachable by the model.
    #[error("{path}:{line}: the measured pose is not reachable by the {model} robot: {reason}")]
    Unreachable {
        /// Data file.
        path: String,
        /// File line.
        line: usize,
        /// `nominal` or `calibrated`.
        model: &'static str,
        /// Why.
        reason: String,
    },
    /// Re-identifying the target frames failed.
    #[error("re-identifying the target frames: {0}")]
    Targets(#[from] CalibError),
}

/// One robot model's errors on one pose.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct ModelErrors {
    /// FK pose against the measured pose.
    pub pose: PoseError,
    /// Leg readings minus the readings the model predicts at the measured pose (mm).
    pub leg_residuals: [f64; 6],
}

fn model_errors(
    kin: &Kinematics,
    data: &Dataset,
    k: usize,
    model: &'static str,
) -> Result<ModelErrors, ValidateError> {
    let legs = &data.legs.as_ref().expect("checked")[k];
    let reference = kin.pose_from_device(&data.device.as_ref().expect("checked")[k]);
    let line = data.lines[k];
    let pose = fk_error(kin, legs, &reference).map_err(|source| ValidateError::Fk {
        path: data.path.clone(),
        line,
        model,
        source,
    })?;
    let joints = kin
        .inverse(&reference)
        .map_err(|e| ValidateError::Unreachable {
            path: data.path.clone(),
            line,
            model,
            reason: e.to_string(),
        })?;
    let predicted = kin.readings(&joints).legs;
    Ok(ModelErrors {
        pose,
        leg_residuals: std::array::from_fn(|i| legs[i] - predicted[i]),
    })
}

/// Errors of the nominal and calibrated robots on every pose.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Comparison {
    /// Per pose: (nominal, calibrated).
    pub poses: Vec<(ModelErrors, ModelErrors)>,
}

impl Comparison {
    /// Improvement in position and orientation (%) per pose.
    pub fn improvements(&self) -> Vec<(f64, f64)> {
        self.poses
            .iter()
            .map(|(b, a)| {
                (
                    improvement(b.pose.position, a.pose.position),
                    improvement(b.pose.orientation, a.pose.orientation),
                )
            })
            .collect()
    }

    /// Mean position and orientation errors (before, after).
    pub fn means(&self) -> (PoseError, PoseError) {
        let n = self.poses.len().max(1) as f64;
        let mean = |f: &dyn Fn(&(ModelErrors, ModelErrors)) -> PoseError| {
            let (p, o) = self
                .poses
                .iter()
                .map(f)
                .fold((0.0, 0.0), |s, e| (s.0 + e.position, s.1 + e.orientation));
            PoseError {
                position: p / n,
                orientation: o / n,
            }
        };
        (mean(&|x| x.0.pose), mean(&|x| x.1.pose))
    }

    /// RMS of the leg-reading residuals (before, after).
    pub fn leg_rms(&self) -> (f64, f64) {
        let n = (6 * self.poses.len()).max(1) as f64;
        let rms = |f: &dyn Fn(&(ModelErrors, ModelErrors)) -> [f64; 6]| {
            (self.poses.iter().flat_map(f).map(|r| r * r).sum::<f64>() / n).sqrt()
        };
        (rms(&|x| x.0.leg_residuals), rms(&|x| x.1.leg_residuals))
    }
}

/// Compare the nominal and calibrated robots on a validation data set
/// (needs `L1..L6` and the device columns).
pub fn compare(
    nominal: &Robot,
    calibrated: &Robot,
    data: &Dataset,
) -> Result<Comparison, ValidateError> {
    data.require(&[Group::Legs, Group::Device], "validate")?;
    let (kn, kc) = (Kinematics::new(nominal), Kinematics::new(calibrated));
    let poses = (0..data.len())
        .map(|k| {
            Ok((
                model_errors(&kn, data, k, "nominal")?,
                model_errors(&kc, data, k, "calibrated")?,
            ))
        })
        .collect::<Result<Vec<_>, ValidateError>>()?;
    Ok(Comparison { poses })
}

/// `robot` with only its target frames (`a0`, `ra0`, `b0`, `rb0`)
/// re-identified on `data` (M-I equations, everything else carried over).
pub fn reidentify_targets(
    robot: &Robot,
    data: &Dataset,
    weights: Option<NoiseModel>,
) -> Result<Robot, CalibError> {
    let mut o = CalibrationOptions::new(Method::M1);
    o.fix = ParamSet::kinds(&[ParamKind::A, ParamKind::B, ParamKind::L]);
    o.weights = weights;
    o.min_poses = Some(2);
    let cal = calibrate(robot, data, &o)?;
    let mut r = robot.clone();
    r.geometry.target = cal.robot.geometry.target;
    Ok(r)
}
