//! `hexcal workspace`: scan the workspace box for singularities and nearby
//! assembly modes (JSON report, summary on stdout).

use super::progress::Progress;
use super::{check_outputs, emit, load_robot, CliError};
use clap::Args;
use hexcal::kinematics::workspace::{scan, GridPose, Scan};
use hexcal::kinematics::{assembly, Kinematics};
use serde_json::{json, Value};
use std::path::PathBuf;

/// `hexcal workspace`
#[derive(Args)]
pub struct WorkspaceArgs {
    /// Robot file (its [workspace] box is scanned).
    #[arg(long)]
    robot: PathBuf,
    /// Grid points per axis of the six-dimensional box (grid^6 poses).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=8))]
    grid: u32,
    /// JSON report.
    #[arg(long, value_name = "FILE")]
    report: PathBuf,
    /// HTML page: the figures and slices of the box through its centre.
    #[arg(long, value_name = "FILE")]
    html: Option<PathBuf>,
}

/// Offsets from home in file units (mm, deg).
fn offsets_json(o: &[f64; 6]) -> Value {
    let v: Vec<f64> = (0..6)
        .map(|k| if k < 3 { o[k] } else { o[k].to_degrees() })
        .collect();
    json!(v)
}

/// One grid pose in the report.
fn pose_json(g: &GridPose) -> Value {
    json!({
        "offsets": offsets_json(&g.offsets),
        "pose": g.pose.to_file_row(),
        "condition": g.condition,
        "det_sign": g.det_sign,
        "within_limits": g.within_limits,
    })
}

/// The report of a scan.
fn report(robot: &str, s: &Scan, radius: f64) -> Value {
    let nearest = s.nearest_other_mode(radius).map(|g| {
        let (mm, deg) = g.other_mode.expect("has one");
        let mut v = pose_json(g);
        v["mm"] = json!(mm);
        v["deg"] = json!(deg);
        v
    });
    let crossings: Vec<Value> = s
        .crossings
        .iter()
        .map(|c| {
            json!({
                "from": offsets_json(&s.poses[c.ends[0]].offsets),
                "to": offsets_json(&s.poses[c.ends[1]].offsets),
                "crossing": offsets_json(&c.at),
            })
        })
        .collect();
    json!({
        "robot": robot,
        "grid": s.grid,
        "poses": s.poses.len(),
        "within_limits": s.poses.iter().filter(|g| g.within_limits).count(),
        "offsets_units": "mm, mm, mm, deg, deg, deg (x, y, z, rz, ry, rx from home)",
        "worst_condition": s.worst_condition().map(pose_json),
        "nearest_other_mode": nearest,
        "singularity_inside": !s.crossings.is_empty(),
        "det_sign_changes": crossings,
        "uncertified_poses": s.poses.iter().filter(|g| !g.certified).count(),
    })
}

pub fn workspace_cmd(a: WorkspaceArgs) -> Result<(), CliError> {
    let inputs = [("--robot", a.robot.as_path())];
    let out = Some(a.report.clone());
    check_outputs(&[&out, &a.html], &inputs)?;
    let robot = load_robot(&a.robot)?;
    let kin = Kinematics::new(&robot);
    let mut progress = Progress::new("workspace");
    let s = scan(&kin, &robot.workspace, a.grid as usize, |done, n| {
        progress.step(&format!("{done} of {n} grid poses"))
    })
    .map_err(|e| CliError(format!("workspace scan failed: {e}")))?;
    drop(progress);
    let radius = assembly::platform_radius(&kin);
    let value = report(&a.robot.display().to_string(), &s, radius);
    emit(
        &out,
        &inputs,
        &(serde_json::to_string_pretty(&value).expect("JSON") + "\n"),
    )?;
    if let Some(path) = &a.html {
        let page = hexcal::report::workspace::page(&a.robot.display().to_string(), &s, radius);
        emit(&Some(path.clone()), &inputs, &page)?;
    }
    if let Some(w) = s.worst_condition() {
        println!("worst leg-Jacobian condition number: {:.4e}", w.condition);
    }
    match s.nearest_other_mode(radius).and_then(|g| g.other_mode) {
        Some((mm, deg)) => println!("nearest other assembly mode: {mm:.3} mm, {deg:.3} deg"),
        None => println!("no other real assembly mode at any grid pose"),
    }
    if s.crossings.is_empty() {
        println!(
            "no singularity inside the box (the determinant keeps its sign on every grid edge)"
        );
    } else {
        super::warn(&format!(
            "the box crosses a singularity: the leg Jacobian's determinant changes sign on {} grid edge{} (det_sign_changes in {})",
            s.crossings.len(),
            if s.crossings.len() == 1 { "" } else { "s" },
            a.report.display()
        ));
    }
    Ok(())
}
