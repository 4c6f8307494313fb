//! The identification problem: equations + unknowns (a subset of the
//! parametrisation's coordinates), with `J^T J` and `J^T r` accumulated
//! configuration by configuration (never storing `J`), split over threads.

use super::equations::{Block, Equations};
use super::gauge::Parametrisation;
use super::lm::LeastSquares;
use super::model::CalibModel;
use nalgebra::{DMatrix, DVector};

/// Poses per thread below which accumulation stays on one thread.
const PARALLEL_MIN_POSES: usize = 256;
/// Jacobian rows gathered before one `J_b^T J_b` product.
const BATCH_ROWS: usize = 192;

/// Equations with a set of active unknowns.
pub struct Problem<'a> {
    /// The equations over the data.
    pub equations: &'a dyn Equations,
    /// The unknowns.
    pub param: &'a Parametrisation,
    /// Indices into `param.coords` of the unknowns being solved for; the
    /// others stay at zero (their file values).
    pub active: Vec<usize>,
    /// `(active column, parameter index, weight)` for every component.
    map: Vec<(usize, usize, f64)>,
    /// Per-configuration weights (robust loss, rejection: 0 leaves the
    /// configuration out); all 1 when `None`.
    pub pose_weights: Option<Vec<f64>>,
    /// Gaussian priors: `(parameter index, standard deviation)` (internal
    /// units), each a residual `(P_i - P_i,file) / sigma`.
    pub priors: Vec<(usize, f64)>,
    /// Hard bounds on the active unknowns, `(lower, upper)`.
    pub bounds: Option<(Vec<f64>, Vec<f64>)>,
}

/// One configuration's sum of squared whitened residuals, and its
/// residuals in mm.
pub type PoseResiduals = (f64, Vec<f64>);

/// Normal equations of one pass.
pub struct Normal {
    /// `sum r^2`.
    pub cost: f64,
    /// `J^T J`.
    pub jtj: DMatrix<f64>,
    /// `J^T r`.
    pub jtr: DVector<f64>,
    /// Residual count.
    pub residuals: usize,
}

impl<'a> Problem<'a> {
    /// A problem solving for the coordinates `active`.
    pub fn new(
        equations: &'a dyn Equations,
        param: &'a Parametrisation,
        active: Vec<usize>,
    ) -> Problem<'a> {
        let mut map = Vec::new();
        for (col, &c) in active.iter().enumerate() {
            for &(i, w) in &param.coords[c].components {
                map.push((col, i, w));
            }
        }
        Problem {
            equations,
            param,
            active,
            map,
            pose_weights: None,
            priors: Vec::new(),
            bounds: None,
        }
    }

    /// Full coordinate vector from active unknowns.
    pub fn full(&self, x: &[f64]) -> Vec<f64> {
        let mut z = vec![0.0; self.param.coords.len()];
        for (j, &c) in self.active.iter().enumerate() {
            z[c] = x[j];
        }
        z
    }

    /// The prepared model at active unknowns `x`.
    pub fn model(&self, x: &[f64]) -> CalibModel {
        CalibModel::new(&self.param.params(&self.full(x)))
    }

    fn accumulate_range(
        &self,
        model: &CalibModel,
        poses: std::ops::Range<usize>,
        jac: bool,
    ) -> Result<Normal, String> {
        let n = self.active.len();
        let nj = if jac { n } else { 0 };
        let mut jtj = DMatrix::zeros(nj, nj);
        let mut jtr = DVector::zeros(nj);
        let mut cost = 0.0;
        let mut residuals = 0;
        let mut block = Block::new();
        // Rows are gathered into a batch and added with one matrix product
        // (J_b^T J_b), which is much faster than row-by-row updates.
        let mut jb = DMatrix::<f64>::zeros(BATCH_ROWS, nj);
        let mut jbt = DMatrix::<f64>::zeros(nj, BATCH_ROWS);
        let mut rb = DVector::<f64>::zeros(BATCH_ROWS);
        let mut used = 0;
        let flush = |jb: &DMatrix<f64>,
                     jbt: &mut DMatrix<f64>,
                     rb: &DVector<f64>,
                     used: usize,
                     jtj: &mut DMatrix<f64>,
                     jtr: &mut DVector<f64>| {
            if used == 0 {
                return;
            }
            jb.transpose_to(jbt);
            let jv = jb.rows(0, used);
            let jtv = jbt.columns(0, used);
            jtj.gemm(1.0, &jtv, &jv, 1.0);
            jtr.gemv(1.0, &jtv, &rb.rows(0, used), 1.0);
        };
        for k in poses {
            let sw = match &self.pose_weights {
                Some(w) if w[k] == 0.0 => continue,
                Some(w) => w[k].sqrt(),
                None => 1.0,
            };
            self.equations
                .eval(model, k, &mut block, jac)
                .map_err(|e| e.to_string())?;
            if jac && used + block.m > BATCH_ROWS {
                flush(&jb, &mut jbt, &rb, used, &mut jtj, &mut jtr);
                used = 0;
            }
            for a in 0..block.m {
                let r = block.r[a] * sw;
                if !r.is_finite() {
                    return Err(format!("configuration {k}: residual is not finite"));
                }
                cost += r * r;
                residuals += 1;
                if !jac {
                    continue;
                }
                self.map_row(&block.jac[a], &mut jb, used);
                if sw != 1.0 {
                    for c in 0..n {
                        jb[(used, c)] *= sw;
                    }
                }
                rb[used] = r;
                used += 1;
            }
        }
        if jac {
            flush(&jb, &mut jbt, &rb, used, &mut jtj, &mut jtr);
        }
        Ok(Normal {
            cost,
            jtj,
            jtr,
            residuals,
        })
    }

    /// Write Jacobian row `jrow` (full parameter vector) in the active
    /// unknowns into row `row` of `out`.
    fn map_row(&self, jrow: &[f64; crate::params::N_PARAMS], out: &mut DMatrix<f64>, row: usize) {
        for col in 0..self.active.len() {
            out[(row, col)] = 0.0;
        }
        for &(col, i, w) in &self.map {
            out[(row, col)] += w * jrow[i];
        }
    }

    /// The Jacobian rows (in the active unknowns) of configuration `k`
    /// written into the first rows of `out`; returns their number.
    pub fn pose_rows(
        &self,
        model: &CalibModel,
        k: usize,
        block: &mut Block,
        out: &mut DMatrix<f64>,
    ) -> Result<usize, String> {
        self.equations
            .eval(model, k, block, true)
            .map_err(|e| e.to_string())?;
        for a in 0..block.m {
            self.map_row(&block.jac[a], out, a);
        }
        Ok(block.m)
    }

    /// Cost and (if `jac`) normal equations at active unknowns `x`.
    pub fn normal(&self, x: &[f64], jac: bool) -> Result<Normal, String> {
        let model = self.model(x);
        let poses = self.equations.poses();
        let threads = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .min(8);
        let total = if poses < 2 * PARALLEL_MIN_POSES || threads < 2 {
            self.accumulate_range(&model, 0..poses, jac)?
        } else {
            let chunk = poses.div_ceil(threads);
            let parts: Vec<Result<Normal, String>> = std::thread::scope(|s| {
                let handles: Vec<_> = (0..threads)
                    .map(|t| {
                        let range = (t * chunk).min(poses)..((t + 1) * chunk).min(poses);
                        let model = &model;
                        s.spawn(move || self.accumulate_range(model, range, jac))
                    })
                    .collect();
                handles
                    .into_iter()
                    .map(|h| h.join().expect("accumulation thread panicked"))
                    .collect()
            });
            let mut it = parts.into_iter();
            let mut acc = it.next().expect("at least one thread")?;
            for p in it {
                let p = p?;
                acc.cost += p.cost;
                acc.residuals += p.residuals;
                if jac {
                    acc.jtj += p.jtj;
                    acc.jtr += p.jtr;
                }
            }
            acc
        };
        let mut total = total;
        self.add_priors(x, &mut total, jac);
        Ok(total)
    }

    /// The prior residuals' row (in the active unknowns) of parameter `i`.
    fn prior_row(&self, i: usize, sigma: f64) -> Vec<(usize, f64)> {
        self.map
            .iter()
            .filter(|(_, p, _)| *p == i)
            .map(|&(col, _, w)| (col, w / sigma))
            .collect()
    }

    /// Prior residuals `(P_i - P_i,file) / sigma` at active unknowns `x`.
    pub fn prior_residuals(&self, x: &[f64]) -> Vec<f64> {
        self.priors
            .iter()
            .map(|&(i, sigma)| {
                self.prior_row(i, sigma)
                    .iter()
                    .map(|(c, w)| w * x[*c])
                    .sum()
            })
            .collect()
    }

    fn add_priors(&self, x: &[f64], total: &mut Normal, jac: bool) {
        for &(i, sigma) in &self.priors {
            let row = self.prior_row(i, sigma);
            let r: f64 = row.iter().map(|(c, w)| w * x[*c]).sum();
            total.cost += r * r;
            total.residuals += 1;
            if jac {
                for &(a, wa) in &row {
                    total.jtr[a] += wa * r;
                    for &(b, wb) in &row {
                        total.jtj[(a, b)] += wa * wb;
                    }
                }
            }
        }
    }

    /// Residuals of every configuration at active unknowns `x`, each
    /// computable or not, as (sum of squared whitened residuals, residuals
    /// in mm); pose weights are not applied, so left-out configurations
    /// show too.
    pub fn pose_residuals(&self, x: &[f64]) -> Vec<Result<PoseResiduals, String>> {
        let model = self.model(x);
        let mut block = Block::new();
        (0..self.equations.poses())
            .map(|k| {
                self.equations
                    .eval(&model, k, &mut block, false)
                    .map_err(|e| e.to_string())?;
                let ss = block.r[..block.m].iter().map(|r| r * r).sum::<f64>();
                Ok((ss, block.residuals_mm().to_vec()))
            })
            .collect()
    }
}

impl LeastSquares for Problem<'_> {
    fn dim(&self) -> usize {
        self.active.len()
    }

    fn bounds(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        self.bounds.clone()
    }

    fn normal_equations(
        &self,
        x: &DVector<f64>,
    ) -> Result<(f64, DMatrix<f64>, DVector<f64>), String> {
        let n = self.normal(x.as_slice(), true)?;
        Ok((n.cost, n.jtj, n.jtr))
    }
}
