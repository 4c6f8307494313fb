//! The accuracy a calibration's result leaves, in millimetres, for its
//! report: the pose error its covariance (`s^2 (J^T J)^-1`) predicts over
//! the workspace grid, and where the calibrated robot puts the home pose
//! (forward kinematics of the calibrated robot from the leg readings the
//! start robot file gives at its home, against that home).

use super::predict::{grid, predict, Frame, PosePrediction, PredictError, PredictOptions, Spread};
use crate::calib::Calibration;
use crate::kinematics::fk::{newton, NewtonOptions};
use crate::kinematics::Kinematics;
use crate::robot::Robot;
use crate::rotation::log_so3;
use nalgebra::Vector3;

/// Grid points per axis of the report's workspace prediction.
pub const GRID: usize = 5;

/// The predicted error over the grid in one frame.
#[derive(Clone, Debug, serde::Serialize)]
pub struct FrameAccuracy {
    /// The frame.
    pub frame: Frame,
    /// `sqrt(trace)` of the platform position's covariance (mm).
    pub position_mm: Spread,
    /// The same for the rotation vector (deg).
    pub orientation_deg: Spread,
}

/// Where the calibrated robot puts the home pose.
#[derive(Clone, Debug, serde::Serialize)]
pub struct HomeReport {
    /// The start robot file's home `x, y, z, rz, ry, rx` (mm, deg).
    pub file_home: [f64; 6],
    /// The leg readings the start file gives there.
    pub legs: [f64; 6],
    /// Forward kinematics of the calibrated robot from those readings.
    pub calibrated_pose: [f64; 6],
    /// Its position minus the file's home (mm, base frame).
    pub offset_mm: [f64; 3],
    /// The length of that offset (mm).
    pub distance_mm: f64,
    /// The rotation between the two (deg).
    pub rotation_deg: f64,
    /// The predicted error of the calibrated pose (base frame), `null`
    /// when the covariance is singular.
    pub predicted: Option<PosePrediction>,
}

/// The report's `predicted_accuracy`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CalibrationAccuracy {
    /// Grid points per axis (`x, y, z` of the workspace box, rotations at
    /// home).
    pub grid: usize,
    /// Evaluation poses reached.
    pub evaluation_poses: usize,
    /// Per frame (base; device when the method has a device; target when
    /// it measures poses); empty when the covariance is singular.
    pub frames: Vec<FrameAccuracy>,
    /// The home pose.
    pub home: Option<HomeReport>,
}

/// The predicted accuracy of `cal`, a calibration that started from
/// `start`.
pub fn calibration_accuracy(
    start: &Robot,
    cal: &Calibration,
) -> Result<CalibrationAccuracy, PredictError> {
    let robot = &cal.robot;
    let at = grid(robot, GRID);
    let mut frames = Vec::new();
    let mut reached = 0;
    let mut frame_list = vec![Frame::Base];
    if cal.method.device != crate::method::DeviceKind::None {
        frame_list.push(Frame::Device);
    }
    if cal.method.device == crate::method::DeviceKind::Pose {
        frame_list.push(Frame::Target);
    }
    if let Some(cov) = &cal.covariance {
        for frame in frame_list {
            let o = PredictOptions {
                frame,
                tool: Vector3::zeros(),
                leg_sigma: 0.0,
            };
            let p = predict(robot, cov, &at, &o)?.calibration;
            reached = p.len();
            let pos: Vec<f64> = p.iter().map(|x| x.position_mm).collect();
            let ori: Vec<f64> = p.iter().map(|x| x.orientation_deg).collect();
            frames.push(FrameAccuracy {
                frame,
                position_mm: Spread::of(&pos),
                orientation_deg: Spread::of(&ori),
            });
        }
    }
    Ok(CalibrationAccuracy {
        grid: GRID,
        evaluation_poses: reached,
        frames,
        home: home(start, cal)?,
    })
}

/// Forward kinematics of the calibrated robot from the start file's home
/// readings; `None` when the home is out of the start file's reach or FK
/// fails there.
fn home(start: &Robot, cal: &Calibration) -> Result<Option<HomeReport>, PredictError> {
    let home = start.workspace.home();
    let ks = Kinematics::new(start);
    let Ok(joints) = ks.inverse(&home) else {
        return Ok(None);
    };
    let legs = ks.readings(&joints).legs;
    let kc = Kinematics::new(&cal.robot);
    let opts = NewtonOptions {
        tolerance: 1e-12,
        ..NewtonOptions::default()
    };
    let Ok(fk) = newton(&kc, &legs, &home, &opts) else {
        return Ok(None);
    };
    let x = fk.pose;
    let predicted = match &cal.covariance {
        Some(cov) => {
            let o = PredictOptions {
                frame: Frame::Base,
                tool: Vector3::zeros(),
                leg_sigma: 0.0,
            };
            predict(&cal.robot, cov, &[x], &o)?
                .calibration
                .into_iter()
                .next()
        }
        None => None,
    };
    let d = x.p - home.p;
    Ok(Some(HomeReport {
        file_home: home.to_file_row(),
        legs,
        calibrated_pose: x.to_file_row(),
        offset_mm: [d.x, d.y, d.z],
        distance_mm: d.norm(),
        rotation_deg: log_so3(&(x.r * home.r.transpose())).norm().to_degrees(),
        predicted,
    }))
}
