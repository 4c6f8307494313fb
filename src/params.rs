//! The kinematic parameters of a Gough platform: the [`Geometry`] value, its
//! flat vector layout used by calibration, and the stable parameter names
//! (`a1.x`, `ra3.ax`, `l2`, `theta5.1`, `rb0.az`, ...) used in files,
//! reports and `--fix` / `--free` options.

use nalgebra::Vector3;
use std::sync::OnceLock;

/// Number of parameters of one leg in the flat vector.
pub const LEG_PARAMS: usize = 15;
/// Offset of the measurement-target parameters in the flat vector.
pub const TARGET_OFFSET: usize = 6 * LEG_PARAMS;
/// Total number of named parameters.
pub const N_PARAMS: usize = TARGET_OFFSET + 12;

/// Offsets of the leg parameters inside one leg's block of the flat vector.
pub mod leg_offset {
    /// `a_i` (3).
    pub const A: usize = 0;
    /// `ra_i` as `(az, ay, ax)` (3).
    pub const RA: usize = 3;
    /// `b_i` (3).
    pub const B: usize = 6;
    /// Leg-sensor offset `l_i`.
    pub const L: usize = 9;
    /// Leg-sensor gain.
    pub const GAIN: usize = 10;
    /// Encoder offset of the first U-joint axis.
    pub const THETA1: usize = 11;
    /// Encoder offset of the second U-joint axis.
    pub const THETA2: usize = 12;
    /// U-joint axis angle defect.
    pub const BETA: usize = 13;
    /// U-joint axis distance.
    pub const D: usize = 14;
}

/// Offsets of the target parameters relative to [`TARGET_OFFSET`].
pub mod target_offset {
    /// `a0` (3).
    pub const A0: usize = 0;
    /// `ra0` (3).
    pub const RA0: usize = 3;
    /// `b0` (3).
    pub const B0: usize = 6;
    /// `rb0` (3).
    pub const RB0: usize = 9;
}

/// Physical unit of a parameter as written in files (angles are radians
/// inside the code and degrees in files).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Unit {
    /// Millimetres.
    #[serde(rename = "mm")]
    Mm,
    /// Degrees in files, radians in memory.
    #[serde(rename = "deg")]
    Deg,
    /// Dimensionless (a sensor gain).
    #[serde(rename = "1")]
    One,
}

impl Unit {
    /// Factor from internal value to file value.
    pub fn to_file(self) -> f64 {
        match self {
            Unit::Deg => 180.0 / std::f64::consts::PI,
            _ => 1.0,
        }
    }
    /// Symbol used in reports.
    pub fn symbol(self) -> &'static str {
        match self {
            Unit::Mm => "mm",
            Unit::Deg => "deg",
            Unit::One => "",
        }
    }
}

/// One leg's parameters (internal units: mm, rad).
#[derive(Clone, Debug, PartialEq)]
pub struct Leg {
    /// Origin `A_i` of the leg frame in the base frame.
    pub a: Vector3<f64>,
    /// Leg-frame orientation `(az, ay, ax)`: `Ra_i = Rz Ry Rx`.
    pub ra: Vector3<f64>,
    /// Spherical-joint centre `B_i` in the platform frame.
    pub b: Vector3<f64>,
    /// Leg-sensor offset: `q_i3 = gain * L_i + l`.
    pub l: f64,
    /// Leg-sensor gain.
    pub gain: f64,
    /// First U-joint encoder offset: `q_i1 = phi_i1 + theta1`.
    pub theta1: f64,
    /// Second U-joint encoder offset: `q_i2 = phi_i2 + theta2`.
    pub theta2: f64,
    /// U-joint axis angle defect (axes at `pi/2 + beta`).
    pub beta: f64,
    /// Distance between the U-joint axes.
    pub d: f64,
}

/// The measurement chain ("leg 0"): target frames on the base and platform.
#[derive(Clone, Debug, PartialEq)]
pub struct Target {
    /// Origin of target frame `a0` in `o`.
    pub a0: Vector3<f64>,
    /// Orientation of `a0` in `o` as `(az, ay, ax)`.
    pub ra0: Vector3<f64>,
    /// Origin of target frame `b0` in `c`.
    pub b0: Vector3<f64>,
    /// Orientation of `b0` in `c` as `(az, ay, ax)`.
    pub rb0: Vector3<f64>,
}

impl Default for Target {
    fn default() -> Self {
        Target {
            a0: Vector3::zeros(),
            ra0: Vector3::zeros(),
            b0: Vector3::zeros(),
            rb0: Vector3::zeros(),
        }
    }
}

/// The complete kinematic parameter set of one robot.
#[derive(Clone, Debug, PartialEq)]
pub struct Geometry {
    /// Legs 1..6 in order.
    pub legs: [Leg; 6],
    /// Measurement targets.
    pub target: Target,
}

/// The flat parameter vector (internal units), indexed as described in
/// [`param_name`].
pub type ParamVector = [f64; N_PARAMS];

fn put3(v: &mut [f64], at: usize, x: &Vector3<f64>) {
    v[at..at + 3].copy_from_slice(x.as_slice());
}

fn get3(v: &[f64], at: usize) -> Vector3<f64> {
    Vector3::new(v[at], v[at + 1], v[at + 2])
}

impl Geometry {
    /// The flat vector of all named parameters.
    pub fn to_vector(&self) -> ParamVector {
        use leg_offset::*;
        let mut v = [0.0; N_PARAMS];
        for (i, leg) in self.legs.iter().enumerate() {
            let o = i * LEG_PARAMS;
            put3(&mut v, o + A, &leg.a);
            put3(&mut v, o + RA, &leg.ra);
            put3(&mut v, o + B, &leg.b);
            v[o + L] = leg.l;
            v[o + GAIN] = leg.gain;
            v[o + THETA1] = leg.theta1;
            v[o + THETA2] = leg.theta2;
            v[o + BETA] = leg.beta;
            v[o + D] = leg.d;
        }
        let t = &self.target;
        put3(&mut v, TARGET_OFFSET + target_offset::A0, &t.a0);
        put3(&mut v, TARGET_OFFSET + target_offset::RA0, &t.ra0);
        put3(&mut v, TARGET_OFFSET + target_offset::B0, &t.b0);
        put3(&mut v, TARGET_OFFSET + target_offset::RB0, &t.rb0);
        v
    }

    /// The geometry of a flat vector (inverse of [`Geometry::to_vector`]).
    pub fn from_vector(v: &[f64]) -> Geometry {
        use leg_offset::*;
        assert!(v.len() >= N_PARAMS, "parameter vector too short");
        let legs = std::array::from_fn(|i| {
            let o = i * LEG_PARAMS;
            Leg {
                a: get3(v, o + A),
                ra: get3(v, o + RA),
                b: get3(v, o + B),
                l: v[o + L],
                gain: v[o + GAIN],
                theta1: v[o + THETA1],
                theta2: v[o + THETA2],
                beta: v[o + BETA],
                d: v[o + D],
            }
        });
        let target = Target {
            a0: get3(v, TARGET_OFFSET + target_offset::A0),
            ra0: get3(v, TARGET_OFFSET + target_offset::RA0),
            b0: get3(v, TARGET_OFFSET + target_offset::B0),
            rb0: get3(v, TARGET_OFFSET + target_offset::RB0),
        };
        Geometry { legs, target }
    }
}

struct NameTable {
    names: Vec<String>,
    units: Vec<Unit>,
}

fn table() -> &'static NameTable {
    static TABLE: OnceLock<NameTable> = OnceLock::new();
    TABLE.get_or_init(|| {
        let mut names = Vec::with_capacity(N_PARAMS);
        let mut units = Vec::with_capacity(N_PARAMS);
        for i in 1..=6 {
            for (n, u) in [
                (format!("a{i}.x"), Unit::Mm),
                (format!("a{i}.y"), Unit::Mm),
                (format!("a{i}.z"), Unit::Mm),
                (format!("ra{i}.az"), Unit::Deg),
                (format!("ra{i}.ay"), Unit::Deg),
                (format!("ra{i}.ax"), Unit::Deg),
                (format!("b{i}.x"), Unit::Mm),
                (format!("b{i}.y"), Unit::Mm),
                (format!("b{i}.z"), Unit::Mm),
                (format!("l{i}"), Unit::Mm),
                (format!("gain{i}"), Unit::One),
                (format!("theta{i}.1"), Unit::Deg),
                (format!("theta{i}.2"), Unit::Deg),
                (format!("beta{i}"), Unit::Deg),
                (format!("d{i}"), Unit::Mm),
            ] {
                names.push(n);
                units.push(u);
            }
        }
        for (p, u) in [
            ("a0", Unit::Mm),
            ("ra0", Unit::Deg),
            ("b0", Unit::Mm),
            ("rb0", Unit::Deg),
        ] {
            let comps = if u == Unit::Mm {
                ["x", "y", "z"]
            } else {
                ["az", "ay", "ax"]
            };
            for c in comps {
                names.push(format!("{p}.{c}"));
                units.push(u);
            }
        }
        NameTable { names, units }
    })
}

/// Stable name of parameter `index` of the flat vector.
pub fn param_name(index: usize) -> &'static str {
    &table().names[index]
}

/// Unit of parameter `index`.
pub fn param_unit(index: usize) -> Unit {
    table().units[index]
}

/// Index of a parameter name, if it is one.
pub fn param_index(name: &str) -> Option<usize> {
    table().names.iter().position(|n| n == name)
}

/// All parameter names in vector order.
pub fn param_names() -> &'static [String] {
    &table().names
}

/// A design tolerance, used as a prior standard deviation.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Tolerance {
    /// In the parameter's file unit (mm, deg, or 1 for gains).
    Absolute(f64),
    /// A fraction of the parameter's file value (`"10%"` is 0.1).
    Relative(f64),
}

/// A parameter pattern that matched no parameter name, or was malformed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PatternError {
    /// The pattern names no parameter.
    #[error("'{pattern}' matches no parameter name (names look like a1.x, ra3.ax, b6.z, l2, gain4, theta5.1, beta1, d1, a0.y, ra0.az, b0.z, rb0.ax)")]
    NoMatch {
        /// The pattern as given.
        pattern: String,
    },
    /// The glob could not be parsed.
    #[error("'{pattern}' is not a valid glob pattern: {reason}")]
    Invalid {
        /// The pattern as given.
        pattern: String,
        /// Why the glob parser refused it.
        reason: String,
    },
}

/// Indices of the parameters whose names match a glob pattern (`a*.z`,
/// `theta*.1`, `gain?`, or a plain name). A pattern matching nothing is an
/// error, so that a typo never passes silently.
pub fn match_params(pattern: &str) -> Result<Vec<usize>, PatternError> {
    let glob = globset::GlobBuilder::new(pattern)
        .literal_separator(false)
        .build()
        .map_err(|e| PatternError::Invalid {
            pattern: pattern.to_string(),
            reason: e.kind().to_string(),
        })?
        .compile_matcher();
    let found: Vec<usize> = param_names()
        .iter()
        .enumerate()
        .filter(|(_, n)| glob.is_match(n.as_str()))
        .map(|(i, _)| i)
        .collect();
    if found.is_empty() {
        return Err(PatternError::NoMatch {
            pattern: pattern.to_string(),
        });
    }
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_indexed() {
        let names = param_names();
        assert_eq!(names.len(), N_PARAMS);
        for (i, n) in names.iter().enumerate() {
            assert_eq!(param_index(n), Some(i));
        }
        assert_eq!(param_index("ra3.ax"), Some(2 * LEG_PARAMS + 5));
        assert_eq!(param_index("theta5.2"), Some(4 * LEG_PARAMS + 12));
        assert_eq!(param_index("rb0.ax"), Some(N_PARAMS - 1));
    }

    #[test]
    fn globs_match_expected_sets() {
        assert_eq!(match_params("a*.z").unwrap().len(), 7);
        assert_eq!(match_params("theta*.1").unwrap().len(), 6);
        assert_eq!(match_params("gain*").unwrap().len(), 6);
        assert_eq!(match_params("l2").unwrap(), vec![LEG_PARAMS + 9]);
        assert!(matches!(
            match_params("L7"),
            Err(PatternError::NoMatch { .. })
        ));
    }
}
