//! The change of `log det(M)` when a candidate's block `B` joins or leaves
//! a design: `log det(I +- B M^-1 B^T)`, for many candidates at once. With
//! `M = L L^T` and `U = L^-T` (upper triangular), `B M^-1 B^T = C C^T` for
//! `C = B U`: one product per candidate that skips `U`'s zero triangle
//! (about 40 % of the dense product's work), then `C C^T` and a small
//! Cholesky factorisation per candidate. The products are a kernel of
//! their own ([`product`], [`gram`]): blocked six rows by two groups of
//! eight columns, read straight from the candidate set, and compiled for
//! AVX-512 or for AVX2 with FMA, whichever the processor has (on AVX2 one
//! group at a time, see [`Vector::WIDE`]). The general matrix-product
//! kernels spent half their time packing and gathering at these sizes.

use super::detmax::CandidateSet;
use nalgebra::DMatrix;

/// Columns per group: the lanes of an AVX-512 register.
const LANES: usize = 8;

/// One group of columns, aligned to a cache line, so that no register
/// build's load of it is split across two lines.
#[derive(Clone, Copy, Default)]
#[repr(C, align(64))]
struct Lanes([f64; LANES]);

impl Lanes {
    /// The sum of the lanes, pairwise.
    #[inline(always)]
    fn sum(&self) -> f64 {
        let s = &self.0;
        ((s[0] + s[4]) + (s[2] + s[6])) + ((s[1] + s[5]) + (s[3] + s[7]))
    }
}

/// The vector operations of the kernels, on one group of lanes: plain
/// arrays, or the registers of [`crate::simd`] ([`registers::Group`]).
/// Written out for the registers because the compiler's vectoriser turned the plain
/// accumulators of [`gram`] into gathers.
trait Vector: Copy {
    /// Whether one value holds a whole group in one register, with
    /// registers to spare: the kernels then work on two groups of columns
    /// at a time. A value of two AVX2 registers takes one group at a time
    /// (and narrower blocks of `K`), so that the accumulators stay in
    /// registers. Either way every entry takes the same operations.
    const WIDE: bool = true;
    /// All lanes zero.
    fn zero() -> Self;
    /// A group's lanes.
    fn load(x: &Lanes) -> Self;
    /// `x` in every lane.
    fn splat(x: f64) -> Self;
    /// `self + a b`, lane by lane, fused.
    fn fma(self, a: Self, b: Self) -> Self;
    /// The lanes.
    fn lanes(self) -> Lanes;
}

impl Vector for Lanes {
    #[inline(always)]
    fn zero() -> Lanes {
        Lanes::default()
    }

    #[inline(always)]
    fn load(x: &Lanes) -> Lanes {
        *x
    }

    #[inline(always)]
    fn splat(x: f64) -> Lanes {
        Lanes([x; LANES])
    }

    #[inline(always)]
    fn fma(self, a: Lanes, b: Lanes) -> Lanes {
        Lanes(std::array::from_fn(|l| a.0[l].mul_add(b.0[l], self.0[l])))
    }

    #[inline(always)]
    fn lanes(self) -> Lanes {
        self
    }
}

/// A group of lanes in the registers of [`crate::simd`]: one AVX-512
/// register ([`registers::Zmm1`]) or two AVX2 ones ([`registers::Ymm2`]).
#[cfg(target_arch = "x86_64")]
mod registers {
    use super::{Lanes, Vector, LANES};
    use crate::simd::{Reg, Ymm, Zmm};

    /// One group of [`LANES`] lanes as `N` registers `R`. Used only by the
    /// builds that run after the processor was checked for `R`'s
    /// instruction set ([`super::chunk_scores_avx512`],
    /// [`super::chunk_scores_avx2`]): that check is what makes its
    /// operations sound.
    #[derive(Clone, Copy)]
    pub(super) struct Group<R, const N: usize>([R; N]);

    /// One AVX-512 register per group.
    pub(super) type Zmm1 = Group<Zmm, 1>;
    /// Two AVX2 registers per group.
    pub(super) type Ymm2 = Group<Ymm, 2>;

    // Loops, not closures: closures do not take the caller's target
    // features, and the registers' operations must be inlined.
    impl<R: Reg, const N: usize> Vector for Group<R, N> {
        const WIDE: bool = N == 1;

        #[inline(always)]
        fn zero() -> Self {
            // SAFETY: `R`'s instructions are present (see the type's doc).
            Group([unsafe { R::zero() }; N])
        }

        #[inline(always)]
        fn load(x: &Lanes) -> Self {
            debug_assert_eq!(N * R::LANES, LANES);
            // SAFETY: as above; `x` holds `N * R::LANES` lanes.
            unsafe {
                let all = R::first(R::LANES);
                let mut out = [R::zero(); N];
                for (i, o) in out.iter_mut().enumerate() {
                    *o = R::load(all, x.0.as_ptr().add(i * R::LANES));
                }
                Group(out)
            }
        }

        #[inline(always)]
        fn splat(x: f64) -> Self {
            // SAFETY: as above.
            Group([unsafe { R::splat(x) }; N])
        }

        #[inline(always)]
        fn fma(self, a: Self, b: Self) -> Self {
            let mut out = self.0;
            for i in 0..N {
                // SAFETY: as above.
                out[i] = unsafe { out[i].fma(a.0[i], b.0[i]) };
            }
            Group(out)
        }

        #[inline(always)]
        fn lanes(self) -> Lanes {
            let mut out = Lanes::default();
            // SAFETY: as above; `out` holds `N * R::LANES` lanes.
            unsafe {
                let all = R::first(R::LANES);
                for (i, r) in self.0.iter().enumerate() {
                    r.store(all, out.0.as_mut_ptr().add(i * R::LANES));
                }
            }
            out
        }
    }
}

/// `U = L^-T` for the information matrix `M = L L^T`, with `log det(M)`.
pub struct Factor {
    u: DMatrix<f64>,
    /// `U` in panels of two groups of [`LANES`] columns (zero-padded to
    /// an even number of groups), each panel by rows down to the last row
    /// with a nonzero in it: what [`product`] reads, in the order it reads
    /// it (30 KB for 78 unknowns, within the first-level cache).
    panels: Vec<[Lanes; 2]>,
    /// Groups of columns (even).
    stride: usize,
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
        let stride = n.div_ceil(2 * LANES) * 2;
        let mut panels = Vec::new();
        for g in (0..stride).step_by(2) {
            for k in 0..panel_rows(n, g) {
                panels.push(std::array::from_fn(|h| {
                    Lanes(std::array::from_fn(|l| {
                        let j = (g + h) * LANES + l;
                        if j < n {
                            u[(k, j)]
                        } else {
                            0.0
                        }
                    }))
                }));
            }
        }
        Some(Factor {
            u,
            panels,
            stride,
            log_det,
        })
    }

    /// `log det(M)`.
    pub fn log_det(&self) -> f64 {
        self.log_det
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
/// them), so the scores do not depend on the processor.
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
    chunk_scores_body::<Lanes>(cands, f, which, sign)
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
    chunk_scores_body::<registers::Zmm1>(cands, f, which, sign)
}

/// [`chunk_scores`] compiled for AVX2 and FMA, on pairs of its registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn chunk_scores_avx2(
    cands: &CandidateSet,
    f: &Factor,
    which: &[usize],
    sign: f64,
) -> Vec<Score> {
    chunk_scores_body::<registers::Ymm2>(cands, f, which, sign)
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
    chunk_scores_body::<Lanes>(cands, f, which, sign)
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
    let zero = vec![0.0; n];
    let mut c = vec![Lanes::default(); m.next_multiple_of(ROWS).next_multiple_of(4) * f.stride];
    let mut k = vec![0.0; m * m];
    // A loop, not a closure: closures do not take the caller's target
    // features, and the kernels must be inlined into this body.
    let mut out = Vec::with_capacity(which.len());
    for (i, &cand) in which.iter().enumerate() {
        if let Some(&next) = which.get(i + 1) {
            prefetch(cands.raw(next));
        }
        product::<V>(cands.raw(cand), n, f, &zero, &mut c);
        gram::<V>(&c, m, f.stride, sign, &mut k);
        let mut trace = 0.0;
        for a in 0..m {
            trace += k[a * m + a];
        }
        out.push(Score {
            trace: sign * trace,
            gain: log_det_unit_plus(&mut k, m),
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
    for line in values.chunks(LANES) {
        // SAFETY: SSE is part of x86_64; a prefetch reads nothing.
        unsafe {
            std::arch::x86_64::_mm_prefetch(line.as_ptr().cast(), std::arch::x86_64::_MM_HINT_T0)
        };
    }
}

/// Rows of `B` per block of [`product`]: the built-in methods' blocks have
/// 6, 12 or 18 rows.
const ROWS: usize = 6;

/// `C = B U` for a block `B` by rows (`n` columns), into `c` by rows of
/// `f.stride` groups: [`ROWS`] rows of `B` and two groups of columns at a
/// time, in twelve accumulators (one group at a time, in six, for values
/// that are not [`Vector::WIDE`]: each over the pair's rows, so every
/// entry takes the same operations). Group pair `g, g + 1` needs only the
/// rows `k < 8 (g + 2)` of `U`: the rest of its columns is `U`'s zero
/// triangle. Rows past the block's end read `zero`.
#[inline(always)]
fn product<V: Vector>(b: &[f64], n: usize, f: &Factor, zero: &[f64], c: &mut [Lanes]) {
    let m = b.len() / n;
    let stride = f.stride;
    for q in (0..m).step_by(ROWS) {
        let mut r = [zero; ROWS];
        for (i, ri) in r.iter_mut().enumerate() {
            if q + i < m {
                *ri = &b[(q + i) * n..(q + i + 1) * n];
            }
        }
        let mut panel = f.panels.as_slice();
        for g in (0..stride).step_by(2) {
            let (this, rest) = panel.split_at(panel_rows(n, g));
            panel = rest;
            if !V::WIDE {
                for h in 0..2 {
                    let mut acc = [V::zero(); ROWS];
                    for (k, u) in this.iter().enumerate() {
                        let u = V::load(&u[h]);
                        for (i, ri) in r.iter().enumerate() {
                            acc[i] = acc[i].fma(V::splat(ri[k]), u);
                        }
                    }
                    for (i, a) in acc.iter().enumerate() {
                        c[(q + i) * stride + g + h] = a.lanes();
                    }
                }
                continue;
            }
            let mut acc = [V::zero(); 2 * ROWS];
            for (k, [u0, u1]) in this.iter().enumerate() {
                let (u0, u1) = (V::load(u0), V::load(u1));
                for (i, ri) in r.iter().enumerate() {
                    let x = V::splat(ri[k]);
                    acc[2 * i] = acc[2 * i].fma(x, u0);
                    acc[2 * i + 1] = acc[2 * i + 1].fma(x, u1);
                }
            }
            for i in 0..ROWS {
                c[(q + i) * stride + g] = acc[2 * i].lanes();
                c[(q + i) * stride + g + 1] = acc[2 * i + 1].lanes();
            }
        }
    }
}

/// Rows of `U` with a nonzero in the panel of groups `g, g + 1`: `U` is
/// upper triangular, so those below `8 (g + 2)`.
fn panel_rows(n: usize, g: usize) -> usize {
    n.min(LANES * (g + 2))
}

/// The upper triangle (and diagonal) of `K = sign C C^T` by rows, for the
/// first `m` rows of `c` (`stride` groups each; `c` holds whole fours of
/// rows, zero past `m`): blocks of two rows by four (by two for values of
/// two registers, see [`Vector::WIDE`]), in accumulators summed
/// lane-wise, then across their lanes.
#[inline(always)]
fn gram<V: Vector>(c: &[Lanes], m: usize, stride: usize, sign: f64, k: &mut [f64]) {
    if V::WIDE {
        gram_blocks::<V, 4>(c, m, stride, sign, k);
    } else {
        gram_blocks::<V, 2>(c, m, stride, sign, k);
    }
}

/// [`gram`] in blocks of two rows by `B` (which divides four).
#[inline(always)]
fn gram_blocks<V: Vector, const B: usize>(
    c: &[Lanes],
    m: usize,
    stride: usize,
    sign: f64,
    k: &mut [f64],
) {
    let row = |i: usize| &c[i * stride..(i + 1) * stride];
    for a0 in (0..m).step_by(2) {
        let ra = [row(a0), row(a0 + 1)];
        for b0 in (a0 - a0 % B..m).step_by(B) {
            let rb: [&[Lanes]; B] = std::array::from_fn(|j| row(b0 + j));
            let mut acc = [[V::zero(); B]; 2];
            for g in 0..stride {
                let a = [V::load(&ra[0][g]), V::load(&ra[1][g])];
                let b: [V; B] = std::array::from_fn(|j| V::load(&rb[j][g]));
                for (i, ai) in a.iter().enumerate() {
                    for (j, bj) in b.iter().enumerate() {
                        acc[i][j] = acc[i][j].fma(*ai, *bj);
                    }
                }
            }
            for (i, row_acc) in acc.iter().enumerate() {
                for (j, s) in row_acc.iter().enumerate() {
                    let (a, b) = (a0 + i, b0 + j);
                    if a < m && b < m && b >= a {
                        k[a * m + b] = sign * s.lanes().sum();
                    }
                }
            }
        }
    }
}

/// `log det(I + K)` for a symmetric `m x m` matrix `K`, factorised in place
/// (`I + K = U^T U`, `U` written over the upper triangle by rows; only
/// that triangle is read); `-inf` when `I + K` is not positive definite.
/// Right-looking: each row of `U`, once known, updates the rows below it
/// along their length, which vectorises; every entry takes the same
/// operations in the same order as the dot-product form.
#[inline(always)]
pub fn log_det_unit_plus(k: &mut [f64], m: usize) -> f64 {
    for a in 0..m {
        k[a * m + a] += 1.0;
    }
    let mut sum = 0.0;
    for a in 0..m {
        let (head, below) = k.split_at_mut((a + 1) * m);
        let row = &mut head[a * m..];
        let d = row[a];
        if !(d > 0.0) {
            return f64::NEG_INFINITY;
        }
        let u = d.sqrt();
        sum += u.ln();
        row[a] = u;
        for x in &mut row[a + 1..] {
            *x /= u;
        }
        for (b, lower) in (a + 1..m).zip(below.chunks_exact_mut(m)) {
            let x = row[b];
            for (y, r) in lower[b..].iter_mut().zip(&row[b..]) {
                *y -= x * r;
            }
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

    /// The dot-product (left-looking) form the right-looking one replaced.
    fn left_looking(k: &mut [f64], m: usize) -> f64 {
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

    /// Same operations in the same order: the same bits, on 18 x 18
    /// matrices of both signs of the update (the third is not positive
    /// definite: both give `-inf`, and the factors are then not compared).
    #[test]
    fn right_looking_equals_left_looking_to_the_bit() {
        for (seed, scale, finite) in [(1, 1.0, true), (2, -0.5, true), (3, -2.0, false)] {
            let a = DMatrix::from_fn(18, 30, |i, j| ((i * 31 + j * 7 + seed) as f64 * 0.61).sin());
            let aat = &a * a.transpose();
            // Negative scales relative to the largest eigenvalue.
            let sign = if scale > 0.0 {
                scale
            } else {
                scale / aat.symmetric_eigenvalues().max()
            };
            let k = (aat * sign).as_slice().to_vec();
            let (mut x, mut y) = (k.clone(), k);
            let got = log_det_unit_plus(&mut x, 18);
            assert_eq!(got.to_bits(), left_looking(&mut y, 18).to_bits());
            assert_eq!(got.is_finite(), finite, "{got}");
            if !finite {
                continue;
            }
            for a in 0..18 {
                for b in a..18 {
                    assert_eq!(x[a * 18 + b].to_bits(), y[a * 18 + b].to_bits());
                }
            }
        }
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
    /// 18 rows (three of the product's blocks) and of 13 (a partial one),
    /// over 78 and 37 unknowns.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_register_builds_equal_the_plain_build_to_the_bit() {
        use crate::simd::Build;
        for build in crate::simd::testable_builds() {
            for (m, n) in [(18, 78), (13, 37)] {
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
    /// and removing design members.
    #[test]
    fn scores_equal_dense_products() {
        let (m, n) = (13, 37);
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
