//! Checks that a geometry can be calibrated: distinct attachment points and
//! gauge points that define a frame.

use super::Geometry;
use nalgebra::Vector3;

/// Why a geometry cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GeometryError {
    /// Two legs share an attachment point.
    #[error("legs {first} and {second} have the same {letter} point (they coincide)")]
    Coincident {
        /// `a` (base) or `b` (platform).
        letter: char,
        /// First leg (1..6).
        first: usize,
        /// Second leg.
        second: usize,
    },
    /// `A1, A2, A3` (or `B1, B2, B3`) are collinear.
    #[error("{upper}1, {upper}2, {upper}3 are collinear: the gauge frame is not defined", upper = letter.to_ascii_uppercase())]
    Collinear {
        /// `a` (base) or `b` (platform).
        letter: char,
    },
    /// Two target points coincide.
    #[error("target points t{first} and t{second} coincide")]
    CoincidentPoints {
        /// First point (1-based).
        first: usize,
        /// Second point.
        second: usize,
    },
}

fn check_points(letter: char, pts: &[Vector3<f64>; 6]) -> Result<(), GeometryError> {
    for i in 0..6 {
        for j in i + 1..6 {
            if (pts[i] - pts[j]).norm() < 1e-6 {
                return Err(GeometryError::Coincident {
                    letter,
                    first: i + 1,
                    second: j + 1,
                });
            }
        }
    }
    let (u, v) = (pts[1] - pts[0], pts[2] - pts[0]);
    if u.cross(&v).norm() <= 1e-9 * u.norm() * v.norm() {
        return Err(GeometryError::Collinear { letter });
    }
    Ok(())
}

/// The first reason the geometry is not usable: two legs sharing an
/// attachment point, `A1, A2, A3` (or `B1, B2, B3`) collinear so that no
/// gauge frame is defined, or two target points at the same place.
pub fn degenerate(g: &Geometry) -> Result<(), GeometryError> {
    check_points('a', &std::array::from_fn(|i| g.legs[i].a))?;
    check_points('b', &std::array::from_fn(|i| g.legs[i].b))?;
    let p = &g.target.points;
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            if (p[i] - p[j]).norm() < 1e-6 {
                return Err(GeometryError::CoincidentPoints {
                    first: i + 1,
                    second: j + 1,
                });
            }
        }
    }
    Ok(())
}
