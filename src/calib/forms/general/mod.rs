//! The general formulation: any measured / constrained / free table as an
//! output-error (errors-in-variables) problem. Each configuration's
//! platform pose is an unknown; every measured quantity is a residual
//! whitened by its sensor's noise ([`rows`]); a constrained joint adds the
//! residual `q_ij(X_k) - c_e` with one lock value per experiment. The poses
//! and lock values are fitted with the parameters held ([`fit`]), then
//! eliminated by Schur complements in the normal equations
//! ([`crate::calib::normal`]): the maximum-likelihood estimate, at a cost
//! linear in the number of configurations.

mod data;
mod fit;
mod rows;

pub use data::{experiments, DataError};

use super::{EvalError, Experiments, Formulation, RowInfo, Weighting};
use crate::calib::blocks::{ConfigWork, Eval};
use crate::calib::model::CalibModel;
use crate::io::table::Dataset;
use crate::method::{DeviceKind, JointStatus, MethodSpec};
use crate::robot::Pose;
use nalgebra::Vector3;
use std::sync::Mutex;

/// What one row (or row group) of a configuration measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RowKind {
    /// Leg sensor of leg `i`.
    Leg(usize),
    /// Encoder `j` (0: q1, 1: q2) of leg `i`.
    Encoder(usize, usize),
    /// Constrained joint `joint` of leg `leg`, lock value `slot`.
    Lock {
        leg: usize,
        joint: usize,
        slot: usize,
    },
    /// The device's pose reading (6 rows).
    DevicePose,
    /// Target point `j`'s reading (3 rows).
    Point(usize),
}

/// The solved per-configuration unknowns of one unit (a configuration, or
/// an experiment's configurations and lock values), with the stamp of the
/// parameters they were solved at.
#[derive(Clone, Debug, Default)]
struct UnitState {
    stamp: u64,
    /// The pose of a unit of one configuration, held inline (no allocation
    /// per configuration).
    single: Option<Pose>,
    /// The poses of an experiment's configurations.
    poses: Vec<Pose>,
    locks: Vec<f64>,
}

/// The general formulation over a data set.
pub struct General<'a> {
    kinds: Vec<RowKind>,
    leg_used: [bool; 6],
    /// Whether a row of leg `i` needs its angles `q_i1, q_i2` (an encoder
    /// or an angle lock); the others need only `q_i3`.
    angles_used: [bool; 6],
    legs: &'a [[f64; 6]],
    phi: &'a [[[f64; 2]; 6]],
    device: &'a [Pose],
    points: &'a [Vector3<f64>],
    point_count: usize,
    device_kind: DeviceKind,
    experiments: Option<Experiments>,
    /// Unit of each configuration, and its position in the unit.
    unit_of: Vec<(usize, usize)>,
    cache: Vec<Mutex<UnitState>>,
    /// Leg-sensor standard deviation in mm (`gain * sigma`), per leg.
    sigma_leg: [f64; 6],
    sigma_encoder: f64,
    sigma_point: f64,
    device_position_sigma: f64,
    device_rotation_inv_sigma: Vector3<f64>,
    home: Pose,
}

impl<'a> General<'a> {
    /// The formulation of table `spec` over `data` for a robot with
    /// `points` target points; `home` starts the pose fits that have no
    /// better guess. Unweighted (`weights` `None`): residuals in mm and rad.
    pub fn new(
        spec: &MethodSpec,
        data: &'a Dataset,
        weights: Option<Weighting>,
        points: usize,
        home: Pose,
    ) -> Result<General<'a>, DataError> {
        data::check(spec, data, points)?;
        let experiments = data::experiments(spec, data)?;
        let kinds = row_kinds(spec, points);
        let leg_used =
            std::array::from_fn(|i| spec.joints[i].iter().any(|s| *s != JointStatus::Free));
        let angles_used =
            std::array::from_fn(|i| spec.joints[i][..2].iter().any(|s| *s != JointStatus::Free));
        let unit_of = units(&experiments, data.len());
        let n_units = experiments.as_ref().map_or(data.len(), |e| e.groups.len());
        let (sigma_leg, sigma_encoder, sigma_point, pos, rot) = sigmas(weights.as_ref());
        Ok(General {
            kinds,
            leg_used,
            angles_used,
            legs: data.legs.as_deref().unwrap_or(&[]),
            phi: data.encoders.as_deref().unwrap_or(&[]),
            device: data.device.as_deref().unwrap_or(&[]),
            points: data.points.as_deref().unwrap_or(&[]),
            point_count: data.point_count,
            device_kind: spec.device,
            experiments,
            unit_of,
            cache: (0..n_units)
                .map(|_| Mutex::new(UnitState::default()))
                .collect(),
            sigma_leg,
            sigma_encoder,
            sigma_point,
            device_position_sigma: pos,
            device_rotation_inv_sigma: rot,
            home,
        })
    }
}

/// The rows of every configuration, in order.
fn row_kinds(spec: &MethodSpec, points: usize) -> Vec<RowKind> {
    let mut kinds = Vec::new();
    for i in 0..6 {
        if spec.joint(i, 2) == JointStatus::Measured {
            kinds.push(RowKind::Leg(i));
        }
    }
    for i in 0..6 {
        for j in 0..2 {
            if spec.joint(i, j) == JointStatus::Measured {
                kinds.push(RowKind::Encoder(i, j));
            }
        }
    }
    match spec.device {
        DeviceKind::Pose => kinds.push(RowKind::DevicePose),
        DeviceKind::Points => kinds.extend((0..points).map(RowKind::Point)),
        DeviceKind::None => {}
    }
    for (slot, (leg, joint)) in spec.constrained().into_iter().enumerate() {
        kinds.push(RowKind::Lock { leg, joint, slot });
    }
    kinds
}

/// Unit and position in the unit of every configuration.
fn units(experiments: &Option<Experiments>, n: usize) -> Vec<(usize, usize)> {
    match experiments {
        None => (0..n).map(|k| (k, 0)).collect(),
        Some(e) => {
            let mut out = vec![(0, 0); n];
            for (u, g) in e.groups.iter().enumerate() {
                for (pos, &k) in g.iter().enumerate() {
                    out[k] = (u, pos);
                }
            }
            out
        }
    }
}

type Sigmas = ([f64; 6], f64, f64, f64, Vector3<f64>);

/// Standard deviations of every row (1 when unweighted): legs in mm
/// (`gain * sigma`, gains at the reference parameters), encoders, points,
/// device position, and the device rotation's inverse sigmas about `b0`.
fn sigmas(weights: Option<&Weighting>) -> Sigmas {
    match weights {
        None => ([1.0; 6], 1.0, 1.0, 1.0, Vector3::repeat(1.0)),
        Some(w) => {
            let d = w.device;
            (
                std::array::from_fn(|i| w.noise.leg * w.reference.legs[i].gain.abs()),
                w.noise.encoder,
                w.noise.point,
                d.position.sqrt(),
                Vector3::from(d.rotation).map(|v| 1.0 / v.sqrt()),
            )
        }
    }
}

impl General<'_> {
    /// Whether target point `j` was seen in configuration `k` (an empty
    /// cell reads as NaN: that configuration has no rows for it).
    fn seen(&self, k: usize, j: usize) -> bool {
        self.points[k * self.point_count + j].x.is_finite()
    }

    /// The rows of configuration `k` at a given pose and lock values (no
    /// pose fit): what the fit and the finite-difference tests evaluate.
    pub fn rows_at(
        &self,
        model: &CalibModel,
        k: usize,
        pose: &Pose,
        locks: &[f64],
        work: &mut ConfigWork,
        mode: Eval,
    ) -> Result<(), EvalError> {
        self.rows(model, k, pose, locks, work, mode)
            .map_err(|f| f.at(k))
    }

    /// The fitted pose of configuration `k` and its lock values at the
    /// parameters of `model`.
    pub fn fitted(&self, model: &CalibModel, k: usize) -> Result<(Pose, Vec<f64>), EvalError> {
        self.solved(model, k, &mut ConfigWork::default(), Eval::Residuals)
            .map(|f| (f.pose, f.locks))
            .map_err(|f| f.at(k))
    }
}

impl Formulation for General<'_> {
    fn configs(&self) -> usize {
        self.unit_of.len()
    }

    fn rows(&self) -> Vec<RowInfo> {
        let row = |label: String, leg: Option<usize>, unit| RowInfo { label, leg, unit };
        let mut out = Vec::new();
        for kind in &self.kinds {
            match *kind {
                RowKind::Leg(i) => out.push(row(format!("L{}", i + 1), Some(i + 1), "mm")),
                RowKind::Encoder(i, j) => {
                    out.push(row(format!("phi{}.{}", i + 1, j + 1), Some(i + 1), "rad"))
                }
                RowKind::Lock { leg, joint, .. } => out.push(row(
                    format!("lock leg{}.q{}", leg + 1, joint + 1),
                    Some(leg + 1),
                    if joint == 2 { "mm" } else { "rad" },
                )),
                RowKind::DevicePose => {
                    for c in ["x", "y", "z"] {
                        out.push(row(c.to_string(), None, "mm"));
                    }
                    for c in ["wx", "wy", "wz"] {
                        out.push(row(c.to_string(), None, "rad"));
                    }
                }
                RowKind::Point(j) => {
                    for c in ["x", "y", "z"] {
                        out.push(row(format!("p{}.{c}", j + 1), None, "mm"));
                    }
                }
            }
        }
        out
    }

    fn eliminated_per_config(&self) -> usize {
        6 // the platform pose
    }

    fn experiments(&self) -> Option<&Experiments> {
        self.experiments.as_ref()
    }

    fn eval(
        &self,
        model: &CalibModel,
        k: usize,
        work: &mut ConfigWork,
        mode: Eval,
    ) -> Result<(), EvalError> {
        let fit = self.solved(model, k, work, mode).map_err(|f| f.at(k))?;
        if fit.rows_ready {
            return Ok(());
        }
        self.rows(model, k, &fit.pose, &fit.locks, work, mode)
            .map_err(|f| f.at(k))
    }
}
