//! M-III: external pose + leg lengths + U-joint encoders. Per configuration
//! and leg, the loop closes through the measurement chain:
//! `G_i = D_i - P_i` (3 components), `D_i = a0 + Ra0 T0 + Ra0 R0 Rb0^T
//! (b_i - b0)`, `P_i = a_i + Ra_i T_i(q)`.
//!
//! Each leg's three residuals are one row group touching `Leg(i)` and
//! `Target`, whitened by the covariance of `P_i` from the leg's own
//! sensors; the device's noise is the configuration's latent.

use super::{
    device_at, failure_of, inverse_cholesky3, per_config, EvalError, EvalFailure, Formulation,
    RowInfo, Weighting,
};
use crate::calib::blocks::{ConfigWork, Eval, ParamBlock, MAX_LATENT};
use crate::calib::model::CalibModel;
use crate::params::{leg_offset, LEG_PARAMS};
use crate::robot::Pose;

/// A configuration's six leg whitenings `L_i^-1` (`L_i L_i^T` the
/// covariance of `P_i`), lower-triangular, packed by rows.
type PackedWhitening = [[f64; 6]; 6];

/// The M-III equations over a data set (needs legs, encoders and device).
pub struct M3<'a> {
    legs: &'a [[f64; 6]],
    phi: &'a [[[f64; 2]; 6]],
    device: &'a [Pose],
    weights: Option<Weighting>,
    /// Per configuration, its leg whitenings at the reference parameters
    /// (when weighted; NaN where they cannot be computed): they depend
    /// only on the data, so they are computed once.
    whitening: Vec<PackedWhitening>,
    /// Why, for those configurations, in configuration order.
    failures: Vec<(usize, EvalFailure)>,
}

impl<'a> M3<'a> {
    /// Equations over leg, encoder and device readings, optionally weighted.
    pub fn new(
        legs: &'a [[f64; 6]],
        phi: &'a [[[f64; 2]; 6]],
        device: &'a [Pose],
        weights: Option<Weighting>,
    ) -> M3<'a> {
        let (whitening, failures) = match &weights {
            Some(w) => per_config(legs.len(), [[f64::NAN; 6]; 6], |k| {
                leg_whitening(w, &legs[k], &phi[k])
            }),
            None => (Vec::new(), Vec::new()),
        };
        M3 {
            legs,
            phi,
            device,
            weights,
            whitening,
            failures,
        }
    }

    /// Whitening of leg `i`'s group at configuration `k` (row-major 3x3)
    /// and the rows' device-noise derivatives at the reference parameters.
    fn weight_rows(
        &self,
        w: &Weighting,
        k: usize,
        i: usize,
        dev: &Pose,
    ) -> Result<([f64; 9], [[f64; 6]; 3]), EvalFailure> {
        let p = &self.whitening[k][i];
        if p[0].is_nan() {
            return Err(failure_of(&self.failures, k));
        }
        let inv = [p[0], 0.0, 0.0, p[1], p[2], 0.0, p[3], p[4], p[5]];
        let dmeas = w.reference.device_meas(i, dev);
        Ok((
            inv,
            std::array::from_fn(|c| std::array::from_fn(|j| dmeas[j][c])),
        ))
    }
}

/// The packed whitenings `L_i^-1` of one configuration's leg points
/// (`L_i L_i^T` the covariance of `P_i` from the leg and encoder noise) at
/// the reference parameters of `w`.
fn leg_whitening(
    w: &Weighting,
    legs: &[f64; 6],
    phi: &[[f64; 2]; 6],
) -> Result<PackedWhitening, EvalFailure> {
    let mut out = [[0.0; 6]; 6];
    for (i, slot) in out.iter_mut().enumerate() {
        let cov = w.leg_point_covariance(i, legs[i], phi[i]);
        let inv = inverse_cholesky3(&cov).ok_or(EvalFailure::SingularCovariance)?;
        *slot = [inv[0], inv[3], inv[4], inv[6], inv[7], inv[8]];
    }
    Ok(out)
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
        let frame = model.device_frame(dev);
        let dj = jac.then(|| model.device_jacobian(dev));
        // The group's rows, built whole on the stack: the leg's piece
        // (3 x LEG_PARAMS), then the target frames' (3 x 12).
        let mut values = [0.0; 3 * (LEG_PARAMS + 12)];
        for i in 0..6 {
            let blocks = &[ParamBlock::Leg(i), ParamBlock::Target];
            let b = &model.legs[i].b;
            let d = frame.point(b);
            let lp = model.leg_point(i, legs[i], phi[i]);
            let e = d - lp.p;
            let g = match &dj {
                Some(dj) => {
                    values.fill(0.0);
                    let (piece, target) = values.split_at_mut(3 * LEG_PARAMS);
                    for (col, dl) in lp.dparam.iter().enumerate() {
                        for c in 0..3 {
                            piece[c * LEG_PARAMS + col] -= dl[c];
                        }
                    }
                    for col in 0..3 {
                        for c in 0..3 {
                            piece[c * LEG_PARAMS + leg_offset::B + col] += frame.db[(c, col)];
                        }
                    }
                    for (col, dt) in dj.target(model, &frame, b, &d).iter().enumerate() {
                        for c in 0..3 {
                            target[c * 12 + col] = dt[c];
                        }
                    }
                    work.group_of(3, blocks, &values)
                }
                None => work.group(3, blocks, false),
            };
            for c in 0..3 {
                work.set_residual(3 * i + c, e[c]);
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

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_fails_weighted_only, zero_leg_noise};
    use super::*;

    /// A configuration whose leg whitening cannot be computed (a leg
    /// sensor with zero noise leaves a rank-2 covariance) fails with its
    /// own index and cause, in either evaluation mode; unweighted it
    /// evaluates.
    #[test]
    fn a_whitening_that_cannot_be_computed_fails_its_configuration() {
        let (data, params, w) = zero_leg_noise();
        let (legs, phi) = (data.legs.unwrap(), data.encoders.unwrap());
        let device = data.device.unwrap();
        let weighted = M3::new(&legs, &phi, &device, Some(w));
        let plain = M3::new(&legs, &phi, &device, None);
        assert_fails_weighted_only(&weighted, &plain, &params, 18);
    }
}
