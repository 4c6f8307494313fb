//! Newton's iteration on the six leg lengths: the legs' residuals and
//! Jacobian side by side, the exact rotation update, full steps far from
//! the solution and refined chord steps near it, step halving.

use super::certificate::{mode_at, InverseBound};
use super::lu::{Lu6, Rows};
use super::{FkError, FkSolution, NewtonOptions, Prepared};
use crate::kinematics::{Kinematics, KinematicsError};
use crate::robot::Pose;
use crate::rotation::exp_so3;
use nalgebra::{Matrix3, Vector3, Vector6};

/// Leg residuals `q_i3(pose) - (gain L_i + l_i)` with the `q_i3`
/// themselves and, when asked, the 6x6 Jacobian by rows with respect to
/// `(dp, dw)` (pose update `p + dp`, `exp(dw) R`), the six legs side by
/// side.
#[inline(always)]
pub(super) fn leg_residuals(
    kin: &Kinematics,
    targets: &[f64; 6],
    pose: &Pose,
    jac: Option<&mut Rows>,
) -> Result<(Vector6<f64>, [f64; 6]), KinematicsError> {
    let vals = kin
        .lanes
        .eval(pose, jac.is_some())
        .map_err(|(i, reason)| KinematicsError::NoInverse { leg: i + 1, reason })?;
    if let Some(jm) = jac {
        for (i, row) in jm.iter_mut().enumerate() {
            let n = Vector3::new(vals.n[0][i], vals.n[1][i], vals.n[2][i]);
            let rb = Vector3::new(vals.rb[0][i], vals.rb[1][i], vals.rb[2][i]);
            let w = rb.cross(&n);
            *row = [n[0], n[1], n[2], w[0], w[1], w[2]];
        }
    }
    let q3 = std::array::from_fn(|i| vals.q3[i]);
    Ok((Vector6::from_fn(|i, _| q3[i] - targets[i]), q3))
}

#[inline(always)]
fn max_abs(v: &Vector6<f64>) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// `exp(w) R`, exact: for a small rotation vector, Rodrigues on each
/// column `r` of `R` (`r + a w x r + b w x (w x r)`), which costs a third
/// of forming `exp(w)` and multiplying.
#[inline(always)]
pub(super) fn rotate(w: &Vector3<f64>, r: &Matrix3<f64>) -> Matrix3<f64> {
    let t2 = w.norm_squared();
    if t2 > 1e-4 {
        return exp_so3(w) * r;
    }
    // sin(t)/t = 1 - t^2/6 + t^4/120 - t^6/5040 ... and (1 - cos t)/t^2
    // = 1/2 - t^2/24 + t^4/720 - t^6/40320 ..., to t^4: for t < 0.01 the
    // first terms left out, below 2e-16 and 3e-17, multiply vectors no
    // longer than 0.01 and 1e-4, so the update is exact to rounding. No
    // division and two products deep: the update is on the iteration's
    // chain of dependent operations.
    let t4 = t2 * t2;
    let a = (1.0 - t2 * (1.0 / 6.0)) + t4 * (1.0 / 120.0);
    let b = (0.5 - t2 * (1.0 / 24.0)) + t4 * (1.0 / 720.0);
    let mut out = *r;
    for j in 0..3 {
        let c = Vector3::new(r[(0, j)], r[(1, j)], r[(2, j)]);
        let u = w.cross(&c);
        let v = w.cross(&u);
        out.set_column(j, &(c + u * a + v * b));
    }
    out
}

/// Where Newton's method stopped: the solution, its assembly mode and the
/// last factorised Jacobian.
pub(super) struct Iterated {
    pub(super) pose: Pose,
    pub(super) q3: [f64; 6],
    pub(super) iterations: usize,
    pub(super) residual: f64,
    /// The sign of the solution's Jacobian's determinant.
    pub(super) positive: bool,
    /// The last factorised Jacobian: the solution's when the iteration
    /// factorises it (`FACTOR_LAST`), maybe an earlier iterate's
    /// otherwise.
    pub(super) lu: Lu6,
}

impl Iterated {
    /// The solution, with whether its assembly mode is another than the
    /// start's.
    pub(super) fn solution(&self, mode_changed: bool) -> FkSolution {
        FkSolution {
            pose: self.pose,
            iterations: self.iterations,
            residual: self.residual,
            mode_changed,
        }
    }
}

/// A residual must fall by this factor per step for the Jacobian to be
/// kept (chord steps); otherwise it is refreshed at the current iterate.
const CONTRACTION: f64 = 0.25;

/// Above this largest leg residual (mm), every step refreshes the Jacobian
/// (full Newton); below it, the Jacobian is kept while it contracts.
const CHORD_BELOW: f64 = 0.5;

/// The iteration of [`newton_from`], from finite readings: full Newton
/// steps while the largest residual is above [`CHORD_BELOW`]; below it,
/// the factorised Jacobian is kept, and each step is Newton's step at the
/// current iterate (whose Jacobian the last evaluation gave) solved with
/// it by one refinement. The solution's Jacobian is evaluated; it is
/// factorised when `FACTOR_LAST`; otherwise its assembly mode is
/// certified against the kept factorisation where it can be
/// ([`mode_at`]), there, where the Jacobian is.
#[inline(always)]
pub(super) fn iterate<const FACTOR_LAST: bool>(
    kin: &Kinematics,
    legs: &[f64; 6],
    start: Prepared,
    opts: &NewtonOptions,
) -> Result<Iterated, FkError> {
    let targets: [f64; 6] = std::array::from_fn(|i| kin.legs[i].q3_from_reading(legs[i]));
    let Prepared {
        mut pose,
        mut q3,
        mut lu,
    } = start;
    let mut r = Vector6::from_fn(|i, _| q3[i] - targets[i]);
    let mut err = max_abs(&r);
    // `lu` is the factorised Jacobian at `pose` while `fresh`; otherwise
    // it is an earlier iterate's, and `at_pose` the one here, evaluated.
    let mut fresh = true;
    let mut at_pose = [[0.0; 6]; 6];
    // The kept factorisation's bound for the mode's certificate, computed
    // when it is first kept, off the next step's chain.
    let mut kept = InverseBound {
        inverse: f64::NAN,
        per_arm: f64::NAN,
    };
    let mut it = 0;
    let mut jac = [[0.0; 6]; 6];
    while err > opts.tolerance {
        if it == opts.max_iterations {
            return Err(FkError::Diverged {
                iterations: it,
                residual: err,
            });
        }
        it += 1;
        let mut step = lu.solve(&r);
        if !fresh {
            // Newton's step at `pose`, `J step = r`, with the kept
            // Jacobian as preconditioner: one refinement. Its error is
            // the step's times |I - J_kept^-1 J|, squared.
            let rho = r - times(&at_pose, &step);
            step += lu.solve(&rho);
        }
        if !step.iter().all(|x| x.is_finite()) {
            return Err(FkError::Singular { iteration: it });
        }
        let full = err > CHORD_BELOW;
        let trial = update(&pose, &step, 1.0);
        if let Ok((rt, qt)) = leg_residuals(kin, &targets, &trial, Some(&mut jac)) {
            let et = max_abs(&rt);
            if et <= opts.tolerance && !FACTOR_LAST {
                // Here, where `jac` is: moving it out to certify it cost
                // more than the certificate.
                return Ok(Iterated {
                    pose: trial,
                    q3: qt,
                    iterations: it,
                    residual: et,
                    positive: mode_at(
                        &lu,
                        &if fresh { InverseBound::new(&lu) } else { kept },
                        &jac,
                        it,
                    )?,
                    lu,
                });
            }
            if (full && et < err) || et <= opts.tolerance {
                lu.matrix = jac;
                lu.factor_at(it)?;
                (pose, q3, r, err, fresh) = (trial, qt, rt, et, true);
                continue;
            }
            if !full && (et <= CONTRACTION * err || (fresh && et < err)) {
                if fresh && !FACTOR_LAST {
                    kept = InverseBound::new(&lu);
                }
                at_pose = jac;
                (pose, q3, r, err, fresh) = (trial, qt, rt, et, false);
                continue;
            }
        }
        if !fresh {
            // The kept Jacobian no longer contracts: factorise the one here.
            lu.matrix = at_pose;
            lu.factor_at(it)?;
            fresh = true;
            continue;
        }
        let (tp, tr, tq, te) =
            try_steps(kin, &targets, &pose, &step, err, opts).ok_or(FkError::Diverged {
                iterations: it,
                residual: err,
            })?;
        lu.refresh(kin, &targets, &tp, it)?;
        (pose, q3, r, err, fresh) = (tp, tq, tr, te, true);
    }
    Ok(Iterated {
        pose,
        q3,
        iterations: it,
        residual: err,
        positive: lu.positive,
        lu,
    })
}

/// `J x`, `J` by rows, each row's sum as a tree.
#[inline(always)]
fn times(j: &Rows, x: &Vector6<f64>) -> Vector6<f64> {
    Vector6::from_fn(|i, _| {
        let r = &j[i];
        (r[0] * x[0] + r[1] * x[1]) + (r[2] * x[2] + r[3] * x[3]) + (r[4] * x[4] + r[5] * x[5])
    })
}

/// The pose after a Newton step scaled by `t`.
#[inline(always)]
fn update(pose: &Pose, step: &Vector6<f64>, t: f64) -> Pose {
    let dp = Vector3::new(step[0], step[1], step[2]) * t;
    let dw = Vector3::new(step[3], step[4], step[5]) * t;
    Pose {
        r: rotate(&(-dw), &pose.r),
        p: pose.p - dp,
    }
}

/// The first of the halved steps that reduces the largest residual.
#[inline(always)]
fn try_steps(
    kin: &Kinematics,
    targets: &[f64; 6],
    pose: &Pose,
    step: &Vector6<f64>,
    err: f64,
    opts: &NewtonOptions,
) -> Option<(Pose, Vector6<f64>, [f64; 6], f64)> {
    let mut t = 0.5;
    for _ in 0..12 {
        let trial = update(pose, step, t);
        if let Ok((rt, q3)) = leg_residuals(kin, targets, &trial, None) {
            let et = max_abs(&rt);
            if et < err || et <= opts.tolerance {
                return Some((trial, rt, q3, et));
            }
        }
        t *= 0.5;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::fk::newton;
    use crate::kinematics::fk::test_support::example_and_poses;

    /// The column-wise Rodrigues update equals `exp(w) R` to rounding, on
    /// both sides of the series' threshold (`|w|^2 = 1e-4`), and keeps `R`
    /// orthonormal.
    #[test]
    fn rotate_equals_the_exponential_times_r() {
        let r = exp_so3(&Vector3::new(0.3, -0.5, 0.9));
        for (k, scale) in [1e-9, 1e-6, 1e-3, 9.9e-3, 1.01e-2, 0.3]
            .into_iter()
            .enumerate()
        {
            let w = Vector3::new(0.6, -0.48, 0.64) * scale;
            let got = rotate(&w, &r);
            let want = exp_so3(&w) * r;
            let err = (got - want).abs().max();
            assert!(err < 4e-16, "case {k}: |w| = {scale}, error {err:e}");
            let ortho = (got.transpose() * got - Matrix3::identity()).abs().max();
            assert!(ortho < 1e-15, "case {k}: orthogonality {ortho:e}");
        }
    }

    /// The bench's nearby start (0.01 to 0.02 mm and 2.4e-4 rad away, leg
    /// residuals about 0.065 mm) converges in two steps for every one of
    /// 256 poses (three, with plain chord steps), and from home in four,
    /// to the inverse kinematics' pose within 1e-10 mm.
    #[test]
    fn refined_steps_converge_in_two_from_a_nearby_start() {
        let (kin, poses) = example_and_poses(256, 1);
        let opts = NewtonOptions::default();
        let (mut nearby, mut home) = (vec![], vec![]);
        for p in &poses {
            let legs = kin.readings(&kin.inverse(p).unwrap()).legs;
            let near = Pose {
                r: exp_so3(&Vector3::new(1e-4, -2e-4, 1e-4)) * p.r,
                p: p.p + Vector3::new(0.01, -0.02, 0.015),
            };
            for (start, counts) in [(&near, &mut nearby), (&kin.home, &mut home)] {
                let sol = newton(&kin, &legs, start, &opts).unwrap();
                assert!(sol.residual <= opts.tolerance);
                assert!(
                    (sol.pose.p - p.p).abs().max() < 1e-10,
                    "{:?}",
                    sol.pose.p - p.p
                );
                assert!(!sol.mode_changed);
                counts.push(sol.iterations);
            }
        }
        assert!(nearby.iter().all(|&n| n == 2), "{nearby:?}");
        assert!(home.iter().all(|&n| n == 4), "{home:?}");
    }
}
