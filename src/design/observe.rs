//! Observability before measuring: for any method's table, draw reachable
//! configurations (moved onto their experiments' locks for constrained
//! joints), simulate exact readings at the robot file's parameters, and
//! report the rank, what is not identifiable, and the smallest number of
//! configurations that reaches that rank (found by bisection on prefixes of
//! the drawn configurations: the rank never falls as configurations are
//! added).

use crate::calib::analysis::Observability;
use crate::calib::{observe, CalibError, CalibrationOptions};
use crate::io::table::Dataset;
use crate::robot::Robot;
use crate::sim::{self, NotEnoughPoses};

/// Settings of an observability study without data.
#[derive(Clone, Debug)]
pub struct DrawOptions {
    /// Configurations to draw.
    pub count: usize,
    /// Configurations per experiment (constrained tables).
    pub per_experiment: usize,
    /// Seed of the draws.
    pub seed: u64,
}

/// Why no observability could be computed.
#[derive(Debug, thiserror::Error)]
pub enum ObserveError {
    /// Not enough reachable poses.
    #[error(transparent)]
    Poses(#[from] NotEnoughPoses),
    /// The analysis failed.
    #[error(transparent)]
    Calib(#[from] CalibError),
}

/// What a table identifies on drawn configurations.
pub struct TableObservability {
    /// The analysis on all drawn configurations.
    pub observability: Observability,
    /// Labels of the unknowns.
    pub labels: Vec<String>,
    /// Configurations drawn.
    pub configurations: usize,
    /// The fewest (first) drawn configurations with the same rank.
    pub minimal: usize,
}

/// Draw `count` reachable poses, moved onto experiments' locks when the
/// table constrains joints; simulate exact readings.
pub fn drawn_data(
    robot: &Robot,
    opts: &CalibrationOptions,
    draw: &DrawOptions,
) -> Result<Dataset, NotEnoughPoses> {
    sim::drawn_dataset(
        robot,
        &opts.method.constrained(),
        draw.count,
        draw.per_experiment,
        draw.seed,
    )
}

/// The first `n` configurations of a data set.
fn prefix(data: &Dataset, n: usize) -> Dataset {
    let mut d = data.clone();
    d.lines.truncate(n);
    if let Some(v) = &mut d.legs {
        v.truncate(n);
    }
    if let Some(v) = &mut d.encoders {
        v.truncate(n);
    }
    if let Some(v) = &mut d.device {
        v.truncate(n);
    }
    if let Some(v) = &mut d.points {
        v.truncate(n * d.point_count);
    }
    if let Some(v) = &mut d.experiment {
        v.truncate(n);
    }
    d
}

/// The rank on the first `n` configurations (0 when they cannot be
/// analysed at all).
fn rank_of(robot: &Robot, data: &Dataset, opts: &CalibrationOptions, n: usize) -> usize {
    let mut o = opts.clone();
    o.min_poses = Some(1);
    observe(robot, &prefix(data, n), &o).map_or(0, |(obs, _)| obs.rank)
}

/// Observability of `opts.method` for `robot` on drawn configurations.
pub fn observe_table(
    robot: &Robot,
    opts: &CalibrationOptions,
    draw: &DrawOptions,
) -> Result<TableObservability, ObserveError> {
    let data = drawn_data(robot, opts, draw)?;
    let mut o = opts.clone();
    o.min_poses = Some(1);
    let (observability, labels) = observe(robot, &data, &o)?;
    let full = observability.rank;
    let (mut lo, mut hi) = (0, data.len());
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if rank_of(robot, &data, opts, mid) >= full {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(TableObservability {
        observability,
        labels,
        configurations: data.len(),
        minimal: hi,
    })
}
