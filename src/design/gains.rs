//! The change of `log det(M)` when a candidate's block `B` joins or leaves
//! a design: `log det(I +- B M^-1 B^T)`, for many candidates at once. With
//! `M = L L^T` and `U = L^-T` (upper triangular), `B M^-1 B^T = C C^T` for
//! `C = B U`: one product per candidate over `U`'s upper triangle only,
//! then `C C^T` and a small factorisation per candidate.
//!
//! The products are a kernel of their own ([`product`], [`gram`]), with
//! the registers' lanes across the block's rows: `C^T`'s column `j` is
//! `sum_k U_kj B^T_k`, a broadcast of `U_kj` times the block's column `k`
//! (the candidate set stores each block by columns), and `C C^T`'s row `a`
//! is `sum_j C_aj C^T_j` alike. No sum runs across lanes, so every entry
//! takes the same fused multiply-adds in the same order whatever the
//! register's width: the AVX-512, AVX2 and plain builds give the same bits.
//! The general matrix-product kernels spent half their time packing and
//! gathering at these sizes, and an earlier kernel, with its lanes along
//! the unknowns, summed every entry of `C C^T` across them.

use super::candidates::CandidateSet;
use nalgebra::DMatrix;

/// Registers of accumulators per column of [`product`] and per row of
/// [`gram`], two columns or rows at a time: ten accumulators, two
/// broadcasts and a load fit AVX2's sixteen registers.
const MAX_REGS: usize = 5;

/// The vector operations of the kernels: plain lanes, or the registers of
/// [`crate::simd`] ([`registers::Simd`]).
trait Vector: Copy {
    /// Lanes of one value.
    const LANES: usize;
    /// All lanes zero.
    fn zero() -> Self;
    /// `x` in every lane.
    fn splat(x: f64) -> Self;
    /// Every lane from `p`.
    ///
    /// # Safety
    /// `p` is valid for reads of [`Self::LANES`] values.
    unsafe fn load(p: *const f64) -> Self;
    /// Every lane to `p`.
    ///
    /// # Safety
    /// `p` is valid for writes of [`Self::LANES`] values.
    unsafe fn store(self, p: *mut f64);
    /// `self + a b`, lane by lane, fused.
    fn fma(self, a: Self, b: Self) -> Self;
}

/// Four plain lanes: the build for processors without the registers, and
/// what the register builds are checked against to the bit.
#[derive(Clone, Copy)]
struct Plain([f64; 4]);

impl Vector for Plain {
    const LANES: usize = 4;

    #[inline(always)]
    fn zero() -> Plain {
        Plain([0.0; 4])
    }

    #[inline(always)]
    fn splat(x: f64) -> Plain {
        Plain([x; 4])
    }

    #[inline(always)]
    unsafe fn load(p: *const f64) -> Plain {
        let mut x = [0.0; 4];
        // SAFETY: the caller's.
        unsafe { std::ptr::copy_nonoverlapping(p, x.as_mut_ptr(), 4) };
        Plain(x)
    }

    #[inline(always)]
    unsafe fn store(self, p: *mut f64) {
        // SAFETY: the caller's.
        unsafe { std::ptr::copy_nonoverlapping(self.0.as_ptr(), p, 4) }
    }

    #[inline(always)]
    fn fma(self, a: Plain, b: Plain) -> Plain {
        Plain(std::array::from_fn(|l| a.0[l].mul_add(b.0[l], self.0[l])))
    }
}

/// The registers of [`crate::simd`] as [`Vector`]s.
#[cfg(target_arch = "x86_64")]
mod registers {
    use super::Vector;
    use crate::simd::Reg;

    /// One register `R`. Used only by the builds that run after the
    /// processor was checked for `R`'s instruction set
    /// ([`super::chunk_scores_avx512`], [`super::chunk_scores_avx2`]):
    /// that check is what makes its operations sound.
    #[derive(Clone, Copy)]
    pub(super) struct Simd<R>(R);

    // Loops, not closures: closures do not take the caller's target
    // features, and the registers' operations must be inlined.
    impl<R: Reg> Vector for Simd<R> {
        const LANES: usize = R::LANES;

        #[inline(always)]
        fn zero() -> Self {
            // SAFETY: `R`'s instructions are present (see the type's doc).
            Simd(unsafe { R::zero() })
        }

        #[inline(always)]
        fn splat(x: f64) -> Self {
            // SAFETY: as above.
            Simd(unsafe { R::splat(x) })
        }

        #[inline(always)]
        unsafe fn load(p: *const f64) -> Self {
            // SAFETY: as above, and the caller's for `p`.
            Simd(unsafe { R::load(R::first(R::LANES), p) })
        }

        #[inline(always)]
        unsafe fn store(self, p: *mut f64) {
            // SAFETY: as above, and the caller's for `p`.
            unsafe { self.0.store(R::first(R::LANES), p) }
        }

        #[inline(always)]
        fn fma(self, a: Self, b: Self) -> Self {
            // SAFETY: as above.
            Simd(unsafe { self.0.fma(a.0, b.0) })
        }
    }
}

/// `U = L^-T` for the information matrix `M = L L^T`, with `log det(M)`.
pub struct Factor {
    u: DMatrix<f64>,
    /// `U`'s columns down to the diagonal, packed: column `j` is `U_kj`
    /// for `k <= j`, from `j (j + 1) / 2` (what [`product`] reads, in the
    /// order it reads it: 24 KB for 78 unknowns).
    cols: Vec<f64>,
    log_det: f64,
}

impl Factor {
    /// `None` when `m` is not positive definite.
    pub fn new(m: &DMatrix<f64>) -> Option<Factor> {
        let n = m.nrows();
        let l = m.clone().cholesky()?.unpack();
        let log_det = 2.0 * l.diagonal().iter().map(|d| d.ln()).sum::<f64>();
        let l_inv = l.solve_lower_triangular(&DMatrix::identity(n, n))?;
        let u = l_inv.transpose();
        let cols = (0..n)
            .flat_map(|j| (0..=j).map(move |k| (k, j)))
            .map(|kj| u[kj])
            .collect();
        Some(Factor { u, cols, log_det })
    }

    /// `log det(M)`.
    pub fn log_det(&self) -> f64 {
        self.log_det
    }

    /// Column `j` of `U` down to the diagonal.
    #[inline(always)]
    fn col(&self, j: usize) -> &[f64] {
        &self.cols[j * (j + 1) / 2..(j + 1) * (j + 2) / 2]
    }
}

/// A candidate's change of `log det(M)`, with the trace it came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Score {
    /// `log det(I + sign B_c M^-1 B_c^T)`.
    pub gain: f64,
    /// `tr(B_c M^-1 B_c^T)`.
    pub trace: f64,
}

/// Candidates per chunk of work on the threads.
const CHUNK: usize = 16;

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

/// [`scores`] of one chunk of candidates, by the fastest build the
/// processor runs. Every build rounds alike (fused multiply-adds in all of
/// them, lane by lane), so the scores do not depend on the processor.
fn chunk_scores(cands: &CandidateSet, f: &Factor, which: &[usize], sign: f64) -> Vec<Score> {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::simd::has_avx512() {
            // SAFETY: the processor supports AVX-512F and FMA (checked just
            // above), the features the build is compiled for.
            return unsafe { chunk_scores_avx512(cands, f, which, sign) };
        }
        if crate::simd::has_avx2() {
            // SAFETY: the processor supports AVX2 and FMA (checked just
            // above), the features the build is compiled for.
            return unsafe { chunk_scores_avx2(cands, f, which, sign) };
        }
    }
    chunk_scores_body::<Plain>(cands, f, which, sign)
}

/// [`chunk_scores`] compiled for AVX-512, on its registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
unsafe fn chunk_scores_avx512(
    cands: &CandidateSet,
    f: &Factor,
    which: &[usize],
    sign: f64,
) -> Vec<Score> {
    chunk_scores_body::<registers::Simd<crate::simd::Zmm>>(cands, f, which, sign)
}

/// [`chunk_scores`] compiled for AVX2 and FMA, on its registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn chunk_scores_avx2(
    cands: &CandidateSet,
    f: &Factor,
    which: &[usize],
    sign: f64,
) -> Vec<Score> {
    chunk_scores_body::<registers::Simd<crate::simd::Ymm>>(cands, f, which, sign)
}

/// The plain lanes compiled with FMA: what the register builds are
/// checked against to the bit.
#[cfg(all(test, target_arch = "x86_64"))]
#[target_feature(enable = "avx2,fma")]
unsafe fn chunk_scores_plain_fma(
    cands: &CandidateSet,
    f: &Factor,
    which: &[usize],
    sign: f64,
) -> Vec<Score> {
    chunk_scores_body::<Plain>(cands, f, which, sign)
}

/// [`chunk_scores`] without the dispatch, on vectors `V`.
#[inline(always)]
fn chunk_scores_body<V: Vector>(
    cands: &CandidateSet,
    f: &Factor,
    which: &[usize],
    sign: f64,
) -> Vec<Score> {
    let (m, n) = (cands.rows(), cands.unknowns());
    // `C^T` by rows and `K` by rows, each row padded to whole vectors
    // (what the padding lanes hold is never read).
    let stride = m.div_ceil(V::LANES) * V::LANES;
    let mut ct = vec![0.0; n * stride];
    let mut k = vec![0.0; (m + 1) * stride];
    // A loop, not a closure: closures do not take the caller's target
    // features, and the kernels must be inlined into this body.
    let mut out = Vec::with_capacity(which.len());
    for (i, &cand) in which.iter().enumerate() {
        if let Some(&next) = which.get(i + 1) {
            prefetch(cands.raw(next));
        }
        product::<V>(cands.raw_padded(cand), m, f, stride, &mut ct);
        gram::<V>(&ct, m, stride, &mut k);
        let mut trace = 0.0;
        for a in 0..m {
            trace += k[a * stride + a];
        }
        out.push(Score {
            trace,
            gain: log_det_unit_plus(&mut k, m, stride, sign),
        });
    }
    out
}

/// Ask for `values` in the cache ahead of their use: the next candidate's
/// block while this one is scored (the blocks come from memory, in the
/// order of the bounds).
#[inline(always)]
fn prefetch(values: &[f64]) {
    #[cfg(target_arch = "x86_64")]
    for line in values.chunks(8) {
        // SAFETY: SSE is part of x86_64; a prefetch reads nothing.
        unsafe {
            std::arch::x86_64::_mm_prefetch(line.as_ptr().cast(), std::arch::x86_64::_MM_HINT_T0)
        };
    }
}

/// `C^T = U^T B^T` for a block `B` of `m` rows stored by columns (`bt`),
/// into `ct` by rows of `stride` lanes: up to [`MAX_REGS`] registers of
/// `B`'s rows at a time, in chunks ([`product_regs`]).
#[inline(always)]
fn product<V: Vector>(bt: &[f64], m: usize, f: &Factor, stride: usize, ct: &mut [f64]) {
    let regs = stride / V::LANES;
    let mut r0 = 0;
    while r0 < regs {
        let w = (regs - r0).min(MAX_REGS);
        match w {
            1 => product_regs::<V, 1>(bt, m, f, stride, r0, ct),
            2 => product_regs::<V, 2>(bt, m, f, stride, r0, ct),
            3 => product_regs::<V, 3>(bt, m, f, stride, r0, ct),
            4 => product_regs::<V, 4>(bt, m, f, stride, r0, ct),
            _ => product_regs::<V, MAX_REGS>(bt, m, f, stride, r0, ct),
        }
        r0 += w;
    }
}

/// [`product`] for the rows of registers `r0..r0 + W`, two columns `j, j +
/// 1` of `C^T` at a time: `C^T_j = sum_{k <= j} U_kj B^T_k`, term by term
/// in the order of `k` (column `j + 1` takes its last term alone). `bt`
/// is the block followed by at least a register's lanes: lanes past the
/// block's rows read the next column's values (or the padding), and give
/// lanes of `C^T` that nothing reads.
#[inline(always)]
fn product_regs<V: Vector, const W: usize>(
    bt: &[f64],
    m: usize,
    f: &Factor,
    stride: usize,
    r0: usize,
    ct: &mut [f64],
) {
    let n = f.u.nrows();
    let base = r0 * V::LANES;
    // Vector ops in loops, not closures (see `chunk_scores_body`).
    assert!(n * stride <= ct.len() && base + W * V::LANES <= stride);
    assert!((n - 1) * m + stride <= bt.len(), "a padded block");
    let (b, c) = (bt.as_ptr(), ct.as_mut_ptr());
    for j in (0..n).step_by(2) {
        let pair = j + 1 < n;
        let (u0, u1) = (f.col(j), if pair { f.col(j + 1) } else { f.col(j) });
        let mut a0 = [V::zero(); W];
        let mut a1 = [V::zero(); W];
        for (k, (&x0, &x1)) in u0.iter().zip(u1).enumerate() {
            let (x0, x1) = (V::splat(x0), V::splat(x1));
            for i in 0..W {
                // SAFETY: column `k <= j < n`'s register ends within the
                // padded block (asserted).
                let y = unsafe { V::load(b.add(k * m + base + i * V::LANES)) };
                a0[i] = a0[i].fma(x0, y);
                a1[i] = a1[i].fma(x1, y);
            }
        }
        if pair {
            let x1 = V::splat(u1[j + 1]);
            for i in 0..W {
                // SAFETY: as above, for column `j + 1 < n`.
                let y = unsafe { V::load(b.add((j + 1) * m + base + i * V::LANES)) };
                a1[i] = a1[i].fma(x1, y);
            }
        }
        for i in 0..W {
            let at = base + i * V::LANES;
            // SAFETY: rows `j` (and `j + 1` when `pair`) of `ct` hold
            // `stride >= at + LANES` values each (asserted).
            unsafe {
                a0[i].store(c.add(j * stride + at));
                if pair {
                    a1[i].store(c.add((j + 1) * stride + at));
                }
            }
        }
    }
}

/// The upper triangle (and diagonal) of `K = C C^T`, by rows of `stride`
/// into `k`, from `C^T` by rows (`ct`): rows `a, a + 1` at a time, each
/// from the register holding column `a` on ([`gram_regs`]).
#[inline(always)]
fn gram<V: Vector>(ct: &[f64], m: usize, stride: usize, k: &mut [f64]) {
    let regs = stride / V::LANES;
    for a in (0..m).step_by(2) {
        let mut r0 = a / V::LANES;
        while r0 < regs {
            let w = (regs - r0).min(MAX_REGS);
            match w {
                1 => gram_regs::<V, 1>(ct, a, stride, r0, k),
                2 => gram_regs::<V, 2>(ct, a, stride, r0, k),
                3 => gram_regs::<V, 3>(ct, a, stride, r0, k),
                4 => gram_regs::<V, 4>(ct, a, stride, r0, k),
                _ => gram_regs::<V, MAX_REGS>(ct, a, stride, r0, k),
            }
            r0 += w;
        }
    }
}

/// [`gram`]'s rows `a, a + 1` over the columns of registers `r0..r0 + W`:
/// `K_a = sum_j C_aj C^T_j`, term by term in the order of `j`. Row `a +
/// 1` may be `m`, a padding row of `k` that nothing reads.
#[inline(always)]
fn gram_regs<V: Vector, const W: usize>(
    ct: &[f64],
    a: usize,
    stride: usize,
    r0: usize,
    k: &mut [f64],
) {
    let base = r0 * V::LANES;
    let mut a0 = [V::zero(); W];
    let mut a1 = [V::zero(); W];
    assert!(base + W * V::LANES <= stride && a + 1 < stride && (a + 2) * stride <= k.len());
    for row in ct.chunks_exact(stride) {
        let (x0, x1) = (V::splat(row[a]), V::splat(row[a + 1]));
        for i in 0..W {
            // SAFETY: within `row`, of `stride` values (asserted).
            let y = unsafe { V::load(row.as_ptr().add(base + i * V::LANES)) };
            a0[i] = a0[i].fma(x0, y);
            a1[i] = a1[i].fma(x1, y);
        }
    }
    for i in 0..W {
        let at = base + i * V::LANES;
        // SAFETY: rows `a, a + 1` of `k` hold `stride >= at + LANES` values
        // each (asserted).
        unsafe {
            a0[i].store(k.as_mut_ptr().add(a * stride + at));
            a1[i].store(k.as_mut_ptr().add((a + 1) * stride + at));
        }
    }
}

/// `log det(I + sign K)` for a symmetric `m x m` matrix `K` whose rows lie
/// `stride` apart in `k`, factorised in place as `U^T D U` (`U` unit upper
/// triangular; only the upper triangle is read, and it is left holding
/// `D U`); `-inf` when `I + sign K` is not positive definite.
/// Right-looking: each pivot's row, once known, updates the rows below it
/// along their length, which vectorises. No square root and one division
/// per pivot; the log is taken once, of the pivots' product, unless that
/// product leaves the normal range (then pivot by pivot).
#[inline(always)]
pub fn log_det_unit_plus(k: &mut [f64], m: usize, stride: usize, sign: f64) -> f64 {
    for a in 0..m {
        let row = &mut k[a * stride + a..a * stride + m];
        if sign < 0.0 {
            for x in row.iter_mut() {
                *x = -*x;
            }
        }
        row[0] += 1.0;
    }
    let mut product = 1.0;
    for a in 0..m {
        let (head, below) = k.split_at_mut((a + 1) * stride);
        let row = &head[a * stride..a * stride + m];
        let d = row[a];
        if !(d > 0.0) {
            return f64::NEG_INFINITY;
        }
        product *= d;
        let r = 1.0 / d;
        for (b, lower) in (a + 1..m).zip(below.chunks_mut(stride)) {
            let x = row[b] * r;
            for (y, p) in lower[b..m].iter_mut().zip(&row[b..]) {
                *y -= x * p;
            }
        }
    }
    if product.is_normal() {
        return product.ln();
    }
    (0..m).map(|a| k[a * stride + a].ln()).sum()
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
        assert!((log_det_unit_plus(&mut work, 7, 7, 1.0) - reference).abs() < 1e-12);
        // I - K with K = 2 I is not positive definite.
        let mut bad = (DMatrix::<f64>::identity(3, 3) * -2.0).as_slice().to_vec();
        assert_eq!(log_det_unit_plus(&mut bad, 3, 3, 1.0), f64::NEG_INFINITY);
    }

    /// Against nalgebra's Cholesky factorisation on 18 x 18 matrices of
    /// both signs of the update, with rows padded to 20 (the third is not
    /// positive definite), and a product of pivots that underflows.
    #[test]
    fn unit_plus_log_det_of_both_signs_equals_nalgebra() {
        for (seed, scale, finite) in [(1, 1.0_f64, true), (2, -0.5, true), (3, -2.0, false)] {
            let a = DMatrix::from_fn(18, 30, |i, j| ((i * 31 + j * 7 + seed) as f64 * 0.61).sin());
            let aat = &a * a.transpose();
            // Negative scales relative to the largest eigenvalue.
            let factor = scale.abs()
                * if scale > 0.0 {
                    1.0
                } else {
                    1.0 / aat.symmetric_eigenvalues().max()
                };
            let sign = scale.signum();
            let mut padded = vec![f64::NAN; 19 * 20];
            for i in 0..18 {
                for j in 0..18 {
                    padded[i * 20 + j] = aat[(i, j)] * factor;
                }
            }
            let got = log_det_unit_plus(&mut padded, 18, 20, sign);
            let reference =
                super::super::detmax::log_det(&(DMatrix::identity(18, 18) + aat * (factor * sign)));
            match reference {
                Some(r) => {
                    assert!(finite);
                    assert!(
                        (got - r).abs() < 1e-12 * (1.0 + r.abs()),
                        "{got} against {r}"
                    );
                }
                None => {
                    assert!(!finite);
                    assert_eq!(got, f64::NEG_INFINITY);
                }
            }
        }
        // I - K with K = (1 - 1e-10) I over 40 rows: the pivots' product
        // (about 1e-400) underflows, and the log is summed pivot by pivot.
        let kk = 1.0 - 1e-10;
        let mut k: Vec<f64> = (0..1600)
            .map(|i| if i % 41 == 0 { kk } else { 0.0 })
            .collect();
        let got = log_det_unit_plus(&mut k, 40, 40, -1.0);
        let expect = 40.0 * (1.0 - kk).ln();
        assert!(expect < -900.0);
        assert!(
            (got - expect).abs() < 1e-9 * expect.abs(),
            "{got} against {expect}"
        );
    }

    /// `k` candidate blocks of `m x n` with values in `[-0.5, 0.5)`.
    fn random_set(k: usize, m: usize, n: usize) -> CandidateSet {
        let mut x = 0.123_f64;
        let data: Vec<f64> = (0..k * m * n)
            .map(|_| {
                x = (x * 3.7 + 0.31).fract();
                x - 0.5
            })
            .collect();
        CandidateSet::from_blocks(data, m, n)
    }

    /// The register builds and the plain lanes give the same scores to
    /// the bit (all fused), each where the processor has it, for blocks of
    /// 18 rows (five AVX2 registers, three AVX-512 ones, both with padding
    /// lanes), 13 and 25 (more than [`MAX_REGS`] AVX2 registers: two
    /// chunks), over 78, 37 (odd: a last column without its pair) and 20
    /// unknowns.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_register_builds_equal_the_plain_build_to_the_bit() {
        use crate::simd::Build;
        for build in crate::simd::testable_builds() {
            for (m, n) in [(18, 78), (13, 37), (25, 20)] {
                let cands = random_set(40, m, n);
                let info = cands.information(&(0..12).collect::<Vec<_>>());
                let f = Factor::new(&info).unwrap();
                let which: Vec<usize> = (12..40).collect();
                for sign in [1.0, -1.0] {
                    // SAFETY: the build runs on this processor.
                    let (fast, plain) = unsafe {
                        let fast = match build {
                            Build::Avx512 => chunk_scores_avx512(&cands, &f, &which, sign),
                            Build::Avx2 => chunk_scores_avx2(&cands, &f, &which, sign),
                        };
                        (fast, chunk_scores_plain_fma(&cands, &f, &which, sign))
                    };
                    assert_eq!(fast.len(), which.len());
                    for (a, b) in fast.iter().zip(&plain) {
                        assert_eq!(a.gain.to_bits(), b.gain.to_bits(), "{build:?}");
                        assert_eq!(a.trace.to_bits(), b.trace.to_bits(), "{build:?}");
                    }
                    assert!(fast.iter().all(|s| s.trace.is_finite()));
                }
            }
        }
    }

    /// Scores against nalgebra's dense products, adding outside candidates
    /// and removing design members, with blocks of 13 rows over 37
    /// unknowns and of 25 over 20.
    #[test]
    fn scores_equal_dense_products() {
        for (m, n) in [(13, 37), (25, 20)] {
            scores_equal_dense_products_at(m, n);
        }
    }

    fn scores_equal_dense_products_at(m: usize, n: usize) {
        let cands = random_set(30, m, n);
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
