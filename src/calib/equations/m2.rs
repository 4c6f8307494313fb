//! M-II, Procrustes form (preferred): per configuration, the free platform
//! pose is eliminated by fitting `(R, p)` to the six leg points
//! `P_i = a_i + Ra_i T_i(q)` (proper-rotation Procrustes, then weighted
//! Gauss-Newton when weighted), and the 18 residuals are
//! `P_i - (p + R b_i)`. The Jacobian is exact: the implicit function
//! theorem on the six optimality conditions of the pose fit gives the
//! pose's response to every parameter (one 6x6 inverse per configuration).

use super::{Block, Data, Equations, EvalError, Weighting};
use crate::calib::model::{CalibModel, LegPoint};
use crate::params::{leg_offset, LEG_PARAMS};
use crate::rotation::{exp_so3, kabsch, skew};
use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};

/// A leg point's weight `W_i` and the transposed factor `L_i^T` of
/// `W_i = L_i L_i^T`.
type LegWeight = (Matrix3<f64>, Matrix3<f64>);

/// The Procrustes-form M-II equations (needs legs and encoders).
pub struct M2<'a> {
    data: Data<'a>,
    weights: Option<Weighting>,
}

impl<'a> M2<'a> {
    /// Equations over `data`, optionally weighted.
    pub fn new(data: Data<'a>, weights: Option<Weighting>) -> M2<'a> {
        assert!(data.phi.is_some(), "M-II needs encoder readings");
        M2 { data, weights }
    }

    /// Per-leg weight `W_i` (inverse covariance of `P_i`) and `L_i^T` with
    /// `W_i = L_i L_i^T`.
    fn leg_weights(&self, k: usize) -> Result<[LegWeight; 6], EvalError> {
        let legs = &self.data.legs[k];
        let phi = &self.data.phi.expect("checked")[k];
        let mut out = [(Matrix3::identity(), Matrix3::identity()); 6];
        if let Some(w) = &self.weights {
            for (i, slot) in out.iter_mut().enumerate() {
                let lp = w.reference.leg_point(i, legs[i], phi[i]);
                let d = &lp.dmeas;
                let s = d[0] * d[0].transpose() * w.noise.leg
                    + (d[1] * d[1].transpose() + d[2] * d[2].transpose()) * w.noise.encoder;
                let singular = || {
                    EvalError::NotComputable {
                    pose: k,
                    reason: format!("leg {}: the covariance of its point from the noise model is singular (give the leg sensor and the encoders non-zero standard deviations)", i + 1),
                }
                };
                let wi = s.try_inverse().ok_or_else(singular)?;
                let l = wi.cholesky().ok_or_else(singular)?.l();
                *slot = (wi, l.transpose());
            }
        }
        Ok(out)
    }
}

fn pose_jacobian(c: &Vector3<f64>) -> SMatrix<f64, 3, 6> {
    let mut j = SMatrix::<f64, 3, 6>::zeros();
    j.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(-Matrix3::identity()));
    j.fixed_view_mut::<3, 3>(0, 3).copy_from(&skew(c));
    j
}

impl Equations for M2<'_> {
    fn residuals_per_pose(&self) -> usize {
        18
    }

    fn poses(&self) -> usize {
        self.data.len()
    }

    fn lost_per_pose(&self) -> usize {
        6 // the fitted platform pose
    }

    fn eval(
        &self,
        model: &CalibModel,
        k: usize,
        block: &mut Block,
        jac: bool,
    ) -> Result<(), EvalError> {
        let legs = &self.data.legs[k];
        let phi = &self.data.phi.expect("checked")[k];
        block.reset(18, jac);
        let lp: [LegPoint; 6] = std::array::from_fn(|i| model.leg_point(i, legs[i], phi[i]));
        let pts: [Vector3<f64>; 6] = std::array::from_fn(|i| lp[i].p);
        let bs: [Vector3<f64>; 6] = std::array::from_fn(|i| model.legs[i].b);
        let weights = self.leg_weights(k)?;
        let (mut r, mut p) = kabsch(&bs, &pts).ok_or(EvalError::NotComputable {
            pose: k,
            reason: "platform or leg points are degenerate (collinear): no pose can be fitted"
                .into(),
        })?;
        if self.weights.is_some() {
            for _ in 0..20 {
                let mut h = Matrix6::zeros();
                let mut g = Vector6::zeros();
                for i in 0..6 {
                    let c = r * bs[i];
                    let e = pts[i] - p - c;
                    let jx = pose_jacobian(&c);
                    let w = &weights[i].0;
                    h += jx.transpose() * w * jx;
                    g += jx.transpose() * (w * e);
                }
                let step = h.lu().solve(&(-g)).ok_or(EvalError::NotComputable {
                    pose: k,
                    reason: "weighted pose fit is singular".into(),
                })?;
                p += Vector3::new(step[0], step[1], step[2]);
                r = exp_so3(&Vector3::new(step[3], step[4], step[5])) * r;
                if step.norm() < 1e-15 * (1.0 + p.norm()) {
                    break;
                }
            }
        }
        let c: [Vector3<f64>; 6] = std::array::from_fn(|i| r * bs[i]);
        let e: [Vector3<f64>; 6] = std::array::from_fn(|i| pts[i] - p - c[i]);
        let f: [Vector3<f64>; 6] = std::array::from_fn(|i| weights[i].0 * e[i]);
        block.whitened = self.weights.is_some();
        for i in 0..6 {
            let re = weights[i].1 * e[i];
            for q in 0..3 {
                block.r[3 * i + q] = re[q];
                block.raw[3 * i + q] = e[i][q];
            }
        }
        if !jac {
            return Ok(());
        }
        // Derivative of the optimality conditions g = sum J_x^T W e = 0
        // with respect to the pose (p + dp, exp(dw) R).
        let mut a = Matrix6::zeros();
        for i in 0..6 {
            let w = &weights[i].0;
            let cx = skew(&c[i]);
            let fx = skew(&f[i]);
            a.fixed_view_mut::<3, 3>(0, 0).add_assign(w);
            a.fixed_view_mut::<3, 3>(0, 3).add_assign(&(-(w * cx)));
            a.fixed_view_mut::<3, 3>(3, 0).add_assign(&(cx * w));
            a.fixed_view_mut::<3, 3>(3, 3)
                .add_assign(&(-(cx * w * cx + fx * cx)));
        }
        let ainv = a.try_inverse().ok_or(EvalError::NotComputable {
            pose: k,
            reason: "the pose fit is singular at these parameters".into(),
        })?;
        for i in 0..6 {
            let w = &weights[i].0;
            for col in 0..LEG_PARAMS {
                let (de, dc) = if (leg_offset::B..leg_offset::B + 3).contains(&col) {
                    let rb = r.column(col - leg_offset::B).into_owned();
                    (-rb, rb)
                } else {
                    (lp[i].dparam[col], Vector3::zeros())
                };
                if de == Vector3::zeros() && dc == Vector3::zeros() {
                    continue;
                }
                let wde = w * de;
                let dg_p = -wde;
                let dg_w = wde.cross(&c[i]) + f[i].cross(&dc);
                let x =
                    -(ainv * Vector6::new(dg_p[0], dg_p[1], dg_p[2], dg_w[0], dg_w[1], dg_w[2]));
                let xp = Vector3::new(x[0], x[1], x[2]);
                let xw = Vector3::new(x[3], x[4], x[5]);
                let pc = i * LEG_PARAMS + col;
                for l in 0..6 {
                    let mut d = c[l].cross(&xw) - xp;
                    if l == i {
                        d += de;
                    }
                    let wd = weights[l].1 * d;
                    for q in 0..3 {
                        block.jac[3 * l + q][pc] = wd[q];
                    }
                }
            }
        }
        Ok(())
    }
}

use std::ops::AddAssign;
