//! Vectorised inverse and forward kinematics, run without the GIL.

use hexcal::kinematics::{fk, Kinematics};
use hexcal::robot::{Pose, Robot};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

/// `errors="raise"` (false) or `errors="nan"` (true).
pub fn nan_errors(errors: &str) -> PyResult<bool> {
    match errors {
        "raise" => Ok(false),
        "nan" => Ok(true),
        other => Err(crate::py_err(format!(
            "errors: expected \"raise\" or \"nan\", found \"{other}\""
        ))),
    }
}

/// The rows of an `(N, 6)` float array.
pub fn rows6(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<[f64; 6]>> {
    let v = a.as_array();
    if v.ncols() != 6 {
        return Err(crate::py_err(format!(
            "{what}: expected an array of shape (N, 6), found (N, {})",
            v.ncols()
        )));
    }
    Ok(v.rows()
        .into_iter()
        .map(|r| std::array::from_fn(|j| r[j]))
        .collect())
}

/// An `(N, 6)` numpy array of rows.
pub fn array(py: Python<'_>, rows: Vec<[f64; 6]>) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let n = rows.len();
    let flat: Vec<f64> = rows.into_iter().flatten().collect();
    let a = Array2::from_shape_vec((n, 6), flat).map_err(crate::py_err)?;
    Ok(a.into_pyarray(py))
}

/// Why row `k` failed.
#[derive(Debug, thiserror::Error)]
#[error("row {row}: {message}")]
pub struct RowFailed {
    row: usize,
    message: String,
}

/// Leg readings of every pose (raw sensor values), NaN rows for failures
/// with `nan`.
pub fn ik(robot: &Robot, poses: &[[f64; 6]], nan: bool) -> Result<Vec<[f64; 6]>, RowFailed> {
    let kin = Kinematics::new(robot);
    let one = |row: usize, p: &[f64; 6]| -> Result<[f64; 6], RowFailed> {
        let fail = |message: String| RowFailed { row, message };
        if p.iter().any(|x| !x.is_finite()) {
            return Err(fail("the pose is not finite".into()));
        }
        let j = kin
            .inverse_checked(&Pose::from_file_row(p))
            .map_err(|e| fail(format!("pose not reachable: {e}")))?;
        let raw = hexcal::sensors::raw(&robot.setup.sensors, &kin.readings(&j))
            .map_err(|e| fail(e.to_string()))?;
        Ok(raw.legs)
    };
    let chunks = hexcal::parallel::chunks(poses.len(), 8192);
    let parts = hexcal::parallel::run_chunks(&chunks, |range| {
        range
            .map(|row| match one(row, &poses[row]) {
                Err(_) if nan => Ok([f64::NAN; 6]),
                r => r,
            })
            .collect::<Result<Vec<_>, _>>()
    })?;
    Ok(parts.into_iter().flatten().collect())
}

/// A forward-kinematics request.
pub struct FkJob {
    /// Raw leg readings per row.
    pub legs: Vec<[f64; 6]>,
    /// Start poses: one per row, or one with `track`.
    pub starts: Option<Vec<[f64; 6]>>,
    /// Each row from the previous solution.
    pub track: bool,
    /// NaN rows instead of an error.
    pub nan: bool,
}

/// The model readings of raw leg values (through the sensor maps).
fn model_legs(robot: &Robot, legs: &[[f64; 6]]) -> Vec<[f64; 6]> {
    let maps = &robot.setup.sensors;
    legs.iter()
        .map(|r| std::array::from_fn(|i| hexcal::sensors::poly(&maps[i].leg, r[i])))
        .collect()
}

/// Poses of every row of leg readings.
pub fn fk(robot: &Robot, job: &FkJob) -> Result<Vec<[f64; 6]>, RowFailed> {
    let kin = Kinematics::new(robot);
    let legs = model_legs(robot, &job.legs);
    let starts: Option<Vec<Pose>> = job
        .starts
        .as_ref()
        .map(|s| s.iter().map(Pose::from_file_row).collect());
    let want = if job.track { 1 } else { legs.len() };
    if let Some(s) = &starts {
        if s.len() != want {
            return Err(RowFailed {
                row: 0,
                message: format!(
                    "{} start poses; {want} expected ({})",
                    s.len(),
                    if job.track {
                        "one with track=True"
                    } else {
                        "one per row"
                    }
                ),
            });
        }
    }
    let opts = fk::NewtonOptions::default();
    let mode = match (&starts, job.track) {
        (Some(p), true) => fk::Starts::Track(p[0]),
        (None, true) => fk::Starts::Track(kin.home),
        (Some(p), false) => fk::Starts::PerRow(p),
        (None, false) => fk::Starts::Home,
    };
    if !job.nan {
        let sols = fk::batch(&kin, &legs, mode, &opts).map_err(|e| RowFailed {
            row: e.row,
            message: format!("forward kinematics failed: {}", e.source),
        })?;
        return Ok(sols.iter().map(|s| s.pose.to_file_row()).collect());
    }
    Ok(fk_nan(&kin, &legs, starts.as_deref(), job.track, &opts))
}

/// Forward kinematics with NaN rows for the rows that fail (a tracked
/// row after a failure starts from the last solution found).
fn fk_nan(
    kin: &Kinematics,
    legs: &[[f64; 6]],
    starts: Option<&[Pose]>,
    track: bool,
    opts: &fk::NewtonOptions,
) -> Vec<[f64; 6]> {
    if track {
        let mut from = starts.map_or(kin.home, |s| s[0]);
        return legs
            .iter()
            .map(|l| match fk::newton(kin, l, &from, opts) {
                Ok(s) => {
                    from = s.pose;
                    s.pose.to_file_row()
                }
                Err(_) => [f64::NAN; 6],
            })
            .collect();
    }
    // Home is prepared (its Jacobian factorised) once for every row.
    let home = fk::Prepared::new(kin, &kin.home).ok();
    let chunks = hexcal::parallel::chunks(legs.len(), 8192);
    let parts = hexcal::parallel::run_chunks(&chunks, |range| {
        Ok::<_, std::convert::Infallible>(
            range
                .map(|row| {
                    let sol = match (starts, &home) {
                        (Some(s), _) => fk::newton(kin, &legs[row], &s[row], opts),
                        (None, Some(h)) => fk::solve_from(kin, &legs[row], h, opts),
                        (None, None) => fk::newton(kin, &legs[row], &kin.home, opts),
                    };
                    sol.map_or([f64::NAN; 6], |s| s.pose.to_file_row())
                })
                .collect::<Vec<_>>(),
        )
    })
    .unwrap_or_else(|e| match e {});
    parts.into_iter().flatten().collect()
}

/// Every assembly mode of every row of leg readings (raw sensor values),
/// rows in parallel; Newton's solution from `starts` (one pose per row) or
/// from home is marked.
pub fn fk_all(
    robot: &Robot,
    legs: &[[f64; 6]],
    starts: Option<&[[f64; 6]]>,
) -> Result<Vec<hexcal::kinematics::assembly::Modes>, RowFailed> {
    let kin = Kinematics::new(robot);
    let legs = model_legs(robot, legs);
    if let Some(s) = starts {
        if s.len() != legs.len() {
            return Err(RowFailed {
                row: 0,
                message: format!(
                    "{} start poses; {} expected (one per row)",
                    s.len(),
                    legs.len()
                ),
            });
        }
    }
    let starts: Option<Vec<Pose>> = starts.map(|s| s.iter().map(Pose::from_file_row).collect());
    hexcal::kinematics::assembly::modes_rows(&kin, &legs, starts.as_deref(), |_, _| {}).map_err(
        |e| RowFailed {
            row: e.row,
            message: format!("forward kinematics (all solutions) failed: {}", e.source),
        },
    )
}
