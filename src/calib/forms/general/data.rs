//! What the general formulation reads: the data columns of a table, the
//! experiments that share lock values, and the checks that the data and
//! the robot fit the table.

use super::super::Experiments;
use crate::io::table::Dataset;
use crate::method::{DeviceKind, JointStatus, MethodSpec};

/// The data or the robot do not fit a method.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DataError {
    /// The table gives no information on the parameters.
    #[error("method '{method}' identifies nothing: {readings} readings per configuration for 6 unknown pose coordinates, and no joint is constrained; measure more (a device, encoders) or lock a joint")]
    IdentifiesNothing {
        /// Method name.
        method: String,
        /// Readings per configuration.
        readings: usize,
    },
    /// A points device but no target points in the robot file.
    #[error("method '{method}' measures target points, but the robot file defines none: add [target] points = [[x, y, z], ...] (platform frame, mm)")]
    NoTargetPoints {
        /// Method name.
        method: String,
    },
    /// An experiment with a single configuration.
    #[error("{path}:{line}: experiment {id} has one configuration; its lock values would absorb all its data (give every experiment at least two configurations)")]
    ExperimentTooSmall {
        /// Data file.
        path: String,
        /// Line of its configuration.
        line: usize,
        /// Experiment number.
        id: i64,
    },
    /// A configuration sees too few target points for its pose.
    #[error("{path}:{line}: {seen} of {points} target points seen; with the method's other readings ({others}) that does not fix the platform pose (more than 6 readings are needed): drop the configuration or sight more reflectors")]
    TooFewSightings {
        /// Data file.
        path: String,
        /// Line of the configuration.
        line: usize,
        /// Points seen.
        seen: usize,
        /// Points of the robot.
        points: usize,
        /// The method's readings per configuration other than points.
        others: usize,
    },
    /// A reading the table needs is not a number in some row.
    #[error("{path}:{line}: column '{column}' is needed by the method but has no value")]
    MissingValue {
        /// Data file.
        path: String,
        /// Line.
        line: usize,
        /// Column.
        column: String,
    },
}

/// The experiments of a data set for a table with constrained joints:
/// configurations grouped by the `experiment` column (one experiment
/// without it), in order of first appearance.
pub fn experiments(spec: &MethodSpec, data: &Dataset) -> Result<Option<Experiments>, DataError> {
    let slots = spec.constrained().len();
    if slots == 0 {
        return Ok(None);
    }
    let mut ids: Vec<i64> = Vec::new();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    match &data.experiment {
        None => {
            ids.push(1);
            groups.push((0..data.len()).collect());
        }
        Some(col) => {
            let mut index = std::collections::HashMap::new();
            for (k, &id) in col.iter().enumerate() {
                let g = *index.entry(id).or_insert_with(|| {
                    ids.push(id);
                    groups.push(Vec::new());
                    groups.len() - 1
                });
                groups[g].push(k);
            }
        }
    }
    if let Some((g, _)) = groups.iter().enumerate().find(|(_, g)| g.len() < 2) {
        return Err(DataError::ExperimentTooSmall {
            path: data.path.clone(),
            line: data.lines[groups[g][0]],
            id: ids[g],
        });
    }
    Ok(Some(Experiments { ids, groups, slots }))
}

/// Check that a table can identify anything and that the robot and data
/// have what it reads.
pub fn check(spec: &MethodSpec, data: &Dataset, points: usize) -> Result<(), DataError> {
    if spec.device == DeviceKind::Points && points == 0 {
        return Err(DataError::NoTargetPoints {
            method: spec.name.clone(),
        });
    }
    let readings = spec.readings_per_config(points);
    if readings <= 6 && !spec.has_constraints() {
        return Err(DataError::IdentifiesNothing {
            method: spec.name.clone(),
            readings,
        });
    }
    let missing = |column: String, k: usize| DataError::MissingValue {
        path: data.path.clone(),
        line: data.lines[k],
        column,
    };
    if spec.device == DeviceKind::Points {
        check_sightings(spec, data, points)?;
    }
    for (i, leg) in spec.joints.iter().enumerate() {
        if leg[2] == JointStatus::Measured {
            let legs = data.legs.as_deref().unwrap_or(&[]);
            if let Some(k) = (0..legs.len()).find(|&k| !legs[k][i].is_finite()) {
                return Err(missing(format!("L{}", i + 1), k));
            }
        }
        for j in 0..2 {
            if leg[j] == JointStatus::Measured {
                let enc = data.encoders.as_deref().unwrap_or(&[]);
                if let Some(k) = (0..enc.len()).find(|&k| !enc[k][i][j].is_finite()) {
                    return Err(missing(format!("phi{}.{}", i + 1, j + 1), k));
                }
            }
        }
    }
    Ok(())
}

/// Every configuration of a points method has more than 6 readings with
/// the target points it saw (empty cells: not seen).
fn check_sightings(spec: &MethodSpec, data: &Dataset, points: usize) -> Result<(), DataError> {
    let others = spec.readings_per_config(0);
    let n = data.point_count.min(points);
    for k in 0..data.len() {
        let seen = data.points_at(k)[..n]
            .iter()
            .filter(|p| p.x.is_finite())
            .count();
        if others + 3 * seen <= 6 && seen < n {
            return Err(DataError::TooFewSightings {
                path: data.path.clone(),
                line: data.lines[k],
                seen,
                points,
                others,
            });
        }
    }
    Ok(())
}
