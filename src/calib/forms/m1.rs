//! M-I: external pose + leg lengths. Per configuration and leg,
//! `G_i = q_i3(D_i) - (gain_i L_i + l_i)` with `D_i` the spherical-joint
//! centre seen through the measurement chain and `q_i3(.)` the closed-form
//! leg inverse. With perfect U-joints (`d_i = 0`, the paper's M-I) this is
//! `|D_i - a_i| - (gain_i L_i + l_i)`; with known defects (say from an
//! earlier M-II) it stays exact. `ra_i`, `beta_i`, `d_i` are not identified
//! by default (they are not observable when `d_i = 0`).
//!
//! Unweighted, each leg's residual is one row group touching `Leg(i)` and
//! `Target`. Weighted, the device's noise is shared by the six legs: their
//! covariance `D^-1 (I + U Sigma U^T) D^-1` (leg noise `D`, device
//! covariance `Sigma` through its measurement rows `U`) is fixed at the
//! reference parameters, so its whitening `W = L^-1 D` (`L L^T = I + U
//! Sigma U^T`) is computed once per configuration and the six rows are one
//! group over all legs and the target, lower-triangular in the legs.

use super::{
    device_at, failure_of, per_config, EvalError, EvalFailure, Formulation, RowInfo, Weighting,
};
use crate::calib::blocks::{ConfigWork, Eval, ParamBlock};
use crate::calib::model::{CalibModel, DeviceFrame, DeviceJacobian};
use crate::params::{leg_offset, LEG_PARAMS};
use crate::robot::Pose;
use nalgebra::Matrix6;

/// A configuration's whitening `W` (6x6 lower-triangular, packed by rows:
/// `W[a][b]` at `a (a + 1) / 2 + b`).
type Whitening = [f64; 21];

/// Index of `W[a][b]` (`b <= a`) in a packed [`Whitening`].
fn tri(a: usize, b: usize) -> usize {
    a * (a + 1) / 2 + b
}

/// One leg's residual and, when asked, its rows over the leg's parameters
/// and the target frames.
struct LegRow {
    residual: f64,
    leg: [f64; LEG_PARAMS],
    target: [f64; 12],
}

/// The blocks of weighted row `a`: the legs `0..=a`, then the target
/// frames.
const ALL_BLOCKS_BY_ROW: [&[ParamBlock]; 6] = {
    use ParamBlock::{Leg, Target};
    [
        &[Leg(0), Target],
        &[Leg(0), Leg(1), Target],
        &[Leg(0), Leg(1), Leg(2), Target],
        &[Leg(0), Leg(1), Leg(2), Leg(3), Target],
        &[Leg(0), Leg(1), Leg(2), Leg(3), Leg(4), Target],
        &[Leg(0), Leg(1), Leg(2), Leg(3), Leg(4), Leg(5), Target],
    ]
};

/// The M-I equations over a data set (needs legs and device).
pub struct M1<'a> {
    legs: &'a [[f64; 6]],
    device: &'a [Pose],
    /// Per configuration, its whitening (when weighted; NaN where it
    /// cannot be computed).
    whitening: Vec<Whitening>,
    /// Why, for those configurations, in configuration order.
    failures: Vec<(usize, EvalFailure)>,
}

impl<'a> M1<'a> {
    /// Equations over leg and device readings, optionally weighted.
    pub fn new(legs: &'a [[f64; 6]], device: &'a [Pose], weights: Option<Weighting>) -> M1<'a> {
        let mut m1 = M1 {
            legs,
            device,
            whitening: Vec::new(),
            failures: Vec::new(),
        };
        if let Some(w) = &weights {
            (m1.whitening, m1.failures) =
                per_config(legs.len(), [f64::NAN; 21], |k| m1.whitening_at(w, k));
        }
        m1
    }

    /// Configuration `k`'s whitening `W = L^-1 D` at the reference
    /// parameters of `w`.
    fn whitening_at(&self, w: &Weighting, k: usize) -> Result<Whitening, EvalFailure> {
        let dev = device_at(Some(self.device), k);
        let frame = w.reference.device_frame(dev);
        let mut u = Matrix6::zeros();
        let mut scale = [0.0; 6];
        for (i, s) in scale.iter_mut().enumerate() {
            let (si, row) = self.weight_row(w, &frame, i)?;
            *s = si;
            for (z, v) in row.iter().enumerate() {
                u[(i, z)] = si * v;
            }
        }
        let c = Matrix6::identity() + u * w.device_covariance(&dev.r) * u.transpose();
        let l = c
            .cholesky()
            .ok_or(EvalFailure::SingularCovariance)?
            .unpack();
        let li = l
            .solve_lower_triangular(&Matrix6::identity())
            .ok_or(EvalFailure::SingularCovariance)?;
        let mut out = [0.0; 21];
        for a in 0..6 {
            for b in 0..=a {
                out[tri(a, b)] = li[(a, b)] * scale[b];
            }
        }
        Ok(out)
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
        let dev = device_at(Some(self.device), k);
        let frame = model.device_frame(dev);
        let dj = mode.jacobian().then(|| model.device_jacobian(dev));
        let mut rows: [LegRow; 6] = std::array::from_fn(|_| LegRow {
            residual: 0.0,
            leg: [0.0; LEG_PARAMS],
            target: [0.0; 12],
        });
        for (i, row) in rows.iter_mut().enumerate() {
            self.leg_row(model, &frame, dj.as_ref(), k, i, row)
                .map_err(|f| f.at(k))?;
        }
        work.begin(0);
        match self.whitening.get(k) {
            None => unweighted(work, &rows, mode.jacobian()),
            Some(w) if !w[0].is_nan() => whitened(work, &rows, w, mode.jacobian()),
            Some(_) => return Err(failure_of(&self.failures, k).at(k)),
        }
        Ok(())
    }
}

impl M1<'_> {
    /// Leg `i`'s residual at configuration `k` and, with the device
    /// Jacobian `dj`, its rows.
    fn leg_row(
        &self,
        model: &CalibModel,
        frame: &DeviceFrame,
        dj: Option<&DeviceJacobian>,
        k: usize,
        i: usize,
        out: &mut LegRow,
    ) -> Result<(), EvalFailure> {
        let reading = self.legs[k][i];
        let leg = &model.legs[i];
        let d = frame.point(&leg.b);
        let rel = d - leg.a;
        let v = leg.ra.transpose() * rel;
        let failed = |source| EvalFailure::Leg { leg: i + 1, source };
        let Some(dj) = dj else {
            out.residual = leg.q3(&v).map_err(failed)? - leg.q3_from_reading(reading);
            return Ok(());
        };
        let (q3, grad, dq_dd, dq_dbeta) = leg.q3_derivatives(&v).map_err(failed)?;
        out.residual = q3 - leg.q3_from_reading(reading);
        let n = leg.ra * grad; // d q3 / d D_i in o
        let dbn = frame.db.transpose() * n;
        let row = &mut out.leg;
        for c in 0..3 {
            row[leg_offset::A + c] = -n[c];
            row[leg_offset::B + c] = dbn[c];
            row[leg_offset::RA + c] = grad.dot(&(model.dra[i][c].transpose() * rel));
        }
        row[leg_offset::L] = -1.0;
        row[leg_offset::GAIN] = -reading;
        row[leg_offset::D] = dq_dd;
        row[leg_offset::BETA] = dq_dbeta;
        let dt = dj.target(model, frame, &leg.b, &d);
        for (t, dtc) in out.target.iter_mut().zip(dt.iter()) {
            *t = n.dot(dtc);
        }
        Ok(())
    }
}

/// One row group per leg, over the leg and the target frames.
fn unweighted(work: &mut ConfigWork, rows: &[LegRow; 6], jac: bool) {
    let mut values = [0.0; LEG_PARAMS + 12];
    for (i, row) in rows.iter().enumerate() {
        let blocks = &[ParamBlock::Leg(i), ParamBlock::Target];
        if jac {
            values[..LEG_PARAMS].copy_from_slice(&row.leg);
            values[LEG_PARAMS..].copy_from_slice(&row.target);
            work.group_of(1, blocks, &values);
        } else {
            work.group(1, blocks, false);
        }
        work.set_residual(i, row.residual);
    }
}

/// The six rows `W G`, lower-triangular in the legs: row `a` is its own
/// group over the legs `0..=a` and the target frames, so that no zero of
/// `W` is stored, mapped or multiplied. Each row is built whole on the
/// stack and copied in once.
fn whitened(work: &mut ConfigWork, rows: &[LegRow; 6], w: &Whitening, jac: bool) {
    let mut values = [0.0; 6 * LEG_PARAMS + 12];
    for a in 0..6 {
        let blocks = &ALL_BLOCKS_BY_ROW[a];
        let r = (0..=a).map(|b| w[tri(a, b)] * rows[b].residual).sum();
        if jac {
            let (legs, rest) = values.split_at_mut((a + 1) * LEG_PARAMS);
            let target = &mut rest[..12];
            target.fill(0.0);
            for (b, row) in rows.iter().enumerate().take(a + 1) {
                let f = w[tri(a, b)];
                let dst = &mut legs[b * LEG_PARAMS..(b + 1) * LEG_PARAMS];
                for (d, v) in dst.iter_mut().zip(&row.leg) {
                    *d = f * v;
                }
                for (d, v) in target.iter_mut().zip(&row.target) {
                    *d += f * v;
                }
            }
            work.group_of(1, blocks, &values[..(a + 1) * LEG_PARAMS + 12]);
        } else {
            work.group(1, blocks, false);
        }
        work.set_whitened(a, rows[a].residual, r);
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{assert_fails_weighted_only, zero_leg_noise};
    use super::*;

    /// A configuration whose whitening cannot be computed (a leg sensor
    /// with zero noise makes its covariance singular) fails with its own
    /// index and cause, in either evaluation mode; unweighted it evaluates.
    #[test]
    fn a_whitening_that_cannot_be_computed_fails_its_configuration() {
        let (data, params, w) = zero_leg_noise();
        let (legs, device) = (data.legs.unwrap(), data.device.unwrap());
        let weighted = M1::new(&legs, &device, Some(w));
        let plain = M1::new(&legs, &device, None);
        assert_fails_weighted_only(&weighted, &plain, &params, 6);
    }
}
