//! Predicted pose accuracy before measuring: the covariance of the
//! parameters a calibration leaves (from the noise model, at the robot
//! file's parameters, for a method and planned poses), propagated through
//! the forward kinematics' derivative with respect to the parameters at
//! each evaluation pose. The leg readings are those the robot file gives
//! at the pose; the derivative is by central differences of Newton FK.
//!
//! `position_mm` is `sqrt(trace)` of the tool point's position covariance,
//! `orientation_deg` the same for the small-angle rotation vector.

use crate::calib::uncertainty::ParamCovariance;
use crate::calib::{calibrate, CalibError, CalibrationOptions, Verdict};
use crate::kinematics::fk::{newton, NewtonOptions};
use crate::kinematics::Kinematics;
use crate::params::{param_index, param_unit, Geometry};
use crate::robot::{Pose, Robot};
use crate::rotation::log_so3;
use nalgebra::{DMatrix, Matrix3, Vector3};

/// The frame a prediction is given in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Frame {
    /// The robot's base frame as its gauge fixes it: the controller's.
    Base,
    /// The measuring device's frame `a0`.
    Device,
    /// The measurement target's frame (`b0` on the platform) in the
    /// device's frame: the pose a pose device measures and `validate`
    /// compares (the tool point in the target's frame).
    Target,
}

/// Why no prediction could be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PredictError {
    /// A planned pose is not reachable (its readings cannot be simulated).
    #[error("planned pose {index}: not reachable: {reason}")]
    Unreachable {
        /// 1-based pose number.
        index: usize,
        /// Why.
        reason: String,
    },
    /// The calibration at the planned poses failed.
    #[error(transparent)]
    Calib(#[from] CalibError),
    /// A covariance names a parameter hexcal does not know.
    #[error("the covariance names '{0}', not a parameter of this robot")]
    UnknownParameter(String),
}

/// The parameters' covariance a plan leaves, or what it cannot identify.
#[derive(Clone, Debug)]
pub enum PlanCovariance {
    /// Every unknown identified: their covariance from the noise model.
    Bounded(ParamCovariance),
    /// Some unknowns are not identifiable: the error is unbounded.
    Unbounded(Vec<String>),
}

/// The covariance from the noise model of calibrating `robot` with
/// `calib` (method, weights, fixed and free parameters) at `poses`:
/// exact readings simulated at the robot file's parameters.
pub fn plan_covariance(
    robot: &Robot,
    calib: &CalibrationOptions,
    poses: &[Pose],
) -> Result<PlanCovariance, PredictError> {
    let kin = Kinematics::new(robot);
    let mut rng = crate::sim::rng(0);
    let noise = crate::sensors::NoiseModel::none();
    let samples = poses
        .iter()
        .enumerate()
        .map(|(k, p)| {
            crate::sim::simulate_pose(&kin, p, &noise, &mut rng).map_err(|e| {
                PredictError::Unreachable {
                    index: k + 1,
                    reason: e.to_string(),
                }
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let data = crate::sim::dataset(&samples, "planned poses");
    let mut calib = calib.clone();
    calib.min_poses = Some(1); // too few poses: unbounded, with the reason
    let (obs, labels) = crate::calib::observe(robot, &data, &calib)?;
    if obs.rank < obs.parameters {
        let names = obs
            .dependent
            .iter()
            .map(|d| labels[d.coordinate].clone())
            .collect();
        return Ok(PlanCovariance::Unbounded(names));
    }
    let cal = calibrate(robot, &data, &calib)?;
    if cal.verdict() == Verdict::RankDeficient {
        let summary = cal.summary(&Default::default());
        return Ok(PlanCovariance::Unbounded(summary.held_at_start.clone()));
    }
    match cal.covariance_model {
        Some(c) => Ok(PlanCovariance::Bounded(c)),
        None => Ok(PlanCovariance::Unbounded(Vec::new())),
    }
}

/// What to predict.
#[derive(Clone, Copy, Debug)]
pub struct PredictOptions {
    /// The frame of the prediction.
    pub frame: Frame,
    /// The tool point, platform frame (mm).
    pub tool: Vector3<f64>,
    /// Leg-sensor standard deviation at use time (reading units), for
    /// `with_sensor_noise`.
    pub leg_sigma: f64,
}

/// The predicted error at one pose.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PosePrediction {
    /// The pose `x, y, z, rz, ry, rx` (mm, deg).
    pub pose: [f64; 6],
    /// `sqrt(trace)` of the tool position's covariance (mm).
    pub position_mm: f64,
    /// `sqrt(trace)` of the rotation vector's covariance (deg).
    pub orientation_deg: f64,
    /// Standard deviations along the frame's x, y, z (mm).
    pub position_axes_mm: [f64; 3],
    /// RMS over the six legs of the standard deviation of the leg reading
    /// the model needs at the pose, times the gain (mm): what `validate`'s
    /// leg residuals show, without the device's own noise.
    pub leg_rms_mm: f64,
}

/// The derivatives of the tool position and rotation (6 rows) with
/// respect to the parameters (internal units) and the leg readings at
/// one pose.
pub(crate) struct Sensitivity {
    /// With respect to the parameters (6 x parameters).
    pub params: DMatrix<f64>,
    /// With respect to the leg readings (6 x 6).
    pub legs: DMatrix<f64>,
    /// The leg readings the model needs at the pose (fixed in the
    /// prediction's frame), times the gains, with respect to the
    /// parameters (6 x parameters, mm).
    pub lengths: DMatrix<f64>,
}

/// Central-difference steps: parameters (internal units: mm, rad, gain)
/// and leg readings.
const STEP: f64 = 1e-5;

/// The tool position and orientation at the FK pose of `legs`.
fn output(
    kin: &Kinematics,
    legs: &[f64; 6],
    start: &Pose,
    o: &PredictOptions,
) -> Option<(Vector3<f64>, Matrix3<f64>)> {
    let opts = NewtonOptions {
        tolerance: 1e-12,
        ..NewtonOptions::default()
    };
    let x = newton(kin, legs, start, &opts).ok()?.pose;
    let tool = x.p + x.r * o.tool;
    Some(match o.frame {
        Frame::Base => (tool, x.r),
        Frame::Device => (
            kin.a0.r.transpose() * (tool - kin.a0.p),
            kin.a0.r.transpose() * x.r,
        ),
        Frame::Target => {
            let y = kin.a0.inverse().compose(&x).compose(&kin.b0);
            (y.p + y.r * o.tool, y.r)
        }
    })
}

/// One column of a sensitivity: the central difference of two outputs.
fn difference(
    plus: (Vector3<f64>, Matrix3<f64>),
    minus: (Vector3<f64>, Matrix3<f64>),
    h: f64,
) -> [f64; 6] {
    let dp = (plus.0 - minus.0) / (2.0 * h);
    let dw = log_so3(&(plus.1 * minus.1.transpose())) / (2.0 * h);
    [dp.x, dp.y, dp.z, dw.x, dw.y, dw.z]
}

/// The robots with each covariance parameter moved by `+-STEP`.
fn perturbed(robot: &Robot, index: &[usize]) -> Vec<(Kinematics, Kinematics)> {
    let v = robot.geometry.to_vector();
    index
        .iter()
        .map(|&i| {
            let at = |d: f64| {
                let mut w = v.clone();
                w[i] += d;
                let mut r = robot.clone();
                r.geometry = Geometry::from_vector(&w);
                Kinematics::new(&r)
            };
            (at(STEP), at(-STEP))
        })
        .collect()
}

fn sensitivity(
    kin: &Kinematics,
    moved: &[(Kinematics, Kinematics)],
    pose: &Pose,
    o: &PredictOptions,
) -> Option<Sensitivity> {
    let legs = kin.readings(&kin.inverse(pose).ok()?).legs;
    let mut params = DMatrix::zeros(6, moved.len());
    for (j, (p, m)) in moved.iter().enumerate() {
        let col = difference(output(p, &legs, pose, o)?, output(m, &legs, pose, o)?, STEP);
        params.set_column(j, &nalgebra::DVector::from_row_slice(&col));
    }
    let mut dl = DMatrix::zeros(6, 6);
    for i in 0..6 {
        let (mut up, mut down) = (legs, legs);
        up[i] += STEP;
        down[i] -= STEP;
        let col = difference(
            output(kin, &up, pose, o)?,
            output(kin, &down, pose, o)?,
            STEP,
        );
        dl.set_column(i, &nalgebra::DVector::from_row_slice(&col));
    }
    let mut lengths = DMatrix::zeros(6, moved.len());
    for (j, (p, m)) in moved.iter().enumerate() {
        let (up, down) = (leg_lengths(kin, p, pose, o)?, leg_lengths(kin, m, pose, o)?);
        for i in 0..6 {
            lengths[(i, j)] = (up[i] - down[i]) / (2.0 * STEP);
        }
    }
    Some(Sensitivity {
        params,
        legs: dl,
        lengths,
    })
}

/// The leg readings robot `moved` needs at `pose` of robot `kin`, in mm
/// (times `kin`'s gains: `validate`'s leg residuals), the pose held in the
/// prediction's frame: the same base-frame pose, or the same pose of the
/// measurement target in the device's frame.
fn leg_lengths(
    kin: &Kinematics,
    moved: &Kinematics,
    pose: &Pose,
    o: &PredictOptions,
) -> Option<[f64; 6]> {
    let x = match o.frame {
        Frame::Base => *pose,
        Frame::Device | Frame::Target => {
            let seen = kin.a0.inverse().compose(pose).compose(&kin.b0);
            moved.a0.compose(&seen).compose(&moved.b0.inverse())
        }
    };
    let readings = moved.readings(&moved.inverse(&x).ok()?).legs;
    Some(std::array::from_fn(|i| kin.legs[i].gain * readings[i]))
}

/// The sensitivities at every pose of `at` with respect to the parameters
/// `index` (internal units) and the leg readings, on the threads; `None`
/// where a pose is out of reach or FK fails there.
pub(crate) fn sensitivities(
    robot: &Robot,
    index: &[usize],
    at: &[Pose],
    o: &PredictOptions,
) -> Vec<Option<Sensitivity>> {
    let kin = Kinematics::new(robot);
    let moved = perturbed(robot, index);
    let chunks = crate::parallel::chunks(at.len(), 16);
    crate::parallel::map_chunks(&chunks, |r| {
        r.map(|k| sensitivity(&kin, &moved, &at[k], o))
            .collect::<Vec<_>>()
    })
    .into_iter()
    .flatten()
    .collect()
}

/// A pose's prediction from its pose covariance `s` and the variances of
/// its six leg lengths.
fn of_covariance(pose: &Pose, s: &DMatrix<f64>, legs: &[f64; 6]) -> PosePrediction {
    let axes = [s[(0, 0)], s[(1, 1)], s[(2, 2)]].map(|v| v.max(0.0).sqrt());
    PosePrediction {
        leg_rms_mm: (legs.iter().sum::<f64>() / 6.0).max(0.0).sqrt(),
        pose: pose.to_file_row(),
        position_mm: (s[(0, 0)] + s[(1, 1)] + s[(2, 2)]).max(0.0).sqrt(),
        orientation_deg: (s[(3, 3)] + s[(4, 4)] + s[(5, 5)])
            .max(0.0)
            .sqrt()
            .to_degrees(),
        position_axes_mm: axes,
    }
}

/// The predictions at the evaluation poses.
#[derive(Clone, Debug)]
pub struct Predictions {
    /// From the parameters' covariance alone.
    pub calibration: Vec<PosePrediction>,
    /// With the legs' own noise at use time added.
    pub with_sensor_noise: Vec<PosePrediction>,
    /// Evaluation poses (0-based) not reachable, or where FK failed.
    pub unreachable: Vec<usize>,
}

/// The predictions at `at`.
pub fn predict(
    robot: &Robot,
    cov: &ParamCovariance,
    at: &[Pose],
    o: &PredictOptions,
) -> Result<Predictions, PredictError> {
    let index: Vec<usize> = cov
        .names
        .iter()
        .map(|n| param_index(n).ok_or_else(|| PredictError::UnknownParameter(n.clone())))
        .collect::<Result<_, _>>()?;
    // The covariance in internal units (deg -> rad).
    let f: Vec<f64> = index.iter().map(|&i| param_unit(i).to_file()).collect();
    let c = DMatrix::from_fn(index.len(), index.len(), |a, b| {
        cov.matrix[(a, b)] / (f[a] * f[b])
    });
    // Leg readings: independent, `leg_sigma` in reading units.
    let legs_var = DMatrix::from_diagonal_element(6, 6, o.leg_sigma * o.leg_sigma);
    // The leg sensors' noise in mm: the reading's sigma times the gain.
    let gains: [f64; 6] = std::array::from_fn(|i| robot.geometry.legs[i].gain);
    let results = sensitivities(robot, &index, at, o)
        .into_iter()
        .enumerate()
        .map(|(k, s)| {
            let s = s?;
            let sp = &s.params * &c * s.params.transpose();
            let sl = &s.legs * &legs_var * s.legs.transpose();
            let lp = &s.lengths * &c * s.lengths.transpose();
            let lv: [f64; 6] = std::array::from_fn(|i| lp[(i, i)]);
            let lw: [f64; 6] = std::array::from_fn(|i| lv[i] + (o.leg_sigma * gains[i]).powi(2));
            Some((
                of_covariance(&at[k], &sp, &lv),
                of_covariance(&at[k], &(sp + sl), &lw),
            ))
        });
    let (mut only, mut with, mut unreachable) = (Vec::new(), Vec::new(), Vec::new());
    for (k, r) in results.into_iter().enumerate() {
        match r {
            Some((a, b)) => {
                only.push(a);
                with.push(b);
            }
            None => unreachable.push(k),
        }
    }
    Ok(Predictions {
        calibration: only,
        with_sensor_noise: with,
        unreachable,
    })
}

/// The documented evaluation grid: `n` points per axis over the workspace
/// box's x, y and z (its rotations at their home values), `n^3` poses;
/// `n = 1` is the home pose.
pub fn grid(robot: &Robot, n: usize) -> Vec<Pose> {
    let ws = &robot.workspace;
    let at = |r: [f64; 2], k: usize| {
        if n <= 1 {
            0.5 * (r[0] + r[1])
        } else {
            r[0] + (r[1] - r[0]) * k as f64 / (n - 1) as f64
        }
    };
    let mut out = Vec::with_capacity(n * n * n);
    for i in 0..n.max(1) {
        for j in 0..n.max(1) {
            for k in 0..n.max(1) {
                let o = [
                    at(ws.xyz[0], i),
                    at(ws.xyz[1], j),
                    at(ws.xyz[2], k),
                    0.0,
                    0.0,
                    0.0,
                ];
                out.push(ws.pose_at(&o));
            }
        }
    }
    out
}

/// A plane of the workspace box through home: two of `x, y, z` over `n`
/// points each, the third and the rotations at their home values.
#[derive(Clone, Debug)]
pub struct Slice {
    /// The two axes varied (0 = x, 1 = y, 2 = z).
    pub axes: (usize, usize),
    /// The poses, the first axis varying slowest.
    pub poses: Vec<Pose>,
    /// The spacing of the grid along the two axes (mm).
    pub step: (f64, f64),
}

/// The three slices through home (x-y, x-z, y-z) of `n x n` poses each.
pub fn slices(robot: &Robot, n: usize) -> Vec<Slice> {
    let ws = &robot.workspace;
    let n = n.max(2);
    let at = |r: [f64; 2], k: usize| r[0] + (r[1] - r[0]) * k as f64 / (n - 1) as f64;
    [(0, 1), (0, 2), (1, 2)]
        .into_iter()
        .map(|(a, b)| {
            let mut poses = Vec::with_capacity(n * n);
            for i in 0..n {
                for j in 0..n {
                    let mut o = [0.0; 6];
                    o[a] = at(ws.xyz[a], i);
                    o[b] = at(ws.xyz[b], j);
                    poses.push(ws.pose_at(&o));
                }
            }
            let step = |k: usize| (ws.xyz[k][1] - ws.xyz[k][0]) / (n - 1) as f64;
            Slice {
                axes: (a, b),
                poses,
                step: (step(a), step(b)),
            }
        })
        .collect()
}

/// Mean, maximum and 95th percentile of a list of errors.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Maximum.
    pub max: f64,
    /// 95th percentile.
    pub p95: f64,
}

impl Spread {
    /// Of the errors `v`.
    pub fn of(v: &[f64]) -> Spread {
        let s = crate::validate::stats::Stats::of(v);
        Spread {
            mean: s.mean,
            max: s.max,
            p95: s.p95,
        }
    }
}

/// The JSON of a [`Spread`].
fn summary(v: &[f64]) -> serde_json::Value {
    serde_json::to_value(Spread::of(v)).expect("numbers serialise")
}

/// `points` and `summary` of a list of predictions.
fn block(points: &[PosePrediction]) -> serde_json::Value {
    let pos: Vec<f64> = points.iter().map(|p| p.position_mm).collect();
    let ori: Vec<f64> = points.iter().map(|p| p.orientation_deg).collect();
    let legs: Vec<f64> = points.iter().map(|p| p.leg_rms_mm).collect();
    serde_json::json!({
        "points": points,
        "summary": {
            "position_mm": summary(&pos),
            "orientation_deg": summary(&ori),
            "leg_rms_mm": summary(&legs),
        },
    })
}

/// A prediction, or why the error is unbounded.
#[derive(Clone, Debug)]
pub enum Predicted {
    /// The predictions at the evaluation poses.
    Bounded(Predictions),
    /// The parameters the plan cannot identify.
    Unbounded(Vec<String>),
}

/// The predictions at `at` for a plan's (or calibration's) covariance.
pub fn predict_for(
    robot: &Robot,
    cov: &PlanCovariance,
    at: &[Pose],
    o: &PredictOptions,
) -> Result<Predicted, PredictError> {
    Ok(match cov {
        PlanCovariance::Unbounded(names) => Predicted::Unbounded(names.clone()),
        PlanCovariance::Bounded(c) => Predicted::Bounded(predict(robot, c, at, o)?),
    })
}

/// The prediction report (`hexcal predict --report`, docs/formats.md):
/// bounded, or the evaluation poses with null errors and the parameters
/// a plan cannot identify.
pub fn report(frame: Frame, at: &[Pose], result: &Predicted) -> serde_json::Value {
    let mut r = serde_json::json!({
        "format": "hexcal-report/1",
        "command": "predict",
        "frame": frame,
        "evaluation_poses": at.len(),
    });
    match result {
        Predicted::Bounded(p) => {
            let b = block(&p.calibration);
            r["points"] = b["points"].clone();
            r["summary"] = b["summary"].clone();
            r["with_sensor_noise"] = block(&p.with_sensor_noise);
            r["unreachable"] =
                serde_json::json!(p.unreachable.iter().map(|k| k + 1).collect::<Vec<_>>());
        }
        Predicted::Unbounded(names) => {
            let points: Vec<serde_json::Value> = at
                .iter()
                .map(|p| serde_json::json!({"pose": p.to_file_row(), "position_mm": null, "orientation_deg": null, "position_axes_mm": null, "leg_rms_mm": null}))
                .collect();
            r["points"] = serde_json::json!(points);
            r["unbounded"] = serde_json::json!(names);
        }
    }
    r
}
