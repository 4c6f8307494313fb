//! One calibration as a pipeline of named stages, and nothing else: set-up
//! (data checks, unknowns, formulation), [`identifiability`](super::identifiability)
//! (start rank, held unknowns), [`solve`](super::solve) (Levenberg-Marquardt
//! with an outlier policy), [`uncertainty`](super::uncertainty),
//! [`restarts`](super::restarts), [`assemble`](super::assemble) and the
//! [`gates`](super::gates). The request, the errors and the result are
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
    let setup = Setup::new(robot, data, opts)?;
    let own = super::structural::assess(robot, opts).unwrap_or_default();
    let ident = identifiability::assess(&setup, &own)?;
    degrees_of_freedom(&setup, &ident, data)?;
    let problem = setup.problem(ident.active.clone())?;
    let norm = Normalisation {
        dof_per_config: setup
            .form
            .rows()
            .len()
            .saturating_sub(setup.eliminated_per_config()),
        weighted: opts.weights.is_some(),
    };
    let min_configs = opts
        .min_poses
        .unwrap_or(opts.method.builtin.map_or(1, Method::min_poses));
    let (x0, start) = match solve::even_warm_start(&setup, &ident, &opts.lm)? {
        Some(warm) => warm,
        None => (ident.start_point(&setup), ident.start()),
    };
    let solved = solve::solve(
        problem,
        x0,
        start,
        opts.outliers,
        &opts.lm,
        norm,
        solve::RejectLimits {
            min_configs,
            max_fraction: opts.max_reject,
        },
        observer,
    );
    let unc = uncertainty::assess(&setup, &ident, &solved)?;
    let restarts = super::restarts::restarts(&setup, &ident, &solved, &unc, opts)?;
    let stages = Stages {
        ident,
        solved,
        unc,
        restarts,
    };
    let mut cal = assemble(robot, data, opts, &setup, stages);
    let own_names: Vec<String> = own.iter().map(|h| h.name.clone()).collect();
    let found = super::gates::check(robot, data, &cal, opts, &own_names);
    cal.warnings = found.warnings;
    cal.notes = found.notes;
    cal.notes.extend(super::structural::notes(&cal, &own));
    super::assemble::record_verdict(&mut cal);
    Ok(cal)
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
