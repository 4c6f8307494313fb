//! # hexcal — kinematic calibration of Gough-Stewart platforms
//!
//! hexcal implements D. Daney, "Kinematic calibration of the Gough
//! platform", Robotica 21 (2003): a Gough platform is six 2RP3R legs between
//! a base frame `o` and a platform frame `c`. Leg `i` has its U-joint frame
//! at `a_i` (orientation `Ra_i`), its spherical joint at `b_i` in `c`,
//! sensor offsets `l_i`, `theta_i1`, `theta_i2`, a sensor gain, and U-joint
//! defects `beta_i`, `d_i`; an external device measures the pose of a
//! target frame `b0` on the platform relative to a target frame `a0` on the
//! base. The position of `B_i` in the leg frame is
//!
//! ```text
//! T_i = Rx(q_i1) Rz(pi/2 + beta_i) (0, -q_i3 sin q_i2, d_i + q_i3 cos q_i2)
//! ```
//!
//! Data flows one way: a [`robot::Robot`] (from a robot file,
//! [`io::robot_file`]) is prepared into [`kinematics::Kinematics`] (inverse
//! and forward kinematics), [`sim`] perturbs robots and simulates
//! measurement files ([`io::table`]).
//!
//! ```
//! use hexcal::{kinematics::{fk, Kinematics}, robot::example_robot};
//! let robot = example_robot();
//! let kin = Kinematics::new(&robot);
//! let pose = robot.workspace.pose_at(&[10.0, -5.0, 20.0, 0.05, -0.02, 0.03]);
//! let joints = kin.inverse_checked(&pose).unwrap();
//! let readings = kin.readings(&joints);
//! let sol = fk::newton(&kin, &readings.legs, &kin.home, &Default::default()).unwrap();
//! assert!((sol.pose.p - pose.p).norm() < 1e-9);
//! ```

// Numeric kernels index several arrays with one loop variable, and
// `!(x > y)` is used on purpose so that NaN fails the test.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod calib;
pub mod crosseval;
pub mod design;
pub mod export;
pub mod generate;
pub mod huge_pages;
pub mod io;
pub mod kinematics;
pub mod method;
pub mod parallel;
pub mod params;
pub mod report;
pub mod robot;
pub mod rotation;
pub mod sensors;
pub mod sim;
#[cfg(target_arch = "x86_64")]
mod simd;
pub mod study;
pub mod validate;
