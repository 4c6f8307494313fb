//! Measurement data from Python: columns (a dict of arrays or a pandas
//! frame) read by the same reader as a measurement file, so that every
//! check and message is the command line's.

use crate::{py_err, py_file_err};
use hexcal::io::table::{
    parse_dataset_bytes, AngleUnit, CsvText, Dataset, EulerConvention, LengthUnit, ReadOptions,
};
use hexcal::robot::Robot;
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;
use std::path::PathBuf;

/// The label of data given as columns: line 2 of this "file" is row 0.
pub const COLUMNS_LABEL: &str = "data (columns; line 2 is row 0)";

/// Reading conventions from keyword arguments.
pub(crate) fn read_options(
    units: Option<&str>,
    angles: Option<&str>,
    euler: Option<&str>,
) -> PyResult<ReadOptions> {
    let parse = |what: &str, v: Option<&str>, ok: &str| -> PyResult<()> {
        Err(py_err(format!(
            "{what}: expected {ok}, found \"{}\"",
            v.unwrap_or_default()
        )))
    };
    let mut o = ReadOptions::default();
    if let Some(u) = units {
        o.units = LengthUnit::parse(u);
        if o.units.is_none() {
            parse("units", units, "mm, cm or m")?;
        }
    }
    if let Some(a) = angles {
        o.angles = AngleUnit::parse(a);
        if o.angles.is_none() {
            parse("angles", angles, "deg or rad")?;
        }
    }
    if let Some(e) = euler {
        o.euler = EulerConvention::parse(e);
        if o.euler.is_none() {
            parse("euler", euler, "zyx or xyz-fixed")?;
        }
    }
    Ok(o)
}

/// The CSV text of columns (integers written as integers).
fn columns_text(names: &[String], columns: &[Vec<f64>]) -> PyResult<String> {
    let n = columns.first().map_or(0, |c| c.len());
    if let Some((name, c)) = names.iter().zip(columns).find(|(_, c)| c.len() != n) {
        return Err(py_err(format!(
            "data: column '{name}' has {} rows, the first column {n}",
            c.len()
        )));
    }
    let mut t = CsvText::new(None);
    t.header(names);
    let mut row = vec![0.0; names.len()];
    for k in 0..n {
        for (j, c) in columns.iter().enumerate() {
            row[j] = c[k];
        }
        t.row(&row);
    }
    Ok(t.finish())
}

/// A data set from a file path or columns (exactly one), read with the
/// conventions of the keyword arguments, its sensor maps applied.
pub fn load(
    robot: &Robot,
    path: Option<PathBuf>,
    columns: Option<Vec<(String, PyReadonlyArray1<'_, f64>)>>,
    units: Option<&str>,
    angles: Option<&str>,
    euler: Option<&str>,
) -> PyResult<Dataset> {
    let opts = read_options(units, angles, euler)?;
    dataset(robot, DataSource::from_py(path, columns)?, &opts)
}

/// A data set from columns, or from a measurement file at `path`.
fn dataset(robot: &Robot, source: DataSource, opts: &ReadOptions) -> PyResult<Dataset> {
    let mut data = match source {
        DataSource::Path(p) => {
            hexcal::io::table::read_dataset_with(&p, opts).map_err(py_file_err)?
        }
        DataSource::Columns(names, columns) => {
            let text = columns_text(&names, &columns)?;
            parse_dataset_bytes(text.as_bytes(), COLUMNS_LABEL, opts).map_err(py_err)?
        }
    };
    data.apply_sensor_maps(&robot.setup.sensors);
    Ok(data)
}

/// Where measurement data comes from.
enum DataSource {
    /// A measurement file.
    Path(PathBuf),
    /// Named columns.
    Columns(Vec<String>, Vec<Vec<f64>>),
}

impl DataSource {
    /// From the Python side: a path, or `(names, arrays)`.
    fn from_py(
        path: Option<PathBuf>,
        columns: Option<Vec<(String, PyReadonlyArray1<'_, f64>)>>,
    ) -> PyResult<DataSource> {
        match (path, columns) {
            (Some(p), None) => Ok(DataSource::Path(p)),
            (None, Some(cols)) => {
                let (names, arrays) = cols
                    .into_iter()
                    .map(|(n, a)| (n, a.as_array().to_vec()))
                    .unzip();
                Ok(DataSource::Columns(names, arrays))
            }
            _ => Err(py_err("data: give a file path or columns")),
        }
    }
}
