//! `H += s B^T B` for a batch of rows stored contiguously (row-major), by
//! the `matrixmultiply` kernels with explicit strides: rows are written
//! where they are computed, and one product adds a whole batch.

use nalgebra::DMatrix;

/// Rows gathered for one product, `width` values each.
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
            rows: vec![0.0; width * capacity],
            r: vec![0.0; capacity],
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
        self.rows[first * self.width..(first + n) * self.width].fill(0.0);
        self.r[first..first + n].fill(0.0);
        self.used += n;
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
            self.used = 0;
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
        self.used = 0;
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
}
