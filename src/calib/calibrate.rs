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
}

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
    let full_problem = Problem::new(s.eqs.as_ref(), param, all.clone());
    let n0 = full_problem
        .normal(&vec![0.0; ncoord], true)
        .map_err(CalibError::StartNotComputable)?;
    let (kept, start_dependent) = analysis::rank_revealing(&n0.jtj, &s.priority);
    let mut active = kept;
    active.sort_unstable();
    let problem = Problem::new(s.eqs.as_ref(), param, active.clone());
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
    let report = lm::minimize_from(&problem, DVector::zeros(nact), Some(start), &opts.lm);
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
    let m = n0.residuals;
    let obs = analysis::observability(&full_jtj, m, &s.priority);
    let dof = m as i64 - nact as i64 - (s.eqs.lost_per_pose() * s.eqs.poses()) as i64;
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
    let weighted = opts.weights.is_some();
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

    // Unweighted residuals in mm.
    let raw = equations(opts.method, data, None);
    let raw_problem = Problem::new(raw.as_ref(), param, active.clone());
    let residuals = raw_problem
        .residuals(&x)
        .map_err(CalibError::StartNotComputable)?;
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
    })
}
