//! `hexcal join`: a controller's leg log and a tracker's long table of
//! reflector sightings joined into one measurement file (documented in
//! `docs/formats.md`).

use super::table::{
    encoder_columns, leg_columns, point_columns, read_dataset_with, read_sightings, CsvText,
    Dataset, ReadOptions, Sighting, Sightings,
};
use super::FileError;
use std::collections::HashMap;
use std::path::Path;

/// How to join.
#[derive(Clone, Debug, Default)]
pub struct JoinOptions {
    /// Options of the sightings file (`--units`, `--decimal`).
    pub points: ReadOptions,
    /// Options of the leg log (`--decimal`).
    pub legs: ReadOptions,
    /// Keep configurations without some reflectors (empty cells).
    pub allow_missing: bool,
    /// The number of target points (the robot's); `None`: the highest
    /// `pK` sighted.
    pub points_expected: Option<usize>,
}

/// Why two files cannot be joined.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum JoinError {
    /// A file cannot be read or parsed.
    #[error(transparent)]
    File(#[from] FileError),
    /// The leg log has no `config` column.
    #[error("{path}: the leg log needs a 'config' column (the configuration each row is, as the sightings name it) and L1..L6")]
    NoConfigColumn {
        /// Leg log.
        path: String,
    },
    /// The leg log lacks leg columns.
    #[error("{path}: the leg log needs the columns L1..L6; it lacks {lacking}")]
    NoLegColumns {
        /// Leg log.
        path: String,
        /// The absent ones.
        lacking: String,
    },
    /// One configuration on two rows of the leg log.
    #[error("{path}:{line}: config {config} repeats line {first} (a configuration is one row of the leg log; repeated visits of a pose share a pose_id instead)")]
    DuplicateConfig {
        /// Leg log.
        path: String,
        /// The second row.
        line: usize,
        /// The first.
        first: usize,
        /// The configuration.
        config: i64,
    },
    /// One reflector sighted twice in one configuration.
    #[error("{path}:{line}: config {config}, point {point} repeats line {first}")]
    DuplicateSighting {
        /// Sightings file.
        path: String,
        /// The second row.
        line: usize,
        /// The first.
        first: usize,
        /// The configuration.
        config: i64,
        /// The point.
        point: String,
    },
    /// A point name that is not `p1..pN`.
    #[error("{path}:{line}: point '{point}': expected {expected}")]
    UnknownPoint {
        /// Sightings file.
        path: String,
        /// Line.
        line: usize,
        /// The name.
        point: String,
        /// The names accepted.
        expected: String,
    },
    /// A sighting of a configuration the leg log does not have.
    #[error("{path}:{line}: config {config} (point {point}) has no row in the leg log {legs}")]
    NoLegRow {
        /// Sightings file.
        path: String,
        /// Line.
        line: usize,
        /// The configuration.
        config: i64,
        /// The point.
        point: String,
        /// Leg log.
        legs: String,
    },
    /// A configuration without some reflector.
    #[error("{path}:{line}: config {config}{pose} has no sighting of {points} in {sightings} (give --allow-missing to keep it with empty cells)")]
    MissingSighting {
        /// Leg log.
        path: String,
        /// Its row.
        line: usize,
        /// The configuration.
        config: i64,
        /// ` (pose_id N)` when the log has one.
        pose: String,
        /// The points not seen.
        points: String,
        /// Sightings file.
        sightings: String,
    },
}

/// A joined measurement file.
#[derive(Clone, Debug)]
pub struct Joined {
    /// Its text (CSV, mm, encoders in degrees).
    pub text: String,
    /// Configurations (rows).
    pub configs: usize,
    /// Target points per configuration.
    pub points: usize,
    /// Sightings missing (empty cells), by configuration and point.
    pub missing: Vec<(i64, String)>,
    /// Warnings of the readers.
    pub warnings: Vec<String>,
}

/// Join a leg log and a sightings file.
pub fn join(legs: &Path, points: &Path, opts: &JoinOptions) -> Result<Joined, JoinError> {
    let log = read_dataset_with(legs, &opts.legs)?;
    let seen = read_sightings(points, &opts.points)?;
    join_read(&log, &seen, opts)
}

/// Join files already read.
pub fn join_read(log: &Dataset, seen: &Sightings, opts: &JoinOptions) -> Result<Joined, JoinError> {
    let configs = config_rows(log)?;
    let n = opts.points_expected.unwrap_or_else(|| {
        seen.rows
            .iter()
            .filter_map(|s| point_index(&s.point))
            .max()
            .unwrap_or(0)
    });
    let cells = sighting_cells(log, seen, &configs, n)?;
    let missing = missing(log, seen, &cells, n, opts.allow_missing)?;
    let mut warnings = log.warnings.clone();
    warnings.extend(seen.warnings.iter().cloned());
    Ok(Joined {
        text: joined_text(log, &cells, n),
        configs: log.len(),
        points: n,
        missing,
        warnings,
    })
}

/// The leg log's row of every configuration (checked unique).
fn config_rows(log: &Dataset) -> Result<HashMap<i64, usize>, JoinError> {
    let Some(ids) = &log.config else {
        return Err(JoinError::NoConfigColumn {
            path: log.path.clone(),
        });
    };
    let lacking: Vec<String> = leg_columns().into_iter().filter(|c| !log.has(c)).collect();
    if !lacking.is_empty() {
        return Err(JoinError::NoLegColumns {
            path: log.path.clone(),
            lacking: lacking.join(","),
        });
    }
    let mut rows = HashMap::with_capacity(ids.len());
    for (k, &id) in ids.iter().enumerate() {
        if let Some(first) = rows.insert(id, k) {
            return Err(JoinError::DuplicateConfig {
                path: log.path.clone(),
                line: log.lines[k],
                first: log.lines[first],
                config: id,
            });
        }
    }
    Ok(rows)
}

/// `K` of a point named `pK` (K >= 1).
fn point_index(name: &str) -> Option<usize> {
    let k: usize = name.strip_prefix('p')?.parse().ok()?;
    (k >= 1 && !name[1..].starts_with(['0', '+'])).then_some(k)
}

/// The sighting (or none) of each configuration row and point, each
/// sighting checked to name a known configuration and point once.
fn sighting_cells<'a>(
    log: &Dataset,
    seen: &'a Sightings,
    configs: &HashMap<i64, usize>,
    n: usize,
) -> Result<Vec<Option<&'a Sighting>>, JoinError> {
    let mut cells: Vec<Option<&Sighting>> = vec![None; log.len() * n];
    for s in &seen.rows {
        let k = match point_index(&s.point) {
            Some(k) if k <= n => k - 1,
            _ => {
                return Err(JoinError::UnknownPoint {
                    path: seen.path.clone(),
                    line: s.line,
                    point: s.point.clone(),
                    expected: format!("p1..p{n} (the robot's {n} target points)"),
                })
            }
        };
        let Some(&row) = configs.get(&s.config) else {
            return Err(JoinError::NoLegRow {
                path: seen.path.clone(),
                line: s.line,
                config: s.config,
                point: s.point.clone(),
                legs: log.path.clone(),
            });
        };
        let cell = &mut cells[row * n + k];
        if let Some(first) = cell {
            return Err(JoinError::DuplicateSighting {
                path: seen.path.clone(),
                line: s.line,
                first: first.line,
                config: s.config,
                point: s.point.clone(),
            });
        }
        *cell = Some(s);
    }
    Ok(cells)
}

/// The sightings missing, an error unless allowed.
fn missing(
    log: &Dataset,
    seen: &Sightings,
    cells: &[Option<&Sighting>],
    n: usize,
    allow: bool,
) -> Result<Vec<(i64, String)>, JoinError> {
    let ids = log.config.as_deref().unwrap_or(&[]);
    let mut out = Vec::new();
    for (row, &id) in ids.iter().enumerate() {
        let absent: Vec<String> = (0..n)
            .filter(|&j| cells[row * n + j].is_none())
            .map(|j| format!("p{}", j + 1))
            .collect();
        if absent.is_empty() {
            continue;
        }
        if !allow {
            let pose = log
                .pose_id
                .as_ref()
                .map_or(String::new(), |p| format!(" (pose_id {})", p[row]));
            return Err(JoinError::MissingSighting {
                path: log.path.clone(),
                line: log.lines[row],
                config: id,
                pose,
                points: absent.join(", "),
                sightings: seen.path.clone(),
            });
        }
        out.extend(absent.into_iter().map(|p| (id, p)));
    }
    Ok(out)
}

/// The joined file's text: `config`, `L1..L6`, encoders (deg) if the log
/// has them, `p1.x..pN.z` (mm), then `pose_id` and `experiment` if any.
fn joined_text(log: &Dataset, cells: &[Option<&Sighting>], n: usize) -> String {
    let mut header = vec!["config".to_string()];
    header.extend(leg_columns());
    let encoders: Vec<usize> = encoder_columns()
        .iter()
        .enumerate()
        .filter(|(_, c)| log.has(c))
        .map(|(j, _)| j)
        .collect();
    header.extend(encoders.iter().map(|&j| encoder_columns()[j].clone()));
    header.extend(point_columns(n));
    let extra: Vec<(&str, &Vec<i64>)> =
        [("pose_id", &log.pose_id), ("experiment", &log.experiment)]
            .into_iter()
            .filter_map(|(name, c)| c.as_ref().map(|c| (name, c)))
            .collect();
    header.extend(extra.iter().map(|e| e.0.to_string()));
    let mut t = CsvText::new(None);
    t.comment(&format!(
        "joined by hexcal join from {} (legs) and the reflector sightings (points)\nunits: mm\nangles: deg",
        log.path
    ));
    t.header(&header);
    let ids = log.config.as_deref().unwrap_or(&[]);
    let mut row = Vec::with_capacity(header.len());
    for k in 0..log.len() {
        row.clear();
        row.push(ids[k] as f64);
        row.extend(log.legs.as_ref().map_or([f64::NAN; 6], |l| l[k]));
        if let Some(e) = &log.encoders {
            let flat: Vec<f64> = e[k].iter().flatten().copied().collect();
            row.extend(encoders.iter().map(|&j| flat[j].to_degrees()));
        }
        for cell in &cells[k * n..(k + 1) * n] {
            match cell {
                Some(s) => row.extend(s.p.iter().map(|&x| nanometres(x))),
                None => row.extend([f64::NAN; 3]),
            }
        }
        row.extend(extra.iter().map(|e| e.1[k] as f64));
        t.row_with_gaps(&row);
    }
    t.finish()
}

/// A length in mm rounded to 1e-9 mm: a unit conversion's last-bit
/// residue (1.8047535 m is 1804.7534999999998 mm) is not written.
fn nanometres(x: f64) -> f64 {
    if x.abs() < 1e6 {
        (x * 1e9).round() / 1e9
    } else {
        x
    }
}
