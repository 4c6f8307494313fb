//! The rows `sqrt(w) V^T J` of a configuration (`F^T`, one per latent
//! coordinate), added piece by piece to the subtracted batch: for each
//! of the [`MAX_LATENT`] rows, `sum_row V[row, z] J[row, cols]`.
//!
//! Compiled for AVX-512 where the processor has it, over a piece's
//! columns in registers of eight (all six rows held in registers while
//! the group's rows are added), for AVX2 with FMA otherwise, plainly
//! elsewhere. Every element is its start followed by one fused
//! multiply-add per row of the group, in row order, in every build.
//! The three entries repeat one argument list on purpose: gathered into
//! a struct with one dispatch method, the M-III pass was 7 % slower
//! (59.0 against 55.2 ms per 10,000 configurations, fastest of 20, three
//! runs each).

use super::gram::Batch;
use super::BlockMap;
use crate::calib::blocks::{RowGroup, MAX_LATENT};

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
    {
        if q == MAX_LATENT && std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the processor supports AVX-512F (checked just above).
            unsafe { latent_products_avx512(neg, neg_base, v, grp, rows, at, map) };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the processor supports AVX2 and FMA (checked just above).
            unsafe { latent_products_fma(neg, neg_base, v, q, grp, rows, at, map) };
            return;
        }
    }
    latent_products_body(neg, neg_base, v, q, grp, rows, at, map);
}

#[cfg(target_arch = "x86_64")]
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

/// The AVX-512 build, for [`MAX_LATENT`] rows, by runs of consecutive
/// columns.
///
/// # Safety
/// AVX-512F is present.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn latent_products_avx512(
    neg: &mut Batch,
    neg_base: usize,
    v: &[f64],
    grp: &RowGroup,
    rows: &[f64],
    at: (usize, usize),
    map: &BlockMap,
) {
    use super::syrk::mask;
    use std::arch::x86_64::{
        _mm512_fmadd_pd, _mm512_mask_storeu_pd, _mm512_maskz_loadu_pd, _mm512_set1_pd,
        _mm512_setzero_pd,
    };
    const Q: usize = MAX_LATENT;
    let (col0, stride) = at;
    let n = neg.width;
    let last = grp.rows.saturating_sub(1);
    assert!(
        grp.rows > 0
            && map.runs.iter().all(|&(_, c0, len)| c0 + len <= n)
            && (neg_base + Q) * n <= neg.rows.len()
            && last * stride + col0 + map.cols.len() <= rows.len()
            && (grp.start + grp.rows) * Q <= v.len(),
        "operands in bounds"
    );
    for &(a0, c0, width) in &map.runs {
        let dst = neg.rows.as_mut_ptr().add(neg_base * n + c0);
        let src = rows.as_ptr().add(col0 + a0);
        for ch in (0..width).step_by(8) {
            let m = mask(ch, width);
            let mut acc = [_mm512_setzero_pd(); Q];
            for (z, a) in acc.iter_mut().enumerate() {
                *a = _mm512_maskz_loadu_pd(m, dst.add(z * n + ch));
            }
            for row in 0..grp.rows {
                let x = _mm512_maskz_loadu_pd(m, src.add(row * stride + ch));
                let vr = v.as_ptr().add((grp.start + row) * Q);
                for (z, a) in acc.iter_mut().enumerate() {
                    *a = _mm512_fmadd_pd(x, _mm512_set1_pd(*vr.add(z)), *a);
                }
            }
            for (z, a) in acc.iter().enumerate() {
                _mm512_mask_storeu_pd(dst.add(z * n + ch), m, *a);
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

    /// The AVX-512 build gives the plain build's bits (compiled with FMA,
    /// as the dispatch does), where the processor has both.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_register_build_equals_the_plain_build_to_the_bit() {
        if !super::super::syrk::registers_testable() {
            return;
        }
        for runs in [false, true] {
            let (mut reg, v, grp, rows, m) = operands(runs);
            let (mut plain, ..) = operands(runs);
            // SAFETY: AVX-512F and FMA (checked above); AVX-512F implies AVX2.
            unsafe {
                latent_products_avx512(&mut reg, 2, &v, &grp, &rows, (5, 23), &m);
                latent_products_fma(&mut plain, 2, &v, MAX_LATENT, &grp, &rows, (5, 23), &m);
            }
            let same = reg.rows.iter().zip(&plain.rows);
            assert!(same.clone().all(|(a, b)| a.to_bits() == b.to_bits()));
        }
    }
}
