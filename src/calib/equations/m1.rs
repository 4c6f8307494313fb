//! M-I: external pose + leg lengths. Per configuration and leg,
//! `G_i = |D_i - a_i| - (gain_i L_i + l_i)` with `D_i` the spherical-joint
//! centre seen through the measurement chain. Assumes perfect U-joints
//! (`d_i = 0`, where the leg length is the distance `A_i B_i`).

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
            let v = dp.p - model.legs[i].a;
            let n = v.norm();
            let leg = &model.legs[i];
            block.r[i] = n - (leg.gain * legs[i] + leg.l);
            if jac {
                let u = v / n;
                let row = &mut block.jac[i];
                let o = i * LEG_PARAMS;
                for c in 0..3 {
                    row[o + leg_offset::A + c] = -u[c];
                    row[o + leg_offset::B + c] = u.dot(&dp.db.column(c));
                }
                row[o + leg_offset::L] = -1.0;
                row[o + leg_offset::GAIN] = -legs[i];
                for (c, d) in dp.dtarget.iter().enumerate() {
                    row[TARGET_OFFSET + c] = u.dot(d);
                }
            }
            if let Some(w) = &self.weights {
                let rp = w.reference.device_point(i, dev);
                let rv = rp.p - w.reference.legs[i].a;
                let ru = rv / rv.norm();
                block.jm[i][i] = -w.reference.legs[i].gain;
                for c in 0..6 {
                    block.jm[i][18 + c] = ru.dot(&rp.dmeas[c]);
                }
            }
        }
        if let Some(w) = &self.weights {
            whiten(block, &w.noise, Some(&dev.r), k, jac, false)?;
        }
        Ok(())
    }
}
