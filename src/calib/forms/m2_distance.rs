//! M-II in the paper's form: for every pair of legs `i < j`,
//! `G_ij = |b_j - b_i| - |P_j - P_i|` (15 equations, 12 independent).
//! Distances cannot tell the platform points from their mirror image, and
//! at a planar platform their derivatives with respect to every `b_i.z`
//! vanish (docs/model.md): kept for comparison; `m2` is preferred.
//! The 15 distances of six points have only 12 independent noise
//! directions, so their covariance is singular: when weighted, each
//! distance is divided by its own standard deviation and the correlations
//! are ignored (uncertainties from this form are approximate).

use super::{EvalError, EvalFailure, Formulation, RowInfo, Weighting};
use crate::calib::blocks::{ConfigWork, Eval, ParamBlock};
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
    legs: &'a [[f64; 6]],
    phi: &'a [[[f64; 2]; 6]],
    weights: Option<Weighting>,
}

impl<'a> M2Distance<'a> {
    /// Equations over leg and encoder readings, optionally weighted.
    pub fn new(
        legs: &'a [[f64; 6]],
        phi: &'a [[[f64; 2]; 6]],
        weights: Option<Weighting>,
    ) -> M2Distance<'a> {
        M2Distance { legs, phi, weights }
    }

    /// The standard deviation of each distance from the noise model at the
    /// reference parameters.
    fn sigmas(&self, w: &Weighting, k: usize) -> Result<[f64; 15], EvalFailure> {
        let (legs, phi) = (&self.legs[k], &self.phi[k]);
        let rp: [_; 6] = std::array::from_fn(|i| w.reference.leg_point(i, legs[i], phi[i]));
        let mut out = [0.0; 15];
        for (row, &(i, j)) in PAIRS.iter().enumerate() {
            let d = rp[j].p - rp[i].p;
            let u = d / d.norm();
            let var: f64 = [i, j]
                .iter()
                .map(|&leg| {
                    u.dot(&rp[leg].dmeas[0]).powi(2) * w.noise.leg.powi(2)
                        + (u.dot(&rp[leg].dmeas[1]).powi(2) + u.dot(&rp[leg].dmeas[2]).powi(2))
                            * w.noise.encoder.powi(2)
                })
                .sum();
            if !(var > 0.0) {
                return Err(EvalFailure::SingularCovariance);
            }
            out[row] = var.sqrt();
        }
        Ok(out)
    }
}

impl Formulation for M2Distance<'_> {
    fn configs(&self) -> usize {
        self.legs.len()
    }

    fn rows(&self) -> Vec<RowInfo> {
        PAIRS
            .iter()
            .map(|&(i, j)| RowInfo {
                label: format!("legs {}-{}", i + 1, j + 1),
                leg: None,
                unit: "mm",
            })
            .collect()
    }

    fn eliminated_per_config(&self) -> usize {
        3 // 15 distances, 12 independent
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
        let lp: [_; 6] = std::array::from_fn(|i| model.leg_point(i, legs[i], phi[i]));
        let sigmas = match &self.weights {
            Some(w) => Some(self.sigmas(w, k).map_err(|f| f.at(k))?),
            None => None,
        };
        for (row, &(i, j)) in PAIRS.iter().enumerate() {
            let g = work.group(1, &[ParamBlock::Leg(i), ParamBlock::Leg(j)], jac);
            let db = model.legs[j].b - model.legs[i].b;
            let dp = lp[j].p - lp[i].p;
            let (nb, np) = (db.norm(), dp.norm());
            work.set_residual(row, nb - np);
            if jac {
                let ub = db / nb;
                let up = dp / np;
                for c in 0..3 {
                    work.add_jac(g, 1, 0, leg_offset::B + c, ub[c]);
                    work.add_jac(g, 0, 0, leg_offset::B + c, -ub[c]);
                }
                for c in 0..LEG_PARAMS {
                    work.add_jac(g, 1, 0, c, -up.dot(&lp[j].dparam[c]));
                    work.add_jac(g, 0, 0, c, up.dot(&lp[i].dparam[c]));
                }
            }
            if let Some(s) = &sigmas {
                work.whiten_group(g, &[1.0 / s[row]]);
            }
        }
        Ok(())
    }
}
