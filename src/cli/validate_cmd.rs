//! `hexcal validate`: pose accuracy before and after calibration.

use super::calib_cmds::WeightsArg;
use super::{check_outputs, emit, load_robot, CliError};
use clap::Args;
use hexcal::validate::{compare, reidentify_targets, Comparison};
use serde_json::json;
use std::path::PathBuf;

/// `hexcal validate`
#[derive(Args)]
pub struct ValidateArgs {
    /// Nominal robot file (before calibration).
    #[arg(long)]
    robot: PathBuf,
    /// Calibrated robot file.
    #[arg(long)]
    calibrated: PathBuf,
    /// Validation measurement file (L1..L6 and the device columns).
    #[arg(long)]
    data: PathBuf,
    #[command(flatten)]
    files: super::FileArgs,
    /// First re-identify the target frames a0, ra0, b0, rb0 of both robots
    /// on this data (the measuring device moved between sessions).
    #[arg(long)]
    reidentify_targets: bool,
    /// Weighting used when re-identifying the targets.
    #[arg(long, value_enum, default_value = "paper")]
    weights: WeightsArg,
    /// Standard deviations of the weights.
    #[command(flatten)]
    sigma: super::SigmaArgs,
    /// JSON report.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Self-contained HTML report with plots.
    #[arg(long)]
    html: Option<PathBuf>,
}

fn print(c: &Comparison, title: &str) {
    println!("{title}");
    println!(
        "{:>6} {:>12} {:>12} {:>12} {:>12} {:>10} {:>10}",
        "pose", "before mm", "after mm", "before deg", "after deg", "impr. pos", "impr. ori"
    );
    for (k, ((b, a), (ip, io))) in c.poses.iter().zip(c.improvements()).enumerate() {
        println!(
            "{:>6} {:>12.5} {:>12.5} {:>12.6} {:>12.6} {:>9.2}% {:>9.2}%",
            k + 1,
            b.pose.position,
            a.pose.position,
            b.pose.orientation.to_degrees(),
            a.pose.orientation.to_degrees(),
            ip,
            io
        );
    }
    let (mb, ma) = c.means();
    let (lb, la) = c.leg_rms();
    println!(
        "{:>6} {:>12.5} {:>12.5} {:>12.6} {:>12.6} {:>9.2}% {:>9.2}%",
        "mean",
        mb.position,
        ma.position,
        mb.orientation.to_degrees(),
        ma.orientation.to_degrees(),
        hexcal::validate::improvement(mb.position, ma.position),
        hexcal::validate::improvement(mb.orientation, ma.orientation)
    );
    println!("leg-reading residual RMS: {lb:.5} mm before, {la:.5} mm after");
}

fn to_json(c: &Comparison) -> serde_json::Value {
    let (mb, ma) = c.means();
    let (lb, la) = c.leg_rms();
    json!({
        "poses": c.poses.iter().zip(c.improvements()).map(|((b, a), (ip, io))| json!({
            "before": {"position_mm": b.pose.position, "orientation_deg": b.pose.orientation.to_degrees(), "leg_residuals_mm": b.leg_residuals},
            "after": {"position_mm": a.pose.position, "orientation_deg": a.pose.orientation.to_degrees(), "leg_residuals_mm": a.leg_residuals},
            "improvement_position_pct": ip,
            "improvement_orientation_pct": io,
        })).collect::<Vec<_>>(),
        "mean_before": {"position_mm": mb.position, "orientation_deg": mb.orientation.to_degrees()},
        "mean_after": {"position_mm": ma.position, "orientation_deg": ma.orientation.to_degrees()},
        "leg_rms_before_mm": lb,
        "leg_rms_after_mm": la,
    })
}

pub fn validate_cmd(a: ValidateArgs) -> Result<(), CliError> {
    let inputs = [
        ("--robot", a.robot.as_path()),
        ("--calibrated", a.calibrated.as_path()),
        ("--data", a.data.as_path()),
    ];
    check_outputs(&[&a.report, &a.html], &inputs)?;
    let nominal = load_robot(&a.robot)?;
    let calibrated = load_robot(&a.calibrated)?;
    let data = super::load_data(&nominal, &a.data, &a.files.read())?;
    let carried = compare(&nominal, &calibrated, &data)?;
    let mut page =
        hexcal::report::html::Page::new(&format!("hexcal validation on {}", a.data.display()));
    hexcal::report::html::robot_section(&mut page, &calibrated, "Calibrated robot");
    hexcal::report::html::validation_section(&mut page, "(targets carried over)", &carried);
    println!("hexcal validate: {} poses of {}; forward kinematics from the leg readings against the device-measured pose", data.len(), a.data.display());
    print(
        &carried,
        "robot parameters as calibrated (targets carried over):",
    );
    let mut report = json!({
        "format": "hexcal-report/1",
        "command": "validate",
        "robot": a.robot.display().to_string(),
        "calibrated": a.calibrated.display().to_string(),
        "data": a.data.display().to_string(),
        "carried_over": to_json(&carried),
    });
    if a.reidentify_targets {
        let w = a.weights.noise(&a.sigma)?;
        let n2 = reidentify_targets(&nominal, &data, w)?;
        let c2 = reidentify_targets(&calibrated, &data, w)?;
        let re = compare(&n2, &c2, &data)?;
        println!();
        print(&re, "target frames re-identified on this data (both robots), other parameters carried over:");
        report["targets_reidentified"] = to_json(&re);
        hexcal::report::html::validation_section(&mut page, "(target frames re-identified)", &re);
    }
    if let Some(rp) = &a.report {
        emit(
            &Some(rp.clone()),
            &inputs,
            &hexcal::report::json_text(&report),
        )?;
    }
    if let Some(hp) = &a.html {
        emit(&Some(hp.clone()), &inputs, &page.finish())?;
    }
    Ok(())
}
