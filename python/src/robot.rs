//! `hexcal.Robot`: a robot file in memory, its parameters, IK and FK.

use crate::{py_err, py_file_err};
use hexcal::io::robot_file::{parse_robot, read_robot, robot_to_toml};
use hexcal::params::{param_unit, Geometry};
use hexcal::robot::Robot;
use numpy::{PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// A Gough-Stewart platform: geometry, joint limits, workspace box, sensor
/// maps, priors and tolerances, as in a robot file (`hexcal-robot/1`).
#[pyclass(name = "Robot", module = "hexcal._native", frozen)]
#[derive(Clone)]
pub struct PyRobot {
    pub robot: Robot,
}

impl PyRobot {
    pub fn new(robot: Robot) -> PyRobot {
        PyRobot { robot }
    }
}

#[pymethods]
impl PyRobot {
    /// Read a robot file (TOML, `hexcal-robot/1`).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<PyRobot> {
        read_robot(&path).map(PyRobot::new).map_err(py_file_err)
    }

    /// The built-in example robot (the paper's proportions).
    #[staticmethod]
    fn example() -> PyRobot {
        PyRobot::new(hexcal::robot::example_robot())
    }

    /// A robot from the text of a robot file; `label` names it in errors.
    #[staticmethod]
    #[pyo3(signature = (text, label = "<robot>"))]
    fn from_toml(text: &str, label: &str) -> PyResult<PyRobot> {
        parse_robot(text, label).map(PyRobot::new).map_err(py_err)
    }

    /// The robot file's text.
    fn to_toml(&self) -> String {
        robot_to_toml(&self.robot)
    }

    /// Write the robot file (atomically; an existing file is replaced).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        let text = format!(
            "# written by hexcal (Python)\n{}",
            robot_to_toml(&self.robot)
        );
        hexcal::io::atomic::write_atomic(&path, text.as_bytes()).map_err(py_file_err)
    }

    /// The robot's name.
    #[getter]
    fn name(&self) -> String {
        self.robot.name.clone()
    }

    /// Every named parameter (`a1.x`, `ra1.ax`, `l1`, `gain1`, `a0.x`,
    /// `t1.x`, ...) in file units (mm, deg, 1), in the documented order.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let space = self.robot.geometry.space();
        for (i, v) in self.robot.geometry.to_vector().iter().enumerate() {
            d.set_item(&space.names()[i], v * param_unit(i).to_file())?;
        }
        Ok(d)
    }

    /// A copy with some parameters changed (`{"a1.x": 201.5, ...}`, file units).
    fn with_params(&self, values: std::collections::HashMap<String, f64>) -> PyResult<PyRobot> {
        let space = self.robot.geometry.space();
        let mut v = self.robot.geometry.to_vector();
        for (name, x) in &values {
            let i = space
                .index(name)
                .ok_or_else(|| py_err(format!("unknown parameter '{name}'")))?;
            if !x.is_finite() {
                return Err(py_err(format!("parameter '{name}': {x} is not finite")));
            }
            v[i] = x / param_unit(i).to_file();
        }
        let mut robot = self.robot.clone();
        robot.geometry = Geometry::from_vector(&v);
        Ok(PyRobot::new(robot))
    }

    /// The home pose as x, y, z (mm), rz, ry, rx (deg).
    #[getter]
    fn home(&self) -> [f64; 6] {
        self.robot.workspace.home().to_file_row()
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot('{}', {} target point(s), home z = {} mm)",
            self.robot.name,
            self.robot.geometry.target.points.len(),
            self.robot.workspace.home().p.z
        )
    }

    /// Inverse kinematics of poses `(N, 6)` (x, y, z, rz, ry, rx in mm and
    /// deg): the leg readings `(N, 6)` the sensors report (through the
    /// robot's sensor maps), as `hexcal ik` writes them.
    #[pyo3(signature = (poses, errors = "raise"))]
    fn _ik<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArray2<'py, f64>,
        errors: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let nan = crate::kin::nan_errors(errors)?;
        let poses = crate::kin::rows6(&poses, "poses")?;
        let robot = &self.robot;
        let out = py
            .detach(|| crate::kin::ik(robot, &poses, nan))
            .map_err(py_err)?;
        crate::kin::array(py, out)
    }

    /// Forward kinematics (Newton) of leg readings `(N, 6)`: poses `(N, 6)`.
    #[pyo3(signature = (legs, starts = None, track = false, errors = "raise", threads = None))]
    fn _fk<'py>(
        &self,
        py: Python<'py>,
        legs: PyReadonlyArray2<'py, f64>,
        starts: Option<PyReadonlyArray2<'py, f64>>,
        track: bool,
        errors: &str,
        threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let job = crate::kin::FkJob {
            legs: crate::kin::rows6(&legs, "legs")?,
            starts: starts.map(|s| crate::kin::rows6(&s, "start")).transpose()?,
            track,
            nan: crate::kin::nan_errors(errors)?,
        };
        let robot = &self.robot;
        let out = py
            .detach(|| {
                let run = || crate::kin::fk(robot, &job);
                match threads {
                    Some(t) => hexcal::parallel::with_threads(t, run),
                    None => run(),
                }
            })
            .map_err(py_err)?;
        crate::kin::array(py, out)
    }

    /// Every real forward-kinematics solution of each row of leg readings
    /// `(N, 6)`: per row a dict of `poses` `(n, 6)`, `det_sign`, `newton`,
    /// `within_limits` (per solution) and the counts `real`, `complex`,
    /// `at_infinity`, `singular`, `unclassified`, and `certified`, as
    /// `hexcal fk --all` writes them.
    #[pyo3(signature = (legs, starts = None))]
    fn _fk_all<'py>(
        &self,
        py: Python<'py>,
        legs: PyReadonlyArray2<'py, f64>,
        starts: Option<PyReadonlyArray2<'py, f64>>,
    ) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let legs = crate::kin::rows6(&legs, "legs")?;
        let starts = starts.map(|s| crate::kin::rows6(&s, "start")).transpose()?;
        let robot = &self.robot;
        let rows = py
            .detach(|| crate::kin::fk_all(robot, &legs, starts.as_deref()))
            .map_err(py_err)?;
        rows.iter()
            .map(|m| {
                let d = PyDict::new(py);
                let poses: Vec<[f64; 6]> =
                    m.solutions.iter().map(|s| s.pose.to_file_row()).collect();
                d.set_item("poses", crate::kin::array(py, poses)?)?;
                let signs: Vec<i8> = m.solutions.iter().map(|s| s.det_sign).collect();
                d.set_item("det_sign", signs)?;
                let newton: Vec<bool> = m.solutions.iter().map(|s| s.newton).collect();
                d.set_item("newton", newton)?;
                let limits: Vec<bool> = m.solutions.iter().map(|s| s.within_limits).collect();
                d.set_item("within_limits", limits)?;
                d.set_item("real", m.solutions.len())?;
                d.set_item("complex", m.complex)?;
                d.set_item("at_infinity", m.at_infinity)?;
                d.set_item("singular", m.singular)?;
                d.set_item("unclassified", m.unclassified)?;
                d.set_item("certified", m.certified)?;
                Ok(d)
            })
            .collect()
    }
}
