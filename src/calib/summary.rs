//! Stage 4, summary: one [`CalibrationSummary`] of a calibration. The JSON
//! report (`hexcal-report/1`) is its serialisation; the terminal table and
//! the HTML page render it, and compute nothing of their own.

use super::analysis::Observability;
use super::forms::RowInfo;
use super::gauge::ParamRole;
use super::lm::Termination;
use super::options::Route;
use super::result::{Calibration, ParamFlag, ParamStatus, Restart};
use super::uncertainty::PriorReport;
use crate::method::{JointStatus, Specification};
use crate::params::ParamKind;
use serde::{Serialize, Serializer};

/// Singular values shown on each side of the rank cut.
pub const AROUND_CUT: usize = 3;

fn finite_or_null<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    if x.is_finite() {
        s.serialize_f64(*x)
    } else {
        s.serialize_none()
    }
}

fn option_finite_or_null<S: Serializer>(x: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match x {
        Some(v) => finite_or_null(v, s),
        None => s.serialize_none(),
    }
}

/// Where a report's inputs came from.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Provenance {
    /// Seed of the random steps.
    pub seed: u64,
    /// Robot file.
    pub robot: String,
    /// Data file.
    pub data: String,
}

/// A singular value near the rank cut.
#[derive(Clone, Debug, Serialize)]
pub struct SingularValue {
    /// 1-based index.
    pub index: usize,
    /// Value relative to the largest.
    pub value: f64,
    /// Whether it is above the cut.
    pub kept: bool,
}

/// One unknown a dependent one is tied to.
#[derive(Clone, Debug, Serialize)]
pub struct Tie {
    /// The unknown's label.
    pub parameter: String,
    /// Coefficient of the scaled column combination.
    pub coefficient: f64,
}

/// An unknown the data cannot identify.
#[derive(Clone, Debug, Serialize)]
pub struct NotIdentifiable {
    /// The unknown's label.
    pub parameter: String,
    /// The unknowns it is tied to (empty: it has no effect on the residuals).
    pub tied_to: Vec<Tie>,
    /// Why.
    pub why: super::analysis::Why,
    /// Why, in words.
    pub reason: &'static str,
}

/// The observability part of a report.
#[derive(Clone, Debug, Serialize)]
pub struct ObservabilityReport {
    /// Unknowns analysed.
    pub parameters: usize,
    /// Numerical rank.
    pub rank: usize,
    /// Residual count.
    pub residuals: usize,
    /// Singular values on each side of the cut.
    pub singular_values_around_cut: Vec<SingularValue>,
    /// All scaled singular values, largest first, relative to the largest.
    pub singular_values: Vec<f64>,
    /// Condition number of the kept unknowns (null when infinite).
    #[serde(serialize_with = "finite_or_null")]
    pub condition_number: f64,
    /// Borm-Menq index O1.
    pub borm_menq_o1: f64,
    /// Nahvi-Hollerbach index O4.
    pub noise_amplification_o4: f64,
    /// The unknowns the data cannot identify, with their groups.
    pub not_identifiable: Vec<NotIdentifiable>,
}

impl ObservabilityReport {
    /// The report of an analysis whose unknowns have `labels`.
    pub fn new(obs: &Observability, labels: &[String]) -> ObservabilityReport {
        let lo = obs.rank.saturating_sub(AROUND_CUT);
        let hi = (obs.rank + AROUND_CUT).min(obs.singular_values.len());
        ObservabilityReport {
            parameters: obs.parameters,
            rank: obs.rank,
            residuals: obs.residuals,
            singular_values_around_cut: (lo..hi)
                .map(|k| SingularValue {
                    index: k + 1,
                    value: obs.singular_values[k],
                    kept: k < obs.rank,
                })
                .collect(),
            singular_values: obs.singular_values.clone(),
            condition_number: obs.condition_number,
            borm_menq_o1: obs.borm_menq_o1,
            noise_amplification_o4: obs.noise_amplification_o4,
            not_identifiable: not_identifiable(&obs.dependent, labels),
        }
    }
}

/// Dependencies as labelled groups.
fn not_identifiable(
    deps: &[super::analysis::Dependency],
    labels: &[String],
) -> Vec<NotIdentifiable> {
    deps.iter()
        .map(|d| NotIdentifiable {
            why: d.why,
            reason: d.why.text(),
            parameter: labels[d.coordinate].clone(),
            tied_to: d
                .tied_to
                .iter()
                .map(|(c, w)| Tie {
                    parameter: labels[*c].clone(),
                    coefficient: *w,
                })
                .collect(),
        })
        .collect()
}

/// The method's measured / constrained / free table in a report.
#[derive(Clone, Debug, Serialize)]
pub struct SpecificationReport {
    /// Legs 0..6, joints q1..q6.
    pub joints: [[JointStatus; 6]; 7],
    /// How to read `joints`.
    pub legs: &'static str,
    /// Free joint variables per configuration.
    pub free_per_pose: usize,
}

impl From<&Specification> for SpecificationReport {
    fn from(s: &Specification) -> SpecificationReport {
        SpecificationReport {
            joints: s.joints,
            legs: "0 (measurement chain) to 6; joints q1..q6 each measured, constrained or free",
            free_per_pose: s.free_per_pose(),
        }
    }
}

/// The noise model of the weights in a report.
#[derive(Clone, Debug, Serialize)]
#[serde(untagged)]
pub enum WeightsReport {
    /// Unweighted.
    None(&'static str),
    /// The sensor standard deviations.
    Noise {
        /// Leg sensor (mm).
        leg_mm: f64,
        /// Encoders (deg).
        encoder_deg: f64,
        /// Pose device, per target-point coordinate (mm).
        device_point_mm: f64,
        /// Radius of the pose device's three-point target (mm).
        device_radius_mm: f64,
        /// Position-only device, per coordinate (mm).
        point_mm: f64,
        /// The device preset the device values came from (`cmm`,
        /// `laser-tracker`, `mocap`), if any.
        #[serde(skip_serializing_if = "Option::is_none")]
        device: Option<&'static str>,
        /// The method's device: which device values the weights use.
        #[serde(skip)]
        measures: crate::method::DeviceKind,
    },
}

impl WeightsReport {
    /// The weights in words, for the terminal and HTML reports.
    pub fn describe(&self) -> String {
        match self {
            WeightsReport::None(_) => "none (residuals in mm)".to_string(),
            WeightsReport::Noise {
                leg_mm,
                encoder_deg,
                device_point_mm,
                point_mm,
                device,
                measures,
                ..
            } => {
                use crate::method::DeviceKind;
                let preset = device.map_or(String::new(), |d| format!(", {d} preset"));
                let dev = match measures {
                    DeviceKind::Pose => {
                        format!("; pose device {device_point_mm} mm per target-point coordinate{preset}")
                    }
                    DeviceKind::Points => {
                        format!("; point device {point_mm} mm per coordinate{preset}")
                    }
                    DeviceKind::None => String::new(),
                };
                format!(
                    "sensor noise model (leg {leg_mm} in sensor units, mm at gain 1; encoder {encoder_deg} deg{dev})"
                )
            }
        }
    }
}

/// One named parameter in a report.
#[derive(Clone, Debug, Serialize)]
pub struct ParameterReport {
    /// Stable name.
    pub name: String,
    /// What it describes.
    pub kind: ParamKind,
    /// Unit.
    pub unit: &'static str,
    /// Robot-file value.
    pub nominal: f64,
    /// Calibrated value.
    pub value: f64,
    /// Standard deviation (null when not finite).
    #[serde(serialize_with = "finite_or_null")]
    pub std: f64,
    /// Standard deviation from the noise model alone.
    #[serde(serialize_with = "option_finite_or_null")]
    pub std_model: Option<f64>,
    /// `identified`, `fixed` or `dependent`.
    pub status: &'static str,
    /// `identified`, `gauge_fixed`, `held` or `dependent`.
    pub param_status: ParamStatus,
    /// How it took part.
    pub role: ParamRole,
    /// A remark in words, if any.
    pub flag: Option<&'static str>,
    /// The remark's kind.
    pub flag_kind: Option<ParamFlag>,
}

impl ParamFlag {
    /// The remark in words.
    pub fn text(self) -> &'static str {
        match self {
            ParamFlag::StdExceedsChange => "standard deviation exceeds the change from nominal: the data do not resolve the change",
            ParamFlag::SignUndetermined => "determined only up to its sign: the readings are even in it (free first U-joint axis)",
        }
    }

    /// The remark in a few words, for tables.
    pub fn short(self) -> &'static str {
        match self {
            ParamFlag::StdExceedsChange => "std exceeds the change",
            ParamFlag::SignUndetermined => "sign undetermined",
        }
    }
}

/// A correlated pair.
#[derive(Clone, Debug, Serialize)]
pub struct CorrelationReport {
    /// First unknown.
    pub a: String,
    /// Second unknown.
    pub b: String,
    /// Correlation coefficient.
    pub r: f64,
}

/// One configuration in a report.
#[derive(Clone, Debug, Serialize)]
pub struct ConfigurationReport<'a> {
    /// 1-based number.
    pub index: usize,
    /// Line in the data file.
    pub line: usize,
    /// `used`, `downweighted` or `rejected`.
    pub status: &'static str,
    /// Weight in the final fit.
    pub weight: f64,
    /// Normalised residual (null when not computable).
    #[serde(serialize_with = "finite_or_null")]
    pub normalised_residual: f64,
    /// Unweighted residuals.
    pub residuals_mm: &'a [f64],
}

/// Everything a calibration report shows.
#[derive(Clone, Debug, Serialize)]
pub struct CalibrationSummary<'a> {
    /// `hexcal-report/1`.
    pub format: &'static str,
    /// `calibrate`.
    pub command: &'static str,
    /// Method name (`m1`, `m2`, `m2-distance`, `m3`, or `file`).
    pub method: String,
    /// The method's own name (the paper's for the built-ins).
    pub method_paper: String,
    /// Closed-form route or general formulation.
    pub route: Route,
    /// The method's table.
    pub specification: SpecificationReport,
    /// Seed.
    pub seed: u64,
    /// Robot file.
    pub robot: String,
    /// Data file.
    pub data: String,
    /// Configurations.
    pub poses: usize,
    /// Residuals in use.
    pub residual_count: usize,
    /// Weights.
    pub weights: WeightsReport,
    /// Why the solver stopped.
    pub termination: Termination,
    /// Whether it converged.
    pub converged: bool,
    /// Accepted steps.
    pub iterations: usize,
    /// Final cost.
    pub cost: f64,
    /// Cost at the start and after every accepted step.
    pub cost_history: &'a [f64],
    /// RMS of the unweighted residuals.
    pub rms_residual_mm: f64,
    /// Residual variance factor.
    #[serde(serialize_with = "finite_or_null")]
    pub s2: f64,
    /// Rank at the solution.
    pub rank: usize,
    /// Identified unknowns.
    pub identified: usize,
    /// Unknowns analysed.
    pub unknowns: usize,
    /// Observability at the solution.
    pub observability: ObservabilityReport,
    /// Rank at the start.
    pub rank_at_start: usize,
    /// Unknowns held at the start.
    pub held_at_start: Vec<String>,
    /// Unknowns held at the start, with the groups they are tied to.
    pub not_identifiable_at_start: Vec<NotIdentifiable>,
    /// Every named parameter.
    pub parameters: Vec<ParameterReport>,
    /// Most correlated pairs.
    pub correlations: Vec<CorrelationReport>,
    /// Covariance of the parameters that move, `s^2 (J^T J)^-1` in file
    /// units (`names`, `matrix` as rows); null when singular.
    pub covariance: Option<&'a super::uncertainty::ParamCovariance>,
    /// The same from the noise model alone, `(J^T J)^-1`; null when
    /// singular or unweighted.
    pub covariance_model: Option<&'a super::uncertainty::ParamCovariance>,
    /// What each row of a configuration's residuals is.
    pub residual_rows: &'a [RowInfo],
    /// Per configuration, the unweighted residuals.
    pub residuals_mm: &'a [Vec<f64>],
    /// Restarts.
    pub restarts: &'a [Restart],
    /// Every configuration.
    pub configurations: Vec<ConfigurationReport<'a>>,
    /// What each prior did.
    pub priors: &'a [PriorReport],
    /// Reasons not to trust the result: empty when every gate passed.
    pub warnings: &'a [super::verdict::GateWarning],
    /// Remarks that are no reason for distrust.
    pub notes: &'a [super::verdict::Note],
    /// The robust scale of the normalised residuals, with an outlier
    /// policy (`--reject K` and `--loss-scale S` are in its units).
    pub robust_scale: Option<f64>,
    /// Whether the result can be trusted.
    pub verdict: super::verdict::Verdict,
    /// The exit status of `hexcal calibrate`.
    pub exit_status: i32,
    /// Deterministic id of the inputs, options and hexcal's version (the
    /// calibrated robot file's `[calibration] run_id`).
    pub run_id: String,
}

impl Calibration {
    /// The summary of this calibration for reports.
    pub fn summary(&self, provenance: &Provenance) -> CalibrationSummary<'_> {
        let spec = self.method.specification();
        let labels = &self.coordinates;
        CalibrationSummary {
            format: "hexcal-report/1",
            command: "calibrate",
            method: self.method.cli_name().to_string(),
            method_paper: self.method.name.clone(),
            route: self.route,
            specification: (&spec).into(),
            seed: provenance.seed,
            robot: provenance.robot.clone(),
            data: provenance.data.clone(),
            poses: self.residuals.len(),
            residual_count: self.residual_count,
            weights: match self.weights {
                None => WeightsReport::None("none (residuals in mm)"),
                Some(n) => WeightsReport::Noise {
                    leg_mm: n.leg,
                    encoder_deg: n.encoder.to_degrees(),
                    device_point_mm: n.device_point,
                    device_radius_mm: n.device_radius,
                    point_mm: n.point,
                    device: n.device.map(|d| d.name()),
                    measures: self.method.device,
                },
            },
            termination: self.lm.termination.clone(),
            converged: self.lm.termination.converged(),
            iterations: self.lm.iterations,
            cost: self.lm.cost,
            cost_history: &self.lm.cost_history,
            rms_residual_mm: self.rms_mm,
            s2: self.s2,
            rank: self.observability.rank,
            identified: self.identified,
            unknowns: labels.len(),
            observability: ObservabilityReport::new(&self.observability, labels),
            rank_at_start: self.start_rank,
            held_at_start: self
                .start_dependent
                .iter()
                .map(|d| labels[d.coordinate].clone())
                .collect(),
            not_identifiable_at_start: not_identifiable(&self.start_dependent, labels),
            parameters: self.parameters.iter().map(parameter_report).collect(),
            covariance: self.covariance.as_ref(),
            covariance_model: self.covariance_model.as_ref(),
            correlations: self
                .correlations
                .iter()
                .map(|(a, b, r)| CorrelationReport {
                    a: a.clone(),
                    b: b.clone(),
                    r: *r,
                })
                .collect(),
            residual_rows: &self.rows,
            residuals_mm: &self.residuals,
            restarts: &self.restarts,
            configurations: self
                .poses
                .iter()
                .zip(&self.residuals)
                .map(|(p, r)| ConfigurationReport {
                    index: p.index,
                    line: p.line,
                    status: p.status.name(),
                    weight: p.weight(),
                    normalised_residual: p.normalised_residual,
                    residuals_mm: r,
                })
                .collect(),
            priors: &self.priors,
            warnings: &self.warnings,
            notes: &self.notes,
            robust_scale: self.robust_scale,
            verdict: self.verdict(),
            exit_status: self.verdict().exit_status(),
            run_id: self
                .robot
                .calibration
                .as_ref()
                .and_then(|c| c.run_id.clone())
                .unwrap_or_default(),
        }
    }
}

fn parameter_report(p: &super::result::ParameterResult) -> ParameterReport {
    ParameterReport {
        name: p.name.clone(),
        kind: p.kind,
        unit: p.unit,
        nominal: p.nominal,
        value: p.value,
        std: p.std,
        std_model: p.std_model,
        status: match p.status {
            ParamStatus::Dependent => "dependent",
            ParamStatus::Identified => "identified",
            ParamStatus::GaugeFixed | ParamStatus::Held => "fixed",
        },
        param_status: p.status,
        role: p.role,
        flag: p.flag.map(ParamFlag::text),
        flag_kind: p.flag,
    }
}

impl CalibrationSummary<'_> {
    /// The configurations whose status is not `used`.
    pub fn outlying(&self) -> impl Iterator<Item = &ConfigurationReport<'_>> {
        self.configurations.iter().filter(|c| c.status != "used")
    }

    /// The parameters that moved.
    pub fn identified_parameters(&self) -> impl Iterator<Item = &ParameterReport> {
        self.parameters
            .iter()
            .filter(|p| p.param_status == ParamStatus::Identified)
    }

    /// How many rows of a configuration belong to leg 1 (the plot groups
    /// residuals per leg by this count; 1 when rows are not per leg).
    pub fn rows_per_leg(&self) -> usize {
        self.residual_rows
            .iter()
            .filter(|r| r.leg == Some(1))
            .count()
            .max(1)
    }
}
