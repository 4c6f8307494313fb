//! The rows of the general formulation: every measured quantity predicted
//! from the platform pose `X_k` and the parameters, minus its reading,
//! whitened by its sensor's noise (docs/model.md, the general formulation).
//!
//! * leg sensor `i`: `q_i3(X) - (gain_i L_i + l_i)` (mm);
//! * encoder `(i, j)`: `q_ij(X) - (phi_ij + theta_ij)` (rad);
//! * device pose: `Ra0^T (p + R b0 - a0) - T0` (mm) and
//!   `log(Ra0^T R Rb0 R0^T)` (rad);
//! * device point `j`: `Ra0^T (p + R t_j - a0) - p_j` (mm);
//! * constrained joint `(i, j)`: `q_ij(X) - c_e` (lock value `c_e` of the
//!   configuration's experiment).
//!
//! The joint values `q_i` of every leg follow from the pose by the
//! closed-form leg inverse, so the pose is the only per-configuration
//! unknown; its derivatives fill the latent part of the residual blocks.

use super::{General, RowKind};
use crate::calib::blocks::{ConfigWork, Eval, ParamBlock};
use crate::calib::forms::EvalFailure;
use crate::calib::model::CalibModel;
use crate::kinematics::leg::JointDerivatives;
use crate::params::leg_offset;
use crate::robot::Pose;
use crate::rotation::{left_jacobian_inverse, log_so3, skew, vee};
use nalgebra::{Matrix3, Vector3};

/// One leg at a pose: its joint values and their derivatives.
pub(super) struct LegState {
    /// `q_i1, q_i2, q_i3`.
    pub q: [f64; 3],
    d: JointDerivatives,
    /// `p + R b_i - a_i` in `o`.
    rel: Vector3<f64>,
    /// `R b_i`.
    rb: Vector3<f64>,
}

impl LegState {
    /// The leg inverse at `pose` with its derivatives.
    pub fn at(model: &CalibModel, i: usize, pose: &Pose) -> Result<LegState, EvalFailure> {
        Self::solve(model, i, pose, true)
    }

    /// The leg at `pose`: with `angles`, every joint value by the leg
    /// inverse; without, only `q_i3` and its derivatives (no arc tangent,
    /// no 3 x 3 inverse), the angles' entries left NaN so that a use of
    /// them cannot go unnoticed.
    pub fn solve(
        model: &CalibModel,
        i: usize,
        pose: &Pose,
        angles: bool,
    ) -> Result<LegState, EvalFailure> {
        let leg = &model.legs[i];
        let rb = pose.r * leg.b;
        let rel = pose.p + rb - leg.a;
        let v = leg.ra.transpose() * rel;
        let failed = |source| EvalFailure::Leg { leg: i + 1, source };
        let (q, d) = if angles {
            leg.inverse_derivatives(&v).map_err(failed)?
        } else {
            let (q3, grad, dd, dbeta) = leg.q3_derivatives(&v).map_err(failed)?;
            let nan = f64::NAN;
            let mut dv = Matrix3::repeat(nan);
            dv.set_row(2, &grad.transpose());
            let d = JointDerivatives {
                dv,
                dbeta: Vector3::new(nan, nan, dbeta),
                dd: Vector3::new(nan, nan, dd),
            };
            ([nan, nan, q3], d)
        };
        Ok(LegState { q, d, rel, rb })
    }

    /// Gradient of `q_j` with respect to a point in `o`.
    fn n(&self, model: &CalibModel, i: usize, j: usize) -> Vector3<f64> {
        model.legs[i].ra * self.d.dv.row(j).transpose()
    }
}

/// Write `d q_j / d(leg i's parameters)` into a 15-wide row.
fn joint_row(model: &CalibModel, i: usize, s: &LegState, j: usize, pose: &Pose, row: &mut [f64]) {
    let n = s.n(model, i, j);
    let rtn = pose.r.transpose() * n;
    let dv = s.d.dv.row(j).transpose();
    for c in 0..3 {
        row[leg_offset::A + c] = -n[c];
        row[leg_offset::B + c] = rtn[c];
        row[leg_offset::RA + c] = dv.dot(&(model.dra[i][c].transpose() * s.rel));
    }
    row[leg_offset::BETA] = s.d.dbeta[j];
    row[leg_offset::D] = s.d.dd[j];
}

/// `d q_j / d(dp, dw)` for the pose update `(p + dp, exp(dw) R)`.
fn joint_latent(model: &CalibModel, i: usize, s: &LegState, j: usize) -> [f64; 6] {
    let n = s.n(model, i, j);
    let w = s.rb.cross(&n);
    [n[0], n[1], n[2], w[0], w[1], w[2]]
}

/// `d (Ra0^T (p + R x - a0)) / d(dp, dw)`, 3 x 6 row-major.
fn point_latent(model: &CalibModel, rx: &Vector3<f64>) -> [[f64; 6]; 3] {
    let rt = model.ra0.transpose();
    let dw = -(rt * skew(rx));
    std::array::from_fn(|a| {
        std::array::from_fn(|z| if z < 3 { rt[(a, z)] } else { dw[(a, z - 3)] })
    })
}

impl General<'_> {
    /// Every row of configuration `k` at `pose` with lock values `locks`.
    pub(super) fn rows(
        &self,
        model: &CalibModel,
        k: usize,
        pose: &Pose,
        locks: &[f64],
        work: &mut ConfigWork,
        mode: Eval,
    ) -> Result<(), EvalFailure> {
        work.begin(6);
        let mut legs: [Option<LegState>; 6] = Default::default();
        for i in 0..6 {
            if self.leg_used[i] {
                legs[i] = Some(LegState::solve(model, i, pose, self.angles_used[i])?);
            }
        }
        for kind in &self.kinds {
            match *kind {
                RowKind::Leg(i) => self.leg_row(model, k, i, state(&legs, i), pose, work, mode),
                RowKind::Encoder(i, j) => {
                    self.encoder_row(model, k, i, j, state(&legs, i), pose, work, mode)
                }
                RowKind::Lock { leg, joint, slot } => self.lock_row(
                    model,
                    leg,
                    joint,
                    slot,
                    state(&legs, leg),
                    pose,
                    locks,
                    work,
                    mode,
                ),
                RowKind::DevicePose => self.device_rows(model, k, pose, work, mode),
                RowKind::Point(j) if self.seen(k, j) => {
                    self.point_rows(model, k, j, pose, work, mode)
                }
                RowKind::Point(_) => {} // not seen: no rows
            }
        }
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn leg_row(
        &self,
        model: &CalibModel,
        k: usize,
        i: usize,
        s: &LegState,
        pose: &Pose,
        work: &mut ConfigWork,
        mode: Eval,
    ) {
        let g = work.group(1, &[ParamBlock::Leg(i)], mode.jacobian());
        let row = work.groups[g].start;
        let reading = self.legs[k][i];
        let w = 1.0 / self.sigma_leg[i];
        let raw = s.q[2] - model.legs[i].q3_from_reading(reading);
        work.set_whitened(row, raw, raw * w);
        work.jz_row_mut(row)
            .copy_from_slice(&scaled(joint_latent(model, i, s, 2), w));
        if mode.jacobian() {
            let piece = work.piece_mut(g, 0);
            joint_row(model, i, s, 2, pose, piece);
            piece[leg_offset::L] = -1.0;
            piece[leg_offset::GAIN] = -reading;
            piece.iter_mut().for_each(|v| *v *= w);
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn encoder_row(
        &self,
        model: &CalibModel,
        k: usize,
        i: usize,
        j: usize,
        s: &LegState,
        pose: &Pose,
        work: &mut ConfigWork,
        mode: Eval,
    ) {
        let g = work.group(1, &[ParamBlock::Leg(i)], mode.jacobian());
        let row = work.groups[g].start;
        let reading = self.phi[k][i][j] + model.legs[i].theta[j];
        let w = 1.0 / self.sigma_encoder;
        let raw = s.q[j] - reading;
        work.set_whitened(row, raw, raw * w);
        work.jz_row_mut(row)
            .copy_from_slice(&scaled(joint_latent(model, i, s, j), w));
        if mode.jacobian() {
            let piece = work.piece_mut(g, 0);
            joint_row(model, i, s, j, pose, piece);
            piece[leg_offset::THETA1 + j] = -1.0;
            piece.iter_mut().for_each(|v| *v *= w);
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn lock_row(
        &self,
        model: &CalibModel,
        i: usize,
        j: usize,
        slot: usize,
        s: &LegState,
        pose: &Pose,
        locks: &[f64],
        work: &mut ConfigWork,
        mode: Eval,
    ) {
        let g = work.group(1, &[ParamBlock::Leg(i)], mode.jacobian());
        let row = work.groups[g].start;
        let sigma = if j == 2 {
            self.sigma_leg[i]
        } else {
            self.sigma_encoder
        };
        let w = 1.0 / sigma;
        let raw = s.q[j] - locks[slot];
        work.set_whitened(row, raw, raw * w);
        work.jz_row_mut(row)
            .copy_from_slice(&scaled(joint_latent(model, i, s, j), w));
        work.locks.push((row, slot, -w));
        if mode.jacobian() {
            let piece = work.piece_mut(g, 0);
            joint_row(model, i, s, j, pose, piece);
            piece.iter_mut().for_each(|v| *v *= w);
        }
    }

    /// The device's pose reading: position (3 rows) and rotation (3 rows).
    fn device_rows(
        &self,
        model: &CalibModel,
        k: usize,
        pose: &Pose,
        work: &mut ConfigWork,
        mode: Eval,
    ) {
        let meas = &self.device[k];
        let rt = model.ra0.transpose();
        let w = pose.p + pose.r * model.b0 - model.a0;
        let jac = mode.jacobian();
        let g = work.group(3, &[ParamBlock::Target], jac);
        let start = work.groups[g].start;
        let e = rt * w - meas.p;
        let lat = point_latent(model, &(pose.r * model.b0));
        for a in 0..3 {
            work.set_residual(start + a, e[a]);
            work.jz_row_mut(start + a).copy_from_slice(&lat[a]);
        }
        if jac {
            let rtr = rt * pose.r;
            let piece = work.piece_mut(g, 0);
            for c in 0..3 {
                let dra = model.dra0[c].transpose() * w;
                for a in 0..3 {
                    piece[a * 12 + c] = -rt[(a, c)];
                    piece[a * 12 + 3 + c] = dra[a];
                    piece[a * 12 + 6 + c] = rtr[(a, c)];
                }
            }
        }
        let s = 1.0 / self.device_position_sigma;
        work.whiten_group(g, &[s, 0.0, 0.0, 0.0, s, 0.0, 0.0, 0.0, s]);
        self.device_rotation_rows(model, meas, pose, work, mode);
    }

    fn device_rotation_rows(
        &self,
        model: &CalibModel,
        meas: &Pose,
        pose: &Pose,
        work: &mut ConfigWork,
        mode: Eval,
    ) {
        let rt = model.ra0.transpose();
        let yr = rt * pose.r * model.rb0;
        let e = log_so3(&(yr * meas.r.transpose()));
        let jl = left_jacobian_inverse(&e);
        let g = work.group(3, &[ParamBlock::Target], mode.jacobian());
        let start = work.groups[g].start;
        let dw = jl * rt;
        for a in 0..3 {
            work.set_residual(start + a, e[a]);
            let row = work.jz_row_mut(start + a);
            row[..3].fill(0.0);
            for z in 0..3 {
                row[3 + z] = dw[(a, z)];
            }
        }
        if mode.jacobian() {
            let piece = work.piece_mut(g, 0);
            for c in 0..3 {
                let da = jl * vee(&(model.dra0[c].transpose() * model.ra0));
                let db = jl * vee(&(yr * model.rb0.transpose() * model.drb0[c] * yr.transpose()));
                for a in 0..3 {
                    piece[a * 12 + 3 + c] = da[a];
                    piece[a * 12 + 9 + c] = db[a];
                }
            }
        }
        // W = R0 C^-1/2 R0^T (symmetric), with C diagonal in the b0 axes.
        let w =
            meas.r * Matrix3::from_diagonal(&self.device_rotation_inv_sigma) * meas.r.transpose();
        let rows: [f64; 9] = std::array::from_fn(|x| w[(x / 3, x % 3)]);
        work.whiten_group(g, &rows);
    }

    /// Target point `j`'s reading (3 rows).
    fn point_rows(
        &self,
        model: &CalibModel,
        k: usize,
        j: usize,
        pose: &Pose,
        work: &mut ConfigWork,
        mode: Eval,
    ) {
        let meas = self.points[k * self.point_count + j];
        let rt = model.ra0.transpose();
        let rt_j = pose.r * model.points[j];
        let w = pose.p + rt_j - model.a0;
        let jac = mode.jacobian();
        let g = work.group(3, &[ParamBlock::Target, ParamBlock::Point(j)], jac);
        let start = work.groups[g].start;
        let e = rt * w - meas;
        let lat = point_latent(model, &rt_j);
        let s = 1.0 / self.sigma_point;
        for a in 0..3 {
            work.set_whitened(start + a, e[a], e[a] * s);
            work.jz_row_mut(start + a)
                .copy_from_slice(&scaled(lat[a], s));
        }
        if jac {
            let piece = work.piece_mut(g, 0);
            for c in 0..3 {
                let dra = model.dra0[c].transpose() * w;
                for a in 0..3 {
                    piece[a * 12 + c] = -rt[(a, c)];
                    piece[a * 12 + 3 + c] = dra[a];
                }
            }
            let rtr = rt * pose.r;
            let piece = work.piece_mut(g, 1);
            for a in 0..3 {
                for c in 0..3 {
                    piece[a * 3 + c] = rtr[(a, c)];
                }
            }
            for p in 0..2 {
                work.piece_mut(g, p).iter_mut().for_each(|v| *v *= s);
            }
        }
    }
}

/// `v` times the whitening `s` of its row (written as the rows are
/// computed: the same products as whitening them afterwards).
fn scaled<const N: usize>(v: [f64; N], s: f64) -> [f64; N] {
    v.map(|x| x * s)
}

fn state(legs: &[Option<LegState>; 6], i: usize) -> &LegState {
    legs[i]
        .as_ref()
        .expect("the state of every leg with a row is computed")
}
