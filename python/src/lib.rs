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
mod tracker;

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

/// A file error as Python users expect it: a file that is not there
/// raises `hexcal.HexcalFileNotFoundError` (a `FileNotFoundError`), any
/// other failure of the operating system `hexcal.HexcalOSError` (an
/// `OSError`), both also `HexcalError`s; errors of content raise
/// `HexcalError` naming the file, line and column.
pub(crate) fn py_file_err(e: hexcal::io::FileError) -> PyErr {
    use hexcal::io::FileError;
    let (path, source) = match &e {
        FileError::Read { path, source } | FileError::Write { path, source } => (path, source),
        _ => return py_err(e),
    };
    let class = if source.kind() == std::io::ErrorKind::NotFound {
        "HexcalFileNotFoundError"
    } else {
        "HexcalOSError"
    };
    Python::attach(|py| {
        let made = py
            .import("hexcal")
            .and_then(|m| m.getattr(class))
            .and_then(|c| {
                c.call1((
                    source.raw_os_error().unwrap_or(0),
                    format!("{e}"),
                    path.clone(),
                ))
            });
        match made {
            Ok(v) => PyErr::from_value(v),
            Err(err) => err,
        }
    })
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
    m.add_function(wrap_pyfunction!(calib::observe, m)?)?;
    m.add_function(wrap_pyfunction!(calib::plan, m)?)?;
    m.add_function(wrap_pyfunction!(calib::validate, m)?)?;
    m.add_function(wrap_pyfunction!(calib::method_toml, m)?)?;
    m.add_function(wrap_pyfunction!(tracker::join, m)?)?;
    m.add_function(wrap_pyfunction!(tracker::predict, m)?)?;
    Ok(())
}
