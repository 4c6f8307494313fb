//! The vector registers of the hand-blocked kernels (the normal
//! equations' batch products and latent rows): one trait, [`Reg`], with an
//! AVX-512 build ([`Zmm`], eight lanes) and an AVX2 build ([`Ymm`], four
//! lanes), so that each kernel is written once and compiled for both
//! (x86-64 only; elsewhere the kernels' plain builds run). The loads and
//! stores are unaligned and masked: lanes past the mask are
//! neither read nor written, and load as zero; a whole register also has
//! a plain load.
//!
//! Every operation of a register is the same lane by lane in both builds
//! (one fused multiply-add per lane), so a kernel gives the same bits in
//! either.

/// One vector register of `f64` lanes.
///
/// The methods are `unsafe`: they may be called only where the
/// processor has the register's instruction set (see each type), and the
/// pointers of the masked loads and stores must be valid for the lanes
/// in the mask.
pub(crate) trait Reg: Copy {
    /// Lanes per register.
    const LANES: usize;
    /// Registers of rows per tile of the symmetric rank-`k` kernel: what
    /// fits the register file with six columns of accumulators.
    const TILE_REGS: usize;
    /// A set of lanes.
    type Mask: Copy;

    /// The first `n` lanes (all of them when `n >= LANES`).
    unsafe fn first(n: usize) -> Self::Mask;
    /// All lanes zero.
    unsafe fn zero() -> Self;
    /// `x` in every lane.
    unsafe fn splat(x: f64) -> Self;
    /// The lanes of `m` from `p`, zero elsewhere.
    unsafe fn load(m: Self::Mask, p: *const f64) -> Self;
    /// Every lane from `p` (an unmasked load, the cheapest).
    unsafe fn load_all(p: *const f64) -> Self;
    /// The lanes of `m` to `p`; the others are left as they are.
    unsafe fn store(self, m: Self::Mask, p: *mut f64);
    /// `self + a b`, fused.
    unsafe fn fma(self, a: Self, b: Self) -> Self;
    /// `self - a b`, fused.
    unsafe fn fnma(self, a: Self, b: Self) -> Self;
}

use std::arch::x86_64::{
    __m256d, __m256i, __m512d, _mm256_cmpgt_epi64, _mm256_fmadd_pd, _mm256_fnmadd_pd,
    _mm256_loadu_pd, _mm256_maskload_pd, _mm256_maskstore_pd, _mm256_set1_epi64x, _mm256_set1_pd,
    _mm256_setr_epi64x, _mm256_setzero_pd, _mm256_storeu_pd, _mm512_fmadd_pd, _mm512_fnmadd_pd,
    _mm512_loadu_pd, _mm512_mask_storeu_pd, _mm512_maskz_loadu_pd, _mm512_set1_pd,
    _mm512_setzero_pd,
};

/// An AVX-512 register: its operations need AVX-512F.
#[derive(Clone, Copy)]
pub(crate) struct Zmm(__m512d);

impl Reg for Zmm {
    const LANES: usize = 8;
    const TILE_REGS: usize = 4;
    type Mask = u8;

    #[inline(always)]
    unsafe fn first(n: usize) -> u8 {
        ((1u32 << n.min(8)) - 1) as u8
    }

    #[inline(always)]
    unsafe fn zero() -> Zmm {
        Zmm(_mm512_setzero_pd())
    }

    #[inline(always)]
    unsafe fn splat(x: f64) -> Zmm {
        Zmm(_mm512_set1_pd(x))
    }

    #[inline(always)]
    unsafe fn load(m: u8, p: *const f64) -> Zmm {
        Zmm(_mm512_maskz_loadu_pd(m, p))
    }

    #[inline(always)]
    unsafe fn load_all(p: *const f64) -> Zmm {
        Zmm(_mm512_loadu_pd(p))
    }

    #[inline(always)]
    unsafe fn store(self, m: u8, p: *mut f64) {
        _mm512_mask_storeu_pd(p, m, self.0)
    }

    #[inline(always)]
    unsafe fn fma(self, a: Zmm, b: Zmm) -> Zmm {
        Zmm(_mm512_fmadd_pd(a.0, b.0, self.0))
    }

    #[inline(always)]
    unsafe fn fnma(self, a: Zmm, b: Zmm) -> Zmm {
        Zmm(_mm512_fnmadd_pd(a.0, b.0, self.0))
    }
}

/// An AVX2 register: its operations need AVX2 and FMA.
#[derive(Clone, Copy)]
pub(crate) struct Ymm(__m256d);

/// The lanes of an AVX2 mask, and whether it holds all four: a whole
/// register moves with a plain load or store, which costs less than a
/// masked one.
#[derive(Clone, Copy)]
pub(crate) struct YmmMask {
    lanes: __m256i,
    all: bool,
}

impl Reg for Ymm {
    const LANES: usize = 4;
    const TILE_REGS: usize = 2;
    type Mask = YmmMask;

    #[inline(always)]
    unsafe fn first(n: usize) -> YmmMask {
        let n = n.min(4);
        YmmMask {
            lanes: _mm256_cmpgt_epi64(_mm256_set1_epi64x(n as i64), _mm256_setr_epi64x(0, 1, 2, 3)),
            all: n == 4,
        }
    }

    #[inline(always)]
    unsafe fn zero() -> Ymm {
        Ymm(_mm256_setzero_pd())
    }

    #[inline(always)]
    unsafe fn splat(x: f64) -> Ymm {
        Ymm(_mm256_set1_pd(x))
    }

    #[inline(always)]
    unsafe fn load(m: YmmMask, p: *const f64) -> Ymm {
        if m.all {
            Ymm(_mm256_loadu_pd(p))
        } else {
            Ymm(_mm256_maskload_pd(p, m.lanes))
        }
    }

    #[inline(always)]
    unsafe fn load_all(p: *const f64) -> Ymm {
        Ymm(_mm256_loadu_pd(p))
    }

    #[inline(always)]
    unsafe fn store(self, m: YmmMask, p: *mut f64) {
        if m.all {
            _mm256_storeu_pd(p, self.0)
        } else {
            _mm256_maskstore_pd(p, m.lanes, self.0)
        }
    }

    #[inline(always)]
    unsafe fn fma(self, a: Ymm, b: Ymm) -> Ymm {
        Ymm(_mm256_fmadd_pd(a.0, b.0, self.0))
    }

    #[inline(always)]
    unsafe fn fnma(self, a: Ymm, b: Ymm) -> Ymm {
        Ymm(_mm256_fnmadd_pd(a.0, b.0, self.0))
    }
}

/// Whether this processor runs the [`Zmm`] builds (AVX-512F and FMA).
#[inline]
pub(crate) fn has_avx512() -> bool {
    std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("fma")
}

/// Whether this processor runs the [`Ymm`] builds (AVX2 and FMA).
#[inline]
pub(crate) fn has_avx2() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// A register build, for the tests that compare them with the plain one.
#[cfg(test)]
#[derive(Clone, Copy, Debug)]
pub(crate) enum Build {
    Avx512,
    Avx2,
}

/// The register builds this processor runs (says which are skipped). A
/// processor with neither fails: the tests comparing builds would check
/// nothing.
#[cfg(test)]
pub(crate) fn testable_builds() -> Vec<Build> {
    let mut builds = Vec::new();
    if has_avx512() {
        builds.push(Build::Avx512);
    } else {
        eprintln!("the AVX-512 build is not tested: no AVX-512F and FMA on this processor");
    }
    if has_avx2() {
        builds.push(Build::Avx2);
    }
    assert!(
        !builds.is_empty(),
        "this processor runs neither register build"
    );
    builds
}
