//! `H +- B^T B` on and above the diagonal, for `k` rows of `B` stored
//! row-major (a batch of the normal equations): the symmetric rank-`k`
//! update, read straight from the rows. Blocked in tiles of a few
//! registers of rows of `H` by six of its columns, over passes of [`PASS`]
//! rows of `B` (within the first-level cache), and compiled for AVX-512
//! and for AVX2 with FMA ([`crate::simd`]). The general matrix-product
//! kernels spent 40 % of their time packing both operands at these sizes.
//! A tile away from the matrix's last rows and columns (most of them)
//! runs a loop of plain loads from fixed offsets, without masks.
//!
//! Every element is `H[a, b]` followed by one fused multiply-add per row
//! of `B`, in row order, in every build: the results do not depend on the
//! build nor on [`PASS`].

#[cfg(target_arch = "x86_64")]
use crate::simd::Reg;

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
        if crate::simd::has_avx512() {
            // SAFETY: the processor supports AVX-512F and FMA (checked just
            // above); the assertion keeps every access within the slices.
            unsafe { syrk_avx512(rows, k, w, h, subtract) };
            return;
        }
        if crate::simd::has_avx2() {
            // SAFETY: the processor supports AVX2 and FMA (checked just
            // above); the assertion keeps every access within the slices.
            unsafe { syrk_avx2(rows, k, w, h, subtract) };
            return;
        }
    }
    syrk_plain(rows, k, w, h, subtract);
}

/// The AVX-512 build of [`syrk_upper`].
///
/// # Safety
/// AVX-512F and FMA are present, `rows` holds `k x w` values and `h` `w x w`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn syrk_avx512(rows: &[f64], k: usize, w: usize, h: &mut [f64], subtract: bool) {
    blocked::<crate::simd::Zmm>(rows, k, w, h, subtract);
}

/// The AVX2 build of [`syrk_upper`].
///
/// # Safety
/// AVX2 and FMA are present, `rows` holds `k x w` values and `h` `w x w`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn syrk_avx2(rows: &[f64], k: usize, w: usize, h: &mut [f64], subtract: bool) {
    blocked::<crate::simd::Ymm>(rows, k, w, h, subtract);
}

/// The plain build compiled with FMA: what the register builds are
/// checked against to the bit.
#[cfg(all(test, target_arch = "x86_64"))]
#[target_feature(enable = "avx2,fma")]
unsafe fn syrk_plain_fma(rows: &[f64], k: usize, w: usize, h: &mut [f64], subtract: bool) {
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

/// The register builds: for each pass of rows of `B` and each strip of
/// [`COLS`] columns, the tiles of rows of `H` that reach the strip's last
/// column.
///
/// # Safety
/// `V`'s instructions are present, `rows` holds `k x w` values and `h`
/// `w x w`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn blocked<V: Reg>(rows: &[f64], k: usize, w: usize, h: &mut [f64], subtract: bool) {
    for l0 in (0..k).step_by(PASS) {
        let pass = &rows[l0 * w..];
        let kc = PASS.min(k - l0);
        for b0 in (0..w).step_by(COLS) {
            let regs = (b0 + COLS).min(w).div_ceil(V::LANES);
            let mut v = 0;
            while v < regs {
                let t = Tile {
                    pass,
                    kc,
                    w,
                    b0,
                    a0: v * V::LANES,
                };
                let r = match ((regs - v).min(V::TILE_REGS), subtract) {
                    (4.., false) => tile::<V, 4, false>(t, h),
                    (4.., true) => tile::<V, 4, true>(t, h),
                    (3, false) => tile::<V, 3, false>(t, h),
                    (3, true) => tile::<V, 3, true>(t, h),
                    (2, false) => tile::<V, 2, false>(t, h),
                    (2, true) => tile::<V, 2, true>(t, h),
                    (_, false) => tile::<V, 1, false>(t, h),
                    (_, true) => tile::<V, 1, true>(t, h),
                };
                v += r;
            }
        }
    }
}

/// One tile: `R` registers of rows of `H` from row `a0`, by the [`COLS`]
/// columns from `b0`, over one pass of rows of `B`.
#[cfg(target_arch = "x86_64")]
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
///
/// # Safety
/// As [`blocked`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn tile<V: Reg, const R: usize, const NEG: bool>(t: Tile, h: &mut [f64]) -> usize {
    let Tile {
        pass,
        kc,
        w,
        b0,
        a0,
    } = t;
    let cols = COLS.min(w - b0);
    let lanes = |a: usize, end: usize| V::first(end.saturating_sub(a));
    let mut store = [[V::first(0); COLS]; R];
    let mut load = [V::first(0); R];
    let mut acc = [[V::zero(); COLS]; R];
    for r in 0..R {
        let ar = a0 + r * V::LANES;
        load[r] = lanes(ar, w);
        for c in 0..cols {
            store[r][c] = lanes(ar, (b0 + c + 1).min(w));
            acc[r][c] = V::load(store[r][c], h.as_ptr().add(ar + (b0 + c) * w));
        }
    }
    let rows = Rows {
        pass,
        kc,
        w,
        b0,
        last: cols - 1,
    };
    // Where every register of the tile's rows is whole: plain loads, and
    // no mask kept in a register; where the strip has all its columns:
    // the row's values at fixed offsets from one pointer.
    let whole = |r: usize, row: *const f64| V::load_all(row.add(a0 + r * V::LANES));
    let masked = |r: usize, row: *const f64| V::load(load[r], row.add(a0 + r * V::LANES));
    match (a0 + R * V::LANES <= w, cols == COLS) {
        (true, true) => rows.add::<V, R, NEG, true>(&mut acc, whole),
        (true, false) => rows.add::<V, R, NEG, false>(&mut acc, whole),
        (false, true) => rows.add::<V, R, NEG, true>(&mut acc, masked),
        (false, false) => rows.add::<V, R, NEG, false>(&mut acc, masked),
    }
    for r in 0..R {
        for c in 0..cols {
            acc[r][c].store(
                store[r][c],
                h.as_mut_ptr().add(a0 + r * V::LANES + (b0 + c) * w),
            );
        }
    }
    R
}

/// The rows of `B` a tile reads: one pass, and its strip of columns from
/// `b0` to `b0 + last`.
#[cfg(target_arch = "x86_64")]
struct Rows<'a> {
    pass: &'a [f64],
    kc: usize,
    w: usize,
    b0: usize,
    last: usize,
}

#[cfg(target_arch = "x86_64")]
impl Rows<'_> {
    /// `acc[r][c] +-= x_r y_c` for each row of the pass, in row order, with
    /// `x_r = load(r, row)` and `y_c` the row's value in column `b0 + c`
    /// (`WHOLE`: the strip has [`COLS`] columns) or `b0 + min(c, last)`
    /// (a column past `w` repeats the last one and is not stored).
    ///
    /// # Safety
    /// As [`blocked`]; `load` reads within the row.
    #[inline(always)]
    unsafe fn add<V: Reg, const R: usize, const NEG: bool, const WHOLE: bool>(
        &self,
        acc: &mut [[V; COLS]; R],
        load: impl Fn(usize, *const f64) -> V,
    ) {
        debug_assert!(!WHOLE || self.last == COLS - 1);
        for l in 0..self.kc {
            let row = self.pass.as_ptr().add(l * self.w);
            let mut x = [V::zero(); R];
            for (r, x) in x.iter_mut().enumerate() {
                *x = load(r, row);
            }
            let strip = row.add(self.b0);
            for c in 0..COLS {
                let y = V::splat(*strip.add(if WHOLE { c } else { c.min(self.last) }));
                for r in 0..R {
                    acc[r][c] = if NEG {
                        acc[r][c].fnma(x[r], y)
                    } else {
                        acc[r][c].fma(x[r], y)
                    };
                }
            }
        }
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

    /// The register builds give the plain build's bits, each where the
    /// processor has it (the plain build compiled with FMA, as the
    /// dispatch does). Fails if any build changed its summation order.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_register_builds_equal_the_plain_build_to_the_bit() {
        let builds = crate::simd::testable_builds();
        for (k, w) in [(70, 17), (129, 45), (384, 78), (5, 3)] {
            for subtract in [false, true] {
                let b = rows(k, w);
                let start: Vec<f64> = (0..w * w).map(|i| (i % 17) as f64 * 0.37).collect();
                let mut plain = start.clone();
                // SAFETY: the builds listed run on this processor.
                unsafe { syrk_plain_fma(&b, k, w, &mut plain, subtract) };
                for &build in &builds {
                    let mut reg = start.clone();
                    // SAFETY: as above.
                    unsafe {
                        match build {
                            crate::simd::Build::Avx512 => syrk_avx512(&b, k, w, &mut reg, subtract),
                            crate::simd::Build::Avx2 => syrk_avx2(&b, k, w, &mut reg, subtract),
                        }
                    }
                    assert!(
                        reg.iter()
                            .zip(&plain)
                            .all(|(a, b)| a.to_bits() == b.to_bits()),
                        "{build:?} {k} {w} {subtract}"
                    );
                }
            }
        }
    }
}
