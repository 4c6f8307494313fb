//! Simulation, calibration, planning and validation from Python, with the
//! command line's options and messages.

use crate::data::load;
use crate::robot::PyRobot;
use crate::{py_err, py_file_err};
use hexcal::calib::request::UnknownName;
use hexcal::calib::summary::Provenance;
use hexcal::calib::{
    calibrate as run_calibration, Calibration, CalibrationOptions, CalibrationRequest, RequestError,
};
use hexcal::io::method_file::{method_by_name_or_file, method_to_toml, MethodChoiceError};
use hexcal::method::MethodSpec;
use hexcal::report::{html, validation};
use hexcal::robot::Pose;
use hexcal::sensors::{Device, NoiseModel, SigmaOverrides};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use std::path::PathBuf;

/// A method by name or method file, with the command line's message.
pub(crate) fn method(value: &str) -> PyResult<MethodSpec> {
    method_by_name_or_file(value).map_err(|e| match e {
        MethodChoiceError::File(f) => py_file_err(f),
        e => py_err(format!("method: {e}")),
    })
}

/// The text of a built-in method as a method file (`hexcal method show`).
#[pyfunction]
pub fn method_toml(name: &str) -> PyResult<String> {
    Ok(method_to_toml(&method(name)?))
}

/// The sensor-noise options shared by `simulate` and `calibrate`.
#[derive(Default, FromPyObject)]
#[pyo3(from_item_all)]
pub struct Sigmas {
    device: Option<String>,
    leg: Option<f64>,
    encoder: Option<f64>,
    device_sigma: Option<f64>,
    point: Option<f64>,
}

impl Sigmas {
    /// The overrides, the device by its name.
    fn overrides(&self) -> PyResult<SigmaOverrides> {
        let device = match &self.device {
            None => None,
            Some(name) => Some(
                [Device::Cmm, Device::LaserTracker, Device::Mocap]
                    .into_iter()
                    .find(|d| d.name() == name)
                    .ok_or_else(|| {
                        py_err(format!(
                            "device: expected \"cmm\", \"laser-tracker\" or \"mocap\", found \"{name}\""
                        ))
                    })?,
            ),
        };
        Ok(SigmaOverrides {
            device,
            leg: self.leg,
            encoder: self.encoder,
            device_point: self.device_sigma,
            point: self.point,
        })
    }

    /// Apply the overrides (mm, deg); zero only when `allow_zero`.
    fn apply(&self, n: &mut NoiseModel, allow_zero: bool) -> PyResult<()> {
        self.overrides()?
            .apply(n, allow_zero)
            .map_err(|e| py_err(format!("{}: {e}", sigma_keyword(e.which))))
    }
}

/// The keyword of a standard deviation.
fn sigma_keyword(which: hexcal::sensors::Sigma) -> &'static str {
    use hexcal::sensors::Sigma;
    match which {
        Sigma::Leg => "sigma_leg",
        Sigma::Encoder => "sigma_encoder",
        Sigma::DevicePoint => "sigma_device",
        Sigma::Point => "sigma_point",
    }
}

/// `(N, 6)` file rows as poses.
pub(crate) fn poses_of(a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Pose>> {
    let rows = crate::kin::rows6(a, "poses")?;
    if let Some(k) = rows.iter().position(|r| r.iter().any(|x| !x.is_finite())) {
        return Err(py_err(format!("poses: row {k} is not finite")));
    }
    Ok(rows.iter().map(Pose::from_file_row).collect())
}

/// Column names, rows, and the indices of the poses replaced on locks.
type SimulatedTable<'py> = (Vec<String>, Bound<'py, PyArray2<f64>>, Vec<usize>);

/// Names and a square matrix.
type NamedMatrix<'py> = (Vec<String>, Bound<'py, PyArray2<f64>>);

/// Simulated measurements of `robot` (the actual robot) at `poses`:
/// `(column names, rows (N, columns), indices of replaced poses)`.
#[pyfunction]
#[pyo3(signature = (robot, poses, method = None, noise = "paper", seed = 1, per_experiment = 8, sigmas = None))]
pub fn simulate<'py>(
    py: Python<'py>,
    robot: &PyRobot,
    poses: PyReadonlyArray2<'py, f64>,
    method: Option<&str>,
    noise: &str,
    seed: u64,
    per_experiment: usize,
    sigmas: Option<Sigmas>,
) -> PyResult<SimulatedTable<'py>> {
    let spec = method.map(self::method).transpose()?;
    let device = spec
        .as_ref()
        .map_or(hexcal::method::DeviceKind::Pose, |s| s.device);
    let mut n = match noise {
        "paper" => NoiseModel::for_device(device),
        "none" => NoiseModel::none(),
        other => {
            return Err(py_err(format!(
                "noise: expected \"paper\" or \"none\", found \"{other}\""
            )))
        }
    };
    sigmas.unwrap_or_default().apply(&mut n, true)?;
    let poses = poses_of(&poses)?;
    let m = hexcal::sim::Measuring {
        method: spec.as_ref(),
        noise: n,
        seed,
        per_experiment,
        format: hexcal::io::table::PoseFormat::default(),
    };
    let t = py
        .detach(|| hexcal::sim::measurement_table(&robot.robot, &poses, &m))
        .map_err(py_err)?;
    let (rows, cols) = (t.rows.len(), t.header.len());
    let flat: Vec<f64> = t.rows.into_iter().flatten().collect();
    let a = Array2::from_shape_vec((rows, cols), flat).map_err(py_err)?;
    Ok((t.header, a.into_pyarray(py), t.replaced))
}

/// `count` reachable poses drawn uniformly in the workspace box (`hexcal poses`).
#[pyfunction]
#[pyo3(signature = (robot, count, seed = 1))]
pub fn random_poses<'py>(
    py: Python<'py>,
    robot: &PyRobot,
    count: usize,
    seed: u64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let kin = hexcal::kinematics::Kinematics::new(&robot.robot);
    let poses = hexcal::sim::random_poses(
        &kin,
        &robot.robot.workspace,
        count,
        &mut hexcal::sim::rng(seed),
    )
    .map_err(py_err)?;
    crate::kin::array(py, poses.iter().map(Pose::to_file_row).collect())
}

/// The options of `calibrate`, as keyword arguments.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub struct CalibrateArgs {
    method: String,
    route: String,
    free: Vec<String>,
    fix: Vec<String>,
    ujoint_defects: bool,
    weights: String,
    sigmas: Sigmas,
    reject: Option<f64>,
    loss: Option<String>,
    loss_scale: f64,
    max_reject: f64,
    prior: Option<PathBuf>,
    max_s2: f64,
    max_change: f64,
    max_iterations: usize,
    restarts: usize,
    seed: u64,
}

/// A name parsed by its `FromStr`, the error naming the keyword.
fn parse<T: std::str::FromStr<Err = UnknownName>>(keyword: &str, value: &str) -> PyResult<T> {
    value.parse().map_err(|e| py_err(format!("{keyword}: {e}")))
}

/// The request of `a` (the CLI's `ProblemArgs`, as keyword arguments).
fn request(a: &CalibrateArgs) -> PyResult<CalibrationRequest> {
    let mut r = CalibrationRequest::new(method(&a.method)?);
    r.route = parse("route", &a.route)?;
    r.fix = a.fix.clone();
    r.free = a.free.clone();
    r.ujoint_defects = a.ujoint_defects;
    r.weights = parse("weights", &a.weights)?;
    r.sigmas = a.sigmas.overrides()?;
    r.reject = a.reject;
    r.loss = a.loss.as_deref().map(|l| parse("loss", l)).transpose()?;
    r.loss_scale = a.loss_scale;
    r.max_reject = a.max_reject;
    r.prior = a.prior.clone();
    r.max_s2 = a.max_s2;
    r.max_change = a.max_change;
    r.max_iterations = Some(a.max_iterations);
    r.restarts = a.restarts;
    r.seed = a.seed;
    Ok(r)
}

/// A request error with the keyword's name.
fn request_error(e: RequestError) -> PyErr {
    use hexcal::calib::RequestOption as O;
    let keyword = |o: O| match o {
        O::LossScale => "loss_scale",
        O::Reject => "reject",
        O::MaxReject => "max_reject",
        O::MaxS2 => "max_s2",
        O::MaxChange => "max_change",
        O::Fix => "fix",
        O::Free => "free",
    };
    let prefix = match &e {
        RequestError::NotPositive { option, .. }
        | RequestError::NotFraction { option, .. }
        | RequestError::Pattern { option, .. } => keyword(*option),
        RequestError::Sigma(s) => sigma_keyword(s.which),
        RequestError::RejectAndLoss => return py_err("reject and loss exclude each other"),
        RequestError::Prior(_) => "prior",
    };
    match e {
        RequestError::Prior(f) => py_file_err(f),
        e => py_err(format!("{prefix}: {e}")),
    }
}

/// The calibration options of `a` for `robot`.
fn options(robot: &hexcal::robot::Robot, a: &CalibrateArgs) -> PyResult<CalibrationOptions> {
    request(a)?.options(robot).map_err(request_error)
}

/// The word a unit enum serialises to (`snake_case`, as in the report).
fn word<T: serde::Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        other => format!("{other:?}"),
    }
}

/// The result of a calibration.
#[pyclass(name = "Calibration", module = "hexcal._native", frozen)]
pub struct PyCalibration {
    cal: Calibration,
    nominal: hexcal::robot::Robot,
    provenance: Provenance,
    data_warnings: Vec<String>,
}

#[pymethods]
impl PyCalibration {
    /// The calibrated robot.
    #[getter]
    fn robot(&self) -> PyRobot {
        PyRobot::new(self.cal.robot.clone())
    }

    /// Every named parameter's calibrated value (file units).
    #[getter]
    fn params(&self) -> Vec<(String, f64)> {
        let p = &self.cal.parameters;
        p.iter().map(|p| (p.name.clone(), p.value)).collect()
    }

    /// The standard deviation of every identified parameter (file units).
    #[getter]
    fn std(&self) -> Vec<(String, f64)> {
        let p = self.cal.parameters.iter().filter(|p| p.identified());
        p.map(|p| (p.name.clone(), p.std)).collect()
    }

    /// The rank at the solution.
    #[getter]
    fn rank(&self) -> usize {
        self.cal.observability.rank
    }

    /// The residual variance factor.
    #[getter]
    fn s2(&self) -> f64 {
        self.cal.s2
    }

    /// The verdict's name: "trusted", "untrusted" or "rank_deficient".
    #[getter]
    fn status(&self) -> String {
        word(&self.cal.verdict())
    }

    /// The run id of the calibrated robot file's `[calibration]` record.
    #[getter]
    fn run_id(&self) -> String {
        let c = self.cal.robot.calibration.as_ref();
        c.and_then(|c| c.run_id.clone()).unwrap_or_default()
    }

    /// The notes: `(kind, parameter, message)`.
    #[getter]
    fn notes(&self) -> Vec<(String, Option<String>, String)> {
        let n = self.cal.notes.iter();
        n.map(|n| (word(&n.kind), n.parameter.clone(), n.message.clone()))
            .collect()
    }

    /// The failed gates: `(message, likely causes)`.
    #[getter]
    fn gate_warnings(&self) -> Vec<(String, Vec<String>)> {
        let w = self.cal.warnings.iter();
        w.map(|w| {
            (
                w.message.clone(),
                w.likely_causes.iter().map(word).collect(),
            )
        })
        .collect()
    }

    /// The JSON report (`hexcal calibrate --report`) as text.
    fn report_json(&self) -> PyResult<String> {
        let accuracy = hexcal::design::accuracy::calibration_accuracy(&self.nominal, &self.cal)
            .map_err(py_err)?;
        Ok(hexcal::report::calibration_json(
            &self.cal.summary(&self.provenance),
            Some(&accuracy),
        ))
    }

    /// The terminal table (`hexcal calibrate`'s output).
    fn table(&self) -> String {
        hexcal::report::terminal::calibration(&self.cal.summary(&self.provenance))
    }

    /// The labels of the unknowns of the fit.
    #[getter]
    fn unknowns(&self) -> Vec<String> {
        self.cal.coordinates.clone()
    }

    /// `(names, matrix)` of the covariance of the parameters that move, or
    /// `None` when singular.
    fn covariance_parts<'py>(&self, py: Python<'py>) -> PyResult<Option<NamedMatrix<'py>>> {
        let Some(c) = &self.cal.covariance else {
            return Ok(None);
        };
        let n = c.names.len();
        let a = Array2::from_shape_fn((n, n), |(i, j)| c.matrix[(i, j)]);
        Ok(Some((c.names.clone(), a.into_pyarray(py))))
    }

    /// Unweighted residuals per configuration `(N, rows)` (NaN where a
    /// configuration has fewer rows).
    fn residual_array<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let r = &self.cal.residuals;
        let m = r.iter().map(Vec::len).max().unwrap_or(0);
        let a = Array2::from_shape_fn((r.len(), m), |(k, j)| *r[k].get(j).unwrap_or(&f64::NAN));
        Ok(a.into_pyarray(py))
    }

    /// Warnings of the data reader (unknown columns, ...).
    #[getter]
    fn data_warnings(&self) -> Vec<String> {
        self.data_warnings.clone()
    }

    /// Write the HTML report (`hexcal calibrate --html`).
    fn to_html(&self, path: PathBuf) -> PyResult<()> {
        let summary = self.cal.summary(&self.provenance);
        let accuracy = hexcal::design::accuracy::calibration_accuracy(&self.nominal, &self.cal)
            .map_err(py_err)?;
        let page = html::calibration_page(
            &self.nominal,
            &self.cal.robot,
            &self.cal.method.name,
            &self.provenance.data,
            &summary,
            Some(&accuracy),
        );
        hexcal::io::atomic::write_atomic(&path, page.as_bytes()).map_err(py_file_err)
    }
}

type Columns<'py> = Option<Vec<(String, PyReadonlyArray1<'py, f64>)>>;

/// Calibrate `robot` on measurement data (a file path, or columns).
#[pyfunction]
#[pyo3(signature = (robot, args, path = None, columns = None, units = None, angles = None, euler = None))]
pub fn calibrate(
    py: Python<'_>,
    robot: &PyRobot,
    args: CalibrateArgs,
    path: Option<PathBuf>,
    columns: Columns<'_>,
    units: Option<&str>,
    angles: Option<&str>,
    euler: Option<&str>,
) -> PyResult<PyCalibration> {
    let label = path
        .as_ref()
        .map_or(crate::data::COLUMNS_LABEL.to_string(), |p| {
            p.display().to_string()
        });
    let o = options(&robot.robot, &args)?;
    let data = load(&robot.robot, path, columns, units, angles, euler)?;
    let data_warnings = data.warnings.clone();
    let nominal = robot.robot.clone();
    let cal = py
        .detach(|| run_calibration(&nominal, &data, &o))
        .map_err(py_err)?;
    Ok(PyCalibration {
        cal,
        nominal,
        provenance: Provenance {
            seed: args.seed,
            robot: "<hexcal.Robot>".into(),
            data: label,
        },
        data_warnings,
    })
}

/// The observability of the method of `args` for `robot` (`hexcal
/// observe`), at the robot file's parameters: on measurement data (a path
/// or columns), or without them on `count` drawn reachable configurations
/// with exact readings (`per_experiment` to a lock, seed `seed`). The JSON
/// report of `hexcal observe --report`, as text.
#[pyfunction]
#[pyo3(signature = (robot, args, path = None, columns = None, units = None, angles = None, euler = None, count = 60, per_experiment = 8, seed = 1))]
#[allow(clippy::too_many_arguments)]
pub fn observe(
    py: Python<'_>,
    robot: &PyRobot,
    args: CalibrateArgs,
    path: Option<PathBuf>,
    columns: Columns<'_>,
    units: Option<&str>,
    angles: Option<&str>,
    euler: Option<&str>,
    count: usize,
    per_experiment: usize,
    seed: u64,
) -> PyResult<String> {
    use hexcal::calib::summary::ObservabilityReport;
    use hexcal::design::observe::{observe_table, DrawOptions};
    let o = options(&robot.robot, &args)?;
    let r = &robot.robot;
    let (obs, labels) = if path.is_none() && columns.is_none() {
        let draw = DrawOptions {
            count,
            per_experiment,
            seed,
        };
        let t = py.detach(|| observe_table(r, &o, &draw)).map_err(py_err)?;
        (t.observability, t.labels)
    } else {
        let data = load(r, path, columns, units, angles, euler)?;
        py.detach(|| hexcal::calib::observe(r, &data, &o))
            .map_err(py_err)?
    };
    let rep = ObservabilityReport::new(&obs, &labels);
    let j = hexcal::report::ObserveReport::new(&o.method, &labels, rep);
    Ok(hexcal::report::json_text(&j))
}

/// Planned poses `(count, 6)` for `method` (`hexcal plan`): DETMAX, then
/// with `criterion` "i" or "g" the test-pose exchange over `at` (the
/// workspace grid of `grid` points per axis when `None`) in `frame`.
#[pyfunction]
#[pyo3(signature = (robot, method, count, candidates = 10000, seed = 1, margin = 2.0, angle_margin = 0.5, criterion = "d", at = None, grid = 5, frame = "base"))]
#[allow(clippy::too_many_arguments)]
pub fn plan<'py>(
    py: Python<'py>,
    robot: &PyRobot,
    method: &str,
    count: usize,
    candidates: usize,
    seed: u64,
    margin: f64,
    angle_margin: f64,
    criterion: &str,
    at: Option<numpy::PyReadonlyArray2<'py, f64>>,
    grid: usize,
    frame: &str,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    use hexcal::design::criteria::Criterion;
    for (name, v) in [("margin", margin), ("angle_margin", angle_margin)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(py_err(format!(
                "{name}: expected a finite number >= 0, found {v}"
            )));
        }
    }
    let calib = CalibrationOptions::for_spec(self::method(method)?);
    let mut o = hexcal::design::plan::PlanOptions::new(calib, count);
    o.candidates = candidates;
    o.seed = seed;
    o.stroke_margin = margin / 100.0;
    o.angle_margin = angle_margin.to_radians();
    let r = &robot.robot;
    o.criterion = match criterion {
        "d" => Criterion::D,
        "i" => Criterion::I,
        "g" => Criterion::G,
        other => {
            return Err(py_err(format!(
                "criterion: expected \"d\", \"i\" or \"g\", found \"{other}\""
            )))
        }
    };
    o.frame = crate::tracker::frame_of(frame)?;
    o.at = match &at {
        Some(a) => poses_of(a)?,
        None => hexcal::design::predict::grid(r, grid),
    };
    let p = py
        .detach(|| hexcal::design::plan::plan(r, &o, &mut |_| {}))
        .map_err(py_err)?;
    crate::kin::array(py, p.poses.iter().map(Pose::to_file_row).collect())
}

/// The validation report (`hexcal validate --report`) as JSON text; with
/// a `points` method, on reflector data (`validate --method`).
#[pyfunction]
#[pyo3(signature = (nominal, calibrated, reidentify_targets, path = None, columns = None, units = None, angles = None, euler = None, method = None))]
#[allow(clippy::too_many_arguments)]
pub fn validate(
    py: Python<'_>,
    nominal: &PyRobot,
    calibrated: &PyRobot,
    reidentify_targets: bool,
    path: Option<PathBuf>,
    columns: Columns<'_>,
    units: Option<&str>,
    angles: Option<&str>,
    euler: Option<&str>,
    method: Option<&str>,
) -> PyResult<String> {
    let data = load(&nominal.robot, path, columns, units, angles, euler)?;
    let (n, c) = (&nominal.robot, &calibrated.robot);
    let spec = method.map(self::method).transpose()?;
    if let Some(spec) = spec.filter(|s| s.device == hexcal::method::DeviceKind::Points) {
        return py
            .detach(|| crate::tracker::validate_points(n, c, &data, &spec, reidentify_targets));
    }
    let weights = reidentify_targets.then_some(Some(NoiseModel::paper()));
    let (carried, reidentified) = py
        .detach(|| hexcal::validate::comparisons(n, c, &data, weights))
        .map_err(py_err)?;
    let mut report = serde_json::json!({
        "format": "hexcal-report/1",
        "command": "validate",
        "carried_over": validation::comparison_report(&carried, "carried over"),
    });
    if let Some(re) = &reidentified {
        report["targets_reidentified"] =
            serde_json::to_value(validation::comparison_report(re, "re-identified"))
                .map_err(py_err)?;
    }
    Ok(hexcal::report::json_text(&report))
}
