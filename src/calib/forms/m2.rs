//! M-II, Procrustes form (preferred): per configuration, the free platform
//! pose is fitted to the six leg points `P_i = a_i + Ra_i T_i(q)`
//! (proper-rotation Procrustes, then weighted Gauss-Newton when weighted),
//! and the 18 residuals are `P_i - (p + R b_i)`.
//!
//! The fitted pose is the configuration's latent (a free one), eliminated
//! by the Schur complement in the normal equations: each leg's three rows
//! are one group over its own block, with their pose derivatives. At the
//! fitted pose `U^T r = 0`, so the reduced gradient `J^T M r` is the exact
//! gradient of the cost with the pose eliminated (variable projection),
//! and `J^T M J` is its Gauss-Newton matrix (without the second-order term
//! in the residuals that the implicit function theorem would add). The
//! minimum is the same; the rows stay sparse per leg.

use super::{failure_of, per_config, EvalError, EvalFailure, Formulation, RowInfo, Weighting};
use crate::calib::blocks::{ConfigWork, Eval, ParamBlock, MAX_LATENT};
use crate::calib::chol6::Chol6;
use crate::calib::model::{CalibModel, LegPoint};
use crate::params::{leg_offset, LEG_PARAMS};
use crate::robot::Pose;
use crate::rotation::{exp_so3, kabsch, skew};
use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};

/// A leg point's weight `W_i` and the transposed factor `L_i^T` of
/// `W_i = L_i L_i^T`.
type LegWeight = (Matrix3<f64>, Matrix3<f64>);

/// The lower Cholesky factors `L_i` of a configuration's six leg-point
/// weights `W_i = L_i L_i^T`, packed by rows (`L[a][b]` at `a (a + 1) / 2
/// + b`).
type PackedFactors = [[f64; 6]; 6];

/// The Procrustes-form M-II equations (needs legs and encoders).
pub struct M2<'a> {
    legs: &'a [[f64; 6]],
    phi: &'a [[[f64; 2]; 6]],
    /// Per configuration, its leg-point weights at the reference
    /// parameters (when weighted; NaN where they cannot be computed):
    /// they depend only on the data, so they are computed once.
    factors: Vec<PackedFactors>,
    /// Why, for those configurations, in configuration order.
    failures: Vec<(usize, EvalFailure)>,
}

impl<'a> M2<'a> {
    /// Equations over leg and encoder readings, optionally weighted.
    pub fn new(
        legs: &'a [[f64; 6]],
        phi: &'a [[[f64; 2]; 6]],
        weights: Option<Weighting>,
    ) -> M2<'a> {
        let (factors, failures) = match &weights {
            Some(w) => per_config(legs.len(), [[f64::NAN; 6]; 6], |k| {
                leg_factors(w, &legs[k], &phi[k])
            }),
            None => (Vec::new(), Vec::new()),
        };
        M2 {
            legs,
            phi,
            factors,
            failures,
        }
    }

    /// Per-leg weight `W_i` (inverse covariance of `P_i`) and `L_i^T` with
    /// `W_i = L_i L_i^T`.
    fn leg_weights(&self, k: usize) -> Result<[LegWeight; 6], EvalFailure> {
        let mut out = [(Matrix3::identity(), Matrix3::identity()); 6];
        let Some(packed) = self.factors.get(k) else {
            return Ok(out);
        };
        if packed[0][0].is_nan() {
            return Err(failure_of(&self.failures, k));
        }
        for (slot, p) in out.iter_mut().zip(packed) {
            let l = Matrix3::new(p[0], 0.0, 0.0, p[1], p[2], 0.0, p[3], p[4], p[5]);
            *slot = (l * l.transpose(), l.transpose());
        }
        Ok(out)
    }

    /// The pose fitted to the leg points `lp`: Kabsch, then weighted
    /// Gauss-Newton when weighted.
    fn fit(
        &self,
        model: &CalibModel,
        lp: &[LegPoint; 6],
        weights: &[LegWeight; 6],
    ) -> Result<Pose, EvalFailure> {
        let pts: [Vector3<f64>; 6] = std::array::from_fn(|i| lp[i].p);
        let bs: [Vector3<f64>; 6] = std::array::from_fn(|i| model.legs[i].b);
        let (mut r, mut p) = kabsch(&bs, &pts).ok_or(EvalFailure::DegeneratePoints)?;
        if !self.factors.is_empty() {
            // Gauss-Newton from the unweighted fit. It stops once a step
            // lowers the weighted cost by less than its rounding (1e-16 of
            // it): what is left of the pose error then moves the cost far
            // below that, and the normal equations eliminate the pose's
            // first-order response anyway.
            for _ in 0..20 {
                let mut h = Matrix6::zeros();
                let mut g = Vector6::zeros();
                let mut cost = 0.0;
                for i in 0..6 {
                    let c = r * bs[i];
                    let e = pts[i] - p - c;
                    let jx = pose_jacobian(&c);
                    let w = &weights[i].0;
                    let we = w * e;
                    h += jx.transpose() * w * jx;
                    g += jx.transpose() * we;
                    cost += e.dot(&we);
                }
                let step = Chol6::new(&h)
                    .ok_or(EvalFailure::SingularPoseFit)?
                    .solve(&(-g));
                p += Vector3::new(step[0], step[1], step[2]);
                r = exp_so3(&Vector3::new(step[3], step[4], step[5])) * r;
                let reduction = -g.dot(&step);
                if reduction <= 1e-16 * cost || step.norm() < 1e-15 * (1.0 + p.norm()) {
                    break;
                }
            }
        }
        Ok(Pose { r, p })
    }
}

/// The packed factors `L_i` of one configuration's leg-point weights
/// `W_i = L_i L_i^T` (`W_i` the inverse covariance of `P_i` from the leg
/// and encoder noise) at the reference parameters of `w`.
fn leg_factors(
    w: &Weighting,
    legs: &[f64; 6],
    phi: &[[f64; 2]; 6],
) -> Result<PackedFactors, EvalFailure> {
    let mut out = [[0.0; 6]; 6];
    for (i, slot) in out.iter_mut().enumerate() {
        let s = w.leg_point_covariance(i, legs[i], phi[i]);
        let wi = s.try_inverse().ok_or(EvalFailure::SingularCovariance)?;
        let l = wi.cholesky().ok_or(EvalFailure::SingularCovariance)?.l();
        *slot = [
            l[(0, 0)],
            l[(1, 0)],
            l[(1, 1)],
            l[(2, 0)],
            l[(2, 1)],
            l[(2, 2)],
        ];
    }
    Ok(out)
}

fn pose_jacobian(c: &Vector3<f64>) -> SMatrix<f64, 3, 6> {
    let mut j = SMatrix::<f64, 3, 6>::zeros();
    j.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(-Matrix3::identity()));
    j.fixed_view_mut::<3, 3>(0, 3).copy_from(&skew(c));
    j
}

impl Formulation for M2<'_> {
    fn configs(&self) -> usize {
        self.legs.len()
    }

    fn rows(&self) -> Vec<RowInfo> {
        super::leg_point_rows()
    }

    fn eliminated_per_config(&self) -> usize {
        6 // the fitted platform pose
    }

    fn eval(
        &self,
        model: &CalibModel,
        k: usize,
        work: &mut ConfigWork,
        mode: Eval,
    ) -> Result<(), EvalError> {
        let mut lp = [LegPoint::ZERO; 6];
        let weights = self.points_and_weights(model, k, &mut lp)?;
        let pose = self.fit(model, &lp, &weights).map_err(|f| f.at(k))?;
        rows(model, &lp, &weights, &pose, work, mode);
        Ok(())
    }
}

impl M2<'_> {
    /// Configuration `k`'s leg points at the parameters of `model` and
    /// their weights, written into `lp` (2.7 kB: returning them by value
    /// copied them several times per configuration).
    fn points_and_weights(
        &self,
        model: &CalibModel,
        k: usize,
        lp: &mut [LegPoint; 6],
    ) -> Result<[LegWeight; 6], EvalError> {
        let (legs, phi) = (&self.legs[k], &self.phi[k]);
        for (i, slot) in lp.iter_mut().enumerate() {
            model.leg_point_into(i, legs[i], phi[i], slot);
        }
        self.leg_weights(k).map_err(|f| f.at(k))
    }

    /// Configuration `k`'s platform pose fitted to its leg points at the
    /// parameters of `model`.
    pub fn fitted(&self, model: &CalibModel, k: usize) -> Result<Pose, EvalError> {
        let mut lp = [LegPoint::ZERO; 6];
        let weights = self.points_and_weights(model, k, &mut lp)?;
        self.fit(model, &lp, &weights).map_err(|f| f.at(k))
    }

    /// Configuration `k`'s rows at platform pose `pose` (the latent).
    pub fn rows_at(
        &self,
        model: &CalibModel,
        k: usize,
        pose: &Pose,
        work: &mut ConfigWork,
        mode: Eval,
    ) -> Result<(), EvalError> {
        let mut lp = [LegPoint::ZERO; 6];
        let weights = self.points_and_weights(model, k, &mut lp)?;
        rows(model, &lp, &weights, pose, work, mode);
        Ok(())
    }
}

/// The rows at platform pose `pose`: per leg, `P_i - (p + R b_i)`
/// whitened, its piece over the leg's block and its derivatives in the
/// pose `(p + dp, exp(dw) R)`.
fn rows(
    model: &CalibModel,
    lp: &[LegPoint; 6],
    weights: &[LegWeight; 6],
    pose: &Pose,
    work: &mut ConfigWork,
    mode: Eval,
) {
    let jac = mode.jacobian();
    work.begin(MAX_LATENT);
    for (i, (lp, (_, lt))) in lp.iter().zip(weights).enumerate() {
        let g = work.group(3, &[ParamBlock::Leg(i)], jac);
        let c = pose.r * model.legs[i].b;
        let e = lp.p - pose.p - c;
        let re = lt * e;
        let jx = lt * pose_jacobian(&c);
        for q in 0..3 {
            work.set_whitened(3 * i + q, e[q], re[q]);
            for (z, v) in work.jz_row_mut(3 * i + q).iter_mut().enumerate() {
                *v = jx[(q, z)];
            }
        }
        if jac {
            let piece = work.piece_mut(g, 0);
            for col in 0..LEG_PARAMS {
                let de = if (leg_offset::B..leg_offset::B + 3).contains(&col) {
                    -pose.r.column(col - leg_offset::B).into_owned()
                } else {
                    lp.dparam[col]
                };
                let wd = lt * de;
                for q in 0..3 {
                    piece[q * LEG_PARAMS + col] = wd[q];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_fails_weighted_only, zero_leg_noise};
    use super::*;

    /// A configuration whose leg-point weights cannot be computed (a leg
    /// sensor with zero noise leaves a rank-2 covariance) fails with its
    /// own index and cause, in either evaluation mode; unweighted it
    /// evaluates.
    #[test]
    fn weights_that_cannot_be_computed_fail_their_configuration() {
        let (data, params, w) = zero_leg_noise();
        let (legs, phi) = (data.legs.unwrap(), data.encoders.unwrap());
        let weighted = M2::new(&legs, &phi, Some(w));
        let plain = M2::new(&legs, &phi, None);
        assert_fails_weighted_only(&weighted, &plain, &params, 18);
    }
}
