//! `hexcal validate`: pose accuracy before and after calibration.

use super::calib_cmds::WeightsArg;
use super::{check_outputs, emit, load_robot, CliError};
use clap::Args;
use hexcal::method::DeviceKind;
use hexcal::report::validation;
use hexcal::validate::comparisons;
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
    /// The measurement set-up of the data (built-in name or method file):
    /// with a `points` device each reflector's predicted position is
    /// compared with the measured one; otherwise (the default) the device
    /// pose.
    #[arg(long, value_name = "NAME|FILE")]
    method: Option<String>,
    #[command(flatten)]
    files: super::FileArgs,
    /// Also re-identify the target frames a0, ra0, b0, rb0 of both robots
    /// on this data (the measuring device moved between sessions). The
    /// default when the calibration did not identify them.
    #[arg(long)]
    reidentify_targets: bool,
    /// Only carry the target frames over from the robot files, even when the
    /// calibration did not identify them.
    #[arg(long)]
    carry_targets: bool,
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

/// Whether to re-identify the target frames, and why (the message said
/// when the default decides).
fn reidentify(
    a: &ValidateArgs,
    calibrated: &hexcal::robot::Robot,
) -> Result<(bool, Option<String>), CliError> {
    if a.reidentify_targets && a.carry_targets {
        return Err(CliError(
            "--reidentify-targets and --carry-targets exclude each other".into(),
        ));
    }
    if a.reidentify_targets || a.carry_targets {
        return Ok((a.reidentify_targets, None));
    }
    match &calibrated.calibration {
        Some(c) if !c.targets_identified => Ok((
            true,
            Some(format!(
                "{}: its calibration ({}) did not identify the target frames a0, ra0, b0, rb0, so they are re-identified on this data for both robots (--carry-targets keeps the files' values)",
                a.calibrated.display(),
                c.method
            )),
        )),
        _ => Ok((false, None)),
    }
}

/// The warning for a calibrated robot file whose verdict is untrusted.
fn untrusted(a: &ValidateArgs, calibrated: &hexcal::robot::Robot) -> Option<String> {
    let distrust = calibrated.calibration.as_ref()?.distrust()?;
    Some(format!(
        "{}: {distrust}: the comparison below validates a result hexcal did not trust",
        a.calibrated.display()
    ))
}

/// What validate reads and how: the robots, the data, the method, and
/// the weights of a re-identification (`None`: none).
struct Inputs {
    nominal: hexcal::robot::Robot,
    calibrated: hexcal::robot::Robot,
    data: hexcal::io::table::Dataset,
    method: Option<hexcal::method::MethodSpec>,
    weights: Option<Option<hexcal::sensors::NoiseModel>>,
}

fn read_inputs(a: &ValidateArgs) -> Result<Inputs, CliError> {
    let nominal = load_robot(&a.robot)?;
    let calibrated = load_robot(&a.calibrated)?;
    if let Some(u) = untrusted(a, &calibrated) {
        super::warn(&u);
    }
    let method = a.method.as_deref().map(super::load_method).transpose()?;
    let data = super::load_data(&nominal, &a.data, &a.files.read())?;
    let (reid, why) = reidentify(a, &calibrated)?;
    if let (true, Some(why)) = (reid, &why) {
        super::warn(why);
    }
    let weights = if reid {
        let device = method.as_ref().map_or(DeviceKind::Pose, |m| m.device);
        Some(a.weights.noise(&a.sigma, device)?)
    } else {
        None
    };
    Ok(Inputs {
        nominal,
        calibrated,
        data,
        method,
        weights,
    })
}

pub fn validate_cmd(a: ValidateArgs) -> Result<(), CliError> {
    let inputs = [
        ("--robot", a.robot.as_path()),
        ("--calibrated", a.calibrated.as_path()),
        ("--data", a.data.as_path()),
    ];
    check_outputs(&[&a.report, &a.html], &inputs)?;
    let v = read_inputs(&a)?;
    match &v.method {
        Some(m) if m.device == DeviceKind::Points => return validate_points(&a, &v, m, &inputs),
        Some(m) if m.device == DeviceKind::None => {
            return Err(CliError(format!(
                "--method {}: validate compares a device's readings with the model's; this method has no device",
                m.name
            )))
        }
        _ => {}
    }
    let (nominal, calibrated, data) = (&v.nominal, &v.calibrated, &v.data);
    let (carried, reidentified) = comparisons(nominal, calibrated, data, v.weights)?;
    let mut page =
        hexcal::report::html::Page::new(&format!("hexcal validation on {}", a.data.display()));
    hexcal::report::html::robot_section(&mut page, calibrated, "Calibrated robot");
    let mut report = json!({
        "format": "hexcal-report/1",
        "command": "validate",
        "robot": a.robot.display().to_string(),
        "calibrated": a.calibrated.display().to_string(),
        "data": a.data.display().to_string(),
        "calibrated_verdict": calibrated.calibration.as_ref().and_then(|c| c.verdict.clone()),
        "carried_over": validation::comparison_report(&carried, "carried over"),
    });
    let mut text = format!(
        "hexcal validate: {} poses of {}; forward kinematics from the leg readings against the device-measured pose\n",
        data.len(),
        a.data.display()
    );
    text += &validation::text(
        &carried,
        "target frames CARRIED OVER from the robot files (nominal and calibrated):",
    );
    hexcal::report::html::validation_section(&mut page, "(target frames carried over)", &carried);
    if let Some(re) = &reidentified {
        text += "\n";
        text += &validation::text(
            re,
            "target frames RE-IDENTIFIED on this data (both robots), other parameters carried over:",
        );
        report["targets_reidentified"] =
            serde_json::to_value(validation::comparison_report(re, "re-identified"))
                .expect("the report serialises");
        hexcal::report::html::validation_section(&mut page, "(target frames re-identified)", re);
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
    super::print(&text)
}

/// `validate --method` with a points device: reflector positions.
fn validate_points(
    a: &ValidateArgs,
    v: &Inputs,
    method: &hexcal::method::MethodSpec,
    inputs: &[(&str, &std::path::Path)],
) -> Result<(), CliError> {
    if a.html.is_some() {
        return Err(CliError(
            "--html: the HTML report of reflector validation is not available; use --report".into(),
        ));
    }
    let weights = a.weights.noise(&a.sigma, method.device)?;
    let pv = hexcal::validate::point_comparisons(
        &v.nominal,
        &v.calibrated,
        &v.data,
        method,
        weights,
        v.weights.is_some(),
    )?;
    if pv.nominal_frame_fitted {
        super::progress::info(&format!(
            "{}: the nominal robot's device frame (a0, ra0) was fitted to this data (a design file does not know where the device stands)",
            a.robot.display()
        ));
    }
    let mut report = json!({
        "format": "hexcal-report/1",
        "command": "validate",
        "method": method.name,
        "robot": a.robot.display().to_string(),
        "calibrated": a.calibrated.display().to_string(),
        "data": a.data.display().to_string(),
        "calibrated_verdict": v.calibrated.calibration.as_ref().and_then(|c| c.verdict.clone()),
        "carried_over": validation::point_report(&pv.carried, "carried over"),
    });
    let mut text = format!(
        "hexcal validate: {} configurations of {} with {}; each reflector predicted by forward kinematics from the leg readings against the measured one (device frame)\n",
        v.data.len(),
        a.data.display(),
        method.name
    );
    text += &validation::points_text(
        &pv.carried,
        "device frame CARRIED OVER from the robot files (nominal and calibrated):",
    );
    if let Some(re) = &pv.reidentified {
        text += "\n";
        text += &validation::points_text(
            re,
            "device frame RE-IDENTIFIED on this data (both robots), other parameters carried over:",
        );
        report["targets_reidentified"] =
            serde_json::to_value(validation::point_report(re, "re-identified"))
                .expect("the report serialises");
    }
    if let Some(rp) = &a.report {
        emit(
            &Some(rp.clone()),
            inputs,
            &hexcal::report::json_text(&report),
        )?;
    }
    super::print(&text)
}
