//! The identification problem: a formulation, the unknowns (a subset of the
//! parametrisation's coordinates), configuration weights, priors and bounds,
//! with `J^T J` and `J^T r` accumulated configuration by configuration
//! (the Jacobian of all unknowns is never formed).
//!
//! Each configuration's residual blocks are mapped from their parameter
//! blocks to the active unknowns. Groups touching few unknowns are added by
//! scatter (their sparsity kept); wide groups go through batched matrix
//! products. A configuration's latent (its platform pose, or its device's
//! noise) is eliminated by a Schur complement on its 6x6 block, and the lock
//! values of an experiment by a second one on theirs, so that time and
//! memory grow linearly with the number of configurations.
//!
//! Configurations are processed in fixed chunks whose partial sums are
//! added in chunk order, so the result does not depend on the number of
//! threads (`HEXCAL_THREADS`, default: the available cores, at most 8).

use super::blocks::{ConfigWork, Eval, MAX_BLOCKS, MAX_LATENT};
use super::forms::{EvalError, EvalFailure, Experiments, Formulation};
use super::gauge::Parametrisation;
use super::model::CalibModel;
use nalgebra::{DMatrix, DVector};

/// Configurations per chunk (the unit of parallel work and of summation).
const CHUNK: usize = 2048;
/// Rows gathered before one batched `B^T B` product.
const BATCH_ROWS: usize = 384;

/// How a configuration takes part in the fit.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseStatus {
    /// Used with full weight.
    Used,
    /// Down-weighted by the robust loss (weight in (0, 1)).
    Downweighted(f64),
    /// Rejected as an outlier.
    Rejected,
}

impl PoseStatus {
    /// The weight of the configuration in the cost.
    pub fn weight(self) -> f64 {
        match self {
            PoseStatus::Used => 1.0,
            PoseStatus::Downweighted(w) => w,
            PoseStatus::Rejected => 0.0,
        }
    }

    /// The status for an IRLS weight.
    pub fn from_weight(w: f64) -> PoseStatus {
        if w >= 1.0 {
            PoseStatus::Used
        } else {
            PoseStatus::Downweighted(w)
        }
    }

    /// The report's name: `rejected`, `downweighted` (weight below 0.999)
    /// or `used`.
    pub fn name(self) -> &'static str {
        match self {
            PoseStatus::Rejected => "rejected",
            s if s.weight() < 0.999 => "downweighted",
            _ => "used",
        }
    }

    /// Whether the configuration was visibly down-weighted (weight below 0.999).
    pub fn is_downweighted(self) -> bool {
        self.name() == "downweighted"
    }
}

/// A Gaussian prior on one parameter: the residual `(P_i - P_i,file) / sigma`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prior {
    /// Flat parameter index.
    pub param: usize,
    /// Standard deviation (internal units).
    pub sigma: f64,
}

/// Lower and upper bounds of the active unknowns.
#[derive(Clone, Debug, PartialEq)]
pub struct Bounds {
    /// Lower bounds.
    pub lower: Vec<f64>,
    /// Upper bounds.
    pub upper: Vec<f64>,
}

/// Normal equations of one pass.
#[derive(Clone, Debug)]
pub struct NormalEquations {
    /// `sum r^2` (latent and lock values eliminated).
    pub cost: f64,
    /// `J^T J` of the reduced problem.
    pub jtj: DMatrix<f64>,
    /// `J^T r` of the reduced problem.
    pub jtr: DVector<f64>,
    /// Residual count.
    pub residuals: usize,
    /// Diagonal of `J^T J` before any elimination.
    pub diag_before: DVector<f64>,
    /// Diagonal after the latent elimination, before the lock values'.
    pub diag_after_latent: DVector<f64>,
    /// Every configuration's residuals at the same point, when the problem
    /// records them ([`Problem::with_residual_records`]); shared, not
    /// copied, by clones and restrictions.
    pub records: Option<std::sync::Arc<ResidualRecords>>,
}

impl NormalEquations {
    fn zeros(n: usize) -> NormalEquations {
        NormalEquations {
            cost: 0.0,
            jtj: DMatrix::zeros(n, n),
            jtr: DVector::zeros(n),
            residuals: 0,
            diag_before: DVector::zeros(n),
            diag_after_latent: DVector::zeros(n),
            records: None,
        }
    }

    /// The same normal equations restricted to the unknowns `idx`.
    pub fn restrict(&self, idx: &[usize]) -> NormalEquations {
        let n = idx.len();
        let pick = |v: &DVector<f64>| DVector::from_fn(n, |a, _| v[idx[a]]);
        NormalEquations {
            cost: self.cost,
            jtj: DMatrix::from_fn(n, n, |a, b| self.jtj[(idx[a], idx[b])]),
            jtr: pick(&self.jtr),
            residuals: self.residuals,
            diag_before: pick(&self.diag_before),
            diag_after_latent: pick(&self.diag_after_latent),
            records: self.records.clone(),
        }
    }

    fn add(&mut self, o: &NormalEquations) {
        self.cost += o.cost;
        self.jtj += &o.jtj;
        self.jtr += &o.jtr;
        self.residuals += o.residuals;
        self.diag_before += &o.diag_before;
        self.diag_after_latent += &o.diag_after_latent;
    }
}

/// The active unknowns of one parameter block and their components.
#[derive(Clone, Debug, Default)]
struct BlockMap {
    /// Active column of each unknown of the block.
    cols: Vec<usize>,
    /// Per unknown: `(offset in the block, weight)` of its components.
    comps: Vec<Vec<(usize, f64)>>,
    /// When every unknown is one parameter with weight 1 (no gauge
    /// direction): its offset in the block, so mapping is a gather.
    gather: Option<Vec<usize>>,
    /// The columns as runs of consecutive ones, so that rows over them
    /// are added as slices: `(first unknown, first column, length)`, in
    /// order.
    runs: Vec<(usize, usize, usize)>,
}

impl BlockMap {
    fn finish(&mut self) {
        self.runs.clear();
        for (a, &c) in self.cols.iter().enumerate() {
            match self.runs.last_mut() {
                Some((_, c0, len)) if *c0 + *len == c => *len += 1,
                _ => self.runs.push((a, c, 1)),
            }
        }
        self.gather = self
            .comps
            .iter()
            .map(|c| match c.as_slice() {
                [(off, w)] if *w == 1.0 => Some(*off),
                _ => None,
            })
            .collect();
    }

    /// Row `src` (the block's parameters) in the block's unknowns, times
    /// `scale` (1 to map alone: the same bits).
    #[inline]
    fn map_row_scaled(&self, src: &[f64], scale: f64, out: &mut [f64]) {
        match &self.gather {
            Some(offs) => {
                for (o, &off) in out.iter_mut().zip(offs) {
                    *o = scale * src[off];
                }
            }
            None => {
                for (o, comps) in out.iter_mut().zip(&self.comps) {
                    *o = scale * comps.iter().map(|&(off, w)| w * src[off]).sum::<f64>();
                }
            }
        }
    }
}

/// One configuration's residuals in mm (unweighted) and its whitened sum of
/// squares (latent eliminated).
#[derive(Clone, Debug)]
pub struct ConfigResiduals {
    /// `r^T C^-1 r`.
    pub sum_squares: f64,
    /// The unweighted residuals.
    pub raw: Vec<f64>,
}

/// A formulation with its active unknowns, weights, priors and bounds.
pub struct Problem<'a> {
    form: &'a dyn Formulation,
    param: &'a Parametrisation,
    active: Vec<usize>,
    maps: Vec<BlockMap>,
    status: Option<Vec<PoseStatus>>,
    priors: Vec<Prior>,
    bounds: Option<Bounds>,
    /// Values of the inactive coordinates (zero: their file values).
    held: Option<Vec<f64>>,
    /// Whether each pass records every configuration's residuals.
    records: bool,
}

impl<'a> Problem<'a> {
    /// A problem solving for the coordinates `active` (indices into
    /// `param.coords`); the others stay at zero (their file values).
    pub fn new(
        form: &'a dyn Formulation,
        param: &'a Parametrisation,
        active: Vec<usize>,
    ) -> Problem<'a> {
        let mut maps = vec![BlockMap::default(); MAX_BLOCKS];
        for (col, &c) in active.iter().enumerate() {
            let coord = &param.coords[c];
            let block = coord.block();
            let m = &mut maps[block.id()];
            m.cols.push(col);
            m.comps.push(
                coord
                    .components
                    .iter()
                    .map(|&(i, w)| (i - block.offset(), w))
                    .collect(),
            );
        }
        maps.iter_mut().for_each(BlockMap::finish);
        Problem {
            form,
            param,
            active,
            maps,
            status: None,
            priors: Vec::new(),
            bounds: None,
            held: None,
            records: false,
        }
    }

    /// With the inactive coordinates held at `values` (one per coordinate)
    /// instead of zero.
    pub fn with_held(mut self, values: Vec<f64>) -> Problem<'a> {
        assert_eq!(values.len(), self.param.coords.len());
        self.held = Some(values);
        self
    }

    /// With per-configuration statuses (outliers).
    pub fn with_status(mut self, status: Vec<PoseStatus>) -> Problem<'a> {
        assert_eq!(status.len(), self.form.configs());
        self.status = Some(status);
        self
    }

    /// With Gaussian priors.
    pub fn with_priors(mut self, priors: Vec<Prior>) -> Problem<'a> {
        self.priors = priors;
        self
    }

    /// With hard bounds on the active unknowns.
    pub fn with_bounds(mut self, bounds: Option<Bounds>) -> Problem<'a> {
        self.bounds = bounds;
        self
    }

    /// With every pass's normal equations carrying every configuration's
    /// residuals ([`NormalEquations::records`]), rejected ones included:
    /// the solver's last accepted pass then gives the residuals at the
    /// solution without another evaluation of every configuration.
    pub fn with_residual_records(mut self) -> Problem<'a> {
        self.records = true;
        self
    }

    /// The same problem with other configuration statuses.
    pub fn reweighted(&self, status: Vec<PoseStatus>) -> Problem<'a> {
        let p = Problem::new(self.form, self.param, self.active.clone())
            .with_status(status)
            .with_priors(self.priors.clone())
            .with_bounds(self.bounds.clone());
        Problem {
            records: self.records,
            ..p
        }
    }

    /// The formulation.
    pub fn formulation(&self) -> &'a dyn Formulation {
        self.form
    }

    /// The active unknowns (indices into the parametrisation's coordinates).
    pub fn active(&self) -> &[usize] {
        &self.active
    }

    /// Number of unknowns.
    pub fn dim(&self) -> usize {
        self.active.len()
    }

    /// The hard bounds, if any.
    pub fn bounds(&self) -> Option<&Bounds> {
        self.bounds.as_ref()
    }

    /// The priors.
    pub fn priors(&self) -> &[Prior] {
        &self.priors
    }

    /// The configuration statuses (all used when none were given).
    pub fn statuses(&self) -> Vec<PoseStatus> {
        self.status
            .clone()
            .unwrap_or_else(|| vec![PoseStatus::Used; self.form.configs()])
    }

    fn weight(&self, k: usize) -> f64 {
        self.status.as_ref().map_or(1.0, |s| s[k].weight())
    }

    /// Full coordinate vector from active unknowns.
    pub fn full(&self, x: &[f64]) -> Vec<f64> {
        let mut z = self
            .held
            .clone()
            .unwrap_or_else(|| vec![0.0; self.param.coords.len()]);
        for (j, &c) in self.active.iter().enumerate() {
            z[c] = x[j];
        }
        z
    }

    /// The prepared model at active unknowns `x`.
    pub fn model(&self, x: &[f64]) -> CalibModel {
        CalibModel::new(&self.param.params(&self.full(x)))
    }

    /// Cost and normal equations at active unknowns `x` (`Eval::Residuals`
    /// gives the cost and residual count only, with empty matrices).
    pub fn normal(&self, x: &[f64], mode: Eval) -> Result<NormalEquations, EvalError> {
        let model = self.model(x);
        let units = Units::of(self.form);
        let chunks = units.chunks();
        let partials = run_chunks(&chunks, |range| {
            let mut acc = Accumulator::new(self, mode).recording(units.configs_in(&range));
            for u in range {
                acc.unit(&model, &units, u)?;
            }
            acc.finish()
        })?;
        let n = if mode.jacobian() { self.dim() } else { 0 };
        let mut total = NormalEquations::zeros(n);
        let mut records = self.records.then(ResidualRecords::default);
        for (p, r) in partials {
            total.add(&p);
            if let (Some(all), Some(r)) = (&mut records, r) {
                all.append(r);
            }
        }
        total.records = records.map(std::sync::Arc::new);
        self.add_priors(x, &mut total, mode);
        Ok(total)
    }

    /// The prior residuals' row (in the active unknowns) of parameter `i`.
    fn prior_row(&self, p: &Prior) -> Vec<(usize, f64)> {
        let block = super::blocks::ParamBlock::of_param(p.param);
        let m = &self.maps[block.id()];
        m.cols
            .iter()
            .zip(&m.comps)
            .flat_map(|(&col, comps)| {
                comps
                    .iter()
                    .filter(|(off, _)| off + block.offset() == p.param)
                    .map(move |&(_, w)| (col, w / p.sigma))
            })
            .collect()
    }

    /// Prior residuals `(P_i - P_i,file) / sigma` at active unknowns `x`.
    pub fn prior_residuals(&self, x: &[f64]) -> Vec<f64> {
        self.priors
            .iter()
            .map(|p| self.prior_row(p).iter().map(|(c, w)| w * x[*c]).sum())
            .collect()
    }

    fn add_priors(&self, x: &[f64], total: &mut NormalEquations, mode: Eval) {
        for p in &self.priors {
            let row = self.prior_row(p);
            let r: f64 = row.iter().map(|(c, w)| w * x[*c]).sum();
            total.cost += r * r;
            total.residuals += 1;
            if mode.jacobian() {
                for &(a, wa) in &row {
                    total.jtr[a] += wa * r;
                    total.diag_before[a] += wa * wa;
                    total.diag_after_latent[a] += wa * wa;
                    for &(b, wb) in &row {
                        total.jtj[(a, b)] += wa * wb;
                    }
                }
            }
        }
    }

    /// Residuals of every configuration at active unknowns `x`, each
    /// computable or not; statuses are not applied, so rejected
    /// configurations show too.
    pub fn config_residuals(&self, x: &[f64]) -> Vec<Result<ConfigResiduals, EvalError>> {
        let model = self.model(x);
        let n = self.form.configs();
        let chunks = crate::parallel::chunks(n, CHUNK);
        let parts = run_chunks(&chunks, |range| {
            let mut work = ConfigWork::default();
            Ok(range
                .map(|k| {
                    self.form.eval(&model, k, &mut work, Eval::Residuals)?;
                    Ok(ConfigResiduals {
                        sum_squares: reduced_sum_squares(&work).map_err(|f| f.at(k))?,
                        raw: work.raw.clone(),
                    })
                })
                .collect::<Vec<_>>())
        })
        .expect("per-configuration errors are kept per configuration");
        parts.into_iter().flatten().collect()
    }

    /// Factor `B_k` (rows x unknowns) of configuration `k`'s information
    /// with its latent eliminated: `B_k^T B_k` is its contribution to
    /// `J^T J`. Used by pose planning (DETMAX).
    pub fn information_factor(
        &self,
        model: &CalibModel,
        k: usize,
    ) -> Result<DMatrix<f64>, EvalError> {
        let mut work = ConfigWork::default();
        self.form.eval(model, k, &mut work, Eval::WithJacobian)?;
        self.factor_of(&work, k)
    }

    /// [`Problem::information_factor`] by columns (nalgebra's order) into
    /// `out` (its rows times [`Problem::dim`] values), reusing `work`.
    ///
    /// # Panics
    /// When `out` does not hold the factor (a programming error).
    pub fn information_factor_into(
        &self,
        model: &CalibModel,
        k: usize,
        work: &mut ConfigWork,
        out: &mut [f64],
    ) -> Result<(), EvalError> {
        self.form.eval(model, k, work, Eval::WithJacobian)?;
        let f = self.factor_of(work, k)?;
        assert_eq!(out.len(), f.len(), "a whole factor");
        out.copy_from_slice(f.as_slice());
        Ok(())
    }

    /// The information factor of an evaluated configuration `k`.
    fn factor_of(&self, work: &ConfigWork, k: usize) -> Result<DMatrix<f64>, EvalError> {
        let (m, n, q) = (work.m(), self.dim(), work.latent);
        let mut j = DMatrix::zeros(m, n);
        let mut scratch = Vec::new();
        for g in &work.groups {
            for p in g.pieces.clone() {
                let cols = self.map_piece(work, g.rows, p, &mut scratch);
                for row in 0..g.rows {
                    for (a, &c) in cols.iter().enumerate() {
                        j[(g.start + row, c)] += scratch[row * cols.len() + a];
                    }
                }
            }
        }
        if q == 0 {
            return Ok(j);
        }
        latent_factor(work, j).map_err(|f| f.at(k))
    }

    /// The active columns of the parameter block with id `id`.
    pub(crate) fn block_cols(&self, id: usize) -> &[usize] {
        &self.maps[id].cols
    }

    /// The column map of the parameter block with id `id`.
    fn block_map(&self, id: usize) -> &BlockMap {
        &self.maps[id]
    }

    /// Map piece `p` (rows x block) of `work` to its active columns: the
    /// values go to `out` (rows x cols, row-major); returns the columns.
    fn map_piece<'m>(
        &'m self,
        work: &ConfigWork,
        rows: usize,
        p: usize,
        out: &mut Vec<f64>,
    ) -> &'m [usize] {
        let piece = work.pieces[p];
        let map = &self.maps[piece.block.id()];
        let len = piece.block.len();
        let src = &work.jac[piece.at..piece.at + rows * len];
        let w = map.cols.len();
        out.clear();
        out.resize(rows * w, 0.0);
        for row in 0..rows {
            map.map_row_scaled(
                &src[row * len..(row + 1) * len],
                1.0,
                &mut out[row * w..(row + 1) * w],
            );
        }
        &map.cols
    }
}

/// The information factor of a configuration with a latent: `B = W^T J`
/// with `W W^T = I - U (U^T U + Lambda)^-1 U^T` (the whitened residuals'
/// covariance with the latent eliminated).
fn latent_factor(work: &ConfigWork, mut j: DMatrix<f64>) -> Result<DMatrix<f64>, EvalFailure> {
    let (m, q) = (work.m(), work.latent);
    let u = DMatrix::from_row_slice(m, q, &work.jz);
    let qr = u.qr();
    let r = qr.r();
    qr.q_tr_mul(&mut j);
    let lambda = DMatrix::from_row_slice(q, q, &work.prior[..q * q]);
    if lambda.iter().all(|v| *v == 0.0) {
        // A free latent removes q directions entirely.
        return Ok(j.rows(q, m - q).into_owned());
    }
    // I - R (R^T R + Lambda)^-1 R^T = (I + R Lambda^-1 R^T)^-1 = T^-T T^-1.
    let li = lambda
        .try_inverse()
        .ok_or(EvalFailure::SingularCovariance)?;
    let t = (DMatrix::identity(q, q) + &r * li * r.transpose())
        .cholesky()
        .ok_or(EvalFailure::SingularCovariance)?
        .l();
    let ti = t.try_inverse().ok_or(EvalFailure::SingularCovariance)?;
    let top = ti * j.rows(0, q);
    j.rows_mut(0, q).copy_from(&top);
    Ok(j)
}

/// `r^T r - y^T y` with `y = L^-1 U^T r`, `L L^T = U^T U + Lambda`: the
/// whitened sum of squares with the latent eliminated.
fn reduced_sum_squares(work: &ConfigWork) -> Result<f64, EvalFailure> {
    let lat = (work.latent > 0).then(|| Latent::of(work)).transpose()?;
    Ok(reduced_with(work, lat.as_ref()))
}

/// [`reduced_sum_squares`] with the latent's elimination `lat` already
/// computed (none without a latent).
fn reduced_with(work: &ConfigWork, lat: Option<&Latent>) -> f64 {
    let ss = work.sum_squares();
    lat.map_or(ss, |l| ss - l.reduction())
}

/// The latent's normal block `P = U^T U + Lambda`, its Cholesky factor and
/// `y = L^-1 U^T r` (the latent is always 6 coordinates: the pose, or the
/// device's noise).
struct Latent {
    l: super::chol6::Chol6,
    y: nalgebra::Vector6<f64>,
}

impl Latent {
    fn of(work: &ConfigWork) -> Result<Latent, EvalFailure> {
        use nalgebra::{Matrix6, Vector6};
        debug_assert_eq!(work.latent, MAX_LATENT);
        let mut p = Matrix6::from_row_slice(&work.prior);
        let mut gz = Vector6::zeros();
        for (row, &r) in work.r.iter().enumerate() {
            let u = Vector6::from_column_slice(&work.jz[row * 6..(row + 1) * 6]);
            p.ger(1.0, &u, &u, 1.0);
            gz.axpy(r, &u, 1.0);
        }
        let scale = p.diagonal().max();
        let l = super::chol6::Chol6::new(&p).ok_or(EvalFailure::SingularPoseFit)?;
        if !(l.min_diagonal() > 1e-7 * scale.sqrt()) {
            return Err(EvalFailure::SingularPoseFit);
        }
        let y = l.solve_lower(&gz);
        Ok(Latent { l, y })
    }

    /// `L^-1 u` for a latent-space vector.
    fn solve(&self, u: &[f64]) -> nalgebra::Vector6<f64> {
        self.l.solve_lower(&nalgebra::Vector6::from_column_slice(u))
    }

    /// `y^T y`.
    fn reduction(&self) -> f64 {
        self.y.norm_squared()
    }
}

/// The units of elimination: single configurations, or the experiments
/// whose configurations share lock values.
enum Units<'e> {
    Configs(usize),
    Experiments(&'e Experiments),
}

impl<'e> Units<'e> {
    fn of(form: &'e dyn Formulation) -> Units<'e> {
        match form.experiments() {
            Some(e) if e.slots > 0 => Units::Experiments(e),
            _ => Units::Configs(form.configs()),
        }
    }

    /// Chunks of units of about [`CHUNK`] configurations each.
    fn chunks(&self) -> Vec<std::ops::Range<usize>> {
        match self {
            Units::Configs(n) => crate::parallel::chunks(*n, CHUNK),
            Units::Experiments(e) => {
                let mut out = Vec::new();
                let (mut start, mut size) = (0, 0);
                for (u, g) in e.groups.iter().enumerate() {
                    size += g.len();
                    if size >= CHUNK {
                        out.push(start..u + 1);
                        start = u + 1;
                        size = 0;
                    }
                }
                if start < e.groups.len() {
                    out.push(start..e.groups.len());
                }
                out
            }
        }
    }

    fn configs(&self, u: usize) -> &[usize] {
        match self {
            Units::Configs(_) => unreachable!("single configurations have no list"),
            Units::Experiments(e) => &e.groups[u],
        }
    }

    /// The number of configurations of the units `range`.
    fn configs_in(&self, range: &std::ops::Range<usize>) -> usize {
        match self {
            Units::Configs(_) => range.len(),
            Units::Experiments(e) => e.groups[range.clone()].iter().map(Vec::len).sum(),
        }
    }
}

/// Threads to use (`HEXCAL_THREADS`, else the available cores, at most 8).
pub use crate::parallel::threads;

/// [`crate::parallel::run_chunks`] for evaluations.
fn run_chunks<T: Send>(
    chunks: &[std::ops::Range<usize>],
    work: impl Fn(std::ops::Range<usize>) -> Result<T, EvalError> + Sync,
) -> Result<Vec<T>, EvalError> {
    crate::parallel::run_chunks(chunks, work)
}

mod accumulate;
mod gram;
mod latent_products;
mod records;
mod syrk;

use accumulate::Accumulator;
pub use records::ResidualRecords;
