//! Stable parameter names, units and kinds, and the [`ParamSpace`] of one
//! robot (its number of target points decides its length).

use super::{leg_offset, Unit, LEG_PARAMS, MAX_POINTS, N_PARAMS, POINTS_OFFSET};
use std::sync::OnceLock;

/// What a parameter describes, independent of its leg or point number.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ParamKind {
    /// `a_i`: U-joint centre in the base frame.
    A,
    /// `ra_i`: leg-frame orientation.
    Ra,
    /// `b_i`: spherical-joint centre in the platform frame.
    B,
    /// `l_i`: leg-sensor offset.
    L,
    /// `gain_i`: leg-sensor gain.
    Gain,
    /// `theta_i.1`: first encoder offset.
    Theta1,
    /// `theta_i.2`: second encoder offset.
    Theta2,
    /// `beta_i`: U-joint axis angle defect.
    Beta,
    /// `d_i`: U-joint axis distance.
    D,
    /// `a0`: device frame origin on the base.
    A0,
    /// `ra0`: device frame orientation on the base.
    Ra0,
    /// `b0`: target frame origin on the platform.
    B0,
    /// `rb0`: target frame orientation on the platform.
    Rb0,
    /// `t_k`: a target point on the platform.
    Point,
}

impl ParamKind {
    /// Whether this is one of a leg's parameters.
    pub fn is_leg(self) -> bool {
        (self as usize) <= (ParamKind::D as usize)
    }

    /// Whether this is a U-joint defect (`beta_i`, `d_i`).
    pub fn is_ujoint_defect(self) -> bool {
        matches!(self, ParamKind::Beta | ParamKind::D)
    }

    /// Whether this belongs to the measurement chain (target frames or points).
    pub fn is_target(self) -> bool {
        !self.is_leg()
    }
}

/// Kind, number and component of one parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParamInfo {
    /// What it describes.
    pub kind: ParamKind,
    /// Leg number 1..6, point number 1..K, or 0 for the target frames.
    pub number: usize,
    /// Component 0..2 of a 3-vector (0 for scalars).
    pub component: usize,
    /// Unit.
    pub unit: Unit,
}

struct NameTable {
    names: Vec<String>,
    info: Vec<ParamInfo>,
}

const LEG_TABLE: [(ParamKind, &str, Unit); LEG_PARAMS] = [
    (ParamKind::A, "x", Unit::Mm),
    (ParamKind::A, "y", Unit::Mm),
    (ParamKind::A, "z", Unit::Mm),
    (ParamKind::Ra, "az", Unit::Deg),
    (ParamKind::Ra, "ay", Unit::Deg),
    (ParamKind::Ra, "ax", Unit::Deg),
    (ParamKind::B, "x", Unit::Mm),
    (ParamKind::B, "y", Unit::Mm),
    (ParamKind::B, "z", Unit::Mm),
    (ParamKind::L, "", Unit::Mm),
    (ParamKind::Gain, "", Unit::One),
    (ParamKind::Theta1, "1", Unit::Deg),
    (ParamKind::Theta2, "2", Unit::Deg),
    (ParamKind::Beta, "", Unit::Deg),
    (ParamKind::D, "", Unit::Mm),
];

fn leg_name(kind: ParamKind, leg: usize, comp: &str) -> String {
    let stem = match kind {
        ParamKind::A => "a",
        ParamKind::Ra => "ra",
        ParamKind::B => "b",
        ParamKind::L => "l",
        ParamKind::Gain => "gain",
        ParamKind::Theta1 | ParamKind::Theta2 => "theta",
        ParamKind::Beta => "beta",
        _ => "d",
    };
    if comp.is_empty() {
        format!("{stem}{leg}")
    } else {
        format!("{stem}{leg}.{comp}")
    }
}

fn table() -> &'static NameTable {
    static TABLE: OnceLock<NameTable> = OnceLock::new();
    TABLE.get_or_init(|| {
        let mut names = Vec::new();
        let mut info = Vec::new();
        for leg in 1..=6 {
            for (k, &(kind, comp, unit)) in LEG_TABLE.iter().enumerate() {
                names.push(leg_name(kind, leg, comp));
                info.push(ParamInfo {
                    kind,
                    number: leg,
                    // a, ra and b are 3-vectors; the rest are scalars.
                    component: if k < leg_offset::L { k % 3 } else { 0 },
                    unit,
                });
            }
        }
        for (kind, stem, unit) in [
            (ParamKind::A0, "a0", Unit::Mm),
            (ParamKind::Ra0, "ra0", Unit::Deg),
            (ParamKind::B0, "b0", Unit::Mm),
            (ParamKind::Rb0, "rb0", Unit::Deg),
        ] {
            let comps = if unit == Unit::Mm {
                ["x", "y", "z"]
            } else {
                ["az", "ay", "ax"]
            };
            for (c, comp) in comps.iter().enumerate() {
                names.push(format!("{stem}.{comp}"));
                info.push(ParamInfo {
                    kind,
                    number: 0,
                    component: c,
                    unit,
                });
            }
        }
        for k in 1..=MAX_POINTS {
            for (c, comp) in ["x", "y", "z"].iter().enumerate() {
                names.push(format!("t{k}.{comp}"));
                info.push(ParamInfo {
                    kind: ParamKind::Point,
                    number: k,
                    component: c,
                    unit: Unit::Mm,
                });
            }
        }
        NameTable { names, info }
    })
}

/// Stable name of parameter `index` of the flat vector.
pub fn param_name(index: usize) -> &'static str {
    &table().names[index]
}

/// Unit of parameter `index`.
pub fn param_unit(index: usize) -> Unit {
    table().info[index].unit
}

/// Kind of parameter `index`.
pub fn param_kind(index: usize) -> ParamKind {
    table().info[index].kind
}

/// Kind, number and component of parameter `index`.
pub fn param_info(index: usize) -> ParamInfo {
    table().info[index]
}

/// Index of a parameter name (target points included), if it is one.
pub fn param_index(name: &str) -> Option<usize> {
    table().names.iter().position(|n| n == name)
}

/// The names of the parameters of a robot without target points, in
/// vector order.
pub fn param_names() -> &'static [String] {
    &table().names[..N_PARAMS]
}

/// The parameters of one robot: the legs, the target frames and its
/// `points` target points.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParamSpace {
    points: usize,
}

impl ParamSpace {
    /// The space of a robot with `points` target points (at most
    /// [`MAX_POINTS`]).
    pub fn new(points: usize) -> ParamSpace {
        assert!(points <= MAX_POINTS, "{points} target points");
        ParamSpace { points }
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        POINTS_OFFSET + 3 * self.points
    }

    /// Always false: a space has at least the leg parameters.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Number of target points.
    pub fn points(&self) -> usize {
        self.points
    }

    /// The names in vector order.
    pub fn names(&self) -> &'static [String] {
        &table().names[..self.len()]
    }

    /// Index of a name in this space.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.names().iter().position(|n| n == name)
    }

    /// Indices of the parameters of one kind.
    pub fn of_kind(&self, kind: ParamKind) -> Vec<usize> {
        (0..self.len()).filter(|&i| param_kind(i) == kind).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_indexed() {
        let space = ParamSpace::new(3);
        let names = space.names();
        assert_eq!(names.len(), N_PARAMS + 9);
        for (i, n) in names.iter().enumerate() {
            assert_eq!(param_index(n), Some(i));
        }
        assert_eq!(param_index("ra3.ax"), Some(2 * LEG_PARAMS + 5));
        assert_eq!(param_index("theta5.2"), Some(4 * LEG_PARAMS + 12));
        assert_eq!(param_index("rb0.ax"), Some(N_PARAMS - 1));
        assert_eq!(param_index("t2.y"), Some(POINTS_OFFSET + 4));
        assert_eq!(param_kind(POINTS_OFFSET + 4), ParamKind::Point);
        assert_eq!(param_info(2 * LEG_PARAMS + 7).number, 3);
        assert_eq!(param_info(2 * LEG_PARAMS + 7).component, 1);
        assert!(ParamKind::D.is_leg() && !ParamKind::A0.is_leg());
    }
}
