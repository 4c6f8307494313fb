//! The result from the stages' outputs: the calibrated robot, every named
//! parameter with its status and standard deviation, every configuration.

use super::gauge::ParamRole;
use super::identifiability::Identifiability;
use super::options::CalibrationOptions;
use super::result::{Calibration, ParamFlag, ParamStatus, ParameterResult, PoseReport, Restart};
use super::setup::{moves, Setup};
use super::solve::Solved;
use super::uncertainty::{self, Uncertainty};
use crate::io::table::Dataset;
use crate::params::{param_info, param_name, param_unit, Geometry, ParamKind};
use crate::robot::Robot;

/// The outputs of the stages, for the result.
pub struct Stages {
    pub ident: Identifiability,
    pub solved: Solved,
    pub unc: Uncertainty,
    pub restarts: Vec<Restart>,
}

/// Every named parameter's result.
fn parameter_results(
    setup: &Setup,
    ident: &Identifiability,
    unc: &Uncertainty,
    pv: &[f64],
    weighted: bool,
    noise_free: bool,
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
            let std = match var {
                Some(v) if !noise_free => (v * unc.s2).sqrt() * f,
                _ => 0.0,
            };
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

pub fn assemble(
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
    // Noise-free data: every residual is zero, and so is every standard
    // deviation (s^2 is 0 up to rounding, where the covariance may not
    // even be computable).
    let noise_free = matches!(
        solved.report.termination,
        super::lm::Termination::ZeroResidual
    );
    let parameters =
        parameter_results(setup, &ident, &unc, &pv, opts.weights.is_some(), noise_free);
    let covariance = uncertainty::named_covariance(setup, &ident.active, &unc, unc.s2);
    let covariance_model = opts
        .weights
        .and_then(|_| uncertainty::named_covariance(setup, &ident.active, &unc, 1.0));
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
        verdict: None,
        exit_status: None,
        gates: Vec::new(),
        run_id: Some(run_id(robot, data, opts)),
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
        robust_scale: solved.robust_scale,
        reject_limit: solved.reject_limit,
        lm: solved.report,
        warnings: Vec::new(),
        notes: Vec::new(),
        covariance,
        covariance_model,
    }
}

/// Write the gates' verdict into the calibrated robot's record.
pub fn record_verdict(cal: &mut Calibration) {
    let verdict = cal.verdict();
    let gates: Vec<String> = cal
        .warnings
        .iter()
        .map(|w| w.gate.name().to_string())
        .collect();
    if let Some(rec) = cal.robot.calibration.as_mut() {
        rec.verdict = Some(verdict.word().to_string());
        rec.exit_status = Some(verdict.exit_status());
        rec.gates = gates;
    }
}

/// FNV-1a, 64 bits (over bytes, and over whole words for readings): a
/// stable digest (the standard library's hasher may
/// change between Rust releases; a run id must not).
struct Fnv(u64);

impl Fnv {
    fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }

    fn bytes(&mut self, b: &[u8]) {
        for x in b {
            self.0 ^= u64::from(*x);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }

    /// Words at a time (a large file's readings hash in milliseconds),
    /// with a shift after each multiply so that a high bit (a sign) also
    /// reaches the low ones.
    fn words(&mut self, v: &[u64]) {
        for x in v {
            self.0 ^= x;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
            self.0 ^= self.0 >> 29;
        }
    }
}

/// A deterministic id of a calibration's inputs: the start robot, the
/// data's readings, the options and hexcal's version (never a time or a
/// random number, so that outputs stay reproducible to the byte).
pub fn run_id(robot: &Robot, data: &Dataset, opts: &CalibrationOptions) -> String {
    let mut h = Fnv::new();
    h.bytes(env!("CARGO_PKG_VERSION").as_bytes());
    h.bytes(crate::io::robot_file::robot_to_toml(robot).as_bytes());
    h.bytes(format!("{opts:?}").as_bytes());
    let mut row = Vec::new();
    for k in 0..data.len() {
        data.row_bits(k, &mut row);
        h.words(&row);
    }
    for ids in [&data.experiment, &data.pose_id].into_iter().flatten() {
        for i in ids {
            h.bytes(&i.to_le_bytes());
        }
    }
    format!("{:016x}", h.0)
}
