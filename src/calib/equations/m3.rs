//! M-III: external pose + leg lengths + U-joint encoders. Per configuration
//! and leg, the loop closes through the measurement chain:
//! `G_i = D_i - P_i` (3 components), `D_i = a0 + Ra0 T0 + Ra0 R0 Rb0^T
//! (b_i - b0)`, `P_i = a_i + Ra_i T_i(q)`.

use super::{put_col, whiten, Block, Data, Equations, EvalError, Weighting};
use crate::calib::model::CalibModel;
use crate::params::{leg_offset, LEG_PARAMS, TARGET_OFFSET};

/// The M-III equations over a data set (needs legs, encoders and device).
pub struct M3<'a> {
    data: Data<'a>,
    weights: Option<Weighting>,
}

impl<'a> M3<'a> {
    /// Equations over `data`, optionally weighted.
    pub fn new(data: Data<'a>, weights: Option<Weighting>) -> M3<'a> {
        assert!(
            data.device.is_some() && data.phi.is_some(),
            "M-III needs device and encoder readings"
        );
        M3 { data, weights }
    }
}

impl Equations for M3<'_> {
    fn residuals_per_pose(&self) -> usize {
        18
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
        let phi = &self.data.phi.expect("checked")[k];
        let dev = &self.data.device.expect("checked")[k];
        block.reset(18, jac);
        for i in 0..6 {
            let dp = model.device_point(i, dev);
            let lp = model.leg_point(i, legs[i], phi[i]);
            let e = dp.p - lp.p;
            let row = 3 * i;
            for c in 0..3 {
                block.r[row + c] = e[c];
            }
            if jac {
                let o = i * LEG_PARAMS;
                for (c, d) in lp.dparam.iter().enumerate() {
                    put_col(&mut block.jac, row, o + c, d, -1.0);
                }
                for c in 0..3 {
                    put_col(
                        &mut block.jac,
                        row,
                        o + leg_offset::B + c,
                        &dp.db.column(c).into_owned(),
                        1.0,
                    );
                }
                for (c, d) in dp.dtarget.iter().enumerate() {
                    put_col(&mut block.jac, row, TARGET_OFFSET + c, d, 1.0);
                }
            }
            if let Some(w) = &self.weights {
                let rp = w.reference.device_point(i, dev);
                let rl = w.reference.leg_point(i, legs[i], phi[i]);
                for c in 0..3 {
                    let jm = &mut block.jm[row + c];
                    jm[i] = -rl.dmeas[0][c];
                    jm[6 + 2 * i] = -rl.dmeas[1][c];
                    jm[7 + 2 * i] = -rl.dmeas[2][c];
                    for j in 0..6 {
                        jm[18 + j] = rp.dmeas[j][c];
                    }
                }
            }
        }
        if let Some(w) = &self.weights {
            whiten(block, &w.noise, Some(&dev.r), k, jac, false)?;
        }
        Ok(())
    }
}
