//! The [`Robot`]: a named geometry with its joint limits and workspace box,
//! and the calibration set-up that travels with it in the robot file
//! ([`CalibrationSetup`]: priors, bounds, sensor maps); the platform
//! [`Pose`] type, and the built-in example robot.

use crate::params::{Geometry, Leg, ParamSet, Target, Tolerance};
use crate::rotation::{euler, euler_angles};
use nalgebra::{Matrix3, Vector3};

/// A rigid pose: frame `c` in frame `o` (or any frame in another).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation matrix.
    pub r: Matrix3<f64>,
    /// Translation (mm).
    pub p: Vector3<f64>,
}

impl Pose {
    /// The identity pose.
    pub fn identity() -> Pose {
        Pose {
            r: Matrix3::identity(),
            p: Vector3::zeros(),
        }
    }

    /// A pose from a position (mm) and Euler angles `(rz, ry, rx)` (rad).
    pub fn from_euler(p: Vector3<f64>, angles: Vector3<f64>) -> Pose {
        Pose {
            r: euler(&angles),
            p,
        }
    }

    /// The pose as `[x, y, z, rz, ry, rx]` in file units (mm, deg).
    pub fn to_file_row(&self) -> [f64; 6] {
        let a = euler_angles(&self.r).map(f64::to_degrees);
        [self.p[0], self.p[1], self.p[2], a[0], a[1], a[2]]
    }

    /// A pose from `[x, y, z, rz, ry, rx]` in file units (mm, deg).
    pub fn from_file_row(v: &[f64; 6]) -> Pose {
        Pose::from_euler(
            Vector3::new(v[0], v[1], v[2]),
            Vector3::new(v[3], v[4], v[5]).map(f64::to_radians),
        )
    }

    /// Composition `self * other`.
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            r: self.r * other.r,
            p: self.p + self.r * other.p,
        }
    }

    /// The inverse pose.
    pub fn inverse(&self) -> Pose {
        let rt = self.r.transpose();
        Pose {
            r: rt,
            p: -(rt * self.p),
        }
    }

    /// Position error (mm) and orientation error (rad) between two poses.
    pub fn distance(&self, other: &Pose) -> (f64, f64) {
        (
            (self.p - other.p).norm(),
            crate::rotation::angle_between(&self.r, &other.r),
        )
    }
}

/// Joint limits (internal units).
#[derive(Clone, Debug, PartialEq)]
pub struct Limits {
    /// Range of the prismatic joint `q_i3` (mm).
    pub stroke: [f64; 2],
    /// Largest `|q_i1|`, `|q_i2|` (rad).
    pub ujoint: f64,
    /// Largest spherical-joint angle from its axis (rad).
    pub sjoint: f64,
}

/// The box of platform poses used for planning and simulation.
#[derive(Clone, Debug, PartialEq)]
pub struct Workspace {
    /// Platform position at home (mm).
    pub home_p: Vector3<f64>,
    /// Platform Euler angles `(rz, ry, rx)` at home (rad).
    pub home_angles: Vector3<f64>,
    /// Offsets from home in x, y, z (mm) as `[min, max]`.
    pub xyz: [[f64; 2]; 3],
    /// Offsets from the home angles rz, ry, rx (rad) as `[min, max]`.
    pub angles: [[f64; 2]; 3],
}

impl Workspace {
    /// The home pose.
    pub fn home(&self) -> Pose {
        Pose::from_euler(self.home_p, self.home_angles)
    }

    /// The pose at offsets `(dx, dy, dz, drz, dry, drx)` from home (mm, rad).
    pub fn pose_at(&self, offsets: &[f64; 6]) -> Pose {
        Pose::from_euler(
            self.home_p + Vector3::new(offsets[0], offsets[1], offsets[2]),
            self.home_angles + Vector3::new(offsets[3], offsets[4], offsets[5]),
        )
    }

    /// The six `[min, max]` offset ranges in the order x, y, z, rz, ry, rx.
    pub fn ranges(&self) -> [[f64; 2]; 6] {
        [
            self.xyz[0],
            self.xyz[1],
            self.xyz[2],
            self.angles[0],
            self.angles[1],
            self.angles[2],
        ]
    }
}

/// A complete robot description: what a robot file holds.
#[derive(Clone, Debug)]
pub struct Robot {
    /// Free-form name.
    pub name: String,
    /// The kinematic parameters.
    pub geometry: Geometry,
    /// Joint limits.
    pub limits: Limits,
    /// Workspace box.
    pub workspace: Workspace,
    /// Priors, bounds and sensor maps used when calibrating this robot.
    pub setup: CalibrationSetup,
    /// How this robot file was calibrated, if it was (its `[calibration]`
    /// table).
    pub calibration: Option<CalibrationRecord>,
}

/// What a calibrated robot file records of its calibration.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationRecord {
    /// The method (`m1`, `m2`, ..., or a method file's name).
    pub method: String,
    /// The measurement file.
    pub data: String,
    /// Whether the target frames `a0, ra0, b0, rb0` were identified.
    pub targets_identified: bool,
    /// `trusted` or `untrusted` (`None`: a file without a verdict).
    pub verdict: Option<String>,
    /// The calibration's exit status.
    pub exit_status: Option<i32>,
    /// The failed gates' names.
    pub gates: Vec<String>,
    /// Deterministic id of the calibration's inputs, options and hexcal's
    /// version; the report carries the same.
    pub run_id: Option<String>,
}

impl CalibrationRecord {
    /// Whether the record says the calibration is not to be trusted.
    pub fn untrusted(&self) -> bool {
        self.verdict.as_deref().is_some_and(|v| v != "trusted")
    }

    /// "its calibration is untrusted (exit status 3; failed gates: ...)",
    /// when it is.
    pub fn distrust(&self) -> Option<String> {
        if !self.untrusted() {
            return None;
        }
        Some(format!(
            "its calibration is untrusted (exit status {}{})",
            self.exit_status.map_or("?".into(), |e| e.to_string()),
            if self.gates.is_empty() {
                String::new()
            } else {
                format!("; failed gates: {}", self.gates.join(", "))
            }
        ))
    }
}

/// What a calibration of a robot needs beyond its geometry: design
/// tolerances, hard bounds and the maps of its sensors.
#[derive(Clone, Debug, Default)]
pub struct CalibrationSetup {
    /// Design tolerances used as Gaussian priors (each set from one
    /// pattern of the file; later entries override earlier ones).
    pub priors: Vec<(ParamSet, Tolerance)>,
    /// Hard bounds the solver never leaves, `[min, max]` in file units.
    pub bounds: Vec<(ParamSet, [f64; 2])>,
    /// Design tolerances (the sanity gate on parameter changes).
    pub tolerances: Vec<(ParamSet, Tolerance)>,
    /// Sensor maps from raw readings to the values of the model, per leg.
    pub sensors: [SensorMaps; 6],
}

impl CalibrationSetup {
    /// Whether any leg has a sensor map.
    pub fn has_sensor_maps(&self) -> bool {
        self.sensors
            .iter()
            .any(|m| !(m.leg.is_empty() && m.phi1.is_empty() && m.phi2.is_empty()))
    }
}

/// Polynomial maps from a raw sensor reading to the value the model uses
/// (`sum_k c_k raw^k`, file units); empty means identity. The paper maps
/// its encoders through degree-5 polynomials calibrated beforehand.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SensorMaps {
    /// Leg sensor: raw reading to `L_i` (then `q_i3 = gain L_i + l`).
    pub leg: Vec<f64>,
    /// First U-joint encoder: raw reading (deg) to `phi_i1` (deg).
    pub phi1: Vec<f64>,
    /// Second U-joint encoder: raw reading (deg) to `phi_i2` (deg).
    pub phi2: Vec<f64>,
}

/// The built-in example robot: a 6-6 platform with base radius 400 mm,
/// platform radius 250 mm, home at z = 600 mm (see the README).
pub fn example_robot() -> Robot {
    let home_p = Vector3::new(0.0, 0.0, 600.0);
    let legs = std::array::from_fn(|i| {
        let k = (i / 2) as f64;
        let (base_deg, plat_deg) = if i % 2 == 0 {
            (120.0 * k - 10.0, 120.0 * k - 50.0)
        } else {
            (120.0 * k + 10.0, 120.0 * k + 50.0)
        };
        let (ta, tb) = (base_deg.to_radians(), plat_deg.to_radians());
        let a = Vector3::new(400.0 * ta.cos(), 400.0 * ta.sin(), 0.0);
        let b = Vector3::new(250.0 * tb.cos(), 250.0 * tb.sin(), 0.0);
        let z = (home_p + b - a).normalize();
        let tangent = Vector3::z().cross(&a).normalize();
        let x = (tangent - z * z.dot(&tangent)).normalize();
        let y = z.cross(&x);
        let ra = Matrix3::from_columns(&[x, y, z]);
        Leg {
            a,
            ra: euler_angles(&ra),
            b,
            l: 0.0,
            gain: 1.0,
            theta1: 0.0,
            theta2: 0.0,
            beta: 0.0,
            d: 0.0,
        }
    });
    let target = Target {
        a0: Vector3::new(50.0, -30.0, 20.0),
        ra0: Vector3::zeros(),
        b0: Vector3::new(10.0, 20.0, 30.0),
        rb0: Vector3::zeros(),
        points: Vec::new(),
    };
    let deg = f64::to_radians;
    Robot {
        name: "hexcal example 6-6 platform".to_string(),
        geometry: Geometry { legs, target },
        limits: Limits {
            stroke: [505.0, 805.0],
            ujoint: deg(35.0),
            sjoint: deg(35.0),
        },
        workspace: Workspace {
            home_p,
            home_angles: Vector3::zeros(),
            xyz: [[-60.0, 60.0], [-60.0, 60.0], [-50.0, 50.0]],
            angles: [[deg(-10.0), deg(10.0)]; 3],
        },
        setup: CalibrationSetup::default(),
        calibration: None,
    }
}
