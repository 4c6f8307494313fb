//! Textbook Newton forward kinematics: the leg lengths of [`Kinematics`]
//! one leg at a time, their Jacobian by central differences, nalgebra's
//! LU, and the step halved until the largest residual falls. Slow and
//! plain, it shares nothing with the fast iteration but the leg model:
//! the tests hold the fast one to it.

use super::{FkError, FkSolution, NewtonOptions};
use crate::kinematics::Kinematics;
use crate::robot::Pose;
use crate::rotation::exp_so3;
use nalgebra::{Matrix6, Vector3, Vector6};

/// The pose moved by `step`: `p + dp`, `exp(dw) R`.
fn moved(pose: &Pose, step: &Vector6<f64>) -> Pose {
    let dw = Vector3::new(step[3], step[4], step[5]);
    Pose {
        r: exp_so3(&dw) * pose.r,
        p: pose.p + Vector3::new(step[0], step[1], step[2]),
    }
}

/// Leg lengths at `pose` minus `targets`.
fn residuals(kin: &Kinematics, targets: &[f64; 6], pose: &Pose) -> Result<Vector6<f64>, FkError> {
    let mut r = Vector6::zeros();
    for i in 0..6 {
        r[i] = kin.leg_length(i, pose).map_err(FkError::Start)? - targets[i];
    }
    Ok(r)
}

/// The Jacobian of the leg lengths with respect to `(dp, dw)`, by central
/// differences of 1e-6 (mm and rad).
fn jacobian(kin: &Kinematics, pose: &Pose) -> Result<Matrix6<f64>, FkError> {
    let h = 1e-6;
    let mut j = Matrix6::zeros();
    for c in 0..6 {
        let e = Vector6::from_fn(|k, _| if k == c { h } else { 0.0 });
        let plus = residuals(kin, &[0.0; 6], &moved(pose, &e))?;
        let minus = residuals(kin, &[0.0; 6], &moved(pose, &-e))?;
        j.set_column(c, &((plus - minus) / (2.0 * h)));
    }
    Ok(j)
}

/// Pose from the six leg readings by Newton's method from `start`, with
/// whether the solution's Jacobian determinant has another sign than the
/// start's (another assembly mode).
pub fn newton(
    kin: &Kinematics,
    legs: &[f64; 6],
    start: &Pose,
    opts: &NewtonOptions,
) -> Result<FkSolution, FkError> {
    if !legs.iter().all(|x| x.is_finite()) {
        return Err(FkError::NonFinite);
    }
    let targets: [f64; 6] = std::array::from_fn(|i| kin.legs[i].q3_from_reading(legs[i]));
    let start_sign = jacobian(kin, start)?.determinant() > 0.0;
    let mut pose = *start;
    let mut r = residuals(kin, &targets, &pose)?;
    for it in 0..=opts.max_iterations {
        let err = r.amax();
        if err <= opts.tolerance {
            let sign = jacobian(kin, &pose)?.determinant() > 0.0;
            return Ok(FkSolution {
                pose,
                iterations: it,
                residual: err,
                mode_changed: sign != start_sign,
            });
        }
        if it == opts.max_iterations {
            break;
        }
        let step = jacobian(kin, &pose)?
            .lu()
            .solve(&-r)
            .ok_or(FkError::Singular { iteration: it + 1 })?;
        let mut t = 1.0;
        loop {
            let trial = moved(&pose, &(step * t));
            if let Ok(rt) = residuals(kin, &targets, &trial) {
                if rt.amax() < err {
                    (pose, r) = (trial, rt);
                    break;
                }
            }
            t *= 0.5;
            if t < 1e-4 {
                return Err(FkError::Diverged {
                    iterations: it + 1,
                    residual: err,
                });
            }
        }
    }
    Err(FkError::Diverged {
        iterations: opts.max_iterations,
        residual: r.amax(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::fk::test_support::example_and_poses;

    /// The fast Newton and this one reach the same pose (to 1e-9 mm and
    /// rad) and the same assembly flag from home, for 1,000 random
    /// reachable poses of the example robot and for 200 of a robot with
    /// U-joint defects (`d_i` of 1 to 3 mm, `beta_i` of 0.5 deg).
    #[test]
    fn the_fast_newton_equals_the_textbook_one() {
        let opts = NewtonOptions::default();
        let (kin, poses) = example_and_poses(1000, 11);
        let mut robot = crate::robot::example_robot();
        for (i, leg) in robot.geometry.legs.iter_mut().enumerate() {
            leg.d = 1.0 + 0.4 * i as f64;
            leg.beta = 0.5f64.to_radians();
        }
        let defects = Kinematics::new(&robot);
        let mut compared = 0;
        for (kin, poses) in [(&kin, &poses[..]), (&defects, &poses[..200])] {
            for (k, p) in poses.iter().enumerate() {
                let Ok(j) = kin.inverse(p) else { continue };
                let legs = kin.readings(&j).legs;
                let fast = super::super::newton(kin, &legs, &kin.home, &opts).unwrap();
                let slow = newton(kin, &legs, &kin.home, &opts).unwrap();
                let (dp, dr) = fast.pose.distance(&slow.pose);
                assert!(dp < 1e-9 && dr < 1e-9, "pose {k}: {dp:e} mm, {dr:e} rad");
                assert!((slow.pose.p - p.p).norm() < 1e-9, "pose {k}");
                assert_eq!(fast.mode_changed, slow.mode_changed, "pose {k}");
                compared += 1;
            }
        }
        assert!(compared >= 1150, "{compared} compared");
    }
}
