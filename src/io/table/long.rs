//! The tracker software's long table of reflector sightings: one row per
//! sighting, with the columns `config`, `point`, `x`, `y`, `z` (any order;
//! other columns are named in a warning). Read by `hexcal join`.

use super::header::{decimal_comma, directive};
use super::layout::{Declared, Layout, Source};
use super::lines::{fields, is_blank_or_comment, split, Lines};
use super::reader::number;
use super::{at, Conventions, ReadOptions};
use crate::io::FileError;
use nalgebra::Vector3;
use std::path::Path;

/// The columns a sightings file must have, in this order of their fields
/// in [`Sighting`].
pub const SIGHTING_COLUMNS: [&str; 5] = ["config", "point", "x", "y", "z"];

/// One reflector sighting.
#[derive(Clone, Debug, PartialEq)]
pub struct Sighting {
    /// The configuration (the leg log's `config`).
    pub config: i64,
    /// The point's name as written (`p1`, ...).
    pub point: String,
    /// Its position in mm (device frame).
    pub p: Vector3<f64>,
    /// File line.
    pub line: usize,
}

/// A sightings file.
#[derive(Clone, Debug)]
pub struct Sightings {
    /// File label.
    pub path: String,
    /// The sightings in file order.
    pub rows: Vec<Sighting>,
    /// The conventions it was read with (its length unit).
    pub conventions: Conventions,
    /// Warnings (unknown columns).
    pub warnings: Vec<String>,
}

/// Read a sightings file (`# units:` and the decimal mark as for
/// measurement files).
pub fn read_sightings(path: &Path, opts: &ReadOptions) -> Result<Sightings, FileError> {
    let label = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| FileError::Read {
        path: label.clone(),
        source,
    })?;
    parse_sightings(std::io::BufReader::new(file), &label, opts)
}

/// Parse a sightings file from a reader; `label` names it in errors.
pub fn parse_sightings<R: std::io::BufRead>(
    reader: R,
    label: &str,
    opts: &ReadOptions,
) -> Result<Sightings, FileError> {
    let mut lines = Lines::new(reader, label);
    let mut declared = Declared::default();
    loop {
        if !lines.advance()? {
            return Err(FileError::Content {
                path: label.to_string(),
                message: format!(
                    "empty file: expected a header naming the columns {}",
                    SIGHTING_COLUMNS.join(",")
                ),
            });
        }
        if !is_blank_or_comment(lines.bytes()) {
            break;
        }
        directive(&lines, label, &mut declared)?;
    }
    let header = Header::read(&lines, label, opts, declared)?;
    let conventions = header.layout.conventions(label, opts)?;
    let mut rows = Vec::new();
    let mut ranges = Vec::new();
    while lines.advance()? {
        let bytes = lines.bytes();
        if is_blank_or_comment(bytes) {
            continue;
        }
        rows.push(header.row(bytes, lines.number(), &mut ranges, &conventions)?);
    }
    if rows.is_empty() {
        return Err(super::reader::no_rows(label));
    }
    Ok(Sightings {
        path: label.to_string(),
        rows,
        conventions,
        warnings: header.layout.warnings,
    })
}

/// A sightings header: where each needed column is.
struct Header<'a> {
    label: &'a str,
    layout: Layout,
    at: [usize; 5],
}

impl<'a> Header<'a> {
    fn read<R: std::io::BufRead>(
        lines: &Lines<R>,
        label: &'a str,
        opts: &ReadOptions,
        declared: Declared,
    ) -> Result<Header<'a>, FileError> {
        let delim = super::lines::detect_delimiter(lines.bytes());
        let mut layout = Layout::new(delim, lines.number(), Source::Plain);
        layout.fields = fields(lines.bytes(), delim);
        layout.declared = declared;
        layout.decimal_comma = decimal_comma(label, lines.number(), delim, opts)?;
        let find = |name: &str| layout.fields.iter().position(|f| f == name);
        let lacking: Vec<&str> = SIGHTING_COLUMNS
            .iter()
            .copied()
            .filter(|c| find(c).is_none())
            .collect();
        if !lacking.is_empty() {
            return Err(at(
                label,
                lines.number(),
                None,
                format!(
                    "a sightings file needs the columns {}; the header lacks {} (found {})",
                    SIGHTING_COLUMNS.join(","),
                    lacking.join(","),
                    layout.fields.join(",")
                ),
            ));
        }
        let at_col = SIGHTING_COLUMNS.map(|c| find(c).expect("checked above"));
        let unknown: Vec<&str> = layout
            .fields
            .iter()
            .filter(|f| !SIGHTING_COLUMNS.contains(&f.as_str()))
            .map(String::as_str)
            .collect();
        if !unknown.is_empty() {
            let w = format!("{label}: columns ignored: {}", unknown.join(", "));
            layout.warnings.push(w);
        }
        Ok(Header {
            label,
            layout,
            at: at_col,
        })
    }

    /// One sighting row.
    fn row(
        &self,
        bytes: &[u8],
        line: usize,
        ranges: &mut Vec<(usize, usize)>,
        conventions: &Conventions,
    ) -> Result<Sighting, FileError> {
        split(bytes, self.layout.delim, ranges);
        let expected = self.layout.fields.len();
        if ranges.len() != expected {
            return Err(at(
                self.label,
                line,
                None,
                format!(
                    "expected {expected} fields as in the header, found {}",
                    ranges.len()
                ),
            ));
        }
        let cell = |c: usize| {
            let (a, b) = ranges[self.at[c]];
            &bytes[a..b]
        };
        let num = |c: usize| {
            number(cell(c), self.layout.decimal_comma).map_err(|why| {
                let name = SIGHTING_COLUMNS[c];
                at(
                    self.label,
                    line,
                    Some(self.at[c] + 1),
                    format!("column '{name}': {why}"),
                )
            })
        };
        let config = num(0)?;
        if config.fract() != 0.0 || config.abs() > 1e15 {
            return Err(at(
                self.label,
                line,
                Some(self.at[0] + 1),
                format!("column 'config': expected a whole number, found {config}"),
            ));
        }
        let point = String::from_utf8_lossy(cell(1)).into_owned();
        if point.is_empty() {
            return Err(at(
                self.label,
                line,
                Some(self.at[1] + 1),
                "column 'point': empty, expected a point name such as p1".into(),
            ));
        }
        let f = conventions.units.to_mm();
        let p = Vector3::new(num(2)?, num(3)?, num(4)?) * f;
        Ok(Sighting {
            config: config as i64,
            point,
            p,
            line,
        })
    }
}
