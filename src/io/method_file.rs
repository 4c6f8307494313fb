//! Method files (`format = "hexcal-method/1"`, TOML; documented in
//! `docs/formats.md`): a measured / constrained / free table per joint and
//! what the external device measures.
//!
//! ```toml
//! format = "hexcal-method/1"
//! name = "laser tracker, one reflector"
//! [device]
//! kind = "points"     # "pose" | "points" | "none"
//! [joints]            # every leg; "leg3.q2" = ... overrides one leg
//! q1 = "free"         # "measured" | "constrained" | "free"
//! q2 = "free"
//! q3 = "measured"
//! ```

use super::{Checker, FileError};
use crate::method::{DeviceKind, JointStatus, MethodSpec};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;
use toml::Spanned;

/// The format tag every method file starts with.
pub const FORMAT: &str = "hexcal-method/1";

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMethod {
    format: Spanned<String>,
    name: Option<String>,
    device: RawDevice,
    joints: Spanned<BTreeMap<String, Spanned<String>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDevice {
    kind: Spanned<String>,
}

fn status(ck: &Checker, key: &str, v: &Spanned<String>) -> Result<JointStatus, FileError> {
    match v.get_ref().as_str() {
        "measured" => Ok(JointStatus::Measured),
        "constrained" => Ok(JointStatus::Constrained),
        "free" => Ok(JointStatus::Free),
        other => Err(ck.at(
            v.span().start,
            format!("[joints] {key}: unknown status \"{other}\": expected \"measured\", \"constrained\" or \"free\""),
        )),
    }
}

/// `q1`..`q6` as (leg, joint) with leg `None` for every leg, from a key
/// `qJ` or `legI.qJ`.
fn joint_key(key: &str) -> Option<(Option<usize>, usize)> {
    let (leg, q) = match key.split_once('.') {
        Some((l, q)) => (Some(l.strip_prefix("leg")?.parse::<usize>().ok()?), q),
        None => (None, key),
    };
    let j = q.strip_prefix('q')?.parse::<usize>().ok()?;
    if !(1..=6).contains(&j) || leg.is_some_and(|l| !(1..=6).contains(&l)) {
        return None;
    }
    Some((leg, j))
}

/// Apply the `[joints]` table: the per-joint entries, then the per-leg
/// overrides.
fn joints(
    ck: &Checker,
    table: &Spanned<BTreeMap<String, Spanned<String>>>,
) -> Result<[[JointStatus; 3]; 6], FileError> {
    let mut all: [Option<JointStatus>; 3] = [None; 3];
    let mut overrides = Vec::new();
    for (key, v) in table.get_ref() {
        let Some((leg, j)) = joint_key(key) else {
            return Err(ck.at(
                v.span().start,
                format!("[joints]: unknown key '{key}': expected q1 .. q6 or legN.qM (N = 1..6)"),
            ));
        };
        let s = status(ck, key, v)?;
        if j > 3 {
            if s != JointStatus::Free {
                return Err(ck.at(
                    v.span().start,
                    format!("[joints] {key}: spherical-joint variables q4..q6 can only be \"free\" (no sensor or lock is modelled on them)"),
                ));
            }
            continue;
        }
        match leg {
            None => all[j - 1] = Some(s),
            Some(l) => overrides.push((l - 1, j - 1, s)),
        }
    }
    let mut out = [[JointStatus::Free; 3]; 6];
    for j in 0..3 {
        let Some(s) = all[j] else {
            return Err(ck.at(
                table.span().start,
                format!("[joints] lacks q{}: give it \"measured\", \"constrained\" or \"free\" for every leg", j + 1),
            ));
        };
        for leg in out.iter_mut() {
            leg[j] = s;
        }
    }
    for (l, j, s) in overrides {
        out[l][j] = s;
    }
    Ok(out)
}

/// Parse the text of a method file; `path` labels the errors.
pub fn parse_method(text: &str, path: &str) -> Result<MethodSpec, FileError> {
    let ck = Checker { path, text };
    let raw: RawMethod = ck.parse()?;
    ck.format_tag(&raw.format, FORMAT)?;
    let device = match raw.device.kind.get_ref().as_str() {
        "pose" => DeviceKind::Pose,
        "points" => DeviceKind::Points,
        "none" => DeviceKind::None,
        other => {
            return Err(ck.at(
                raw.device.kind.span().start,
                format!("[device] kind: unknown kind \"{other}\": expected \"pose\", \"points\" or \"none\""),
            ))
        }
    };
    let joints = joints(&ck, &raw.joints)?;
    Ok(MethodSpec {
        name: raw.name.unwrap_or_else(|| path.to_string()),
        device,
        joints,
        builtin: None,
    }
    .recognised())
}

/// Read a method file from disk.
pub fn read_method(path: &Path) -> Result<MethodSpec, FileError> {
    let label = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| FileError::Read {
        path: label.clone(),
        source,
    })?;
    parse_method(&text, &label)
}

/// The text of a method file for `spec`: one entry per joint variable for
/// every leg, then the legs that differ.
pub fn method_to_toml(spec: &MethodSpec) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "format = \"{FORMAT}\"");
    let _ = writeln!(s, "name = {:?}", spec.name);
    let _ = writeln!(s, "\n[device]\nkind = \"{}\"", spec.device.name());
    let _ = writeln!(s, "\n[joints]");
    for j in 0..3 {
        let _ = writeln!(s, "q{} = \"{}\"", j + 1, spec.joints[0][j].name());
    }
    for (i, leg) in spec.joints.iter().enumerate().skip(1) {
        for j in 0..3 {
            if leg[j] != spec.joints[0][j] {
                let _ = writeln!(s, "\"leg{}.q{}\" = \"{}\"", i + 1, j + 1, leg[j].name());
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::Method;

    #[test]
    fn built_in_tables_round_trip() {
        for m in [Method::M1, Method::M2, Method::M3] {
            let back = parse_method(&method_to_toml(&m.spec()), "m.toml").unwrap();
            assert_eq!(back.joints, m.spec().joints);
            assert_eq!(back.device, m.spec().device);
            assert_eq!(back.builtin, Some(m));
        }
    }

    #[test]
    fn overrides_and_errors() {
        let t = "format = \"hexcal-method/1\"\n[device]\nkind = \"none\"\n[joints]\nq1 = \"free\"\nq2 = \"free\"\nq3 = \"measured\"\n\"leg2.q1\" = \"constrained\"\n";
        let m = parse_method(t, "x.toml").unwrap();
        assert_eq!(m.joints[1][0], JointStatus::Constrained);
        assert_eq!(m.joints[0][0], JointStatus::Free);
        let bad = t.replace("\"leg2.q1\" = \"constrained\"", "q5 = \"measured\"");
        let e = parse_method(&bad, "x.toml").unwrap_err().to_string();
        assert!(
            e.starts_with("x.toml:8:") && e.contains("q4..q6 can only be"),
            "{e}"
        );
    }
}

/// A method given by name (`m1`, `m2`, `m2-distance`, `m3`) or by a method
/// file's path, as `--method` takes it.
pub fn method_by_name_or_file(value: &str) -> Result<MethodSpec, MethodChoiceError> {
    match value.parse::<crate::method::Method>() {
        Ok(m) => Ok(m.spec()),
        Err(_) if Path::new(value).exists() => Ok(read_method(Path::new(value))?),
        Err(e) => Err(MethodChoiceError::Unknown {
            name: e,
            value: value.to_string(),
        }),
    }
}

/// A method that is neither built in nor a readable method file.
#[derive(Debug, thiserror::Error)]
pub enum MethodChoiceError {
    /// Not a built-in name, and no such file.
    #[error("{name} (no file '{value}' exists either)")]
    Unknown {
        /// The name's error.
        name: crate::method::UnknownMethod,
        /// The value given.
        value: String,
    },
    /// The method file is wrong.
    #[error(transparent)]
    File(#[from] FileError),
}
