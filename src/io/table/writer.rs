//! CSV output: a header, convention directives, and numbers written in
//! their shortest form that reads back exactly (pose files rounded to
//! [`POSE_ROUNDING`]).

use super::columns::POSE_COLUMNS;
use super::convention::{PoseFormat, POSE_ROUNDING};
use crate::robot::Pose;
use std::fmt::Write as _;

/// Text of a CSV file under construction.
#[derive(Default)]
pub struct CsvText {
    text: String,
    buf: ryu::Buffer,
    round: Option<f64>,
}

impl CsvText {
    /// An empty file; `round` rounds every cell to that step.
    pub fn new(round: Option<f64>) -> CsvText {
        CsvText {
            text: String::new(),
            buf: ryu::Buffer::new(),
            round,
        }
    }

    /// Room for `bytes` more bytes of text (no effect on the text).
    pub fn reserve(&mut self, bytes: usize) {
        self.text.reserve(bytes);
    }

    /// Append comment lines (each given line gets `# `).
    pub fn comment(&mut self, text: &str) {
        for line in text.lines() {
            let _ = writeln!(self.text, "# {line}");
        }
    }

    /// Append raw text (e.g. convention directives).
    pub fn raw(&mut self, text: &str) {
        self.text.push_str(text);
    }

    /// Append the header line.
    pub fn header(&mut self, names: &[String]) {
        self.text.push_str(&names.join(","));
        self.text.push('\n');
    }

    /// Append a row of numbers.
    pub fn row(&mut self, cells: &[f64]) {
        for (k, &x) in cells.iter().enumerate() {
            if k > 0 {
                self.text.push(',');
            }
            push_number(&mut self.text, &mut self.buf, x, self.round);
        }
        self.text.push('\n');
    }

    /// The text.
    pub fn finish(self) -> String {
        self.text
    }
}

/// Write `x` in its shortest exact form (`8`, not `8.0`; `0`, not `-0`).
pub(super) fn push_number(out: &mut String, buf: &mut ryu::Buffer, x: f64, round: Option<f64>) {
    let x = match round {
        Some(step) if x.abs() < 1e6 => {
            let k = (1.0 / step).round();
            (x * k).round() / k
        }
        _ => x,
    };
    if x == 0.0 {
        out.push('0');
        return;
    }
    if !x.is_finite() {
        out.push_str(if x.is_nan() {
            "nan"
        } else if x > 0.0 {
            "inf"
        } else {
            "-inf"
        });
        return;
    }
    let s = buf.format_finite(x);
    out.push_str(s.strip_suffix(".0").unwrap_or(s));
}

/// Format a CSV: header then rows, numbers written so they read back exactly.
pub fn write_csv(header: &[String], rows: impl IntoIterator<Item = Vec<f64>>) -> String {
    let mut t = CsvText::new(None);
    t.header(header);
    for row in rows {
        t.row(&row);
    }
    t.finish()
}

/// Pose-file text for a list of poses in hexcal's default conventions.
pub fn poses_to_csv(poses: &[Pose]) -> String {
    poses_text(poses, &PoseFormat::default())
}

/// Pose-file text in a format: directives, header, rows rounded to
/// [`POSE_ROUNDING`].
pub fn poses_text(poses: &[Pose], format: &PoseFormat) -> String {
    let mut t = CsvText::new(Some(POSE_ROUNDING));
    t.raw(&format.conventions.directives());
    t.header(&format.columns());
    let mut cells = Vec::with_capacity(7);
    for p in poses {
        cells.clear();
        format.cells(p, &mut cells);
        t.row(&cells);
    }
    t.finish()
}

/// The default pose columns as strings.
pub fn pose_columns() -> Vec<String> {
    POSE_COLUMNS.iter().map(|s| s.to_string()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short_and_exact() {
        let mut s = String::new();
        let mut b = ryu::Buffer::new();
        for (x, want) in [(8.0, "8"), (-0.0, "0"), (0.1, "0.1"), (1e-7, "1e-7")] {
            s.clear();
            push_number(&mut s, &mut b, x, None);
            assert_eq!(s, want);
        }
        s.clear();
        push_number(&mut s, &mut b, 7.999999999999998, Some(POSE_ROUNDING));
        assert_eq!(s, "8");
        s.clear();
        push_number(&mut s, &mut b, 612.123456789012, Some(POSE_ROUNDING));
        assert_eq!(s, "612.123456789");
    }
}
