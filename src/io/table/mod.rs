//! Pose files and measurement files (delimited text with a header;
//! documented in `docs/formats.md`): plain CSV with `,`, tab or `;`,
//! and OptiTrack / Vicon exports. Lines starting with `#` are comments,
//! and `# units: m`, `# angles: rad`, `# euler: xyz-fixed` in leading
//! comments state the file's conventions. Columns may come in any order;
//! unknown columns are named in warnings.

mod columns;
mod convention;
mod header;
mod layout;
mod lines;
mod long;
mod mocap;
mod reader;
mod writer;

pub use columns::{
    encoder_columns, joint_columns, leg_columns, measurement_header, measurement_row,
    method_columns, method_row, point_columns, readings_row, required_columns, Group,
    ASSEMBLY_MODE_COLUMN, CONFIG_COLUMN, EXPERIMENT_COLUMN, POSE_COLUMNS, POSE_ID_COLUMN,
};
pub use convention::{
    rotation_from, AngleUnit, Conventions, DecimalMark, EulerConvention, LengthUnit, PoseFormat,
    RotationColumns, RotationFormat, POSE_ROUNDING, QUATERNION_TOLERANCE,
};
pub use long::{parse_sightings, read_sightings, Sighting, Sightings, SIGHTING_COLUMNS};
pub use writer::{pose_columns, poses_text, poses_to_csv, write_csv, CsvText};

use super::FileError;
use crate::kinematics::Readings;
use crate::robot::{Pose, SensorMaps};
use columns::{S_CONFIG, S_EXPERIMENT, S_LEGS, S_PHI, S_POS, S_POSE_ID};
use layout::Layout;
use reader::{stream, Row};
use std::path::Path;

/// How to read a pose or measurement file.
#[derive(Clone, Debug, Default)]
pub struct ReadOptions {
    /// Unit of positions (`--units`); when `None`, the file's statement
    /// decides (`# units: m`, an export's own unit), else millimetres.
    pub units: Option<LengthUnit>,
    /// Unit of every angle column (`--angles`); `None`: the file's
    /// statement, else the defaults (degrees, rotation vectors in radians).
    pub angles: Option<AngleUnit>,
    /// Euler convention (`--euler`); `None`: the file's statement or
    /// columns, else `zyx`.
    pub euler: Option<EulerConvention>,
    /// The rigid body (OptiTrack) or segment (Vicon) that is the device's
    /// target, when an export has several.
    pub body: Option<String>,
    /// The options describe the command's outputs: a file that states its
    /// own conventions is read by them (otherwise a disagreement between
    /// an option and the file is an error).
    pub file_wins: bool,
    /// Decimal mark (`--decimal`); `None`: a comma in `;`-delimited files,
    /// else a point.
    pub decimal: Option<DecimalMark>,
}

impl ReadOptions {
    /// Options with only a length unit.
    pub fn units(units: LengthUnit) -> ReadOptions {
        ReadOptions {
            units: Some(units),
            ..ReadOptions::default()
        }
    }
}

/// An error at a place of a file.
pub(super) fn at(label: &str, line: usize, column: Option<usize>, message: String) -> FileError {
    FileError::At {
        path: label.to_string(),
        line,
        column,
        message,
    }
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
    /// The conventions the file was read with.
    pub conventions: Conventions,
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
    let (layout, conventions) = stream(reader, label, opts, |row| {
        if !row.layout.has_pose() {
            return Err(FileError::Content {
                path: label.to_string(),
                message: format!(
                    "a pose file needs the columns x,y,z and a rotation; it lacks {}",
                    row.layout.missing_pose().join(", ")
                ),
            });
        }
        poses.push(row.pose(label)?);
        lines.push(row.line);
        Ok(())
    })?;
    Ok(PoseFile {
        poses,
        lines,
        warnings: layout.warnings,
        conventions,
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
    /// Commanded-pose number of each configuration (`pose_id` column).
    pub pose_id: Option<Vec<i64>>,
    /// Configuration number of each row (`config` column of a joined
    /// file).
    pub config: Option<Vec<i64>>,
    /// The recognised measurement columns present in the file.
    pub columns: Vec<String>,
    /// Warnings (unknown columns).
    pub warnings: Vec<String>,
    /// Line of the header.
    pub header_line: usize,
    /// The header's field names in file order.
    pub fields: Vec<String>,
    /// The conventions the file was read with.
    pub conventions: Conventions,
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

    /// Every reading of configuration `k`, bit for bit, into `out`
    /// (cleared first): legs, encoders, device pose, target points, in that
    /// order. Two rows with the same bits are the same measurement.
    pub fn row_bits(&self, k: usize, out: &mut Vec<u64>) {
        out.clear();
        if let Some(l) = &self.legs {
            out.extend(l[k].iter().map(|x| x.to_bits()));
        }
        if let Some(e) = &self.encoders {
            out.extend(e[k].iter().flatten().map(|x| x.to_bits()));
        }
        if let Some(d) = &self.device {
            out.extend(d[k].to_file_row().iter().map(|x| x.to_bits()));
        }
        if let Some(p) = &self.points {
            let n = self.point_count;
            out.extend(
                p[k * n..(k + 1) * n]
                    .iter()
                    .flat_map(|q| q.iter().map(|x| x.to_bits())),
            );
        }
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
/// `p1.x..`, `experiment` and `pose_id`).
pub fn read_dataset(path: &Path) -> Result<Dataset, FileError> {
    read_dataset_with(path, &ReadOptions::default())
}

/// Files at least this large are parsed in parallel, in blocks of
/// [`BLOCK_BYTES`].
pub const PARALLEL_BYTES: u64 = 4 << 20;

/// Bytes of a large file parsed at a time (memory beyond the typed rows).
pub const BLOCK_BYTES: usize = 8 << 20;

/// Read a measurement file with options.
pub fn read_dataset_with(path: &Path, opts: &ReadOptions) -> Result<Dataset, FileError> {
    let size = std::fs::metadata(path).ok().map(|m| m.len());
    let label = path.display().to_string();
    match size {
        Some(s) if s >= PARALLEL_BYTES => read_blocks(path, &label, opts, s),
        _ => parse_dataset_sized(open(path)?, &label, opts, size),
    }
}

/// A large plain file: the header read as usual, then the rows in blocks
/// cut at line ends, each parsed in parallel chunks. Other layouts are read
/// row by row.
fn read_blocks(
    path: &Path,
    label: &str,
    opts: &ReadOptions,
    size: u64,
) -> Result<Dataset, FileError> {
    use std::io::Read;
    let mut reader = open(path)?;
    let est = estimate_rows(&mut reader, Some(size));
    let mut lines = lines::Lines::new(reader, label);
    let layout = header::read_layout(&mut lines, label, opts)?;
    if layout.source != layout::Source::Plain {
        return parse_dataset_sized(open(path)?, label, opts, Some(size));
    }
    let conventions = layout.conventions(label, opts)?;
    let mut line = lines.number() + 1;
    let mut reader = lines.into_inner();
    let mut cols = Columns::default();
    cols.lines.reserve_exact(est);
    cols.reserve(&layout, est);
    let mut buf: Vec<u8> = Vec::with_capacity(BLOCK_BYTES + (1 << 16));
    let read_err = |source| FileError::Read {
        path: label.to_string(),
        source,
    };
    loop {
        let have = buf.len();
        buf.resize(BLOCK_BYTES.max(have + (1 << 16)), 0);
        let n = reader.read(&mut buf[have..]).map_err(read_err)?;
        buf.truncate(have + n);
        let eof = n == 0;
        let cut = if eof {
            buf.len()
        } else {
            match memchr::memrchr(b'\n', &buf) {
                Some(k) if buf.len() >= BLOCK_BYTES / 2 => k + 1,
                None if buf.len() > BLOCK_BYTES + lines::MAX_LINE_BYTES => {
                    return Err(lines::line_too_long(label, line));
                }
                _ => continue, // a short read, or a line longer than a block
            }
        };
        let parts = column_parts(&buf[..cut], line, &layout, &conventions, label)?;
        line += memchr::memchr_iter(b'\n', &buf[..cut]).count();
        for p in parts {
            cols.append(p);
        }
        buf.drain(..cut);
        if eof {
            break;
        }
    }
    if cols.lines.is_empty() {
        return Err(reader::no_rows(label));
    }
    Ok(dataset(label, layout, conventions, cols))
}

/// The typed columns of the plain rows in `bytes` (first line number
/// `first_line`), parsed in parallel chunks, one part per chunk in order.
fn column_parts(
    bytes: &[u8],
    first_line: usize,
    layout: &layout::Layout,
    conventions: &Conventions,
    label: &str,
) -> Result<Vec<Columns>, FileError> {
    reader::rows_parallel(
        bytes,
        first_line,
        layout,
        conventions,
        label,
        |rows| {
            let mut c = Columns::default();
            c.lines.reserve_exact(rows);
            c.reserve(layout, rows);
            c
        },
        |c, row| c.push(row, label),
    )
}

/// Parse a measurement file held in memory: a plain file's rows in
/// parallel chunks (the same result as [`parse_dataset`]).
pub fn parse_dataset_bytes(
    bytes: &[u8],
    label: &str,
    opts: &ReadOptions,
) -> Result<Dataset, FileError> {
    let mut lines = lines::Lines::new(bytes, label);
    let layout = header::read_layout(&mut lines, label, opts)?;
    if layout.source != layout::Source::Plain {
        return parse_dataset(bytes, label, opts);
    }
    let conventions = layout.conventions(label, opts)?;
    let (offset, first_line) = (lines.consumed(), lines.number() + 1);
    let parts = column_parts(&bytes[offset..], first_line, &layout, &conventions, label)?;
    let mut cols = Columns::default();
    let rows: usize = parts.iter().map(|p| p.lines.len()).sum();
    if rows == 0 {
        return Err(reader::no_rows(label));
    }
    cols.lines.reserve_exact(rows);
    cols.reserve(&layout, rows);
    for p in parts {
        cols.append(p);
    }
    Ok(dataset(label, layout, conventions, cols))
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
    whole: [Vec<i64>; 3],
    lines: Vec<usize>,
}

impl Columns {
    fn reserve(&mut self, h: &Layout, est: usize) {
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
        for (k, &slot) in reader::WHOLE.iter().enumerate() {
            if h.present[slot] {
                self.whole[k].reserve_exact(est);
            }
        }
    }

    fn append(&mut self, other: Columns) {
        self.legs.extend(other.legs);
        self.encoders.extend(other.encoders);
        self.device.extend(other.device);
        self.points.extend(other.points);
        for (a, b) in self.whole.iter_mut().zip(other.whole) {
            a.extend(b);
        }
        self.lines.extend(other.lines);
    }

    fn push(&mut self, row: &Row, label: &str) -> Result<(), FileError> {
        let h = row.layout;
        if h.any(S_LEGS..S_LEGS + 6) {
            self.legs.push(row.legs());
        }
        if h.any(S_PHI..S_PHI + 12) {
            self.encoders.push(row.encoders());
        }
        if h.has_pose() {
            self.device.push(row.pose(label)?);
        }
        for k in 0..h.points {
            self.points.push(row.point(k));
        }
        for (k, &slot) in reader::WHOLE.iter().enumerate() {
            if h.present[slot] {
                self.whole[k].push(row.whole(slot, label)?);
            }
        }
        self.lines.push(row.line);
        Ok(())
    }
}

/// The recognised measurement columns of a layout, by canonical name
/// (any rotation representation provides `rz, ry, rx`).
fn present_columns(h: &Layout) -> Vec<String> {
    let names = columns::slot_names();
    let mut out: Vec<String> = (0..S_POS + 3)
        .filter(|&i| h.present[i])
        .map(|i| names[i].clone())
        .collect();
    if h.rotation.is_some() {
        out.extend(["rz", "ry", "rx"].iter().map(|s| s.to_string()));
    }
    out.extend(point_columns(h.points));
    for slot in [S_EXPERIMENT, S_POSE_ID, S_CONFIG] {
        if h.present[slot] {
            out.push(names[slot].clone());
        }
    }
    out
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
    let (h, conventions) = stream(reader, label, opts, |row| {
        if !reserved {
            reserved = true;
            cols.reserve(row.layout, est);
        }
        cols.push(row, label)
    })?;
    Ok(dataset(label, h, conventions, cols))
}

/// The data set of a layout's columns.
fn dataset(label: &str, h: Layout, conventions: Conventions, cols: Columns) -> Dataset {
    let [experiment, pose_id, config] = cols.whole;
    Dataset {
        path: label.to_string(),
        legs: h.any(S_LEGS..S_LEGS + 6).then_some(cols.legs),
        encoders: h.any(S_PHI..S_PHI + 12).then_some(cols.encoders),
        device: h.has_pose().then_some(cols.device),
        points: (h.points > 0).then_some(cols.points),
        point_count: h.points,
        experiment: h.present[S_EXPERIMENT].then_some(experiment),
        pose_id: h.present[S_POSE_ID].then_some(pose_id),
        config: h.present[S_CONFIG].then_some(config),
        lines: cols.lines,
        columns: present_columns(&h),
        warnings: h.warnings,
        header_line: h.line,
        fields: h.fields,
        conventions,
    }
}
