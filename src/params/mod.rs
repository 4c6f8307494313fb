//! The kinematic parameters of a Gough platform: the [`Geometry`] value, its
//! flat vector layout used by calibration, the stable parameter names
//! (`a1.x`, `ra3.ax`, `l2`, `theta5.1`, `rb0.az`, `t2.y`, ...) used in
//! files, reports and `--fix` / `--free` options ([`names`]), typed
//! parameter sets ([`set`]) and the checks of a usable geometry
//! ([`checks`]).
//!
//! Layout of the flat vector: six leg blocks of [`LEG_PARAMS`] values, the
//! twelve target-frame values (`a0, ra0, b0, rb0`), then three values per
//! target point `t_k` (a laser tracker's reflectors, in the platform frame).

pub mod amplitudes;
pub mod checks;
pub mod names;
pub mod set;

pub use checks::{degenerate, GeometryError};
pub use names::{
    param_index, param_info, param_kind, param_name, param_names, param_unit, ParamInfo, ParamKind,
    ParamSpace,
};
pub use set::{match_params, ParamSet, PatternError};

use nalgebra::Vector3;

/// Number of parameters of one leg in the flat vector.
pub const LEG_PARAMS: usize = 15;
/// Offset of the measurement-target parameters in the flat vector.
pub const TARGET_OFFSET: usize = 6 * LEG_PARAMS;
/// Number of parameters of a robot without target points (legs and the
/// two target frames). Target points, when present, follow.
pub const N_PARAMS: usize = TARGET_OFFSET + 12;
/// Offset of the first target point's coordinates.
pub const POINTS_OFFSET: usize = N_PARAMS;
/// Most target points a robot file may define.
pub const MAX_POINTS: usize = 16;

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

/// The measurement chain ("leg 0"): target frames on the base and
/// platform, and the target points a position-only device sees.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Target {
    /// Origin of target frame `a0` in `o`.
    pub a0: Vector3<f64>,
    /// Orientation of `a0` in `o` as `(az, ay, ax)`.
    pub ra0: Vector3<f64>,
    /// Origin of target frame `b0` in `c`.
    pub b0: Vector3<f64>,
    /// Orientation of `b0` in `c` as `(az, ay, ax)`.
    pub rb0: Vector3<f64>,
    /// Target points `t_k` fixed on the platform (laser-tracker
    /// reflectors), in the platform frame `c`.
    pub points: Vec<Vector3<f64>>,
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
/// [`names`]; its length is [`Geometry::space`]`.len()`.
pub type ParamVector = Vec<f64>;

fn put3(v: &mut [f64], at: usize, x: &Vector3<f64>) {
    v[at..at + 3].copy_from_slice(x.as_slice());
}

fn get3(v: &[f64], at: usize) -> Vector3<f64> {
    Vector3::new(v[at], v[at + 1], v[at + 2])
}

impl Leg {
    /// The leg's block of the flat vector.
    pub fn to_block(&self) -> [f64; LEG_PARAMS] {
        use leg_offset::*;
        let mut v = [0.0; LEG_PARAMS];
        put3(&mut v, A, &self.a);
        put3(&mut v, RA, &self.ra);
        put3(&mut v, B, &self.b);
        v[L] = self.l;
        v[GAIN] = self.gain;
        v[THETA1] = self.theta1;
        v[THETA2] = self.theta2;
        v[BETA] = self.beta;
        v[D] = self.d;
        v
    }

    /// A leg from its block of the flat vector.
    pub fn from_block(v: &[f64]) -> Leg {
        use leg_offset::*;
        Leg {
            a: get3(v, A),
            ra: get3(v, RA),
            b: get3(v, B),
            l: v[L],
            gain: v[GAIN],
            theta1: v[THETA1],
            theta2: v[THETA2],
            beta: v[BETA],
            d: v[D],
        }
    }
}

impl Geometry {
    /// The parameter space of this geometry (its number of target points).
    pub fn space(&self) -> ParamSpace {
        ParamSpace::new(self.target.points.len())
    }

    /// The flat vector of all named parameters.
    pub fn to_vector(&self) -> ParamVector {
        let mut v = vec![0.0; self.space().len()];
        for (i, leg) in self.legs.iter().enumerate() {
            v[i * LEG_PARAMS..(i + 1) * LEG_PARAMS].copy_from_slice(&leg.to_block());
        }
        let t = &self.target;
        put3(&mut v, TARGET_OFFSET + target_offset::A0, &t.a0);
        put3(&mut v, TARGET_OFFSET + target_offset::RA0, &t.ra0);
        put3(&mut v, TARGET_OFFSET + target_offset::B0, &t.b0);
        put3(&mut v, TARGET_OFFSET + target_offset::RB0, &t.rb0);
        for (k, p) in t.points.iter().enumerate() {
            put3(&mut v, POINTS_OFFSET + 3 * k, p);
        }
        v
    }

    /// The geometry of a flat vector (inverse of [`Geometry::to_vector`]):
    /// every value past the target frames is a target-point coordinate.
    pub fn from_vector(v: &[f64]) -> Geometry {
        assert!(
            v.len() >= N_PARAMS && (v.len() - N_PARAMS).is_multiple_of(3),
            "parameter vector of length {}",
            v.len()
        );
        let legs = std::array::from_fn(|i| Leg::from_block(&v[i * LEG_PARAMS..]));
        let target = Target {
            a0: get3(v, TARGET_OFFSET + target_offset::A0),
            ra0: get3(v, TARGET_OFFSET + target_offset::RA0),
            b0: get3(v, TARGET_OFFSET + target_offset::B0),
            rb0: get3(v, TARGET_OFFSET + target_offset::RB0),
            points: (0..(v.len() - N_PARAMS) / 3)
                .map(|k| get3(v, POINTS_OFFSET + 3 * k))
                .collect(),
        };
        Geometry { legs, target }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vector_round_trip_with_points() {
        let mut g = crate::robot::example_robot().geometry;
        g.target.points = vec![Vector3::new(1.0, 2.0, 3.0), Vector3::new(-4.0, 5.0, 6.5)];
        let v = g.to_vector();
        assert_eq!(v.len(), N_PARAMS + 6);
        assert_eq!(v[POINTS_OFFSET + 4], 5.0);
        assert_eq!(Geometry::from_vector(&v), g);
    }
}
