//! Every assembly mode: all forward-kinematics solutions of the point model
//! (each leg a distance between a base point and a platform point) by a
//! parameter homotopy in Study coordinates from a generic complex geometry
//! solved once (its 40 roots, module `start`), each root polished and
//! certified by Smale's alpha test (docs/model.md, "Every assembly mode").

mod certify;
mod homotopy;
mod lu;
mod modes;
mod params;
#[cfg(test)]
pub(crate) mod reference;
mod start;
mod study;
#[cfg(test)]
mod tests;
mod track;

use crate::robot::Pose;
use certify::{alpha_test, polish, Certified};
use homotopy::{norm, split, Homotopy};
pub use modes::{
    modes, modes_rows, platform_radius, point_model, pose_distance, Mode, Modes, ModesError,
    ModesRowError,
};
use nalgebra::{Matrix3, Vector3};
use params::{Normalised, Params};
use study::{dot, to_motion, C, Z};
use track::{track, Outcome, PathEnd};

/// The point model: leg `i` joins base point `base[i]` to platform point
/// `R platform[i] + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointModel {
    /// Base points in the base frame.
    pub base: [Vector3<f64>; 6],
    /// Platform points in the platform frame.
    pub platform: [Vector3<f64>; 6],
}

/// Dietmaier's platform with 40 real postures (Advances in Robot
/// Kinematics, 1998; also in the Ibex solver benchmarks) and its leg
/// lengths: the reference case of the solver's tests and benchmark.
pub fn dietmaier() -> (PointModel, [f64; 6]) {
    let v = |x: f64, y: f64, z: f64| Vector3::new(x, y, z);
    let model = PointModel {
        base: [
            v(0.0, 0.0, 0.0),
            v(1.107915, 0.0, 0.0),
            v(0.549094, 0.756063, 0.0),
            v(0.735077, -0.223935, 0.525991),
            v(0.514188, -0.526063, -0.368418),
            v(0.590473, 0.094733, -0.205018),
        ],
        platform: [
            v(0.0, 0.0, 0.0),
            v(0.542805, 0.0, 0.0),
            v(0.956919, -0.528915, 0.0),
            v(0.665885, -0.353482, 1.402538),
            v(0.478359, 1.158742, 0.107672),
            v(-0.137087, -0.235121, 0.353913),
        ],
    };
    (
        model,
        [1.0, 0.645275, 1.086284, 1.503439, 1.281933, 0.771071],
    )
}

/// Why the solutions cannot be computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum AllSolutionsError {
    /// A point or a length is not a finite number.
    #[error("a joint position or a leg length is not a finite number")]
    NonFinite,
    /// Every point coincides and every length is zero.
    #[error("the geometry has no extent: every joint at one point and every leg of zero length")]
    NoExtent,
}

/// One real solution.
#[derive(Clone, Copy, Debug)]
pub struct RealSolution {
    /// The platform pose.
    pub pose: Pose,
    /// Whether the alpha test proved a real, regular root within the
    /// tolerance of this pose.
    pub certified: bool,
}

/// Every solution of one set of leg lengths.
#[derive(Clone, Debug)]
pub struct AllSolutions {
    /// The real solutions.
    pub real: Vec<RealSolution>,
    /// Finite regular roots that are not real.
    pub complex: usize,
    /// Paths that end at infinity (`e·e = 0`: no rotation).
    pub at_infinity: usize,
    /// Paths that end at a finite singular point (a multiple root).
    pub singular: usize,
    /// Paths that neither reached a regular root nor could be classified.
    pub unclassified: usize,
    /// Every path classified and every finite root proven regular and
    /// distinct from the others (alpha test).
    pub certified: bool,
    /// Predictor-corrector steps over all paths.
    pub steps: usize,
}

/// Below this `|e| / |z|` an end point is at infinity.
const INFINITY_RATIO: f64 = 1e-6;
/// A root whose rotation and translation have imaginary parts below this
/// (homotopy units) is a candidate real root.
const REAL_CANDIDATE: f64 = 1e-6;
/// A stalled path this close to `s = 1` has an end point to classify.
const NEAR_END: f64 = 1e-4;

/// Every real solution of the point model at `lengths`, with the count of
/// the other roots and the certificate.
pub fn solve(model: &PointModel, lengths: &[f64; 6]) -> Result<AllSolutions, AllSolutionsError> {
    let finite = model
        .base
        .iter()
        .chain(&model.platform)
        .all(|p| p.iter().all(|x| x.is_finite()))
        && lengths.iter().all(|l| l.is_finite());
    if !finite {
        return Err(AllSolutionsError::NonFinite);
    }
    let norm = Normalised::new(&model.base, &model.platform, lengths)
        .ok_or(AllSolutionsError::NoExtent)?;
    // A path that passes too near the set `e = 0` (where f64 cannot follow
    // it) is followed again from another start system: another route
    // through the complex geometries.
    let mut best: Option<AllSolutions> = None;
    let mut steps = 0;
    for system in start::systems() {
        let all = classify(&norm, &track_all(system, &norm.params));
        steps += all.steps;
        if all.certified {
            return Ok(AllSolutions { steps, ..all });
        }
        if best
            .as_ref()
            .is_none_or(|b| all.unclassified < b.unclassified)
        {
            best = Some(all);
        }
    }
    let best = best.expect("at least one start system");
    Ok(AllSolutions { steps, ..best })
}

/// The 40 paths from a start system to `target`.
fn track_all(system: &start::StartSystem, target: &Params) -> Vec<PathEnd> {
    let start = &system.params;
    let h = Homotopy::new(
        &start.quadrics(),
        &start.midpoint(target).quadrics(),
        &target.quadrics(),
    );
    system.roots.iter().map(|z| track(&h, z)).collect()
}

/// What one end point is.
enum EndKind {
    Regular { certified: Certified, real: bool },
    Infinite,
    Singular,
    Unclassified,
}

/// `|e| / |z|`.
fn e_ratio(z: &Z) -> f64 {
    let (e, _) = split(z);
    e.iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt() / norm(z)
}

/// The largest imaginary part of a root's rotation and translation.
fn imaginary_size(z: &Z) -> Option<f64> {
    let (r, t) = to_motion(z)?;
    Some(
        r.iter()
            .flatten()
            .chain(t.iter())
            .map(|x| x.im.abs())
            .fold(0.0, f64::max),
    )
}

/// A real chart fitted to the root `z`: `z` turned by the phase that makes
/// `sum z_k²` real and positive (so that its real part is at least as long
/// as its imaginary part), `l = Re(z) / |Re(z)|²`, and `z` in that chart.
fn own_chart(z: &Z) -> Option<(Z, Z)> {
    let w: C = z.iter().map(|x| x * x).sum();
    let phase = if w.norm() > 1e-12 * norm(z).powi(2) {
        C::from_polar(1.0, -w.arg() / 2.0)
    } else {
        C::new(1.0, 0.0)
    };
    let u = z.map(|x| x * phase);
    let re2: f64 = u.iter().map(|x| x.re * x.re).sum();
    if !(re2 > 0.0 && re2.is_finite()) {
        return None;
    }
    let chart = u.map(|x| C::new(x.re / re2, 0.0));
    let k = dot(&chart, &u);
    Some((chart, u.map(|x| x / k)))
}

/// Classify one end point of the target system `fixed`.
fn end_kind(fixed: &Homotopy, quadrics: &[study::LegQuadric; 6], end: &PathEnd) -> EndKind {
    if end.outcome == Outcome::Stalled {
        // A path that stalls near the end enters a singular point: the
        // set `e = 0` at infinity when `|e| / |z|` has fallen below the
        // square root of what remains of the path (a pole's branch
        // converges at least that fast), a finite singular root otherwise.
        let rest = 1.0 - end.s;
        return if rest > NEAR_END {
            EndKind::Unclassified
        } else if e_ratio(&end.z) <= rest.sqrt() {
            EndKind::Infinite
        } else {
            EndKind::Singular
        };
    }
    if e_ratio(&end.z) < INFINITY_RATIO {
        return EndKind::Infinite;
    }
    let Some((chart, z)) = own_chart(&end.z) else {
        return EndKind::Unclassified;
    };
    let z = polish(fixed, &chart, z);
    if e_ratio(&z) < INFINITY_RATIO {
        return EndKind::Infinite;
    }
    if imaginary_size(&z).is_some_and(|im| im < REAL_CANDIDATE) {
        let real = polish(fixed, &chart, z.map(|x| C::new(x.re, 0.0)));
        if let Some(c) = alpha_test(fixed, quadrics, &chart, &real) {
            return EndKind::Regular {
                certified: c,
                real: true,
            };
        }
    }
    match alpha_test(fixed, quadrics, &chart, &z) {
        // Proven non-real: in a real chart the conjugate of a root is a
        // root, and it lies outside both balls.
        Some(c) if z.iter().map(|x| x.im.powi(2)).sum::<f64>().sqrt() > 2.0 * c.radius => {
            EndKind::Regular {
                certified: c,
                real: false,
            }
        }
        Some(_) => EndKind::Unclassified,
        None => EndKind::Singular,
    }
}

/// The real pose of a real root, in model units.
fn real_pose(norm: &Normalised, z: &Z) -> Option<Pose> {
    let (r, t) = to_motion(z)?;
    let r = Matrix3::from_fn(|i, j| r[i][j].re);
    let t = Vector3::new(t[0].re, t[1].re, t[2].re);
    Some(Pose {
        p: norm.translation(&r, &t),
        r,
    })
}

/// Sort the end points into real, complex, infinite, singular and
/// unclassified, and certify the set.
fn classify(norm: &Normalised, ends: &[PathEnd]) -> AllSolutions {
    let quadrics = norm.params.quadrics();
    let fixed = Homotopy::fixed(&quadrics);
    let mut out = AllSolutions {
        real: Vec::new(),
        complex: 0,
        at_infinity: 0,
        singular: 0,
        unclassified: 0,
        certified: false,
        steps: ends.iter().map(|e| e.steps).sum(),
    };
    let mut regular: Vec<(Certified, bool)> = Vec::new();
    for end in ends {
        match end_kind(&fixed, &quadrics, end) {
            EndKind::Regular { certified, real } => regular.push((certified, real)),
            EndKind::Infinite => out.at_infinity += 1,
            EndKind::Singular => out.singular += 1,
            EndKind::Unclassified => out.unclassified += 1,
        }
    }
    let distinct = all_distinct(&regular.iter().map(|r| r.0).collect::<Vec<_>>());
    for (c, real) in &regular {
        if !real {
            out.complex += 1;
            continue;
        }
        match real_pose(norm, &c.z) {
            Some(pose) => out.real.push(RealSolution {
                pose,
                certified: distinct,
            }),
            None => out.unclassified += 1,
        }
    }
    out.certified = distinct && out.unclassified == 0;
    out
}

/// Whether every pair of certified roots are distinct points of the
/// projective space: the angle between them exceeds the angles their
/// balls subtend (`asin(radius / |z|)`), whatever chart each is in.
pub(crate) fn all_distinct(roots: &[Certified]) -> bool {
    let subtended = |c: &Certified| (c.radius / norm(&c.z)).min(1.0).asin();
    roots.iter().enumerate().all(|(i, a)| {
        roots[i + 1..].iter().all(|b| {
            // sin(angle) = |b̂ − <â, b̂> â|, exact for small angles too.
            let (na, nb) = (norm(&a.z), norm(&b.z));
            let (ua, ub) = (a.z.map(|x| x / na), b.z.map(|x| x / nb));
            let inner: C = (0..8).map(|k| ua[k].conj() * ub[k]).sum();
            let rest: Z = std::array::from_fn(|k| ub[k] - inner * ua[k]);
            let angle = norm(&rest).min(1.0).asin();
            angle > subtended(a) + subtended(b)
        })
    })
}
