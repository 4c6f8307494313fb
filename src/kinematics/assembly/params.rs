//! The geometry of the point model in the homotopy's units: the base and
//! platform points centred on their centroids and divided by one length,
//! so that every coefficient is of order one whatever the robot's size.

use super::study::{LegQuadric, C};
use nalgebra::Vector3;

/// Base points, platform points and squared leg lengths (complex, so that
/// the start system is one too).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Params {
    /// Base points `X_i`.
    pub base: [[C; 3]; 6],
    /// Platform points `x_i`.
    pub platform: [[C; 3]; 6],
    /// Squared lengths `L_i²`.
    pub len2: [C; 6],
}

impl Params {
    /// The six leg quadrics.
    pub fn quadrics(&self) -> [LegQuadric; 6] {
        std::array::from_fn(|i| LegQuadric::new(&self.base[i], &self.platform[i], self.len2[i]))
    }

    /// The point halfway to `other`.
    pub fn midpoint(&self, other: &Params) -> Params {
        let mid3 = |a: &[[C; 3]; 6], b: &[[C; 3]; 6]| {
            std::array::from_fn(|i| std::array::from_fn(|k| (a[i][k] + b[i][k]) * 0.5))
        };
        Params {
            base: mid3(&self.base, &other.base),
            platform: mid3(&self.platform, &other.platform),
            len2: std::array::from_fn(|i| (self.len2[i] + other.len2[i]) * 0.5),
        }
    }
}

/// A real point-model geometry in the homotopy's units, with the map back.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Normalised {
    /// The geometry in the homotopy's units.
    pub params: Params,
    /// The unit length (model units).
    pub unit: f64,
    /// The base points' centroid.
    pub base_centre: Vector3<f64>,
    /// The platform points' centroid.
    pub platform_centre: Vector3<f64>,
}

fn centroid(p: &[Vector3<f64>; 6]) -> Vector3<f64> {
    p.iter().sum::<Vector3<f64>>() / 6.0
}

fn complex(v: &Vector3<f64>) -> [C; 3] {
    [v.x, v.y, v.z].map(|x| C::new(x, 0.0))
}

impl Normalised {
    /// Normalise a geometry and its leg lengths, or `None` where the
    /// unit length would be zero or not finite.
    pub fn new(
        base: &[Vector3<f64>; 6],
        platform: &[Vector3<f64>; 6],
        lengths: &[f64; 6],
    ) -> Option<Normalised> {
        let (cb, cp) = (centroid(base), centroid(platform));
        let spread = |p: &[Vector3<f64>; 6], c: &Vector3<f64>| {
            p.iter().map(|x| (x - c).norm()).fold(0.0, f64::max)
        };
        let unit = spread(base, &cb)
            .max(spread(platform, &cp))
            .max(lengths.iter().fold(0.0, |m, l| m.max(l.abs())));
        if !(unit > 0.0 && unit.is_finite()) {
            return None;
        }
        let params = Params {
            base: std::array::from_fn(|i| complex(&((base[i] - cb) / unit))),
            platform: std::array::from_fn(|i| complex(&((platform[i] - cp) / unit))),
            len2: lengths.map(|l| C::new((l / unit).powi(2), 0.0)),
        };
        Some(Normalised {
            params,
            unit,
            base_centre: cb,
            platform_centre: cp,
        })
    }

    /// The translation in model units of a motion `(r, t)` in the
    /// homotopy's units: `|R x_n + t_n − X_n| = L_n` becomes
    /// `|R x + t − X| = L` with `t = unit t_n − R c_p + c_b`.
    pub fn translation(&self, r: &nalgebra::Matrix3<f64>, t: &Vector3<f64>) -> Vector3<f64> {
        t * self.unit - r * self.platform_centre + self.base_centre
    }
}
