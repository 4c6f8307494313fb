//! What one calibration is asked to do: the method's table, the route,
//! the unknowns, the weights, the solver's and the gates' settings
//! ([`CalibrationOptions`]). Below every stage: the stages read it, none
//! defines it.

use super::lm::{self, LmOptions};
use super::robust::Loss;
use crate::method::{Method, MethodSpec};
use crate::params::{ParamSet, Tolerance};
use crate::sensors::NoiseModel;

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
    /// Largest fraction of the configurations `Reject` may remove
    /// (`--max-reject`, default 0.2); beyond it the result is untrusted.
    pub max_reject: f64,
    /// Gaussian priors: parameters and their design tolerance.
    pub priors: Vec<(ParamSet, Tolerance)>,
    /// Hard bounds: parameters and `[min, max]` (file units).
    pub bounds: Vec<(ParamSet, [f64; 2])>,
    /// Thresholds of the sanity gates.
    pub gates: GateOptions,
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
            weights: Some(NoiseModel::for_device(method.device)),
            method,
            route: Route::Auto,
            ujoint_defects: true,
            fix: ParamSet::new(),
            free: ParamSet::new(),
            lm: LmOptions {
                zero_cost_per_residual: lm::ZERO_COST_PER_RESIDUAL,
                ..LmOptions::default()
            },
            restarts: 0,
            seed: 1,
            min_poses: None,
            outliers: OutlierPolicy::None,
            max_reject: 0.2,
            priors: Vec::new(),
            bounds: Vec::new(),
            gates: GateOptions::default(),
        }
    }
}

/// How outlying configurations are treated.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OutlierPolicy {
    /// Ordinary least squares.
    None,
    /// Reject, one at a time, the configuration with the largest
    /// normalised residual while it exceeds this many robust scales (the
    /// median normalised residual, about 1 sigma on clean data).
    Reject(f64),
    /// Down-weight every configuration by a robust loss (IRLS) whose scale
    /// is in robust scales.
    Robust(Loss),
}

/// Thresholds of the gates.
#[derive(Clone, Debug)]
pub struct GateOptions {
    /// Largest accepted `s^2` of a weighted fit (`--max-s2`).
    pub max_s2: f64,
    /// Change of a parameter, in design tolerances, beyond which it is
    /// noted as a large correction.
    pub max_change: f64,
    /// Design tolerances (the robot file's `[tolerance]`); parameters
    /// without one use their prior, else the default of
    /// [`default_tolerance`].
    pub tolerances: Vec<(ParamSet, Tolerance)>,
    /// Fraction of configurations with a leg outside its stroke at the
    /// start above which the start is said to be wrong.
    pub stroke_fraction: f64,
}

impl Default for GateOptions {
    fn default() -> Self {
        GateOptions {
            max_s2: 25.0,
            max_change: 10.0,
            tolerances: Vec::new(),
            stroke_fraction: 0.5,
        }
    }
}
