//! `H += s B^T B` for a batch of rows stored contiguously (row-major):
//! rows are written where they are computed, and one symmetric update
//! ([`super::syrk`]) adds a whole batch.

use super::syrk::syrk_upper;
use nalgebra::DMatrix;

/// Copy the upper triangle of the square `h` onto its lower triangle.
pub(super) fn mirror_upper(h: &mut DMatrix<f64>) {
    let n = h.nrows();
    for j in 0..n {
        for i in j + 1..n {
            h[(i, j)] = h[(j, i)];
        }
    }
}

/// Widths up to which [`Batch`] adds its product by [`upper_gram`]
/// rather than by [`syrk_upper`], whose tiles of six columns by 32 rows
/// are mostly empty when the batch is this narrow.
pub(super) const NARROW: usize = 16;

/// `h[a + b w] += sign sum_l rows[l][a] rows[l][b]` for `a <= b` (the upper
/// triangle of a column-major `w x w` matrix), `k` rows of `w` values
/// (row-major), four rows at a time. Compiled for AVX2 where the
/// processor has it (vectorised over `a`), plainly otherwise.
fn upper_gram(rows: &[f64], k: usize, w: usize, h: &mut [f64], sign: f64) {
    assert!(rows.len() >= k * w && h.len() >= w * w);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor supports AVX2 (checked just above).
        unsafe { upper_gram_avx2(rows, k, w, h, sign) };
        return;
    }
    upper_gram_body(rows, k, w, h, sign);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn upper_gram_avx2(rows: &[f64], k: usize, w: usize, h: &mut [f64], sign: f64) {
    upper_gram_body(rows, k, w, h, sign);
}

#[inline(always)]
fn upper_gram_body(rows: &[f64], k: usize, w: usize, h: &mut [f64], sign: f64) {
    let mut l = 0;
    while l + 4 <= k {
        let r = |i: usize| &rows[(l + i) * w..(l + i + 1) * w];
        let (r0, r1, r2, r3) = (r(0), r(1), r(2), r(3));
        for b in 0..w {
            let (x0, x1, x2, x3) = (sign * r0[b], sign * r1[b], sign * r2[b], sign * r3[b]);
            let col = &mut h[b * w..b * w + b + 1];
            for ((((c, a0), a1), a2), a3) in col
                .iter_mut()
                .zip(&r0[..=b])
                .zip(&r1[..=b])
                .zip(&r2[..=b])
                .zip(&r3[..=b])
            {
                *c += x0 * a0 + x1 * a1 + x2 * a2 + x3 * a3;
            }
        }
        l += 4;
    }
    for l in l..k {
        let r0 = &rows[l * w..(l + 1) * w];
        for b in 0..w {
            let x0 = sign * r0[b];
            for (c, a0) in h[b * w..b * w + b + 1].iter_mut().zip(&r0[..=b]) {
                *c += x0 * a0;
            }
        }
    }
}

/// Rows gathered for one product, `width` values each. The storage grows
/// with use (up to `capacity` rows), so that a small problem does not
/// allocate and zero a full batch per block signature.
pub(super) struct Batch {
    /// `used x width`, row-major.
    pub rows: Vec<f64>,
    /// The residual carried by each row (for `g += B^T r`).
    pub r: Vec<f64>,
    pub width: usize,
    pub used: usize,
    capacity: usize,
}

impl Batch {
    pub fn new(width: usize, capacity: usize) -> Batch {
        Batch {
            rows: Vec::new(),
            r: Vec::new(),
            width,
            used: 0,
            capacity,
        }
    }

    /// Whether `n` more rows fit.
    pub fn fits(&self, n: usize) -> bool {
        self.used + n <= self.capacity
    }

    /// Append `n` zeroed rows; returns the first's index.
    pub fn push_zeroed(&mut self, n: usize) -> usize {
        assert!(self.fits(n), "room is made before rows are added");
        let first = self.used;
        self.used += n;
        self.rows.resize(self.used * self.width, 0.0);
        self.r.resize(self.used, 0.0);
        first
    }

    /// Row `i`, mutable.
    pub fn row_mut(&mut self, i: usize) -> &mut [f64] {
        &mut self.rows[i * self.width..(i + 1) * self.width]
    }

    /// `h += sign B^T B` and, when given, `g += B^T r`; then empty.
    pub fn flush(&mut self, h: &mut DMatrix<f64>, g: Option<&mut [f64]>, sign: f64) {
        let Some((k, w)) = self.extent(h) else { return };
        self.add_upper(h, k, w, sign);
        mirror_upper(h);
        if let Some(g) = g {
            for l in 0..k {
                let (row, r) = (&self.rows[l * w..(l + 1) * w], self.r[l]);
                for (gi, v) in g.iter_mut().zip(row) {
                    *gi += v * r;
                }
            }
        }
        self.clear();
    }

    /// `h += sign B^T B` on and above the diagonal only, for a batch whose
    /// product is symmetric: about half the work of a full product. The
    /// entries below the diagonal are left as they were; the caller copies
    /// the upper triangle down when it is done ([`mirror_upper`]).
    pub fn flush_upper(&mut self, h: &mut DMatrix<f64>, sign: f64) {
        let Some((k, w)) = self.extent(h) else { return };
        self.add_upper(h, k, w, sign);
        self.clear();
    }

    /// `h += sign B^T B` on and above the diagonal: a narrow batch by
    /// [`upper_gram`], a wider one by [`syrk_upper`] (`sign` 1 or -1).
    fn add_upper(&self, h: &mut DMatrix<f64>, k: usize, w: usize, sign: f64) {
        if w <= NARROW {
            upper_gram(&self.rows, k, w, h.as_mut_slice(), sign);
        } else {
            assert!(sign.abs() == 1.0, "a batch is added or subtracted");
            syrk_upper(&self.rows, k, w, h.as_mut_slice(), sign < 0.0);
        }
    }

    /// The batch's `(rows, width)`, checked against the `w x w` matrix `h`,
    /// or `None` (and emptied) when it holds nothing to add.
    fn extent(&mut self, h: &DMatrix<f64>) -> Option<(usize, usize)> {
        let (k, w) = (self.used, self.width);
        if k == 0 || w == 0 {
            self.clear();
            return None;
        }
        assert!(h.nrows() == w && h.ncols() == w && self.rows.len() >= k * w);
        Some((k, w))
    }

    /// Empty, keeping the storage.
    fn clear(&mut self) {
        self.used = 0;
        self.rows.clear();
        self.r.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    #[test]
    fn gram_of_a_batch_equals_the_dense_product() {
        let mut b = Batch::new(3, 4);
        let first = b.push_zeroed(2);
        b.row_mut(first).copy_from_slice(&[1.0, 2.0, 3.0]);
        b.row_mut(first + 1).copy_from_slice(&[-1.0, 0.5, 4.0]);
        b.r[0] = 2.0;
        b.r[1] = -1.0;
        let mut h = DMatrix::from_element(3, 3, 1.0);
        let mut g = vec![0.0; 3];
        b.flush(&mut h, Some(&mut g), 1.0);
        let j = DMatrix::from_row_slice(2, 3, &[1.0, 2.0, 3.0, -1.0, 0.5, 4.0]);
        let want = j.transpose() * &j + DMatrix::from_element(3, 3, 1.0);
        assert!((h - want).norm() < 1e-14);
        assert_eq!(g, vec![3.0, 3.5, 2.0]);
        assert_eq!(b.used, 0);
    }

    /// A narrow batch (the written-out kernel: four rows at a time and the
    /// rest) gives the dense product, whole and upper-then-mirrored.
    #[test]
    fn narrow_batches_equal_the_dense_product() {
        let (w, k) = (NARROW - 3, 11);
        let mut b = Batch::new(w, k);
        for round in 0..2 {
            b.push_zeroed(k);
            for (i, v) in b.rows.iter_mut().enumerate() {
                *v = ((i * 29 % 83) as f64 - 41.0) / 9.0;
            }
            b.r.iter_mut()
                .enumerate()
                .for_each(|(i, r)| *r = i as f64 - 5.0);
            let j = DMatrix::from_row_slice(k, w, &b.rows);
            let start = DMatrix::from_fn(w, w, |a, c| (a * c) as f64);
            let mut h = start.clone();
            let mut g = vec![0.0; w];
            if round == 0 {
                let want = &start + j.transpose() * &j;
                let gw = j.transpose() * DVector::from_column_slice(&b.r);
                b.flush(&mut h, Some(&mut g), 1.0);
                assert!((&h - &want).abs().max() < 1e-12 * want.abs().max());
                assert!((DVector::from_vec(g) - &gw).abs().max() < 1e-12 * gw.abs().max());
            } else {
                let want = &start - j.transpose() * &j;
                b.flush_upper(&mut h, -1.0);
                mirror_upper(&mut h);
                assert!((&h - &want).abs().max() < 1e-12 * want.abs().max());
            }
            assert_eq!(h, h.transpose());
            assert_eq!(b.used, 0);
        }
    }

    /// The upper product, mirrored, equals the full product (to rounding)
    /// for a width that spans several column blocks with a short last one.
    #[test]
    fn upper_product_mirrored_equals_the_full_product() {
        let (w, k) = (2 * 24 + 5, 7);
        let mut b = Batch::new(w, k);
        b.push_zeroed(k);
        for (i, v) in b.rows.iter_mut().enumerate() {
            *v = ((i * 37 % 101) as f64 - 50.0) / 7.0;
        }
        let j = DMatrix::from_row_slice(k, w, &b.rows);
        let mut h = DMatrix::from_fn(w, w, |a, c| (a + c) as f64);
        let want = &h - j.transpose() * &j;
        b.flush_upper(&mut h, -1.0);
        mirror_upper(&mut h);
        let err = (&h - &want).abs().max();
        assert!(err < 1e-11 * want.abs().max(), "{err}");
        assert_eq!(h, h.transpose());
        assert_eq!(b.used, 0);
    }
}
