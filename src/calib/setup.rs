//! From a robot, a data set and options to a problem: the data checks, the
//! unknowns (method defaults, `--free`, `--fix`, gauge), the formulation
//! (closed-form route or the general one), the priors and the bounds.

use super::error::{BoundError, CalibError};
use super::forms::general::General;
use super::forms::{m1::M1, m2::M2, m2_distance::M2Distance, m3::M3, Formulation, Weighting};
use super::gauge::{ParamRole, Parametrisation};
use super::normal::{Bounds, Prior, Problem};
use super::options::{CalibrationOptions, Route};
use crate::io::table::Dataset;
use crate::method::{Method, MethodSpec};
use crate::params::{param_kind, param_name, param_unit, ParamKind, ParamSpace, Tolerance};
use crate::robot::Robot;

/// Everything a calibration of one robot on one data set works with.
pub struct Setup<'a> {
    /// The robot's parameter space.
    pub space: ParamSpace,
    /// The unknowns.
    pub param: Parametrisation,
    /// The residuals.
    pub form: Box<dyn Formulation + 'a>,
    /// Which route was taken.
    pub route: Route,
    /// Tie-break priority of the unknowns in the rank analysis.
    pub priority: Vec<u32>,
    /// Resolved priors.
    pub priors: Vec<Prior>,
    /// The start of every unknown (zero but for `beta_i` moved off zero
    /// where the readings are even in it).
    pub start: Vec<f64>,
    /// Parameters the data give only up to their sign.
    pub even: Vec<usize>,
    bounds: Vec<(Vec<usize>, [f64; 2])>,
}

/// Where `beta_i` starts when the readings are even in it and the robot
/// file has it at zero (rad): off zero, so that its column is not empty
/// (docs/model.md, the first trap).
pub const EVEN_START: f64 = 0.01 * std::f64::consts::PI / 180.0;

impl<'a> Setup<'a> {
    /// Check the data and build the problem's pieces.
    pub fn new(
        robot: &Robot,
        data: &'a Dataset,
        opts: &CalibrationOptions,
    ) -> Result<Setup<'a>, CalibError> {
        crate::params::degenerate(&robot.geometry)?;
        let space = robot.geometry.space();
        check_data(data, &opts.method, space.points(), opts.min_poses)?;
        let param = unknowns(robot, opts)?;
        let weights = opts.weights.map(|n| Weighting::new(n, &param.base));
        let home = robot.workspace.home();
        let (form, route) = formulation(&opts.method, opts.route, data, weights, &space, home)?;
        let priority = keep_priority(&param);
        let priors = resolve_priors(&param, &space, opts)?;
        let even = even_parameters(&opts.method, &param);
        let start = param
            .coords
            .iter()
            .map(|c| match c.components.as_slice() {
                [(i, _)] if even.contains(i) && param.base[*i].abs() < EVEN_START => EVEN_START,
                _ => 0.0,
            })
            .collect();
        let bounds = opts
            .bounds
            .iter()
            .map(|(set, b)| {
                set.resolve(&space)
                    .map(|idx| (idx, *b))
                    .map_err(|source| CalibError::Pattern {
                        option: "bounds",
                        source,
                    })
            })
            .collect::<Result<_, _>>()?;
        Ok(Setup {
            space,
            param,
            form,
            route,
            priority,
            priors,
            start,
            even,
            bounds,
        })
    }

    /// Whether any unknown has hard bounds.
    pub fn has_bounds(&self) -> bool {
        !self.bounds.is_empty()
    }

    /// Labels of the unknowns.
    pub fn labels(&self) -> Vec<String> {
        self.param.coords.iter().map(|c| c.label.clone()).collect()
    }

    /// Every unknown.
    pub fn all(&self) -> Vec<usize> {
        (0..self.param.coords.len()).collect()
    }

    /// The problem over the unknowns `active`, with the priors and bounds.
    pub fn problem(&self, active: Vec<usize>) -> Result<Problem<'_>, CalibError> {
        let bounds = self.resolve_bounds(&active)?;
        Ok(Problem::new(self.form.as_ref(), &self.param, active)
            .with_priors(self.priors.clone())
            .with_bounds(bounds))
    }

    /// Hard bounds of the active unknowns, from `[min, max]` per parameter
    /// (file units). The file value must lie within its bounds.
    fn resolve_bounds(&self, active: &[usize]) -> Result<Option<Bounds>, CalibError> {
        if self.bounds.is_empty() {
            return Ok(None);
        }
        let param = &self.param;
        let mut lo = vec![f64::NEG_INFINITY; active.len()];
        let mut hi = vec![f64::INFINITY; active.len()];
        for (indices, b) in &self.bounds {
            for &i in indices {
                let f = param_unit(i).to_file();
                let v = param.base[i] * f;
                if !(b[0] <= v && v <= b[1]) {
                    return Err(CalibError::Bound(BoundError::OutsideAtStart {
                        name: param_name(i).to_string(),
                        value: v,
                        bounds: *b,
                    }));
                }
                for (a, &c) in active.iter().enumerate() {
                    let comps = &param.coords[c].components;
                    if !comps.iter().any(|(p, _)| *p == i) {
                        continue;
                    }
                    if comps.len() > 1 {
                        return Err(CalibError::Bound(BoundError::OnGaugeDirection {
                            name: param_name(i).to_string(),
                            direction: param.coords[c].label.clone(),
                        }));
                    }
                    // P_i = file value + w z (file units: times f).
                    let w = comps[0].1 * f;
                    let (z0, z1) = ((b[0] - v) / w, (b[1] - v) / w);
                    lo[a] = lo[a].max(z0.min(z1));
                    hi[a] = hi[a].min(z0.max(z1));
                }
            }
        }
        Ok(Some(Bounds {
            lower: lo,
            upper: hi,
        }))
    }

    /// Whether the formulation's configurations keep a latent pose (their
    /// degrees of freedom per configuration are reduced by it).
    pub fn eliminated_per_config(&self) -> usize {
        self.form.eliminated_per_config()
    }
}

fn check_data(
    data: &Dataset,
    method: &MethodSpec,
    points: usize,
    min_poses: Option<usize>,
) -> Result<(), CalibError> {
    let purpose = match method.builtin {
        Some(m) => format!("method {}", m.name()),
        None => format!("method '{}'", method.name),
    };
    data.require_columns(
        &crate::io::table::required_columns(method, points),
        &purpose,
    )?;
    if data.point_count > points && method.device == crate::method::DeviceKind::Points {
        return Err(CalibError::TooManyPoints {
            path: data.path.clone(),
            line: data.header_line,
            column: data.field(&format!("p{}.x", points + 1)).unwrap_or(1),
            found: data.point_count,
            defined: points,
        });
    }
    let need = min_poses.unwrap_or(method.builtin.map_or(1, Method::min_poses));
    if data.len() < need {
        return Err(CalibError::TooFewPoses {
            path: data.path.clone(),
            method: method.cli_name().to_string(),
            have: data.len(),
            need,
        });
    }
    Ok(())
}

/// The unknowns of a calibration of `robot` with `opts` (method defaults,
/// `--free`, `--fix`, gauge), without data.
pub fn unknowns(robot: &Robot, opts: &CalibrationOptions) -> Result<Parametrisation, CalibError> {
    crate::params::degenerate(&robot.geometry)?;
    let space = robot.geometry.space();
    let mut free = opts.method.default_free(&space, opts.ujoint_defects);
    let pattern = |option: &'static str| move |source| CalibError::Pattern { option, source };
    for i in opts.free.resolve(&space).map_err(pattern("--free"))? {
        free[i] = true;
    }
    for i in opts.fix.resolve(&space).map_err(pattern("--fix"))? {
        free[i] = false;
    }
    let param = Parametrisation::new(&robot.geometry, &free);
    if param.coords.is_empty() {
        return Err(CalibError::NothingToIdentify);
    }
    Ok(param)
}

/// The residuals of a method over a data set: the built-in closed form for
/// the paper's tables (unless `route` is [`Route::General`]), the general
/// formulation otherwise.
pub fn formulation<'a>(
    method: &MethodSpec,
    route: Route,
    data: &'a Dataset,
    weights: Option<Weighting>,
    space: &ParamSpace,
    home: crate::robot::Pose,
) -> Result<(Box<dyn Formulation + 'a>, Route), CalibError> {
    let legs = data.legs.as_deref().unwrap_or(&[]);
    let phi = data.encoders.as_deref().unwrap_or(&[]);
    let device = data.device.as_deref().unwrap_or(&[]);
    let closed = match (route, method.builtin) {
        (Route::General, _) | (_, None) => None,
        (Route::Auto, Some(m)) => Some(m),
    };
    Ok(match closed {
        Some(Method::M1) => (Box::new(M1::new(legs, device, weights)), Route::Auto),
        Some(Method::M2) => (Box::new(M2::new(legs, phi, weights)), Route::Auto),
        Some(Method::M2Distance) => (Box::new(M2Distance::new(legs, phi, weights)), Route::Auto),
        Some(Method::M3) => (Box::new(M3::new(legs, phi, device, weights)), Route::Auto),
        None => (
            Box::new(General::new(method, data, weights, space.points(), home)?),
            Route::General,
        ),
    })
}

/// The identified `beta_i` of the legs whose first U-joint axis is free:
/// the readings are even in it (docs/model.md, the first trap).
fn even_parameters(method: &MethodSpec, param: &Parametrisation) -> Vec<usize> {
    use crate::method::JointStatus;
    param
        .coords
        .iter()
        .filter_map(|c| match c.components.as_slice() {
            [(i, _)] if param_kind(*i) == ParamKind::Beta => Some(*i),
            _ => None,
        })
        .filter(|&i| method.joint(i / crate::params::LEG_PARAMS, 0) == JointStatus::Free)
        .collect()
}

/// Tie-break priority: on equal information, encoder offsets are held
/// before frame angles (the paper holds `theta_i.1`, not `ra_i.ax`).
fn keep_priority(param: &Parametrisation) -> Vec<u32> {
    param
        .coords
        .iter()
        .map(|c| match param_kind(c.components[0].0) {
            ParamKind::Theta1 => 2,
            ParamKind::Theta2 => 1,
            _ => 0,
        })
        .collect()
}

/// Prior standard deviations (internal units) of the parameters matched
/// by the options' patterns (a later pattern overrides an earlier one).
fn resolve_priors(
    param: &Parametrisation,
    space: &ParamSpace,
    opts: &CalibrationOptions,
) -> Result<Vec<Prior>, CalibError> {
    let mut sigma: Vec<Option<f64>> = vec![None; space.len()];
    for (set, tol) in &opts.priors {
        let indices = set.resolve(space).map_err(|source| CalibError::Pattern {
            option: "prior",
            source,
        })?;
        for i in indices {
            let f = param_unit(i).to_file();
            let s_file = match *tol {
                Tolerance::Absolute(t) => t,
                Tolerance::Relative(r) => r * (param.base[i] * f).abs(),
            };
            if !(s_file > 0.0 && s_file.is_finite()) {
                return Err(CalibError::Bound(BoundError::NonPositivePrior {
                    pattern: set.describe().join(","),
                    name: param_name(i).to_string(),
                    value: s_file,
                }));
            }
            sigma[i] = Some(s_file / f);
        }
    }
    Ok(sigma
        .iter()
        .enumerate()
        .filter_map(|(i, s)| s.map(|sigma| Prior { param: i, sigma }))
        .collect())
}

/// Whether a parameter moved in the fit (identified or a gauge direction).
pub fn moves(role: ParamRole) -> bool {
    matches!(role, ParamRole::Identified | ParamRole::Gauge)
}
