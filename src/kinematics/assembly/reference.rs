//! An independent search for the real solutions of the point model: real
//! Newton's method on the pose from many seeded random starts, the
//! distinct converged poses kept. It shares nothing with the homotopy; the
//! tests hold the homotopy to it, and the start system's generator uses it
//! on Dietmaier's platform.

use super::PointModel;
use crate::robot::Pose;
use crate::rotation::exp_so3;
use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector3, Vector6};
use rand::{Rng, SeedableRng};

/// The residuals `|R x_i + t − X_i|² − L_i²` and their Jacobian with
/// respect to `(dt, dw)`, `R <- exp(dw) R`.
fn residuals(m: &PointModel, l: &[f64; 6], pose: &Pose) -> (Vector6<f64>, Matrix6<f64>) {
    let mut r = Vector6::zeros();
    let mut j = Matrix6::zeros();
    for i in 0..6 {
        let rx = pose.r * m.platform[i];
        let d = rx + pose.p - m.base[i];
        r[i] = d.norm_squared() - l[i] * l[i];
        let dw = rx.cross(&d) * 2.0;
        for k in 0..3 {
            j[(i, k)] = 2.0 * d[k];
            j[(i, 3 + k)] = dw[k];
        }
    }
    (r, j)
}

/// Newton from `start`: the pose where every leg length is met to `1e-13`
/// relative, or `None`.
pub(crate) fn newton(m: &PointModel, l: &[f64; 6], start: &Pose) -> Option<Pose> {
    let scale = l.iter().fold(0.0, |a: f64, b| a.max(b * b));
    let mut pose = *start;
    for _ in 0..60 {
        let (r, j) = residuals(m, l, &pose);
        if r.amax() <= 1e-13 * scale {
            return Some(pose);
        }
        let step = j.lu().solve(&-r)?;
        if !step.iter().all(|x| x.is_finite()) || step.norm() > 1e3 * scale.sqrt() {
            return None;
        }
        pose = Pose {
            p: pose.p + Vector3::new(step[0], step[1], step[2]),
            r: exp_so3(&Vector3::new(step[3], step[4], step[5])) * pose.r,
        };
    }
    None
}

/// The distance between two poses, translation plus rotation (Frobenius).
fn apart(a: &Pose, b: &Pose) -> f64 {
    (a.p - b.p).norm() + (a.r - b.r).norm()
}

/// The distinct real solutions found by Newton from `starts` random poses
/// (uniform rotations, translations uniform in a cube of half-side
/// `reach`), seeded by `seed`.
pub(crate) fn many_start(
    m: &PointModel,
    l: &[f64; 6],
    starts: usize,
    reach: f64,
    seed: u64,
) -> Vec<Pose> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut found: Vec<Pose> = Vec::new();
    for _ in 0..starts {
        let q = nalgebra::Quaternion::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let r: Matrix3<f64> = UnitQuaternion::from_quaternion(q)
            .to_rotation_matrix()
            .into_inner();
        let p = Vector3::from_fn(|_, _| rng.random_range(-reach..reach));
        if let Some(sol) = newton(m, l, &Pose { r, p }) {
            if found.iter().all(|f| apart(f, &sol) > 1e-6 * (1.0 + reach)) {
                found.push(sol);
            }
        }
    }
    found
}
