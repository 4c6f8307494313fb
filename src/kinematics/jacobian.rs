//! The leg Jacobian of the point model at a pose: row `i` is leg `i`'s unit
//! direction `n_i` and its moment `(B_i − p) × n_i` about the platform
//! origin, the moments divided by the platform's size so that both halves
//! weigh alike. Its determinant's sign is the side of the singularity
//! surface; its condition number how far the pose is from it.

use super::Kinematics;
use crate::robot::Pose;
use nalgebra::{Matrix6, Vector3};

/// The leg Jacobian for base joints `a`, platform joints `b` (in the base
/// frame) and the platform origin `p`.
pub fn leg_jacobian(a: &[Vector3<f64>], b: &[Vector3<f64>], p: &Vector3<f64>) -> Matrix6<f64> {
    let size = b
        .iter()
        .map(|x| (x - p).norm())
        .fold(0.0, f64::max)
        .max(1.0);
    let mut j = Matrix6::zeros();
    for i in 0..6 {
        let n = (b[i] - a[i]).normalize();
        let m = (b[i] - p).cross(&n) / size;
        for k in 0..3 {
            j[(i, k)] = n[k];
            j[(i, 3 + k)] = m[k];
        }
    }
    j
}

/// The leg Jacobian of a robot at a pose.
pub fn at_pose(kin: &Kinematics, pose: &Pose) -> Matrix6<f64> {
    let a: Vec<Vector3<f64>> = kin.legs.iter().map(|l| l.a).collect();
    let b: Vec<Vector3<f64>> = (0..6).map(|i| kin.platform_point(i, pose)).collect();
    leg_jacobian(&a, &b, &pose.p)
}

/// The 2-norm condition number of a Jacobian (infinite when singular).
pub fn condition(j: &Matrix6<f64>) -> f64 {
    let sv = j.singular_values();
    let (max, min) = (sv.max(), sv.min());
    if min > 0.0 {
        max / min
    } else {
        f64::INFINITY
    }
}
