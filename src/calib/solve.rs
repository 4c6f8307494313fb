//! Stage 2, solve: Levenberg-Marquardt over the identifiable unknowns,
//! wrapped by an [`OutlierPolicy`]: none, rejection of the worst
//! configuration one at a time while its normalised residual exceeds `k`
//! sigma, or a robust loss by iteratively reweighted least squares.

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
    let dof = norm.dof_per_config.max(1) as f64;
    let rms: Vec<f64> = res
        .iter()
        .map(|r| {
            r.as_ref()
                .map_or(f64::INFINITY, |r| (r.sum_squares / dof).sqrt())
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

/// Solve from `x0` (zero: the file values), using the start's normal
/// equations, then apply the outlier policy. `min_configs` bounds the
/// rejections.
#[allow(clippy::too_many_arguments)]
pub fn solve(
    problem: Problem,
    x0: Vec<f64>,
    start: NormalEquations,
    policy: OutlierPolicy,
    lm_opts: &LmOptions,
    norm: Normalisation,
    min_configs: usize,
    observer: &mut dyn Observer,
) -> Solved {
    let problem = problem.with_residual_records();
    let report = lm::minimize_from(
        &problem,
        DVector::from_vec(x0),
        Some(start),
        lm_opts,
        observer,
    );
    let (problem, report) = match policy {
        OutlierPolicy::None => (problem, report),
        OutlierPolicy::Reject(k) => reject(problem, report, k, lm_opts, norm, min_configs),
        OutlierPolicy::Robust(loss) => robust(problem, report, loss, lm_opts, norm),
    };
    let (normalised, residuals) = normalised(&problem, &report, norm);
    Solved {
        report,
        status: problem.statuses(),
        normalised,
        residuals,
    }
}

/// Rejection one configuration at a time, refitting each time.
fn reject<'a>(
    mut problem: Problem<'a>,
    mut report: LmReport,
    k_sigma: f64,
    lm_opts: &LmOptions,
    norm: Normalisation,
    min_configs: usize,
) -> (Problem<'a>, LmReport) {
    loop {
        let (z, _) = normalised(&problem, &report, norm);
        let mut status = problem.statuses();
        let used = status.iter().filter(|s| s.weight() > 0.0).count();
        let worst = (0..z.len())
            .filter(|&k| status[k].weight() > 0.0)
            .max_by(|&a, &b| z[a].total_cmp(&z[b]));
        match worst {
            Some(k) if z[k] > k_sigma && used > min_configs => {
                status[k] = PoseStatus::Rejected;
                problem = problem.reweighted(status);
                report = lm::minimize(&problem, report.x.clone(), lm_opts);
            }
            _ => return (problem, report),
        }
    }
}

/// Iteratively reweighted least squares with a robust loss.
fn robust<'a>(
    mut problem: Problem<'a>,
    mut report: LmReport,
    loss: Loss,
    lm_opts: &LmOptions,
    norm: Normalisation,
) -> (Problem<'a>, LmReport) {
    for _ in 0..50 {
        let (z, _) = normalised(&problem, &report, norm);
        let old = problem.statuses();
        let status: Vec<PoseStatus> = z
            .iter()
            .map(|&zk| PoseStatus::from_weight(loss.weight(zk)))
            .collect();
        let change = old
            .iter()
            .zip(&status)
            .map(|(a, b)| (a.weight() - b.weight()).abs())
            .fold(0.0f64, f64::max);
        problem = problem.reweighted(status);
        report = lm::minimize(&problem, report.x.clone(), lm_opts);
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
