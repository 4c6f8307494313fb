//! The parameter-dependent quantities every residual needs, computed once
//! per parameter vector (not once per configuration): leg models, the
//! rotations `Ra_i`, `Ra0`, `Rb0` and their derivatives, the target points,
//! and the two points each leg closes its loop on, with their Jacobians.

use crate::kinematics::leg::LegModel;
use crate::params::{leg_offset, Geometry, LEG_PARAMS};
use crate::robot::Pose;
use crate::rotation::{euler_with_derivatives, skew};
use nalgebra::{Matrix3, Vector3};

/// A parameter vector prepared for the residuals.
pub struct CalibModel {
    /// Leg models (rotations precomputed).
    pub legs: [LegModel; 6],
    /// `dRa_i / d(az, ay, ax)`.
    pub dra: [[Matrix3<f64>; 3]; 6],
    /// `Ra0`.
    pub ra0: Matrix3<f64>,
    /// `dRa0 / d(az, ay, ax)`.
    pub dra0: [Matrix3<f64>; 3],
    /// `Rb0`.
    pub rb0: Matrix3<f64>,
    /// `dRb0 / d(az, ay, ax)`.
    pub drb0: [Matrix3<f64>; 3],
    /// Origin of `a0` in `o`.
    pub a0: Vector3<f64>,
    /// Origin of `b0` in `c`.
    pub b0: Vector3<f64>,
    /// Target points `t_k` in `c`.
    pub points: Vec<Vector3<f64>>,
    /// A number no other model shares: caches of per-configuration
    /// unknowns know which parameters they were solved at.
    pub stamp: u64,
}

static STAMPS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

/// The leg's closing point `P_i = a_i + Ra_i T_i(q)` from sensor readings,
/// with its derivatives with respect to the leg's 15 parameters and to
/// the readings `L_i`, `phi_i1`, `phi_i2`.
pub struct LegPoint {
    /// `P_i` in `o`.
    pub p: Vector3<f64>,
    /// `dP_i / d(leg parameter)` in the leg-block order of the flat vector.
    pub dparam: [Vector3<f64>; LEG_PARAMS],
    /// `dP_i / d(L_i, phi_i1, phi_i2)`.
    pub dmeas: [Vector3<f64>; 3],
}

impl LegPoint {
    /// All zeros (storage to be written by [`CalibModel::leg_point_into`]).
    pub const ZERO: LegPoint = LegPoint {
        p: Vector3::new(0.0, 0.0, 0.0),
        dparam: [Vector3::new(0.0, 0.0, 0.0); LEG_PARAMS],
        dmeas: [Vector3::new(0.0, 0.0, 0.0); 3],
    };
}

/// The measurement chain at one device reading `(R0, T0)`, prepared once
/// for the six legs: `D_i = base + db b_i` with `db = Ra0 R0 Rb0^T` and
/// `base = a0 + Ra0 T0 - db b0`.
pub struct DeviceFrame {
    /// `a0 + Ra0 T0 - db b0`.
    pub base: Vector3<f64>,
    /// `Ra0 R0 Rb0^T`: `dD_i / db_i`.
    pub db: Matrix3<f64>,
    /// `R0 Rb0^T` (for the derivative in the device rotation).
    r0rb0t: Matrix3<f64>,
}

/// The matrices of the target Jacobian of a [`DeviceFrame`].
pub struct DeviceJacobian {
    /// `dRa0_k Ra0^T`: `dD_i / dra0_k = N_k (D_i - a0)`.
    n: [Matrix3<f64>; 3],
    /// `Ra0 R0 dRb0_k^T`: `dD_i / drb0_k = M_k (b_i - b0)`.
    m: [Matrix3<f64>; 3],
}

impl DeviceJacobian {
    /// `dD_i / d(a0, ra0, b0, rb0)` (12 columns, target order) at
    /// `D_i = d` for the platform point `b`.
    pub fn target(
        &self,
        model: &CalibModel,
        frame: &DeviceFrame,
        b: &Vector3<f64>,
        d: &Vector3<f64>,
    ) -> [Vector3<f64>; 12] {
        let rel = b - model.b0;
        let da = d - model.a0;
        let mut out = [Vector3::zeros(); 12];
        for k in 0..3 {
            out[k][k] = 1.0;
            out[3 + k] = self.n[k] * da;
            out[6 + k] = -frame.db.column(k).into_owned();
            out[9 + k] = self.m[k] * rel;
        }
        out
    }
}

impl DeviceFrame {
    /// `D_i` for the platform point `b` (in `c`).
    #[inline]
    pub fn point(&self, b: &Vector3<f64>) -> Vector3<f64> {
        self.base + self.db * b
    }

    /// `g^T dD_i / d(T0, w0)` for a gradient `g` (in `o`): the device
    /// position `T0` and small rotation `R0 <- exp(w0) R0`.
    pub fn measurement_row(
        &self,
        model: &CalibModel,
        b: &Vector3<f64>,
        g: &Vector3<f64>,
    ) -> [f64; 6] {
        let t = model.ra0.transpose() * g;
        let r0w = self.r0rb0t * (b - model.b0);
        let c = r0w.cross(&t);
        [t[0], t[1], t[2], c[0], c[1], c[2]]
    }
}

impl CalibModel {
    /// The measurement chain prepared for device reading `m`.
    pub fn device_frame(&self, m: &Pose) -> DeviceFrame {
        let r0rb0t = m.r * self.rb0.transpose();
        let db = self.ra0 * r0rb0t;
        DeviceFrame {
            base: self.a0 + self.ra0 * m.p - db * self.b0,
            db,
            r0rb0t,
        }
    }

    /// The target-Jacobian matrices for device reading `m`.
    pub fn device_jacobian(&self, m: &Pose) -> DeviceJacobian {
        let ra0r0 = self.ra0 * m.r;
        DeviceJacobian {
            n: std::array::from_fn(|k| self.dra0[k] * self.ra0.transpose()),
            m: std::array::from_fn(|k| ra0r0 * self.drb0[k].transpose()),
        }
    }

    /// Prepare a parameter vector.
    pub fn new(v: &[f64]) -> CalibModel {
        let g = Geometry::from_vector(v);
        let legs = std::array::from_fn(|i| LegModel::new(&g.legs[i]));
        let dra = std::array::from_fn(|i| euler_with_derivatives(&g.legs[i].ra).1);
        let (ra0, dra0) = euler_with_derivatives(&g.target.ra0);
        let (rb0, drb0) = euler_with_derivatives(&g.target.rb0);
        CalibModel {
            legs,
            dra,
            ra0,
            dra0,
            rb0,
            drb0,
            a0: g.target.a0,
            b0: g.target.b0,
            points: g.target.points,
            stamp: STAMPS.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
        }
    }

    /// `P_i` and its derivatives for readings `length`, `phi`.
    pub fn leg_point(&self, i: usize, length: f64, phi: [f64; 2]) -> LegPoint {
        let mut out = LegPoint::ZERO;
        self.leg_point_into(i, length, phi, &mut out);
        out
    }

    /// [`Self::leg_point`] written into `out` (456 bytes, which a hot loop
    /// should not copy).
    pub fn leg_point_into(&self, i: usize, length: f64, phi: [f64; 2], out: &mut LegPoint) {
        use leg_offset::*;
        let leg = &self.legs[i];
        let q = [
            phi[0] + leg.theta[0],
            phi[1] + leg.theta[1],
            leg.q3_from_reading(length),
        ];
        let pd = leg.position_derivatives(&q);
        let ra = &leg.ra;
        let dparam = &mut out.dparam;
        for k in 0..3 {
            dparam[A + k] = Vector3::zeros();
            dparam[A + k][k] = 1.0;
            dparam[B + k] = Vector3::zeros();
            dparam[RA + k] = self.dra[i][k] * pd.t;
        }
        let dq3 = ra * pd.dq[2];
        dparam[L] = dq3;
        dparam[GAIN] = dq3 * length;
        dparam[THETA1] = ra * pd.dq[0];
        dparam[THETA2] = ra * pd.dq[1];
        dparam[BETA] = ra * pd.dbeta;
        dparam[D] = ra * pd.dd;
        out.p = leg.a + ra * pd.t;
        out.dmeas = [dq3 * leg.gain, dparam[THETA1], dparam[THETA2]];
    }

    /// `dD_i / d(T0, dtheta0)`, the derivatives of the device-side point
    /// `D_i` in the device position `T0` and small rotation `R0 <-
    /// exp(dtheta0) R0`: what the device-noise weights need.
    pub fn device_meas(&self, i: usize, m: &Pose) -> [Vector3<f64>; 6] {
        let r0w = m.r * (self.rb0.transpose() * (self.legs[i].b - self.b0));
        let drot = -(self.ra0 * skew(&r0w));
        let mut dmeas = [Vector3::zeros(); 6];
        for k in 0..3 {
            dmeas[k] = self.ra0.column(k).into_owned();
            dmeas[3 + k] = drot.column(k).into_owned();
        }
        dmeas
    }
}
