//! One calibration as a pipeline of named stages: set-up (data checks,
//! unknowns, formulation), [`identifiability`](super::identifiability)
//! (start rank, held unknowns), [`solve`](super::solve) (Levenberg-Marquardt
//! with an outlier policy), [`uncertainty`](super::uncertainty), restarts,
//! and the result ([`Calibration`], rendered through
//! [`super::summary::CalibrationSummary`]).

use super::analysis::{Dependency, Observability};
use super::forms::{EvalError, RowInfo};
use super::gauge::ParamRole;
use super::identifiability::{self, Identifiability};
use super::lm::{self, LmOptions, LmReport, Observer, Silent, Termination};
use super::normal::PoseStatus;
use super::setup::{moves, BoundError, Setup};
use super::solve::{self, Normalisation, OutlierPolicy, Solved};
use super::uncertainty::{self, PriorReport, Uncertainty};
use crate::io::table::{Dataset, MissingColumns};
use crate::method::{Method, MethodSpec};
use crate::params::amplitudes::amplitudes;
use crate::params::{
    param_info, param_name, param_unit, Geometry, GeometryError, ParamKind, ParamSet, PatternError,
    Tolerance,
};
use crate::robot::Robot;
use crate::sensors::NoiseModel;
use nalgebra::DVector;
use rand::Rng;

/// Which equations a table is solved with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Route {
    /// The paper's closed-form equations for its tables, the general
    /// formulation otherwise.
    Auto,
    /// The general formulation for every table.
    General,
}

/// Settings of one calibration.
#[derive(Clone, Debug)]
pub struct CalibrationOptions {
    /// The method's measured / constrained / free table.
    pub method: MethodSpec,
    /// Closed-form route or general formulation.
    pub route: Route,
    /// Identify `beta_i`, `d_i` where the table allows.
    pub ujoint_defects: bool,
    /// Parameters held at their file values.
    pub fix: ParamSet,
    /// Parameters identified in addition to the defaults.
    pub free: ParamSet,
    /// Sensor-noise model used to weight the residuals (`None`: unweighted,
    /// residuals in mm).
    pub weights: Option<NoiseModel>,
    /// Solver settings.
    pub lm: LmOptions,
    /// Extra solves from randomly perturbed starts.
    pub restarts: usize,
    /// Seed of the restarts.
    pub seed: u64,
    /// Fewest configurations accepted (default: the method's minimum for
    /// its full parameter set, docs/model.md).
    pub min_poses: Option<usize>,
    /// Treatment of outlying configurations.
    pub outliers: OutlierPolicy,
    /// Gaussian priors: parameters and their design tolerance.
    pub priors: Vec<(ParamSet, Tolerance)>,
    /// Hard bounds: parameters and `[min, max]` (file units).
    pub bounds: Vec<(ParamSet, [f64; 2])>,
    /// Thresholds of the sanity gates.
    pub gates: super::gates::GateOptions,
}

impl CalibrationOptions {
    /// Defaults for a built-in method: U-joint defects identified, weights
    /// from the paper's sensor accuracies, no restarts.
    pub fn new(method: Method) -> CalibrationOptions {
        CalibrationOptions::for_spec(method.spec())
    }

    /// Defaults for any table.
    pub fn for_spec(method: MethodSpec) -> CalibrationOptions {
        CalibrationOptions {
            method,
            route: Route::Auto,
            ujoint_defects: true,
            fix: ParamSet::new(),
            free: ParamSet::new(),
            weights: Some(NoiseModel::paper()),
            lm: LmOptions {
                zero_cost_per_residual: lm::ZERO_COST_PER_RESIDUAL,
                ..LmOptions::default()
            },
            restarts: 0,
            seed: 1,
            min_poses: None,
            outliers: OutlierPolicy::None,
            priors: Vec::new(),
            bounds: Vec::new(),
            gates: super::gates::GateOptions::default(),
        }
    }
}

/// Why a calibration could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CalibError {
    /// Fewer poses than the method needs.
    #[error("{path}: method {method} needs at least {need} poses, the file has {have}")]
    TooFewPoses {
        /// Data file.
        path: String,
        /// Method name.
        method: String,
        /// Poses in the file.
        have: usize,
        /// Minimum.
        need: usize,
    },
    /// As many unknowns as residuals: no degree of freedom is left.
    #[error("{path}: {residuals} residuals for {unknowns} unknowns leave no degree of freedom to estimate the noise; add at least {more} more pose{}", if *more == 1 { "" } else { "s" })]
    NoDegreesOfFreedom {
        /// Data file.
        path: String,
        /// Residual count.
        residuals: usize,
        /// Unknowns (parameters and eliminated ones).
        unknowns: usize,
        /// Configurations to add.
        more: usize,
    },
    /// Missing measurement columns.
    #[error(transparent)]
    Columns(#[from] MissingColumns),
    /// Target-point columns the robot file does not define.
    #[error("{path}:{line}:{column}: the file has target-point columns for {found} points, but the robot file defines {defined} ([target] points)")]
    TooManyPoints {
        /// Data file.
        path: String,
        /// Header line.
        line: usize,
        /// Field of the first extra column.
        column: usize,
        /// Points in the data.
        found: usize,
        /// Points in the robot file.
        defined: usize,
    },
    /// A `--fix` / `--free` pattern names nothing.
    #[error("{option}: {source}")]
    Pattern {
        /// Which option.
        option: &'static str,
        /// The error.
        #[source]
        source: PatternError,
    },
    /// The robot's geometry cannot be calibrated.
    #[error("the robot geometry is degenerate: {0}")]
    Degenerate(#[from] GeometryError),
    /// A prior or bound is not usable.
    #[error(transparent)]
    Bound(#[from] BoundError),
    /// The data or the robot do not fit the method (experiments, points),
    /// or the method identifies nothing.
    #[error(transparent)]
    Data(#[from] super::forms::general::DataError),
    /// No parameter is left to identify.
    #[error("no parameter is left to identify (check --fix)")]
    NothingToIdentify,
    /// The equations cannot be evaluated at the start parameters.
    #[error("the model cannot be evaluated at the robot file's parameters: {0}")]
    StartNotComputable(#[source] EvalError),
    /// The solver never started.
    #[error("the solver could not start: {0:?}")]
    SolveNotStarted(Termination),
}

/// How a named parameter took part in the calibration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ParamStatus {
    /// Identified by the data.
    Identified,
    /// Held by the gauge (frame convention).
    GaugeFixed,
    /// Held at its file value (not an unknown of this calibration).
    Held,
    /// Held because the data cannot separate it from others.
    Dependent,
}

/// A remark on an identified parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ParamFlag {
    /// Its standard deviation exceeds its change from the file value: the
    /// data do not determine it beyond its tolerance.
    StdExceedsChange,
    /// It enters the readings as an even function: the data give its size,
    /// not its sign (`beta_i` with a free first U-joint axis).
    SignUndetermined,
}

/// One named parameter in the result.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ParameterResult {
    /// Stable name.
    pub name: String,
    /// What it describes.
    pub kind: ParamKind,
    /// Unit in files and reports.
    pub unit: &'static str,
    /// Value in the robot file given (file units).
    pub nominal: f64,
    /// Calibrated value (file units).
    pub value: f64,
    /// Standard deviation `s * sqrt(diag((J^T J)^-1))` (file units), 0 when held.
    pub std: f64,
    /// Standard deviation from the noise model alone (weighted runs).
    pub std_model: Option<f64>,
    /// How the parameter took part.
    pub role: ParamRole,
    /// Its status.
    pub status: ParamStatus,
    /// A remark, if any.
    pub flag: Option<ParamFlag>,
}

impl ParameterResult {
    /// Whether the fit moved this parameter.
    pub fn identified(&self) -> bool {
        self.status == ParamStatus::Identified
    }

    /// Whether it was held as dependent on others.
    pub fn is_dependent(&self) -> bool {
        self.status == ParamStatus::Dependent
    }

    /// Whether its standard deviation exceeds its change.
    pub fn is_flagged(&self) -> bool {
        self.flag == Some(ParamFlag::StdExceedsChange)
    }
}

/// A restart from a perturbed start.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Restart {
    /// Final cost.
    pub cost: f64,
    /// Termination reason.
    pub termination: Termination,
    /// Largest difference from the main solution over the unknowns, in
    /// standard deviations (or in mm / rad when they are zero).
    pub max_difference: f64,
    /// Whether it reached the same minimum.
    pub agrees: bool,
}

/// One configuration in the result.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PoseReport {
    /// 1-based configuration number.
    pub index: usize,
    /// Line in the data file.
    pub line: usize,
    /// Used, down-weighted or rejected, with its weight.
    pub status: PoseStatus,
    /// RMS of its whitened residuals over its degrees of freedom (in
    /// sigma with a noise model; over the median configuration without).
    pub normalised_residual: f64,
}

impl PoseReport {
    /// Weight in the final fit.
    pub fn weight(&self) -> f64 {
        self.status.weight()
    }
}

/// The result of a calibration.
pub struct Calibration {
    /// Method used.
    pub method: MethodSpec,
    /// Route taken.
    pub route: Route,
    /// The calibrated robot.
    pub robot: Robot,
    /// Solver report.
    pub lm: LmReport,
    /// Rank at the start, which chooses the identified unknowns.
    pub start_rank: usize,
    /// Unknowns held at the start because the data cannot identify them.
    pub start_dependent: Vec<Dependency>,
    /// Observability at the solution.
    pub observability: Observability,
    /// Labels of the unknowns (indices of the observability results).
    pub coordinates: Vec<String>,
    /// Every named parameter.
    pub parameters: Vec<ParameterResult>,
    /// Most correlated pairs of identified unknowns.
    pub correlations: Vec<(String, String, f64)>,
    /// What each residual row of a configuration is.
    pub rows: Vec<RowInfo>,
    /// Residuals per configuration (unweighted), at the solution.
    pub residuals: Vec<Vec<f64>>,
    /// RMS of the unweighted residuals (mm).
    pub rms_mm: f64,
    /// Residual variance factor `s^2 = cost / (m - n - eliminated)`.
    pub s2: f64,
    /// Residual count.
    pub residual_count: usize,
    /// Identified unknowns.
    pub identified: usize,
    /// Restarts.
    pub restarts: Vec<Restart>,
    /// The noise model of the weights, if weighted.
    pub weights: Option<NoiseModel>,
    /// Every configuration with its status and normalised residual.
    pub poses: Vec<PoseReport>,
    /// What each prior did.
    pub priors: Vec<PriorReport>,
    /// Reasons not to trust the result (empty: every gate passed).
    pub warnings: Vec<super::gates::GateWarning>,
    /// Covariance of the parameters that move (file units), when regular.
    pub covariance: Option<uncertainty::ParamCovariance>,
}

/// Observability of the method's unknowns at the robot file's parameters
/// over the data's configurations (no solving).
pub fn observe(
    robot: &Robot,
    data: &Dataset,
    opts: &CalibrationOptions,
) -> Result<(Observability, Vec<String>), CalibError> {
    let setup = Setup::new(robot, data, opts)?;
    let ident = identifiability::assess(&setup)?;
    let m = ident.normal.residuals;
    let jtj = super::analysis::without_columns(&ident.normal.jtj, &ident.lost);
    let mut obs = super::analysis::observability(&jtj, m, &setup.priority);
    let n = &ident.normal;
    super::analysis::explain(
        &mut obs.dependent,
        &n.diag_before,
        &n.diag_after_latent,
        &n.jtj,
    );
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
    let ident = identifiability::assess(&setup)?;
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
    let (x0, start) = match even_warm_start(&setup, &ident, &opts.lm)? {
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
        min_configs,
        observer,
    );
    let unc = uncertainty::assess(&setup, &ident, &solved)?;
    let restarts = restarts(&setup, &ident, &solved, &unc, opts)?;
    let stages = Stages {
        ident,
        solved,
        unc,
        restarts,
    };
    let mut cal = assemble(robot, data, opts, &setup, stages);
    cal.warnings = super::gates::check(robot, data, &cal, opts);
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

/// Parameters the readings are even in (`beta_i` with a free first
/// U-joint axis) have a poor local model far from the solution: fit the
/// others first, with those held at their start (off zero), then free them
/// from there. The start point and normal equations of the full solve.
fn even_warm_start(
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

/// The outputs of the stages, for the result.
struct Stages {
    ident: Identifiability,
    solved: Solved,
    unc: Uncertainty,
    restarts: Vec<Restart>,
}

/// Extra solves from randomly perturbed starts (the paper's amplitudes).
fn restarts(
    setup: &Setup,
    ident: &Identifiability,
    solved: &Solved,
    unc: &Uncertainty,
    opts: &CalibrationOptions,
) -> Result<Vec<Restart>, CalibError> {
    if opts.restarts == 0 {
        return Ok(Vec::new());
    }
    let problem = setup
        .problem(ident.active.clone())?
        .with_status(solved.status.clone());
    let amp = amplitudes(&Geometry::from_vector(&setup.param.base));
    let mut rng = crate::sim::rng(opts.seed);
    let x = &solved.report.x;
    let n = ident.active.len();
    Ok((0..opts.restarts)
        .map(|_| {
            let x0 = DVector::from_fn(n, |a, _| {
                let c = &setup.param.coords[ident.active[a]];
                let scale = if c.components.len() > 1 {
                    1.0
                } else {
                    amp[c.components[0].0].max(1e-3)
                };
                rng.random_range(-1.0..=1.0) * scale
            });
            let rr = lm::minimize(&problem, x0, &opts.lm);
            let max_difference = (0..n)
                .map(|a| {
                    let sd = unc
                        .inverse
                        .as_ref()
                        .map_or(0.0, |inv| (inv[(a, a)] * unc.s2).sqrt());
                    let d = (rr.x[a] - x[a]).abs();
                    if sd > 1e-9 {
                        d / sd
                    } else {
                        d
                    }
                })
                .fold(0.0, f64::max);
            Restart {
                cost: rr.cost,
                agrees: rr.termination.converged() && max_difference < 1e-3,
                termination: rr.termination,
                max_difference,
            }
        })
        .collect())
}

/// Every named parameter's result.
fn parameter_results(
    setup: &Setup,
    ident: &Identifiability,
    unc: &Uncertainty,
    pv: &[f64],
    weighted: bool,
) -> Vec<ParameterResult> {
    let mut dependent = vec![false; setup.space.len()];
    for (c, coord) in setup.param.coords.iter().enumerate() {
        if !ident.active.contains(&c) {
            for &(i, _) in &coord.components {
                dependent[i] = true;
            }
        }
    }
    let nominal = &setup.param.base;
    (0..setup.space.len())
        .map(|i| {
            let unit = param_unit(i);
            let f = unit.to_file();
            let role = setup.param.roles[i];
            let status = match role {
                ParamRole::GaugeFixed => ParamStatus::GaugeFixed,
                ParamRole::Fixed => ParamStatus::Held,
                _ if dependent[i] && role == ParamRole::Identified => ParamStatus::Dependent,
                _ => ParamStatus::Identified,
            };
            let var = unc.variance[i];
            let std = var.map_or(0.0, |v| (v * unc.s2).sqrt() * f);
            let (value, nom) = (pv[i] * f, nominal[i] * f);
            let flag = if status != ParamStatus::Identified || !moves(role) {
                None
            } else if setup.even.contains(&i) {
                Some(ParamFlag::SignUndetermined)
            } else {
                (std > (value - nom).abs()).then_some(ParamFlag::StdExceedsChange)
            };
            ParameterResult {
                name: param_name(i).to_string(),
                kind: param_info(i).kind,
                unit: unit.symbol(),
                nominal: nom,
                value,
                std,
                std_model: var.filter(|_| weighted).map(|v| v.sqrt() * f),
                role,
                status,
                flag,
            }
        })
        .collect()
}

fn assemble(
    robot: &Robot,
    data: &Dataset,
    opts: &CalibrationOptions,
    setup: &Setup,
    stages: Stages,
) -> Calibration {
    let Stages {
        ident,
        solved,
        unc,
        restarts,
    } = stages;
    let z = setup
        .problem(ident.active.clone())
        .expect("the bounds resolved for this set before")
        .full(solved.report.x.as_slice());
    let pv = setup.param.params(&z);
    let parameters = parameter_results(setup, &ident, &unc, &pv, opts.weights.is_some());
    let covariance = uncertainty::named_covariance(setup, &ident.active, &unc);
    let count: usize = solved.residuals.iter().map(|r| r.len()).sum();
    let rms_mm = (solved
        .residuals
        .iter()
        .flatten()
        .map(|r| r * r)
        .sum::<f64>()
        / count.max(1) as f64)
        .sqrt();
    let poses = (0..solved.status.len())
        .map(|k| PoseReport {
            index: k + 1,
            line: data.lines.get(k).copied().unwrap_or(0),
            status: solved.status[k],
            normalised_residual: solved.normalised[k],
        })
        .collect();
    let mut calibrated = robot.clone();
    calibrated.geometry = Geometry::from_vector(&pv);
    calibrated.name = format!("{} (calibrated: {})", robot.name, opts.method.name);
    calibrated.calibration = Some(crate::robot::CalibrationRecord {
        method: opts.method.cli_name().to_string(),
        data: data.path.clone(),
        targets_identified: parameters.iter().any(|p| {
            p.identified()
                && matches!(
                    p.kind,
                    ParamKind::A0 | ParamKind::Ra0 | ParamKind::B0 | ParamKind::Rb0
                )
        }),
    });
    Calibration {
        method: opts.method.clone(),
        route: setup.route,
        robot: calibrated,
        start_rank: ident.rank(),
        identified: ident.rank(),
        start_dependent: ident.held,
        observability: unc.observability,
        coordinates: setup.labels(),
        parameters,
        correlations: unc.correlations,
        rows: setup.form.rows(),
        residuals: solved.residuals,
        rms_mm,
        s2: unc.s2,
        residual_count: unc.residuals,
        restarts,
        weights: opts.weights,
        poses,
        priors: unc.priors,
        lm: solved.report,
        warnings: Vec::new(),
        covariance,
    }
}
