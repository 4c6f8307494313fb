//! Matrix products on the `matrixmultiply` kernels over strided slices,
//! with every operand's extent checked: the one place that calls the
//! kernels (the Gram batches of the normal equations).

/// A matrix operand: values with their row and column strides.
#[derive(Clone, Copy)]
pub struct Strided<'a> {
    values: &'a [f64],
    row: usize,
    col: usize,
}

impl<'a> Strided<'a> {
    /// Element `(i, j)` at `values[i * row + j * col]`.
    pub fn new(values: &'a [f64], row: usize, col: usize) -> Strided<'a> {
        Strided { values, row, col }
    }

    /// Whether an `r x c` matrix lies within the values.
    fn holds(&self, r: usize, c: usize) -> bool {
        holds(self.values.len(), self.row, self.col, r, c)
    }
}

fn holds(len: usize, row: usize, col: usize, r: usize, c: usize) -> bool {
    r == 0 || c == 0 || (r - 1) * row + (c - 1) * col < len
}

/// `C = alpha A B + beta C` (`(p, q, s)`: A is `p x q`, B `q x s`; C given
/// with its row and column strides).
///
/// # Panics
/// When an operand does not lie within its slice (a programming error).
pub fn gemm(
    (p, q, s): (usize, usize, usize),
    alpha: f64,
    a: Strided,
    b: Strided,
    beta: f64,
    (c, rs, cs): (&mut [f64], usize, usize),
) {
    assert!(
        a.holds(p, q) && b.holds(q, s) && holds(c.len(), rs, cs, p, s),
        "operands in bounds"
    );
    // SAFETY: the assertion keeps every element the kernels read (A, B) or
    // write (C) within its slice; C does not alias A or B (it is borrowed
    // mutably).
    unsafe {
        matrixmultiply::dgemm(
            p,
            q,
            s,
            alpha,
            a.values.as_ptr(),
            a.row as isize,
            a.col as isize,
            b.values.as_ptr(),
            b.row as isize,
            b.col as isize,
            beta,
            c.as_mut_ptr(),
            rs as isize,
            cs as isize,
        );
    }
}
