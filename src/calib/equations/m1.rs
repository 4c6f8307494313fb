//! M-I: external pose + leg lengths. Per configuration and leg,
//! `G_i = q_i3(D_i) - (gain_i L_i + l_i)` with `D_i` the spherical-joint
//! centre seen through the measurement chain and `q_i3(.)` the closed-form
//! leg inverse. With perfect U-joints (`d_i = 0`, the paper's M-I) this is
//! `|D_i - a_i| - (gain_i L_i + l_i)`; with known defects (say from an
//! earlier M-II) it stays exact. `ra_i`, `beta_i`, `d_i` are not identified
//! by default (they are not observable when `d_i = 0`).

use super::{whiten, Block, Data, Equations, EvalError, Weighting};
use crate::calib::model::CalibModel;
use crate::params::{leg_offset, LEG_PARAMS, TARGET_OFFSET};

/// The M-I equations over a data set (needs legs and device).
pub struct M1<'a> {
    data: Data<'a>,
    weights: Option<Weighting>,
}

impl<'a> M1<'a> {
    /// Equations over `data`, optionally weighted.
    pub fn new(data: Data<'a>, weights: Option<Weighting>) -> M1<'a> {
        assert!(data.device.is_some(), "M-I needs device readings");
        M1 { data, weights }
    }
}

impl Equations for M1<'_> {
    fn residuals_per_pose(&self) -> usize {
        6
    }

    fn poses(&self) -> usize {
        self.data.len()
    }

    fn eval(
        &self,
        model: &CalibModel,
        k: usize,
        block: &mut Block,
        jac: bool,
    ) -> Result<(), EvalError> {
        let legs = &self.data.legs[k];
        let dev = &self.data.device.expect("checked at construction")[k];
        block.reset(6, jac);
        for i in 0..6 {
            let dp = model.device_point(i, dev);
            let leg = &model.legs[i];
            let rel = dp.p - leg.a;
            let v = leg.ra.transpose() * rel;
            let (q3, grad, dq_dd, dq_dbeta) =
                leg.q3_derivatives(&v)
                    .map_err(|e| EvalError::NotComputable {
                        pose: k,
                        reason: format!("leg {}: {e}", i + 1),
                    })?;
            block.r[i] = q3 - (leg.gain * legs[i] + leg.l);
            if jac {
                let n = leg.ra * grad; // d q3 / d D_i in o
                let row = &mut block.jac[i];
                let o = i * LEG_PARAMS;
                for c in 0..3 {
                    row[o + leg_offset::A + c] = -n[c];
                    row[o + leg_offset::B + c] = n.dot(&dp.db.column(c));
                    row[o + leg_offset::RA + c] = grad.dot(&(model.dra[i][c].transpose() * rel));
                }
                row[o + leg_offset::L] = -1.0;
                row[o + leg_offset::GAIN] = -legs[i];
                row[o + leg_offset::D] = dq_dd;
                row[o + leg_offset::BETA] = dq_dbeta;
                for (c, d) in dp.dtarget.iter().enumerate() {
                    row[TARGET_OFFSET + c] = n.dot(d);
                }
            }
            if let Some(w) = &self.weights {
                let rl = &w.reference.legs[i];
                let rp = w.reference.device_point(i, dev);
                let rv = rl.ra.transpose() * (rp.p - rl.a);
                let (_, rg) = rl
                    .q3_with_gradient(&rv)
                    .map_err(|e| EvalError::NotComputable {
                        pose: k,
                        reason: format!(
                            "leg {} at the reference parameters of the weights: {e}",
                            i + 1
                        ),
                    })?;
                let rn = rl.ra * rg;
                block.jm[i][i] = -rl.gain;
                for c in 0..6 {
                    block.jm[i][18 + c] = rn.dot(&rp.dmeas[c]);
                }
            }
        }
        if let Some(w) = &self.weights {
            whiten(block, &w.noise, Some(&dev.r), k, jac, false)?;
        }
        Ok(())
    }
}
