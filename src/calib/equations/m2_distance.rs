//! M-II in the paper's form: for every pair of legs `i < j`,
//! `G_ij = |b_j - b_i| - |P_j - P_i|` (15 equations, 12 independent).
//! Distances cannot tell the platform points from their mirror image, and
//! at a planar platform their derivatives with respect to every `b_i.z`
//! vanish (MODEL.md section 3): kept for comparison; `m2` is preferred.
//! The 15 distances of six points have only 12 independent noise
//! directions, so their covariance is singular: when weighted, each
//! distance is divided by its own standard deviation and the correlations
//! are ignored (uncertainties from this form are approximate).

use super::{whiten, Block, Data, Equations, EvalError, Weighting};
use crate::calib::model::CalibModel;
use crate::params::{leg_offset, LEG_PARAMS};

/// The leg pairs in residual order.
pub const PAIRS: [(usize, usize); 15] = [
    (0, 1),
    (0, 2),
    (0, 3),
    (0, 4),
    (0, 5),
    (1, 2),
    (1, 3),
    (1, 4),
    (1, 5),
    (2, 3),
    (2, 4),
    (2, 5),
    (3, 4),
    (3, 5),
    (4, 5),
];

/// The pairwise-distance M-II equations (needs legs and encoders).
pub struct M2Distance<'a> {
    data: Data<'a>,
    weights: Option<Weighting>,
}

impl<'a> M2Distance<'a> {
    /// Equations over `data`, optionally weighted.
    pub fn new(data: Data<'a>, weights: Option<Weighting>) -> M2Distance<'a> {
        assert!(data.phi.is_some(), "M-II needs encoder readings");
        M2Distance { data, weights }
    }
}

impl Equations for M2Distance<'_> {
    fn residuals_per_pose(&self) -> usize {
        15
    }

    fn poses(&self) -> usize {
        self.data.len()
    }

    fn lost_per_pose(&self) -> usize {
        3 // 15 distances, 12 independent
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
        block.reset(15, jac);
        let lp: [_; 6] = std::array::from_fn(|i| model.leg_point(i, legs[i], phi[i]));
        let refp = self.weights.as_ref().map(|w| -> [_; 6] {
            std::array::from_fn(|i| w.reference.leg_point(i, legs[i], phi[i]))
        });
        for (row, &(i, j)) in PAIRS.iter().enumerate() {
            let db = model.legs[j].b - model.legs[i].b;
            let dp = lp[j].p - lp[i].p;
            let (nb, np) = (db.norm(), dp.norm());
            block.r[row] = nb - np;
            if jac {
                let ub = db / nb;
                let up = dp / np;
                let r = &mut block.jac[row];
                for c in 0..3 {
                    r[j * LEG_PARAMS + leg_offset::B + c] += ub[c];
                    r[i * LEG_PARAMS + leg_offset::B + c] -= ub[c];
                }
                for c in 0..LEG_PARAMS {
                    r[j * LEG_PARAMS + c] -= up.dot(&lp[j].dparam[c]);
                    r[i * LEG_PARAMS + c] += up.dot(&lp[i].dparam[c]);
                }
            }
            if let Some(rp) = &refp {
                let d = rp[j].p - rp[i].p;
                let u = d / d.norm();
                let jm = &mut block.jm[row];
                for (leg, sign) in [(j, -1.0), (i, 1.0)] {
                    jm[leg] += sign * u.dot(&rp[leg].dmeas[0]);
                    jm[6 + 2 * leg] += sign * u.dot(&rp[leg].dmeas[1]);
                    jm[7 + 2 * leg] += sign * u.dot(&rp[leg].dmeas[2]);
                }
            }
        }
        if let Some(w) = &self.weights {
            whiten(block, &w.noise, None, k, jac, true)?;
        }
        Ok(())
    }
}
