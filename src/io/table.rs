//! Pose files and measurement files (CSV with a header; documented in
//! `docs/formats.md`). Lines starting with `#` are comments. Columns may come
//! in any order; unknown columns are named in warnings.

use super::FileError;
use crate::kinematics::Readings;
use crate::method::{DeviceKind, JointStatus, MethodSpec};
use crate::params::MAX_POINTS;
use crate::robot::{Pose, SensorMaps};
use std::collections::HashMap;
use std::path::Path;

/// Column names of a pose (pose files, and the external device in
/// measurement files): position in mm, Euler angles `Rz Ry Rx` in degrees.
pub const POSE_COLUMNS: [&str; 6] = ["x", "y", "z", "rz", "ry", "rx"];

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

/// A group of measurement columns a command may need.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Group {
    /// `L1..L6`.
    Legs,
    /// `phi1.1..phi6.2`.
    Encoders,
    /// `x,y,z,rz,ry,rx` of the external device.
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

/// Length unit of the positions in a pose or measurement file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LengthUnit {
    /// Millimetres (the default).
    Mm,
    /// Metres.
    M,
}

impl LengthUnit {
    /// Factor to millimetres.
    pub fn to_mm(self) -> f64 {
        match self {
            LengthUnit::Mm => 1.0,
            LengthUnit::M => 1000.0,
        }
    }

    fn parse(s: &str) -> Option<LengthUnit> {
        match s.trim() {
            "mm" => Some(LengthUnit::Mm),
            "m" => Some(LengthUnit::M),
            _ => None,
        }
    }
}

/// How to read a pose or measurement file.
#[derive(Clone, Copy, Debug, Default)]
pub struct ReadOptions {
    /// Unit of the position columns (`--units`); when `None`, a header
    /// comment `# units: m` (or `mm`) decides, else millimetres.
    pub units: Option<LengthUnit>,
}

/// Largest deviation of a quaternion's norm from 1 that is accepted.
pub const QUATERNION_TOLERANCE: f64 = 1e-6;

const S_LEGS: usize = 0;
const S_PHI: usize = 6;
const S_POS: usize = 18;
const S_EULER: usize = 21;
const S_QUAT: usize = 24;
const S_ROTVEC: usize = 28;
const S_POINTS: usize = 31;
const S_EXPERIMENT: usize = S_POINTS + 3 * MAX_POINTS;
const N_SLOTS: usize = S_EXPERIMENT + 1;

/// Column names of the device's target-point readings `p1.x, p1.y, p1.z,
/// p2.x, ...` for `count` points.
pub fn point_columns(count: usize) -> Vec<String> {
    (1..=count)
        .flat_map(|k| ["x", "y", "z"].map(|c| format!("p{k}.{c}")))
        .collect()
}

/// The measurement columns a method needs for a robot with `points`
/// target points (`rz, ry, rx` stand for any rotation representation).
pub fn method_columns(spec: &MethodSpec, points: usize) -> Vec<String> {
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
        DeviceKind::Pose => c.extend(POSE_COLUMNS.map(String::from)),
        DeviceKind::Points => c.extend(point_columns(points)),
        DeviceKind::None => {}
    }
    if spec.has_constraints() {
        c.push(EXPERIMENT_COLUMN.to_string());
    }
    c
}

/// The row of a method's columns ([`method_columns`]) for a simulated
/// configuration: leg readings, encoders (deg), device pose or points,
/// experiment number.
pub fn method_row(
    spec: &MethodSpec,
    readings: &Readings,
    device: &Pose,
    points: &[nalgebra::Vector3<f64>],
    experiment: Option<i64>,
) -> Vec<f64> {
    let mut v = Vec::new();
    for (i, leg) in spec.joints.iter().enumerate() {
        if leg[2] == JointStatus::Measured {
            v.push(readings.legs[i]);
        }
    }
    for (i, leg) in spec.joints.iter().enumerate() {
        for j in 0..2 {
            if leg[j] == JointStatus::Measured {
                v.push(readings.phi[i][j].to_degrees());
            }
        }
    }
    match spec.device {
        DeviceKind::Pose => v.extend(device.to_file_row()),
        DeviceKind::Points => v.extend(points.iter().flat_map(|p| [p[0], p[1], p[2]])),
        DeviceKind::None => {}
    }
    if let Some(e) = experiment {
        v.push(e as f64);
    }
    v
}

/// The column that numbers experiments (configurations sharing the values
/// of constrained joints).
pub const EXPERIMENT_COLUMN: &str = "experiment";

fn slot_names() -> Vec<String> {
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
    v
}

/// How the rotation of a pose is given.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Rotation {
    Euler,
    Quaternion,
    Vector,
}

struct Header {
    present: [bool; N_SLOTS],
    rotation: Option<Rotation>,
    warnings: Vec<String>,
    unit: LengthUnit,
    points: usize,
    line: usize,
    fields: Vec<String>,
}

impl Header {
    fn all(&self, range: std::ops::Range<usize>) -> bool {
        range.into_iter().all(|i| self.present[i])
    }

    fn any(&self, range: std::ops::Range<usize>) -> bool {
        range.into_iter().any(|i| self.present[i])
    }

    fn has_pose(&self) -> bool {
        self.all(S_POS..S_POS + 3) && self.rotation.is_some()
    }

    fn missing_pose(&self) -> Vec<String> {
        let names = slot_names();
        let mut m: Vec<String> = (S_POS..S_POS + 3)
            .filter(|&i| !self.present[i])
            .map(|i| names[i].clone())
            .collect();
        if self.rotation.is_none() {
            m.push("a rotation (rz,ry,rx or qw,qx,qy,qz or wx,wy,wz)".into());
        }
        m
    }
}

fn at(label: &str, line: usize, column: Option<usize>, message: String) -> FileError {
    FileError::At {
        path: label.to_string(),
        line,
        column,
        message,
    }
}

/// The unit declared by a `# units: ...` comment before the header.
fn header_units(text_start: &str, label: &str) -> Result<Option<(LengthUnit, usize)>, FileError> {
    for (i, line) in text_start.lines().enumerate() {
        let t = line.trim();
        let Some(c) = t.strip_prefix('#') else { break };
        let c = c.trim();
        if let Some(rest) = c.strip_prefix("units").map(str::trim) {
            let v = rest.trim_start_matches([':', '=']).trim();
            return match LengthUnit::parse(v) {
                Some(u) => Ok(Some((u, i + 1))),
                None => Err(at(
                    label,
                    i + 1,
                    None,
                    format!("unknown units '{v}': expected 'mm' or 'm'"),
                )),
            };
        }
    }
    Ok(None)
}

/// Parse a CSV stream row by row, calling `on_row(line, values)` with the
/// recognised cells (slots not present are NaN); rows are never collected
/// here, so a large file is held once, by the caller's typed vectors.
fn stream<R: std::io::BufRead>(
    mut reader: R,
    label: &str,
    opts: &ReadOptions,
    mut on_row: impl FnMut(&Header, usize, &[f64; N_SLOTS]) -> Result<(), FileError>,
) -> Result<Header, FileError> {
    // Look at the leading comment lines for a units declaration.
    let head = reader.fill_buf().map_err(|source| FileError::Read {
        path: label.to_string(),
        source,
    })?;
    let head_text = String::from_utf8_lossy(&head[..head.len().min(8192)]).into_owned();
    let declared = header_units(&head_text, label)?;
    let unit = match (opts.units, declared) {
        (Some(u), Some((d, line))) if u != d => {
            return Err(at(
                label,
                line,
                None,
                format!("the file declares units {d:?} but --units says {u:?}"),
            ));
        }
        (Some(u), _) => u,
        (None, Some((d, _))) => d,
        (None, None) => LengthUnit::Mm,
    };
    let mut rdr = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(reader);
    let csv_err = |e: csv::Error| {
        let line = e.position().map_or(1, |p| p.line() as usize);
        match e.kind() {
            csv::ErrorKind::Io(_) => FileError::Content {
                path: label.to_string(),
                message: format!("read error: {e}"),
            },
            _ => at(label, line, None, format!("malformed CSV: {e}")),
        }
    };
    let header = rdr.headers().map_err(csv_err)?.clone();
    let header_line = header.position().map_or(1, |p| p.line() as usize);
    if header.is_empty() || (header.len() == 1 && header[0].is_empty()) {
        return Err(FileError::Content {
            path: label.to_string(),
            message: "empty file: expected a header line naming columns such as L1,...,L6 or x,y,z,rz,ry,rx".to_string(),
        });
    }
    let names = slot_names();
    let extra = joint_columns();
    let mut h = Header {
        present: [false; N_SLOTS],
        rotation: None,
        warnings: Vec::new(),
        unit,
        points: 0,
        line: header_line,
        fields: header.iter().map(str::to_string).collect(),
    };
    let mut field_slot: Vec<Option<usize>> = Vec::with_capacity(header.len());
    let mut seen: HashMap<&str, usize> = HashMap::new();
    for (k, name) in header.iter().enumerate() {
        if let Some(first) = seen.insert(name, k) {
            return Err(at(
                label,
                header_line,
                Some(k + 1),
                format!(
                    "column '{name}' appears twice (fields {} and {})",
                    first + 1,
                    k + 1
                ),
            ));
        }
        match names.iter().position(|n| n == name) {
            Some(slot) => {
                h.present[slot] = true;
                field_slot.push(Some(slot));
            }
            None => {
                if !extra.iter().any(|c| c == name) {
                    h.warnings.push(format!(
                        "{label}: unknown column '{name}' (field {}) is ignored",
                        k + 1
                    ));
                }
                field_slot.push(None);
            }
        }
    }
    let reps: Vec<Rotation> = [
        (S_EULER..S_EULER + 3, Rotation::Euler),
        (S_QUAT..S_QUAT + 4, Rotation::Quaternion),
        (S_ROTVEC..S_ROTVEC + 3, Rotation::Vector),
    ]
    .into_iter()
    .filter(|(r, _)| r.clone().any(|i| h.present[i]))
    .map(|(r, rep)| {
        if r.clone().all(|i| h.present[i]) {
            Ok(rep)
        } else {
            let missing: Vec<String> = r
                .filter(|&i| !h.present[i])
                .map(|i| names[i].clone())
                .collect();
            Err(at(
                label,
                header_line,
                None,
                format!("incomplete rotation columns: {} missing", missing.join(",")),
            ))
        }
    })
    .collect::<Result<_, _>>()?;
    if reps.len() > 1 {
        return Err(at(
            label,
            header_line,
            None,
            "more than one rotation representation (give one of rz,ry,rx / qw,qx,qy,qz / wx,wy,wz)"
                .into(),
        ));
    }
    h.rotation = reps.first().copied();
    h.points = point_count(&h, label, header_line)?;
    let mut record = csv::StringRecord::new();
    let mut values = [f64::NAN; N_SLOTS];
    let mut rows = 0usize;
    loop {
        match rdr.read_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => return Err(csv_err(e)),
        }
        let line = record.position().map_or(0, |p| p.line() as usize);
        if record.len() == 1 && record[0].is_empty() {
            continue; // blank line
        }
        if record.len() != header.len() {
            return Err(at(
                label,
                line,
                None,
                format!(
                    "expected {} fields as in the header, found {}",
                    header.len(),
                    record.len()
                ),
            ));
        }
        for (k, cell) in record.iter().enumerate() {
            let Some(slot) = field_slot[k] else { continue };
            let name = &names[slot];
            let value: f64 = cell.parse().map_err(|_| {
                at(
                    label,
                    line,
                    Some(k + 1),
                    format!("column '{name}': expected a number, found '{cell}'"),
                )
            })?;
            if !value.is_finite() {
                return Err(at(
                    label,
                    line,
                    Some(k + 1),
                    format!("column '{name}': expected a finite number, found '{cell}'"),
                ));
            }
            values[slot] = value;
        }
        on_row(&h, line, &values)?;
        rows += 1;
    }
    if rows == 0 {
        return Err(FileError::Content {
            path: label.to_string(),
            message: "no data rows after the header".to_string(),
        });
    }
    Ok(h)
}

/// The number of target points with columns: `p1 .. pK` each complete.
fn point_count(h: &Header, label: &str, header_line: usize) -> Result<usize, FileError> {
    let names = slot_names();
    let mut count = 0;
    for k in 0..MAX_POINTS {
        let r = S_POINTS + 3 * k..S_POINTS + 3 * k + 3;
        if !h.any(r.clone()) {
            continue;
        }
        let missing: Vec<&str> = r
            .filter(|&i| !h.present[i])
            .map(|i| names[i].as_str())
            .collect();
        if !missing.is_empty() {
            return Err(at(
                label,
                header_line,
                None,
                format!(
                    "incomplete target-point columns: {} missing",
                    missing.join(",")
                ),
            ));
        }
        if count != k {
            return Err(at(
                label,
                header_line,
                None,
                format!("target-point columns p{} are present but p{} are not: number the points from 1 without gaps", k + 1, count + 1),
            ));
        }
        count = k + 1;
    }
    Ok(count)
}

/// The pose of a row (positions converted to mm).
fn row_pose(h: &Header, v: &[f64; N_SLOTS], label: &str, line: usize) -> Result<Pose, FileError> {
    let f = h.unit.to_mm();
    let p = nalgebra::Vector3::new(v[S_POS] * f, v[S_POS + 1] * f, v[S_POS + 2] * f);
    if !(p.iter().all(|x| x.is_finite())) {
        return Err(at(
            label,
            line,
            None,
            "position out of range after unit conversion".into(),
        ));
    }
    let r = match h.rotation.expect("checked by the caller") {
        Rotation::Euler => crate::rotation::euler(
            &nalgebra::Vector3::new(v[S_EULER], v[S_EULER + 1], v[S_EULER + 2])
                .map(f64::to_radians),
        ),
        Rotation::Quaternion => {
            let q = nalgebra::Vector4::new(v[S_QUAT], v[S_QUAT + 1], v[S_QUAT + 2], v[S_QUAT + 3]);
            let n = q.norm();
            if !((n - 1.0).abs() <= QUATERNION_TOLERANCE) {
                return Err(at(label, line, None, format!("quaternion qw,qx,qy,qz has norm {n}, expected 1 within {QUATERNION_TOLERANCE}")));
            }
            let uq = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                q[0], q[1], q[2], q[3],
            ));
            *uq.to_rotation_matrix().matrix()
        }
        Rotation::Vector => crate::rotation::exp_so3(&nalgebra::Vector3::new(
            v[S_ROTVEC],
            v[S_ROTVEC + 1],
            v[S_ROTVEC + 2],
        )),
    };
    if !r.iter().all(|x| x.is_finite()) {
        return Err(at(label, line, None, "rotation is not finite".into()));
    }
    Ok(Pose { r, p })
}

/// Rough number of data rows of a file of `size` bytes, from the line
/// lengths in the reader's first buffer (used only to reserve memory once).
fn estimate_rows<R: std::io::BufRead>(reader: &mut R, size: Option<u64>) -> usize {
    let Some(size) = size else { return 0 };
    let Ok(head) = reader.fill_buf() else {
        return 0;
    };
    let lines = head.iter().filter(|&&b| b == b'\n').count();
    if lines < 2 || head.is_empty() {
        return 0;
    }
    let per_line = head.len() as f64 / lines as f64;
    ((size as f64 / per_line) * 1.02) as usize + 16
}

fn open(path: &Path) -> Result<std::io::BufReader<std::fs::File>, FileError> {
    let file = std::fs::File::open(path).map_err(|source| FileError::Read {
        path: path.display().to_string(),
        source,
    })?;
    Ok(std::io::BufReader::with_capacity(1 << 16, file))
}

/// A pose file: platform poses (frame `c` in `o`).
#[derive(Clone, Debug)]
pub struct PoseFile {
    /// The poses.
    pub poses: Vec<Pose>,
    /// File line of each pose.
    pub lines: Vec<usize>,
    /// Warnings (unknown columns).
    pub warnings: Vec<String>,
}

/// Read a pose file (`x,y,z` and one rotation representation).
pub fn read_poses(path: &Path) -> Result<PoseFile, FileError> {
    read_poses_with(path, &ReadOptions::default())
}

/// Read a pose file with options.
pub fn read_poses_with(path: &Path, opts: &ReadOptions) -> Result<PoseFile, FileError> {
    parse_poses(open(path)?, &path.display().to_string(), opts)
}

/// Parse a pose file from a reader; `label` names it in errors.
pub fn parse_poses<R: std::io::BufRead>(
    reader: R,
    label: &str,
    opts: &ReadOptions,
) -> Result<PoseFile, FileError> {
    let mut poses = Vec::new();
    let mut lines = Vec::new();
    let h = stream(reader, label, opts, |h, line, v| {
        if !h.has_pose() {
            return Err(FileError::Content {
                path: label.to_string(),
                message: format!(
                    "a pose file needs the columns x,y,z and a rotation; it lacks {}",
                    h.missing_pose().join(", ")
                ),
            });
        }
        poses.push(row_pose(h, v, label, line)?);
        lines.push(line);
        Ok(())
    })?;
    Ok(PoseFile {
        poses,
        lines,
        warnings: h.warnings,
    })
}

/// A measurement file: per-configuration sensor readings (internal units)
/// and the external device's readings, each group present or not.
#[derive(Clone, Debug)]
pub struct Dataset {
    /// File the data came from.
    pub path: String,
    /// File line of each configuration.
    pub lines: Vec<usize>,
    /// `L1..L6` per configuration, if any of the six columns is present
    /// (an absent column holds NaN; see [`Dataset::columns`]).
    pub legs: Option<Vec<[f64; 6]>>,
    /// `phi_i1, phi_i2` per leg and configuration (rad), if any encoder
    /// column is present (absent ones hold NaN).
    pub encoders: Option<Vec<[[f64; 2]; 6]>>,
    /// Device pose reading (`b0` relative to `a0`) per configuration.
    pub device: Option<Vec<Pose>>,
    /// Device target-point readings (mm, in frame `a0`): `point_count`
    /// consecutive points per configuration.
    pub points: Option<Vec<nalgebra::Vector3<f64>>>,
    /// Number of target points per configuration in `points`.
    pub point_count: usize,
    /// Experiment number of each configuration (`experiment` column).
    pub experiment: Option<Vec<i64>>,
    /// The recognised measurement columns present in the file.
    pub columns: Vec<String>,
    /// Warnings (unknown columns).
    pub warnings: Vec<String>,
    /// Line of the header.
    pub header_line: usize,
    /// The header's field names in file order.
    pub fields: Vec<String>,
}

/// A command needs columns the measurement file does not have.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {purpose} needs the columns {}; the file lacks {}", needed.join(","), lacking.join(","))]
pub struct MissingColumns {
    /// File path.
    pub path: String,
    /// What needs them (e.g. `method m3`).
    pub purpose: String,
    /// All columns needed.
    pub needed: Vec<String>,
    /// Those that are absent.
    pub lacking: Vec<String>,
}

impl Dataset {
    /// Number of configurations.
    pub fn len(&self) -> usize {
        self.lines.len()
    }

    /// Whether there are no configurations.
    pub fn is_empty(&self) -> bool {
        self.lines.is_empty()
    }

    /// Check that every column of `groups` is present; the error names
    /// exactly the absent ones.
    pub fn require(&self, groups: &[Group], purpose: &str) -> Result<(), MissingColumns> {
        let needed: Vec<String> = groups.iter().flat_map(|g| g.columns()).collect();
        self.require_columns(&needed, purpose)
    }

    /// Check that every named column is present (`rz, ry, rx` stand for any
    /// rotation representation of the device).
    pub fn require_columns(&self, needed: &[String], purpose: &str) -> Result<(), MissingColumns> {
        let lacking: Vec<String> = needed
            .iter()
            .filter(|c| !self.columns.contains(c))
            .cloned()
            .collect();
        if lacking.is_empty() {
            Ok(())
        } else {
            Err(MissingColumns {
                path: self.path.clone(),
                purpose: purpose.to_string(),
                needed: needed.to_vec(),
                lacking,
            })
        }
    }

    /// Whether a column is present.
    pub fn has(&self, column: &str) -> bool {
        self.columns.iter().any(|c| c == column)
    }

    /// 1-based field number of a column in the header, if present.
    pub fn field(&self, column: &str) -> Option<usize> {
        self.fields.iter().position(|f| f == column).map(|k| k + 1)
    }

    /// Readings of configuration `k` (requires legs and encoders).
    pub fn readings(&self, k: usize) -> Option<Readings> {
        Some(Readings {
            legs: self.legs.as_ref()?[k],
            phi: self.encoders.as_ref()?[k],
        })
    }

    /// The target-point readings of configuration `k`.
    pub fn points_at(&self, k: usize) -> &[nalgebra::Vector3<f64>] {
        match &self.points {
            Some(p) => &p[k * self.point_count..(k + 1) * self.point_count],
            None => &[],
        }
    }

    /// Replace the raw leg and encoder readings by the values of the
    /// robot's sensor maps (no-op without maps).
    pub fn apply_sensor_maps(&mut self, maps: &[SensorMaps; 6]) {
        use crate::sensors::poly;
        if maps
            .iter()
            .all(|m| m.leg.is_empty() && m.phi1.is_empty() && m.phi2.is_empty())
        {
            return;
        }
        if let Some(legs) = &mut self.legs {
            for row in legs.iter_mut() {
                for (i, l) in row.iter_mut().enumerate() {
                    *l = poly(&maps[i].leg, *l);
                }
            }
        }
        if let Some(enc) = &mut self.encoders {
            for row in enc.iter_mut() {
                for (i, p) in row.iter_mut().enumerate() {
                    p[0] = poly(&maps[i].phi1, p[0].to_degrees()).to_radians();
                    p[1] = poly(&maps[i].phi2, p[1].to_degrees()).to_radians();
                }
            }
        }
    }
}

/// Read a measurement file (any subset of `L1..L6`, `phi1.1..phi6.2`, the
/// device pose `x,y,z` with one rotation representation, target points
/// `p1.x..`, and `experiment`).
pub fn read_dataset(path: &Path) -> Result<Dataset, FileError> {
    read_dataset_with(path, &ReadOptions::default())
}

/// Read a measurement file with options.
pub fn read_dataset_with(path: &Path, opts: &ReadOptions) -> Result<Dataset, FileError> {
    let size = std::fs::metadata(path).ok().map(|m| m.len());
    parse_dataset_sized(open(path)?, &path.display().to_string(), opts, size)
}

/// Parse a measurement file from a reader; `label` names it in errors.
/// Rows are converted to typed per-configuration values as they are read,
/// so the file's content is held once.
pub fn parse_dataset<R: std::io::BufRead>(
    reader: R,
    label: &str,
    opts: &ReadOptions,
) -> Result<Dataset, FileError> {
    parse_dataset_sized(reader, label, opts, None)
}

/// Typed per-configuration vectors filled while reading.
#[derive(Default)]
struct Columns {
    legs: Vec<[f64; 6]>,
    encoders: Vec<[[f64; 2]; 6]>,
    device: Vec<Pose>,
    points: Vec<nalgebra::Vector3<f64>>,
    experiment: Vec<i64>,
    lines: Vec<usize>,
}

impl Columns {
    fn reserve(&mut self, h: &Header, est: usize) {
        if h.any(S_LEGS..S_LEGS + 6) {
            self.legs.reserve_exact(est);
        }
        if h.any(S_PHI..S_PHI + 12) {
            self.encoders.reserve_exact(est);
        }
        if h.has_pose() {
            self.device.reserve_exact(est);
        }
        self.points.reserve_exact(est * h.points);
        if h.present[S_EXPERIMENT] {
            self.experiment.reserve_exact(est);
        }
    }

    fn push(
        &mut self,
        h: &Header,
        line: usize,
        v: &[f64; N_SLOTS],
        label: &str,
    ) -> Result<(), FileError> {
        if h.any(S_LEGS..S_LEGS + 6) {
            self.legs.push(std::array::from_fn(|i| v[S_LEGS + i]));
        }
        if h.any(S_PHI..S_PHI + 12) {
            self.encoders.push(std::array::from_fn(|i| {
                [
                    v[S_PHI + 2 * i].to_radians(),
                    v[S_PHI + 2 * i + 1].to_radians(),
                ]
            }));
        }
        if h.has_pose() {
            self.device.push(row_pose(h, v, label, line)?);
        }
        let f = h.unit.to_mm();
        for k in 0..h.points {
            let o = S_POINTS + 3 * k;
            self.points
                .push(nalgebra::Vector3::new(v[o], v[o + 1], v[o + 2]) * f);
        }
        if h.present[S_EXPERIMENT] {
            let e = v[S_EXPERIMENT];
            if e.fract() != 0.0 || e.abs() > 1e15 {
                let col = h
                    .fields
                    .iter()
                    .position(|c| c == EXPERIMENT_COLUMN)
                    .map(|c| c + 1);
                return Err(at(
                    label,
                    line,
                    col,
                    format!("column 'experiment': expected a whole number, found {e}"),
                ));
            }
            self.experiment.push(e as i64);
        }
        self.lines.push(line);
        Ok(())
    }
}

fn parse_dataset_sized<R: std::io::BufRead>(
    mut reader: R,
    label: &str,
    opts: &ReadOptions,
    size: Option<u64>,
) -> Result<Dataset, FileError> {
    // Reserve once from the file size, so a large file is not held in
    // vectors grown by doubling.
    let est = estimate_rows(&mut reader, size);
    let mut cols = Columns::default();
    cols.lines.reserve_exact(est);
    let mut reserved = est == 0;
    let h = stream(reader, label, opts, |h, line, v| {
        if !reserved {
            reserved = true;
            cols.reserve(h, est);
        }
        cols.push(h, line, v, label)
    })?;
    let names = slot_names();
    let mut columns: Vec<String> = (0..S_POS)
        .filter(|&i| h.present[i])
        .map(|i| names[i].clone())
        .collect();
    for i in S_POS..S_POS + 3 {
        if h.present[i] {
            columns.push(names[i].clone());
        }
    }
    if h.rotation.is_some() {
        // Any rotation representation provides the canonical device columns.
        columns.extend(["rz", "ry", "rx"].iter().map(|s| s.to_string()));
    }
    columns.extend(point_columns(h.points));
    if h.present[S_EXPERIMENT] {
        columns.push(EXPERIMENT_COLUMN.to_string());
    }
    Ok(Dataset {
        path: label.to_string(),
        legs: h.any(S_LEGS..S_LEGS + 6).then_some(cols.legs),
        encoders: h.any(S_PHI..S_PHI + 12).then_some(cols.encoders),
        device: h.has_pose().then_some(cols.device),
        points: (h.points > 0).then_some(cols.points),
        point_count: h.points,
        experiment: h.present[S_EXPERIMENT].then_some(cols.experiment),
        lines: cols.lines,
        columns,
        warnings: h.warnings,
        header_line: h.line,
        fields: h.fields,
    })
}

/// Format a CSV: header then rows, numbers written so they read back exactly.
pub fn write_csv(header: &[String], rows: impl IntoIterator<Item = Vec<f64>>) -> String {
    let mut s = header.join(",");
    s.push('\n');
    for row in rows {
        let cells: Vec<String> = row
            .iter()
            .map(|x| format!("{}", if *x == 0.0 { 0.0 } else { *x }))
            .collect();
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    s
}

/// Pose-file text for a list of poses.
pub fn poses_to_csv(poses: &[Pose]) -> String {
    let header: Vec<String> = POSE_COLUMNS.iter().map(|s| s.to_string()).collect();
    write_csv(&header, poses.iter().map(|p| p.to_file_row().to_vec()))
}

/// Header of a full measurement file: `L1..L6`, `phi1.1..phi6.2`,
/// `x,y,z,rz,ry,rx`.
pub fn measurement_header() -> Vec<String> {
    let mut header = leg_columns();
    header.extend(encoder_columns());
    header.extend(POSE_COLUMNS.iter().map(|s| s.to_string()));
    header
}

/// The row of a full measurement file for readings and a device reading.
pub fn measurement_row(r: &Readings, device: &Pose) -> Vec<f64> {
    let mut row = readings_row(r);
    row.extend(device.to_file_row());
    row
}

/// The row of measurement columns for readings (file units: deg for phi).
pub fn readings_row(r: &Readings) -> Vec<f64> {
    let mut v: Vec<f64> = r.legs.to_vec();
    for p in &r.phi {
        v.push(p[0].to_degrees());
        v.push(p[1].to_degrees());
    }
    v
}
