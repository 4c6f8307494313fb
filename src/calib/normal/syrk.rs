//! `H +- B^T B` on and above the diagonal, for `k` rows of `B` stored
//! row-major (a batch of the normal equations): the symmetric rank-`k`
//! update, read straight from the rows. Blocked four registers of eight
//! rows of `H` by six of its columns, over passes of [`PASS`] rows of `B`
//! (within the first-level cache), and compiled for AVX-512 where the
//! processor has it. The general matrix-product kernels spent 40 % of
//! their time packing both operands at these sizes.
//!
//! Every element is `H[a, b]` followed by one fused multiply-add per row
//! of `B`, in row order, in every build: the results do not depend on the
//! build nor on [`PASS`].

/// Rows of `H` per register.
const LANES: usize = 8;
/// Columns of `H` per tile.
const COLS: usize = 6;
/// Rows of `B` per pass over the tiles.
const PASS: usize = 64;

/// `h[a + b w] += s sum_l rows[l w + a] rows[l w + b]` for `a <= b < w`,
/// `s` -1 when `subtract` and 1 otherwise (`h` a column-major `w x w`
/// matrix, `rows` `k x w` row-major). Entries below the diagonal are left
/// as they were.
pub(super) fn syrk_upper(rows: &[f64], k: usize, w: usize, h: &mut [f64], subtract: bool) {
    assert!(
        rows.len() >= k * w && h.len() >= w * w,
        "operands in bounds"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the processor supports AVX-512F (checked just above);
            // the assertion keeps every access within the slices.
            unsafe { zmm::syrk(rows, k, w, h, subtract) };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the processor supports AVX2 and FMA (checked just above).
            unsafe { syrk_fma(rows, k, w, h, subtract) };
            return;
        }
    }
    syrk_plain(rows, k, w, h, subtract);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn syrk_fma(rows: &[f64], k: usize, w: usize, h: &mut [f64], subtract: bool) {
    syrk_plain(rows, k, w, h, subtract);
}

/// The plain build: column by column, row by row of `B`, vectorised over
/// the rows of `H` (the same operations in the same order per element).
#[inline(always)]
fn syrk_plain(rows: &[f64], k: usize, w: usize, h: &mut [f64], subtract: bool) {
    for b in 0..w {
        let col = &mut h[b * w..b * w + b + 1];
        for l in 0..k {
            let row = &rows[l * w..(l + 1) * w];
            let y = if subtract { -row[b] } else { row[b] };
            for (c, x) in col.iter_mut().zip(&row[..=b]) {
                *c = x.mul_add(y, *c);
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
pub(super) use zmm::mask;

/// Whether this processor runs both the AVX-512 and the FMA builds, which
/// the tests comparing them to the bit need (says so when it does not).
#[cfg(all(test, target_arch = "x86_64"))]
pub(super) fn registers_testable() -> bool {
    let yes = std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("fma");
    if !yes {
        eprintln!("skipped: no AVX-512F and FMA on this processor");
    }
    yes
}

/// The AVX-512 build.
#[cfg(target_arch = "x86_64")]
mod zmm {
    use super::{COLS, LANES, PASS};
    use std::arch::x86_64::{
        _mm512_fmadd_pd, _mm512_fnmadd_pd, _mm512_mask_storeu_pd, _mm512_maskz_loadu_pd,
        _mm512_set1_pd, _mm512_setzero_pd,
    };

    /// The lanes of the register at row `a0` that lie below `end`.
    #[inline(always)]
    pub(in crate::calib::normal) fn mask(a0: usize, end: usize) -> u8 {
        let n = end.saturating_sub(a0).min(LANES);
        ((1u32 << n) - 1) as u8
    }

    /// See [`super::syrk_upper`].
    ///
    /// # Safety
    /// AVX-512F is present, `rows` holds `k x w` values and `h` `w x w`.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn syrk(rows: &[f64], k: usize, w: usize, h: &mut [f64], subtract: bool) {
        for l0 in (0..k).step_by(PASS) {
            let pass = &rows[l0 * w..];
            let kc = PASS.min(k - l0);
            for b0 in (0..w).step_by(COLS) {
                // Registers of rows of H that reach the tile's last column.
                let regs = (b0 + COLS).min(w).div_ceil(LANES);
                let mut v = 0;
                while v < regs {
                    let t = Tile {
                        pass,
                        kc,
                        w,
                        b0,
                        a0: v * LANES,
                    };
                    let r = match (regs - v, subtract) {
                        (4.., false) => tile::<4, false>(t, h),
                        (4.., true) => tile::<4, true>(t, h),
                        (3, false) => tile::<3, false>(t, h),
                        (3, true) => tile::<3, true>(t, h),
                        (2, false) => tile::<2, false>(t, h),
                        (2, true) => tile::<2, true>(t, h),
                        (_, false) => tile::<1, false>(t, h),
                        (_, true) => tile::<1, true>(t, h),
                    };
                    v += r;
                }
            }
        }
    }

    /// One tile: `R` registers of rows of `H` from row `a0`, by the
    /// [`COLS`] columns from `b0`, over one pass of rows of `B`.
    #[derive(Clone, Copy)]
    struct Tile<'a> {
        pass: &'a [f64],
        kc: usize,
        w: usize,
        b0: usize,
        a0: usize,
    }

    /// Add one tile; returns `R`. Lanes below the diagonal or past `w` are
    /// neither stored nor, for `B`, loaded.
    #[inline(always)]
    unsafe fn tile<const R: usize, const NEG: bool>(t: Tile, h: &mut [f64]) -> usize {
        let Tile {
            pass,
            kc,
            w,
            b0,
            a0,
        } = t;
        let cols = COLS.min(w - b0);
        let mut store = [[0u8; COLS]; R];
        let mut load = [0u8; R];
        let mut acc = [[_mm512_setzero_pd(); COLS]; R];
        for r in 0..R {
            let ar = a0 + r * LANES;
            load[r] = mask(ar, w);
            for c in 0..cols {
                store[r][c] = mask(ar, (b0 + c + 1).min(w));
                let at = h.as_ptr().add(ar + (b0 + c) * w);
                acc[r][c] = _mm512_maskz_loadu_pd(store[r][c], at);
            }
        }
        for l in 0..kc {
            let row = pass.as_ptr().add(l * w);
            let mut x = [_mm512_setzero_pd(); R];
            for r in 0..R {
                x[r] = _mm512_maskz_loadu_pd(load[r], row.add(a0 + r * LANES));
            }
            for c in 0..COLS {
                // A column past `w` repeats the last one and is not stored.
                let y = _mm512_set1_pd(*row.add(b0 + c.min(cols - 1)));
                for r in 0..R {
                    acc[r][c] = if NEG {
                        _mm512_fnmadd_pd(x[r], y, acc[r][c])
                    } else {
                        _mm512_fmadd_pd(x[r], y, acc[r][c])
                    };
                }
            }
        }
        for r in 0..R {
            for c in 0..cols {
                let at = h.as_mut_ptr().add(a0 + r * LANES + (b0 + c) * w);
                _mm512_mask_storeu_pd(at, store[r][c], acc[r][c]);
            }
        }
        R
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    fn rows(k: usize, w: usize) -> Vec<f64> {
        (0..k * w)
            .map(|i| ((i * 37 % 101) as f64 - 50.0) / 7.0 + 1e-3 * (i % 13) as f64)
            .collect()
    }

    /// Against the dense product, for widths of one partial register, of
    /// several tiles with short last ones, and passes of `B` with a short
    /// last one; entries below the diagonal untouched.
    #[test]
    fn upper_update_equals_the_dense_product() {
        for (k, w) in [(1, 3), (5, 8), (70, 17), (129, 45), (384, 78), (3, 50)] {
            for subtract in [false, true] {
                let b = rows(k, w);
                let start = DMatrix::from_fn(w, w, |a, c| (a * 3 + c) as f64);
                let mut h = start.clone();
                syrk_upper(&b, k, w, h.as_mut_slice(), subtract);
                let j = DMatrix::from_row_slice(k, w, &b);
                let s = if subtract { -1.0 } else { 1.0 };
                let want = &start + s * j.transpose() * &j;
                for c in 0..w {
                    for a in 0..w {
                        if a <= c {
                            let e = (h[(a, c)] - want[(a, c)]).abs();
                            assert!(e <= 1e-12 * want.abs().max(), "{k} {w} ({a}, {c}): {e}");
                        } else {
                            assert_eq!(h[(a, c)], start[(a, c)], "{k} {w} below ({a}, {c})");
                        }
                    }
                }
            }
        }
    }

    /// The AVX-512 build gives the plain build's bits (where the processor
    /// has AVX-512; the plain build is then compiled with FMA, as the
    /// dispatch does). Fails if either build changed its summation order.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_register_build_equals_the_plain_build_to_the_bit() {
        if !registers_testable() {
            return;
        }
        for (k, w) in [(70, 17), (129, 45), (384, 78)] {
            for subtract in [false, true] {
                let b = rows(k, w);
                let start: Vec<f64> = (0..w * w).map(|i| (i % 17) as f64 * 0.37).collect();
                let (mut reg, mut plain) = (start.clone(), start);
                // SAFETY: AVX-512F and FMA (checked above); AVX-512F implies AVX2.
                unsafe {
                    zmm::syrk(&b, k, w, &mut reg, subtract);
                    syrk_fma(&b, k, w, &mut plain, subtract);
                }
                assert!(reg
                    .iter()
                    .zip(&plain)
                    .all(|(a, b)| a.to_bits() == b.to_bits()));
            }
        }
    }
}
