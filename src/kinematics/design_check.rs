//! The one check that a robot's design can work at all, before any use of
//! it: no leg of zero length at home, no two base or platform joints in
//! one place (with [`crate::params::degenerate`]), and a leg Jacobian of
//! full rank at home (a design singular
//! there cannot be calibrated or driven). Robot files and `new-robot` run
//! it; so does anything else that takes a design.

use super::Kinematics;
use crate::robot::Robot;
use nalgebra::Vector3;

/// A leg shorter than this (mm) at home has zero length.
const COINCIDENT_MM: f64 = 1e-6;

/// Singular values of the leg Jacobian below this fraction of the largest
/// count as zero.
const RANK_TOLERANCE: f64 = 1e-9;

/// Why a design cannot work.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DesignFault {
    /// A leg whose length at home is not a finite number.
    #[error("leg {leg} has no finite length at home (its joints are beyond the range of numbers)")]
    NotFinite {
        /// The leg (1-based).
        leg: usize,
    },
    /// A leg of zero length at home.
    #[error("leg {leg} has zero length at home (its base joint is its platform joint there)")]
    ZeroLength {
        /// The leg (1-based).
        leg: usize,
    },
    /// Joints in one place, or no gauge frame (`params::degenerate`).
    #[error("{0}")]
    Geometry(crate::params::GeometryError),
    /// The leg Jacobian at home is singular.
    #[error("the design is singular at home: the leg Jacobian has rank {rank} of 6 (singular values relative to the largest: {relative}); the legs cannot hold the platform there (check the joint angles: platform joints at their base joints' angles make the legs parallel in pairs)")]
    SingularAtHome {
        /// The numerical rank.
        rank: usize,
        /// The singular values over the largest, in words.
        relative: String,
    },
}

/// The faults of a design (empty: none).
pub fn design_faults(robot: &Robot) -> Vec<DesignFault> {
    let kin = Kinematics::new(robot);
    let home = robot.workspace.home();
    let a: Vec<Vector3<f64>> = kin.legs.iter().map(|l| l.a).collect();
    let b: Vec<Vector3<f64>> = (0..6).map(|i| kin.platform_point(i, &home)).collect();
    let mut faults = Vec::new();
    for i in 0..6 {
        let length = (b[i] - a[i]).norm();
        if !length.is_finite() {
            faults.push(DesignFault::NotFinite { leg: i + 1 });
        } else if length < COINCIDENT_MM {
            faults.push(DesignFault::ZeroLength { leg: i + 1 });
        }
    }
    if let Err(e) = crate::params::degenerate(&robot.geometry) {
        faults.push(DesignFault::Geometry(e));
    }
    if faults.is_empty() {
        faults.extend(singular_at_home(&a, &b, &home.p));
    }
    faults
}

/// The leg Jacobian at home (rows: the unit leg direction and its moment
/// about the platform origin) and its rank.
fn singular_at_home(
    a: &[Vector3<f64>],
    b: &[Vector3<f64>],
    p: &Vector3<f64>,
) -> Option<DesignFault> {
    let j = super::jacobian::leg_jacobian(a, b, p);
    let sv = j.singular_values();
    let max = sv.max();
    let rank = sv.iter().filter(|s| **s > RANK_TOLERANCE * max).count();
    if rank == 6 {
        return None;
    }
    let mut rel: Vec<f64> = sv.iter().map(|s| s / max).collect();
    rel.sort_by(|x, y| y.total_cmp(x));
    let relative = rel
        .iter()
        .map(|r| format!("{r:.1e}"))
        .collect::<Vec<_>>()
        .join(", ");
    Some(DesignFault::SingularAtHome { rank, relative })
}
