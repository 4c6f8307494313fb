//! `H += s B^T B` for a batch of rows stored contiguously (row-major), by
//! the `matrixmultiply` kernels with explicit strides: rows are written
//! where they are computed, and one product adds a whole batch.

use nalgebra::DMatrix;

/// Column block of [`Batch::flush_upper`].
pub(super) const SYMMETRIC_BLOCK: usize = 32;

/// Copy the upper triangle of the square `h` onto its lower triangle.
pub(super) fn mirror_upper(h: &mut DMatrix<f64>) {
    let n = h.nrows();
    for j in 0..n {
        for i in j + 1..n {
            h[(i, j)] = h[(j, i)];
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
        let (k, w) = (self.used, self.width);
        if k == 0 || w == 0 {
            self.clear();
            return;
        }
        assert!(h.nrows() == w && h.ncols() == w && self.rows.len() >= k * w);
        // SAFETY: A = B^T (w x k) reads `rows[l * w + i]` for i < w, l < k;
        // B (k x w) the same elements; C is the w x w column-major `h`. All
        // indices are within the slices checked above.
        unsafe {
            matrixmultiply::dgemm(
                w,
                k,
                w,
                sign,
                self.rows.as_ptr(),
                1,
                w as isize,
                self.rows.as_ptr(),
                w as isize,
                1,
                1.0,
                h.as_mut_ptr(),
                1,
                w as isize,
            );
        }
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

    /// `h += sign B^T B` on the blocks on and above the diagonal only (in
    /// column blocks of [`SYMMETRIC_BLOCK`]), for a wide batch whose
    /// product is symmetric: about half the work of [`Self::flush`]. The
    /// blocks below the diagonal are left as they were; the caller copies
    /// the upper triangle down when it is done ([`mirror_upper`]).
    pub fn flush_upper(&mut self, h: &mut DMatrix<f64>, sign: f64) {
        let (k, w) = (self.used, self.width);
        if k == 0 || w == 0 {
            self.clear();
            return;
        }
        assert!(h.nrows() == w && h.ncols() == w && self.rows.len() >= k * w);
        let starts: Vec<usize> = (0..w).step_by(SYMMETRIC_BLOCK).collect();
        for &i0 in &starts {
            let ni = SYMMETRIC_BLOCK.min(w - i0);
            for &j0 in starts.iter().filter(|&&j0| j0 >= i0) {
                let nj = SYMMETRIC_BLOCK.min(w - j0);
                // SAFETY: A = B^T restricted to columns i0..i0 + ni reads
                // `rows[l * w + i0 + i]`, B restricted to j0..j0 + nj reads
                // `rows[l * w + j0 + j]` (l < k), C is `h` from (i0, j0)
                // with column stride w: all within the checked slices.
                unsafe {
                    matrixmultiply::dgemm(
                        ni,
                        k,
                        nj,
                        sign,
                        self.rows.as_ptr().add(i0),
                        1,
                        w as isize,
                        self.rows.as_ptr().add(j0),
                        w as isize,
                        1,
                        1.0,
                        h.as_mut_ptr().add(i0 + j0 * w),
                        1,
                        w as isize,
                    );
                }
            }
        }
        self.clear();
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

    /// The upper product, mirrored, equals the full product (to rounding)
    /// for a width that spans several column blocks with a short last one.
    #[test]
    fn upper_product_mirrored_equals_the_full_product() {
        let (w, k) = (2 * SYMMETRIC_BLOCK + 5, 7);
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
