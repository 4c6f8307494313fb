//! One calibration as a pipeline of named stages, and nothing else:
//! [`registration`](super::registration) (the device frame from the data),
//! set-up (data checks, unknowns, formulation),
//! [`structural`](super::structural) (what the method never identifies),
//! [`identifiability`](super::identifiability) (start rank, held unknowns),
//! [`solve`](super::solve) (Levenberg-Marquardt with an outlier policy),
//! [`uncertainty`](super::uncertainty), [`restarts`](super::restarts),
//! [`assemble`](super::assemble) and the [`gates`](super::gates). The request, the errors and the result are
//! types of their own modules below the stages.

use super::analysis::Observability;
use super::assemble::{assemble, Stages};
use super::error::CalibError;
use super::identifiability::{self, Identifiability};
use super::lm::{Observer, Silent};
use super::options::CalibrationOptions;
use super::result::Calibration;
use super::setup::Setup;
use super::solve::{self, Normalisation};
use super::uncertainty;
use crate::io::table::Dataset;
use crate::method::Method;
use crate::robot::Robot;

/// Observability of the method's unknowns at the robot file's parameters
/// over the data's configurations (no solving).
pub fn observe(
    robot: &Robot,
    data: &Dataset,
    opts: &CalibrationOptions,
) -> Result<(Observability, Vec<String>), CalibError> {
    let setup = Setup::new(robot, data, opts)?;
    let ident = identifiability::assess(&setup, &[])?;
    let obs = identifiability::observability(&setup, &ident);
    Ok((obs, setup.labels()))
}

/// Identify the parameters of `robot` (the nominal or current robot file)
/// from `data`.
pub fn calibrate(
    robot: &Robot,
    data: &Dataset,
    opts: &CalibrationOptions,
) -> Result<Calibration, CalibError> {
    calibrate_observed(robot, data, opts, &mut Silent)
}

/// [`calibrate`] with an observer of the solver's iterations.
pub fn calibrate_observed(
    robot: &Robot,
    data: &Dataset,
    opts: &CalibrationOptions,
    observer: &mut dyn Observer,
) -> Result<Calibration, CalibError> {
    let (registered, registration) = super::registration::register(robot, data, opts);
    let setup = Setup::new(&registered, data, opts)?;
    let own = super::structural::assess(&registered, opts).unwrap_or_default();
    let ident = identifiability::assess(&setup, &own)?;
    degrees_of_freedom(&setup, &ident, data)?;
    let problem = setup.problem(ident.active.clone())?;
    let rows_per_config = setup.form.rows().len();
    let norm = Normalisation {
        dof_per_config: rows_per_config.saturating_sub(setup.eliminated_per_config()),
        rows_per_config,
        weighted: opts.weights.is_some(),
    };
    let (x0, start) = match solve::even_warm_start(&setup, &ident, &opts.lm)? {
        Some(warm) => warm,
        None => (ident.start_point(&setup), ident.start()),
    };
    let solved = if opts.method.device == crate::method::DeviceKind::None {
        solve_from(problem, x0, start, opts, norm, observer)
    } else {
        device_solve(&setup, &ident, problem, (x0, start), opts, norm, observer)?
    };
    let unc = uncertainty::assess(&setup, &ident, &solved)?;
    let restarts = super::restarts::restarts(&setup, &ident, &solved, &unc, opts)?;
    let stages = Stages {
        ident,
        solved,
        unc,
        restarts,
    };
    let mut cal = assemble(&registered, data, opts, &setup, stages);
    let found = super::gates::check(robot, &registered, data, &cal, opts, &own);
    cal.warnings = found.warnings;
    cal.notes = found.notes;
    use super::registration::Registration;
    if let Registration::Registered(n) | Registration::Failed(n) = registration {
        cal.notes.insert(0, n);
    }
    super::assemble::record_verdict(&mut cal);
    Ok(cal)
}

/// Trials of a device calibration's first solve before it continues in
/// the device's gauge ([`gauge_again`]): on the clean catalogue a solve
/// that converges in the documented gauge does so within 9 accepted steps.
const GAUGE_SWITCH_TRIES: usize = 30;

/// The solve of a calibration with a device: in the documented gauge for
/// at most [`GAUGE_SWITCH_TRIES`] trials; where that has not converged,
/// in the device's gauge and polished in the documented one
/// ([`gauge_again`]), or resumed with the whole budget where that does not
/// apply.
fn device_solve(
    setup: &Setup,
    ident: &Identifiability,
    problem: super::normal::Problem,
    (x0, start): (Vec<f64>, super::normal::NormalEquations),
    opts: &CalibrationOptions,
    norm: Normalisation,
    observer: &mut dyn Observer,
) -> Result<solve::Solved, CalibError> {
    let mut first = opts.clone();
    first.lm.max_iterations = opts.lm.max_iterations.min(GAUGE_SWITCH_TRIES);
    let solved = solve_from(problem, x0, start, &first, norm, observer);
    if solved.report.termination.converged() {
        return Ok(solved);
    }
    let solved = gauge_again(setup, ident, solved, opts, norm, observer)?;
    if solved.report.termination.converged() || opts.lm.max_iterations <= GAUGE_SWITCH_TRIES {
        return Ok(solved);
    }
    let x = solved.report.x.as_slice().to_vec();
    let Some(mut resumed) = solve_at(setup, ident, x, opts, norm, observer)? else {
        return Ok(solved);
    };
    resumed.report.iterations += solved.report.iterations;
    Ok(resumed)
}

/// The solve stage from the active unknowns `x` (`None` where the model
/// cannot be evaluated there).
fn solve_at(
    setup: &Setup,
    ident: &Identifiability,
    x: Vec<f64>,
    opts: &CalibrationOptions,
    norm: Normalisation,
    observer: &mut dyn Observer,
) -> Result<Option<solve::Solved>, CalibError> {
    let problem = setup.problem(ident.active.clone())?;
    let Ok(start) = problem.normal(&x, super::blocks::Eval::WithJacobian) else {
        return Ok(None);
    };
    Ok(Some(solve_from(problem, x, start, opts, norm, observer)))
}

/// A solve with a device that stopped unconverged, solved again with the
/// device frame held instead of the gauge points
/// ([`regauge`](super::regauge)), then polished in the documented gauge;
/// the better of the two.
fn gauge_again(
    setup: &Setup,
    ident: &Identifiability,
    solved: solve::Solved,
    opts: &CalibrationOptions,
    norm: Normalisation,
    observer: &mut dyn Observer,
) -> Result<solve::Solved, CalibError> {
    let Some((x0, steps)) = super::regauge::solve_in_device_gauge(
        setup,
        ident,
        solved.report.x.as_slice(),
        &solved.status,
        opts.method.device,
        &opts.lm,
    ) else {
        return Ok(solved);
    };
    let Some(mut again) = solve_at(setup, ident, x0, opts, norm, observer)? else {
        return Ok(solved);
    };
    again.report.iterations += solved.report.iterations + steps;
    Ok(if again.report.cost < solved.report.cost {
        again
    } else {
        solved
    })
}

/// The solve stage from `x0` with the start's normal equations `start`,
/// with the outlier policy, solver settings and rejection limits of `opts`.
fn solve_from(
    problem: super::normal::Problem,
    x0: Vec<f64>,
    start: super::normal::NormalEquations,
    opts: &CalibrationOptions,
    norm: Normalisation,
    observer: &mut dyn Observer,
) -> solve::Solved {
    let limits = solve::RejectLimits {
        min_configs: opts
            .min_poses
            .unwrap_or(opts.method.builtin.map_or(1, Method::min_poses)),
        max_fraction: opts.max_reject,
    };
    solve::solve(
        problem,
        x0,
        start,
        opts.outliers,
        &opts.lm,
        norm,
        limits,
        observer,
    )
}

/// Refuse a problem with no residual degree of freedom: `s^2` and every
/// standard deviation would be undefined. Says how many configurations
/// more would give one.
fn degrees_of_freedom(
    setup: &Setup,
    ident: &Identifiability,
    data: &Dataset,
) -> Result<(), CalibError> {
    let configs = setup.form.configs();
    let locks = setup
        .form
        .experiments()
        .map_or(0, |e| e.slots * e.groups.len());
    let eliminated = setup.eliminated_per_config() * configs + locks;
    let unknowns = ident.active.len() + eliminated;
    let m = ident.normal.residuals;
    if m > unknowns {
        return Ok(());
    }
    let per = setup
        .form
        .rows()
        .len()
        .saturating_sub(setup.eliminated_per_config())
        .max(1);
    Err(CalibError::NoDegreesOfFreedom {
        path: data.path.clone(),
        residuals: m,
        unknowns,
        more: (unknowns + 1 - m).div_ceil(per),
    })
}
