//! A simulated measurement table: the columns a method's cell records at
//! given poses (raw sensor values, through the robot's sensor maps), with
//! constrained joints moved onto their experiments' locks.

use super::{onto_experiments, rng, simulate_pose, NoiseModel, NotEnoughPoses};
use crate::io::table::{
    measurement_header, measurement_row, method_columns, method_row, PoseFormat,
};
use crate::kinematics::{Kinematics, KinematicsError};
use crate::method::MethodSpec;
use crate::robot::{Pose, Robot};
use crate::sensors::MapError;

/// What to simulate at the poses.
pub struct Measuring<'a> {
    /// Only this method's columns (every column when `None`).
    pub method: Option<&'a MethodSpec>,
    /// Sensor noise.
    pub noise: NoiseModel,
    /// Seed of the noise (and `seed + 1` for the poses replaced on locks).
    pub seed: u64,
    /// Configurations per experiment for a method with constrained joints.
    pub per_experiment: usize,
    /// Columns of the device pose.
    pub format: PoseFormat,
}

/// The simulated table.
#[derive(Debug, Clone)]
pub struct MeasurementTable {
    /// Column names.
    pub header: Vec<String>,
    /// One row per pose, in the header's order.
    pub rows: Vec<Vec<f64>>,
    /// Indices of the poses replaced by random ones that could be moved
    /// onto their experiment's locks.
    pub replaced: Vec<usize>,
}

/// Why a pose could not be simulated (with its index in the poses).
#[derive(Debug, thiserror::Error)]
pub enum MeasureError {
    /// The pose is not reachable.
    #[error("pose {index}: not reachable: {source}")]
    Unreachable {
        /// Index of the pose.
        index: usize,
        /// Why.
        source: KinematicsError,
    },
    /// A reading has no raw value through the sensor maps.
    #[error("pose {index}: {source}")]
    Sensor {
        /// Index of the pose.
        index: usize,
        /// Why.
        source: MapError,
    },
    /// Too few poses could be moved onto their locks.
    #[error(transparent)]
    Locks(#[from] NotEnoughPoses),
}

/// Simulate the measurement table of `robot` (the actual robot) at `poses`.
pub fn measurement_table(
    robot: &Robot,
    poses: &[Pose],
    m: &Measuring,
) -> Result<MeasurementTable, MeasureError> {
    let kin = Kinematics::new(robot);
    let (poses, experiments, replaced) = match m.method.filter(|s| s.has_constraints()) {
        None => (poses.to_vec(), None, Vec::new()),
        Some(spec) => {
            let mut r = rng(m.seed.wrapping_add(1));
            let constrained = spec.constrained();
            let on = onto_experiments(
                &kin,
                &robot.workspace,
                &constrained,
                poses,
                m.per_experiment,
                &mut r,
            )?;
            (on.poses, Some(on.experiments), on.replaced)
        }
    };
    let mut r = rng(m.seed);
    let points = robot.geometry.target.points.len();
    let header = match m.method {
        Some(s) => method_columns(s, points, &m.format),
        None => measurement_header(&m.format),
    };
    let mut rows = Vec::with_capacity(poses.len());
    for (index, pose) in poses.iter().enumerate() {
        let s = simulate_pose(&kin, pose, &m.noise, &mut r)
            .map_err(|source| MeasureError::Unreachable { index, source })?;
        let raw = crate::sensors::raw(&robot.setup.sensors, &s.readings)
            .map_err(|source| MeasureError::Sensor { index, source })?;
        rows.push(match m.method {
            Some(spec) => method_row(
                spec,
                &raw,
                &s.device,
                &s.points,
                experiments.as_ref().map(|e| e[index]),
                &m.format,
            ),
            None => measurement_row(&raw, &s.device, &m.format),
        });
    }
    Ok(MeasurementTable {
        header,
        rows,
        replaced,
    })
}
