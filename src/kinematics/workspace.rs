//! The workspace scan of `hexcal workspace`: at every pose of a grid over
//! the workspace box, the leg Jacobian's condition number and
//! determinant sign, and the distance to the nearest other real
//! forward-kinematics solution at the same leg lengths (another assembly
//! mode, by [`super::assembly::modes`]); the grid edges along which the
//! determinant changes sign (a singularity inside the box), each crossing
//! located by bisection.

use super::assembly::{self, pose_distance, ModesError};
use super::jacobian;
use super::{Kinematics, KinematicsError};
use crate::robot::{Pose, Workspace};
use crate::rotation::angle_between;

/// Why a grid pose cannot be scanned.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum WorkspaceError {
    /// Its leg lengths cannot be computed.
    #[error("a grid pose's leg lengths: {0}")]
    Legs(#[from] KinematicsError),
    /// Its forward-kinematics solutions cannot be computed.
    #[error(transparent)]
    Modes(#[from] ModesError),
}

/// Bisections of a crossing edge (the crossing is then known to 2^-40 of
/// the edge).
const BISECTIONS: usize = 40;

/// One grid pose.
#[derive(Clone, Copy, Debug)]
pub struct GridPose {
    /// Its index along x, y, z, rz, ry, rx (each `0..grid`).
    pub index: [usize; 6],
    /// Its offsets from home (mm, rad).
    pub offsets: [f64; 6],
    /// The pose.
    pub pose: Pose,
    /// Whether it keeps every joint limit.
    pub within_limits: bool,
    /// The leg Jacobian's condition number.
    pub condition: f64,
    /// The determinant's sign relative to home's (0 where singular).
    pub det_sign: i8,
    /// The nearest other real solution at its leg lengths: (mm, deg), or
    /// `None` where it has no other.
    pub other_mode: Option<(f64, f64)>,
    /// Whether the all-solutions computation was certified.
    pub certified: bool,
}

/// A grid edge whose ends have opposite determinant signs.
#[derive(Clone, Copy, Debug)]
pub struct Crossing {
    /// The edge's two grid poses (indices into [`Scan::poses`]).
    pub ends: [usize; 2],
    /// The offsets where the determinant vanishes on the edge (bisection).
    pub at: [f64; 6],
}

/// The scan of a workspace box.
#[derive(Clone, Debug)]
pub struct Scan {
    /// Grid points per axis.
    pub grid: usize,
    /// Every grid pose, x fastest.
    pub poses: Vec<GridPose>,
    /// The grid edges across the singularity surface.
    pub crossings: Vec<Crossing>,
}

impl Scan {
    /// The grid pose of the largest condition number.
    pub fn worst_condition(&self) -> Option<&GridPose> {
        self.poses
            .iter()
            .max_by(|a, b| a.condition.total_cmp(&b.condition))
    }

    /// The grid pose nearest another assembly mode (by mm plus the platform
    /// radius times rad, as `fk --all` sorts).
    pub fn nearest_other_mode(&self, radius: f64) -> Option<&GridPose> {
        self.poses
            .iter()
            .filter_map(|g| {
                g.other_mode
                    .map(|(mm, deg)| (g, mm + radius * deg.to_radians()))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(g, _)| g)
    }
}

/// The offsets of grid index `index` (a single point is the box's centre).
fn offsets(ranges: &[[f64; 2]; 6], grid: usize, index: &[usize; 6]) -> [f64; 6] {
    std::array::from_fn(|k| {
        let [lo, hi] = ranges[k];
        if grid == 1 {
            (lo + hi) / 2.0
        } else {
            lo + (hi - lo) * index[k] as f64 / (grid - 1) as f64
        }
    })
}

/// The signed determinant of the leg Jacobian at a pose.
fn determinant(kin: &Kinematics, pose: &Pose) -> f64 {
    jacobian::at_pose(kin, pose).determinant()
}

/// One grid pose's figures.
fn grid_pose(
    kin: &Kinematics,
    ws: &Workspace,
    grid: usize,
    index: [usize; 6],
    home_sign: f64,
    radius: f64,
) -> Result<GridPose, WorkspaceError> {
    let offsets = offsets(&ws.ranges(), grid, &index);
    let pose = ws.pose_at(&offsets);
    let j = jacobian::at_pose(kin, &pose);
    let det = j.determinant() * home_sign;
    let mut readings = [0.0; 6];
    for (i, r) in readings.iter_mut().enumerate() {
        *r = kin.legs[i].reading_from_q3(kin.leg_length(i, &pose)?);
    }
    let modes = assembly::modes(kin, &readings, &pose)?;
    let near = |m: &&assembly::Mode| pose_distance(&pose, &m.pose, radius);
    let other = modes
        .solutions
        .iter()
        .filter(|m| near(m) > 1e-6 * (1.0 + radius))
        .min_by(|a, b| near(a).total_cmp(&near(b)))
        .map(|m| {
            (
                (m.pose.p - pose.p).norm(),
                angle_between(&m.pose.r, &pose.r).to_degrees(),
            )
        });
    Ok(GridPose {
        index,
        offsets,
        pose,
        within_limits: kin.inverse_checked(&pose).is_ok(),
        condition: jacobian::condition(&j),
        det_sign: if det > 0.0 {
            1
        } else if det < 0.0 {
            -1
        } else {
            0
        },
        other_mode: other,
        certified: modes.certified,
    })
}

/// The grid index of a flat position (x fastest).
fn unflatten(mut k: usize, grid: usize) -> [usize; 6] {
    std::array::from_fn(|_| {
        let i = k % grid;
        k /= grid;
        i
    })
}

/// Scan the box with `grid` points per axis; `progress` is called with the
/// poses done after each block.
pub fn scan(
    kin: &Kinematics,
    ws: &Workspace,
    grid: usize,
    mut progress: impl FnMut(usize, usize),
) -> Result<Scan, WorkspaceError> {
    let grid = grid.max(1);
    let n = grid.pow(6);
    let home_sign = determinant(kin, &kin.home).signum();
    let radius = assembly::platform_radius(kin);
    let mut poses = Vec::with_capacity(n);
    const BLOCK: usize = 256;
    for block in (0..n).step_by(BLOCK) {
        let len = BLOCK.min(n - block);
        let chunks = crate::parallel::chunks(len, 4);
        let done = crate::parallel::run_chunks(&chunks, |range| {
            range
                .map(|k| grid_pose(kin, ws, grid, unflatten(block + k, grid), home_sign, radius))
                .collect::<Result<Vec<_>, _>>()
        })?;
        poses.extend(done.into_iter().flatten());
        progress(poses.len(), n);
    }
    let crossings = crossings(kin, ws, &poses, grid, home_sign);
    Ok(Scan {
        grid,
        poses,
        crossings,
    })
}

/// The grid edges whose ends lie on opposite sides, each crossing located
/// by bisection of the determinant along the edge.
fn crossings(
    kin: &Kinematics,
    ws: &Workspace,
    poses: &[GridPose],
    grid: usize,
    home_sign: f64,
) -> Vec<Crossing> {
    let mut out = Vec::new();
    let mut stride = 1;
    for axis in 0..6 {
        for (k, g) in poses.iter().enumerate() {
            if g.index[axis] + 1 < grid {
                let other = &poses[k + stride];
                if g.det_sign * other.det_sign < 0 {
                    out.push(Crossing {
                        ends: [k, k + stride],
                        at: bisect(kin, ws, &g.offsets, &other.offsets, home_sign),
                    });
                }
            }
        }
        stride *= grid;
    }
    out
}

/// The offsets between `a` and `b` where the determinant changes sign.
fn bisect(
    kin: &Kinematics,
    ws: &Workspace,
    a: &[f64; 6],
    b: &[f64; 6],
    home_sign: f64,
) -> [f64; 6] {
    let at = |t: f64| -> [f64; 6] { std::array::from_fn(|k| a[k] + (b[k] - a[k]) * t) };
    let sign = |t: f64| (determinant(kin, &ws.pose_at(&at(t))) * home_sign).signum();
    let (mut lo, mut hi) = (0.0, 1.0);
    let s_lo = sign(lo);
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (lo + hi);
        if sign(mid) == s_lo {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    at(0.5 * (lo + hi))
}
