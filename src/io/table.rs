//! Pose files and measurement files (CSV with a header; documented in
//! `docs/formats.md`). Lines starting with `#` are comments. Columns may come
//! in any order; unknown columns are named in warnings.

use super::FileError;
use crate::kinematics::Readings;
use crate::robot::Pose;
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

/// The numeric cells of a CSV file, by column name, with the file line of
/// every row.
struct Table {
    path: String,
    columns: HashMap<String, Vec<f64>>,
    lines: Vec<usize>,
    warnings: Vec<String>,
}

fn read_table(path: &Path, known: &[String]) -> Result<Table, FileError> {
    let label = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| FileError::Read {
        path: label.clone(),
        source,
    })?;
    read_table_from(std::io::BufReader::new(file), &label, known)
}

fn read_table_from<R: std::io::Read>(
    reader: R,
    label: &str,
    known: &[String],
) -> Result<Table, FileError> {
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
            _ => FileError::At {
                path: label.to_string(),
                line,
                column: None,
                message: format!("malformed CSV: {e}"),
            },
        }
    };
    let header = rdr.headers().map_err(csv_err)?.clone();
    let header_line = header.position().map_or(1, |p| p.line() as usize);
    if header.is_empty() || (header.len() == 1 && header[0].is_empty()) {
        return Err(FileError::Content {
            path: label.to_string(),
            message: format!(
                "empty file: expected a header line naming columns such as {}",
                known.iter().take(6).cloned().collect::<Vec<_>>().join(",")
            ),
        });
    }
    let mut index: Vec<Option<String>> = Vec::with_capacity(header.len());
    let mut seen: HashMap<&str, usize> = HashMap::new();
    let mut warnings = Vec::new();
    let extra = joint_columns();
    for (k, name) in header.iter().enumerate() {
        if let Some(first) = seen.insert(name, k) {
            return Err(FileError::At {
                path: label.to_string(),
                line: header_line,
                column: Some(k + 1),
                message: format!(
                    "column '{name}' appears twice (fields {} and {})",
                    first + 1,
                    k + 1
                ),
            });
        }
        if known.iter().any(|c| c == name) {
            index.push(Some(name.to_string()));
        } else {
            if !extra.iter().any(|c| c == name) {
                warnings.push(format!(
                    "{label}: unknown column '{name}' (field {}) is ignored",
                    k + 1
                ));
            }
            index.push(None);
        }
    }
    let mut columns: HashMap<String, Vec<f64>> = index
        .iter()
        .flatten()
        .map(|n| (n.clone(), Vec::new()))
        .collect();
    let mut lines = Vec::new();
    let mut record = csv::StringRecord::new();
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
            return Err(FileError::At {
                path: label.to_string(),
                line,
                column: None,
                message: format!(
                    "expected {} fields as in the header, found {}",
                    header.len(),
                    record.len()
                ),
            });
        }
        for (k, cell) in record.iter().enumerate() {
            let Some(name) = &index[k] else { continue };
            let value: f64 = cell.parse().map_err(|_| FileError::At {
                path: label.to_string(),
                line,
                column: Some(k + 1),
                message: format!("column '{name}': expected a number, found '{cell}'"),
            })?;
            if !value.is_finite() {
                return Err(FileError::At {
                    path: label.to_string(),
                    line,
                    column: Some(k + 1),
                    message: format!("column '{name}': expected a finite number, found '{cell}'"),
                });
            }
            columns
                .get_mut(name)
                .expect("column registered")
                .push(value);
        }
        lines.push(line);
    }
    if lines.is_empty() {
        return Err(FileError::Content {
            path: label.to_string(),
            message: "no data rows after the header".to_string(),
        });
    }
    Ok(Table {
        path: label.to_string(),
        columns,
        lines,
        warnings,
    })
}

impl Table {
    fn missing(&self, names: &[String]) -> Vec<String> {
        names
            .iter()
            .filter(|n| !self.columns.contains_key(n.as_str()))
            .cloned()
            .collect()
    }

    fn column(&self, name: &str) -> &[f64] {
        &self.columns[name]
    }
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

/// Read a pose file (`x,y,z,rz,ry,rx`).
pub fn read_poses(path: &Path) -> Result<PoseFile, FileError> {
    let known: Vec<String> = POSE_COLUMNS.iter().map(|s| s.to_string()).collect();
    let t = read_table(path, &known)?;
    let missing = t.missing(&known);
    if !missing.is_empty() {
        return Err(FileError::Content {
            path: t.path.clone(),
            message: format!(
                "a pose file needs the columns x,y,z,rz,ry,rx; it lacks {}",
                missing.join(",")
            ),
        });
    }
    let poses = (0..t.lines.len())
        .map(|k| {
            let row: [f64; 6] = std::array::from_fn(|c| t.column(POSE_COLUMNS[c])[k]);
            Pose::from_file_row(&row)
        })
        .collect();
    Ok(PoseFile {
        poses,
        lines: t.lines,
        warnings: t.warnings,
    })
}

/// A measurement file: per-pose sensor readings (internal units) and the
/// external device's reading, each group present or not.
#[derive(Clone, Debug)]
pub struct Dataset {
    /// File the data came from.
    pub path: String,
    /// File line of each pose.
    pub lines: Vec<usize>,
    /// `L1..L6` per pose, if all six columns are present.
    pub legs: Option<Vec<[f64; 6]>>,
    /// `phi_i1, phi_i2` per leg and pose (rad), if all twelve are present.
    pub encoders: Option<Vec<[[f64; 2]; 6]>>,
    /// Device reading (`b0` relative to `a0`) per pose, if present.
    pub device: Option<Vec<Pose>>,
    /// The recognised measurement columns present in the file.
    pub columns: Vec<String>,
    /// Warnings (unknown columns).
    pub warnings: Vec<String>,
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
    /// Number of poses.
    pub fn len(&self) -> usize {
        self.lines.len()
    }

    /// Whether there are no poses.
    pub fn is_empty(&self) -> bool {
        self.lines.is_empty()
    }

    /// Check that every column of `groups` is present; the error names
    /// exactly the absent ones.
    pub fn require(&self, groups: &[Group], purpose: &str) -> Result<(), MissingColumns> {
        let mut needed = Vec::new();
        let mut lacking = Vec::new();
        for g in groups {
            for c in g.columns() {
                if !self.columns.contains(&c) {
                    lacking.push(c.clone());
                }
                needed.push(c);
            }
        }
        if lacking.is_empty() {
            Ok(())
        } else {
            Err(MissingColumns {
                path: self.path.clone(),
                purpose: purpose.to_string(),
                needed,
                lacking,
            })
        }
    }

    /// Readings of pose `k` (requires legs and encoders).
    pub fn readings(&self, k: usize) -> Option<Readings> {
        Some(Readings {
            legs: self.legs.as_ref()?[k],
            phi: self.encoders.as_ref()?[k],
        })
    }
}

/// Read a measurement file (any subset of `L1..L6`, `phi1.1..phi6.2`,
/// `x,y,z,rz,ry,rx`).
pub fn read_dataset(path: &Path) -> Result<Dataset, FileError> {
    let mut known = leg_columns();
    known.extend(encoder_columns());
    known.extend(POSE_COLUMNS.iter().map(|s| s.to_string()));
    let t = read_table(path, &known)?;
    let n = t.lines.len();
    let group_present = |names: &[String]| t.missing(names).is_empty();
    let mut columns: Vec<String> = known
        .iter()
        .filter(|c| t.columns.contains_key(c.as_str()))
        .cloned()
        .collect();
    columns.shrink_to_fit();
    let legs = group_present(&leg_columns()).then(|| {
        let cols: Vec<&[f64]> = leg_columns().iter().map(|c| t.column(c)).collect();
        (0..n)
            .map(|k| std::array::from_fn(|i| cols[i][k]))
            .collect()
    });
    let encoders = group_present(&encoder_columns()).then(|| {
        let cols: Vec<&[f64]> = encoder_columns().iter().map(|c| t.column(c)).collect();
        (0..n)
            .map(|k| {
                std::array::from_fn(|i| {
                    [cols[2 * i][k].to_radians(), cols[2 * i + 1][k].to_radians()]
                })
            })
            .collect()
    });
    let pose_names: Vec<String> = POSE_COLUMNS.iter().map(|s| s.to_string()).collect();
    let device = group_present(&pose_names).then(|| {
        (0..n)
            .map(|k| {
                let row: [f64; 6] = std::array::from_fn(|c| t.column(POSE_COLUMNS[c])[k]);
                Pose::from_file_row(&row)
            })
            .collect()
    });
    Ok(Dataset {
        path: t.path,
        lines: t.lines,
        legs,
        encoders,
        device,
        columns,
        warnings: t.warnings,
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

/// The row of measurement columns for readings (file units: deg for phi).
pub fn readings_row(r: &Readings) -> Vec<f64> {
    let mut v: Vec<f64> = r.legs.to_vec();
    for p in &r.phi {
        v.push(p[0].to_degrees());
        v.push(p[1].to_degrees());
    }
    v
}
