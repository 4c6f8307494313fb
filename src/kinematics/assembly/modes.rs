//! Every assembly mode of a robot at one row of leg readings: the point
//! model's real solutions (module root) placed in the robot's terms, each
//! with the side of the singularity surface it lies on, whether Newton's
//! forward kinematics from the start reaches it, and whether it keeps the
//! joint limits; sorted by distance from home.

use super::{solve, AllSolutionsError, PointModel};
use crate::kinematics::fk::{self, NewtonOptions, Prepared};
use crate::kinematics::Kinematics;
use crate::robot::Pose;
use crate::rotation::angle_between;

/// One real forward-kinematics solution of a row.
#[derive(Clone, Copy, Debug)]
pub struct Mode {
    /// The platform pose.
    pub pose: Pose,
    /// The sign of the leg Jacobian's determinant relative to its sign at
    /// home: +1 on home's side of the singularity surface, -1 across.
    pub det_sign: i8,
    /// Whether Newton's forward kinematics from the start reaches it.
    pub newton: bool,
    /// Whether the pose keeps every stroke and joint limit.
    pub within_limits: bool,
    /// Distance from home: mm of position plus the platform radius times
    /// the rotation angle (rad).
    pub distance: f64,
}

/// Every assembly mode of one row, with the counts of the other roots.
#[derive(Clone, Debug)]
pub struct Modes {
    /// The real solutions, nearest home first.
    pub solutions: Vec<Mode>,
    /// Finite roots that are not real.
    pub complex: usize,
    /// Paths that end at infinity.
    pub at_infinity: usize,
    /// Paths that end at a finite singular root.
    pub singular: usize,
    /// Paths that could not be classified.
    pub unclassified: usize,
    /// Every path classified and every root proven regular and distinct;
    /// never for a robot with U-joint offsets (`d_i != 0`), whose roots
    /// are those of the point model polished by the full model.
    pub certified: bool,
}

/// Why a row's modes cannot be computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ModesError {
    /// The point model cannot be solved.
    #[error(transparent)]
    Solve(#[from] AllSolutionsError),
}

/// A row of [`modes_rows`] whose modes cannot be computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("row {row}: {source}")]
pub struct ModesRowError {
    /// The row (0-based).
    pub row: usize,
    /// Why.
    #[source]
    pub source: ModesError,
}

/// Rows solved between two calls of [`modes_rows`]' progress.
const BLOCK: usize = 256;

/// [`modes`] of every row of leg readings, rows in parallel; Newton's
/// start is the row's pose of `starts`, or home. `progress` is called with
/// the rows done and the rows in all after each block of 256.
pub fn modes_rows(
    kin: &Kinematics,
    readings: &[[f64; 6]],
    starts: Option<&[Pose]>,
    mut progress: impl FnMut(usize, usize),
) -> Result<Vec<Modes>, ModesRowError> {
    let n = readings.len();
    let mut out = Vec::with_capacity(n);
    for block in (0..n).step_by(BLOCK) {
        let rows = block..(block + BLOCK).min(n);
        let chunks = crate::parallel::chunks(rows.len(), 8);
        let solved = crate::parallel::run_chunks(&chunks, |range| {
            range
                .map(|k| {
                    let row = block + k;
                    let start = starts.map_or(kin.home, |s| s[row]);
                    modes(kin, &readings[row], &start)
                        .map_err(|source| ModesRowError { row, source })
                })
                .collect::<Result<Vec<_>, _>>()
        })?;
        out.extend(solved.into_iter().flatten());
        progress(out.len(), n);
    }
    Ok(out)
}

/// The robot's legs as the point model: base joints `A_i`, platform joints
/// `B_i`, and whether that model is the robot's own (every `d_i = 0`, so
/// that `q_i3 = |B_i − A_i|`).
pub fn point_model(kin: &Kinematics) -> (PointModel, bool) {
    let model = PointModel {
        base: std::array::from_fn(|i| kin.legs[i].a),
        platform: std::array::from_fn(|i| kin.legs[i].b),
    };
    (model, kin.legs.iter().all(|l| l.d == 0.0))
}

/// The platform radius: the mean distance of the platform joints from the
/// platform frame's origin (mm).
pub fn platform_radius(kin: &Kinematics) -> f64 {
    kin.legs.iter().map(|l| l.b.norm()).sum::<f64>() / 6.0
}

/// The distance between two poses: mm of position plus `radius` times the
/// rotation angle (rad), the order of `fk --all`'s solutions.
pub fn pose_distance(a: &Pose, b: &Pose, radius: f64) -> f64 {
    (b.p - a.p).norm() + radius * angle_between(&a.r, &b.r)
}

/// Whether two poses are one (1e-6 mm and 1e-9 rad, scaled by the radius).
fn same(a: &Pose, b: &Pose, radius: f64) -> bool {
    pose_distance(a, b, radius) <= 1e-6 * (1.0 + radius)
}

/// The sign of the leg Jacobian's determinant at `pose`, relative to
/// `home_positive`; 0 where it is singular to working precision.
fn det_sign(kin: &Kinematics, pose: &Pose, home_positive: bool) -> i8 {
    match Prepared::new(kin, pose) {
        Ok(p) if p.positive() == home_positive => 1,
        Ok(_) => -1,
        Err(_) => 0,
    }
}

/// Every assembly mode at the leg readings `readings`; Newton's solution
/// from `start` is marked.
pub fn modes(kin: &Kinematics, readings: &[f64; 6], start: &Pose) -> Result<Modes, ModesError> {
    let (model, exact) = point_model(kin);
    let lengths: [f64; 6] = std::array::from_fn(|i| kin.legs[i].q3_from_reading(readings[i]));
    let all = solve(&model, &lengths)?;
    let radius = platform_radius(kin);
    let home_positive = Prepared::new(kin, &kin.home)
        .map(|p| p.positive())
        .unwrap_or(true);
    let opts = NewtonOptions::default();
    let newton = fk::newton(kin, readings, start, &opts).ok().map(|s| s.pose);
    let mut unclassified = all.unclassified;
    let mut solutions: Vec<Mode> = Vec::with_capacity(all.real.len());
    for root in &all.real {
        let pose = if exact {
            root.pose
        } else {
            match fk::newton(kin, readings, &root.pose, &opts) {
                Ok(s) => s.pose,
                Err(_) => {
                    unclassified += 1;
                    continue;
                }
            }
        };
        if solutions.iter().any(|m| same(&m.pose, &pose, radius)) {
            unclassified += 1;
            continue;
        }
        solutions.push(Mode {
            pose,
            det_sign: det_sign(kin, &pose, home_positive),
            newton: newton.is_some_and(|n| same(&n, &pose, radius)),
            within_limits: kin.inverse_checked(&pose).is_ok(),
            distance: pose_distance(&kin.home, &pose, radius),
        });
    }
    solutions.sort_by(|a, b| a.distance.total_cmp(&b.distance));
    Ok(Modes {
        solutions,
        complex: all.complex,
        at_infinity: all.at_infinity,
        singular: all.singular,
        unclassified,
        certified: all.certified && exact && unclassified == all.unclassified,
    })
}
