//! M-I: external pose + leg lengths. Per configuration and leg,
//! `G_i = q_i3(D_i) - (gain_i L_i + l_i)` with `D_i` the spherical-joint
//! centre seen through the measurement chain and `q_i3(.)` the closed-form
//! leg inverse. With perfect U-joints (`d_i = 0`, the paper's M-I) this is
//! `|D_i - a_i| - (gain_i L_i + l_i)`; with known defects (say from an
//! earlier M-II) it stays exact. `ra_i`, `beta_i`, `d_i` are not identified
//! by default (they are not observable when `d_i = 0`).
//!
//! Each leg's residual is one row group touching `Leg(i)` and `Target`;
//! when weighted, the device's noise is the configuration's latent.

use super::{device_at, EvalError, EvalFailure, Formulation, RowInfo, Weighting};
use crate::calib::blocks::{ConfigWork, Eval, ParamBlock, MAX_LATENT};
use crate::calib::model::{CalibModel, DeviceFrame};
use crate::params::leg_offset;
use crate::robot::Pose;

/// The M-I equations over a data set (needs legs and device).
pub struct M1<'a> {
    legs: &'a [[f64; 6]],
    device: &'a [Pose],
    weights: Option<Weighting>,
}

impl<'a> M1<'a> {
    /// Equations over leg and device readings, optionally weighted.
    pub fn new(legs: &'a [[f64; 6]], device: &'a [Pose], weights: Option<Weighting>) -> M1<'a> {
        M1 {
            legs,
            device,
            weights,
        }
    }

    /// The weights' row scale and latent row of leg `i`, at the reference
    /// parameters' device frame `frame`.
    fn weight_row(
        &self,
        w: &Weighting,
        frame: &DeviceFrame,
        i: usize,
    ) -> Result<(f64, [f64; 6]), EvalFailure> {
        let model = &w.reference;
        let rl = &model.legs[i];
        let rv = rl.ra.transpose() * (frame.point(&rl.b) - rl.a);
        let (_, rg) = rl
            .q3_with_gradient(&rv)
            .map_err(|source| EvalFailure::LegAtReference { leg: i + 1, source })?;
        let sigma = w.noise.leg * rl.gain.abs();
        if !(sigma > 0.0) {
            return Err(EvalFailure::SingularCovariance);
        }
        Ok((
            1.0 / sigma,
            frame.measurement_row(model, &rl.b, &(rl.ra * rg)),
        ))
    }
}

impl Formulation for M1<'_> {
    fn configs(&self) -> usize {
        self.legs.len()
    }

    fn rows(&self) -> Vec<RowInfo> {
        (1..=6)
            .map(|i| RowInfo {
                label: format!("leg {i}"),
                leg: Some(i),
                unit: "mm",
            })
            .collect()
    }

    fn eval(
        &self,
        model: &CalibModel,
        k: usize,
        work: &mut ConfigWork,
        mode: Eval,
    ) -> Result<(), EvalError> {
        let legs = &self.legs[k];
        let dev = device_at(Some(self.device), k);
        let jac = mode.jacobian();
        work.begin(if self.weights.is_some() {
            MAX_LATENT
        } else {
            0
        });
        let frame = model.device_frame(dev);
        let dj = jac.then(|| model.device_jacobian(dev));
        let reference = self
            .weights
            .as_ref()
            .map(|w| (w, w.reference.device_frame(dev)));
        for i in 0..6 {
            let g = work.group(1, &[ParamBlock::Leg(i), ParamBlock::Target], jac);
            let leg = &model.legs[i];
            let d = frame.point(&leg.b);
            let rel = d - leg.a;
            let v = leg.ra.transpose() * rel;
            let failed = |source| EvalFailure::Leg { leg: i + 1, source }.at(k);
            let Some(dj) = &dj else {
                let q3 = leg.q3(&v).map_err(failed)?;
                work.set_residual(i, q3 - leg.q3_from_reading(legs[i]));
                if let Some((w, rf)) = &reference {
                    let (scale, u) = self.weight_row(w, rf, i).map_err(|f| f.at(k))?;
                    work.jz_row_mut(i).copy_from_slice(&u);
                    work.whiten_group(g, &[scale]);
                }
                continue;
            };
            let (q3, grad, dq_dd, dq_dbeta) = leg.q3_derivatives(&v).map_err(failed)?;
            work.set_residual(i, q3 - leg.q3_from_reading(legs[i]));
            {
                let n = leg.ra * grad; // d q3 / d D_i in o
                let row = work.piece_mut(g, 0);
                let dbn = frame.db.transpose() * n;
                for c in 0..3 {
                    row[leg_offset::A + c] = -n[c];
                    row[leg_offset::B + c] = dbn[c];
                    row[leg_offset::RA + c] = grad.dot(&(model.dra[i][c].transpose() * rel));
                }
                row[leg_offset::L] = -1.0;
                row[leg_offset::GAIN] = -legs[i];
                row[leg_offset::D] = dq_dd;
                row[leg_offset::BETA] = dq_dbeta;
                let dt = dj.target(model, &frame, &leg.b, &d);
                let row = work.piece_mut(g, 1);
                for (c, dtc) in dt.iter().enumerate() {
                    row[c] = n.dot(dtc);
                }
            }
            if let Some((w, rf)) = &reference {
                let (scale, u) = self.weight_row(w, rf, i).map_err(|f| f.at(k))?;
                work.jz_row_mut(i).copy_from_slice(&u);
                work.whiten_group(g, &[scale]);
            }
        }
        if let Some(w) = &self.weights {
            w.device_prior(&dev.r, work);
        }
        Ok(())
    }
}
