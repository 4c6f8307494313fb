//! The rows of a pose or measurement file: cells parsed as they stream
//! past (never collected as text), checked, and handed to the caller's
//! typed vectors.

use super::columns::{
    N_SLOTS, S_CONFIG, S_EULER, S_EXPERIMENT, S_LEGS, S_PHI, S_POINTS, S_POS, S_POSE_ID, S_QUAT,
    S_ROTVEC,
};
use super::convention::{rotation_from, Conventions, RotationColumns};
use super::header::read_layout;
use super::layout::{Layout, Source};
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

/// The data-row half of the reader: the fields a layout maps, and the
/// cells of the current row.
pub(super) struct RowParser<'a> {
    layout: &'a Layout,
    conventions: &'a Conventions,
    label: &'a str,
    mapped: Vec<(usize, usize)>,
    needed: usize,
    cells: [f64; N_SLOTS],
    ranges: Vec<(usize, usize)>,
}

impl<'a> RowParser<'a> {
    pub fn new(layout: &'a Layout, conventions: &'a Conventions, label: &'a str) -> Self {
        let mapped: Vec<(usize, usize)> = layout
            .slot_of
            .iter()
            .enumerate()
            .filter_map(|(k, s)| s.map(|s| (k, s)))
            .collect();
        let needed = mapped.iter().map(|m| m.0 + 1).max().unwrap_or(0);
        RowParser {
            layout,
            conventions,
            label,
            mapped,
            needed,
            cells: [f64::NAN; N_SLOTS],
            ranges: Vec::with_capacity(layout.fields.len()),
        }
    }

    /// Parse one data line (neither blank nor a comment) and hand its
    /// cells to `on_row`.
    pub fn line(
        &mut self,
        bytes: &[u8],
        line: usize,
        on_row: &mut impl FnMut(&Row) -> Result<(), FileError>,
    ) -> Result<(), FileError> {
        let layout = self.layout;
        split(bytes, layout.delim, &mut self.ranges);
        check_count(layout, self.label, line, self.ranges.len(), self.needed)?;
        for &(k, slot) in &self.mapped {
            let (a, b) = self.ranges[k];
            let cell = &bytes[a..b];
            if cell.is_empty() && (S_POINTS..S_EXPERIMENT).contains(&slot) {
                // A reflector not seen in this configuration.
                self.cells[slot] = f64::NAN;
                continue;
            }
            self.cells[slot] = number(cell, layout.decimal_comma).map_err(|why| {
                at(
                    self.label,
                    line,
                    Some(k + 1),
                    format!("column '{}': {why}", layout.fields[k]),
                )
            })?;
        }
        on_row(&Row {
            layout,
            conventions: self.conventions,
            line,
            cells: &self.cells,
        })
    }
}

/// The error of a file without data rows.
pub(super) fn no_rows(label: &str) -> FileError {
    FileError::Content {
        path: label.to_string(),
        message: "no data rows after the header".to_string(),
    }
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
    let mut layout = read_layout(&mut lines, label, opts)?;
    let conventions = layout.conventions(label, opts)?;
    let mut rows = 0usize;
    let mut trailing = None;
    {
        let mut parser = RowParser::new(&layout, &conventions, label);
        while lines.advance()? {
            let bytes = lines.bytes();
            if is_blank_or_comment(bytes) {
                if layout.source == Source::Vicon && bytes.trim_ascii().is_empty() {
                    trailing = rest_after_section(&mut lines)?;
                    break;
                }
                continue;
            }
            parser.line(bytes, lines.number(), &mut on_row)?;
            rows += 1;
        }
    }
    if let Some(from) = trailing {
        layout.warnings.push(format!(
            "{label}: the rows after the blank line {from} (other sections of the export) are ignored"
        ));
    }
    if rows == 0 {
        return Err(no_rows(label));
    }
    Ok((layout, conventions))
}

/// After a Vicon section's blank line: the line number of that blank line
/// when more content follows (other sections, ignored).
fn rest_after_section<R: BufRead>(lines: &mut Lines<R>) -> Result<Option<usize>, FileError> {
    let from = lines.number();
    while lines.advance()? {
        if !lines.bytes().trim_ascii().is_empty() {
            return Ok(Some(from));
        }
    }
    Ok(None)
}

/// A chunk of a file in memory: its bytes, its first line's number, its
/// line count.
type LineChunk = (std::ops::Range<usize>, usize, usize);

/// About `pieces` chunks of `data`, cut after line ends.
fn line_chunks(data: &[u8], first_line: usize, pieces: usize) -> Vec<LineChunk> {
    let target = data.len().div_ceil(pieces.max(1)).max(1);
    let mut out = Vec::new();
    let (mut start, mut line) = (0, first_line);
    while start < data.len() {
        let at = (start + target).min(data.len());
        let end = memchr::memchr(b'\n', &data[at..]).map_or(data.len(), |k| at + k + 1);
        let count = memchr::memchr_iter(b'\n', &data[start..end]).count()
            + usize::from(data[end - 1] != b'\n');
        out.push((start..end, line, count));
        line += count;
        start = end;
    }
    out
}

/// Parse the data rows of a plain file held in memory, in parallel chunks
/// cut at line ends: `push` fills one `T` per chunk (made by `make` from
/// the chunk's line count), in file order. The first error in file order
/// is returned.
pub(super) fn rows_parallel<T: Send>(
    data: &[u8],
    first_line: usize,
    layout: &Layout,
    conventions: &Conventions,
    label: &str,
    make: impl Fn(usize) -> T + Sync,
    push: impl Fn(&mut T, &Row) -> Result<(), FileError> + Sync,
) -> Result<Vec<T>, FileError> {
    let chunks = line_chunks(data, first_line, crate::parallel::threads() * 4);
    let index: Vec<std::ops::Range<usize>> = (0..chunks.len()).map(|k| k..k + 1).collect();
    crate::parallel::run_chunks(&index, |k| {
        let (range, mut line, count) = chunks[k.start].clone();
        let chunk = &data[range];
        let mut out = make(count);
        let mut parser = RowParser::new(layout, conventions, label);
        let mut push_row = |row: &Row| push(&mut out, row);
        for raw in chunk.split_inclusive(|b| *b == b'\n') {
            let bytes = raw.strip_suffix(b"\n").unwrap_or(raw);
            let bytes = bytes.strip_suffix(b"\r").unwrap_or(bytes);
            if !is_blank_or_comment(bytes) {
                parser.line(bytes, line, &mut push_row)?;
            }
            line += 1;
        }
        Ok(out)
    })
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

/// A finite number from a cell (a comma read as the decimal mark when
/// `comma`), or why not.
pub(super) fn number(cell: &[u8], comma: bool) -> Result<f64, String> {
    if cell.is_empty() {
        return Err("empty cell, expected a number (only target-point columns may be empty, for a reflector not seen; a motion-capture export leaves occluded values empty: remove those frames)".into());
    }
    let v = match fast_float2::parse::<f64, _>(cell) {
        Ok(v) => v,
        Err(_) => slow_number(cell, comma)?,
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

/// A number the fast parser refused: Rust's own syntax, or one decimal
/// comma.
fn slow_number(cell: &[u8], comma: bool) -> Result<f64, String> {
    let text = std::str::from_utf8(cell).unwrap_or("");
    if let Ok(v) = text.parse::<f64>() {
        return Ok(v);
    }
    let one_comma = text.matches(',').count() == 1 && !text.contains('.');
    if one_comma {
        let pointed = text.replace(',', ".");
        if let (true, Ok(v)) = (comma, pointed.parse::<f64>()) {
            return Ok(v);
        }
        if !comma && pointed.parse::<f64>().is_ok() {
            return Err(format!(
                "expected a number, found '{text}': a decimal comma? Give --decimal comma (detected only in ';'-delimited files)"
            ));
        }
    }
    Err(format!(
        "expected a number, found '{}'",
        String::from_utf8_lossy(cell)
    ))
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
        let name = match slot {
            S_EXPERIMENT => "experiment",
            S_POSE_ID => "pose_id",
            _ => "config",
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
pub(super) const WHOLE: [usize; 3] = [S_EXPERIMENT, S_POSE_ID, S_CONFIG];
