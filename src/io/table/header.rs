//! The header of a pose or measurement file: convention directives in
//! leading comments, the delimiter, and each field's meaning, for plain
//! CSV files and for motion-capture exports ([`super::mocap`]).

use super::columns::{
    ignored_column, meaning, slot_names, Meaning, N_SLOTS, S_EULER, S_POINTS, S_POS, S_QUAT,
    S_ROTVEC,
};
use super::convention::{AngleUnit, Conventions, EulerConvention, LengthUnit, RotationColumns};
use super::lines::{delimiter_name, detect_delimiter, fields, is_blank_or_comment, Lines};
use super::{at, ReadOptions};
use crate::io::FileError;
use crate::params::MAX_POINTS;
use std::collections::HashMap;
use std::io::BufRead;

/// A convention a file states, with the line that states it and how.
#[derive(Clone, Copy, Debug)]
pub(super) struct Stated<T> {
    pub value: T,
    pub line: usize,
    pub how: &'static str,
}

/// The conventions a file states about itself.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Declared {
    pub units: Option<Stated<LengthUnit>>,
    pub angles: Option<Stated<AngleUnit>>,
    pub euler: Option<Stated<EulerConvention>>,
}

/// Where the header came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Source {
    /// A plain CSV header line.
    Plain,
    /// An OptiTrack Motive export.
    OptiTrack,
    /// A Vicon Nexus export (one section).
    Vicon,
}

/// The meaning of every field of a file, and what it states.
#[derive(Debug)]
pub(super) struct Layout {
    pub delim: u8,
    /// Line of the (last) header row.
    pub line: usize,
    /// Field names as the header shows them.
    pub fields: Vec<String>,
    /// The slot of each field, if recognised.
    pub slot_of: Vec<Option<usize>>,
    pub present: [bool; N_SLOTS],
    pub rotation: Option<RotationColumns>,
    pub points: usize,
    pub declared: Declared,
    pub warnings: Vec<String>,
    pub source: Source,
    /// The file must state its length unit (or the command give it).
    pub needs_units: bool,
}

impl Layout {
    pub fn new(delim: u8, line: usize, source: Source) -> Layout {
        Layout {
            delim,
            line,
            fields: Vec::new(),
            slot_of: Vec::new(),
            present: [false; N_SLOTS],
            rotation: None,
            points: 0,
            declared: Declared::default(),
            warnings: Vec::new(),
            source,
            needs_units: false,
        }
    }

    /// Record that field `k` holds slot `slot`; a slot held twice is an
    /// error naming both fields.
    pub fn assign(&mut self, label: &str, k: usize, slot: usize) -> Result<(), FileError> {
        if self.present[slot] {
            let first = self
                .slot_of
                .iter()
                .position(|s| *s == Some(slot))
                .unwrap_or(0);
            return Err(at(
                label,
                self.line,
                Some(k + 1),
                format!(
                    "column '{}' appears twice (fields {} and {})",
                    slot_names()[slot],
                    first + 1,
                    k + 1
                ),
            ));
        }
        self.present[slot] = true;
        if self.slot_of.len() <= k {
            self.slot_of.resize(k + 1, None);
        }
        self.slot_of[k] = Some(slot);
        Ok(())
    }

    pub fn all(&self, range: std::ops::Range<usize>) -> bool {
        range.into_iter().all(|i| self.present[i])
    }

    pub fn any(&self, range: std::ops::Range<usize>) -> bool {
        range.into_iter().any(|i| self.present[i])
    }

    pub fn has_pose(&self) -> bool {
        self.all(S_POS..S_POS + 3) && self.rotation.is_some()
    }

    /// The pose columns a pose file lacks, named for the user.
    pub fn missing_pose(&self) -> Vec<String> {
        let names = slot_names();
        let mut m: Vec<String> = (S_POS..S_POS + 3)
            .filter(|&i| !self.present[i])
            .map(|i| names[i].clone())
            .collect();
        if self.rotation.is_none() {
            m.push("a rotation (rz,ry,rx or u,v,w or qw,qx,qy,qz or wx,wy,wz)".into());
        }
        m
    }

    /// The conventions to read the rows with: the command's options and
    /// the file's statements, which must agree unless the options only
    /// describe the command's outputs.
    pub fn conventions(&self, label: &str, o: &ReadOptions) -> Result<Conventions, FileError> {
        let units = resolve(label, "units", o.units, self.declared.units, o)?;
        if units.is_none() && self.needs_units {
            return Err(FileError::Content {
                path: label.to_string(),
                message: "the export does not state its length unit: give --units mm|cm|m".into(),
            });
        }
        Ok(Conventions {
            units: units.unwrap_or_default(),
            angles: resolve(label, "angles", o.angles, self.declared.angles, o)?,
            euler: resolve(label, "euler", o.euler, self.declared.euler, o)?.unwrap_or_default(),
        })
    }
}

fn resolve<T: Copy + PartialEq + std::fmt::Display>(
    label: &str,
    flag: &str,
    given: Option<T>,
    stated: Option<Stated<T>>,
    o: &ReadOptions,
) -> Result<Option<T>, FileError> {
    match (given, stated) {
        (Some(g), Some(s)) if g != s.value && !o.file_wins => Err(at(
            label,
            s.line,
            None,
            format!(
                "the file states {} {} ({}) but --{flag} says {}",
                flag_noun(flag),
                s.value,
                s.how,
                g
            ),
        )),
        (_, Some(s)) => Ok(Some(s.value)),
        (g, None) => Ok(g),
    }
}

fn flag_noun(flag: &str) -> &'static str {
    match flag {
        "units" => "lengths in",
        "angles" => "angles in",
        _ => "the Euler convention",
    }
}

/// Read the leading comments and the header of a file.
pub(super) fn read_layout<R: BufRead>(
    lines: &mut Lines<R>,
    label: &str,
    opts: &ReadOptions,
) -> Result<Layout, FileError> {
    let mut declared = Declared::default();
    loop {
        if !lines.advance()? {
            return Err(FileError::Content {
                path: label.to_string(),
                message: "empty file: expected a header line naming columns such as L1,...,L6 or x,y,z,rz,ry,rx".to_string(),
            });
        }
        if !is_blank_or_comment(lines.bytes()) {
            break;
        }
        directive(lines, label, &mut declared)?;
    }
    let delim = detect_delimiter(lines.bytes());
    let first = fields(lines.bytes(), delim);
    let mut layout = if first[0] == "Format Version" {
        super::mocap::optitrack(lines, label, delim, &first, opts)?
    } else if super::mocap::VICON_SECTIONS.contains(&first[0].as_str())
        && first[1..].iter().all(|f| f.is_empty())
    {
        super::mocap::vicon(lines, label, delim, &first[0], opts)?
    } else {
        plain(label, lines.number(), delim, first)?
    };
    merge_declared(&mut layout.declared, declared);
    finish(&mut layout, label)?;
    Ok(layout)
}

/// Directives in comments take precedence over nothing; an export's own
/// metadata and a comment must not both state one convention.
fn merge_declared(into: &mut Declared, comments: Declared) {
    into.units = into.units.or(comments.units);
    into.angles = into.angles.or(comments.angles);
    into.euler = into.euler.or(comments.euler);
}

/// A `# key: value` comment naming a convention (`units`, `angles`,
/// `euler`; keys and values case-insensitive). Other comments are ignored.
fn directive<R: BufRead>(lines: &Lines<R>, label: &str, d: &mut Declared) -> Result<(), FileError> {
    let Ok(text) = lines.text() else {
        return Ok(());
    };
    let Some(body) = text.trim().strip_prefix('#') else {
        return Ok(());
    };
    let Some((key, value)) = body.split_once([':', '=']) else {
        return Ok(());
    };
    let key = key.trim().to_ascii_lowercase();
    let value = value.trim();
    if value.contains(char::is_whitespace) {
        return Ok(());
    }
    let line = lines.number();
    let bad = |expected: &str| {
        at(
            label,
            line,
            None,
            format!("unknown {key} '{value}': expected {expected}"),
        )
    };
    let how = "by a comment";
    match key.as_str() {
        "units" => {
            let value = LengthUnit::parse(value).ok_or_else(|| bad("'mm', 'cm' or 'm'"))?;
            d.units = Some(Stated { value, line, how });
        }
        "angles" => {
            let value = AngleUnit::parse(value).ok_or_else(|| bad("'deg' or 'rad'"))?;
            d.angles = Some(Stated { value, line, how });
        }
        "euler" => {
            let value = EulerConvention::parse(value).ok_or_else(|| bad("'zyx' or 'xyz-fixed'"))?;
            d.euler = Some(Stated { value, line, how });
        }
        _ => {}
    }
    Ok(())
}

/// A plain header line: canonical names, `u, v, w` for PI-style angles.
fn plain(label: &str, line: usize, delim: u8, names: Vec<String>) -> Result<Layout, FileError> {
    let mut l = Layout::new(delim, line, Source::Plain);
    let canonical = slot_names();
    let mut seen: HashMap<&str, usize> = HashMap::new();
    let mut unknown = Vec::new();
    for (k, name) in names.iter().enumerate() {
        if let Some(first) = seen.insert(name, k) {
            return Err(at(
                label,
                line,
                Some(k + 1),
                format!(
                    "column '{name}' appears twice (fields {} and {})",
                    first + 1,
                    k + 1
                ),
            ));
        }
        match meaning(name, &canonical) {
            Some(Meaning::Slot(s)) => l.assign(label, k, s)?,
            Some(Meaning::PiAngle(s)) => {
                l.assign(label, k, s)?;
                l.declared.euler = Some(Stated {
                    value: EulerConvention::XyzFixed,
                    line,
                    how: "by its columns u, v, w",
                });
            }
            None if ignored_column(name) => {}
            None => unknown.push(k),
        }
    }
    l.slot_of.resize(names.len(), None);
    if names.len() == 1 && !unknown.is_empty() {
        return Err(at(
            label,
            line,
            Some(1),
            format!(
                "the header is one column '{}': expected column names separated by commas, tabs or semicolons",
                names[0]
            ),
        ));
    }
    for k in unknown {
        l.warnings.push(format!(
            "{label}: unknown column '{}' (field {}) is ignored{}",
            names[k],
            k + 1,
            near_miss(&names[k], delim)
        ));
    }
    l.fields = names;
    Ok(l)
}

/// A hint for an unknown column name that looks like a known one in
/// another delimiter or case.
fn near_miss(name: &str, delim: u8) -> String {
    for d in [b',', b'\t', b';'] {
        if d != delim && name.as_bytes().contains(&d) {
            return format!(
                " (it holds a {}: is the file {}-separated? this header is {}-separated)",
                delimiter_name(d),
                delimiter_name(d),
                delimiter_name(delim)
            );
        }
    }
    let lower = name.to_ascii_lowercase();
    let canonical = slot_names();
    match canonical.iter().find(|c| c.to_ascii_lowercase() == lower) {
        Some(c) => format!(" (did you mean '{c}'? names are case-sensitive)"),
        None => String::new(),
    }
}

/// Check the rotation columns and the target points of a layout.
fn finish(l: &mut Layout, label: &str) -> Result<(), FileError> {
    let names = slot_names();
    let reps: Vec<RotationColumns> = [
        (S_EULER..S_EULER + 3, RotationColumns::Euler),
        (S_QUAT..S_QUAT + 4, RotationColumns::Quaternion),
        (S_ROTVEC..S_ROTVEC + 3, RotationColumns::Vector),
    ]
    .into_iter()
    .filter(|(r, _)| l.any(r.clone()))
    .map(|(r, rep)| {
        if l.all(r.clone()) {
            Ok(rep)
        } else {
            let missing: Vec<String> = r
                .filter(|&i| !l.present[i])
                .map(|i| display_name(l, i, &names))
                .collect();
            Err(at(
                label,
                l.line,
                None,
                format!("incomplete rotation columns: {} missing", missing.join(",")),
            ))
        }
    })
    .collect::<Result<_, _>>()?;
    if reps.len() > 1 {
        return Err(at(
            label,
            l.line,
            None,
            "more than one rotation representation (give one of rz,ry,rx / u,v,w / qw,qx,qy,qz / wx,wy,wz)"
                .into(),
        ));
    }
    l.rotation = reps.first().copied();
    l.points = point_count(l, label)?;
    Ok(())
}

/// The name of a missing slot as the file would write it (`u, v, w` in a
/// PI-style file).
fn display_name(l: &Layout, slot: usize, names: &[String]) -> String {
    let pi = l
        .declared
        .euler
        .is_some_and(|e| e.value == EulerConvention::XyzFixed && e.how.contains("columns"));
    if pi && (S_EULER..S_EULER + 3).contains(&slot) {
        ["w", "v", "u"][slot - S_EULER].to_string()
    } else {
        names[slot].clone()
    }
}

/// The number of target points with columns: `p1 .. pK` each complete.
fn point_count(l: &Layout, label: &str) -> Result<usize, FileError> {
    let names = slot_names();
    let mut count = 0;
    for k in 0..MAX_POINTS {
        let r = S_POINTS + 3 * k..S_POINTS + 3 * k + 3;
        if !l.any(r.clone()) {
            continue;
        }
        let missing: Vec<&str> = r
            .filter(|&i| !l.present[i])
            .map(|i| names[i].as_str())
            .collect();
        if !missing.is_empty() {
            return Err(at(
                label,
                l.line,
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
                l.line,
                None,
                format!("target-point columns p{} are present but p{} are not: number the points from 1 without gaps", k + 1, count + 1),
            ));
        }
        count = k + 1;
    }
    Ok(count)
}
