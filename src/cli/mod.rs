//! Command definitions (clap) and their handlers.

mod calib_cmds;
mod demo_cmd;
mod kin_cmds;
mod method_cmd;
mod plan_cmd;
mod validate_cmd;

use clap::{Parser, Subcommand};
use hexcal::io::{atomic, robot_file, FileError};
use hexcal::robot::Robot;
use std::path::{Path, PathBuf};

/// Kinematic calibration of Gough-Stewart platforms (hexapods).
#[derive(Parser)]
#[command(name = "hexcal", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the built-in example robot file.
    ExampleRobot(kin_cmds::ExampleRobotArgs),
    /// Inverse kinematics: measurement columns (L, phi, joint values) for each pose.
    Ik(kin_cmds::IkArgs),
    /// Forward kinematics: platform poses from leg readings (Newton), or
    /// from leg readings plus U-joint encoders (closed form, --encoders).
    Fk(kin_cmds::FkArgs),
    /// Perturb a robot by the paper's error amplitudes (uniform).
    Perturb(kin_cmds::PerturbArgs),
    /// Draw random reachable poses in the workspace box.
    Poses(kin_cmds::PosesArgs),
    /// Simulate the measurement file the real cell would give.
    Simulate(kin_cmds::SimulateArgs),
    /// Identify a robot's parameters from a measurement file.
    Calibrate(calib_cmds::CalibrateArgs),
    /// Observability: rank, dependent parameters and indices for a data set.
    Observe(calib_cmds::ObserveArgs),
    /// Choose measurement poses that maximise det(J^T J) (DETMAX).
    Plan(plan_cmd::PlanArgs),
    /// Pose accuracy by forward kinematics, before and after calibration.
    Validate(validate_cmd::ValidateArgs),
    /// Run the demonstration study on the built-in robot.
    Demo(kin_cmds::DemoArgs),
    /// Calibration methods as measured / constrained / free tables.
    Method(method_cmd::MethodArgs),
}

/// Unit of the position columns of pose and measurement files.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum UnitsArg {
    /// Millimetres.
    Mm,
    /// Metres.
    M,
}

/// `--units` as read options (absent: the file's `# units:` comment, else mm).
pub fn read_options(units: Option<UnitsArg>) -> hexcal::io::table::ReadOptions {
    hexcal::io::table::ReadOptions {
        units: units.map(|u| match u {
            UnitsArg::Mm => hexcal::io::table::LengthUnit::Mm,
            UnitsArg::M => hexcal::io::table::LengthUnit::M,
        }),
    }
}

/// Standard deviations overriding a noise model's.
#[derive(clap::Args)]
pub struct SigmaArgs {
    /// Leg-sensor standard deviation (mm), overriding the noise model's.
    #[arg(long)]
    sigma_leg: Option<f64>,
    /// Encoder standard deviation (deg), overriding the noise model's.
    #[arg(long)]
    sigma_encoder: Option<f64>,
    /// Pose device's standard deviation per target-point coordinate (mm), overriding the noise model's.
    #[arg(long)]
    sigma_device: Option<f64>,
    /// Position-only device's standard deviation per point coordinate (mm; default 0.005).
    #[arg(long)]
    sigma_point: Option<f64>,
}

impl SigmaArgs {
    /// Apply the overrides; zero is accepted only when `allow_zero`.
    pub fn apply(
        &self,
        n: &mut hexcal::sensors::NoiseModel,
        allow_zero: bool,
    ) -> Result<(), CliError> {
        for (name, v, slot, to_internal) in [
            ("--sigma-leg", self.sigma_leg, &mut n.leg, 1.0),
            (
                "--sigma-encoder",
                self.sigma_encoder,
                &mut n.encoder,
                1f64.to_radians(),
            ),
            (
                "--sigma-device",
                self.sigma_device,
                &mut n.device_point,
                1.0,
            ),
            ("--sigma-point", self.sigma_point, &mut n.point, 1.0),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && (v > 0.0 || (allow_zero && v == 0.0))) {
                    let bound = if allow_zero { ">= 0" } else { "> 0" };
                    return Err(CliError(format!(
                        "{name}: expected a finite standard deviation {bound}, found {v}"
                    )));
                }
                *slot = v * to_internal;
            }
        }
        Ok(())
    }
}

/// A failed command: the message printed after `hexcal: error: `.
pub struct CliError(pub String);

impl<E: std::error::Error> From<E> for CliError {
    fn from(e: E) -> Self {
        CliError(e.to_string())
    }
}

/// Parse the arguments, run the command, return the exit status.
pub fn run() -> i32 {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::ExampleRobot(a) => kin_cmds::example_robot(a),
        Command::Ik(a) => kin_cmds::ik(a),
        Command::Fk(a) => kin_cmds::fk(a),
        Command::Perturb(a) => kin_cmds::perturb(a),
        Command::Poses(a) => kin_cmds::poses(a),
        Command::Simulate(a) => kin_cmds::simulate(a),
        Command::Calibrate(a) => calib_cmds::calibrate_cmd(a),
        Command::Observe(a) => calib_cmds::observe_cmd(a),
        Command::Plan(a) => plan_cmd::plan_cmd(a),
        Command::Validate(a) => validate_cmd::validate_cmd(a),
        Command::Demo(a) => kin_cmds::demo(a),
        Command::Method(a) => method_cmd::method_cmd(a),
    };
    match result {
        Ok(()) => 0,
        Err(CliError(msg)) => {
            eprintln!("hexcal: error: {msg}");
            2
        }
    }
}

/// Print a warning on stderr.
pub fn warn(msg: &str) {
    eprintln!("hexcal: warning: {msg}");
}

/// Read a measurement file, print its warnings, and apply the robot's
/// sensor maps.
pub fn load_data(
    robot: &Robot,
    path: &Path,
    units: Option<UnitsArg>,
) -> Result<hexcal::io::table::Dataset, CliError> {
    let mut data = hexcal::io::table::read_dataset_with(path, &read_options(units))?;
    data.warnings.iter().for_each(|w| warn(w));
    data.apply_sensor_maps(&robot.setup.sensors);
    Ok(data)
}

/// Read a pose file and print its warnings.
pub fn load_poses(
    path: &Path,
    units: Option<UnitsArg>,
) -> Result<hexcal::io::table::PoseFile, CliError> {
    let pf = hexcal::io::table::read_poses_with(path, &read_options(units))?;
    pf.warnings.iter().for_each(|w| warn(w));
    Ok(pf)
}

/// Read a robot file.
pub fn load_robot(path: &Path) -> Result<Robot, CliError> {
    Ok(robot_file::read_robot(path)?)
}

/// A `--method` value: a built-in name, or a method file.
pub fn load_method(value: &str) -> Result<hexcal::method::MethodSpec, CliError> {
    match value.parse::<hexcal::method::Method>() {
        Ok(m) => Ok(m.spec()),
        Err(_) if Path::new(value).exists() => {
            Ok(hexcal::io::method_file::read_method(Path::new(value))?)
        }
        Err(e) => Err(CliError(format!(
            "--method: {e} (no file '{value}' exists either)"
        ))),
    }
}

/// Parameter patterns of an option, parsed once.
pub fn param_set(option: &str, patterns: &[String]) -> Result<hexcal::params::ParamSet, CliError> {
    hexcal::params::ParamSet::parse(patterns).map_err(|e| CliError(format!("{option}: {e}")))
}

/// Print to stdout; a closed stdout (`hexcal ... | head`) is not an error.
pub fn print(text: &str) -> Result<(), CliError> {
    use std::io::Write;
    let mut so = std::io::stdout().lock();
    match so.write_all(text.as_bytes()).and_then(|_| so.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(source) => Err(CliError(
            FileError::Write {
                path: "<stdout>".into(),
                source,
            }
            .to_string(),
        )),
    }
}

/// Write a command's output to `--out` (atomically, never over an input)
/// or to stdout.
pub fn emit(out: &Option<PathBuf>, inputs: &[(&str, &Path)], text: &str) -> Result<(), CliError> {
    match out {
        Some(path) => {
            atomic::check_not_input(path, inputs)?;
            atomic::write_atomic(path, text.as_bytes())?;
            Ok(())
        }
        None => print(text),
    }
}

/// Check up front that no output path names an input file, before any work.
pub fn check_outputs(outs: &[&Option<PathBuf>], inputs: &[(&str, &Path)]) -> Result<(), CliError> {
    for out in outs.iter().copied().flatten() {
        atomic::check_not_input(out, inputs)?;
    }
    Ok(())
}
