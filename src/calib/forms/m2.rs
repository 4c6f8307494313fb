//! M-II, Procrustes form (preferred): per configuration, the free platform
//! pose is eliminated by fitting `(R, p)` to the six leg points
//! `P_i = a_i + Ra_i T_i(q)` (proper-rotation Procrustes, then weighted
//! Gauss-Newton when weighted), and the 18 residuals are
//! `P_i - (p + R b_i)`. The Jacobian is exact: the implicit function
//! theorem on the six optimality conditions of the pose fit gives the
//! pose's response to every parameter (one 6x6 inverse per configuration),
//! so each leg's row group depends on every leg's block.

use super::{EvalError, EvalFailure, Formulation, RowInfo, Weighting};
use crate::calib::blocks::{ConfigWork, Eval, ParamBlock};
use crate::calib::model::{CalibModel, LegPoint};
use crate::params::{leg_offset, LEG_PARAMS};
use crate::rotation::{exp_so3, kabsch, skew};
use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};
use std::ops::AddAssign;

/// A leg point's weight `W_i` and the transposed factor `L_i^T` of
/// `W_i = L_i L_i^T`.
type LegWeight = (Matrix3<f64>, Matrix3<f64>);

const ALL_LEGS: [ParamBlock; 6] = [
    ParamBlock::Leg(0),
    ParamBlock::Leg(1),
    ParamBlock::Leg(2),
    ParamBlock::Leg(3),
    ParamBlock::Leg(4),
    ParamBlock::Leg(5),
];

/// The Procrustes-form M-II equations (needs legs and encoders).
pub struct M2<'a> {
    legs: &'a [[f64; 6]],
    phi: &'a [[[f64; 2]; 6]],
    weights: Option<Weighting>,
}

/// The fitted pose of one configuration and what its derivatives need.
struct PoseFit {
    r: Matrix3<f64>,
    p: Vector3<f64>,
    weights: [LegWeight; 6],
}

impl<'a> M2<'a> {
    /// Equations over leg and encoder readings, optionally weighted.
    pub fn new(
        legs: &'a [[f64; 6]],
        phi: &'a [[[f64; 2]; 6]],
        weights: Option<Weighting>,
    ) -> M2<'a> {
        M2 { legs, phi, weights }
    }

    /// Per-leg weight `W_i` (inverse covariance of `P_i`) and `L_i^T` with
    /// `W_i = L_i L_i^T`.
    fn leg_weights(&self, k: usize) -> Result<[LegWeight; 6], EvalFailure> {
        let mut out = [(Matrix3::identity(), Matrix3::identity()); 6];
        if let Some(w) = &self.weights {
            for (i, slot) in out.iter_mut().enumerate() {
                let lp = w.reference.leg_point(i, self.legs[k][i], self.phi[k][i]);
                let d = &lp.dmeas;
                let s = d[0] * d[0].transpose() * w.noise.leg.powi(2)
                    + (d[1] * d[1].transpose() + d[2] * d[2].transpose()) * w.noise.encoder.powi(2);
                let wi = s.try_inverse().ok_or(EvalFailure::SingularCovariance)?;
                let l = wi.cholesky().ok_or(EvalFailure::SingularCovariance)?.l();
                *slot = (wi, l.transpose());
            }
        }
        Ok(out)
    }

    /// Kabsch, then weighted Gauss-Newton when weighted.
    fn fit(
        &self,
        bs: &[Vector3<f64>; 6],
        pts: &[Vector3<f64>; 6],
        weights: [LegWeight; 6],
    ) -> Result<PoseFit, EvalFailure> {
        let (mut r, mut p) = kabsch(bs, pts).ok_or(EvalFailure::DegeneratePoints)?;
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
                let step = h.lu().solve(&(-g)).ok_or(EvalFailure::SingularPoseFit)?;
                p += Vector3::new(step[0], step[1], step[2]);
                r = exp_so3(&Vector3::new(step[3], step[4], step[5])) * r;
                if step.norm() < 1e-15 * (1.0 + p.norm()) {
                    break;
                }
            }
        }
        Ok(PoseFit { r, p, weights })
    }
}

fn pose_jacobian(c: &Vector3<f64>) -> SMatrix<f64, 3, 6> {
    let mut j = SMatrix::<f64, 3, 6>::zeros();
    j.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(-Matrix3::identity()));
    j.fixed_view_mut::<3, 3>(0, 3).copy_from(&skew(c));
    j
}

/// Derivative of the optimality conditions `g = sum J_x^T W e = 0` with
/// respect to the pose `(p + dp, exp(dw) R)`, inverted.
fn optimality_inverse(
    fit: &PoseFit,
    c: &[Vector3<f64>; 6],
    f: &[Vector3<f64>; 6],
) -> Result<Matrix6<f64>, EvalFailure> {
    let mut a = Matrix6::zeros();
    for i in 0..6 {
        let w = &fit.weights[i].0;
        let cx = skew(&c[i]);
        let fx = skew(&f[i]);
        a.fixed_view_mut::<3, 3>(0, 0).add_assign(w);
        a.fixed_view_mut::<3, 3>(0, 3).add_assign(&(-(w * cx)));
        a.fixed_view_mut::<3, 3>(3, 0).add_assign(&(cx * w));
        a.fixed_view_mut::<3, 3>(3, 3)
            .add_assign(&(-(cx * w * cx + fx * cx)));
    }
    a.try_inverse().ok_or(EvalFailure::SingularPoseFit)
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
        let (legs, phi) = (&self.legs[k], &self.phi[k]);
        let jac = mode.jacobian();
        work.begin(0);
        let lp: [LegPoint; 6] = std::array::from_fn(|i| model.leg_point(i, legs[i], phi[i]));
        let pts: [Vector3<f64>; 6] = std::array::from_fn(|i| lp[i].p);
        let bs: [Vector3<f64>; 6] = std::array::from_fn(|i| model.legs[i].b);
        let weights = self.leg_weights(k).map_err(|f| f.at(k))?;
        let fit = self.fit(&bs, &pts, weights).map_err(|f| f.at(k))?;
        let c: [Vector3<f64>; 6] = std::array::from_fn(|i| fit.r * bs[i]);
        let e: [Vector3<f64>; 6] = std::array::from_fn(|i| pts[i] - fit.p - c[i]);
        let f: [Vector3<f64>; 6] = std::array::from_fn(|i| fit.weights[i].0 * e[i]);
        for i in 0..6 {
            work.group(3, &ALL_LEGS, jac);
            let re = fit.weights[i].1 * e[i];
            for q in 0..3 {
                work.set_whitened(3 * i + q, e[i][q], re[q]);
            }
        }
        if !jac {
            return Ok(());
        }
        let ainv = optimality_inverse(&fit, &c, &f).map_err(|fl| fl.at(k))?;
        for i in 0..6 {
            let w = &fit.weights[i].0;
            for col in 0..LEG_PARAMS {
                let (de, dc) = if (leg_offset::B..leg_offset::B + 3).contains(&col) {
                    let rb = fit.r.column(col - leg_offset::B).into_owned();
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
                for l in 0..6 {
                    let mut d = c[l].cross(&xw) - xp;
                    if l == i {
                        d += de;
                    }
                    let wd = fit.weights[l].1 * d;
                    for q in 0..3 {
                        work.add_jac(l, i, q, col, wd[q]);
                    }
                }
            }
        }
        Ok(())
    }
}
