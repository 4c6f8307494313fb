//! `hexcal._native`: the Python bindings of hexcal, with numpy arrays in
//! and out. The pure-Python package `hexcal` wraps it (pandas frames,
//! labelled covariance) and is what users import.

// Binding functions mirror the Python keyword signatures one to one.
#![allow(clippy::too_many_arguments)]

use pyo3::prelude::*;

mod calib;
mod data;
mod kin;
mod robot;

pyo3::create_exception!(
    _native,
    HexcalError,
    pyo3::exceptions::PyValueError,
    "An error of hexcal, with the same one-line message as the command line."
);

/// A hexcal error as a Python exception.
pub(crate) fn py_err(e: impl std::fmt::Display) -> PyErr {
    HexcalError::new_err(e.to_string())
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("HexcalError", m.py().get_type::<HexcalError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<robot::PyRobot>()?;
    m.add_class::<calib::PyCalibration>()?;
    m.add_function(wrap_pyfunction!(calib::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(calib::random_poses, m)?)?;
    m.add_function(wrap_pyfunction!(calib::calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(calib::plan, m)?)?;
    m.add_function(wrap_pyfunction!(calib::validate, m)?)?;
    m.add_function(wrap_pyfunction!(calib::method_toml, m)?)?;
    Ok(())
}
