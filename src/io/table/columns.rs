//! Column names of pose and measurement files, and the fixed slots the
//! reader stores recognised cells in.

use super::convention::PoseFormat;
use crate::kinematics::Readings;
use crate::method::{DeviceKind, JointStatus, MethodSpec};
use crate::params::MAX_POINTS;
use crate::robot::Pose;

/// Column names of a pose in hexcal's default convention (position in mm,
/// Euler angles `Rz Ry Rx` in degrees).
pub const POSE_COLUMNS: [&str; 6] = ["x", "y", "z", "rz", "ry", "rx"];

/// The column that numbers experiments (configurations sharing the values
/// of constrained joints).
pub const EXPERIMENT_COLUMN: &str = "experiment";

/// The column that marks repeated visits of one commanded pose (ISO 9283
/// statistics of `validate`).
pub const POSE_ID_COLUMN: &str = "pose_id";

/// Column of the configuration's number in a joined measurement file
/// (`hexcal join`): a whole number, unique per row.
pub const CONFIG_COLUMN: &str = "config";

/// The column `hexcal fk` writes: 1 where Newton's method ended in another
/// assembly mode than its start. Readers ignore it.
pub const ASSEMBLY_MODE_COLUMN: &str = "assembly_mode_changed";

/// Leg-reading column names `L1..L6`.
pub fn leg_columns() -> Vec<String> {
    (1..=6).map(|i| format!("L{i}")).collect()
}

/// Encoder column names `phi1.1, phi1.2, ..., phi6.2`.
pub fn encoder_columns() -> Vec<String> {
    (1..=6)
        .flat_map(|i| [format!("phi{i}.1"), format!("phi{i}.2")])
        .collect()
}

/// Joint-value columns that `hexcal ik` writes beside the readings
/// (`q1.1 .. q6.3` in deg, deg, mm; spherical angles `s1..s6` in deg).
/// Readers accept them without a warning and ignore them.
pub fn joint_columns() -> Vec<String> {
    let mut v: Vec<String> = (1..=6)
        .flat_map(|i| (1..=3).map(move |k| format!("q{i}.{k}")))
        .collect();
    v.extend((1..=6).map(|i| format!("s{i}")));
    v
}

/// Columns readers accept and ignore without a warning: joint values, and
/// the frame and time columns of motion-capture exports.
pub(super) fn ignored_column(name: &str) -> bool {
    const TIME: [&str; 6] = [
        "frame",
        "time",
        "sub frame",
        "time (seconds)",
        "timestamp",
        "t",
    ];
    TIME.contains(&name.to_ascii_lowercase().as_str())
        || name == ASSEMBLY_MODE_COLUMN
        || joint_columns().iter().any(|c| c == name)
}

/// Column names of the device's target-point readings `p1.x, p1.y, p1.z,
/// p2.x, ...` for `count` points.
pub fn point_columns(count: usize) -> Vec<String> {
    (1..=count)
        .flat_map(|k| ["x", "y", "z"].map(|c| format!("p{k}.{c}")))
        .collect()
}

/// A group of measurement columns a command may need.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Group {
    /// `L1..L6`.
    Legs,
    /// `phi1.1..phi6.2`.
    Encoders,
    /// `x,y,z,rz,ry,rx` of the external device (any rotation).
    Device,
}

impl Group {
    /// The column names of the group.
    pub fn columns(self) -> Vec<String> {
        match self {
            Group::Legs => leg_columns(),
            Group::Encoders => encoder_columns(),
            Group::Device => POSE_COLUMNS.iter().map(|s| s.to_string()).collect(),
        }
    }
}

/// Slot ranges of the reader's fixed cell array.
pub(super) const S_LEGS: usize = 0;
pub(super) const S_PHI: usize = 6;
pub(super) const S_POS: usize = 18;
/// Euler angles stored as (about z, about y, about x) whatever the file's
/// column order.
pub(super) const S_EULER: usize = 21;
pub(super) const S_QUAT: usize = 24;
pub(super) const S_ROTVEC: usize = 28;
pub(super) const S_POINTS: usize = 31;
pub(super) const S_EXPERIMENT: usize = S_POINTS + 3 * MAX_POINTS;
pub(super) const S_POSE_ID: usize = S_EXPERIMENT + 1;
pub(super) const S_CONFIG: usize = S_POSE_ID + 1;
pub(super) const N_SLOTS: usize = S_CONFIG + 1;

/// The canonical name of each slot (the default convention's names).
pub(super) fn slot_names() -> Vec<String> {
    let mut v = leg_columns();
    v.extend(encoder_columns());
    v.extend(
        [
            "x", "y", "z", "rz", "ry", "rx", "qw", "qx", "qy", "qz", "wx", "wy", "wz",
        ]
        .iter()
        .map(|s| s.to_string()),
    );
    v.extend(point_columns(MAX_POINTS));
    v.push(EXPERIMENT_COLUMN.to_string());
    v.push(POSE_ID_COLUMN.to_string());
    v.push(CONFIG_COLUMN.to_string());
    v
}

/// What a header name means.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Meaning {
    /// A slot, by its canonical name.
    Slot(usize),
    /// An Euler angle named in the PI convention (`u, v, w`): the slot, and
    /// the file is in [`super::EulerConvention::XyzFixed`].
    PiAngle(usize),
}

/// The meaning of a plain header name: canonical names exactly, and `u,
/// v, w` (or `U, V, W`, with `X, Y, Z`) for PI-style files.
pub(super) fn meaning(name: &str, names: &[String]) -> Option<Meaning> {
    if let Some(slot) = names.iter().position(|n| n == name) {
        return Some(Meaning::Slot(slot));
    }
    match name {
        "X" => Some(Meaning::Slot(S_POS)),
        "Y" => Some(Meaning::Slot(S_POS + 1)),
        "Z" => Some(Meaning::Slot(S_POS + 2)),
        "u" | "U" => Some(Meaning::PiAngle(S_EULER + 2)),
        "v" | "V" => Some(Meaning::PiAngle(S_EULER + 1)),
        "w" | "W" => Some(Meaning::PiAngle(S_EULER)),
        _ => None,
    }
}

/// The measurement columns a method needs for a robot with `points`
/// target points, the device written in `format`.
pub fn method_columns(spec: &MethodSpec, points: usize, format: &PoseFormat) -> Vec<String> {
    let mut c = Vec::new();
    for (i, leg) in spec.joints.iter().enumerate() {
        if leg[2] == JointStatus::Measured {
            c.push(format!("L{}", i + 1));
        }
    }
    for (i, leg) in spec.joints.iter().enumerate() {
        for j in 0..2 {
            if leg[j] == JointStatus::Measured {
                c.push(format!("phi{}.{}", i + 1, j + 1));
            }
        }
    }
    match spec.device {
        DeviceKind::Pose => c.extend(format.columns()),
        DeviceKind::Points => c.extend(point_columns(points)),
        DeviceKind::None => {}
    }
    if spec.has_constraints() {
        c.push(EXPERIMENT_COLUMN.to_string());
    }
    c
}

/// The measurement columns a method needs, in the default conventions
/// (`rz, ry, rx` stand for any rotation representation).
pub fn required_columns(spec: &MethodSpec, points: usize) -> Vec<String> {
    method_columns(spec, points, &PoseFormat::default())
}

/// The row of a method's columns ([`method_columns`]) for a simulated
/// configuration: leg readings, encoders, device pose or points,
/// experiment number.
pub fn method_row(
    spec: &MethodSpec,
    readings: &Readings,
    device: &Pose,
    points: &[nalgebra::Vector3<f64>],
    experiment: Option<i64>,
    format: &PoseFormat,
) -> Vec<f64> {
    let mut v = Vec::new();
    let enc = 1.0 / format.conventions.euler_to_rad();
    for (i, leg) in spec.joints.iter().enumerate() {
        if leg[2] == JointStatus::Measured {
            v.push(readings.legs[i]);
        }
    }
    for (i, leg) in spec.joints.iter().enumerate() {
        for j in 0..2 {
            if leg[j] == JointStatus::Measured {
                v.push(readings.phi[i][j] * enc);
            }
        }
    }
    match spec.device {
        DeviceKind::Pose => format.cells(device, &mut v),
        DeviceKind::Points => {
            let f = 1.0 / format.conventions.units.to_mm();
            v.extend(points.iter().flat_map(|p| [p[0] * f, p[1] * f, p[2] * f]));
        }
        DeviceKind::None => {}
    }
    if let Some(e) = experiment {
        v.push(e as f64);
    }
    v
}

/// Header of a full measurement file: `L1..L6`, `phi1.1..phi6.2`, the
/// device pose.
pub fn measurement_header(format: &PoseFormat) -> Vec<String> {
    let mut header = leg_columns();
    header.extend(encoder_columns());
    header.extend(format.columns());
    header
}

/// The row of a full measurement file for readings and a device reading.
pub fn measurement_row(r: &Readings, device: &Pose, format: &PoseFormat) -> Vec<f64> {
    let mut row = readings_row(r, format);
    format.cells(device, &mut row);
    row
}

/// The row of measurement columns for readings (encoders in the format's
/// angle unit, degrees by default).
pub fn readings_row(r: &Readings, format: &PoseFormat) -> Vec<f64> {
    let enc = 1.0 / format.conventions.euler_to_rad();
    let mut v: Vec<f64> = r.legs.to_vec();
    for p in &r.phi {
        v.push(p[0] * enc);
        v.push(p[1] * enc);
    }
    v
}
