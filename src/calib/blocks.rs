//! Residual blocks over parameter blocks. One configuration's residuals are
//! written into a reusable [`ConfigWork`]: groups of rows that share the
//! parameter blocks they depend on (a leg, the target frames, a target
//! point) and their noise whitening, each with its Jacobian pieces tagged by
//! those blocks; plus the rows' derivatives with respect to a per-
//! configuration latent (the platform pose, or the device's noise) that the
//! normal equations eliminate by a Schur complement, and with respect to
//! per-experiment lock values.

use crate::params::{param_kind, ParamKind, LEG_PARAMS, MAX_POINTS, POINTS_OFFSET, TARGET_OFFSET};

/// A block of global parameters that a residual row can depend on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ParamBlock {
    /// Leg `i` (0-based): its 15 parameters.
    Leg(usize),
    /// The target frames `a0, ra0, b0, rb0` (12).
    Target,
    /// Target point `k` (0-based): its 3 coordinates.
    Point(usize),
}

/// Number of distinct blocks (six legs, the target frames, the points).
pub const MAX_BLOCKS: usize = 7 + MAX_POINTS;

impl ParamBlock {
    /// Offset of the block in the flat parameter vector.
    pub fn offset(self) -> usize {
        match self {
            ParamBlock::Leg(i) => i * LEG_PARAMS,
            ParamBlock::Target => TARGET_OFFSET,
            ParamBlock::Point(k) => POINTS_OFFSET + 3 * k,
        }
    }

    /// Number of parameters in the block.
    pub fn len(self) -> usize {
        match self {
            ParamBlock::Leg(_) => LEG_PARAMS,
            ParamBlock::Target => 12,
            ParamBlock::Point(_) => 3,
        }
    }

    /// Never empty.
    pub fn is_empty(self) -> bool {
        false
    }

    /// A dense number `0..MAX_BLOCKS` for lookup tables.
    pub fn id(self) -> usize {
        match self {
            ParamBlock::Leg(i) => i,
            ParamBlock::Target => 6,
            ParamBlock::Point(k) => 7 + k,
        }
    }

    /// The block holding flat parameter `i`.
    pub fn of_param(i: usize) -> ParamBlock {
        match param_kind(i) {
            ParamKind::Point => ParamBlock::Point((i - POINTS_OFFSET) / 3),
            k if k.is_leg() => ParamBlock::Leg(i / LEG_PARAMS),
            _ => ParamBlock::Target,
        }
    }
}

/// Rows that share their parameter blocks and their whitening.
#[derive(Clone, Debug)]
pub struct RowGroup {
    /// First row.
    pub start: usize,
    /// Number of rows.
    pub rows: usize,
    /// Its pieces in [`ConfigWork::pieces`].
    pub pieces: std::ops::Range<usize>,
}

/// The Jacobian of a group's rows with respect to one parameter block,
/// `rows x block.len()` row-major in [`ConfigWork::jac`] from `at`.
#[derive(Clone, Copy, Debug)]
pub struct Piece {
    /// The block.
    pub block: ParamBlock,
    /// Offset in the storage.
    pub at: usize,
}

/// Whether to compute the Jacobian.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Eval {
    /// Residuals only.
    Residuals,
    /// Residuals and every Jacobian piece.
    WithJacobian,
}

impl Eval {
    /// Whether the Jacobian is wanted.
    pub fn jacobian(self) -> bool {
        self == Eval::WithJacobian
    }
}

/// Most latent coordinates per configuration.
pub const MAX_LATENT: usize = 6;

/// One configuration's residual blocks, reused from configuration to
/// configuration so that the inner loop does not allocate.
#[derive(Clone, Debug)]
pub struct ConfigWork {
    /// Whitened residuals.
    pub r: Vec<f64>,
    /// The residuals before whitening (mm, or rad for angles).
    pub raw: Vec<f64>,
    /// Row groups.
    pub groups: Vec<RowGroup>,
    /// Jacobian pieces of all groups.
    pub pieces: Vec<Piece>,
    /// Storage of the pieces.
    pub jac: Vec<f64>,
    /// Number of latent coordinates (0 or [`MAX_LATENT`]).
    pub latent: usize,
    /// `dr / dz` for the latent `z`, `m x latent` row-major (whitened).
    pub jz: Vec<f64>,
    /// Information (inverse covariance) of the latent's prior, `latent x
    /// latent` row-major; zero for a free latent such as the platform pose.
    pub prior: [f64; MAX_LATENT * MAX_LATENT],
    /// Derivatives with respect to per-experiment lock values: `(row, lock
    /// slot, derivative)` (whitened).
    pub locks: Vec<(usize, usize, f64)>,
}

impl Default for ConfigWork {
    fn default() -> Self {
        ConfigWork {
            r: Vec::new(),
            raw: Vec::new(),
            groups: Vec::new(),
            pieces: Vec::new(),
            jac: Vec::new(),
            latent: 0,
            jz: Vec::new(),
            prior: [0.0; MAX_LATENT * MAX_LATENT],
            locks: Vec::new(),
        }
    }
}

/// The columns of `blocks` together.
fn width(blocks: &[ParamBlock]) -> usize {
    blocks.iter().map(|b| b.len()).sum()
}

impl ConfigWork {
    /// Start a configuration with `latent` latent coordinates.
    pub fn begin(&mut self, latent: usize) {
        assert!(latent <= MAX_LATENT);
        self.r.clear();
        self.raw.clear();
        self.groups.clear();
        self.pieces.clear();
        self.jac.clear();
        self.jz.clear();
        self.locks.clear();
        self.latent = latent;
        self.prior.fill(0.0);
    }

    /// Number of residuals.
    pub fn m(&self) -> usize {
        self.r.len()
    }

    /// Open a group of `rows` residual rows (zeroed) touching `blocks` (in
    /// increasing [`ParamBlock::id`] order); returns the group's index. With
    /// `jac`, the pieces are allocated (zeroed) too.
    pub fn group(&mut self, rows: usize, blocks: &[ParamBlock], jac: bool) -> usize {
        if !jac {
            return self.open(rows, blocks, None);
        }
        // One zeroing for all the pieces (the groups are small and many).
        let at = self.jac.len();
        self.jac.resize(at + rows * width(blocks), 0.0);
        self.open(rows, blocks, Some(at))
    }

    /// [`Self::group`] with the Jacobian given: `values` holds the pieces
    /// one after another (each `rows x block`, row-major), so no zeroing
    /// precedes them. Returns the group's index.
    pub fn group_of(&mut self, rows: usize, blocks: &[ParamBlock], values: &[f64]) -> usize {
        assert_eq!(
            values.len(),
            rows * width(blocks),
            "one value per row and column"
        );
        let at = self.jac.len();
        self.jac.extend_from_slice(values);
        self.open(rows, blocks, Some(at))
    }

    /// The rows of a new group, and its pieces when their storage starts at
    /// `jac_at` in [`Self::jac`].
    fn open(&mut self, rows: usize, blocks: &[ParamBlock], jac_at: Option<usize>) -> usize {
        debug_assert!(
            blocks.windows(2).all(|w| w[0].id() < w[1].id()),
            "blocks in increasing id order"
        );
        let start = self.r.len();
        self.r.resize(start + rows, 0.0);
        self.raw.resize(start + rows, 0.0);
        if self.latent > 0 {
            self.jz.resize((start + rows) * self.latent, 0.0);
        }
        let first = self.pieces.len();
        if let Some(mut at) = jac_at {
            for &b in blocks {
                self.pieces.push(Piece { block: b, at });
                at += rows * b.len();
            }
        }
        self.groups.push(RowGroup {
            start,
            rows,
            pieces: first..self.pieces.len(),
        });
        self.groups.len() - 1
    }

    /// The Jacobian piece `p` of group `g` (index among its pieces), mutable.
    pub fn piece_mut(&mut self, g: usize, p: usize) -> &mut [f64] {
        let grp = &self.groups[g];
        let piece = self.pieces[grp.pieces.start + p];
        &mut self.jac[piece.at..piece.at + grp.rows * piece.block.len()]
    }

    /// Element `(row, col)` of piece `p` of group `g` (row within the group).
    pub fn add_jac(&mut self, g: usize, p: usize, row: usize, col: usize, value: f64) {
        let grp = &self.groups[g];
        let piece = self.pieces[grp.pieces.start + p];
        self.jac[piece.at + row * piece.block.len() + col] += value;
    }

    /// Set residual `row` (absolute row index) to `value` (before whitening).
    pub fn set_residual(&mut self, row: usize, value: f64) {
        self.r[row] = value;
        self.raw[row] = value;
    }

    /// Set residual `row` to its unweighted value `raw` and its whitened
    /// value `r` (for formulations that whiten as they compute).
    pub fn set_whitened(&mut self, row: usize, raw: f64, r: f64) {
        self.r[row] = r;
        self.raw[row] = raw;
    }

    /// Mutable latent derivatives of absolute row `row`.
    pub fn jz_row_mut(&mut self, row: usize) -> &mut [f64] {
        let q = self.latent;
        &mut self.jz[row * q..(row + 1) * q]
    }

    /// Whiten group `g` in place by the lower-triangular `inv_l` (its
    /// rows x rows inverse Cholesky factor, row-major, or any matrix `W`
    /// with `W^T W` the inverse covariance): residuals, pieces, latent
    /// derivatives and lock derivatives are all multiplied by it.
    pub fn whiten_group(&mut self, g: usize, w: &[f64]) {
        let grp = self.groups[g].clone();
        let n = grp.rows;
        let mix = |v: &mut [f64], stride: usize, cols: usize| match n {
            3 => mix_rows::<3>(w, v, stride, cols),
            6 => mix_rows::<6>(w, v, stride, cols),
            _ => mix_rows_any(n, w, v, stride, cols),
        };
        assert!(n <= 9, "whitening groups have at most 9 rows");
        let diagonal = (0..n).all(|a| (0..n).all(|b| a == b || w[a * n + b] == 0.0));
        if diagonal {
            let diag: [f64; 9] = std::array::from_fn(|a| if a < n { w[a * n + a] } else { 0.0 });
            return self.scale_group(g, &diag[..n]);
        }
        mix(&mut self.r[grp.start..grp.start + n], 1, 1);
        let q = self.latent;
        if q > 0 {
            mix(&mut self.jz[grp.start * q..(grp.start + n) * q], q, q);
        }
        for p in grp.pieces.clone() {
            let piece = self.pieces[p];
            let len = piece.block.len();
            mix(&mut self.jac[piece.at..piece.at + n * len], len, len);
        }
        debug_assert!(
            self.locks
                .iter()
                .all(|(row, ..)| *row < grp.start || *row >= grp.start + n)
                || n == 1,
            "lock derivatives are only scaled in one-row groups"
        );
        if n == 1 {
            for l in self.locks.iter_mut().filter(|l| l.0 == grp.start) {
                l.2 *= w[0];
            }
        }
    }

    /// [`Self::whiten_group`] for a diagonal matrix: each row scaled by
    /// its entry of `d`.
    fn scale_group(&mut self, g: usize, d: &[f64]) {
        let grp = self.groups[g].clone();
        let q = self.latent;
        for (a, &s) in d.iter().enumerate() {
            let row = grp.start + a;
            self.r[row] *= s;
            self.jz[row * q..(row + 1) * q]
                .iter_mut()
                .for_each(|v| *v *= s);
        }
        for p in grp.pieces.clone() {
            let piece = self.pieces[p];
            let len = piece.block.len();
            let rows = self.jac[piece.at..piece.at + d.len() * len].chunks_mut(len);
            for (row, &s) in rows.zip(d) {
                row.iter_mut().for_each(|v| *v *= s);
            }
        }
        for l in self.locks.iter_mut() {
            if l.0 >= grp.start && l.0 < grp.start + d.len() {
                l.2 *= d[l.0 - grp.start];
            }
        }
    }

    /// The sum of squared whitened residuals.
    pub fn sum_squares(&self) -> f64 {
        self.r.iter().map(|r| r * r).sum()
    }
}

/// `v <- W v` for the `N` rows of `v` (row stride `stride`, `cols`
/// columns), `W` row-major `N x N`; fixed-size so that it unrolls. The
/// sums run in the same order as [`mix_rows_any`], so both give the same
/// bits.
fn mix_rows<const N: usize>(w: &[f64], v: &mut [f64], stride: usize, cols: usize) {
    let w: [[f64; N]; N] = std::array::from_fn(|a| std::array::from_fn(|b| w[a * N + b]));
    // The rows as slices of `cols` values, so that the loop indexes no
    // strides and checks no bounds.
    let mut chunks = v.chunks_mut(stride);
    let mut rows: [&mut [f64]; N] = std::array::from_fn(|_| {
        let row = chunks.next().expect("a row per weight row");
        row.split_at_mut(cols).0
    });
    for c in 0..cols {
        let x: [f64; N] = std::array::from_fn(|b| rows[b][c]);
        for (a, row) in rows.iter_mut().enumerate() {
            let mut acc = 0.0;
            for b in 0..N {
                acc += w[a][b] * x[b];
            }
            row[c] = acc;
        }
    }
}

/// [`mix_rows`] for any `n <= 9`.
fn mix_rows_any(n: usize, w: &[f64], v: &mut [f64], stride: usize, cols: usize) {
    let mut out = [0.0; 9];
    for c in 0..cols {
        for a in 0..n {
            let mut acc = 0.0;
            for b in 0..n {
                acc += w[a * n + b] * v[b * stride + c];
            }
            out[a] = acc;
        }
        for a in 0..n {
            v[a * stride + c] = out[a];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_cover_the_parameter_vector() {
        for i in 0..POINTS_OFFSET + 6 {
            let b = ParamBlock::of_param(i);
            assert!(b.offset() <= i && i < b.offset() + b.len(), "{i}: {b:?}");
        }
        assert_eq!(
            ParamBlock::of_param(POINTS_OFFSET + 4),
            ParamBlock::Point(1)
        );
    }

    #[test]
    fn whitening_mixes_rows_of_a_group_only() {
        let mut w = ConfigWork::default();
        w.begin(1);
        let g0 = w.group(1, &[ParamBlock::Point(0)], true);
        let g1 = w.group(2, &[ParamBlock::Point(0)], true);
        w.set_residual(0, 5.0);
        w.set_residual(1, 1.0);
        w.set_residual(2, 2.0);
        w.add_jac(g1, 0, 1, 2, 3.0);
        w.jz_row_mut(2)[0] = 4.0;
        // W = [[1, 0], [0.5, 2]].
        w.whiten_group(g1, &[1.0, 0.0, 0.5, 2.0]);
        w.whiten_group(g0, &[0.5]);
        assert_eq!(w.r, vec![2.5, 1.0, 4.5]);
        assert_eq!(w.raw, vec![5.0, 1.0, 2.0]);
        assert_eq!(w.piece_mut(g1, 0)[3 + 2], 6.0);
        assert_eq!(w.jz, vec![0.0, 0.0, 8.0]);
    }

    /// A group given its values whole has the pieces, storage and rows of
    /// one opened zeroed and then written, after another group.
    #[test]
    fn a_group_given_whole_equals_one_written_in_place() {
        let blocks = [ParamBlock::Leg(2), ParamBlock::Point(1)];
        let (leg, point) = (blocks[0].len(), blocks[1].len());
        let values: Vec<f64> = (0..2 * (leg + point)).map(|k| k as f64 + 0.5).collect();
        let mut a = ConfigWork::default();
        let mut b = ConfigWork::default();
        for w in [&mut a, &mut b] {
            w.begin(0);
            w.group(1, &[ParamBlock::Target], true);
        }
        let ga = a.group_of(2, &blocks, &values);
        let gb = b.group(2, &blocks, true);
        b.piece_mut(gb, 0).copy_from_slice(&values[..2 * leg]);
        b.piece_mut(gb, 1).copy_from_slice(&values[2 * leg..]);
        assert_eq!((ga, a.m()), (gb, 3));
        assert_eq!(a.jac, b.jac);
        assert_eq!(a.jac.len(), 12 + 2 * (leg + point));
        assert_eq!(a.groups[ga].pieces, b.groups[gb].pieces);
        for p in 0..2 {
            assert_eq!(a.piece_mut(ga, p), b.piece_mut(gb, p));
        }
    }
}
