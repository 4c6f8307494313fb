//! Forward kinematics: the platform pose from the six leg readings by
//! Newton's method, or in closed form from leg readings plus U-joint
//! encoders (each `B_i` known in `o`, then a proper-rotation Procrustes fit).

use super::{Kinematics, KinematicsError};
use crate::robot::Pose;
use crate::rotation::{exp_so3, kabsch};
use nalgebra::{Matrix6, Vector3, Vector6};

/// Why forward kinematics gave no pose.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FkError {
    /// Newton's method did not reach the tolerance.
    #[error("Newton forward kinematics did not converge: leg residual {residual:.3e} mm after {iterations} iterations")]
    Diverged {
        /// Iterations done.
        iterations: usize,
        /// Largest leg residual reached (mm).
        residual: f64,
    },
    /// The Jacobian became singular (a singular configuration).
    #[error("singular configuration at Newton iteration {iteration}: the leg Jacobian is not invertible")]
    Singular {
        /// Iteration at which it happened.
        iteration: usize,
    },
    /// The start pose itself cannot be evaluated.
    #[error("start pose is not computable: {0}")]
    Start(KinematicsError),
    /// The six leg points do not determine a rotation.
    #[error("the leg points are degenerate (collinear): no rotation can be fitted")]
    Degenerate,
    /// A reading was NaN or infinite.
    #[error("a reading is not a finite number")]
    NonFinite,
}

/// Settings of Newton's method.
#[derive(Clone, Copy, Debug)]
pub struct NewtonOptions {
    /// Convergence when every leg residual is at most this (mm).
    pub tolerance: f64,
    /// Iteration limit.
    pub max_iterations: usize,
}

impl Default for NewtonOptions {
    fn default() -> Self {
        NewtonOptions {
            tolerance: 1e-10,
            max_iterations: 50,
        }
    }
}

/// A converged forward-kinematics solution.
#[derive(Clone, Copy, Debug)]
pub struct FkSolution {
    /// The platform pose.
    pub pose: Pose,
    /// Newton iterations used.
    pub iterations: usize,
    /// Largest leg residual at the solution (mm).
    pub residual: f64,
}

/// Leg residuals `q_i3(pose) - (gain L_i + l_i)` and, when asked, the 6x6
/// Jacobian with respect to `(dp, dw)` (pose update `p + dp`,
/// `exp(dw) R`).
fn leg_residuals(
    kin: &Kinematics,
    targets: &[f64; 6],
    pose: &Pose,
    jac: Option<&mut Matrix6<f64>>,
) -> Result<Vector6<f64>, KinematicsError> {
    let mut r = Vector6::zeros();
    let mut jm = Matrix6::zeros();
    for i in 0..6 {
        let leg = &kin.legs[i];
        let rb = pose.r * leg.b;
        let v = leg.ra.transpose() * (pose.p + rb - leg.a);
        let (q3, grad) = leg
            .q3_with_gradient(&v)
            .map_err(|reason| KinematicsError::NoInverse { leg: i + 1, reason })?;
        r[i] = q3 - targets[i];
        let n = leg.ra * grad;
        let w = rb.cross(&n);
        for k in 0..3 {
            jm[(i, k)] = n[k];
            jm[(i, 3 + k)] = w[k];
        }
    }
    if let Some(j) = jac {
        *j = jm;
    }
    Ok(r)
}

fn max_abs(v: &Vector6<f64>) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// Pose from the six leg readings by Newton's method from `start`, with an
/// exact rotation update and step halving when a step does not reduce the
/// residual. Divergence is an error, never a wrong pose.
pub fn newton(
    kin: &Kinematics,
    legs: &[f64; 6],
    start: &Pose,
    opts: &NewtonOptions,
) -> Result<FkSolution, FkError> {
    if legs.iter().any(|x| !x.is_finite()) {
        return Err(FkError::NonFinite);
    }
    let targets: [f64; 6] = std::array::from_fn(|i| kin.legs[i].q3_from_reading(legs[i]));
    let mut pose = *start;
    let mut jac = Matrix6::zeros();
    let mut r = leg_residuals(kin, &targets, &pose, Some(&mut jac)).map_err(FkError::Start)?;
    let mut err = max_abs(&r);
    for it in 0..=opts.max_iterations {
        if err <= opts.tolerance {
            return Ok(FkSolution {
                pose,
                iterations: it,
                residual: err,
            });
        }
        if it == opts.max_iterations {
            break;
        }
        let step = jac
            .lu()
            .solve(&r)
            .ok_or(FkError::Singular { iteration: it })?;
        if !step.iter().all(|x| x.is_finite()) {
            return Err(FkError::Singular { iteration: it });
        }
        let mut t = 1.0;
        let mut accepted = false;
        for _ in 0..12 {
            let dp = Vector3::new(step[0], step[1], step[2]) * t;
            let dw = Vector3::new(step[3], step[4], step[5]) * t;
            let trial = Pose {
                r: exp_so3(&(-dw)) * pose.r,
                p: pose.p - dp,
            };
            let mut jt = Matrix6::zeros();
            if let Ok(rt) = leg_residuals(kin, &targets, &trial, Some(&mut jt)) {
                let et = max_abs(&rt);
                if et < err || et <= opts.tolerance {
                    pose = trial;
                    r = rt;
                    jac = jt;
                    err = et;
                    accepted = true;
                    break;
                }
            }
            t *= 0.5;
        }
        if !accepted {
            return Err(FkError::Diverged {
                iterations: it + 1,
                residual: err,
            });
        }
    }
    Err(FkError::Diverged {
        iterations: opts.max_iterations,
        residual: err,
    })
}

/// Pose in closed form from leg readings (mm) and U-joint encoders (rad):
/// each `B_i = a_i + Ra_i T_i(q)` is known in `o`, and the pose is the
/// proper-rotation least-squares fit of the platform points onto them.
pub fn closed_form(
    kin: &Kinematics,
    legs: &[f64; 6],
    phi: &[[f64; 2]; 6],
) -> Result<Pose, FkError> {
    if legs
        .iter()
        .chain(phi.iter().flatten())
        .any(|x| !x.is_finite())
    {
        return Err(FkError::NonFinite);
    }
    let world: [Vector3<f64>; 6] = std::array::from_fn(|i| {
        let q = kin.joints_from_readings(i, legs[i], phi[i]);
        kin.legs[i].point(&q)
    });
    let local: [Vector3<f64>; 6] = std::array::from_fn(|i| kin.legs[i].b);
    let (r, p) = kabsch(&local, &world).ok_or(FkError::Degenerate)?;
    Ok(Pose { r, p })
}
