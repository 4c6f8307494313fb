//! The header of a pose or measurement file: convention directives in
//! leading comments, the delimiter, and each field's meaning, for plain
//! CSV files and for motion-capture exports ([`super::mocap`]).

use super::columns::{
    ignored_column, meaning, slot_names, Meaning, S_EULER, S_POINTS, S_QUAT, S_ROTVEC,
};
use super::convention::{AngleUnit, EulerConvention, LengthUnit, RotationColumns};
use super::layout::{Declared, Layout, Source, Stated};
use super::lines::{delimiter_name, detect_delimiter, fields, is_blank_or_comment, Lines};
use super::{at, ReadOptions};
use crate::io::FileError;
use crate::params::MAX_POINTS;
use std::collections::HashMap;
use std::io::BufRead;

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
    layout.decimal_comma = decimal_comma(label, lines.number(), delim, opts)?;
    Ok(layout)
}

/// Whether a comma is the file's decimal mark: `--decimal`, else a
/// `;`-delimited file's. A comma-delimited file cannot hold one.
pub(super) fn decimal_comma(
    label: &str,
    line: usize,
    delim: u8,
    opts: &ReadOptions,
) -> Result<bool, FileError> {
    use super::DecimalMark;
    match opts.decimal {
        Some(DecimalMark::Comma) if delim == b',' => Err(super::at(
            label,
            line,
            None,
            "--decimal comma, but the header is comma-delimited: a decimal comma needs ';' or tab between fields".into(),
        )),
        Some(mark) => Ok(mark == DecimalMark::Comma),
        None => Ok(delim == b';'),
    }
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
pub(super) fn directive<R: BufRead>(
    lines: &Lines<R>,
    label: &str,
    d: &mut Declared,
) -> Result<(), FileError> {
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
