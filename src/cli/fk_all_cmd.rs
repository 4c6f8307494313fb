//! `hexcal fk --all`: every real forward-kinematics solution of each row of
//! leg readings (one line per solution), and the per-row counts and
//! certificate in a JSON report.

use super::progress::Progress;
use super::{emit, emit_parts, warn, CliError};
use hexcal::io::table::{self, PoseFormat};
use hexcal::kinematics::assembly::{self, Modes};
use hexcal::kinematics::Kinematics;
use hexcal::robot::Pose;
use std::path::{Path, PathBuf};

/// What `fk --all` needs from the command line.
pub struct FkAll<'a> {
    /// The robot's kinematics.
    pub kin: &'a Kinematics,
    /// The leg readings per row.
    pub legs: &'a [[f64; 6]],
    /// The data file's line of each row.
    pub lines: &'a [usize],
    /// The data file.
    pub data: &'a Path,
    /// Newton's start per row (home when `None`).
    pub starts: Option<&'a [Pose]>,
    /// The pose columns written.
    pub format: &'a PoseFormat,
    /// The pose file (stdout when `None`).
    pub out: &'a Option<PathBuf>,
    /// The JSON report.
    pub report: &'a Option<PathBuf>,
    /// The inputs, never overwritten.
    pub inputs: &'a [(&'a str, &'a Path)],
}

/// Solve every row (in parallel, with a progress line per block).
fn solve_rows(job: &FkAll) -> Result<Vec<Modes>, CliError> {
    let mut progress = Progress::new("fk --all");
    let n = job.legs.len();
    assembly::modes_rows(job.kin, job.legs, job.starts, |done, all| {
        if n > 256 {
            progress.step(&format!("{done} of {all} rows"));
        }
    })
    .map_err(|e| {
        CliError(format!(
            "{}:{}: forward kinematics (all solutions) failed: {}",
            job.data.display(),
            job.lines[e.row],
            e.source
        ))
    })
}

/// The pose file: `row`, `solution`, the pose, `det_sign`, `newton`,
/// `within_limits`.
fn text(rows: &[Modes], format: &PoseFormat) -> String {
    let mut t = table::CsvText::new(Some(table::POSE_ROUNDING));
    t.raw(&format.conventions.directives());
    let mut header = vec!["row".to_string(), "solution".to_string()];
    header.extend(format.columns());
    header.extend(["det_sign", "newton", "within_limits"].map(String::from));
    t.header(&header);
    let mut cells = Vec::with_capacity(9);
    for (k, row) in rows.iter().enumerate() {
        for (j, m) in row.solutions.iter().enumerate() {
            cells.clear();
            cells.extend([(k + 1) as f64, (j + 1) as f64]);
            format.cells(&m.pose, &mut cells);
            cells.push(f64::from(m.det_sign));
            let words = [m.newton, m.within_limits].map(|b| if b { "true" } else { "false" });
            t.row_then_words(&cells, &words);
        }
    }
    t.finish()
}

/// The JSON report: per row the counts and the certificate.
fn report(rows: &[Modes], lines: &[usize], data: &Path, exact: bool) -> String {
    let rows: Vec<serde_json::Value> = rows
        .iter()
        .zip(lines)
        .enumerate()
        .map(|(k, (m, line))| {
            serde_json::json!({
                "row": k + 1,
                "line": line,
                "real": m.solutions.len(),
                "complex": m.complex,
                "at_infinity": m.at_infinity,
                "singular": m.singular,
                "unclassified": m.unclassified,
                "certified": m.certified,
            })
        })
        .collect();
    let value = serde_json::json!({
        "data": data.display().to_string(),
        "method": "parameter homotopy in Study coordinates from a generic complex geometry (40 paths), roots certified by Smale's alpha test",
        "point_model_exact": exact,
        "rows": rows,
    });
    serde_json::to_string_pretty(&value).expect("JSON of plain values") + "\n"
}

/// Run `fk --all`.
pub fn run(job: &FkAll) -> Result<(), CliError> {
    let (_, exact) = assembly::point_model(job.kin);
    if !exact {
        warn("the robot has U-joint offsets (d_i != 0): every solution is a root of the point model polished by the full model, and no row is certified");
    }
    let rows = solve_rows(job)?;
    emit_parts(job.out, job.inputs, &[text(&rows, job.format)])?;
    if let Some(path) = job.report {
        emit(
            &Some(path.clone()),
            job.inputs,
            &report(&rows, job.lines, job.data, exact),
        )?;
    }
    let open: Vec<String> = rows
        .iter()
        .zip(job.lines)
        .filter(|(m, _)| exact && !m.certified)
        .map(|(_, l)| l.to_string())
        .collect();
    if !open.is_empty() {
        warn(&format!(
            "{}: {} row{} not certified (a path not classified, or roots not proven distinct): line{} {}",
            job.data.display(),
            open.len(),
            if open.len() == 1 { " is" } else { "s are" },
            if open.len() == 1 { "" } else { "s" },
            open.iter().take(20).cloned().collect::<Vec<_>>().join(", ")
        ));
    }
    Ok(())
}
