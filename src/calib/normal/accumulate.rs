//! The per-chunk accumulation of the normal equations (arrowhead
//! structure). A configuration's latent is eliminated through the reduced
//! row space `M = I - V V^T` (`V = U L^-T`, `L L^T = U^T U + Lambda`):
//!
//! * `J^T J` of each row group is added through a batch per block
//!   signature (the blocks the group touches, such as `[Leg i, Target]`):
//!   one matrix product per batch into a small local matrix, scattered
//!   into the chunk's `J^T J` once, at the end;
//! * the latent's `F F^T` (`F = J^T V`, `q` dense rows per configuration)
//!   goes through one more batch, subtracted on and above the diagonal
//!   only (it is symmetric), the lower triangle copied down at the end;
//! * the gradient is `J^T M r`: the groups' rows carry `M r` instead of `r`;
//! * an experiment's lock values (`J_c`) are eliminated at its end.

use super::gram::{mirror_upper, Batch};
use super::latent_products::latent_products;
use super::records::ResidualRecords;
use super::{
    reduced_sum_squares, reduced_with, Latent, NormalEquations, Problem, Units, BATCH_ROWS,
};
use crate::calib::blocks::{ConfigWork, Eval, MAX_BLOCKS, MAX_LATENT};
use crate::calib::forms::{EvalError, EvalFailure};
use crate::calib::model::CalibModel;
use nalgebra::{DMatrix, DVector};

/// The rows of one block signature: their batch and local normal matrix.
struct Signature {
    /// The set of blocks (bit `id`), the key.
    mask: u32,
    /// Active columns of the concatenated blocks, in batch-column order.
    cols: Vec<usize>,
    batch: Batch,
    h: DMatrix<f64>,
    g: Vec<f64>,
}

/// The lock values of the experiment being accumulated.
struct LockBlock {
    slots: usize,
    /// `H_theta,c` (n x slots, row-major).
    hc: Vec<f64>,
    /// `H_cc` (slots x slots).
    hcc: DMatrix<f64>,
    /// `g_c`.
    gc: DVector<f64>,
}

/// One chunk's normal equations under construction.
pub(super) struct Accumulator<'p, 'a> {
    problem: &'p Problem<'a>,
    mode: Eval,
    n: usize,
    out: NormalEquations,
    work: ConfigWork,
    signatures: Vec<Signature>,
    /// `V = U L^-T` (m x latent, row-major) of the current configuration.
    v: Vec<f64>,
    /// `M r` of the current configuration.
    reduced_r: Vec<f64>,
    neg: Batch,
    /// The signature of each group of the current configuration.
    group_sigs: Vec<usize>,
    /// Rows of the current configuration per signature.
    need: Vec<usize>,
    locks: Option<LockBlock>,
    lock_diag: DVector<f64>,
    /// Every configuration's residuals, when the problem records them.
    records: Option<ResidualRecords>,
}

impl<'p, 'a> Accumulator<'p, 'a> {
    pub(super) fn new(problem: &'p Problem<'a>, mode: Eval) -> Accumulator<'p, 'a> {
        let n = if mode.jacobian() { problem.dim() } else { 0 };
        let slots = problem.form.experiments().map_or(0, |e| e.slots);
        Accumulator {
            problem,
            mode,
            n,
            out: NormalEquations::zeros(n),
            work: ConfigWork::default(),
            signatures: Vec::new(),
            v: Vec::new(),
            reduced_r: Vec::new(),
            neg: Batch::new(n, BATCH_ROWS),
            group_sigs: Vec::new(),
            need: Vec::new(),
            locks: (slots > 0).then(|| LockBlock {
                slots,
                hc: vec![0.0; n * slots],
                hcc: DMatrix::zeros(slots, slots),
                gc: DVector::zeros(slots),
            }),
            lock_diag: DVector::zeros(n),
            records: None,
        }
    }

    /// Record the residuals of the chunk's configurations (about
    /// `configs` of them) when the problem records them.
    pub(super) fn recording(mut self, configs: usize) -> Self {
        if self.problem.records {
            let rows = self.problem.form.rows().len();
            self.records = Some(ResidualRecords::with_capacity(configs, rows));
        }
        self
    }

    /// Add unit `u` (a configuration, or an experiment's configurations
    /// with their lock values eliminated).
    pub(super) fn unit(
        &mut self,
        model: &CalibModel,
        units: &Units,
        u: usize,
    ) -> Result<(), EvalError> {
        match units {
            Units::Configs(_) => self.config(model, u),
            Units::Experiments(_) => {
                self.begin_experiment();
                for &k in units.configs(u) {
                    self.config(model, k)?;
                }
                self.end_experiment().map_err(|f| f.at(units.configs(u)[0]))
            }
        }
    }

    /// The chunk's normal equations, and its configurations' residuals
    /// when the problem records them.
    pub(super) fn finish(
        mut self,
    ) -> Result<(NormalEquations, Option<ResidualRecords>), EvalError> {
        let records = self.records.take();
        if !self.mode.jacobian() {
            return Ok((self.out, records));
        }
        for sig in &mut self.signatures {
            sig.batch.flush(&mut sig.h, Some(&mut sig.g), 1.0);
            for (a, &ca) in sig.cols.iter().enumerate() {
                self.out.jtr[ca] += sig.g[a];
                self.out.diag_before[ca] += sig.h[(a, a)];
                for (b, &cb) in sig.cols.iter().enumerate() {
                    self.out.jtj[(ca, cb)] += sig.h[(a, b)];
                }
            }
        }
        self.neg.flush_upper(&mut self.out.jtj, -1.0);
        mirror_upper(&mut self.out.jtj);
        for c in 0..self.n {
            self.out.diag_after_latent[c] = self.out.jtj[(c, c)] + self.lock_diag[c];
        }
        Ok((self.out, records))
    }

    fn config(&mut self, model: &CalibModel, k: usize) -> Result<(), EvalError> {
        let w = self.problem.weight(k);
        if w == 0.0 {
            self.record_unused(model, k);
            return Ok(());
        }
        self.problem
            .form
            .eval(model, k, &mut self.work, self.mode)?;
        if !self.work.r.iter().all(|r| r.is_finite()) {
            return Err(EvalFailure::NonFinite.at(k));
        }
        let m = self.work.m();
        self.out.residuals += m;
        let sw = w.sqrt();
        for r in &self.work.r {
            let r = r * sw;
            self.out.cost += r * r;
        }
        self.reduced_r.clear();
        self.reduced_r.extend_from_slice(&self.work.r);
        let lat = match self.work.latent {
            0 => None,
            _ => Some(Latent::of(&self.work).map_err(|f| f.at(k))?),
        };
        if let Some(lat) = &lat {
            self.out.cost -= w * lat.reduction();
            if self.mode.jacobian() || self.locks.is_some() {
                self.latent_rows(lat);
            }
        }
        if let Some(rec) = &mut self.records {
            rec.push(
                k,
                Ok((reduced_with(&self.work, lat.as_ref()), &self.work.raw)),
            );
        }
        self.lock_terms(w);
        if self.mode.jacobian() {
            self.groups(sw);
        }
        Ok(())
    }

    /// Record the residuals of configuration `k`, which takes no part in
    /// the fit (rejected), when the problem records them: evaluated as
    /// [`Problem::config_residuals`] does, its failure kept as its record.
    fn record_unused(&mut self, model: &CalibModel, k: usize) {
        let Some(rec) = &mut self.records else { return };
        let value = self
            .problem
            .form
            .eval(model, k, &mut self.work, Eval::Residuals)
            .and_then(|()| reduced_sum_squares(&self.work).map_err(|f| f.at(k)))
            .map(|sum| (sum, self.work.raw.as_slice()));
        rec.push(k, value);
    }

    /// `V = U L^-T` and `M r = r - V y` of the current configuration.
    fn latent_rows(&mut self, lat: &Latent) {
        let (m, q) = (self.work.m(), MAX_LATENT);
        self.v.resize(m * q, 0.0);
        for row in 0..m {
            let vr = lat.solve(&self.work.jz[row * q..(row + 1) * q]);
            self.v[row * q..(row + 1) * q].copy_from_slice(vr.as_slice());
            self.reduced_r[row] -= vr.dot(&lat.y);
        }
    }

    /// The signature of a group (created on first use).
    fn signature(&mut self, g: usize) -> usize {
        let grp = &self.work.groups[g];
        let mask = grp
            .pieces
            .clone()
            .fold(0u32, |m, p| m | 1 << self.work.pieces[p].block.id());
        if let Some(i) = self.signatures.iter().position(|s| s.mask == mask) {
            return i;
        }
        let cols: Vec<usize> = (0..MAX_BLOCKS as u32)
            .filter(|b| mask & (1 << b) != 0)
            .flat_map(|b| self.problem.block_cols(b as usize).iter().copied())
            .collect();
        let w = cols.len();
        self.signatures.push(Signature {
            mask,
            cols,
            batch: Batch::new(w, BATCH_ROWS),
            h: DMatrix::zeros(w, w),
            g: vec![0.0; w],
        });
        self.signatures.len() - 1
    }

    /// Every group's rows, scaled by `sqrt(w)` and mapped to the active
    /// columns straight into its signature's batch (with `M r`), and with
    /// a latent the `q` rows `sqrt(w) V^T J` of `F^T` into the subtracted
    /// batch.
    fn groups(&mut self, sw: f64) {
        let q = self.work.latent;
        if q > 0 && !self.neg.fits(q) {
            self.neg.flush_upper(&mut self.out.jtj, -1.0);
        }
        let neg_base = if q > 0 { self.neg.push_zeroed(q) } else { 0 };
        self.reserve_signatures();
        for g in 0..self.work.groups.len() {
            let s = self.group_sigs[g];
            let grp = self.work.groups[g].clone();
            let sig = &mut self.signatures[s];
            let base = sig.batch.push_zeroed(grp.rows);
            for row in 0..grp.rows {
                sig.batch.r[base + row] = self.reduced_r[grp.start + row] * sw;
            }
            let mut col0 = 0;
            for p in grp.pieces.clone() {
                let piece = self.work.pieces[p];
                let map = self.problem.block_map(piece.block.id());
                let (len, width) = (piece.block.len(), map.cols.len());
                let src = &self.work.jac[piece.at..piece.at + grp.rows * len];
                for row in 0..grp.rows {
                    let dst = &mut sig.batch.row_mut(base + row)[col0..col0 + width];
                    map.map_row_scaled(&src[row * len..(row + 1) * len], sw, dst);
                }
                if q > 0 {
                    let rows = &sig.batch.rows[base * sig.batch.width..];
                    let at = (col0, sig.batch.width);
                    latent_products(&mut self.neg, neg_base, &self.v, q, &grp, rows, at, map);
                }
                col0 += width;
            }
        }
    }

    /// Make room in every signature's batch for all of the configuration's
    /// rows of that signature (batches then end at configuration
    /// boundaries, and the summation order does not depend on group sizes).
    /// Each group's signature goes to `group_sigs`.
    fn reserve_signatures(&mut self) {
        self.group_sigs.clear();
        for g in 0..self.work.groups.len() {
            let s = self.signature(g);
            self.group_sigs.push(s);
        }
        self.need.clear();
        self.need.resize(self.signatures.len(), 0);
        for (grp, &s) in self.work.groups.iter().zip(&self.group_sigs) {
            self.need[s] += grp.rows;
        }
        for (sig, &rows) in self.signatures.iter_mut().zip(&self.need) {
            if rows > 0 && !sig.batch.fits(rows) {
                sig.batch.flush(&mut sig.h, Some(&mut sig.g), 1.0);
            }
        }
    }

    /// Lock couplings of the configuration: `H_theta,c += J^T M J_c`,
    /// `H_cc += J_c^T M J_c`, `g_c += J_c^T M r`.
    fn lock_terms(&mut self, w: f64) {
        let Some(lb) = &mut self.locks else { return };
        let (m, q, s) = (self.work.m(), self.work.latent, lb.slots);
        // M J_c = J_c - V (V^T J_c), m x s.
        let mut mjc = vec![0.0; m * s];
        let mut vtjc = vec![0.0; q * s];
        for &(row, slot, d) in &self.work.locks {
            mjc[row * s + slot] += d;
            for z in 0..q {
                vtjc[z * s + slot] += self.v[row * q + z] * d;
            }
        }
        for row in 0..m {
            for slot in 0..s {
                mjc[row * s + slot] -= (0..q)
                    .map(|z| self.v[row * q + z] * vtjc[z * s + slot])
                    .sum::<f64>();
            }
        }
        for &(row, s1, d) in &self.work.locks {
            for s2 in 0..s {
                lb.hcc[(s1, s2)] += w * d * mjc[row * s + s2];
            }
        }
        for row in 0..m {
            for slot in 0..s {
                lb.gc[slot] += w * mjc[row * s + slot] * self.work.r[row];
            }
        }
        if !self.mode.jacobian() {
            return;
        }
        let mut scratch = Vec::new();
        for g in &self.work.groups {
            for p in g.pieces.clone() {
                let cols = self.problem.map_piece(&self.work, g.rows, p, &mut scratch);
                for row in 0..g.rows {
                    for (a, &c) in cols.iter().enumerate() {
                        let j = scratch[row * cols.len() + a];
                        for slot in 0..s {
                            lb.hc[c * s + slot] += w * j * mjc[(g.start + row) * s + slot];
                        }
                    }
                }
            }
        }
    }

    fn begin_experiment(&mut self) {
        if let Some(lb) = &mut self.locks {
            lb.hc.iter_mut().for_each(|v| *v = 0.0);
            lb.hcc.fill(0.0);
            lb.gc.fill(0.0);
        }
    }

    /// Eliminate the experiment's lock values: `H -= G G^T`, `g -= G y_c`,
    /// `cost -= y_c^T y_c` with `G = H_theta,c L_c^-T`, `L_c L_c^T = H_cc`.
    fn end_experiment(&mut self) -> Result<(), EvalFailure> {
        let Some(lb) = &self.locks else { return Ok(()) };
        let s = lb.slots;
        let l = lb
            .hcc
            .clone()
            .cholesky()
            .ok_or(EvalFailure::SingularLocks)?
            .l();
        let yc = l
            .solve_lower_triangular(&lb.gc)
            .ok_or(EvalFailure::SingularLocks)?;
        self.out.cost -= yc.norm_squared();
        if !self.mode.jacobian() {
            return Ok(());
        }
        let hc = DMatrix::from_row_slice(self.n, s, &lb.hc);
        // G^T = L^-1 H_c^T.
        let gt = l
            .solve_lower_triangular(&hc.transpose())
            .ok_or(EvalFailure::SingularLocks)?;
        self.out.jtr.gemv(-1.0, &gt.transpose(), &yc, 1.0);
        self.out.jtj.gemm(-1.0, &gt.transpose(), &gt, 1.0);
        for c in 0..self.n {
            self.lock_diag[c] += gt.column(c).norm_squared();
        }
        Ok(())
    }
}
