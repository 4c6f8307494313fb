//! The change of `log det(M)` when a candidate's block `B` joins or leaves
//! a design: `log det(I +- B M^-1 B^T)`, for many candidates at once. With
//! `M = L L^T` and `U = L^-T` (upper triangular), `B M^-1 B^T = C C^T` for
//! `C = B U`: one product per candidate that skips `U`'s zero triangle
//! (60 % of the dense product's work), done for a chunk of gathered
//! candidates by the matrix-product kernels ([`crate::matmul`]), then `C C^T` and a small
//! Cholesky factorisation per candidate.

use super::detmax::CandidateSet;
use crate::matmul::{gemm, Strided};
use nalgebra::DMatrix;

/// `U = L^-T` for the information matrix `M = L L^T`, with `log det(M)`.
pub struct Factor {
    u: DMatrix<f64>,
    log_det: f64,
}

impl Factor {
    /// `None` when `m` is not positive definite.
    pub fn new(m: &DMatrix<f64>) -> Option<Factor> {
        let n = m.nrows();
        let l = m.clone().cholesky()?.unpack();
        let log_det = 2.0 * l.diagonal().iter().map(|d| d.ln()).sum::<f64>();
        let l_inv = l.solve_lower_triangular(&DMatrix::identity(n, n))?;
        Some(Factor {
            u: l_inv.transpose(),
            log_det,
        })
    }

    /// `log det(M)`.
    pub fn log_det(&self) -> f64 {
        self.log_det
    }
}

/// Candidates gathered per matrix product.
const CHUNK: usize = 16;

/// Columns of `U` per block of the triangular product.
const BLOCK: usize = 16;

/// `log det(I + sign B_c M^-1 B_c^T)` for each candidate `c` of `which`, in
/// that order (`sign` 1 to add, -1 to remove; `-inf` when the result is not
/// positive definite). Chunks run on the threads; each value depends on its
/// candidate only, so the result does not depend on the threads.
pub fn gains(cands: &CandidateSet, f: &Factor, which: &[usize], sign: f64) -> Vec<f64> {
    let chunks = crate::parallel::chunks(which.len(), CHUNK);
    crate::parallel::map_chunks(&chunks, |range| chunk_gains(cands, f, &which[range], sign))
        .into_iter()
        .flatten()
        .collect()
}

/// [`gains`] of one chunk of candidates.
fn chunk_gains(cands: &CandidateSet, f: &Factor, which: &[usize], sign: f64) -> Vec<f64> {
    let (m, n) = (cands.rows(), cands.unknowns());
    let rows = which.len() * m;
    // The gathered blocks by rows (rows x n), and C = R U by columns.
    let mut r = Vec::with_capacity(rows * n);
    for &c in which {
        r.extend_from_slice(cands.raw(c));
    }
    let mut c = vec![0.0; rows * n];
    let u = f.u.as_slice();
    for j0 in (0..n).step_by(BLOCK) {
        let w = BLOCK.min(n - j0);
        let j1 = j0 + w;
        // C[:, j0..j1] = R[:, ..j1] U[..j1, j0..j1]: U is zero below.
        let a = Strided::new(&r, n, 1);
        let b = Strided::new(&u[j0 * n..], 1, n);
        gemm(
            (rows, j1, w),
            1.0,
            a,
            b,
            0.0,
            (&mut c[j0 * rows..], 1, rows),
        );
    }
    let mut k = vec![0.0; m * m];
    (0..which.len())
        .map(|i| {
            // K = sign C_i C_i^T, C_i the candidate's m rows of C.
            let a = Strided::new(&c[i * m..], 1, rows);
            let b = Strided::new(&c[i * m..], rows, 1);
            gemm((m, n, m), sign, a, b, 0.0, (&mut k, 1, m));
            log_det_unit_plus(&mut k, m)
        })
        .collect()
}

/// `log det(I + K)` for a symmetric `m x m` matrix `K`, factorised in place
/// (`I + K = U^T U`, `U` written over the upper triangle by rows; only
/// that triangle is read); `-inf` when `I + K` is not positive definite.
pub fn log_det_unit_plus(k: &mut [f64], m: usize) -> f64 {
    let mut sum = 0.0;
    for a in 0..m {
        let mut d = 1.0 + k[a * m + a];
        for p in 0..a {
            d -= k[p * m + a] * k[p * m + a];
        }
        if !(d > 0.0) {
            return f64::NEG_INFINITY;
        }
        let u = d.sqrt();
        sum += u.ln();
        k[a * m + a] = u;
        for b in a + 1..m {
            let mut s = k[a * m + b];
            for p in 0..a {
                s -= k[p * m + a] * k[p * m + b];
            }
            k[a * m + b] = s / u;
        }
    }
    2.0 * sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_plus_log_det_equals_nalgebra() {
        let a = DMatrix::from_fn(7, 5, |i, j| ((i * 5 + j) as f64 * 0.37).sin());
        let k = &a * a.transpose();
        let reference = super::super::detmax::log_det(&(&k + DMatrix::identity(7, 7))).unwrap();
        let mut work = k.as_slice().to_vec();
        assert!((log_det_unit_plus(&mut work, 7) - reference).abs() < 1e-12);
        // I - K with K = 2 I is not positive definite.
        let mut bad = (DMatrix::<f64>::identity(3, 3) * -2.0).as_slice().to_vec();
        assert_eq!(log_det_unit_plus(&mut bad, 3), f64::NEG_INFINITY);
    }
}
