//! Validation by forward kinematics (the paper's Table IV): for each pose of
//! a validation file, the pose computed by Newton forward kinematics from
//! the leg readings against the pose measured by the external device, with
//! the nominal and with the calibrated robot, and the leg-reading residuals
//! (mm, gains applied). Per-axis statistics ([`stats`]) and, for repeated
//! visits of a commanded pose, ISO 9283 accuracy and repeatability
//! ([`iso9283`]). Optionally the target frames are first re-identified on
//! the validation data (for a device moved between sessions).

pub mod iso9283;
pub mod points;
pub mod stats;

use iso9283::{PoseAccuracy, Visit};
use nalgebra::Vector3;
use stats::{AxisStats, Stats};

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
#[derive(Clone, Copy, Debug)]
pub struct ModelErrors {
    /// FK pose against the measured pose.
    pub pose: PoseError,
    /// FK position minus measured position, base axes (mm).
    pub position: Vector3<f64>,
    /// Rotation from the measured to the FK orientation, base axes (rad).
    pub rotation: Vector3<f64>,
    /// The pose the model puts at the leg readings (FK).
    pub commanded: Pose,
    /// The measured pose.
    pub measured: Pose,
    /// Leg lengths from the readings minus those the model needs at the
    /// measured pose: `gain_i (L_i - L_i^model)`, mm.
    pub leg_residuals: [f64; 6],
}

/// Why one configuration's errors could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum ErrorsAt {
    /// Forward kinematics failed.
    #[error(transparent)]
    Fk(#[from] FkError),
    /// The reference pose is not reachable by the model.
    #[error(transparent)]
    Unreachable(#[from] crate::kinematics::KinematicsError),
}

/// One model's errors at one configuration: Newton FK (from home) of the
/// leg readings against `reference`, and the leg-length residuals at
/// `reference`.
pub fn errors_at(
    kin: &Kinematics,
    legs: &[f64; 6],
    reference: &Pose,
) -> Result<ModelErrors, ErrorsAt> {
    let fk = fk::newton(kin, legs, &kin.home, &NewtonOptions::default())?.pose;
    let joints = kin.inverse(reference)?;
    let (position, orientation) = fk.distance(reference);
    Ok(ModelErrors {
        pose: PoseError {
            position,
            orientation,
        },
        position: fk.p - reference.p,
        rotation: crate::rotation::log_so3(&(fk.r * reference.r.transpose())),
        commanded: fk,
        measured: *reference,
        leg_residuals: std::array::from_fn(|i| {
            kin.legs[i].q3_from_reading(legs[i]) - joints.q[i][2]
        }),
    })
}

fn model_errors(
    kin: &Kinematics,
    data: &Dataset,
    k: usize,
    model: &'static str,
) -> Result<ModelErrors, ValidateError> {
    let legs = &data.legs.as_ref().expect("checked")[k];
    let reference = kin.pose_from_device(&data.device.as_ref().expect("checked")[k]);
    let (path, line) = (data.path.clone(), data.lines[k]);
    errors_at(kin, legs, &reference).map_err(|e| match e {
        ErrorsAt::Fk(source) => ValidateError::Fk {
            path,
            line,
            model,
            source,
        },
        ErrorsAt::Unreachable(e) => ValidateError::Unreachable {
            path,
            line,
            model,
            reason: e.to_string(),
        },
    })
}

/// Errors of the nominal and calibrated robots on every pose.
#[derive(Clone, Debug)]
pub struct Comparison {
    /// Per pose: (nominal, calibrated).
    pub poses: Vec<(ModelErrors, ModelErrors)>,
    /// The `pose_id` of every pose, when the file has the column.
    pub pose_ids: Option<Vec<i64>>,
}

/// Statistics of one model's errors over the poses.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ModelStats {
    /// Position error per axis and its norm (mm).
    pub position_mm: AxisStats,
    /// Orientation error per axis and its angle (deg).
    pub orientation_deg: AxisStats,
    /// Leg-length residuals (mm).
    pub leg_residuals_mm: Stats,
    /// ISO 9283 accuracy and repeatability per repeated `pose_id`.
    pub iso9283: Vec<PoseAccuracy>,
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

    /// The statistics of the nominal (`after = false`) or calibrated model.
    pub fn stats(&self, after: bool) -> ModelStats {
        let e: Vec<&ModelErrors> = self
            .poses
            .iter()
            .map(|(b, a)| if after { a } else { b })
            .collect();
        let pos: Vec<Vector3<f64>> = e.iter().map(|m| m.position).collect();
        let rot: Vec<Vector3<f64>> = e.iter().map(|m| m.rotation).collect();
        let legs: Vec<f64> = e.iter().flat_map(|m| m.leg_residuals).collect();
        let iso = match &self.pose_ids {
            Some(ids) => {
                let visits: Vec<Visit> = e
                    .iter()
                    .map(|m| Visit {
                        commanded: m.commanded.p,
                        attained: m.measured.p,
                        rotation: crate::rotation::log_so3(
                            &(m.measured.r * m.commanded.r.transpose()),
                        ),
                    })
                    .collect();
                iso9283::by_pose_id(ids, &visits)
            }
            None => Vec::new(),
        };
        ModelStats {
            position_mm: AxisStats::of(&pos),
            orientation_deg: AxisStats::of(&rot).scaled(1f64.to_degrees()),
            leg_residuals_mm: Stats::of(&legs),
            iso9283: iso,
        }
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
    Ok(Comparison {
        poses,
        pose_ids: data.pose_id.clone(),
    })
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

/// `robot` with only its device frame (`a0`, `ra0`) re-identified on
/// reflector data with the points method `spec` (everything else carried
/// over).
pub fn reidentify_device_frame(
    robot: &Robot,
    data: &Dataset,
    spec: &crate::method::MethodSpec,
    weights: Option<NoiseModel>,
) -> Result<Robot, CalibError> {
    let mut o = CalibrationOptions::for_spec(spec.clone());
    use ParamKind::*;
    o.fix = ParamSet::kinds(&[A, Ra, B, L, Gain, Theta1, Theta2, Beta, D, B0, Rb0, Point]);
    o.weights = weights;
    o.min_poses = Some(2);
    let cal = calibrate(robot, data, &o)?;
    let mut r = robot.clone();
    r.geometry.target.a0 = cal.robot.geometry.target.a0;
    r.geometry.target.ra0 = cal.robot.geometry.target.ra0;
    Ok(r)
}

/// `validate`'s comparisons on reflector data.
#[derive(Clone, Debug)]
pub struct PointValidation {
    /// With the robots' own device frames.
    pub carried: points::PointComparison,
    /// With the device frame of both robots re-identified on this data.
    pub reidentified: Option<points::PointComparison>,
    /// Whether the nominal robot (a design file, without a
    /// `[calibration]` record, which cannot know where the device
    /// stands) had its device frame fitted to this data first.
    pub nominal_frame_fitted: bool,
}

/// `validate` on reflector data with the points method `spec`: the
/// nominal robot's device frame fitted to the data when it is a design
/// file; with `reidentify`, also both robots' device frames re-identified.
/// `weights` weight those fits.
pub fn point_comparisons(
    nominal: &Robot,
    calibrated: &Robot,
    data: &Dataset,
    spec: &crate::method::MethodSpec,
    weights: Option<NoiseModel>,
    reidentify: bool,
) -> Result<PointValidation, ValidateError> {
    let fitted = nominal.calibration.is_none();
    let registered;
    let nominal = if fitted {
        registered = reidentify_device_frame(nominal, data, spec, weights)?;
        &registered
    } else {
        nominal
    };
    let carried = points::compare_points(nominal, calibrated, data)?;
    let reidentified = if reidentify {
        let n2 = reidentify_device_frame(nominal, data, spec, weights)?;
        let c2 = reidentify_device_frame(calibrated, data, spec, weights)?;
        Some(points::compare_points(&n2, &c2, data)?)
    } else {
        None
    };
    Ok(PointValidation {
        carried,
        reidentified,
        nominal_frame_fitted: fitted,
    })
}

/// `validate`'s two comparisons: with the robots' own target frames, and,
/// with `reidentify = Some(weights)`, with the target frames of both
/// robots re-identified on this data (everything else carried over).
pub fn comparisons(
    nominal: &Robot,
    calibrated: &Robot,
    data: &Dataset,
    reidentify: Option<Option<NoiseModel>>,
) -> Result<(Comparison, Option<Comparison>), ValidateError> {
    let carried = compare(nominal, calibrated, data)?;
    let Some(weights) = reidentify else {
        return Ok((carried, None));
    };
    let n2 = reidentify_targets(nominal, data, weights)?;
    let c2 = reidentify_targets(calibrated, data, weights)?;
    Ok((carried, Some(compare(&n2, &c2, data)?)))
}
