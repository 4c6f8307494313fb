//! Kinematics of the whole platform: the prepared [`Kinematics`] model
//! (rotations precomputed once from a geometry), inverse kinematics with
//! limit checks, sensor readings, the external-device reading, and forward
//! kinematics (module [`fk`]).

pub mod assembly;
pub mod design_check;
pub mod fk;
pub mod jacobian;
mod lanes;
pub mod leg;
pub mod workspace;

use crate::params::Geometry;
use crate::robot::{Limits, Pose, Robot};
use crate::rotation::euler;
use leg::{LegInverseError, LegJoints, LegModel};
use nalgebra::Vector3;

/// Why a pose cannot be reached.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// No joint values place the leg's spherical joint at the pose.
    #[error("leg {leg}: no inverse ({reason})")]
    NoInverse {
        /// Leg number 1..6.
        leg: usize,
        /// Why.
        reason: LegInverseError,
    },
    /// A joint value is outside its limit (values in file units).
    #[error("leg {leg}: {joint} = {value:.4} {unit} is outside its limit {bound}")]
    Limit {
        /// Leg number 1..6.
        leg: usize,
        /// Which joint: `stroke q3`, `U-joint q1`, `U-joint q2`, `spherical joint`.
        joint: &'static str,
        /// The joint value (mm or deg).
        value: f64,
        /// Unit of the value.
        unit: &'static str,
        /// The limit, written out (e.g. `[505, 805] mm` or `|q| <= 35 deg`).
        bound: String,
    },
}

/// All joint values of one configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointState {
    /// `q_i1, q_i2, q_i3` per leg (rad, rad, mm).
    pub q: [LegJoints; 6],
    /// Spherical-joint angle from its axis per leg (rad).
    pub sphere: [f64; 6],
}

/// Sensor readings of one configuration (internal units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Readings {
    /// Leg readings `L_i` (sensor units; mm for gain 1).
    pub legs: [f64; 6],
    /// U-joint encoder readings `phi_i1, phi_i2` (rad).
    pub phi: [[f64; 2]; 6],
}

/// A geometry prepared for fast kinematics: rotation matrices and
/// spherical-joint axes computed once. Immutable; share it across threads.
/// The fields are public for reading: forward kinematics works on its own
/// copy of `legs`, made here, so for another geometry build another
/// `Kinematics` rather than changing one.
#[derive(Clone, Debug)]
pub struct Kinematics {
    /// Legs 1..6.
    pub legs: [LegModel; 6],
    /// Target frame `a0` in `o`.
    pub a0: Pose,
    /// Target frame `b0` in `c`.
    pub b0: Pose,
    /// Spherical-joint axes in the platform frame (unit).
    pub sphere_axes: [Vector3<f64>; 6],
    /// Joint limits.
    pub limits: Limits,
    /// Home pose (start of Newton's forward kinematics by default).
    pub home: Pose,
    /// Target points `t_k` in the platform frame.
    pub points: Vec<Vector3<f64>>,
    /// The legs side by side for forward kinematics, built from `legs`
    /// once.
    lanes: lanes::LegLanes,
}

impl Kinematics {
    /// Prepare a robot's kinematics.
    pub fn new(robot: &Robot) -> Kinematics {
        Kinematics::from_geometry(
            &robot.geometry,
            robot.limits.clone(),
            robot.workspace.home(),
        )
    }

    /// Prepare kinematics from a geometry, limits and home pose. The
    /// spherical-joint axes are the leg directions at home (falling back to
    /// the platform normal where a leg cannot reach home).
    pub fn from_geometry(g: &Geometry, limits: Limits, home: Pose) -> Kinematics {
        let legs: [LegModel; 6] = std::array::from_fn(|i| LegModel::new(&g.legs[i]));
        let t = &g.target;
        let mut k = Kinematics {
            lanes: lanes::LegLanes::new(&legs),
            legs,
            a0: Pose {
                r: euler(&t.ra0),
                p: t.a0,
            },
            b0: Pose {
                r: euler(&t.rb0),
                p: t.b0,
            },
            sphere_axes: [Vector3::z(); 6],
            limits,
            home,
            points: t.points.clone(),
        };
        for i in 0..6 {
            if let Ok(q) = k.leg_inverse(i, &home) {
                let axis = home.r.transpose() * (k.legs[i].ra * k.legs[i].axis(&q));
                k.sphere_axes[i] = axis;
            }
        }
        k
    }

    /// Spherical-joint centre `B_i` in `o` at a pose.
    pub fn platform_point(&self, i: usize, pose: &Pose) -> Vector3<f64> {
        pose.p + pose.r * self.legs[i].b
    }

    /// Joint values of leg `i` (0-based) at a pose, without limit checks.
    pub fn leg_inverse(&self, i: usize, pose: &Pose) -> Result<LegJoints, KinematicsError> {
        self.legs[i]
            .inverse(&self.in_leg_frame(i, pose))
            .map_err(|reason| KinematicsError::NoInverse { leg: i + 1, reason })
    }

    /// `B_i` at a pose in leg `i`'s frame: what the leg inverse solves for.
    fn in_leg_frame(&self, i: usize, pose: &Pose) -> Vector3<f64> {
        let leg = &self.legs[i];
        leg.ra.transpose() * (self.platform_point(i, pose) - leg.a)
    }

    /// The length `q_i3` of leg `i` (0-based) at a pose alone, without the
    /// angles (no arc tangents): what a stroke check needs.
    pub fn leg_length(&self, i: usize, pose: &Pose) -> Result<f64, KinematicsError> {
        self.legs[i]
            .q3(&self.in_leg_frame(i, pose))
            .map_err(|reason| KinematicsError::NoInverse { leg: i + 1, reason })
    }

    /// Inverse kinematics: all joint values at a pose, without limit checks.
    pub fn inverse(&self, pose: &Pose) -> Result<JointState, KinematicsError> {
        let mut q = [[0.0; 3]; 6];
        let mut sphere = [0.0; 6];
        for i in 0..6 {
            q[i] = self.leg_inverse(i, pose)?;
            let dir_c = pose.r.transpose() * (self.legs[i].ra * self.legs[i].axis(&q[i]));
            sphere[i] = dir_c.dot(&self.sphere_axes[i]).clamp(-1.0, 1.0).acos();
        }
        Ok(JointState { q, sphere })
    }

    /// Inverse kinematics with every joint limit checked.
    pub fn inverse_checked(&self, pose: &Pose) -> Result<JointState, KinematicsError> {
        let j = self.inverse(pose)?;
        self.check_limits(&j)?;
        Ok(j)
    }

    /// The first violated joint limit, if any.
    pub fn check_limits(&self, j: &JointState) -> Result<(), KinematicsError> {
        let lim = &self.limits;
        for i in 0..6 {
            let q3 = j.q[i][2];
            if !(q3 >= lim.stroke[0] && q3 <= lim.stroke[1]) {
                return Err(KinematicsError::Limit {
                    leg: i + 1,
                    joint: "stroke q3",
                    value: q3,
                    unit: "mm",
                    bound: format!("[{}, {}] mm", lim.stroke[0], lim.stroke[1]),
                });
            }
            for (k, name) in [(0, "U-joint q1"), (1, "U-joint q2")] {
                if !(j.q[i][k].abs() <= lim.ujoint) {
                    return Err(KinematicsError::Limit {
                        leg: i + 1,
                        joint: name,
                        value: j.q[i][k].to_degrees(),
                        unit: "deg",
                        bound: format!("|q| <= {} deg", lim.ujoint.to_degrees()),
                    });
                }
            }
            if !(j.sphere[i] <= lim.sjoint) {
                return Err(KinematicsError::Limit {
                    leg: i + 1,
                    joint: "spherical joint",
                    value: j.sphere[i].to_degrees(),
                    unit: "deg",
                    bound: format!("<= {} deg", lim.sjoint.to_degrees()),
                });
            }
        }
        Ok(())
    }

    /// Sensor readings of a joint state: `L_i = (q_i3 - l_i) / gain_i`,
    /// `phi_ij = q_ij - theta_ij`.
    pub fn readings(&self, j: &JointState) -> Readings {
        let mut r = Readings {
            legs: [0.0; 6],
            phi: [[0.0; 2]; 6],
        };
        for i in 0..6 {
            let leg = &self.legs[i];
            r.legs[i] = leg.reading_from_q3(j.q[i][2]);
            r.phi[i] = [j.q[i][0] - leg.theta[0], j.q[i][1] - leg.theta[1]];
        }
        r
    }

    /// Joint values `q_i1, q_i2, q_i3` of leg `i` from its sensor readings.
    pub fn joints_from_readings(&self, i: usize, length: f64, phi: [f64; 2]) -> LegJoints {
        let leg = &self.legs[i];
        [
            phi[0] + leg.theta[0],
            phi[1] + leg.theta[1],
            leg.q3_from_reading(length),
        ]
    }

    /// The external device's reading at a platform pose: the pose `(R0, T0)`
    /// of target `b0` relative to target `a0`.
    pub fn device_reading(&self, pose: &Pose) -> Pose {
        self.a0.inverse().compose(pose).compose(&self.b0)
    }

    /// A position-only device's readings at a platform pose: each target
    /// point `t_k` in frame `a0`, `Ra0^T (p + R t_k - a0)`.
    pub fn device_points(&self, pose: &Pose) -> Vec<Vector3<f64>> {
        self.points
            .iter()
            .map(|t| self.a0.r.transpose() * (pose.p + pose.r * t - self.a0.p))
            .collect()
    }

    /// The platform pose implied by a device reading (inverse of
    /// [`Kinematics::device_reading`]).
    pub fn pose_from_device(&self, reading: &Pose) -> Pose {
        self.a0.compose(reading).compose(&self.b0.inverse())
    }
}
