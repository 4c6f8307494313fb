//! M-III: external pose + leg lengths + U-joint encoders. Per configuration
//! and leg, the loop closes through the measurement chain:
//! `G_i = D_i - P_i` (3 components), `D_i = a0 + Ra0 T0 + Ra0 R0 Rb0^T
//! (b_i - b0)`, `P_i = a_i + Ra_i T_i(q)`.
//!
//! Each leg's three residuals are one row group touching `Leg(i)` and
//! `Target`, whitened by the covariance of `P_i` from the leg's own
//! sensors; the device's noise is the configuration's latent.

use super::{
    device_at, inverse_cholesky3, EvalError, EvalFailure, Formulation, RowInfo, Weighting,
};
use crate::calib::blocks::{ConfigWork, Eval, ParamBlock, MAX_LATENT};
use crate::calib::model::CalibModel;
use crate::params::{leg_offset, LEG_PARAMS};
use crate::robot::Pose;

/// The M-III equations over a data set (needs legs, encoders and device).
pub struct M3<'a> {
    legs: &'a [[f64; 6]],
    phi: &'a [[[f64; 2]; 6]],
    device: &'a [Pose],
    weights: Option<Weighting>,
}

impl<'a> M3<'a> {
    /// Equations over leg, encoder and device readings, optionally weighted.
    pub fn new(
        legs: &'a [[f64; 6]],
        phi: &'a [[[f64; 2]; 6]],
        device: &'a [Pose],
        weights: Option<Weighting>,
    ) -> M3<'a> {
        M3 {
            legs,
            phi,
            device,
            weights,
        }
    }

    /// Whitening of leg `i`'s group and the rows' device-noise derivatives.
    fn weight_rows(
        &self,
        w: &Weighting,
        k: usize,
        i: usize,
        dev: &Pose,
    ) -> Result<([f64; 9], [[f64; 6]; 3]), EvalFailure> {
        let rp = w.reference.device_point(i, dev);
        let rl = w.reference.leg_point(i, self.legs[k][i], self.phi[k][i]);
        let d = &rl.dmeas;
        let cov = d[0] * d[0].transpose() * w.noise.leg.powi(2)
            + (d[1] * d[1].transpose() + d[2] * d[2].transpose()) * w.noise.encoder.powi(2);
        let inv = inverse_cholesky3(&cov).ok_or(EvalFailure::SingularCovariance)?;
        Ok((
            inv,
            std::array::from_fn(|c| std::array::from_fn(|j| rp.dmeas[j][c])),
        ))
    }
}

impl Formulation for M3<'_> {
    fn configs(&self) -> usize {
        self.legs.len()
    }

    fn rows(&self) -> Vec<RowInfo> {
        super::leg_point_rows()
    }

    fn eval(
        &self,
        model: &CalibModel,
        k: usize,
        work: &mut ConfigWork,
        mode: Eval,
    ) -> Result<(), EvalError> {
        let (legs, phi) = (&self.legs[k], &self.phi[k]);
        let dev = device_at(Some(self.device), k);
        let jac = mode.jacobian();
        work.begin(if self.weights.is_some() {
            MAX_LATENT
        } else {
            0
        });
        for i in 0..6 {
            let g = work.group(3, &[ParamBlock::Leg(i), ParamBlock::Target], jac);
            let dp = model.device_point(i, dev);
            let lp = model.leg_point(i, legs[i], phi[i]);
            let e = dp.p - lp.p;
            for c in 0..3 {
                work.set_residual(3 * i + c, e[c]);
            }
            if jac {
                let piece = work.piece_mut(g, 0);
                for (col, d) in lp.dparam.iter().enumerate() {
                    for c in 0..3 {
                        piece[c * LEG_PARAMS + col] -= d[c];
                    }
                }
                for col in 0..3 {
                    for c in 0..3 {
                        piece[c * LEG_PARAMS + leg_offset::B + col] += dp.db[(c, col)];
                    }
                }
                let piece = work.piece_mut(g, 1);
                for (col, d) in dp.dtarget.iter().enumerate() {
                    for c in 0..3 {
                        piece[c * 12 + col] = d[c];
                    }
                }
            }
            if let Some(w) = &self.weights {
                let (inv, u) = self.weight_rows(w, k, i, dev).map_err(|f| f.at(k))?;
                for c in 0..3 {
                    work.jz_row_mut(3 * i + c).copy_from_slice(&u[c]);
                }
                work.whiten_group(g, &inv);
            }
        }
        if let Some(w) = &self.weights {
            w.device_prior(&dev.r, work);
        }
        Ok(())
    }
}
