//! The user's conventions for poses in files: length unit, angle unit,
//! Euler convention and rotation representation, and the conversion of a
//! pose to and from a file's cells.

use crate::robot::Pose;
use crate::rotation::{euler_angles, exp_so3, log_so3, rx, ry, rz};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Length unit of the positions in a pose or measurement file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum LengthUnit {
    /// Millimetres (the default).
    #[default]
    Mm,
    /// Centimetres (OptiTrack exports).
    Cm,
    /// Metres.
    M,
}

impl LengthUnit {
    /// Factor to millimetres.
    pub fn to_mm(self) -> f64 {
        match self {
            LengthUnit::Mm => 1.0,
            LengthUnit::Cm => 10.0,
            LengthUnit::M => 1000.0,
        }
    }

    /// The unit named by `s` (case-insensitive: `mm`, `cm`, `m`, or the
    /// words in British or American spelling).
    pub fn parse(s: &str) -> Option<LengthUnit> {
        match s.trim().to_ascii_lowercase().as_str() {
            "mm" | "millimetres" | "millimeters" | "millimetre" | "millimeter" => {
                Some(LengthUnit::Mm)
            }
            "cm" | "centimetres" | "centimeters" | "centimetre" | "centimeter" => {
                Some(LengthUnit::Cm)
            }
            "m" | "metres" | "meters" | "metre" | "meter" => Some(LengthUnit::M),
            _ => None,
        }
    }

    /// The short name written in files (`mm`, `cm`, `m`).
    pub fn symbol(self) -> &'static str {
        match self {
            LengthUnit::Mm => "mm",
            LengthUnit::Cm => "cm",
            LengthUnit::M => "m",
        }
    }
}

impl std::fmt::Display for LengthUnit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LengthUnit::Mm => "millimetres",
            LengthUnit::Cm => "centimetres",
            LengthUnit::M => "metres",
        })
    }
}

/// The decimal mark of a file's numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum DecimalMark {
    /// `526.9004` (the default, except in `;`-delimited files).
    #[default]
    Point,
    /// `526,9004` (detected in `;`-delimited files; a point is read as
    /// well there).
    Comma,
}

/// Unit of the angle columns (Euler angles, rotation vectors, encoders).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum AngleUnit {
    /// Degrees.
    Deg,
    /// Radians.
    Rad,
}

impl AngleUnit {
    /// Factor to radians.
    pub fn to_rad(self) -> f64 {
        match self {
            AngleUnit::Deg => std::f64::consts::PI / 180.0,
            AngleUnit::Rad => 1.0,
        }
    }

    /// The unit named by `s` (case-insensitive: `deg`, `rad`, or the words).
    pub fn parse(s: &str) -> Option<AngleUnit> {
        match s.trim().to_ascii_lowercase().as_str() {
            "deg" | "degree" | "degrees" => Some(AngleUnit::Deg),
            "rad" | "radian" | "radians" => Some(AngleUnit::Rad),
            _ => None,
        }
    }

    /// The short name written in files.
    pub fn symbol(self) -> &'static str {
        match self {
            AngleUnit::Deg => "deg",
            AngleUnit::Rad => "rad",
        }
    }
}

impl std::fmt::Display for AngleUnit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            AngleUnit::Deg => "degrees",
            AngleUnit::Rad => "radians",
        })
    }
}

/// How three Euler angles make a rotation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum EulerConvention {
    /// `R = Rz(rz) Ry(ry) Rx(rx)`: columns `rz, ry, rx` (hexcal's default,
    /// the convention of the robot file).
    #[default]
    Zyx,
    /// `R = Rx(U) Ry(V) Rz(W)`: the PI hexapod convention, columns
    /// `u, v, w` (rotations U -> V -> W about the moving axes, that is W,
    /// V, U about the fixed Z, Y, X axes).
    XyzFixed,
}

impl EulerConvention {
    /// The name written in files and accepted by `--euler`.
    pub fn name(self) -> &'static str {
        match self {
            EulerConvention::Zyx => "zyx",
            EulerConvention::XyzFixed => "xyz-fixed",
        }
    }

    /// The convention named by `s` (case-insensitive).
    pub fn parse(s: &str) -> Option<EulerConvention> {
        match s.trim().to_ascii_lowercase().as_str() {
            "zyx" => Some(EulerConvention::Zyx),
            "xyz-fixed" => Some(EulerConvention::XyzFixed),
            _ => None,
        }
    }

    /// The rotation of angles `(about z, about y, about x)` in radians.
    pub fn matrix(self, about_zyx: [f64; 3]) -> Matrix3<f64> {
        let [z, y, x] = about_zyx;
        match self {
            EulerConvention::Zyx => rz(z) * ry(y) * rx(x),
            EulerConvention::XyzFixed => rx(x) * ry(y) * rz(z),
        }
    }

    /// The angles `(about z, about y, about x)` in radians of a rotation,
    /// the middle one in [-pi/2, pi/2].
    pub fn angles(self, r: &Matrix3<f64>) -> [f64; 3] {
        match self {
            EulerConvention::Zyx => {
                let a = euler_angles(r);
                [a[0], a[1], a[2]]
            }
            EulerConvention::XyzFixed => {
                let v = r[(0, 2)].atan2(r[(0, 0)].hypot(r[(0, 1)]));
                let w = (-r[(0, 1)]).atan2(r[(0, 0)]);
                let u = (-r[(1, 2)]).atan2(r[(2, 2)]);
                [w, v, u]
            }
        }
    }

    /// The Euler column names in file order.
    pub fn columns(self) -> [&'static str; 3] {
        match self {
            EulerConvention::Zyx => ["rz", "ry", "rx"],
            EulerConvention::XyzFixed => ["u", "v", "w"],
        }
    }
}

impl std::fmt::Display for EulerConvention {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which rotation representation a writer uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum RotationFormat {
    /// Three Euler angles (`rz, ry, rx`, or `u, v, w` with `--euler
    /// xyz-fixed`).
    #[default]
    #[value(name = "euler-zyx", alias = "euler")]
    Euler,
    /// A unit quaternion `qw, qx, qy, qz` (scalar first, `qw >= 0`).
    Quaternion,
    /// A rotation vector `wx, wy, wz` (axis times angle).
    Rotvec,
}

/// A rotation representation found in a file's header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RotationColumns {
    /// Euler angles (in the file's [`EulerConvention`]).
    Euler,
    /// `qw, qx, qy, qz`.
    Quaternion,
    /// `wx, wy, wz`.
    Vector,
}

/// The conventions of one file, as read or as written.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Conventions {
    /// Unit of positions (and target points).
    pub units: LengthUnit,
    /// Unit of every angle column; `None` is the default: Euler angles and
    /// encoders in degrees, rotation vectors in radians.
    pub angles: Option<AngleUnit>,
    /// Euler convention.
    pub euler: EulerConvention,
}

impl Conventions {
    /// Factor of Euler-angle and encoder cells to radians.
    pub fn euler_to_rad(&self) -> f64 {
        self.angles.unwrap_or(AngleUnit::Deg).to_rad()
    }

    /// Factor of rotation-vector cells to radians.
    pub fn rotvec_to_rad(&self) -> f64 {
        self.angles.unwrap_or(AngleUnit::Rad).to_rad()
    }

    /// The comment lines that declare these conventions (read back by
    /// every reader, so a file written with them reads back unchanged).
    pub fn directives(&self) -> String {
        let mut s = format!("# units: {}\n", self.units.symbol());
        if let Some(a) = self.angles {
            s.push_str(&format!("# angles: {}\n", a.symbol()));
        }
        s.push_str(&format!("# euler: {}\n", self.euler.name()));
        s
    }
}

/// How a writer formats poses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PoseFormat {
    /// Units and Euler convention.
    pub conventions: Conventions,
    /// Rotation representation.
    pub rotation: RotationFormat,
}

impl Default for PoseFormat {
    /// hexcal's default: mm, Euler `zyx` in degrees (stated in the file).
    fn default() -> Self {
        PoseFormat::new(Conventions::default(), RotationFormat::Euler)
    }
}

/// Position cells are rounded to this (in the file's unit) in pose files,
/// angles and quaternion components too: `8` rather than
/// `7.999999999999998`.
pub const POSE_ROUNDING: f64 = 1e-9;

impl PoseFormat {
    /// A format whose angle unit is always stated: without one, degrees,
    /// or radians for rotation vectors (so a file written by hexcal reads
    /// back the same whatever options the reader is given).
    pub fn new(conventions: Conventions, rotation: RotationFormat) -> PoseFormat {
        let angles = conventions.angles.or(Some(match rotation {
            RotationFormat::Rotvec => AngleUnit::Rad,
            _ => AngleUnit::Deg,
        }));
        PoseFormat {
            conventions: Conventions {
                angles,
                ..conventions
            },
            rotation,
        }
    }

    /// The pose columns: `x, y, z` then the rotation's.
    pub fn columns(&self) -> Vec<String> {
        let rot: Vec<&str> = match self.rotation {
            RotationFormat::Euler => self.conventions.euler.columns().to_vec(),
            RotationFormat::Quaternion => vec!["qw", "qx", "qy", "qz"],
            RotationFormat::Rotvec => vec!["wx", "wy", "wz"],
        };
        ["x", "y", "z"]
            .iter()
            .chain(rot.iter())
            .map(|s| s.to_string())
            .collect()
    }

    /// Append the cells of a pose (file units) to `out`.
    pub fn cells(&self, pose: &Pose, out: &mut Vec<f64>) {
        let c = &self.conventions;
        let f = 1.0 / c.units.to_mm();
        out.extend([pose.p[0] * f, pose.p[1] * f, pose.p[2] * f]);
        match self.rotation {
            RotationFormat::Euler => {
                let [z, y, x] = c.euler.angles(&pose.r);
                let k = 1.0 / c.euler_to_rad();
                match c.euler {
                    EulerConvention::Zyx => out.extend([z * k, y * k, x * k]),
                    EulerConvention::XyzFixed => out.extend([x * k, y * k, z * k]),
                }
            }
            RotationFormat::Quaternion => {
                let q = UnitQuaternion::from_matrix(&pose.r);
                let s = if q.w < 0.0 { -1.0 } else { 1.0 };
                out.extend([q.w * s, q.i * s, q.j * s, q.k * s]);
            }
            RotationFormat::Rotvec => {
                let w = log_so3(&pose.r) / c.rotvec_to_rad();
                out.extend([w[0], w[1], w[2]]);
            }
        }
    }
}

/// A rotation from the cells of a representation; `Err` says why it is not
/// a rotation.
pub fn rotation_from(
    columns: RotationColumns,
    c: &Conventions,
    cells: &[f64],
) -> Result<Matrix3<f64>, String> {
    let r = match columns {
        RotationColumns::Euler => {
            let k = c.euler_to_rad();
            c.euler.matrix([cells[0] * k, cells[1] * k, cells[2] * k])
        }
        RotationColumns::Quaternion => {
            let q = nalgebra::Quaternion::new(cells[0], cells[1], cells[2], cells[3]);
            let n = q.norm();
            if !((n - 1.0).abs() <= QUATERNION_TOLERANCE) {
                return Err(format!(
                    "quaternion qw,qx,qy,qz has norm {n}, expected 1 within {QUATERNION_TOLERANCE}"
                ));
            }
            *UnitQuaternion::from_quaternion(q)
                .to_rotation_matrix()
                .matrix()
        }
        RotationColumns::Vector => {
            let k = c.rotvec_to_rad();
            exp_so3(&Vector3::new(cells[0] * k, cells[1] * k, cells[2] * k))
        }
    };
    if r.iter().all(|x| x.is_finite()) {
        Ok(r)
    } else {
        Err("rotation is not finite".into())
    }
}

/// Largest deviation of a quaternion's norm from 1 that is accepted.
pub const QUATERNION_TOLERANCE: f64 = 1e-6;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xyz_fixed_angles_invert_the_matrix() {
        let e = EulerConvention::XyzFixed;
        let a = [0.3, -0.4, 0.2];
        let r = e.matrix(a);
        let b = e.angles(&r);
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-14);
        }
        // U about x first in the moving frame: R = Rx(u) Ry(v) Rz(w).
        let direct = rx(0.2) * ry(-0.4) * rz(0.3);
        assert!((r - direct).norm() < 1e-15);
    }
}
