//! The certificate of the assembly mode: the sign of the leg Jacobian's
//! determinant at a solution, proven equal to that of a kept
//! factorisation by a norm bound where it holds, else by factorising.

use super::lu::{Lu6, Rows, Split};
use super::FkError;

/// The sign of the leg Jacobian `jac`'s determinant: `lu`'s where it is
/// certified to be the same without factorising `jac`, else from
/// factorising it (iteration `it`). With `J0 = lu.matrix`, `X = J0^-1 jac
/// - I` and `D` a positive diagonal, the matrices `J0 + t (jac - J0)`,
/// `t` in `[0, 1]`, are all invertible when `|D^-1 X D|_inf < 1` (it bounds
/// `X`'s spectral radius), so the determinant cannot change sign between
/// them. Two bounds on that norm are tried, the cheap one first
/// ([`InverseBound::apart`] with `bound`, `lu`'s, then [`solved_apart`]);
/// each must be below `1/2`, so that rounding cannot decide it.
#[inline(always)]
pub(super) fn mode_at(
    lu: &Lu6,
    bound: &InverseBound,
    jac: &Rows,
    it: usize,
) -> Result<bool, FkError> {
    if bound.apart(&lu.matrix, jac) < 0.5 {
        Ok(lu.positive)
    } else {
        mode_solved(lu.clone(), *jac, it)
    }
}

/// [`mode_at`] past its cheap bound, out of line: compiled in, this path
/// kept the matrices in memory on the common one (about 270 more
/// instructions a solve, and about 13 % more time from a nearby start).
#[cold]
#[inline(never)]
fn mode_solved(mut lu: Lu6, jac: Rows, it: usize) -> Result<bool, FkError> {
    if solved_apart(&lu, &jac) < 0.5 {
        return Ok(lu.positive);
    }
    lu.matrix = jac;
    lu.factor_at(it)?;
    Ok(lu.positive)
}

/// The cheap bound on `|D^-1 X D|_inf` ([`mode_at`]):
/// `|D^-1 J0^-1|_inf |(jac - J0) D|_inf`, its first factor computed once
/// per factorisation (one substitution), the second per Jacobian. `D`
/// weighs the rotation columns by one over `J0`'s largest entry there (a
/// lever arm, in mm), so that they count like the translation columns:
/// on the bench's nearby starts the bound was at most 0.039 so, and 6.6
/// unscaled, where the 1/2 asked fails. The
/// inverse's norm is bounded through the comparison matrices: `|T^-1| <=
/// M(T)^-1` for a triangular `T` (`M(T)` its diagonal's magnitudes and its
/// other entries' negated magnitudes), so `|J0^-1| e <= M(U)^-1 M(L)^-1 e`.
#[derive(Clone, Copy)]
pub(super) struct InverseBound {
    /// `|D^-1 J0^-1|_inf`, bounded.
    pub(super) inverse: f64,
    /// One over the lever arm: `D`'s rotation entries.
    pub(super) per_arm: f64,
}

impl InverseBound {
    /// The bound for the factorisation `lu`. Not finite (so no
    /// certificate) when the lever arm is zero.
    #[inline(always)]
    pub(super) fn new(lu: &Lu6) -> InverseBound {
        let arm = lu.matrix.iter().fold(0.0f64, |m, r| {
            m.max(r[3].abs()).max(r[4].abs()).max(r[5].abs())
        });
        let a = &lu.a;
        let mut y = [0.0; 6];
        for i in 0..6 {
            let mut s = 1.0;
            for j in 0..i {
                s += a[i][j].abs() * y[j];
            }
            y[i] = s;
        }
        for i in (0..6).rev() {
            let mut s = y[i] * lu.inv[i].abs();
            for j in (i + 1..6).rev() {
                s += a[i][j].abs() * y[j];
            }
            y[i] = s;
        }
        InverseBound {
            inverse: y[0].max(y[1]).max(y[2]).max(arm * y[3].max(y[4]).max(y[5])),
            per_arm: 1.0 / arm,
        }
    }

    /// The bound on `|D^-1 X D|_inf` for `jac`, `j0` the factorised matrix.
    #[inline(always)]
    pub(super) fn apart(&self, j0: &Rows, jac: &Rows) -> f64 {
        let mut change = 0.0f64;
        for i in 0..6 {
            let d = |c: usize| (jac[i][c] - j0[i][c]).abs();
            change = change.max((d(0) + d(1) + d(2)) + (d(3) + d(4) + d(5)) * self.per_arm);
        }
        self.inverse * change
    }
}

/// `|X|_inf` ([`mode_at`], `D = I`), from six solves with the
/// factorisation.
#[inline(always)]
pub(super) fn solved_apart(lu: &Lu6, jac: &Rows) -> f64 {
    let mut x = Split::from(&std::array::from_fn(|i| jac[lu.perm[i]]));
    for i in 1..6 {
        for k in 0..i {
            x.sub_row(i, k, lu.a[i][k]);
        }
    }
    for i in (0..6).rev() {
        let inv = lu.inv[i];
        x.map_row(i, |_, v| v * inv);
        // The rows solved last come last, so that each waits least.
        for k in (i + 1..6).rev() {
            x.sub_row(i, k, lu.a[i][k]);
        }
    }
    let delta = |i: usize, c: usize| f64::from(u8::from(i == c));
    let mut norm = 0.0f64;
    for i in 0..6 {
        let mut sum = 0.0;
        for c in 0..6 {
            sum += (x.at(i, c) - delta(i, c)).abs();
        }
        norm = norm.max(sum);
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::fk::test_support::example_and_poses;
    use crate::kinematics::fk::Prepared;
    use crate::robot::Pose;
    use crate::rotation::exp_so3;
    use nalgebra::Vector3;

    /// `|D^-1 (J0^-1 jac - I) D|_inf`, by nalgebra's inverse, with
    /// [`InverseBound`]'s scaling.
    fn scaled_apart(lu: &Lu6, jac: &Rows) -> f64 {
        let m = |r: &Rows| nalgebra::Matrix6::from_fn(|i, k| r[i][k]);
        let x = m(&lu.matrix).try_inverse().unwrap() * m(jac) - nalgebra::Matrix6::identity();
        let arm = lu
            .matrix
            .iter()
            .flat_map(|r| &r[3..])
            .fold(0.0f64, |a, x| a.max(x.abs()));
        let d = |i: usize| if i < 3 { 1.0 } else { 1.0 / arm };
        (0..6)
            .map(|i| (0..6).map(|k| (x[(i, k)] * d(k) / d(i)).abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }

    /// [`InverseBound`]'s first factor is at least `|D^-1 J0^-1|_inf`
    /// (nalgebra's inverse), and within 100 times it, for a matrix with
    /// row swaps whose rotation columns are scaled by 0.01 to 100 (so that
    /// either kind of row can give the norm); its `D` is one over the
    /// largest rotation entry.
    #[test]
    fn the_inverse_bound_bounds_the_scaled_inverse() {
        for scale in [0.01, 1.0, 100.0] {
            let a: Rows = std::array::from_fn(|i| {
                std::array::from_fn(|j| {
                    let x = (i * 6 + j) as f64;
                    let v = (0.7 * x).sin() + if (i + 1) % 6 == j { 3.0 } else { 0.0 };
                    if j < 3 {
                        v
                    } else {
                        v * scale
                    }
                })
            });
            let mut lu = Lu6::unfactorised(a);
            assert!(lu.factor());
            let inv = nalgebra::Matrix6::from_fn(|i, k| a[i][k])
                .try_inverse()
                .unwrap();
            let arm = a
                .iter()
                .flat_map(|r| &r[3..])
                .fold(0.0f64, |m, x| m.max(x.abs()));
            let exact = (0..6)
                .map(|i| {
                    let row: f64 = (0..6).map(|k| inv[(i, k)].abs()).sum();
                    if i < 3 {
                        row
                    } else {
                        row * arm
                    }
                })
                .fold(0.0, f64::max);
            let bound = InverseBound::new(&lu);
            assert_eq!(bound.per_arm, 1.0 / arm);
            assert!(
                bound.inverse >= exact,
                "scale {scale}: {} < {exact}",
                bound.inverse
            );
            assert!(
                bound.inverse < 100.0 * exact,
                "scale {scale}: {}",
                bound.inverse
            );
        }
    }

    /// The certificates of the assembly mode, for the Jacobian at a
    /// solution against the factorised one at a nearby start:
    /// - the cheap bound is at least the norm it bounds (computed here
    ///   with nalgebra's inverse), and both it and the solved norm are
    ///   below the 1/2 asked, where factorising gives the same sign;
    /// - across a change of sign (one row negated), both are at least 1,
    ///   as they must be, and [`mode_at`] factorises and finds the other
    ///   sign;
    /// - for the start's own Jacobian the bound is 0; for twice it (the
    ///   same sign, `X = I`), neither certifies.
    #[test]
    fn mode_certificates_bound_the_norm_and_never_cross_a_sign_change() {
        let (kin, poses) = example_and_poses(200, 6);
        let mut ratio = 0.0f64;
        for (k, p) in poses.iter().enumerate() {
            let near = Pose {
                r: exp_so3(&Vector3::new(1e-4, -2e-4, 1e-4)) * p.r,
                p: p.p + Vector3::new(0.01, -0.02, 0.015),
            };
            let start = Prepared::new(&kin, &near).unwrap();
            let bound = InverseBound::new(&start.lu);
            let cheap = |jac: &Rows| bound.apart(&start.lu.matrix, jac);
            let at = Prepared::new(&kin, p).unwrap();
            let jac = at.lu.matrix;
            let exact = scaled_apart(&start.lu, &jac);
            assert!(cheap(&jac) >= exact, "pose {k}: {} < {exact}", cheap(&jac));
            assert!(cheap(&jac) < 0.5, "pose {k}: {}", cheap(&jac));
            assert!(solved_apart(&start.lu, &jac) < 0.5, "pose {k}");
            assert_eq!(start.positive(), at.positive(), "pose {k}");
            assert_eq!(mode_at(&start.lu, &bound, &jac, 1), Ok(at.positive()));
            ratio = ratio.max(cheap(&jac) / exact);
            let mut flipped = jac;
            flipped[k % 6] = flipped[k % 6].map(|x| -x);
            assert!(cheap(&flipped) >= 1.0, "pose {k}, flipped");
            assert!(
                solved_apart(&start.lu, &flipped) >= 1.0,
                "pose {k}, flipped"
            );
            assert_eq!(
                mode_at(&start.lu, &bound, &flipped, 1),
                Ok(!start.positive())
            );
            assert_eq!(cheap(&start.lu.matrix), 0.0, "pose {k}, itself");
            assert!(solved_apart(&start.lu, &start.lu.matrix) < 1e-12);
            let twice = start.lu.matrix.map(|r| r.map(|x| 2.0 * x));
            assert!(cheap(&twice) >= 0.5 && solved_apart(&start.lu, &twice) >= 0.5);
        }
        // How loose the cheap bound is, here (135 when written).
        assert!(ratio < 200.0, "{ratio}");
    }
}
