//! Dense symmetric algebra on the unknowns' matrices (tens to about a
//! hundred rows), where nalgebra's generic routines spend much of a small
//! calibration's time: the inverse of `J^T J` for the covariance.
//!
//! The inverse works on a row-major copy of the Cholesky factor, so that
//! every inner loop is a dot product of two contiguous slices ([`dot`]),
//! summed in a fixed order: the compiler vectorises its independent lanes,
//! and the bits do not depend on the processor or its vector width.

use nalgebra::DMatrix;

/// Lanes of [`dot`]: independent partial sums, combined in a fixed tree.
const LANES: usize = 8;

/// `sum a[k] b[k]` over the shorter length, in eight interleaved partial
/// sums, then the tail, in a fixed order.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; LANES];
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..LANES {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// `A^-1` of a symmetric positive definite `A`, or `None` if its Cholesky
/// factorisation fails. With `A = L L^T` and `U = L^-T` (upper), the
/// inverse is `U U^T`: `n^3 / 3` multiply-adds after the factor, where
/// solving `A X = I` with the factor takes `n^3`. `a` is consumed by the
/// factorisation.
pub fn spd_inverse(a: DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let factor = a.cholesky()?;
    let lower = factor.l_dirty();
    // Row i of L, contiguous: l[i * n + k] for k <= i.
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for k in 0..=i {
            l[i * n + k] = lower[(i, k)];
        }
    }
    let u = inverse_transposed(&l, n);
    let mut inv = DMatrix::zeros(n, n);
    for i in 0..n {
        for j in i..n {
            let v = dot(&u[i * n + j..(i + 1) * n], &u[j * n + j..(j + 1) * n]);
            inv[(i, j)] = v;
            inv[(j, i)] = v;
        }
    }
    Some(inv)
}

/// `U = L^-T` of a row-major lower-triangular `L` with a positive
/// diagonal, row-major: row `i` of `U` is column `i` of `L^-1`, found by
/// forward substitution in `L w = e_i`. Column `k` of `U` is filled for
/// every row at once, so that its dot products do not wait on each other.
fn inverse_transposed(l: &[f64], n: usize) -> Vec<f64> {
    let mut u = vec![0.0; n * n];
    for k in 0..n {
        let lk = &l[k * n..k * n + k];
        let pivot = l[k * n + k];
        u[k * n + k] = 1.0 / pivot;
        for i in 0..k {
            let s = dot(&lk[i..], &u[i * n + i..i * n + k]);
            u[i * n + k] = -s / pivot;
        }
    }
    u
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `J^T J` of a 3n x n matrix with a strong diagonal: well conditioned.
    fn spd(n: usize) -> DMatrix<f64> {
        let j = DMatrix::from_fn(3 * n, n, |i, k| {
            ((i * 37 + k * 11) % 101) as f64 / 7.0 - 7.0 + if i == k { 9.0 } else { 0.0 }
        });
        j.transpose() * j
    }

    #[test]
    fn dot_equals_the_plain_sum_at_every_length() {
        for n in 0..=19 {
            let a: Vec<f64> = (0..n).map(|k| k as f64 * 0.5 - 3.0).collect();
            let b: Vec<f64> = (0..n).map(|k| 2.0 - k as f64 * 0.25).collect();
            let want: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            // Products of quarters below 2^10: every partial sum is exact.
            assert_eq!(dot(&a, &b), want, "length {n}");
        }
    }

    /// The inverse of a 78 x 78 matrix (M-III's unknowns) times the matrix
    /// is the identity to 1e-12, and agrees with nalgebra's solve of
    /// `A X = I` to 1e-12 of its largest entry.
    #[test]
    fn the_inverse_inverts_and_matches_the_generic_solve() {
        for n in [1, 7, 78] {
            let a = spd(n);
            let inv = spd_inverse(a.clone()).expect("positive definite");
            let eye = &a * &inv;
            let off = (eye - DMatrix::identity(n, n)).abs().max();
            assert!(off < 1e-12, "n = {n}: |A A^-1 - I| = {off:e}");
            let want = a.clone().cholesky().unwrap().inverse();
            let diff = (&inv - &want).abs().max() / want.abs().max();
            assert!(diff < 1e-12, "n = {n}: relative difference {diff:e}");
            assert_eq!(inv, inv.transpose(), "n = {n}: symmetric to the bit");
        }
    }

    #[test]
    fn an_indefinite_matrix_has_no_inverse() {
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert!(spd_inverse(a).is_none());
    }
}
