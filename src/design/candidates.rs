//! The candidate poses of a plan as their column-scaled Jacobian blocks,
//! stored contiguously for the gains' kernels (`gains.rs`) and read by
//! DETMAX (`detmax.rs`).

use nalgebra::DMatrix;

/// Column-scaled Jacobian blocks of every candidate pose: `m` rows per
/// candidate over `n` unknowns, each block by columns (nalgebra's order)
/// and contiguous (the gains read each block in place, column by column).
#[derive(Clone, Debug)]
pub struct CandidateSet {
    /// The blocks, then [`SLACK`] zeros.
    data: Vec<f64>,
    m: usize,
    n: usize,
    len: usize,
}

/// Values after the last block: the gains read whole registers down a
/// block's columns, and a column's last register may reach past the
/// block's end by up to a register's lanes less one.
const SLACK: usize = 8;

impl CandidateSet {
    /// `len` zero blocks of `m x n`, to be written through
    /// [`Self::blocks_mut`] (fresh zero pages, and no copy for the slack).
    pub fn zeroed(len: usize, m: usize, n: usize) -> CandidateSet {
        assert!(m > 0 && n > 0, "whole blocks");
        let data = vec![0.0; len * m * n + SLACK];
        CandidateSet { data, m, n, len }
    }

    /// The blocks' values, each block by columns, one after another.
    pub fn blocks_mut(&mut self) -> &mut [f64] {
        let size = self.len * self.m * self.n;
        &mut self.data[..size]
    }

    /// Blocks of `m x n`, each by columns, one after another.
    ///
    /// # Panics
    /// When `data` is not a whole number of blocks (a programming error).
    pub fn from_blocks(mut data: Vec<f64>, m: usize, n: usize) -> CandidateSet {
        assert!(
            m > 0 && n > 0 && data.len().is_multiple_of(m * n),
            "whole blocks"
        );
        let len = data.len() / (m * n);
        data.extend_from_slice(&[0.0; SLACK]);
        CandidateSet { data, m, n, len }
    }

    /// Number of candidates.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are no candidates.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Rows per candidate.
    pub fn rows(&self) -> usize {
        self.m
    }

    /// Unknowns (columns).
    pub fn unknowns(&self) -> usize {
        self.n
    }

    /// Candidate `c`'s block.
    pub fn block(&self, c: usize) -> DMatrix<f64> {
        DMatrix::from_column_slice(self.m, self.n, self.raw(c))
    }

    /// Candidate `c`'s block as its values by columns.
    pub(super) fn raw(&self, c: usize) -> &[f64] {
        let size = self.m * self.n;
        &self.data[c * size..(c + 1) * size]
    }

    /// [`Self::raw`] followed by the next [`SLACK`] values (the next
    /// block's, or the zeros after the last).
    pub(super) fn raw_padded(&self, c: usize) -> &[f64] {
        let size = self.m * self.n;
        &self.data[c * size..(c + 1) * size + SLACK]
    }

    /// Scale every column to unit mean square per candidate (the zero
    /// columns stay zero); returns each column's factor (a scaled unknown
    /// is the unknown divided by it).
    pub fn scale_columns(&mut self) -> Vec<f64> {
        let (m, n) = (self.m, self.n);
        let mut sq = vec![0.0; n];
        // Each column's squares in the order of the candidates' rows.
        let blocks = self.len * m * n;
        for block in self.data[..blocks].chunks_exact(m * n) {
            for (s, col) in sq.iter_mut().zip(block.chunks_exact(m)) {
                for x in col {
                    *s += x * x;
                }
            }
        }
        let k = self.len() as f64;
        let scale: Vec<f64> = sq
            .iter()
            .map(|&s| if s > 0.0 { (k / s).sqrt() } else { 1.0 })
            .collect();
        for block in self.data[..blocks].chunks_exact_mut(m * n) {
            for (col, f) in block.chunks_exact_mut(m).zip(&scale) {
                for x in col {
                    *x *= f;
                }
            }
        }
        scale
    }

    /// Information matrix `sum J_c^T J_c` of a design.
    pub fn information(&self, design: &[usize]) -> DMatrix<f64> {
        let n = self.n;
        let mut m = DMatrix::zeros(n, n);
        for &c in design {
            let b = self.block(c);
            m.gemm_tr(1.0, &b, &b, 1.0);
        }
        m
    }
}
