//! Validation by forward kinematics: the pose a robot model computes from
//! the measured leg readings, against a reference pose, before and after
//! calibration (the paper's Table IV).

use crate::kinematics::fk::{self, FkError, NewtonOptions};
use crate::kinematics::Kinematics;
use crate::robot::Pose;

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
