//! Robot files from design numbers (`hexcal new-robot`): the common 6-6
//! platform with joints on two circles, the leg frames computed so that
//! each leg's z axis points along the leg at home and the U-joint angles
//! are zero there; and the check that a robot file's leg frames agree with
//! its legs at home.

use crate::kinematics::Kinematics;
use crate::params::{Geometry, Leg, Target};
use crate::robot::{CalibrationSetup, Limits, Robot, Workspace};
use crate::rotation::euler_angles;
use nalgebra::{Matrix3, Vector3};

/// Where the joints sit on their circles.
#[derive(Clone, Debug, PartialEq)]
pub enum JointAngles {
    /// Three pairs centred at `first + 120 k` deg; leg `2k + 1` at
    /// `centre - half`, leg `2k + 2` at `centre + half` (deg).
    Pairs {
        /// Centre of the first pair (deg).
        first: f64,
        /// Half-angle of a pair on the base (deg).
        base_half: f64,
        /// Half-angle of a pair on the platform (deg).
        platform_half: f64,
    },
    /// Six explicit angles per circle, legs 1..6 (deg).
    Explicit {
        /// Base joints.
        base: [f64; 6],
        /// Platform joints.
        platform: [f64; 6],
    },
}

impl JointAngles {
    /// The (base, platform) angle of leg `i` (0-based), deg.
    pub fn of(&self, i: usize) -> (f64, f64) {
        match self {
            JointAngles::Pairs {
                first,
                base_half,
                platform_half,
            } => {
                let centre = first + 120.0 * (i / 2) as f64;
                let s = if i.is_multiple_of(2) { -1.0 } else { 1.0 };
                (centre + s * base_half, centre + s * platform_half)
            }
            JointAngles::Explicit { base, platform } => (base[i], platform[i]),
        }
    }
}

/// What the leg sensors read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LegZero {
    /// A reading of 0 is a leg length of 0 (`l_i = 0`): the sensor reads
    /// the length.
    Length,
    /// A reading of 0 is the leg length at home (`l_i` = home length).
    Home,
}

/// The design numbers of a 6-6 platform.
#[derive(Clone, Debug, PartialEq)]
pub struct Design {
    /// Free-form name.
    pub name: String,
    /// Radius of the base joint circle (mm), in the plane z = 0 of `o`.
    pub base_radius: f64,
    /// Radius of the platform joint circle (mm), in the plane z = 0 of `c`.
    pub platform_radius: f64,
    /// Angles of the joints.
    pub angles: JointAngles,
    /// Height of the platform frame above the base frame at home (mm).
    pub home_height: f64,
    /// Stroke `[min, max]` of the actuated joint (mm).
    pub stroke: [f64; 2],
    /// Largest U-joint angle (deg).
    pub ujoint: f64,
    /// Largest spherical-joint angle (deg).
    pub sjoint: f64,
    /// Offsets from home in x, y, z (mm).
    pub xyz: [[f64; 2]; 3],
    /// Offsets from home in rz, ry, rx (deg).
    pub rotations: [[f64; 2]; 3],
    /// Leg-sensor gains (mm per sensor unit), legs 1..6.
    pub gains: [f64; 6],
    /// What a zero leg reading means.
    pub zero: LegZero,
    /// The measurement-target frames and points.
    pub target: Target,
}

/// Why a design gives no usable robot.
#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    /// A number out of its range.
    #[error("{what}: expected {expected}, found {value}")]
    Range {
        /// Which number.
        what: &'static str,
        /// What it must be.
        expected: &'static str,
        /// Its value.
        value: f64,
    },
    /// Home is not reachable.
    #[error(
        "the home pose is not reachable: {0} (check the radii, the home height and the stroke)"
    )]
    Home(crate::kinematics::KinematicsError),
    /// The design cannot work (docs/formats.md, robot files).
    #[error("the design cannot work: {0}")]
    Fault(crate::kinematics::design_check::DesignFault),
}

fn check(
    what: &'static str,
    expected: &'static str,
    value: f64,
    ok: bool,
) -> Result<(), DesignError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(DesignError::Range {
            what,
            expected,
            value,
        })
    }
}

impl Design {
    fn validate(&self) -> Result<(), DesignError> {
        check(
            "base radius",
            "a positive length",
            self.base_radius,
            self.base_radius > 0.0,
        )?;
        check(
            "platform radius",
            "a positive length",
            self.platform_radius,
            self.platform_radius > 0.0,
        )?;
        check(
            "home height",
            "a positive height",
            self.home_height,
            self.home_height > 0.0,
        )?;
        check(
            "stroke",
            "[min, max] with 0 <= min < max",
            self.stroke[0],
            self.stroke[0] >= 0.0 && self.stroke[0] < self.stroke[1],
        )?;
        check(
            "U-joint limit",
            "an angle in (0, 90) deg",
            self.ujoint,
            self.ujoint > 0.0 && self.ujoint < 90.0,
        )?;
        check(
            "spherical-joint limit",
            "an angle in (0, 90) deg",
            self.sjoint,
            self.sjoint > 0.0 && self.sjoint < 90.0,
        )?;
        for g in self.gains {
            check("gain", "a non-zero finite number", g, g != 0.0)?;
        }
        for r in self.xyz.iter().chain(self.rotations.iter()) {
            check(
                "workspace range",
                "[min, max] with min <= 0 <= max",
                r[0],
                r[0] <= 0.0 && r[1] >= 0.0,
            )?;
        }
        Ok(())
    }
}

/// Leg `i`'s frame: origin at the base joint, z axis along the leg at
/// home, x axis the circle's tangent made orthogonal to z.
fn leg_frame(a: Vector3<f64>, b_at_home: Vector3<f64>) -> Matrix3<f64> {
    let z = (b_at_home - a).normalize();
    let tangent = Vector3::z().cross(&a).normalize();
    let x = (tangent - z * z.dot(&tangent)).normalize();
    let y = z.cross(&x);
    Matrix3::from_columns(&[x, y, z])
}

/// The robot of a design. Its home pose is reachable within its limits.
pub fn robot(d: &Design) -> Result<Robot, DesignError> {
    d.validate()?;
    let home_p = Vector3::new(0.0, 0.0, d.home_height);
    let legs: [Leg; 6] = std::array::from_fn(|i| {
        let (ta, tb) = d.angles.of(i);
        let (ta, tb) = (ta.to_radians(), tb.to_radians());
        let a = Vector3::new(d.base_radius * ta.cos(), d.base_radius * ta.sin(), 0.0);
        let b = Vector3::new(
            d.platform_radius * tb.cos(),
            d.platform_radius * tb.sin(),
            0.0,
        );
        let home_length = (home_p + b - a).norm();
        Leg {
            a,
            ra: euler_angles(&leg_frame(a, home_p + b)),
            b,
            l: match d.zero {
                LegZero::Length => 0.0,
                LegZero::Home => home_length,
            },
            gain: d.gains[i],
            theta1: 0.0,
            theta2: 0.0,
            beta: 0.0,
            d: 0.0,
        }
    });
    let deg = f64::to_radians;
    let robot = Robot {
        name: d.name.clone(),
        geometry: Geometry {
            legs,
            target: d.target.clone(),
        },
        limits: Limits {
            stroke: d.stroke,
            ujoint: deg(d.ujoint),
            sjoint: deg(d.sjoint),
        },
        workspace: Workspace {
            home_p,
            home_angles: Vector3::zeros(),
            xyz: d.xyz,
            angles: d.rotations.map(|r| r.map(deg)),
        },
        setup: CalibrationSetup::default(),
        calibration: None,
    };
    if let Some(f) = crate::kinematics::design_check::design_faults(&robot)
        .into_iter()
        .next()
    {
        return Err(DesignError::Fault(f));
    }
    Kinematics::new(&robot)
        .inverse_checked(&robot.workspace.home())
        .map_err(DesignError::Home)?;
    Ok(robot)
}

/// Legs whose U-joint angles at home exceed half their limit: their leg
/// frame does not point along the leg. One message per leg.
pub fn leg_frame_warnings(robot: &Robot) -> Vec<String> {
    let kin = Kinematics::new(robot);
    let home = robot.workspace.home();
    let half = robot.limits.ujoint / 2.0;
    (0..6)
        .filter_map(|i| {
            let q = kin.leg_inverse(i, &home).ok()?;
            (q[0].abs() > half || q[1].abs() > half).then(|| {
                format!(
                    "leg {}: at home its U-joint angles are q1 = {:.2} deg, q2 = {:.2} deg, above half the limit ({:.2} deg): its leg frame 'ra' does not point along the leg (hexcal new-robot computes leg frames)",
                    i + 1,
                    q[0].to_degrees(),
                    q[1].to_degrees(),
                    half.to_degrees()
                )
            })
        })
        .collect()
}

/// The design numbers of the built-in example robot.
pub fn example_design() -> Design {
    Design {
        name: "hexcal example 6-6 platform".to_string(),
        base_radius: 400.0,
        platform_radius: 250.0,
        angles: JointAngles::Pairs {
            first: 0.0,
            base_half: 10.0,
            platform_half: 50.0,
        },
        home_height: 600.0,
        stroke: [505.0, 805.0],
        ujoint: 35.0,
        sjoint: 35.0,
        xyz: [[-60.0, 60.0], [-60.0, 60.0], [-50.0, 50.0]],
        rotations: [[-10.0, 10.0]; 3],
        gains: [1.0; 6],
        zero: LegZero::Length,
        target: Target {
            a0: Vector3::new(50.0, -30.0, 20.0),
            ra0: Vector3::zeros(),
            b0: Vector3::new(10.0, 20.0, 30.0),
            rb0: Vector3::zeros(),
            points: Vec::new(),
        },
    }
}
