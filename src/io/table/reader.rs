//! The rows of a pose or measurement file: cells parsed as they stream
//! past (never collected as text), checked, and handed to the caller's
//! typed vectors.

use super::columns::{
    N_SLOTS, S_EULER, S_EXPERIMENT, S_LEGS, S_PHI, S_POINTS, S_POS, S_POSE_ID, S_QUAT, S_ROTVEC,
};
use super::convention::{rotation_from, Conventions, RotationColumns};
use super::header::{read_layout, Layout, Source};
use super::lines::{is_blank_or_comment, split, Lines};
use super::{at, ReadOptions};
use crate::io::FileError;
use crate::robot::Pose;
use std::io::BufRead;

/// A row's cells by slot (NaN where the file has no such column), with
/// the layout and conventions to interpret them.
pub(super) struct Row<'a> {
    pub layout: &'a Layout,
    pub conventions: &'a Conventions,
    pub line: usize,
    pub cells: &'a [f64; N_SLOTS],
}

/// Parse a file row by row, calling `on_row` with each row's recognised
/// cells; returns the layout and the conventions used.
pub(super) fn stream<R: BufRead>(
    reader: R,
    label: &str,
    opts: &ReadOptions,
    mut on_row: impl FnMut(&Row) -> Result<(), FileError>,
) -> Result<(Layout, Conventions), FileError> {
    let mut lines = Lines::new(reader, label);
    let layout = read_layout(&mut lines, label, opts)?;
    let conventions = layout.conventions(label, opts)?;
    let mapped: Vec<(usize, usize)> = layout
        .slot_of
        .iter()
        .enumerate()
        .filter_map(|(k, s)| s.map(|s| (k, s)))
        .collect();
    let needed = mapped.iter().map(|m| m.0 + 1).max().unwrap_or(0);
    let mut cells = [f64::NAN; N_SLOTS];
    let mut ranges = Vec::with_capacity(layout.fields.len());
    let mut rows = 0usize;
    let mut layout = layout;
    while lines.advance()? {
        let bytes = lines.bytes();
        if is_blank_or_comment(bytes) {
            if layout.source == Source::Vicon && bytes.trim_ascii().is_empty() {
                skip_rest(&mut lines, &mut layout, label)?;
                break;
            }
            continue;
        }
        split(bytes, layout.delim, &mut ranges);
        let line = lines.number();
        check_count(&layout, label, line, ranges.len(), needed)?;
        for &(k, slot) in &mapped {
            let (a, b) = ranges[k];
            cells[slot] = number(&bytes[a..b]).map_err(|why| {
                at(
                    label,
                    line,
                    Some(k + 1),
                    format!("column '{}': {why}", layout.fields[k]),
                )
            })?;
        }
        on_row(&Row {
            layout: &layout,
            conventions: &conventions,
            line,
            cells: &cells,
        })?;
        rows += 1;
    }
    if rows == 0 {
        return Err(FileError::Content {
            path: label.to_string(),
            message: "no data rows after the header".to_string(),
        });
    }
    Ok((layout, conventions))
}

/// After a Vicon section's blank line: other sections are ignored, and
/// said so.
fn skip_rest<R: BufRead>(
    lines: &mut Lines<R>,
    layout: &mut Layout,
    label: &str,
) -> Result<(), FileError> {
    let from = lines.number();
    while lines.advance()? {
        if !lines.bytes().trim_ascii().is_empty() {
            layout.warnings.push(format!(
                "{label}: the rows after the blank line {from} (other sections of the export) are ignored"
            ));
            break;
        }
    }
    Ok(())
}

fn check_count(
    l: &Layout,
    label: &str,
    line: usize,
    found: usize,
    needed: usize,
) -> Result<(), FileError> {
    let expected = l.fields.len();
    let bad = match l.source {
        Source::Plain => found != expected,
        _ => found < needed || found > expected,
    };
    if !bad {
        return Ok(());
    }
    Err(at(
        label,
        line,
        None,
        format!("expected {expected} fields as in the header, found {found}"),
    ))
}

/// A finite number from a cell, or why not.
fn number(cell: &[u8]) -> Result<f64, String> {
    if cell.is_empty() {
        return Err("empty cell, expected a number (a motion-capture export leaves occluded values empty: remove those frames)".into());
    }
    let v = match fast_float2::parse::<f64, _>(cell) {
        Ok(v) => v,
        Err(_) => std::str::from_utf8(cell)
            .ok()
            .and_then(|s| s.parse::<f64>().ok())
            .ok_or_else(|| {
                format!(
                    "expected a number, found '{}'",
                    String::from_utf8_lossy(cell)
                )
            })?,
    };
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!(
            "expected a finite number, found '{}'",
            String::from_utf8_lossy(cell)
        ))
    }
}

impl Row<'_> {
    /// The pose of the row (positions converted to mm, angles to rad).
    pub fn pose(&self, label: &str) -> Result<Pose, FileError> {
        let v = self.cells;
        let f = self.conventions.units.to_mm();
        let p = nalgebra::Vector3::new(v[S_POS] * f, v[S_POS + 1] * f, v[S_POS + 2] * f);
        if !(p.iter().all(|x| x.is_finite())) {
            return Err(at(
                label,
                self.line,
                None,
                "position out of range after unit conversion".into(),
            ));
        }
        let cols = self.layout.rotation.expect("checked by the caller");
        let start = match cols {
            RotationColumns::Euler => S_EULER,
            RotationColumns::Quaternion => S_QUAT,
            RotationColumns::Vector => S_ROTVEC,
        };
        let r = rotation_from(
            cols,
            self.conventions,
            &v[start..start + 4.min(N_SLOTS - start)],
        )
        .map_err(|m| at(label, self.line, None, m))?;
        Ok(Pose { r, p })
    }

    /// The six leg readings (NaN where absent).
    pub fn legs(&self) -> [f64; 6] {
        std::array::from_fn(|i| self.cells[S_LEGS + i])
    }

    /// The encoder readings in radians (NaN where absent).
    pub fn encoders(&self) -> [[f64; 2]; 6] {
        let k = self.conventions.euler_to_rad();
        std::array::from_fn(|i| {
            [
                self.cells[S_PHI + 2 * i] * k,
                self.cells[S_PHI + 2 * i + 1] * k,
            ]
        })
    }

    /// Target point `k` in mm.
    pub fn point(&self, k: usize) -> nalgebra::Vector3<f64> {
        let o = S_POINTS + 3 * k;
        nalgebra::Vector3::new(self.cells[o], self.cells[o + 1], self.cells[o + 2])
            * self.conventions.units.to_mm()
    }

    /// A whole-number column (`experiment`, `pose_id`).
    pub fn whole(&self, slot: usize, label: &str) -> Result<i64, FileError> {
        let e = self.cells[slot];
        if e.fract() == 0.0 && e.abs() <= 1e15 {
            return Ok(e as i64);
        }
        let col = self
            .layout
            .slot_of
            .iter()
            .position(|s| *s == Some(slot))
            .map(|c| c + 1);
        let name = if slot == S_EXPERIMENT {
            "experiment"
        } else {
            "pose_id"
        };
        Err(at(
            label,
            self.line,
            col,
            format!("column '{name}': expected a whole number, found {e}"),
        ))
    }
}

/// Slots of the whole-number columns.
pub(super) const WHOLE: [usize; 2] = [S_EXPERIMENT, S_POSE_ID];
