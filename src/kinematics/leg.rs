//! One 2RP3R leg: the chain `H_i`, the position of `B_i` in the leg frame,
//! the closed-form leg inverse and its derivatives (docs/model.md section 2).

use crate::params::Leg;
use crate::rotation::{euler, rx, ry, rz};
use nalgebra::{Matrix3, Matrix4, Vector3};

/// Why a point cannot be reached by a leg whatever its joint ranges.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LegInverseError {
    /// The U-joint axes are parallel (`beta` near +-90 deg): no inverse.
    #[error("U-joint axes are parallel (beta near 90 deg)")]
    DegenerateUJoint,
    /// The point is closer to the first U-joint axis than the chain allows.
    #[error("point too close to the first U-joint axis")]
    TooClose,
    /// A non-finite value reached the leg inverse.
    #[error("non-finite input")]
    NonFinite,
    /// The joint values do not depend smoothly on the point (a leg
    /// singularity: zero length or a leg along the first U-joint axis).
    #[error("the leg is at a singular configuration")]
    Singular,
}

/// `T_i` and its derivatives (leg frame).
#[derive(Clone, Copy, Debug)]
pub struct PositionDerivatives {
    /// `T_i`.
    pub t: Vector3<f64>,
    /// `dT / dq_1`, `dT / dq_2`, `dT / dq_3`.
    pub dq: [Vector3<f64>; 3],
    /// `dT / dbeta`.
    pub dbeta: Vector3<f64>,
    /// `dT / dd`.
    pub dd: Vector3<f64>,
}

/// Derivatives of the joint values `q_1, q_2, q_3` of the leg inverse.
#[derive(Clone, Copy, Debug)]
pub struct JointDerivatives {
    /// `dq / dv`: row `j` is the gradient of `q_j` with respect to the
    /// point in the leg frame.
    pub dv: Matrix3<f64>,
    /// `dq / dbeta` at fixed `v`.
    pub dbeta: Vector3<f64>,
    /// `dq / dd` at fixed `v`.
    pub dd: Vector3<f64>,
}

/// The intermediate values of `q_i3` (see [`LegModel::q3_derivatives`]).
struct Q3Parts {
    /// `v_x / sin(gamma)`.
    s: f64,
    /// `s cos(gamma)`.
    sc: f64,
    /// `r - d`.
    c: f64,
    q3: f64,
    inv_q3: f64,
    inv_r: f64,
}

/// The constant part of one leg's chain, precomputed from its parameters.
#[derive(Clone, Debug)]
pub struct LegModel {
    /// `A_i` in `o`.
    pub a: Vector3<f64>,
    /// `Ra_i`.
    pub ra: Matrix3<f64>,
    /// `B_i` in `c`.
    pub b: Vector3<f64>,
    /// `sin(pi/2 + beta)`.
    pub sin_g: f64,
    /// `cos(pi/2 + beta)`.
    pub cos_g: f64,
    /// `Ra_i^T`.
    pub ra_t: Matrix3<f64>,
    /// `Ra_i^T A_i`.
    pub ra_t_a: Vector3<f64>,
    /// `1 / sin(pi/2 + beta)`.
    pub inv_sin_g: f64,
    /// U-joint axis distance.
    pub d: f64,
    /// Leg-sensor offset.
    pub l: f64,
    /// Leg-sensor gain.
    pub gain: f64,
    /// Encoder offsets.
    pub theta: [f64; 2],
}

/// Joint values `q_i1, q_i2, q_i3` of one leg.
pub type LegJoints = [f64; 3];

impl LegModel {
    /// Precompute a leg from its parameters.
    pub fn new(leg: &Leg) -> LegModel {
        let g = std::f64::consts::FRAC_PI_2 + leg.beta;
        let ra = euler(&leg.ra);
        LegModel {
            a: leg.a,
            ra,
            b: leg.b,
            sin_g: g.sin(),
            cos_g: g.cos(),
            ra_t: ra.transpose(),
            ra_t_a: ra.transpose() * leg.a,
            inv_sin_g: 1.0 / g.sin(),
            d: leg.d,
            l: leg.l,
            gain: leg.gain,
            theta: [leg.theta1, leg.theta2],
        }
    }

    /// `T_i`: position of `B_i` in the leg frame for joint values `q`.
    pub fn position(&self, q: &LegJoints) -> Vector3<f64> {
        let (s2, c2) = q[1].sin_cos();
        let y = -q[2] * s2;
        let z = self.d + q[2] * c2;
        let (xg, yg) = (-y * self.sin_g, y * self.cos_g);
        let (s1, c1) = q[0].sin_cos();
        Vector3::new(xg, c1 * yg - s1 * z, s1 * yg + c1 * z)
    }

    /// `q_i3` for a leg-sensor reading: `gain * L + l`.
    #[inline]
    pub fn q3_from_reading(&self, reading: f64) -> f64 {
        self.gain * reading + self.l
    }

    /// The leg-sensor reading for a prismatic joint value: `(q3 - l) / gain`.
    #[inline]
    pub fn reading_from_q3(&self, q3: f64) -> f64 {
        (q3 - self.l) / self.gain
    }

    /// `T_i` and its derivatives with respect to the joint values, to
    /// `beta` and to `d` (all in the leg frame).
    pub fn position_derivatives(&self, q: &LegJoints) -> PositionDerivatives {
        let (s2, c2) = q[1].sin_cos();
        let q3 = q[2];
        let rxq = rx(q[0]);
        let rzg = Matrix3::new(
            self.cos_g,
            -self.sin_g,
            0.0,
            self.sin_g,
            self.cos_g,
            0.0,
            0.0,
            0.0,
            1.0,
        );
        let m = rxq * rzg;
        let w = Vector3::new(0.0, -q3 * s2, self.d + q3 * c2);
        let t = m * w;
        PositionDerivatives {
            t,
            dq: [
                Vector3::x().cross(&t),
                m * Vector3::new(0.0, -q3 * c2, -q3 * s2),
                m * Vector3::new(0.0, -s2, c2),
            ],
            dbeta: rxq * Vector3::z().cross(&(rzg * w)),
            dd: m * Vector3::z(),
        }
    }

    /// The closed-form inverse at `v` (leg frame) with the derivatives of
    /// the joint values with respect to `v`, `beta` and `d`, from the
    /// implicit function theorem on `T_i(q) = v`.
    pub fn inverse_derivatives(
        &self,
        v: &Vector3<f64>,
    ) -> Result<(LegJoints, JointDerivatives), LegInverseError> {
        let q = self.inverse(v)?;
        let pd = self.position_derivatives(&q);
        let a = Matrix3::from_columns(&pd.dq);
        let dv = a.try_inverse().ok_or(LegInverseError::Singular)?;
        Ok((
            q,
            JointDerivatives {
                dv,
                dbeta: -(dv * pd.dbeta),
                dd: -(dv * pd.dd),
            },
        ))
    }

    /// `B_i` in `o` for joint values `q`: `a_i + Ra_i T_i`.
    pub fn point(&self, q: &LegJoints) -> Vector3<f64> {
        self.a + self.ra * self.position(q)
    }

    /// Direction of the prismatic axis in the leg frame.
    pub fn axis(&self, q: &LegJoints) -> Vector3<f64> {
        let (s2, c2) = q[1].sin_cos();
        let (xg, yg) = (s2 * self.sin_g, -s2 * self.cos_g);
        let (s1, c1) = q[0].sin_cos();
        Vector3::new(xg, c1 * yg - s1 * c2, s1 * yg + c1 * c2)
    }

    /// The common part of the leg inverse: `s = q3 sin q2`, `s cos g` and
    /// `r = d + q3 cos q2` for a point `v` in the leg frame.
    fn solve_s_r(&self, v: &Vector3<f64>) -> Result<(f64, f64, f64), LegInverseError> {
        if !(v[0].is_finite() && v[1].is_finite() && v[2].is_finite()) {
            return Err(LegInverseError::NonFinite);
        }
        if self.sin_g.abs() < 1e-9 {
            return Err(LegInverseError::DegenerateUJoint);
        }
        let s = v[0] * self.inv_sin_g;
        let sc = s * self.cos_g;
        let r2 = v[1] * v[1] + v[2] * v[2] - sc * sc;
        if !(r2 > 0.0) {
            return Err(LegInverseError::TooClose);
        }
        Ok((s, sc, r2.sqrt()))
    }

    /// Closed-form leg inverse: joint values placing `B_i` at `v` (leg frame).
    pub fn inverse(&self, v: &Vector3<f64>) -> Result<LegJoints, LegInverseError> {
        let (s, sc, r) = self.solve_s_r(v)?;
        let c = r - self.d;
        let q3 = s.hypot(c);
        let q2 = s.atan2(c);
        let mut q1 = v[2].atan2(v[1]) - r.atan2(-sc);
        q1 = wrap_angle(q1);
        Ok([q1, q2, q3])
    }

    /// `q_i3` alone at `v` (leg frame).
    pub fn q3(&self, v: &Vector3<f64>) -> Result<f64, LegInverseError> {
        let (s, _, r) = self.solve_s_r(v)?;
        let c = r - self.d;
        Ok((s * s + c * c).sqrt())
    }

    /// `q_i3` and its gradient with respect to `v` (leg frame) in one pass,
    /// without the angles (the inner loop of Newton forward kinematics).
    pub fn q3_with_gradient(
        &self,
        v: &Vector3<f64>,
    ) -> Result<(f64, Vector3<f64>), LegInverseError> {
        let p = self.q3_parts(v)?;
        Ok((p.q3, self.q3_gradient(v, &p)))
    }

    /// The values `q_i3` and its derivatives are built from.
    #[inline(always)]
    fn q3_parts(&self, v: &Vector3<f64>) -> Result<Q3Parts, LegInverseError> {
        let (s, sc, r) = self.solve_s_r(v)?;
        let c = r - self.d;
        let q3 = (s * s + c * c).sqrt(); // no overflow risk at robot scales
        Ok(Q3Parts {
            s,
            sc,
            c,
            q3,
            inv_q3: 1.0 / q3,
            inv_r: 1.0 / r,
        })
    }

    /// The gradient of `q_i3` with respect to `v`.
    #[inline(always)]
    fn q3_gradient(&self, v: &Vector3<f64>, p: &Q3Parts) -> Vector3<f64> {
        let dr_ds = -p.sc * self.cos_g * p.inv_r;
        let k = p.c * p.inv_r * p.inv_q3;
        Vector3::new(
            (p.s + p.c * dr_ds) * p.inv_q3 * self.inv_sin_g,
            k * v[1],
            k * v[2],
        )
    }

    /// `q_i3` with its gradient with respect to `v` (leg frame) and its
    /// derivatives with respect to `d` and `beta` at fixed `v`, from one
    /// solve of the leg (two square roots, two divisions).
    pub fn q3_derivatives(
        &self,
        v: &Vector3<f64>,
    ) -> Result<(f64, Vector3<f64>, f64, f64), LegInverseError> {
        let p = self.q3_parts(v)?;
        let grad = self.q3_gradient(v, &p);
        let (sg, cg, s) = (self.sin_g, self.cos_g, p.s);
        let ds = -v[0] * cg * self.inv_sin_g * self.inv_sin_g;
        let dsc2 = 2.0 * s * ds * cg * cg - 2.0 * s * s * cg * sg;
        let dr = -0.5 * dsc2 * p.inv_r;
        let dd = -p.c * p.inv_q3;
        Ok((p.q3, grad, dd, (s * ds + p.c * dr) * p.inv_q3))
    }

    /// The homogeneous chain `H_i = Rx(q1) Rz(pi/2+beta) Tz(d) Rx(q2) Tz(q3)
    /// Rx(q4) Ry(q5) Rz(q6)` from frame `a_i` to frame `b_i`.
    pub fn chain(&self, q: &[f64; 6]) -> Matrix4<f64> {
        let gamma = self.sin_g.atan2(self.cos_g);
        let rot = |m: Matrix3<f64>| m.to_homogeneous();
        let tz = |t: f64| Matrix4::new_translation(&Vector3::new(0.0, 0.0, t));
        rot(rx(q[0]))
            * rot(rz(gamma))
            * tz(self.d)
            * rot(rx(q[1]))
            * tz(q[2])
            * rot(rx(q[3]))
            * rot(ry(q[4]))
            * rot(rz(q[5]))
    }
}

/// Wrap an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut w = a % two_pi;
    if w <= -std::f64::consts::PI {
        w += two_pi;
    } else if w > std::f64::consts::PI {
        w -= two_pi;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    fn leg() -> LegModel {
        LegModel::new(&Leg {
            a: Vector3::new(1.0, 2.0, 3.0),
            ra: Vector3::new(0.2, -0.1, 0.3),
            b: Vector3::zeros(),
            l: 0.5,
            gain: 1.0,
            theta1: 0.0,
            theta2: 0.0,
            beta: 0.02,
            d: 0.7,
        })
    }

    #[test]
    fn leg_inverse_inverts_chain() {
        let m = leg();
        for &q in &[[0.1, -0.2, 600.0], [-0.5, 0.4, 520.0], [0.0, 0.0, 700.0]] {
            let h = m.chain(&[q[0], q[1], q[2], 0.3, -0.2, 0.1]);
            let t = Vector3::new(h[(0, 3)], h[(1, 3)], h[(2, 3)]);
            assert!((t - m.position(&q)).norm() < 1e-10);
            let back = m.inverse(&t).unwrap();
            for k in 0..3 {
                assert!((back[k] - q[k]).abs() < 1e-12, "{back:?} vs {q:?}");
            }
            // The prismatic axis is the chain's z after Tz(q3).
            let h3 = m.chain(&[q[0], q[1], q[2], 0.0, 0.0, 0.0]);
            let z = Vector3::new(h3[(0, 2)], h3[(1, 2)], h3[(2, 2)]);
            assert!((z - m.axis(&q)).norm() < 1e-14);
        }
    }

    #[test]
    fn q3_gradient_matches_finite_differences() {
        let m = leg();
        let v = m.position(&[0.2, -0.3, 640.0]);
        let g = m.q3_with_gradient(&v).unwrap().1;
        for k in 0..3 {
            let h = 1e-4;
            let mut vp = v;
            vp[k] += h;
            let mut vm = v;
            vm[k] -= h;
            let fd = (m.inverse(&vp).unwrap()[2] - m.inverse(&vm).unwrap()[2]) / (2.0 * h);
            assert!((fd - g[k]).abs() < 1e-8, "{k}: {fd} vs {}", g[k]);
        }
    }

    #[test]
    fn q3_derivatives_in_d_and_beta_match_finite_differences() {
        let base = Leg {
            a: Vector3::zeros(),
            ra: Vector3::zeros(),
            b: Vector3::zeros(),
            l: 0.0,
            gain: 1.0,
            theta1: 0.0,
            theta2: 0.0,
            beta: 0.01,
            d: 2.0,
        };
        let v = Vector3::new(40.0, -120.0, 600.0);
        let (_, _, dd, db) = LegModel::new(&base).q3_derivatives(&v).unwrap();
        let q3 = |f: &dyn Fn(&mut Leg)| {
            let mut l = base.clone();
            f(&mut l);
            LegModel::new(&l).inverse(&v).unwrap()[2]
        };
        let h = 1e-5;
        let fd_d = (q3(&|l| l.d += h) - q3(&|l| l.d -= h)) / (2.0 * h);
        let fd_b = (q3(&|l| l.beta += h) - q3(&|l| l.beta -= h)) / (2.0 * h);
        assert!((fd_d - dd).abs() < 1e-7, "{fd_d} vs {dd}");
        assert!(
            (fd_b - db).abs() < 1e-6 * fd_b.abs().max(1.0),
            "{fd_b} vs {db}"
        );
    }

    #[test]
    fn joint_derivatives_match_finite_differences() {
        let m = leg();
        let v = m.position(&[0.2, -0.3, 640.0]);
        let (_, jd) = m.inverse_derivatives(&v).unwrap();
        for k in 0..3 {
            let h = 1e-4;
            let (mut vp, mut vm) = (v, v);
            vp[k] += h;
            vm[k] -= h;
            let (qp, qm) = (m.inverse(&vp).unwrap(), m.inverse(&vm).unwrap());
            for j in 0..3 {
                let fd = (qp[j] - qm[j]) / (2.0 * h);
                assert!((fd - jd.dv[(j, k)]).abs() < 1e-8, "q{} v{k}", j + 1);
            }
        }
        let base = Leg {
            a: Vector3::zeros(),
            ra: Vector3::zeros(),
            b: Vector3::zeros(),
            l: 0.0,
            gain: 1.0,
            theta1: 0.0,
            theta2: 0.0,
            beta: 0.01,
            d: 2.0,
        };
        let at = |f: &dyn Fn(&mut Leg)| {
            let mut l = base.clone();
            f(&mut l);
            LegModel::new(&l).inverse(&v).unwrap()
        };
        let (_, jd) = LegModel::new(&base).inverse_derivatives(&v).unwrap();
        let h = 1e-6;
        let (bp, bm) = (at(&|l| l.beta += h), at(&|l| l.beta -= h));
        let (dp, dm) = (at(&|l| l.d += h), at(&|l| l.d -= h));
        for j in 0..3 {
            let fb = (bp[j] - bm[j]) / (2.0 * h);
            let fd = (dp[j] - dm[j]) / (2.0 * h);
            assert!(
                (fb - jd.dbeta[j]).abs() < 1e-6 * fb.abs().max(1.0),
                "beta q{}",
                j + 1
            );
            assert!((fd - jd.dd[j]).abs() < 1e-7, "d q{}", j + 1);
        }
    }

    #[test]
    fn unreachable_point_is_an_error() {
        let m = leg();
        assert_eq!(
            m.inverse(&Vector3::new(10.0, 0.0, 0.0)),
            Err(LegInverseError::TooClose)
        );
        assert_eq!(
            m.inverse(&Vector3::new(f64::NAN, 0.0, 0.1)),
            Err(LegInverseError::NonFinite)
        );
    }
}
