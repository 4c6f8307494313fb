//! One calibration run: check the data, choose the unknowns (method
//! defaults, `--free`, `--fix`, gauge), drop the unknowns the data cannot
//! identify, solve, and describe the result (rank, uncertainties, flags).

use super::analysis::{self, Observability};
use super::equations::{
    m1::M1, m2::M2, m2_distance::M2Distance, m3::M3, Data, Equations, MeasurementNoise, Weighting,
};
use super::gauge::{ParamRole, Parametrisation};
use super::lm::{self, LmOptions, LmReport};
use super::model::CalibModel;
use super::problem::Problem;
use super::robust::{self, Loss};
use super::spec::Method;
use crate::io::table::{Dataset, MissingColumns};
use crate::params::{
    leg_offset, match_params, param_name, param_unit, Geometry, PatternError, LEG_PARAMS, N_PARAMS,
};
use crate::robot::Robot;
use crate::sim::{self, NoiseModel};
use nalgebra::DVector;
use rand::Rng;

/// Settings of one calibration.
#[derive(Clone, Debug)]
pub struct CalibrationOptions {
    /// The method.
    pub method: Method,
    /// Identify `beta_i`, `d_i` (M-II, M-III).
    pub ujoint_defects: bool,
    /// Parameter names or globs held at their file values.
    pub fix: Vec<String>,
    /// Parameter names or globs identified in addition to the defaults.
    pub free: Vec<String>,
    /// Sensor-noise model used to weight the residuals (`None`: unweighted,
    /// residuals in mm).
    pub weights: Option<NoiseModel>,
    /// Solver settings.
    pub lm: LmOptions,
    /// Extra solves from randomly perturbed starts.
    pub restarts: usize,
    /// Seed of the restarts.
    pub seed: u64,
    /// Fewest poses accepted (default: the method's minimum for its full
    /// parameter set, MODEL.md section 4).
    pub min_poses: Option<usize>,
    /// Robust loss on each configuration's normalised residual.
    pub loss: Loss,
    /// Reject, one at a time, the configuration with the largest
    /// normalised residual while it exceeds this many sigma.
    pub reject: Option<f64>,
    /// Gaussian priors: parameter name or glob, and its design tolerance.
    pub priors: Vec<(String, Tolerance)>,
    /// Hard bounds: parameter name or glob, and `[min, max]` (file units).
    pub bounds: Vec<(String, [f64; 2])>,
}

pub use crate::params::Tolerance;

impl CalibrationOptions {
    /// Defaults for a method: U-joint defects identified, weights from the
    /// paper's sensor accuracies, no restarts.
    pub fn new(method: Method) -> CalibrationOptions {
        CalibrationOptions {
            method,
            ujoint_defects: true,
            fix: vec![],
            free: vec![],
            weights: Some(NoiseModel::paper()),
            lm: LmOptions::default(),
            restarts: 0,
            seed: 1,
            min_poses: None,
            loss: Loss::None,
            reject: None,
            priors: Vec::new(),
            bounds: Vec::new(),
        }
    }
}

/// Why a calibration could not start.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    /// Fewer poses than the method needs.
    #[error("{path}: method {method} needs at least {need} poses, the file has {have}")]
    TooFewPoses {
        /// Data file.
        path: String,
        /// Method name.
        method: &'static str,
        /// Poses in the file.
        have: usize,
        /// Minimum.
        need: usize,
    },
    /// Missing measurement columns.
    #[error(transparent)]
    Columns(#[from] MissingColumns),
    /// A `--fix` / `--free` pattern names nothing.
    #[error("{option}: {source}")]
    Pattern {
        /// Which option.
        option: &'static str,
        /// The error.
        source: PatternError,
    },
    /// The robot's geometry cannot be calibrated (coincident legs,
    /// collinear gauge points).
    #[error("the robot geometry is degenerate: {0}")]
    Degenerate(String),
    /// A prior or bound is not usable.
    #[error("{0}")]
    Prior(String),
    /// No parameter is left to identify.
    #[error("no parameter is left to identify (check --fix)")]
    NothingToIdentify,
    /// The equations cannot be evaluated at the start parameters.
    #[error("the model cannot be evaluated at the robot file's parameters: {0}")]
    StartNotComputable(String),
}

/// One named parameter in the result.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ParameterResult {
    /// Stable name.
    pub name: String,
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
    /// Held because the data cannot separate it from others.
    pub dependent: bool,
    /// Standard deviation larger than the deviation from nominal: not
    /// identifiable from this data.
    pub flagged: bool,
}

impl ParameterResult {
    /// Whether the fit moved this parameter.
    pub fn identified(&self) -> bool {
        matches!(self.role, ParamRole::Identified | ParamRole::Gauge) && !self.dependent
    }
}

/// A restart from a perturbed start.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Restart {
    /// Final cost.
    pub cost: f64,
    /// Termination reason.
    pub termination: lm::Termination,
    /// Largest difference from the main solution over the unknowns, in
    /// standard deviations (or in mm / rad when they are zero).
    pub max_difference: f64,
    /// Whether it reached the same minimum.
    pub agrees: bool,
}

/// The result of a calibration.
pub struct Calibration {
    /// Method used.
    pub method: Method,
    /// The calibrated robot.
    pub robot: Robot,
    /// Solver report.
    pub lm: LmReport,
    /// Rank at the start, which chooses the identified unknowns.
    pub start_rank: usize,
    /// Unknowns held at the start because the data cannot identify them.
    pub start_dependent: Vec<analysis::Dependency>,
    /// Observability at the solution.
    pub observability: Observability,
    /// Labels of the unknowns (indices of the observability results).
    pub coordinates: Vec<String>,
    /// Every named parameter.
    pub parameters: Vec<ParameterResult>,
    /// Most correlated pairs of identified unknowns.
    pub correlations: Vec<(String, String, f64)>,
    /// Residuals per pose in mm (unweighted), at the solution.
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
    /// Whether the residuals were weighted by a noise model.
    pub weights: Option<NoiseModel>,
    /// Every configuration with its status and normalised residual.
    pub poses: Vec<PoseReport>,
    /// What each prior did.
    pub priors: Vec<PriorReport>,
}

/// How a configuration took part in the fit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseStatus {
    /// Used with full weight.
    Used,
    /// Down-weighted by the robust loss.
    Downweighted,
    /// Rejected as an outlier (`--reject`).
    Rejected,
}

/// One configuration in the report.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PoseReport {
    /// 1-based configuration number.
    pub index: usize,
    /// Line in the data file.
    pub line: usize,
    /// Used, down-weighted or rejected.
    pub status: PoseStatus,
    /// Weight in the final fit.
    pub weight: f64,
    /// RMS of its whitened residuals over its degrees of freedom (in
    /// sigma with a noise model; over the median configuration without).
    pub normalised_residual: f64,
}

/// What a prior did to a parameter.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PriorReport {
    /// Parameter name.
    pub name: String,
    /// Prior standard deviation (file units).
    pub sigma: f64,
    /// Change from the file value in prior standard deviations.
    pub pull_sigmas: f64,
    /// `(posterior std / prior std)^2`: near 1 when the prior alone
    /// determines the parameter, near 0 when the data do.
    pub prior_share: f64,
    /// `prior_share > 0.5`: the data do not identify this parameter; the
    /// prior decided it.
    pub decided_by_prior: bool,
}

/// Build the equations of a method over a data set.
pub fn equations<'a>(
    method: Method,
    data: &'a Dataset,
    weights: Option<Weighting>,
) -> Box<dyn Equations + 'a> {
    let d = Data {
        legs: data.legs.as_deref().unwrap_or(&[]),
        phi: data.encoders.as_deref(),
        device: data.device.as_deref(),
    };
    match method {
        Method::M1 => Box::new(M1::new(d, weights)),
        Method::M2 => Box::new(M2::new(d, weights)),
        Method::M2Distance => Box::new(M2Distance::new(d, weights)),
        Method::M3 => Box::new(M3::new(d, weights)),
    }
}

fn free_mask(opts: &CalibrationOptions) -> Result<[bool; N_PARAMS], CalibError> {
    let mut free = opts.method.default_free(opts.ujoint_defects);
    for p in &opts.free {
        for i in match_params(p).map_err(|source| CalibError::Pattern {
            option: "--free",
            source,
        })? {
            free[i] = true;
        }
    }
    for p in &opts.fix {
        for i in match_params(p).map_err(|source| CalibError::Pattern {
            option: "--fix",
            source,
        })? {
            free[i] = false;
        }
    }
    Ok(free)
}

/// Tie-break priority: on equal information, encoder offsets are held
/// before frame angles (the paper holds `theta_i.1`, not `ra_i.ax`).
fn keep_priority(param: &Parametrisation) -> Vec<u32> {
    param
        .coords
        .iter()
        .map(|c| {
            let i = c.components[0].0;
            if i < 6 * LEG_PARAMS && i % LEG_PARAMS == leg_offset::THETA1 {
                2
            } else if i < 6 * LEG_PARAMS && i % LEG_PARAMS == leg_offset::THETA2 {
                1
            } else {
                0
            }
        })
        .collect()
}

fn check_data(data: &Dataset, method: Method, min_poses: Option<usize>) -> Result<(), CalibError> {
    data.require(method.groups(), &format!("method {}", method.name()))?;
    let need = min_poses.unwrap_or(method.min_poses());
    if data.len() < need {
        return Err(CalibError::TooFewPoses {
            path: data.path.clone(),
            method: method.name(),
            have: data.len(),
            need,
        });
    }
    Ok(())
}

/// The unknowns of a calibration of `robot` with `opts` (method defaults,
/// `--free`, `--fix`, gauge), without data.
pub fn unknowns(robot: &Robot, opts: &CalibrationOptions) -> Result<Parametrisation, CalibError> {
    if let Some(why) = super::gauge::degenerate(&robot.geometry) {
        return Err(CalibError::Degenerate(why));
    }
    let free = free_mask(opts)?;
    let param = Parametrisation::new(&robot.geometry, &free);
    if param.coords.is_empty() {
        return Err(CalibError::NothingToIdentify);
    }
    Ok(param)
}

/// Weights of a calibration: the noise model at the parameters `param.base`.
pub fn weighting(opts: &CalibrationOptions, param: &Parametrisation) -> Option<Weighting> {
    opts.weights.map(|n| Weighting {
        noise: MeasurementNoise::from_model(&n),
        reference: CalibModel::new(&param.base),
    })
}

/// Prior standard deviations (internal units) of the parameters matched
/// by the options' patterns (a later pattern overrides an earlier one).
fn resolve_priors(
    param: &Parametrisation,
    opts: &CalibrationOptions,
) -> Result<Vec<(usize, f64)>, CalibError> {
    let mut sigma: Vec<Option<f64>> = vec![None; N_PARAMS];
    for (pat, tol) in &opts.priors {
        for i in match_params(pat).map_err(|source| CalibError::Pattern {
            option: "prior",
            source,
        })? {
            let f = param_unit(i).to_file();
            let s_file = match *tol {
                Tolerance::Absolute(t) => t,
                Tolerance::Relative(r) => r * (param.base[i] * f).abs(),
            };
            if !(s_file > 0.0 && s_file.is_finite()) {
                return Err(CalibError::Prior(format!(
                    "'{pat}' gives {} a tolerance of {s_file}; a prior needs a positive standard deviation (a relative tolerance on a zero value is zero)",
                    param_name(i)
                )));
            }
            sigma[i] = Some(s_file / f);
        }
    }
    Ok(sigma
        .iter()
        .enumerate()
        .filter_map(|(i, s)| s.map(|s| (i, s)))
        .collect())
}

/// Lower and upper bounds of the active unknowns.
type Bounds = (Vec<f64>, Vec<f64>);

/// Hard bounds of the active unknowns, from the options' `[min, max]` per
/// parameter (file units). The file value must lie within its bounds.
fn resolve_bounds(
    param: &Parametrisation,
    active: &[usize],
    opts: &CalibrationOptions,
) -> Result<Option<Bounds>, CalibError> {
    if opts.bounds.is_empty() {
        return Ok(None);
    }
    let mut lo = vec![f64::NEG_INFINITY; active.len()];
    let mut hi = vec![f64::INFINITY; active.len()];
    for (pat, b) in &opts.bounds {
        for i in match_params(pat).map_err(|source| CalibError::Pattern {
            option: "bounds",
            source,
        })? {
            let f = param_unit(i).to_file();
            let v = param.base[i] * f;
            if !(b[0] <= v && v <= b[1]) {
                return Err(CalibError::Prior(format!(
                    "{} = {v} in the robot file lies outside its bounds [{}, {}]",
                    param_name(i),
                    b[0],
                    b[1]
                )));
            }
            for (a, &c) in active.iter().enumerate() {
                let comps = &param.coords[c].components;
                if !comps.iter().any(|(p, _)| *p == i) {
                    continue;
                }
                if comps.len() > 1 {
                    return Err(CalibError::Prior(format!(
                        "bounds on {} are not supported: it moves along a gauge line or plane ({}); use a prior",
                        param_name(i),
                        param.coords[c].label
                    )));
                }
                // P_i = file value + w z (file units: times f).
                let w = comps[0].1 * f;
                let (z0, z1) = ((b[0] - v) / w, (b[1] - v) / w);
                lo[a] = lo[a].max(z0.min(z1));
                hi[a] = hi[a].min(z0.max(z1));
            }
        }
    }
    Ok(Some((lo, hi)))
}

struct Setup<'a> {
    param: Parametrisation,
    eqs: Box<dyn Equations + 'a>,
    priority: Vec<u32>,
}

fn setup<'a>(
    robot: &Robot,
    data: &'a Dataset,
    opts: &CalibrationOptions,
) -> Result<Setup<'a>, CalibError> {
    check_data(data, opts.method, opts.min_poses)?;
    let param = unknowns(robot, opts)?;
    let eqs = equations(opts.method, data, weighting(opts, &param));
    let priority = keep_priority(&param);
    Ok(Setup {
        param,
        eqs,
        priority,
    })
}

/// Observability of the method's unknowns at the robot file's parameters
/// over the data's poses (no solving).
pub fn observe(
    robot: &Robot,
    data: &Dataset,
    opts: &CalibrationOptions,
) -> Result<(Observability, Vec<String>), CalibError> {
    let s = setup(robot, data, opts)?;
    let all: Vec<usize> = (0..s.param.coords.len()).collect();
    let problem = Problem::new(s.eqs.as_ref(), &s.param, all);
    let n = problem
        .normal(&vec![0.0; problem.active.len()], true)
        .map_err(CalibError::StartNotComputable)?;
    let obs = analysis::observability(&n.jtj, n.residuals, &s.priority);
    Ok((
        obs,
        s.param.coords.iter().map(|c| c.label.clone()).collect(),
    ))
}

/// Identify the parameters of `robot` (the nominal or current robot file)
/// from `data`.
pub fn calibrate(
    robot: &Robot,
    data: &Dataset,
    opts: &CalibrationOptions,
) -> Result<Calibration, CalibError> {
    let s = setup(robot, data, opts)?;
    let param = &s.param;
    let ncoord = param.coords.len();
    let all: Vec<usize> = (0..ncoord).collect();
    let priors = resolve_priors(param, opts)?;
    let mut full_problem = Problem::new(s.eqs.as_ref(), param, all.clone());
    full_problem.priors = priors.clone();
    let n0 = full_problem
        .normal(&vec![0.0; ncoord], true)
        .map_err(CalibError::StartNotComputable)?;
    let (kept, start_dependent) = analysis::rank_revealing(&n0.jtj, &s.priority);
    let mut active = kept;
    active.sort_unstable();
    let mut problem = Problem::new(s.eqs.as_ref(), param, active.clone());
    problem.priors = priors.clone();
    problem.bounds = resolve_bounds(param, &active, opts)?;
    let nact = active.len();
    // The start's normal equations restricted to the active unknowns.
    let sub = |m: &nalgebra::DMatrix<f64>| {
        nalgebra::DMatrix::from_fn(nact, nact, |a, b| m[(active[a], active[b])])
    };
    let start = (
        n0.cost,
        sub(&n0.jtj),
        DVector::from_fn(nact, |a, _| n0.jtr[active[a]]),
    );
    let mut report = lm::minimize_from(&problem, DVector::zeros(nact), Some(start), &opts.lm);

    // Outliers: rejection one configuration at a time, then a robust loss.
    let npose = s.eqs.poses();
    let dof_pose = s
        .eqs
        .residuals_per_pose()
        .saturating_sub(s.eqs.lost_per_pose())
        .max(1);
    let weighted = opts.weights.is_some();
    let mut pose_weights = vec![1.0; npose];
    // Normalised residual of every configuration, and its residuals in mm.
    let normalised_all =
        |problem: &Problem, x: &DVector<f64>, w: &[f64]| -> (Vec<f64>, Vec<Vec<f64>>) {
            let res = problem.pose_residuals(x.as_slice());
            let rms: Vec<f64> = res
                .iter()
                .map(|r| {
                    r.as_ref()
                        .map_or(f64::INFINITY, |r| (r.0 / dof_pose as f64).sqrt())
                })
                .collect();
            let mm: Vec<Vec<f64>> = res
                .into_iter()
                .map(|r| r.map(|r| r.1).unwrap_or_default())
                .collect();
            // With a noise model the residuals are in sigma already; without,
            // the robust scale is the median over the configurations in use.
            let scale = if weighted {
                1.0
            } else {
                robust::median(
                    (0..rms.len())
                        .filter(|&k| w[k] > 0.0 && rms[k].is_finite())
                        .map(|k| rms[k])
                        .collect(),
                )
                .max(1e-300)
            };
            (rms.iter().map(|r| r / scale).collect(), mm)
        };
    let min_poses = opts.min_poses.unwrap_or(opts.method.min_poses());
    if let Some(k_sigma) = opts.reject {
        loop {
            let (z, _) = normalised_all(&problem, &report.x, &pose_weights);
            let used = pose_weights.iter().filter(|w| **w > 0.0).count();
            let worst = (0..npose)
                .filter(|&k| pose_weights[k] > 0.0)
                .max_by(|&a, &b| z[a].total_cmp(&z[b]));
            match worst {
                Some(k) if z[k] > k_sigma && used > min_poses => {
                    pose_weights[k] = 0.0;
                    problem.pose_weights = Some(pose_weights.clone());
                    report = lm::minimize(&problem, report.x.clone(), &opts.lm);
                }
                _ => break,
            }
        }
    }
    if opts.loss != Loss::None {
        for _ in 0..50 {
            let (z, _) = normalised_all(&problem, &report.x, &pose_weights);
            let mut change = 0.0f64;
            for k in 0..npose {
                if pose_weights[k] == 0.0 && opts.reject.is_some() {
                    continue; // rejected stays rejected
                }
                let w = opts.loss.weight(z[k]);
                change = change.max((w - pose_weights[k]).abs());
                pose_weights[k] = w;
            }
            problem.pose_weights = Some(pose_weights.clone());
            report = lm::minimize(&problem, report.x.clone(), &opts.lm);
            if change < 1e-6 {
                break;
            }
        }
    }
    let (final_z, residuals) = normalised_all(&problem, &report.x, &pose_weights);
    full_problem.pose_weights = problem.pose_weights.clone();

    let x = report.x.as_slice().to_vec();
    let z = problem.full(&x);
    let pv = param.params(&z);

    // Observability and covariance at the solution (the solver's last
    // normal equations when every unknown is active).
    let full_jtj = if nact == ncoord {
        report.jtj.clone()
    } else {
        full_problem
            .normal(&z, true)
            .map_err(CalibError::StartNotComputable)?
            .jtj
    };
    let used_poses = pose_weights.iter().filter(|w| **w > 0.0).count();
    let m = used_poses * s.eqs.residuals_per_pose() + priors.len();
    let obs = analysis::observability(&full_jtj, m, &s.priority);
    let dof = m as i64 - nact as i64 - (s.eqs.lost_per_pose() * used_poses) as i64;
    let s2 = if dof > 0 {
        report.cost / dof as f64
    } else {
        f64::NAN
    };
    let inv = analysis::inverse_normal(&report.jtj);

    // Per-parameter variances: P = base + S z, Var(P_i) = S_i Cov S_i^T.
    let mut comps: Vec<Vec<(usize, f64)>> = vec![vec![]; N_PARAMS];
    for (a, &c) in active.iter().enumerate() {
        for &(i, w) in &param.coords[c].components {
            comps[i].push((a, w));
        }
    }
    let dependent_coord: Vec<bool> = (0..ncoord).map(|c| !active.contains(&c)).collect();
    let mut dependent_param = [false; N_PARAMS];
    for (c, dep) in dependent_coord.iter().enumerate() {
        if *dep {
            for &(i, _) in &param.coords[c].components {
                dependent_param[i] = true;
            }
        }
    }
    let nominal = robot.geometry.to_vector();
    let parameters: Vec<ParameterResult> = (0..N_PARAMS)
        .map(|i| {
            let unit = param_unit(i);
            let f = unit.to_file();
            let var_model = match &inv {
                Some(inv) => comps[i]
                    .iter()
                    .flat_map(|&(a, wa)| comps[i].iter().map(move |&(b, wb)| wa * wb * inv[(a, b)]))
                    .sum::<f64>()
                    .max(0.0),
                None => f64::NAN,
            };
            let std = (var_model * s2).sqrt() * f;
            let role = param.roles[i];
            let dependent = dependent_param[i] && role == ParamRole::Identified;
            let mut r = ParameterResult {
                name: param_name(i).to_string(),
                unit: unit.symbol(),
                nominal: nominal[i] * f,
                value: pv[i] * f,
                std: if comps[i].is_empty() { 0.0 } else { std },
                std_model: (weighted && !comps[i].is_empty()).then(|| var_model.sqrt() * f),
                role,
                dependent,
                flagged: false,
            };
            r.flagged = r.identified() && r.std > (r.value - r.nominal).abs();
            r
        })
        .collect();

    // Correlations of the identified unknowns.
    let mut correlations = Vec::new();
    if let Some(inv) = &inv {
        for a in 0..nact {
            for b in a + 1..nact {
                let c = inv[(a, b)] / (inv[(a, a)] * inv[(b, b)]).sqrt();
                correlations.push((
                    param.coords[active[a]].label.clone(),
                    param.coords[active[b]].label.clone(),
                    c,
                ));
            }
        }
        correlations.sort_by(|x, y| y.2.abs().total_cmp(&x.2.abs()));
        correlations.truncate(10);
    }

    // Residuals in mm (before whitening) of every configuration.
    let count: usize = residuals.iter().map(|r| r.len()).sum();
    let rms_mm =
        (residuals.iter().flatten().map(|r| r * r).sum::<f64>() / count.max(1) as f64).sqrt();

    // Restarts from perturbed starts.
    let amp = sim::paper_amplitudes();
    let mut rng = sim::rng(opts.seed);
    let mut restarts = Vec::new();
    for _ in 0..opts.restarts {
        let x0 = DVector::from_fn(nact, |a, _| {
            let i = param.coords[active[a]].components[0].0;
            let scale = if param.coords[active[a]].components.len() > 1 {
                1.0
            } else {
                amp[i].max(1e-3)
            };
            rng.random_range(-1.0..=1.0) * scale
        });
        let rr = lm::minimize(&problem, x0, &opts.lm);
        let max_difference = (0..nact)
            .map(|a| {
                let sd = inv.as_ref().map_or(0.0, |inv| (inv[(a, a)] * s2).sqrt());
                let d = (rr.x[a] - x[a]).abs();
                if sd > 1e-9 {
                    d / sd
                } else {
                    d
                }
            })
            .fold(0.0, f64::max);
        restarts.push(Restart {
            cost: rr.cost,
            termination: rr.termination.clone(),
            max_difference,
            agrees: rr.termination.converged() && max_difference < 1e-3,
        });
    }

    // Every configuration: used, down-weighted or rejected.
    let poses: Vec<PoseReport> = (0..npose)
        .map(|k| PoseReport {
            index: k + 1,
            line: data.lines.get(k).copied().unwrap_or(0),
            status: if pose_weights[k] == 0.0 {
                PoseStatus::Rejected
            } else if pose_weights[k] < 0.999 {
                PoseStatus::Downweighted
            } else {
                PoseStatus::Used
            },
            weight: pose_weights[k],
            normalised_residual: final_z[k],
        })
        .collect();

    // What the priors did.
    let prior_reports: Vec<PriorReport> = priors
        .iter()
        .filter(|(i, _)| !comps[*i].is_empty())
        .map(|&(i, sigma)| {
            let f = param_unit(i).to_file();
            let var_model = inv.as_ref().map_or(f64::NAN, |inv| {
                comps[i]
                    .iter()
                    .flat_map(|&(a, wa)| comps[i].iter().map(move |&(b, wb)| wa * wb * inv[(a, b)]))
                    .sum::<f64>()
                    .max(0.0)
            });
            let share = var_model / (sigma * sigma);
            PriorReport {
                name: param_name(i).to_string(),
                sigma: sigma * f,
                pull_sigmas: (pv[i] - nominal[i]) / sigma,
                prior_share: share,
                decided_by_prior: share > 0.5,
            }
        })
        .collect();

    let mut calibrated = robot.clone();
    calibrated.geometry = Geometry::from_vector(&pv);
    calibrated.name = format!("{} (calibrated: {})", robot.name, opts.method.paper_name());
    Ok(Calibration {
        method: opts.method,
        robot: calibrated,
        lm: report,
        start_rank: nact,
        start_dependent,
        observability: obs,
        coordinates: param.coords.iter().map(|c| c.label.clone()).collect(),
        parameters,
        correlations,
        residuals,
        rms_mm,
        s2,
        residual_count: m,
        identified: nact,
        restarts,
        weights: opts.weights,
        poses,
        priors: prior_reports,
    })
}
