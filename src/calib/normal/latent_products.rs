//! The rows `sqrt(w) V^T J` of a configuration (`F^T`, one per latent
//! coordinate), added piece by piece to the subtracted batch: for each
//! of the [`MAX_LATENT`] rows, `sum_row V[row, z] J[row, cols]`.
//!
//! Compiled for AVX-512 and for AVX2 with FMA ([`crate::simd`]), over a
//! piece's columns a register at a time (all six rows held in registers
//! while the group's rows are added), plainly elsewhere. Every element is
//! its start followed by one fused multiply-add per row of the group, in
//! row order, in every build.
//! The entries repeat one argument list on purpose: gathered into a
//! struct with one dispatch method, the M-III pass was 7 % slower (59.0
//! against 55.2 ms per 10,000 configurations, fastest of 20, three runs
//! each).

use super::gram::Batch;
use super::BlockMap;
use crate::calib::blocks::{RowGroup, MAX_LATENT};
#[cfg(target_arch = "x86_64")]
use crate::simd::Reg;

/// The rows `sqrt(w) V^T J` of one piece added to the subtracted batch
/// `neg` (from row `neg_base`): `rows` holds the group's batch rows (already
/// scaled by `sqrt(w)`, row stride `at.1`), the piece from column `at.0`,
/// over the columns of `map` (by its runs of consecutive ones). `v` is `V`,
/// `q` values a row.
#[allow(clippy::too_many_arguments)]
pub(super) fn latent_products(
    neg: &mut Batch,
    neg_base: usize,
    v: &[f64],
    q: usize,
    grp: &RowGroup,
    rows: &[f64],
    at: (usize, usize),
    map: &BlockMap,
) {
    #[cfg(target_arch = "x86_64")]
    if q == MAX_LATENT {
        check_bounds(neg, neg_base, v, grp, rows, at, map);
        if crate::simd::has_avx512() {
            // SAFETY: the processor supports AVX-512F and FMA (checked just
            // above); `check_bounds` keeps every access within the slices.
            unsafe { latent_products_avx512(neg, neg_base, v, grp, rows, at, map) };
            return;
        }
        if crate::simd::has_avx2() {
            // SAFETY: the processor supports AVX2 and FMA (checked just
            // above); `check_bounds` keeps every access within the slices.
            unsafe { latent_products_avx2(neg, neg_base, v, grp, rows, at, map) };
            return;
        }
    }
    latent_products_body(neg, neg_base, v, q, grp, rows, at, map);
}

/// The plain build compiled with FMA: what the register builds are
/// checked against to the bit.
#[cfg(all(test, target_arch = "x86_64"))]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn latent_products_fma(
    neg: &mut Batch,
    neg_base: usize,
    v: &[f64],
    q: usize,
    grp: &RowGroup,
    rows: &[f64],
    at: (usize, usize),
    map: &BlockMap,
) {
    latent_products_body(neg, neg_base, v, q, grp, rows, at, map);
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn latent_products_body(
    neg: &mut Batch,
    neg_base: usize,
    v: &[f64],
    q: usize,
    grp: &RowGroup,
    rows: &[f64],
    at: (usize, usize),
    map: &BlockMap,
) {
    let (col0, stride) = at;
    for z in 0..q {
        let dst = neg.row_mut(neg_base + z);
        for row in 0..grp.rows {
            let f = v[(grp.start + row) * q + z];
            let vals = &rows[row * stride + col0..];
            for &(a0, c0, len) in &map.runs {
                for (d, x) in dst[c0..c0 + len].iter_mut().zip(&vals[a0..a0 + len]) {
                    *d = f.mul_add(*x, *d);
                }
            }
        }
    }
}

/// Panics unless every access of the register builds (for [`MAX_LATENT`]
/// rows) lies within the slices.
#[cfg(target_arch = "x86_64")]
fn check_bounds(
    neg: &Batch,
    neg_base: usize,
    v: &[f64],
    grp: &RowGroup,
    rows: &[f64],
    at: (usize, usize),
    map: &BlockMap,
) {
    let (col0, stride) = at;
    let n = neg.width;
    let last = grp.rows.saturating_sub(1);
    assert!(
        grp.rows > 0
            && map.runs.iter().all(|&(_, c0, len)| c0 + len <= n)
            && (neg_base + MAX_LATENT) * n <= neg.rows.len()
            && last * stride + col0 + map.cols.len() <= rows.len()
            && (grp.start + grp.rows) * MAX_LATENT <= v.len(),
        "operands in bounds"
    );
}

/// The build `$name` of [`by_runs`] on registers `$reg`, compiled for
/// `$feature`, for [`MAX_LATENT`] rows.
///
/// # Safety
/// The features are present, and [`check_bounds`] passed.
macro_rules! register_build {
    ($name:ident, $reg:ty, $feature:literal) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        unsafe fn $name(
            neg: &mut Batch,
            neg_base: usize,
            v: &[f64],
            grp: &RowGroup,
            rows: &[f64],
            at: (usize, usize),
            map: &BlockMap,
        ) {
            by_runs::<$reg>(neg, neg_base, v, grp, rows, at, map);
        }
    };
}

register_build!(latent_products_avx512, crate::simd::Zmm, "avx512f,avx2,fma");
register_build!(latent_products_avx2, crate::simd::Ymm, "avx2,fma");

/// The register builds, by runs of consecutive columns, a register of
/// columns at a time.
///
/// # Safety
/// `V`'s instructions are present, and [`check_bounds`] passed.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn by_runs<V: Reg>(
    neg: &mut Batch,
    neg_base: usize,
    v: &[f64],
    grp: &RowGroup,
    rows: &[f64],
    at: (usize, usize),
    map: &BlockMap,
) {
    const Q: usize = MAX_LATENT;
    let (col0, stride) = at;
    let n = neg.width;
    for &(a0, c0, width) in &map.runs {
        let dst = neg.rows.as_mut_ptr().add(neg_base * n + c0);
        let src = rows.as_ptr().add(col0 + a0);
        for ch in (0..width).step_by(V::LANES) {
            let m = V::first(width - ch);
            let mut acc = [V::zero(); Q];
            for (z, a) in acc.iter_mut().enumerate() {
                *a = V::load(m, dst.add(z * n + ch));
            }
            for row in 0..grp.rows {
                let x = V::load(m, src.add(row * stride + ch));
                let vr = v.as_ptr().add((grp.start + row) * Q);
                for (z, a) in acc.iter_mut().enumerate() {
                    *a = a.fma(x, V::splat(*vr.add(z)));
                }
            }
            for (z, a) in acc.iter().enumerate() {
                a.store(m, dst.add(z * n + ch));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(cols: Vec<usize>) -> BlockMap {
        let mut m = BlockMap {
            comps: (0..cols.len()).map(|i| vec![(i, 1.0)]).collect(),
            cols,
            ..BlockMap::default()
        };
        m.finish();
        m
    }

    /// 11 columns: consecutive from 30 (one full register and one
    /// partial), or in three runs (9 from 30, then 72 and 75, as gauge
    /// coordinates come last).
    fn columns(runs: bool) -> Vec<usize> {
        if runs {
            (30..39).chain([72, 75]).collect()
        } else {
            (30..41).collect()
        }
    }

    /// A group of three rows and a piece of 11 columns ([`columns`]) of a
    /// 78-wide batch, from column 5 of rows 23 wide.
    fn operands(runs: bool) -> (Batch, Vec<f64>, RowGroup, Vec<f64>, BlockMap) {
        let (n, stride) = (78, 23);
        let mut neg = Batch::new(n, 12);
        neg.push_zeroed(12);
        for (i, x) in neg.rows.iter_mut().enumerate() {
            *x = (i % 19) as f64 * 0.25 - 2.0;
        }
        let v: Vec<f64> = (0..9 * MAX_LATENT)
            .map(|i| ((i * 7 % 23) as f64 - 11.0) / 3.0)
            .collect();
        let grp = RowGroup {
            start: 4,
            rows: 3,
            pieces: 0..1,
        };
        let rows: Vec<f64> = (0..3 * stride)
            .map(|i| ((i * 13 % 29) as f64 - 14.0) / 5.0)
            .collect();
        (neg, v, grp, rows, map(columns(runs)))
    }

    /// Each element of the six rows gains `sum_row V[row, z] J[row, col]`,
    /// and nothing else changes.
    #[test]
    fn the_rows_gain_v_transposed_j() {
        for runs in [false, true] {
            let (mut neg, v, grp, rows, m) = operands(runs);
            assert_eq!(m.runs.len(), if runs { 3 } else { 1 });
            let before = neg.rows.clone();
            latent_products(&mut neg, 2, &v, MAX_LATENT, &grp, &rows, (5, 23), &m);
            let cols = columns(runs);
            for (i, (&after, &was)) in neg.rows.iter().zip(&before).enumerate() {
                let (r, c) = (i / 78, i % 78);
                let want = match cols.iter().position(|&x| x == c) {
                    Some(a) if (2..8).contains(&r) => {
                        let z = r - 2;
                        was + (0..3)
                            .map(|row| v[(4 + row) * MAX_LATENT + z] * rows[row * 23 + 5 + a])
                            .sum::<f64>()
                    }
                    _ => was,
                };
                assert!(
                    (after - want).abs() <= 1e-13 * want.abs().max(1.0),
                    "({r}, {c})"
                );
            }
        }
    }

    /// The register builds give the plain build's bits (compiled with
    /// FMA, as the dispatch does), each where the processor has it.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_register_builds_equal_the_plain_build_to_the_bit() {
        use crate::simd::Build;
        for build in crate::simd::testable_builds() {
            for runs in [false, true] {
                let (mut reg, v, grp, rows, m) = operands(runs);
                let (mut plain, ..) = operands(runs);
                check_bounds(&reg, 2, &v, &grp, &rows, (5, 23), &m);
                // SAFETY: the build runs on this processor; bounds checked.
                unsafe {
                    match build {
                        Build::Avx512 => {
                            latent_products_avx512(&mut reg, 2, &v, &grp, &rows, (5, 23), &m)
                        }
                        Build::Avx2 => {
                            latent_products_avx2(&mut reg, 2, &v, &grp, &rows, (5, 23), &m)
                        }
                    }
                    latent_products_fma(&mut plain, 2, &v, MAX_LATENT, &grp, &rows, (5, 23), &m);
                }
                let same = reg.rows.iter().zip(&plain.rows);
                assert!(
                    same.clone().all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{build:?} {runs}"
                );
            }
        }
    }
}
