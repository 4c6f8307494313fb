//! The 6 x 6 LU factorisation of Newton's leg Jacobian, on the stack,
//! written out: partial pivoting chosen without branches, rows split 4 + 2
//! so that each row operation is whole vector registers, and the sign of
//! the determinant (the assembly mode) kept beside it.

use super::iteration::leg_residuals;
use super::FkError;
use crate::kinematics::Kinematics;
use crate::robot::Pose;
use nalgebra::Vector6;

/// A 6 x 6 matrix by rows.
pub(super) type Rows = [[f64; 6]; 6];

/// LU factorisation with partial pivoting of a 6 x 6 matrix, on the
/// stack, with the matrix it factorised kept beside it (the assembly
/// mode's certificate compares Jacobians with it, [`mode_at`]). Written
/// out because the generic factorisation costs about
/// 180 ns at this size (this one about 50 ns inside the AVX-512 build),
/// and Newton forward kinematics does little else.
#[derive(Clone)]
pub(super) struct Lu6 {
    /// The matrix factorised, by rows (set it, then [`Self::factor`]).
    pub(super) matrix: Rows,
    /// `L` below the diagonal; above it, `U`'s rows each divided by its
    /// diagonal entry (the pivot, which is on the diagonal): in the back
    /// substitution, each unknown then waits on one product and one
    /// difference, not on a row's sum.
    pub(super) a: Rows,
    /// The reciprocals of `U`'s diagonal.
    pub(super) inv: [f64; 6],
    pub(super) perm: [usize; 6],
    pub(super) positive: bool,
}

impl Lu6 {
    /// `matrix`, not yet factorised.
    #[inline(always)]
    pub(super) fn unfactorised(matrix: Rows) -> Lu6 {
        Lu6 {
            matrix,
            a: [[0.0; 6]; 6],
            inv: [0.0; 6],
            perm: [0; 6],
            positive: true,
        }
    }

    /// Factorise `self.matrix` into `self.a`; `false` when singular or not
    /// finite.
    #[inline(always)]
    pub(super) fn factor(&mut self) -> bool {
        // On locals: no aliasing through `self` in the inner loops.
        let mut a = Split::from(&self.matrix);
        let mut inv = [0.0; 6];
        let mut perm = [0, 1, 2, 3, 4, 5];
        let mut positive = true;
        let done = eliminate::<0>(&mut a, &mut inv, &mut perm, &mut positive)
            && eliminate::<1>(&mut a, &mut inv, &mut perm, &mut positive)
            && eliminate::<2>(&mut a, &mut inv, &mut perm, &mut positive)
            && eliminate::<3>(&mut a, &mut inv, &mut perm, &mut positive)
            && eliminate::<4>(&mut a, &mut inv, &mut perm, &mut positive)
            && eliminate::<5>(&mut a, &mut inv, &mut perm, &mut positive);
        if done {
            for (i, &d) in inv.iter().enumerate() {
                a.map_row(i, |j, x| if j > i { x * d } else { x });
            }
            (self.a, self.inv, self.perm, self.positive) = (a.rows(), inv, perm, positive);
        }
        done
    }

    /// [`Self::factor`], or the singular-Jacobian error of iteration `it`.
    #[inline(always)]
    pub(super) fn factor_at(&mut self, it: usize) -> Result<(), FkError> {
        if self.factor() {
            Ok(())
        } else {
            Err(FkError::Singular { iteration: it })
        }
    }

    /// Factorise the leg Jacobian at `pose` (iteration `it`).
    #[inline(always)]
    pub(super) fn refresh(
        &mut self,
        kin: &Kinematics,
        targets: &[f64; 6],
        pose: &Pose,
        it: usize,
    ) -> Result<(), FkError> {
        leg_residuals(kin, targets, pose, Some(&mut self.matrix)).map_err(FkError::Start)?;
        self.factor_at(it)
    }

    /// Solve `M x = b` with the factorisation.
    #[inline(always)]
    pub(super) fn solve(&self, b: &Vector6<f64>) -> Vector6<f64> {
        let a = &self.a;
        let mut x = [0.0; 6];
        for i in 0..6 {
            let mut s = b[self.perm[i]];
            for j in 0..i {
                s -= a[i][j] * x[j];
            }
            x[i] = s;
        }
        // `x_i = y_i / u_ii - sum_j>i (u_ij / u_ii) x_j`, the unknown found
        // last subtracted last.
        for i in (0..6).rev() {
            let mut s = x[i] * self.inv[i];
            for j in (i + 1..6).rev() {
                s -= a[i][j] * x[j];
            }
            x[i] = s;
        }
        Vector6::from(x)
    }
}

/// A 6 x 6 matrix by rows, each row as its columns 0 to 3 and 4 to 5, so
/// that a row operation is whole vector registers (one of four lanes, one
/// of two).
#[derive(Clone, Copy)]
pub(super) struct Split {
    lo: [[f64; 4]; 6],
    hi: [[f64; 2]; 6],
}

impl Split {
    /// The matrix `rows`, split.
    #[inline(always)]
    pub(super) fn from(rows: &Rows) -> Split {
        Split {
            lo: rows.map(|r| [r[0], r[1], r[2], r[3]]),
            hi: rows.map(|r| [r[4], r[5]]),
        }
    }

    /// The matrix by whole rows.
    #[inline(always)]
    pub(super) fn rows(&self) -> Rows {
        std::array::from_fn(|i| {
            let (l, h) = (self.lo[i], self.hi[i]);
            [l[0], l[1], l[2], l[3], h[0], h[1]]
        })
    }

    /// Entry `(i, j)`.
    #[inline(always)]
    pub(super) fn at(&self, i: usize, j: usize) -> f64 {
        if j < 4 {
            self.lo[i][j]
        } else {
            self.hi[i][j - 4]
        }
    }

    /// Row `i` minus `f` times row `k`.
    #[inline(always)]
    pub(super) fn sub_row(&mut self, i: usize, k: usize, f: f64) {
        let (lo, hi) = (self.lo[k], self.hi[k]);
        for c in 0..4 {
            self.lo[i][c] -= f * lo[c];
        }
        for c in 0..2 {
            self.hi[i][c] -= f * hi[c];
        }
    }

    /// Row `i`'s entries replaced by `f(column, entry)`.
    #[inline(always)]
    pub(super) fn map_row(&mut self, i: usize, f: impl Fn(usize, f64) -> f64) {
        for c in 0..4 {
            self.lo[i][c] = f(c, self.lo[i][c]);
        }
        for c in 0..2 {
            self.hi[i][c] = f(c + 4, self.hi[i][c]);
        }
    }
}

/// Step `K` of the LU factorisation: the pivot of column `K` (the first
/// largest, chosen without branches), the row swap, and the elimination
/// below it. `K` a constant makes every loop's length one, so the compiler
/// unrolls them. `false` when the pivot is zero or not finite.
#[inline(always)]
fn eliminate<const K: usize>(
    a: &mut Split,
    inv_diag: &mut [f64; 6],
    perm: &mut [usize; 6],
    positive: &mut bool,
) -> bool {
    let mut p = K;
    let mut best = a.at(K, K).abs();
    for i in K + 1..6 {
        let v = a.at(i, K).abs();
        let larger = v > best;
        best = if larger { v } else { best };
        p = if larger { i } else { p };
    }
    if !(best > 0.0 && best.is_finite()) {
        return false;
    }
    // The swap of rows `K` and `p` by selects on every row below `K`: no
    // index known only at run time, so the rows need not go to memory.
    let (lo_k, hi_k) = (a.lo[K], a.hi[K]);
    let perm_k = perm[K];
    let (mut pivot_lo, mut pivot_hi) = (lo_k, hi_k);
    for i in K + 1..6 {
        let take = i == p;
        let (x, y) = (a.lo[i], a.hi[i]);
        pivot_lo = if take { x } else { pivot_lo };
        pivot_hi = if take { y } else { pivot_hi };
        a.lo[i] = if take { lo_k } else { x };
        a.hi[i] = if take { hi_k } else { y };
        let q = perm[i];
        perm[K] = if take { q } else { perm[K] };
        perm[i] = if take { perm_k } else { q };
    }
    (a.lo[K], a.hi[K]) = (pivot_lo, pivot_hi);
    let pivot = Split {
        lo: [pivot_lo; 6],
        hi: [pivot_hi; 6],
    };
    let pivot_kk = pivot.at(0, K);
    *positive ^= p != K;
    *positive ^= pivot_kk < 0.0;
    let inv = 1.0 / pivot_kk;
    inv_diag[K] = inv;
    for i in K + 1..6 {
        let f = a.at(i, K) * inv;
        // Whole rows: the columns left of `K` (`L`, kept) and `K` itself
        // (its multiplier) chosen by constant masks.
        a.map_row(i, |j, x| {
            let updated = x - f * pivot.at(0, j);
            if j > K {
                updated
            } else if j == K {
                f
            } else {
                x
            }
        });
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The LU with reciprocal pivots solves a 6 x 6 system that needs row
    /// swaps to 1e-15, and gives the determinant's sign.
    #[test]
    fn lu6_solves_with_pivoting_and_gives_the_sign() {
        let a: Rows = std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let x = (i * 6 + j) as f64;
                (0.7 * x).sin() + if (i + 1) % 6 == j { 3.0 } else { 0.0 }
            })
        });
        let m = nalgebra::Matrix6::from_fn(|i, j| a[i][j]);
        let mut lu = Lu6::unfactorised(a);
        assert!(lu.factor());
        assert_ne!(lu.perm, [0, 1, 2, 3, 4, 5], "the test needs row swaps");
        let x = Vector6::new(1.0, -2.0, 0.5, 3.0, -1.5, 2.5);
        let got = lu.solve(&(m * x));
        assert!((got - x).abs().max() < 1e-14, "{got}");
        assert_eq!(lu.positive, m.determinant() > 0.0);
        let mut singular = lu.clone();
        singular.matrix = [[1.0; 6]; 6];
        assert!(!singular.factor());
    }
}
