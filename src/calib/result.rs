//! The result of one calibration ([`Calibration`]) and its parts: every
//! named parameter with its status, the restarts, every configuration.
//! Stages below fill it; the gates read it and the summary renders it.

use super::analysis::{Dependency, Observability};
use super::forms::RowInfo;
use super::gauge::ParamRole;
use super::lm::{LmReport, Termination};
use super::normal::PoseStatus;
use super::options::Route;
use super::uncertainty::{self, PriorReport};
use super::verdict::{GateWarning, Note, Verdict};
use crate::method::MethodSpec;
use crate::params::ParamKind;
use crate::robot::Robot;
use crate::sensors::NoiseModel;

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
    /// The robust scale of the normalised residuals (with an outlier
    /// policy): `--reject K` and `--loss-scale S` are in its units.
    pub robust_scale: Option<f64>,
    /// Rejection stopped at `--max-reject`: the number allowed.
    pub reject_limit: Option<usize>,
    /// What each prior did.
    pub priors: Vec<PriorReport>,
    /// Reasons not to trust the result (empty: every gate passed).
    pub warnings: Vec<GateWarning>,
    /// Remarks that are no reason for distrust (large corrections on a
    /// good fit, noise-free data, unknowns the method holds).
    pub notes: Vec<Note>,
    /// Covariance of the parameters that move (file units), when regular:
    /// `s^2 (J^T J)^-1`.
    pub covariance: Option<uncertainty::ParamCovariance>,
    /// The same from the noise model alone, `(J^T J)^-1` (weighted
    /// calibrations only).
    pub covariance_model: Option<uncertainty::ParamCovariance>,
}

impl Calibration {
    /// Whether the result can be trusted, from the failed gates.
    pub fn verdict(&self) -> Verdict {
        Verdict::of(&self.warnings)
    }
}
