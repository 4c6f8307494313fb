//! The gauge (frame convention) and the calibration unknowns.
//!
//! The base frame `o` and platform frame `c` are arbitrary, so 6 + 6
//! coordinates must be fixed. hexcal fixes them as docs/model.md (the
//! gauge) prescribes, for any design frame: `A1` keeps its nominal position, `A2`
//! moves only along the nominal line `A1 A2`, `A3` only within the nominal
//! plane `A1 A2 A3` (0 + 1 + 2 free coordinates instead of 9); likewise
//! `B1, B2, B3`. The unknowns are therefore coordinates `z` along fixed
//! directions of the parameter vector: `P(z) = P_file + sum_k z_k dir_k`.

use crate::params::{
    leg_offset, param_name, param_unit, Geometry, ParamVector, LEG_PARAMS, POINTS_OFFSET,
};
use crate::robot::Pose;
use crate::rotation::{euler, euler_angles};
use nalgebra::{Matrix3, Vector3};

/// One calibration unknown: a direction in parameter space.
#[derive(Clone, Debug)]
pub struct Coordinate {
    /// Human-readable name (a parameter name, or a gauge direction such as
    /// `a3 in plane A1A2A3 (along A1A2)`).
    pub label: String,
    /// `(parameter index, weight)` pairs of the direction.
    pub components: Vec<(usize, f64)>,
    /// Internal-to-file unit factor for reporting (1 for mm, 180/pi for deg).
    pub to_file: f64,
}

impl Coordinate {
    /// The parameter block the coordinate moves (a gauge direction stays
    /// within one attachment point).
    pub fn block(&self) -> crate::calib::blocks::ParamBlock {
        crate::calib::blocks::ParamBlock::of_param(self.components[0].0)
    }
}

/// How a parameter takes part in a calibration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ParamRole {
    /// Held at its file value.
    Fixed,
    /// A calibration unknown of its own.
    Identified,
    /// Moves only along the gauge line or plane (`a2`, `a3`, `b2`, `b3`).
    Gauge,
    /// Held by the gauge at its file value (`a1`, `b1`, and the gauge
    /// components of `a2`, `a3`, `b2`, `b3`).
    GaugeFixed,
}

/// A gauge point: offset of its `x` in the flat vector, and its free
/// directions with their labels.
type GaugePoint = (usize, Vec<(String, Vector3<f64>)>);

/// Three points that fix a side's frame: the first held, the second
/// moving along the line through the first two, the third in their plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GaugePoints {
    /// Offsets of the three points' `x` in the flat vector.
    pub offsets: [usize; 3],
    /// The letter of their names (`a`, `b`, `t`).
    pub letter: &'static str,
}

impl GaugePoints {
    /// The base joints `A1..A3`: the documented base gauge.
    pub const BASE_JOINTS: GaugePoints = GaugePoints {
        offsets: [
            leg_offset::A,
            LEG_PARAMS + leg_offset::A,
            2 * LEG_PARAMS + leg_offset::A,
        ],
        letter: "a",
    };
    /// The platform joints `B1..B3`: the documented platform gauge.
    pub const PLATFORM_JOINTS: GaugePoints = GaugePoints {
        offsets: [
            leg_offset::B,
            LEG_PARAMS + leg_offset::B,
            2 * LEG_PARAMS + leg_offset::B,
        ],
        letter: "b",
    };
    /// The target points `t1..t3` (a points device with three or more).
    pub const TARGET_POINTS: GaugePoints = GaugePoints {
        offsets: [POINTS_OFFSET, POINTS_OFFSET + 3, POINTS_OFFSET + 6],
        letter: "t",
    };

    /// The frame the three points of `v` define: origin at the first,
    /// `x` towards the second, `y` in their plane.
    pub fn frame(&self, v: &[f64]) -> Pose {
        let at = |o: usize| Vector3::new(v[o], v[o + 1], v[o + 2]);
        let [o1, o2, o3] = self.offsets;
        let (e1, e2) = gauge_axes(&at(o1), &at(o2), &at(o3));
        Pose {
            r: Matrix3::from_columns(&[e1, e2, e1.cross(&e2)]),
            p: at(o1),
        }
    }

    /// The three points' free directions in `base`, labelled.
    fn directions(&self, base: &ParamVector) -> [GaugePoint; 3] {
        let r = self.frame(base).r;
        let (e1, e2) = (r.column(0).into_owned(), r.column(1).into_owned());
        let [o1, o2, o3] = self.offsets;
        let letter = self.letter;
        let up = letter.to_uppercase();
        let line = format!("{up}1{up}2");
        [
            (o1, vec![]),
            (o2, vec![(format!("{letter}2 along {line}"), e1)]),
            (
                o3,
                vec![
                    (format!("{letter}3 along {line}"), e1),
                    (
                        format!("{letter}3 in plane {line}{up}3, normal to {line}"),
                        e2,
                    ),
                ],
            ),
        ]
    }
}

/// The calibration unknowns of one problem.
#[derive(Clone, Debug)]
pub struct Parametrisation {
    /// Parameter values at `z = 0` (the start robot).
    pub base: ParamVector,
    /// The unknowns.
    pub coords: Vec<Coordinate>,
    /// Role of every named parameter.
    pub roles: Vec<ParamRole>,
}

/// The coordinates of the gauge point at offset `o` moving along `dirs`
/// (where all three of its components are free), and its roles.
fn gauge_coordinates(
    o: usize,
    dirs: Vec<(String, Vector3<f64>)>,
    free: &[bool],
    roles: &mut [ParamRole],
    coords: &mut Vec<Coordinate>,
) {
    let all_free = (0..3).all(|k| free[o + k]);
    for k in 0..3 {
        roles[o + k] = if free[o + k] {
            ParamRole::GaugeFixed
        } else {
            ParamRole::Fixed
        };
    }
    if !all_free || dirs.is_empty() {
        return;
    }
    for k in 0..3 {
        roles[o + k] = ParamRole::Gauge;
    }
    for (label, e) in dirs {
        coords.push(Coordinate {
            label,
            components: (0..3)
                .map(|k| (o + k, e[k]))
                .filter(|(_, w)| *w != 0.0)
                .collect(),
            to_file: 1.0,
        });
    }
    // A component no gauge direction moves (b3.z of a planar platform)
    // is held by the gauge.
    for k in 0..3 {
        if !coords
            .iter()
            .any(|c| c.components.iter().any(|&(i, _)| i == o + k))
        {
            roles[o + k] = ParamRole::GaugeFixed;
        }
    }
}

/// Orthonormal gauge axes `(e1, e2)` of three points: `e1` along `P1 P2`,
/// `e2` in the plane `P1 P2 P3`, normal to `e1`.
fn gauge_axes(
    p1: &Vector3<f64>,
    p2: &Vector3<f64>,
    p3: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let e1 = (p2 - p1).normalize();
    let t = p3 - p1;
    let e2 = (t - e1 * e1.dot(&t)).normalize();
    (e1, e2)
}

impl Parametrisation {
    /// Unknowns for the parameters marked `free`, in the gauge of `start`
    /// (whose `A1..A3`, `B1..B3` define the gauge line and plane). A gauge
    /// point moves only if all three of its coordinates are free.
    pub fn new(start: &Geometry, free: &[bool]) -> Parametrisation {
        Self::with_gauge(
            start,
            free,
            &[GaugePoints::BASE_JOINTS, GaugePoints::PLATFORM_JOINTS],
        )
    }

    /// [`Self::new`] with the gauge fixed by the point triples `gauges`
    /// instead; a side without one has its points free like any other
    /// parameter (its frame is then held by the caller, for example at
    /// the device frame).
    pub fn with_gauge(start: &Geometry, free: &[bool], gauges: &[GaugePoints]) -> Parametrisation {
        let base = start.to_vector();
        let n = base.len();
        assert_eq!(free.len(), n, "one flag per parameter");
        let mut roles = vec![ParamRole::Fixed; n];
        let gauge_dirs: Vec<GaugePoint> = gauges.iter().flat_map(|g| g.directions(&base)).collect();
        let mut gauge_param = vec![false; n];
        for (o, _) in &gauge_dirs {
            (0..3).for_each(|k| gauge_param[o + k] = true);
        }
        let mut coords = Vec::new();
        for idx in (0..n).filter(|&i| free[i] && !gauge_param[i]) {
            roles[idx] = ParamRole::Identified;
            coords.push(Coordinate {
                label: param_name(idx).to_string(),
                components: vec![(idx, 1.0)],
                to_file: param_unit(idx).to_file(),
            });
        }
        // Gauge coordinates after the others, in leg order.
        for (o, dirs) in gauge_dirs {
            gauge_coordinates(o, dirs, free, &mut roles, &mut coords);
        }
        Parametrisation {
            base,
            coords,
            roles,
        }
    }

    /// Parameters at unknowns `z` (one value per coordinate).
    pub fn params(&self, z: &[f64]) -> ParamVector {
        let mut v = self.base.clone();
        for (c, &zk) in self.coords.iter().zip(z) {
            for &(i, w) in &c.components {
                v[i] += w * zk;
            }
        }
        v
    }

    /// Unknowns reproducing `target` as closely as possible (exact when
    /// `target` differs from the base only along the coordinates).
    pub fn coordinates_of(&self, target: &ParamVector) -> Vec<f64> {
        self.coords
            .iter()
            .map(|c| {
                let (mut num, mut den) = (0.0, 0.0);
                for &(i, w) in &c.components {
                    num += w * (target[i] - self.base[i]);
                    den += w * w;
                }
                num / den
            })
            .collect()
    }
}

/// The rigid moves `(base, platform)` that put a robot into the gauge of
/// `nominal`: base points map as `x -> base * x`, platform points as
/// `b -> platform * b`, and platform poses as `base * pose * platform^-1`.
pub fn gauge_transforms(g: &Geometry, nominal: &Geometry) -> (Pose, Pose) {
    let (v, n) = (g.to_vector(), nominal.to_vector());
    let mover = |points: GaugePoints| points.frame(&n).compose(&points.frame(&v).inverse());
    (
        mover(GaugePoints::BASE_JOINTS),
        mover(GaugePoints::PLATFORM_JOINTS),
    )
}

/// The same robot described in the gauge of `nominal`: base and platform
/// frames moved (rigidly) so that `A1` is at the nominal `A1`, `A2` on the
/// nominal line `A1 A2`, `A3` in the nominal plane, and likewise for `B`.
/// Every reading (leg, encoder, device) is unchanged by this move.
pub fn to_gauge(g: &Geometry, nominal: &Geometry) -> Geometry {
    let (tb, tp) = gauge_transforms(g, nominal);
    moved_rigidly(g, &tb, &tp)
}

/// `g` with its base side (`a_i`, `Ra_i`, `a0`, `Ra0`) moved by `tb` and
/// its platform side (`b_i`, `b0`, `Rb0`, the target points) by `tp`:
/// the same robot in other frames, every reading unchanged.
pub fn moved_rigidly(g: &Geometry, tb: &Pose, tp: &Pose) -> Geometry {
    let map = |t: &Pose, x: &Vector3<f64>| t.p + t.r * x;
    let mut out = g.clone();
    for leg in &mut out.legs {
        leg.a = map(tb, &leg.a);
        leg.ra = euler_angles(&(tb.r * euler(&leg.ra)));
        leg.b = map(tp, &leg.b);
    }
    out.target.a0 = map(tb, &g.target.a0);
    out.target.ra0 = euler_angles(&(tb.r * euler(&g.target.ra0)));
    out.target.b0 = map(tp, &g.target.b0);
    out.target.rb0 = euler_angles(&(tp.r * euler(&g.target.rb0)));
    for (t, src) in out.target.points.iter_mut().zip(&g.target.points) {
        *t = map(tp, src);
    }
    out
}
