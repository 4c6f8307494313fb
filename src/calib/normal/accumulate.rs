//! The per-chunk accumulation of the normal equations: one configuration's
//! residual blocks mapped to the active unknowns, added by scatter or
//! batched products, its latent eliminated (Schur complement on the 6x6
//! block), and an experiment's lock values eliminated at its end.

use super::{cholesky, Latent, NormalEquations, Problem, Units, BATCH_ROWS, DENSE_WIDTH};
use crate::calib::blocks::{ConfigWork, Eval, MAX_LATENT};
use crate::calib::forms::{EvalError, EvalFailure};
use crate::calib::model::CalibModel;
use nalgebra::{DMatrix, DVector};

/// Rows gathered for one `H += s B^T B` product (and `g += B^T r` for
/// rows that carry their residual).
struct Batch {
    rows: DMatrix<f64>,
    rows_t: DMatrix<f64>,
    r: DVector<f64>,
    used: usize,
}

impl Batch {
    fn new(n: usize) -> Batch {
        Batch {
            rows: DMatrix::zeros(BATCH_ROWS, n),
            rows_t: DMatrix::zeros(n, BATCH_ROWS),
            r: DVector::zeros(BATCH_ROWS),
            used: 0,
        }
    }

    /// A zeroed row to fill (room was reserved).
    fn row(&mut self) -> usize {
        assert!(
            self.used < BATCH_ROWS,
            "room is reserved before rows are added"
        );
        let r = self.used;
        self.rows.row_mut(r).fill(0.0);
        self.r[r] = 0.0;
        self.used += 1;
        r
    }

    /// Make room for `rows` consecutive rows.
    fn reserve(&mut self, rows: usize, h: &mut DMatrix<f64>, sign: f64) {
        if self.used + rows > BATCH_ROWS {
            self.flush(h, sign);
        }
    }

    /// Make room for `rows` consecutive rows that carry residuals.
    fn reserve_with(&mut self, rows: usize, h: &mut DMatrix<f64>, g: &mut DVector<f64>) {
        if self.used + rows > BATCH_ROWS {
            self.flush_with(h, Some(g), 1.0);
        }
    }

    fn flush(&mut self, h: &mut DMatrix<f64>, sign: f64) {
        self.flush_with(h, None, sign);
    }

    /// Flush, adding `B^T r` to `g` too when given.
    fn flush_with(&mut self, h: &mut DMatrix<f64>, g: Option<&mut DVector<f64>>, sign: f64) {
        if self.used == 0 {
            return;
        }
        self.rows.transpose_to(&mut self.rows_t);
        let b = self.rows.rows(0, self.used);
        let bt = self.rows_t.columns(0, self.used);
        h.gemm(sign, &bt, &b, 1.0);
        if let Some(g) = g {
            g.gemv(1.0, &bt, &self.r.rows(0, self.used), 1.0);
        }
        self.used = 0;
    }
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
    /// Mapped piece values of the current group and `(cols, offset)` of each.
    mapped: Vec<f64>,
    segs: Vec<(&'p [usize], usize)>,
    scratch: Vec<f64>,
    /// `E = J^T U` (n x latent, row-major) of the current configuration.
    e: Vec<f64>,
    pos: Batch,
    neg: Batch,
    locks: Option<LockBlock>,
    lock_diag: DVector<f64>,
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
            mapped: Vec::new(),
            segs: Vec::new(),
            scratch: Vec::new(),
            e: vec![0.0; n * MAX_LATENT],
            pos: Batch::new(if n > DENSE_WIDTH { n } else { 0 }),
            neg: Batch::new(n),
            locks: (slots > 0).then(|| LockBlock {
                slots,
                hc: vec![0.0; n * slots],
                hcc: DMatrix::zeros(slots, slots),
                gc: DVector::zeros(slots),
            }),
            lock_diag: DVector::zeros(n),
        }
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

    pub(super) fn finish(mut self) -> Result<NormalEquations, EvalError> {
        if self.mode.jacobian() {
            self.pos
                .flush_with(&mut self.out.jtj, Some(&mut self.out.jtr), 1.0);
            self.neg.flush(&mut self.out.jtj, -1.0);
            for c in 0..self.n {
                self.out.diag_after_latent[c] = self.out.jtj[(c, c)] + self.lock_diag[c];
            }
        }
        Ok(self.out)
    }

    fn config(&mut self, model: &CalibModel, k: usize) -> Result<(), EvalError> {
        let w = self.problem.weight(k);
        if w == 0.0 {
            return Ok(());
        }
        self.problem
            .form
            .eval(model, k, &mut self.work, self.mode)?;
        if !self.work.r.iter().all(|r| r.is_finite()) {
            return Err(EvalFailure::NonFinite.at(k));
        }
        self.out.residuals += self.work.m();
        let sw = w.sqrt();
        for r in &self.work.r {
            let r = r * sw;
            self.out.cost += r * r;
        }
        self.lock_rhs(w);
        if self.mode.jacobian() {
            self.e.iter_mut().for_each(|v| *v = 0.0);
            self.reserve_dense();
            for g in 0..self.work.groups.len() {
                self.group(g, w);
            }
        }
        if self.work.latent > 0 {
            let lat = Latent::of(&self.work).map_err(|f| f.at(k))?;
            self.eliminate_latent(&lat, w);
        }
        Ok(())
    }

    /// Keep a configuration's wide rows in one batch (the summation order
    /// then does not depend on where batches end).
    fn reserve_dense(&mut self) {
        let rows: usize = self
            .work
            .groups
            .iter()
            .filter(|g| self.width(g) > DENSE_WIDTH)
            .map(|g| g.rows)
            .sum();
        if rows > 0 {
            self.pos
                .reserve_with(rows, &mut self.out.jtj, &mut self.out.jtr);
        }
    }

    /// Number of active unknowns a group touches.
    fn width(&self, g: &crate::calib::blocks::RowGroup) -> usize {
        g.pieces
            .clone()
            .map(|p| self.problem.block_width(self.work.pieces[p].block))
            .sum()
    }

    /// Map group `g`'s pieces and add its products.
    fn group(&mut self, g: usize, w: f64) {
        let grp = self.work.groups[g].clone();
        self.mapped.clear();
        self.segs.clear();
        for p in grp.pieces.clone() {
            let cols = self
                .problem
                .map_piece(&self.work, grp.rows, p, &mut self.scratch);
            if cols.is_empty() {
                continue;
            }
            self.segs.push((cols, self.mapped.len()));
            self.mapped.extend_from_slice(&self.scratch);
        }
        let width: usize = self.segs.iter().map(|s| s.0.len()).sum();
        let dense = width > DENSE_WIDTH;
        for row in 0..grp.rows {
            self.row_terms(grp.start, row, w, !dense);
        }
        if dense {
            self.dense_rows(grp.start, grp.rows, w);
        } else {
            self.scatter(grp.rows, w);
        }
    }

    /// Gradient (when `gradient`), diagonal, latent and lock terms of one
    /// row of the group.
    fn row_terms(&mut self, start: usize, row: usize, w: f64, gradient: bool) {
        let abs = start + row;
        let r = self.work.r[abs];
        let q = self.work.latent;
        for &(cols, off) in &self.segs {
            let vals = &self.mapped[off + row * cols.len()..off + (row + 1) * cols.len()];
            for (a, &c) in cols.iter().enumerate() {
                let v = vals[a];
                if gradient {
                    self.out.jtr[c] += w * v * r;
                }
                self.out.diag_before[c] += w * v * v;
                for z in 0..q {
                    self.e[c * MAX_LATENT + z] += v * self.work.jz[abs * q + z];
                }
            }
            if let Some(lb) = &mut self.locks {
                for &(_, slot, d) in self.work.locks.iter().filter(|l| l.0 == abs) {
                    for (a, &c) in cols.iter().enumerate() {
                        lb.hc[c * lb.slots + slot] += w * vals[a] * d;
                    }
                }
            }
        }
    }

    /// `H += w J_g^T J_g` by scatter over the group's pieces.
    fn scatter(&mut self, rows: usize, w: f64) {
        let h = &mut self.out.jtj;
        for &(c1, o1) in &self.segs {
            for &(c2, o2) in &self.segs {
                for row in 0..rows {
                    let v1 = &self.mapped[o1 + row * c1.len()..o1 + (row + 1) * c1.len()];
                    let v2 = &self.mapped[o2 + row * c2.len()..o2 + (row + 1) * c2.len()];
                    for (a, &ca) in c1.iter().enumerate() {
                        let x = w * v1[a];
                        for (b, &cb) in c2.iter().enumerate() {
                            h[(ca, cb)] += x * v2[b];
                        }
                    }
                }
            }
        }
    }

    /// `H += w J_g^T J_g` and `g += w J_g^T r` through the batched
    /// products (wide groups).
    fn dense_rows(&mut self, start: usize, rows: usize, w: f64) {
        let sw = w.sqrt();
        for row in 0..rows {
            let b = self.pos.row();
            self.pos.r[b] = self.work.r[start + row] * sw;
            for &(cols, off) in &self.segs {
                let vals = &self.mapped[off + row * cols.len()..off + (row + 1) * cols.len()];
                for (a, &c) in cols.iter().enumerate() {
                    self.pos.rows[(b, c)] += sw * vals[a];
                }
            }
        }
    }

    /// The configuration's latent: `H -= w F F^T`, `g -= w F y`, `cost -= w
    /// y^T y` with `F = E L^-T`; lock couplings likewise.
    fn eliminate_latent(&mut self, lat: &Latent, w: f64) {
        let q = lat.q;
        let y = lat.y;
        self.out.cost -= w * y[..q].iter().map(|v| v * v).sum::<f64>();
        let yl = self.lock_latent(lat);
        if let (Some(lb), Some(yl)) = (&mut self.locks, &yl) {
            for a in 0..lb.slots {
                lb.gc[a] -= w * (0..q).map(|z| yl[a][z] * y[z]).sum::<f64>();
                for b in 0..lb.slots {
                    lb.hcc[(a, b)] -= w * (0..q).map(|z| yl[a][z] * yl[b][z]).sum::<f64>();
                }
            }
        }
        if !self.mode.jacobian() {
            return;
        }
        let sw = w.sqrt();
        self.neg.reserve(q, &mut self.out.jtj, -1.0);
        let rows: Vec<usize> = (0..q).map(|_| self.neg.row()).collect();
        for c in 0..self.n {
            let mut ec = [0.0; MAX_LATENT];
            ec[..q].copy_from_slice(&self.e[c * MAX_LATENT..c * MAX_LATENT + q]);
            if ec[..q].iter().all(|v| *v == 0.0) {
                continue;
            }
            let f = lat.solve(&ec);
            self.out.jtr[c] -= w * (0..q).map(|z| f[z] * y[z]).sum::<f64>();
            for z in 0..q {
                self.neg.rows[(rows[z], c)] = sw * f[z];
            }
            if let (Some(lb), Some(yl)) = (&mut self.locks, &yl) {
                for s in 0..lb.slots {
                    lb.hc[c * lb.slots + s] -= w * (0..q).map(|z| f[z] * yl[s][z]).sum::<f64>();
                }
            }
        }
    }

    /// `L^-1 U^T J_c` per lock slot (slots x latent), if the configuration
    /// touches lock values.
    fn lock_latent(&self, lat: &Latent) -> Option<Vec<[f64; MAX_LATENT]>> {
        let lb = self.locks.as_ref()?;
        let q = lat.q;
        let mut y = vec![[0.0; MAX_LATENT]; lb.slots];
        for &(row, slot, d) in &self.work.locks {
            for z in 0..q {
                y[slot][z] += self.work.jz[row * q + z] * d;
            }
        }
        Some(y.iter().map(|v| lat.solve(v)).collect())
    }

    /// `H_cc += w J_c^T J_c`, `g_c += w J_c^T r`.
    fn lock_rhs(&mut self, w: f64) {
        let Some(lb) = &mut self.locks else { return };
        for (i, &(row, s1, d1)) in self.work.locks.iter().enumerate() {
            lb.gc[s1] += w * d1 * self.work.r[row];
            for &(row2, s2, d2) in &self.work.locks[i..] {
                if row2 == row {
                    lb.hcc[(s1, s2)] += w * d1 * d2;
                    if s1 != s2 {
                        lb.hcc[(s2, s1)] += w * d1 * d2;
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
        let mut hcc = [[0.0; MAX_LATENT]; MAX_LATENT];
        assert!(s <= MAX_LATENT, "at most {MAX_LATENT} constrained joints");
        for a in 0..s {
            for b in 0..s {
                hcc[a][b] = lb.hcc[(a, b)];
            }
        }
        let l = cholesky(&hcc, s).ok_or(EvalFailure::SingularLocks)?;
        let mut gc = [0.0; MAX_LATENT];
        gc[..s].copy_from_slice(lb.gc.as_slice());
        let yc = super::forward(&l, &gc, s);
        self.out.cost -= yc[..s].iter().map(|v| v * v).sum::<f64>();
        if !self.mode.jacobian() {
            return Ok(());
        }
        let mut gmat = DMatrix::zeros(self.n, s);
        for c in 0..self.n {
            let mut hc = [0.0; MAX_LATENT];
            hc[..s].copy_from_slice(&lb.hc[c * s..(c + 1) * s]);
            let gr = super::forward(&l, &hc, s);
            for a in 0..s {
                gmat[(c, a)] = gr[a];
            }
            self.out.jtr[c] -= (0..s).map(|a| gr[a] * yc[a]).sum::<f64>();
            self.lock_diag[c] += (0..s).map(|a| gr[a] * gr[a]).sum::<f64>();
        }
        self.out.jtj.gemm(-1.0, &gmat, &gmat.transpose(), 1.0);
        Ok(())
    }
}
