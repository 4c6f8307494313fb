//! The laser-tracker path from Python: `join` of a leg log and a tracker's
//! sightings (`hexcal join`), and validation on reflector data (`hexcal
//! validate --method` with a `points` device).

use crate::robot::PyRobot;
use crate::{py_err, py_file_err};
use hexcal::io::join::{join as join_files, JoinError, JoinOptions};
use hexcal::io::table::{Dataset, DecimalMark};
use hexcal::method::MethodSpec;
use hexcal::report::validation;
use hexcal::sensors::NoiseModel;
use pyo3::prelude::*;
use std::path::PathBuf;

/// The decimal mark of a keyword argument.
fn decimal(value: Option<&str>) -> PyResult<Option<DecimalMark>> {
    match value {
        None => Ok(None),
        Some("point") => Ok(Some(DecimalMark::Point)),
        Some("comma") => Ok(Some(DecimalMark::Comma)),
        Some(other) => Err(py_err(format!(
            "decimal: expected \"point\" or \"comma\", found \"{other}\""
        ))),
    }
}

/// The joined measurement file's text (`hexcal join`), also written to
/// `out` when given; `robot` fixes the number of reflectors.
#[pyfunction]
#[pyo3(signature = (legs, points, out = None, robot = None, allow_missing = false, units = None, decimal = None))]
pub fn join(
    py: Python<'_>,
    legs: PathBuf,
    points: PathBuf,
    out: Option<PathBuf>,
    robot: Option<&PyRobot>,
    allow_missing: bool,
    units: Option<&str>,
    decimal: Option<&str>,
) -> PyResult<String> {
    let mark = self::decimal(decimal)?;
    let mut point_opts = crate::data::read_options(units, None, None)?;
    point_opts.decimal = mark;
    let opts = JoinOptions {
        points: point_opts,
        legs: hexcal::io::table::ReadOptions {
            decimal: mark,
            ..Default::default()
        },
        allow_missing,
        points_expected: robot.map(|r| r.robot.geometry.target.points.len()),
    };
    if let Some(o) = &out {
        hexcal::io::atomic::check_not_input(o, &[("legs", &legs), ("points", &points)])
            .map_err(py_file_err)?;
    }
    let joined = py
        .detach(|| join_files(&legs, &points, &opts))
        .map_err(|e| match e {
            JoinError::File(f) => py_file_err(f),
            e => py_err(e),
        })?;
    if let Some(o) = &out {
        hexcal::io::atomic::write_atomic(o, joined.text.as_bytes()).map_err(py_file_err)?;
    }
    Ok(joined.text)
}

/// The reflector validation report (`validate --method` with a points
/// device) as JSON.
pub fn validate_points(
    nominal: &hexcal::robot::Robot,
    calibrated: &hexcal::robot::Robot,
    data: &Dataset,
    spec: &MethodSpec,
    reidentify: bool,
) -> PyResult<String> {
    let noise = Some(NoiseModel::for_device(spec.device));
    let pv =
        hexcal::validate::point_comparisons(nominal, calibrated, data, spec, noise, reidentify)
            .map_err(py_err)?;
    let mut report = serde_json::json!({
        "format": "hexcal-report/1",
        "command": "validate",
        "method": spec.name,
        "carried_over": validation::point_report(&pv.carried, "carried over"),
    });
    if let Some(re) = &pv.reidentified {
        report["targets_reidentified"] =
            serde_json::to_value(validation::point_report(re, "re-identified")).map_err(py_err)?;
    }
    Ok(hexcal::report::json_text(&report))
}

/// The predicted accuracy report (`hexcal predict --report`) as JSON:
/// for `method` at `poses` (rows `x, y, z, rz, ry, rx`) over `at` (the
/// workspace grid of `grid` points per axis when `None`).
#[pyfunction]
#[pyo3(signature = (robot, method, poses, at = None, grid = 5, frame = "base", tool = (0.0, 0.0, 0.0)))]
#[allow(clippy::too_many_arguments)]
pub fn predict<'py>(
    py: Python<'py>,
    robot: &PyRobot,
    method: &str,
    poses: numpy::PyReadonlyArray2<'py, f64>,
    at: Option<numpy::PyReadonlyArray2<'py, f64>>,
    grid: usize,
    frame: &str,
    tool: (f64, f64, f64),
) -> PyResult<String> {
    use hexcal::design::predict::{self as pr, PredictOptions};
    let frame = frame_of(frame)?;
    let spec = crate::calib::method(method)?;
    let calib = hexcal::calib::CalibrationOptions::for_spec(spec);
    let noise = calib.weights.expect("weighted by default");
    let r = &robot.robot;
    let planned = crate::calib::poses_of(&poses)?;
    let at = match &at {
        Some(a) => crate::calib::poses_of(a)?,
        None => pr::grid(r, grid),
    };
    let opts = PredictOptions {
        frame,
        tool: nalgebra::Vector3::new(tool.0, tool.1, tool.2),
        leg_sigma: noise.leg,
    };
    let result = py
        .detach(|| pr::predict_for(r, &pr::plan_covariance(r, &calib, &planned)?, &at, &opts))
        .map_err(py_err)?;
    Ok(hexcal::report::json_text(&pr::report(frame, &at, &result)))
}

/// A frame named `"base"`, `"device"` or `"target"`.
pub fn frame_of(frame: &str) -> PyResult<hexcal::design::predict::Frame> {
    use hexcal::design::predict::Frame;
    match frame {
        "base" => Ok(Frame::Base),
        "device" => Ok(Frame::Device),
        "target" => Ok(Frame::Target),
        other => Err(py_err(format!(
            "frame: expected \"base\", \"device\" or \"target\", found \"{other}\""
        ))),
    }
}
