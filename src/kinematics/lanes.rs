//! The six legs' length inverse side by side, for Newton forward
//! kinematics: the legs as a structure of arrays over 8 lanes (lanes 6 and
//! 7 repeat leg 1 and are ignored), so that one vector instruction serves
//! every leg. Each lane does the operations of [`LegModel::q3`] and
//! [`LegModel::q3_with_gradient`] in the same order, so the results are
//! the same to the bit (no fused multiply-adds: Rust never contracts).

use super::leg::{LegInverseError, LegModel};
use crate::robot::Pose;
use nalgebra::Matrix3;

/// Lanes per evaluation: the six legs, padded to a vector width.
const LANES: usize = 8;

type Lane = [f64; LANES];

/// The legs' constants by lanes. Row-major 3 x 3 matrices: entry `(i, j)`
/// at `3 i + j`.
#[derive(Clone, Debug)]
pub struct LegLanes {
    ra_t: [Lane; 9],
    ra_t_a: [Lane; 3],
    ra: [Lane; 9],
    b: [Lane; 3],
    inv_sin_g: Lane,
    cos_g: Lane,
    d: Lane,
    /// Whether leg `i`'s U-joint axes are parallel (no inverse).
    degenerate: [bool; 6],
    /// Whether any leg's are.
    any_degenerate: bool,
}

/// One evaluation of the six legs at a pose.
pub struct LegValues {
    /// `q_i3` per lane.
    pub q3: Lane,
    /// `d q_i3 / d(dp)` (the gradient in `o`) per lane, with the Jacobian.
    pub n: [Lane; 3],
    /// `R b_i` per lane, with the Jacobian.
    pub rb: [Lane; 3],
}

/// A lane's failure, in the order the scalar leg inverse checks.
fn check(v: [f64; 3], degenerate: bool, r2: f64) -> Result<(), LegInverseError> {
    if !(v[0].is_finite() && v[1].is_finite() && v[2].is_finite()) {
        return Err(LegInverseError::NonFinite);
    }
    if degenerate {
        return Err(LegInverseError::DegenerateUJoint);
    }
    if !(r2 > 0.0) {
        return Err(LegInverseError::TooClose);
    }
    Ok(())
}

impl LegLanes {
    /// The legs side by side. A leg whose U-joint is degenerate (`sin g`
    /// near 0) computes garbage in its lane, and [`Self::eval`] reports it
    /// as the scalar inverse does.
    pub fn new(legs: &[LegModel; 6]) -> LegLanes {
        let leg = |l: usize| &legs[if l < 6 { l } else { 0 }];
        let m = |f: &dyn Fn(&LegModel) -> Matrix3<f64>| -> [Lane; 9] {
            std::array::from_fn(|e| std::array::from_fn(|l| f(leg(l))[(e / 3, e % 3)]))
        };
        let v = |f: &dyn Fn(&LegModel) -> [f64; 3]| -> [Lane; 3] {
            std::array::from_fn(|c| std::array::from_fn(|l| f(leg(l))[c]))
        };
        let s = |f: &dyn Fn(&LegModel) -> f64| -> Lane { std::array::from_fn(|l| f(leg(l))) };
        let degenerate = |i: usize| legs[i].sin_g.abs() < 1e-9;
        LegLanes {
            ra_t: m(&|l| l.ra_t),
            ra_t_a: v(&|l| l.ra_t_a.into()),
            ra: m(&|l| l.ra),
            b: v(&|l| l.b.into()),
            inv_sin_g: s(&|l| l.inv_sin_g),
            cos_g: s(&|l| l.cos_g),
            d: s(&|l| l.d),
            degenerate: std::array::from_fn(degenerate),
            any_degenerate: (0..6).any(degenerate),
        }
    }

    /// `q_i3` of every leg at `pose`, with their gradients when
    /// `jacobian`; the first failing leg (0-based) and why. Always inlined:
    /// Newton forward kinematics is compiled for AVX-512 as a whole, with
    /// this inside it.
    #[inline(always)]
    pub(super) fn eval(
        &self,
        pose: &Pose,
        jacobian: bool,
    ) -> Result<LegValues, (usize, LegInverseError)> {
        let r = &pose.r;
        let p = &pose.p;
        let mut out = LegValues {
            q3: [0.0; LANES],
            n: [[0.0; LANES]; 3],
            rb: [[0.0; LANES]; 3],
        };
        let mut v = [[0.0; LANES]; 3];
        let mut r2 = [0.0; LANES];
        let (s_all, c_all, r_all) = (&mut [0.0; LANES], &mut [0.0; LANES], &mut [0.0; LANES]);
        for l in 0..LANES {
            let b = [self.b[0][l], self.b[1][l], self.b[2][l]];
            // `R b`, then `Ra^T (p + R b) - Ra^T a`, as nalgebra sums them.
            let rb: [f64; 3] =
                std::array::from_fn(|i| r[(i, 0)] * b[0] + r[(i, 1)] * b[1] + r[(i, 2)] * b[2]);
            let w = [p[0] + rb[0], p[1] + rb[1], p[2] + rb[2]];
            let t = &self.ra_t;
            for i in 0..3 {
                v[i][l] = t[3 * i][l] * w[0] + t[3 * i + 1][l] * w[1] + t[3 * i + 2][l] * w[2]
                    - self.ra_t_a[i][l];
            }
            let s = v[0][l] * self.inv_sin_g[l];
            let sc = s * self.cos_g[l];
            r2[l] = v[1][l] * v[1][l] + v[2][l] * v[2][l] - sc * sc;
            let rr = r2[l].sqrt();
            let c = rr - self.d[l];
            out.q3[l] = (s * s + c * c).sqrt();
            (s_all[l], c_all[l], r_all[l]) = (s, c, rr);
            for i in 0..3 {
                out.rb[i][l] = rb[i];
            }
        }
        // Every leg at once, without branches; on a failure, the legs in
        // order, as the scalar inverse checks them.
        let fine = (0..6).fold(!self.any_degenerate, |ok, l| {
            ok & (v[0][l].abs() < f64::INFINITY)
                & (v[1][l].abs() < f64::INFINITY)
                & (v[2][l].abs() < f64::INFINITY)
                & (r2[l] > 0.0)
        });
        if !fine {
            for l in 0..6 {
                check([v[0][l], v[1][l], v[2][l]], self.degenerate[l], r2[l])
                    .map_err(|e| (l, e))?;
            }
        }
        if jacobian {
            self.gradients(&v, s_all, c_all, r_all, &mut out);
        }
        Ok(out)
    }

    /// `n_i = Ra_i g_i`, with `g_i` the gradient of `q_i3` in the leg frame
    /// as [`LegModel::q3_with_gradient`] computes it.
    #[inline(always)]
    fn gradients(&self, v: &[Lane; 3], s: &Lane, c: &Lane, r: &Lane, out: &mut LegValues) {
        for l in 0..LANES {
            let inv_q3 = 1.0 / out.q3[l];
            let inv_r = 1.0 / r[l];
            let sc = s[l] * self.cos_g[l];
            let dr_ds = -sc * self.cos_g[l] * inv_r;
            let k = c[l] * inv_r * inv_q3;
            let g = [
                (s[l] + c[l] * dr_ds) * inv_q3 * self.inv_sin_g[l],
                k * v[1][l],
                k * v[2][l],
            ];
            let a = &self.ra;
            for i in 0..3 {
                out.n[i][l] = a[3 * i][l] * g[0] + a[3 * i + 1][l] * g[1] + a[3 * i + 2][l] * g[2];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Kinematics;
    use crate::robot::example_robot;
    use crate::rotation::exp_so3;
    use nalgebra::Vector3;

    /// Every lane equals the scalar leg inverse to the bit, at 500 poses
    /// around home, and with the gradient.
    #[test]
    fn lanes_equal_the_scalar_leg_inverse_to_the_bit() {
        let kin = Kinematics::new(&example_robot());
        let lanes = LegLanes::new(&kin.legs);
        let mut checked = 0;
        for k in 0..500 {
            let t = k as f64;
            let pose = Pose {
                r: exp_so3(&Vector3::new(
                    0.1 * t.sin(),
                    0.08 * (1.3 * t).cos(),
                    0.2 * (0.7 * t).sin(),
                )) * kin.home.r,
                p: kin.home.p
                    + Vector3::new(
                        40.0 * (0.3 * t).sin(),
                        30.0 * t.cos(),
                        25.0 * (2.1 * t).sin(),
                    ),
            };
            let got = lanes.eval(&pose, true).unwrap();
            for (i, leg) in kin.legs.iter().enumerate() {
                let rb = pose.r * leg.b;
                let v = leg.ra_t * (pose.p + rb) - leg.ra_t_a;
                let (q3, grad) = leg.q3_with_gradient(&v).unwrap();
                let n = leg.ra * grad;
                assert_eq!(got.q3[i].to_bits(), q3.to_bits(), "q3, leg {i}, pose {k}");
                assert_eq!(leg.q3(&v).unwrap().to_bits(), q3.to_bits());
                for c in 0..3 {
                    assert_eq!(
                        got.n[c][i].to_bits(),
                        n[c].to_bits(),
                        "n, leg {i}, pose {k}"
                    );
                    assert_eq!(got.rb[c][i].to_bits(), rb[c].to_bits(), "rb, leg {i}");
                }
                checked += 1;
            }
        }
        assert_eq!(checked, 3000);
    }

    /// A pose that is not finite fails on the first leg, as the scalar
    /// inverse reports it: the leg, and why.
    #[test]
    fn a_non_finite_pose_fails_on_the_first_leg() {
        let kin = Kinematics::new(&example_robot());
        let lanes = LegLanes::new(&kin.legs);
        let mut far = kin.home;
        far.p.x = f64::NAN;
        assert_eq!(
            lanes.eval(&far, false).err(),
            Some((0, LegInverseError::NonFinite))
        );
    }

    /// A degenerate U-joint (beta = 90 deg on leg 3) is reported as the
    /// scalar inverse reports it, and Newton forward kinematics fails on it.
    #[test]
    fn a_degenerate_u_joint_is_reported_as_the_scalar_inverse_does() {
        let mut robot = example_robot();
        robot.geometry.legs[2].beta = std::f64::consts::FRAC_PI_2;
        let kin = Kinematics::new(&robot);
        let leg = &kin.legs[2];
        let v = leg.ra_t * (kin.home.p + kin.home.r * leg.b) - leg.ra_t_a;
        assert_eq!(leg.q3(&v).err(), Some(LegInverseError::DegenerateUJoint));
        let lanes = LegLanes::new(&kin.legs);
        assert_eq!(
            lanes.eval(&kin.home, true).err(),
            Some((2, LegInverseError::DegenerateUJoint))
        );
        let legs = [650.0; 6];
        assert!(
            crate::kinematics::fk::newton(&kin, &legs, &kin.home, &Default::default()).is_err()
        );
    }
}
