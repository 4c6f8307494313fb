//! Motion-capture exports read as measurement or pose files: OptiTrack
//! Motive CSV (format 1.2x: a metadata row, then Type / Name / ID / field
//! / axis rows) and one section of a Vicon Nexus CSV (`Segments` or
//! `Trajectories`: section name, rate, labels, fields, units). Documented
//! in `docs/formats.md`.

use super::columns::{meaning, slot_names, Meaning, S_POINTS, S_POS, S_QUAT, S_ROTVEC};
use super::convention::{AngleUnit, LengthUnit};
use super::layout::{Layout, Source, Stated};
use super::lines::{fields, Lines};
use super::{at, ReadOptions};
use crate::io::FileError;
use crate::params::MAX_POINTS;
use std::io::BufRead;

/// Section names that start a Vicon Nexus CSV export.
pub(super) const VICON_SECTIONS: [&str; 5] = [
    "Segments",
    "Trajectories",
    "Model Outputs",
    "Devices",
    "Joints",
];

/// One rigid body (or segment) of an export, chosen by `--body` when there
/// are several.
fn choose_body(
    label: &str,
    line: usize,
    bodies: &[String],
    opts: &ReadOptions,
) -> Result<Option<String>, FileError> {
    match (&opts.body, bodies.len()) {
        (Some(b), _) if bodies.contains(b) => Ok(Some(b.clone())),
        (Some(b), _) => Err(at(
            label,
            line,
            None,
            format!(
                "--body '{b}' is not in the export; it has {}",
                list(bodies)
            ),
        )),
        (None, 0) => Ok(None),
        (None, 1) => Ok(Some(bodies[0].clone())),
        (None, _) => Err(at(
            label,
            line,
            None,
            format!(
                "the export has several rigid bodies ({}): choose the measured one with --body NAME",
                list(bodies)
            ),
        )),
    }
}

fn list(names: &[String]) -> String {
    if names.is_empty() {
        "none".into()
    } else {
        names
            .iter()
            .map(|n| format!("'{n}'"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Read header rows up to (and including) the row whose first field is
/// `first`; returns them, the last one being that row.
fn rows_until<R: BufRead>(
    lines: &mut Lines<R>,
    label: &str,
    delim: u8,
    first: &str,
    what: &str,
) -> Result<Vec<Vec<String>>, FileError> {
    let mut rows = Vec::new();
    while lines.advance()? {
        let f = fields(lines.bytes(), delim);
        let done = f[0] == first;
        rows.push(f);
        if done {
            return Ok(rows);
        }
        if rows.len() > 16 {
            break;
        }
    }
    Err(FileError::Content {
        path: label.to_string(),
        message: format!("{what}: no header row starting with '{first}' was found"),
    })
}

/// The row among `rows` whose second field is `key` (OptiTrack's `Type`,
/// `Name`, `ID` rows).
fn keyed<'a>(rows: &'a [Vec<String>], key: &str) -> Option<&'a Vec<String>> {
    rows.iter()
        .find(|r| r.get(1).map(String::as_str) == Some(key))
}

fn cell(row: Option<&Vec<String>>, k: usize) -> &str {
    row.and_then(|r| r.get(k)).map_or("", String::as_str)
}

/// An OptiTrack Motive CSV export.
pub(super) fn optitrack<R: BufRead>(
    lines: &mut Lines<R>,
    label: &str,
    delim: u8,
    meta: &[String],
    opts: &ReadOptions,
) -> Result<Layout, FileError> {
    let meta_line = lines.number();
    let value = |key: &str| {
        meta.chunks(2)
            .find(|p| p[0] == key)
            .and_then(|p| p.get(1))
            .cloned()
    };
    let rotation = value("Rotation Type").unwrap_or_else(|| "Quaternion".into());
    if rotation != "Quaternion" {
        return Err(at(
            label,
            meta_line,
            None,
            format!("OptiTrack 'Rotation Type' is {rotation}: export with Rotation Type 'Quaternion' (Motive's Euler orders are not read)"),
        ));
    }
    let rows = rows_until(lines, label, delim, "Frame", "OptiTrack export")?;
    let axes = rows.last().expect("rows_until returns the Frame row");
    let kinds = rows.len().checked_sub(2).map(|k| &rows[k]);
    let types = keyed(&rows, "Type");
    let names = keyed(&rows, "Name");
    let mut l = Layout::new(delim, lines.number(), Source::OptiTrack);
    l.declared.units = optitrack_units(value("Length Units"), label, meta_line)?;
    l.needs_units = true;
    let (bodies, markers) = optitrack_assets(types, names, axes.len());
    let body = choose_body(label, l.line, &bodies, opts)?;
    if markers.len() > MAX_POINTS {
        return Err(at(
            label,
            l.line,
            None,
            format!(
                "{} labelled markers: at most {MAX_POINTS} target points are read",
                markers.len()
            ),
        ));
    }
    let canonical = slot_names();
    for (k, axis) in axes.iter().enumerate() {
        let (ty, name, kind) = (cell(types, k), cell(names, k), cell(kinds, k));
        let slot = match (ty, kind, axis.as_str()) {
            ("Rigid Body", "Rotation", a) if Some(name) == body.as_deref() => ["X", "Y", "Z", "W"]
                .iter()
                .position(|x| *x == a)
                .map(|i| S_QUAT + [1, 2, 3, 0][i]),
            ("Rigid Body", "Position", a) if Some(name) == body.as_deref() => ["X", "Y", "Z"]
                .iter()
                .position(|x| *x == a)
                .map(|i| S_POS + i),
            ("Marker", "Position", a) => markers.iter().position(|m| m == name).and_then(|m| {
                ["X", "Y", "Z"]
                    .iter()
                    .position(|x| *x == a)
                    .map(|i| S_POINTS + 3 * m + i)
            }),
            ("", _, a) if k >= 2 => user_column(a, &canonical),
            _ => None,
        };
        if let Some(s) = slot {
            l.assign(label, k, s)?;
        }
    }
    l.slot_of.resize(axes.len(), None);
    l.fields = axes
        .iter()
        .enumerate()
        .map(|(k, a)| match cell(names, k) {
            "" => a.clone(),
            n => format!("{n}:{} {a}", cell(kinds, k)),
        })
        .collect();
    Ok(l)
}

/// The unit an OptiTrack export states in its `Length Units`.
fn optitrack_units(
    value: Option<String>,
    label: &str,
    line: usize,
) -> Result<Option<Stated<LengthUnit>>, FileError> {
    let Some(u) = value else { return Ok(None) };
    let unit = LengthUnit::parse(&u).ok_or_else(|| {
        at(
            label,
            line,
            None,
            format!("OptiTrack 'Length Units' '{u}': expected Millimeters, Centimeters or Meters"),
        )
    })?;
    Ok(Some(Stated {
        value: unit,
        line,
        how: "by its 'Length Units'",
    }))
}

/// The rigid bodies and the labelled markers of an OptiTrack export, in
/// column order.
fn optitrack_assets(
    types: Option<&Vec<String>>,
    names: Option<&Vec<String>>,
    count: usize,
) -> (Vec<String>, Vec<String>) {
    let mut bodies: Vec<String> = Vec::new();
    let mut markers: Vec<String> = Vec::new();
    for k in 2..count {
        let (ty, name) = (cell(types, k), cell(names, k));
        if ty == "Rigid Body" && !bodies.iter().any(|b| b == name) {
            bodies.push(name.to_string());
        }
        if ty == "Marker" && !name.starts_with("Unlabeled") && !markers.iter().any(|m| m == name) {
            markers.push(name.to_string());
        }
    }
    (bodies, markers)
}

/// A column the user added to an export's last header row (`L1`,
/// `phi1.1`, `experiment`, ...): any measurement column but the device's.
fn user_column(name: &str, canonical: &[String]) -> Option<usize> {
    match meaning(name, canonical) {
        Some(Meaning::Slot(s)) if !(S_POS..S_POINTS).contains(&s) => Some(s),
        _ => None,
    }
}

/// The group (`Subject:Segment` label) of each column of a Vicon section:
/// a label starts a group, which holds for the section's column names (X,
/// Y, Z or RX .. TZ), each once; other columns have none.
fn vicon_groups(names: &[String], labels: Option<&Vec<String>>, section: &str) -> Vec<String> {
    let expected: &[&str] = if section == "Segments" {
        &["RX", "RY", "RZ", "TX", "TY", "TZ"]
    } else {
        &["X", "Y", "Z"]
    };
    let mut group = vec![String::new(); names.len()];
    let mut current = String::new();
    let mut seen: Vec<&str> = Vec::new();
    for (k, g) in group.iter_mut().enumerate() {
        let c = cell(labels, k);
        if !c.is_empty() {
            current = c.to_string();
            seen.clear();
        }
        let n = names[k].as_str();
        if k >= 2 && !current.is_empty() && expected.contains(&n) && !seen.contains(&n) {
            seen.push(n);
            *g = current.clone();
        } else {
            current.clear();
        }
    }
    group
}

/// One section of a Vicon Nexus CSV export: `Segments` (the pose of the
/// chosen segment, helical angles) or `Trajectories` (markers as target
/// points).
pub(super) fn vicon<R: BufRead>(
    lines: &mut Lines<R>,
    label: &str,
    delim: u8,
    section: &str,
    opts: &ReadOptions,
) -> Result<Layout, FileError> {
    if section != "Segments" && section != "Trajectories" {
        return Err(at(
            label,
            lines.number(),
            None,
            format!("Vicon section '{section}': export the 'Segments' (device pose) or 'Trajectories' (target points) section first"),
        ));
    }
    let rows = rows_until(lines, label, delim, "Frame", "Vicon export")?;
    let field_line = lines.number();
    if !lines.advance()? {
        return Err(at(
            label,
            field_line,
            None,
            "Vicon export: the units row after the field row is missing".into(),
        ));
    }
    let units = fields(lines.bytes(), delim);
    let names = &rows[rows.len() - 1];
    let labels = rows.len().checked_sub(2).map(|k| &rows[k]);
    let group = vicon_groups(names, labels, section);
    let mut l = Layout::new(delim, lines.number(), Source::Vicon);
    l.needs_units = true;
    let mut groups: Vec<String> = Vec::new();
    for g in group.iter().filter(|g| !g.is_empty()) {
        if !groups.contains(g) {
            groups.push(g.clone());
        }
    }
    let body = if section == "Segments" {
        choose_body(label, l.line, &groups, opts)?
    } else {
        None
    };
    if section == "Trajectories" && groups.len() > MAX_POINTS {
        return Err(at(
            label,
            l.line,
            None,
            format!(
                "{} markers: at most {MAX_POINTS} target points are read",
                groups.len()
            ),
        ));
    }
    let canonical = slot_names();
    for (k, name) in names.iter().enumerate() {
        let g = group[k].as_str();
        let slot = if g.is_empty() {
            user_column(name, &canonical).filter(|_| k >= 2)
        } else if section == "Segments" && Some(g) == body.as_deref() {
            ["RX", "RY", "RZ", "TX", "TY", "TZ"]
                .iter()
                .position(|x| x == name)
                .map(|i| if i < 3 { S_ROTVEC + i } else { S_POS + i - 3 })
        } else if section == "Trajectories" {
            let m = groups.iter().position(|x| x == g).unwrap_or(0);
            ["X", "Y", "Z"]
                .iter()
                .position(|x| x == name)
                .map(|i| S_POINTS + 3 * m + i)
        } else {
            None
        };
        if let Some(s) = slot {
            l.assign(label, k, s)?;
            vicon_unit(&mut l, label, k, s, units.get(k).map_or("", String::as_str))?;
        }
    }
    l.slot_of.resize(names.len(), None);
    l.fields = names
        .iter()
        .enumerate()
        .map(|(k, n)| {
            if group[k].is_empty() {
                n.clone()
            } else {
                format!("{}:{n}", group[k])
            }
        })
        .collect();
    Ok(l)
}

/// The unit of a Vicon column from its units row; columns of one kind
/// must agree.
fn vicon_unit(
    l: &mut Layout,
    label: &str,
    k: usize,
    slot: usize,
    unit: &str,
) -> Result<(), FileError> {
    let line = l.line;
    let clash = |what: &str| at(label, line, Some(k + 1), format!("Vicon units row: {what}"));
    if (S_ROTVEC..S_ROTVEC + 3).contains(&slot) {
        let a = AngleUnit::parse(unit)
            .ok_or_else(|| clash(&format!("angle unit '{unit}', expected deg or rad")))?;
        match l.declared.angles {
            Some(s) if s.value != a => return Err(clash("angle columns in different units")),
            _ => {
                l.declared.angles = Some(Stated {
                    value: a,
                    line,
                    how: "by its units row",
                })
            }
        }
    } else if (S_POS..S_POS + 3).contains(&slot)
        || (S_POINTS..S_POINTS + 3 * MAX_POINTS).contains(&slot)
    {
        let u = LengthUnit::parse(unit)
            .ok_or_else(|| clash(&format!("length unit '{unit}', expected mm, cm or m")))?;
        match l.declared.units {
            Some(s) if s.value != u => return Err(clash("length columns in different units")),
            _ => {
                l.declared.units = Some(Stated {
                    value: u,
                    line,
                    how: "by its units row",
                })
            }
        }
    }
    Ok(())
}
