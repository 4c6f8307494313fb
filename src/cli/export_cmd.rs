//! `hexcal export`: a calibrated robot for a controller.

use super::{check_outputs, emit, load_robot, CliError};
use clap::{Args, ValueEnum};
use hexcal::export;
use std::path::PathBuf;

/// Export formats.
#[derive(Clone, Copy, ValueEnum)]
pub enum FormatArg {
    /// LinuxCNC genhexkins HAL parameters (setp genhexkins.base.N.x ...).
    Linuxcnc,
    /// A plain JSON table of strut ends, offsets and gains.
    Json,
}

/// `hexcal export`
#[derive(Args)]
pub struct ExportArgs {
    /// Robot file (calibrated).
    #[arg(long)]
    robot: PathBuf,
    /// Output format.
    #[arg(long, value_enum)]
    format: FormatArg,
    /// Output file; with `--format linuxcnc`, NAME.hal also writes the INI
    /// fragment NAME.ini beside it.
    #[arg(long)]
    out: PathBuf,
    /// The LinuxCNC machine's length unit (`[TRAJ] LINEAR_UNITS`):
    /// required with `--format linuxcnc`, whose every length is written in
    /// it.
    #[arg(long, value_enum)]
    machine_units: Option<export::MachineUnits>,
    /// Largest leg-length difference (mm) between hexcal's full model and
    /// the exported one accepted over the workspace box.
    #[arg(long, default_value_t = 0.01)]
    tolerance: f64,
    /// Write the export even when the difference exceeds --tolerance.
    #[arg(long)]
    force: bool,
    /// Write the export even from a robot file whose calibration was not
    /// trusted (its `[calibration] verdict = "untrusted"`).
    #[arg(long)]
    allow_untrusted: bool,
}

/// Refuse a robot file whose calibration was not trusted, unless
/// `--allow-untrusted`; note a file with no verdict.
fn check_verdict(a: &ExportArgs, robot: &hexcal::robot::Robot) -> Result<(), CliError> {
    let Some(rec) = &robot.calibration else {
        super::note(&format!(
            "{}: no [calibration] table: a robot file written by hand, exported as it is",
            a.robot.display()
        ));
        return Ok(());
    };
    let Some(_) = &rec.verdict else {
        super::note(&format!(
            "{}: its [calibration] table records no verdict: exported as it is",
            a.robot.display()
        ));
        return Ok(());
    };
    let Some(distrust) = rec.distrust() else {
        return Ok(());
    };
    let why = format!("{}: {distrust}", a.robot.display());
    if !a.allow_untrusted {
        return Err(CliError(format!(
            "{why}; a controller file is not written from it (--allow-untrusted writes it anyway)"
        )));
    }
    super::warn(&format!("{why}; written because of --allow-untrusted"));
    Ok(())
}

/// The INI fragment's path beside a HAL file (`NAME.hal` -> `NAME.ini`).
fn ini_path(out: &std::path::Path) -> Result<PathBuf, CliError> {
    let ini = out.with_extension("ini");
    if ini == out {
        return Err(CliError(format!(
            "--out {}: the INI fragment is written beside the HAL file as NAME.ini; name the HAL file NAME.hal",
            out.display()
        )));
    }
    Ok(ini)
}

pub fn export_cmd(a: ExportArgs) -> Result<(), CliError> {
    let inputs = [("--robot", a.robot.as_path())];
    let out = Some(a.out.clone());
    let linuxcnc = match (a.format, a.machine_units) {
        (FormatArg::Linuxcnc, None) => {
            return Err(CliError(
                "--format linuxcnc needs --machine-units inch|mm, the machine's [TRAJ] LINEAR_UNITS (lengths are never written in mm silently)".into(),
            ))
        }
        (FormatArg::Linuxcnc, Some(u)) => Some((u, Some(ini_path(&a.out)?))),
        _ => None,
    };
    let ini = linuxcnc.as_ref().and_then(|l| l.1.clone());
    check_outputs(&[&out, &ini], &inputs)?;
    if !(a.tolerance.is_finite() && a.tolerance >= 0.0) {
        return Err(CliError(format!(
            "--tolerance: expected a length >= 0 (mm), found {}",
            a.tolerance
        )));
    }
    let robot = load_robot(&a.robot)?;
    check_verdict(&a, &robot)?;
    let model = export::controller_model(&robot);
    let diff = export::difference(&robot, &model);
    if diff.samples == 0 {
        return Err(CliError(format!(
            "{}: no pose of the workspace box is reachable: nothing to compare the models on",
            a.robot.display()
        )));
    }
    eprintln!(
        "hexcal export: largest leg-length difference from the full model over the workspace box: {:.6} mm (leg {}, {} poses)",
        diff.max_mm, diff.leg, diff.samples
    );
    if diff.max_mm > a.tolerance {
        let legs = &robot.geometry.legs;
        let d = legs.iter().map(|l| l.d.abs()).fold(0.0, f64::max);
        let msg = format!(
            "the controller model differs from hexcal's by {:.6} mm of leg length (tolerance {} mm): a strut model has no U-joint offsets, and their constant part is folded into the strut offsets (largest |d_i| = {d} mm)",
            diff.max_mm, a.tolerance
        );
        if !a.force {
            return Err(CliError(format!(
                "{msg}; --force writes it anyway, --tolerance raises the limit"
            )));
        }
        super::warn(&format!("{msg}; written because of --force"));
    }
    match linuxcnc {
        Some((units, ini)) => {
            let hal = export::linuxcnc(&robot, &model, &diff, units);
            emit(&out, &inputs, &hal)?;
            emit(&ini, &inputs, &export::linuxcnc_ini(&robot, &model, units))
        }
        None => emit(&out, &inputs, &export::json(&robot, &model, &diff)),
    }
}
