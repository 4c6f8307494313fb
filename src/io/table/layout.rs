//! What a file's header says: each field's meaning ([`Layout`]), where the
//! header came from ([`Source`]) and the conventions it states
//! ([`Declared`]). The plain reader (`header.rs`) and the motion-capture
//! readers (`mocap.rs`) both build it.

use super::columns::{slot_names, N_SLOTS, S_POS};
use super::convention::{AngleUnit, Conventions, EulerConvention, LengthUnit, RotationColumns};
use super::{at, ReadOptions};
use crate::io::FileError;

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
    /// Whether a comma is the decimal mark (a point is read as well).
    pub decimal_comma: bool,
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
            decimal_comma: false,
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
