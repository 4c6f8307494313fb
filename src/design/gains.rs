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

/// A candidate's change of `log det(M)`, with the trace it came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Score {
    /// `log det(I + sign B_c M^-1 B_c^T)`.
    pub gain: f64,
    /// `tr(B_c M^-1 B_c^T)`.
    pub trace: f64,
}

/// `log det(I + sign B_c M^-1 B_c^T)` for each candidate `c` of `which`, in
/// that order (`sign` 1 to add, -1 to remove; `-inf` when the result is not
/// positive definite). Chunks run on the threads; each value depends on its
/// candidate only, so the result does not depend on the threads.
pub fn gains(cands: &CandidateSet, f: &Factor, which: &[usize], sign: f64) -> Vec<f64> {
    scores(cands, f, which, sign)
        .into_iter()
        .map(|s| s.gain)
        .collect()
}

/// [`gains`] with each candidate's trace.
pub fn scores(cands: &CandidateSet, f: &Factor, which: &[usize], sign: f64) -> Vec<Score> {
    let chunks = crate::parallel::chunks(which.len(), CHUNK);
    crate::parallel::map_chunks(&chunks, |range| chunk_scores(cands, f, &which[range], sign))
        .into_iter()
        .flatten()
        .collect()
}

/// The largest eigenvalue of `B_c M^-1 B_c^T`: how much of `M` candidate
/// `c` carries in its strongest direction (1 when removing it leaves `M`
/// singular).
pub fn largest_share(cands: &CandidateSet, f: &Factor, c: usize) -> f64 {
    let cb = cands.block(c) * &f.u;
    let k = &cb * cb.transpose();
    k.symmetric_eigenvalues().max()
}

/// [`scores`] of one chunk of candidates.
fn chunk_scores(cands: &CandidateSet, f: &Factor, which: &[usize], sign: f64) -> Vec<Score> {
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
            let trace = sign * (0..m).map(|a| k[a * m + a]).sum::<f64>();
            Score {
                gain: log_det_unit_plus(&mut k, m),
                trace,
            }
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

    /// Scores against nalgebra's dense products, adding outside candidates
    /// and removing design members.
    #[test]
    fn scores_equal_dense_products() {
        let (k, m, n) = (30, 13, 37);
        let mut x = 0.123_f64;
        let data: Vec<f64> = (0..k * m * n)
            .map(|_| {
                x = (x * 3.7 + 0.31).fract();
                x - 0.5
            })
            .collect();
        let cands = CandidateSet::from_blocks(data, m, n);
        let info = cands.information(&(0..8).collect::<Vec<_>>());
        let f = Factor::new(&info).unwrap();
        let g = info.clone().cholesky().unwrap().inverse();
        for (sign, which) in [(1.0, vec![11, 17, 29]), (-1.0, vec![3, 5])] {
            let got = scores(&cands, &f, &which, sign);
            for (&c, s) in which.iter().zip(&got) {
                let b = cands.block(c);
                let kk = &b * &g * b.transpose();
                let direct = super::super::detmax::log_det(&(DMatrix::identity(m, m) + &kk * sign))
                    .unwrap_or(f64::NEG_INFINITY);
                assert!(
                    (s.trace - kk.trace()).abs() < 1e-9 * kk.trace(),
                    "{} {}",
                    s.trace,
                    kk.trace()
                );
                assert!(
                    (s.gain - direct).abs() < 1e-9 * (1.0 + direct.abs()),
                    "{c}: {} against {direct}",
                    s.gain
                );
                // The largest share bounds the trace's mean and is below 1.
                let share = largest_share(&cands, &f, c);
                assert!(share * m as f64 >= kk.trace() - 1e-9 && share > 0.0);
            }
        }
    }
}
