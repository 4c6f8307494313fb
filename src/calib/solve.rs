//! Stage 2, solve: Levenberg-Marquardt over the identifiable unknowns,
//! wrapped by an [`OutlierPolicy`]: none, rejection of the worst
//! configuration one at a time while its normalised residual exceeds `k`
//! robust scales, or a robust loss by iteratively reweighted least squares
//! with its scale in robust scales. The robust scale is the median
//! normalised residual over the configurations in use, divided by the
//! median a clean configuration has (Wilson-Hilferty): about 1 on clean
//! data, and blind to a minority of gross outliers that inflate every
//! residual of a least-squares fit.

use super::error::CalibError;
use super::identifiability::Identifiability;
use super::lm::{self, LmOptions, LmReport, Observer};
use super::normal::{NormalEquations, PoseStatus, Problem};
use super::options::OutlierPolicy;
use super::robust::{median, Loss};
use super::setup::Setup;
use nalgebra::DVector;

/// What the solve stage gives.
pub struct Solved {
    /// The robust scale of the normalised residuals at the solution (in
    /// their units), with an outlier policy.
    pub robust_scale: Option<f64>,
    /// The rejections stopped at `--max-reject`: how many were allowed.
    pub reject_limit: Option<usize>,
    /// The last solver report.
    pub report: LmReport,
    /// Every configuration's status in the final fit.
    pub status: Vec<PoseStatus>,
    /// Every configuration's normalised residual at the solution.
    pub normalised: Vec<f64>,
    /// Every configuration's unweighted residuals at the solution.
    pub residuals: Vec<Vec<f64>>,
}

/// How normalised residuals are computed.
#[derive(Clone, Copy, Debug)]
pub struct Normalisation {
    /// Degrees of freedom of one configuration's residuals.
    pub dof_per_config: usize,
    /// Residual rows of a configuration with every reading (one without
    /// some target points has fewer, and as many fewer degrees of freedom).
    pub rows_per_config: usize,
    /// Whether the residuals are whitened by a noise model (then in sigma;
    /// otherwise divided by the median configuration's).
    pub weighted: bool,
}

/// Normalised residual of every configuration at the solution of `report`,
/// and its residuals in mm: from the records of its last accepted pass
/// when it has them, else evaluated.
fn normalised(
    problem: &Problem,
    report: &LmReport,
    norm: Normalisation,
) -> (Vec<f64>, Vec<Vec<f64>>) {
    let configs = problem.formulation().configs();
    let recorded = report
        .normal
        .as_ref()
        .and_then(|n| n.records.as_ref())
        .and_then(|r| r.config_residuals(configs));
    let res = recorded.unwrap_or_else(|| problem.config_residuals(report.x.as_slice()));
    let eliminated = norm.rows_per_config.saturating_sub(norm.dof_per_config);
    let dof = |rows: usize| rows.saturating_sub(eliminated).max(1) as f64;
    let rms: Vec<f64> = res
        .iter()
        .map(|r| {
            r.as_ref()
                .map_or(f64::INFINITY, |r| (r.sum_squares / dof(r.raw.len())).sqrt())
        })
        .collect();
    let raw = res
        .into_iter()
        .map(|r| r.map(|r| r.raw).unwrap_or_default())
        .collect();
    let scale = if norm.weighted {
        1.0
    } else {
        let status = problem.statuses();
        median(
            (0..rms.len())
                .filter(|&k| status[k].weight() > 0.0 && rms[k].is_finite())
                .map(|k| rms[k])
                .collect(),
        )
        .max(1e-300)
    };
    (rms.iter().map(|r| r / scale).collect(), raw)
}

/// The median of `sqrt(chi^2_dof / dof)`, the normalised residual's
/// median on clean data (Wilson-Hilferty).
fn clean_median(dof: usize) -> f64 {
    let k = dof.max(1) as f64;
    (1.0 - 2.0 / (9.0 * k)).powf(1.5)
}

/// The robust scale of normalised residuals `z` over the configurations
/// `used`.
pub fn robust_scale(z: &[f64], used: impl Fn(usize) -> bool, norm: Normalisation) -> f64 {
    let v: Vec<f64> = (0..z.len())
        .filter(|&k| used(k) && z[k].is_finite())
        .map(|k| z[k])
        .collect();
    let c = if norm.weighted {
        clean_median(norm.dof_per_config)
    } else {
        1.0
    };
    (median(v) / c).max(1e-300)
}

/// How outliers are bounded: the fewest configurations kept, and the most
/// that may be rejected.
#[derive(Clone, Copy, Debug)]
pub struct RejectLimits {
    /// Fewest configurations kept (the method's minimum).
    pub min_configs: usize,
    /// Largest fraction of the configurations rejected (`--max-reject`).
    pub max_fraction: f64,
}

/// Solve from `x0` (zero: the file values), using the start's normal
/// equations, then apply the outlier policy within `limits`.
#[allow(clippy::too_many_arguments)]
pub fn solve(
    problem: Problem,
    x0: Vec<f64>,
    start: NormalEquations,
    policy: OutlierPolicy,
    lm_opts: &LmOptions,
    norm: Normalisation,
    limits: RejectLimits,
    observer: &mut dyn Observer,
) -> Solved {
    let problem = problem.with_residual_records();
    let start_x = DVector::from_vec(x0);
    let report = lm::minimize_from(&problem, start_x.clone(), Some(start), lm_opts, observer);
    let (problem, report, reject_limit) = match policy {
        OutlierPolicy::None => (problem, report, None),
        OutlierPolicy::Reject(k) => reject(problem, report, &start_x, k, lm_opts, norm, limits),
        OutlierPolicy::Robust(loss) => {
            let (p, r) = robust(problem, report, &start_x, loss, lm_opts, norm);
            (p, r, None)
        }
    };
    let (normalised, residuals) = normalised(&problem, &report, norm);
    let robust_scale = (policy != OutlierPolicy::None).then(|| {
        let status = problem.statuses();
        robust_scale(&normalised, |k| status[k].weight() > 0.0, norm)
    });
    Solved {
        robust_scale,
        reject_limit,
        report,
        status: problem.statuses(),
        normalised,
        residuals,
    }
}

/// Rejection: first the configurations beyond `k` robust scales at a
/// Cauchy fit of scale `k` (which a least-squares fit dragged by several
/// outliers cannot tell apart), then, one at a time, the worst while it
/// exceeds `k` robust scales (recomputed over the configurations still in
/// use), refitting each time from `x0`. Never below the method's minimum,
/// and never more than `max_fraction` of the configurations: beyond it,
/// `Some` of that limit, the worst rejected up to it.
fn reject<'a>(
    problem: Problem<'a>,
    report: LmReport,
    x0: &DVector<f64>,
    k: f64,
    lm_opts: &LmOptions,
    norm: Normalisation,
    limits: RejectLimits,
) -> (Problem<'a>, LmReport, Option<usize>) {
    let n = problem.statuses().len();
    let allowed = ((limits.max_fraction * n as f64).floor() as usize)
        .min(n.saturating_sub(limits.min_configs));
    let (robust_fit, robust_report) = robust(
        problem.reweighted(problem.statuses()),
        report,
        x0,
        Loss::Cauchy(k),
        lm_opts,
        norm,
    );
    let (z, _) = normalised(&robust_fit, &robust_report, norm);
    let scale = robust_scale(&z, |_| true, norm);
    let mut beyond: Vec<usize> = (0..n).filter(|&c| z[c] > k * scale).collect();
    beyond.sort_by(|&a, &b| z[b].total_cmp(&z[a]));
    let limited = beyond.len() > allowed;
    let mut status = vec![PoseStatus::Used; n];
    for &c in beyond.iter().take(allowed) {
        status[c] = PoseStatus::Rejected;
    }
    let mut problem = problem.reweighted(status);
    let mut report = lm::minimize(&problem, x0.clone(), lm_opts);
    if limited {
        return (problem, report, Some(allowed));
    }
    loop {
        let (z, _) = normalised(&problem, &report, norm);
        let mut status = problem.statuses();
        let used = status.iter().filter(|s| s.weight() > 0.0).count();
        let scale = robust_scale(&z, |c| status[c].weight() > 0.0, norm);
        let worst = (0..z.len())
            .filter(|&c| status[c].weight() > 0.0)
            .max_by(|&a, &b| z[a].total_cmp(&z[b]));
        match worst {
            Some(w) if z[w] > k * scale && used > limits.min_configs => {
                if n - used == allowed {
                    return (problem, report, Some(allowed));
                }
                status[w] = PoseStatus::Rejected;
                problem = problem.reweighted(status);
                report = lm::minimize(&problem, x0.clone(), lm_opts);
            }
            _ => return (problem, report, None),
        }
    }
}

/// Iteratively reweighted least squares with a robust loss whose scale is
/// in robust scales (recomputed at every reweighting). The first
/// reweighted fit starts from `x0`, the others from the previous one.
fn robust<'a>(
    mut problem: Problem<'a>,
    mut report: LmReport,
    x0: &DVector<f64>,
    loss: Loss,
    lm_opts: &LmOptions,
    norm: Normalisation,
) -> (Problem<'a>, LmReport) {
    for round in 0..50 {
        let (z, _) = normalised(&problem, &report, norm);
        let scale = robust_scale(&z, |_| true, norm);
        let old = problem.statuses();
        let status: Vec<PoseStatus> = z
            .iter()
            .map(|&zk| PoseStatus::from_weight(loss.weight(zk / scale)))
            .collect();
        let change = old
            .iter()
            .zip(&status)
            .map(|(a, b)| (a.weight() - b.weight()).abs())
            .fold(0.0f64, f64::max);
        problem = problem.reweighted(status);
        let from = if round == 0 {
            x0.clone()
        } else {
            report.x.clone()
        };
        report = lm::minimize(&problem, from, lm_opts);
        if change < 1e-6 {
            break;
        }
    }
    (problem, report)
}

/// Parameters the readings are even in (`beta_i` with a free first
/// U-joint axis) have a poor local model far from the solution: fit the
/// others first, with those held at their start (off zero), then free them
/// from there. The start point and normal equations of the full solve.
pub fn even_warm_start(
    setup: &Setup,
    ident: &Identifiability,
    lm_opts: &LmOptions,
) -> Result<Option<(Vec<f64>, super::normal::NormalEquations)>, CalibError> {
    let is_even = |c: usize| match setup.param.coords[c].components.as_slice() {
        [(i, _)] => setup.even.contains(i),
        _ => false,
    };
    if !ident.active.iter().any(|&c| is_even(c)) {
        return Ok(None);
    }
    let others: Vec<usize> = ident
        .active
        .iter()
        .copied()
        .filter(|&c| !is_even(c))
        .collect();
    // The held coordinates sit at their start.
    let pre = setup
        .problem(others.clone())?
        .with_held(setup.start.clone());
    let x0: Vec<f64> = others.iter().map(|&c| setup.start[c]).collect();
    let report = lm::minimize(&pre, DVector::from_vec(x0), lm_opts);
    let mut z = setup.start.clone();
    for (a, &c) in others.iter().enumerate() {
        z[c] = report.x[a];
    }
    let full = setup.problem(ident.active.clone())?;
    let x: Vec<f64> = ident.active.iter().map(|&c| z[c]).collect();
    let normal = full
        .normal(&x, super::blocks::Eval::WithJacobian)
        .map_err(CalibError::StartNotComputable)?;
    Ok(Some((x, normal)))
}
