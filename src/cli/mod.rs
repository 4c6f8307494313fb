//! Command definitions (clap) and their handlers.

mod calib_cmds;
mod demo_cmd;
mod export_cmd;
mod fk_all_cmd;
mod join_cmd;
mod kin_cmds;
mod method_cmd;
mod new_robot_cmd;
mod plan_cmd;
mod predict_cmd;
pub mod progress;
mod validate_cmd;
mod workspace_cmd;

use clap::{Parser, Subcommand};
use hexcal::io::{atomic, robot_file, FileError};
use hexcal::robot::Robot;
use std::path::{Path, PathBuf};

/// Kinematic calibration of Gough-Stewart platforms (hexapods).
#[derive(Parser)]
#[command(name = "hexcal", version, about, long_about = None)]
pub struct Cli {
    /// No progress or informational lines on stderr (warnings and errors
    /// are still printed).
    #[arg(long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the built-in example robot file.
    ExampleRobot(kin_cmds::ExampleRobotArgs),
    /// Write a robot file for a 6-6 platform from its design numbers.
    NewRobot(new_robot_cmd::NewRobotArgs),
    /// Inverse kinematics: measurement columns (L, phi, joint values) for each pose.
    Ik(kin_cmds::IkArgs),
    /// Forward kinematics: platform poses from leg readings (Newton), or
    /// from leg readings plus U-joint encoders (closed form, --encoders).
    Fk(kin_cmds::FkArgs),
    /// Scan the workspace box: leg-Jacobian condition numbers, singularities
    /// inside the box, and the distance to the nearest other assembly mode.
    Workspace(workspace_cmd::WorkspaceArgs),
    /// Perturb a robot by the paper's error amplitudes (uniform).
    Perturb(kin_cmds::PerturbArgs),
    /// Draw random reachable poses in the workspace box.
    Poses(kin_cmds::PosesArgs),
    /// Join a leg log and a tracker's reflector sightings into one
    /// measurement file.
    Join(join_cmd::JoinArgs),
    /// Simulate the measurement file the real cell would give.
    Simulate(kin_cmds::SimulateArgs),
    /// Identify a robot's parameters from a measurement file.
    Calibrate(calib_cmds::CalibrateArgs),
    /// Observability: rank, dependent parameters and indices for a data set.
    Observe(calib_cmds::ObserveArgs),
    /// Choose measurement poses that maximise det(J^T J) (DETMAX).
    Plan(plan_cmd::PlanArgs),
    /// Predicted pose accuracy over the workspace of a calibration with a
    /// method at planned poses, before measuring.
    Predict(predict_cmd::PredictArgs),
    /// Pose accuracy by forward kinematics, before and after calibration.
    Validate(validate_cmd::ValidateArgs),
    /// Run the demonstration study on the built-in robot.
    Demo(kin_cmds::DemoArgs),
    /// Calibration methods as measured / constrained / free tables.
    Method(method_cmd::MethodArgs),
    /// Export a robot to a controller (LinuxCNC genhexkins, or JSON).
    Export(export_cmd::ExportArgs),
}

/// The conventions of the pose and measurement files a command reads
/// (and, for commands that write such files, of what they write).
#[derive(clap::Args, Clone, Default)]
pub struct FileArgs {
    /// Unit of positions and target points (default: the file's `# units:`
    /// line or an export's own unit, else mm).
    #[arg(long, value_enum)]
    pub units: Option<hexcal::io::table::LengthUnit>,
    /// Unit of angle columns: Euler angles, rotation vectors, encoders
    /// (default: the file's `# angles:` line, else deg, rotation vectors rad).
    #[arg(long, value_enum)]
    pub angles: Option<hexcal::io::table::AngleUnit>,
    /// Euler convention: zyx (Rz Ry Rx, columns rz,ry,rx) or xyz-fixed (PI's
    /// U, V, W: Rx(U) Ry(V) Rz(W), columns u,v,w) (default: the file's
    /// `# euler:` line or its columns, else zyx).
    #[arg(long, value_enum)]
    pub euler: Option<hexcal::io::table::EulerConvention>,
    /// The rigid body (OptiTrack) or segment (Vicon) of a motion-capture
    /// export that carries the measurement target.
    #[arg(long, value_name = "NAME")]
    pub body: Option<String>,
    /// Decimal mark of the numbers read (default: comma in ';'-delimited
    /// files, else point).
    #[arg(long, value_enum)]
    pub decimal: Option<hexcal::io::table::DecimalMark>,
}

impl FileArgs {
    /// Read options for a command's inputs: a file that states another
    /// convention than an option is an error.
    pub fn read(&self) -> hexcal::io::table::ReadOptions {
        hexcal::io::table::ReadOptions {
            units: self.units,
            angles: self.angles,
            euler: self.euler,
            body: self.body.clone(),
            file_wins: false,
            decimal: self.decimal,
        }
    }

    /// Read options for the inputs of a command whose options describe its
    /// outputs: a file that states its conventions is read by them.
    pub fn read_inputs_of_writer(&self) -> hexcal::io::table::ReadOptions {
        hexcal::io::table::ReadOptions {
            file_wins: true,
            ..self.read()
        }
    }

    /// The format of the pose columns a command writes.
    pub fn format(
        &self,
        rotation: Option<hexcal::io::table::RotationFormat>,
    ) -> hexcal::io::table::PoseFormat {
        hexcal::io::table::PoseFormat::new(
            hexcal::io::table::Conventions {
                units: self.units.unwrap_or_default(),
                angles: self.angles,
                euler: self.euler.unwrap_or_default(),
            },
            rotation.unwrap_or_default(),
        )
    }
}

/// Where predicted errors are evaluated (`predict`, `plan --criterion
/// i|g`): the poses, the frame and the tool point.
#[derive(clap::Args)]
pub struct EvaluationArgs {
    /// Evaluation poses (default: the workspace grid).
    #[arg(long, value_name = "POSES.csv", conflicts_with = "grid")]
    pub at: Option<PathBuf>,
    /// Grid points per axis of the workspace box (x, y, z; rotations at
    /// home): N^3 evaluation poses.
    #[arg(long, value_name = "N", default_value_t = 5)]
    pub grid: usize,
    /// The frame: base (the robot's, as its gauge fixes it: the
    /// controller's), device (the platform in the device's frame) or
    /// target (the measured target in the device's frame: what a pose
    /// device sees and validate compares).
    #[arg(long, value_enum, default_value = "base")]
    pub frame: hexcal::design::predict::Frame,
    /// The tool point whose position error counts (platform frame, mm).
    #[arg(long, num_args = 3, allow_hyphen_values = true, value_names = ["X", "Y", "Z"], default_values_t = [0.0, 0.0, 0.0])]
    pub tool: Vec<f64>,
}

impl EvaluationArgs {
    /// The `--at` poses, else the workspace grid of `--grid`.
    pub fn poses(
        &self,
        robot: &hexcal::robot::Robot,
        read: &hexcal::io::table::ReadOptions,
    ) -> Result<Vec<hexcal::robot::Pose>, CliError> {
        Ok(match &self.at {
            Some(p) => load_poses(p, read)?.poses,
            None => hexcal::design::predict::grid(robot, self.grid),
        })
    }

    /// The tool point.
    pub fn tool(&self) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(self.tool[0], self.tool[1], self.tool[2])
    }
}

/// The conventions of the pose files a command writes (and reads none).
#[derive(clap::Args, Clone, Default)]
pub struct WriteArgs {
    /// Unit of the positions written.
    #[arg(long, value_enum, default_value = "mm")]
    pub units: hexcal::io::table::LengthUnit,
    /// Unit of the angles written (default: deg; rad for --rotation rotvec).
    #[arg(long, value_enum)]
    pub angles: Option<hexcal::io::table::AngleUnit>,
    /// Euler convention of the angles written: zyx (rz,ry,rx) or
    /// xyz-fixed (PI's u,v,w).
    #[arg(long, value_enum, default_value = "zyx")]
    pub euler: hexcal::io::table::EulerConvention,
    #[command(flatten)]
    pub rotation: RotationArg,
}

impl WriteArgs {
    /// The format of the pose columns written.
    pub fn format(&self) -> hexcal::io::table::PoseFormat {
        FileArgs {
            units: Some(self.units),
            angles: self.angles,
            euler: Some(self.euler),
            body: None,
            decimal: None,
        }
        .format(self.rotation.rotation)
    }
}

/// The rotation representation of the pose columns a command writes.
#[derive(clap::Args, Clone, Default)]
pub struct RotationArg {
    /// Rotation columns written: euler-zyx (three Euler angles in the
    /// --euler convention), quaternion (qw,qx,qy,qz) or rotvec (wx,wy,wz).
    #[arg(long, value_enum)]
    pub rotation: Option<hexcal::io::table::RotationFormat>,
}

/// Standard deviations overriding a noise model's.
#[derive(clap::Args)]
pub struct SigmaArgs {
    /// The external measuring device, for its default accuracies: cmm
    /// (0.005 mm per point coordinate), laser-tracker (0.015 mm), mocap
    /// (0.15 mm); --sigma-device and --sigma-point override them.
    #[arg(long, value_enum)]
    device: Option<hexcal::sensors::Device>,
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
    /// The overrides as the library takes them.
    pub fn overrides(&self) -> hexcal::sensors::SigmaOverrides {
        hexcal::sensors::SigmaOverrides {
            device: self.device,
            leg: self.sigma_leg,
            encoder: self.sigma_encoder,
            device_point: self.sigma_device,
            point: self.sigma_point,
        }
    }

    /// Apply the overrides; zero is accepted only when `allow_zero`.
    pub fn apply(
        &self,
        n: &mut hexcal::sensors::NoiseModel,
        allow_zero: bool,
    ) -> Result<(), CliError> {
        self.overrides()
            .apply(n, allow_zero)
            .map_err(|e| CliError(format!("{}: {e}", sigma_flag(e.which))))
    }
}

/// The command-line flag of a standard deviation.
pub fn sigma_flag(which: hexcal::sensors::Sigma) -> &'static str {
    use hexcal::sensors::Sigma;
    match which {
        Sigma::Leg => "--sigma-leg",
        Sigma::Encoder => "--sigma-encoder",
        Sigma::DevicePoint => "--sigma-device",
        Sigma::Point => "--sigma-point",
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
    progress::set_quiet(cli.quiet);
    let done = |r: Result<(), CliError>| r.map(|()| Outcome::Trusted);
    let result = match cli.command {
        Command::ExampleRobot(a) => done(kin_cmds::example_robot(a)),
        Command::NewRobot(a) => done(new_robot_cmd::new_robot(a)),
        Command::Ik(a) => done(kin_cmds::ik(a)),
        Command::Fk(a) => done(kin_cmds::fk(a)),
        Command::Workspace(a) => done(workspace_cmd::workspace_cmd(a)),
        Command::Perturb(a) => done(kin_cmds::perturb(a)),
        Command::Poses(a) => done(kin_cmds::poses(a)),
        Command::Simulate(a) => done(kin_cmds::simulate(a)),
        Command::Join(a) => done(join_cmd::join_cmd(a)),
        Command::Calibrate(a) => calib_cmds::calibrate_cmd(a),
        Command::Observe(a) => calib_cmds::observe_cmd(a),
        Command::Plan(a) => done(plan_cmd::plan_cmd(a)),
        Command::Predict(a) => done(predict_cmd::predict_cmd(a)),
        Command::Validate(a) => done(validate_cmd::validate_cmd(a)),
        Command::Demo(a) => done(kin_cmds::demo(a)),
        Command::Method(a) => done(method_cmd::method_cmd(a)),
        Command::Export(a) => done(export_cmd::export_cmd(a)),
    };
    match result {
        Ok(o) => o.status(),
        Err(CliError(msg)) => {
            eprintln!("hexcal: error: {msg}");
            2
        }
    }
}

/// What a finished command's result means: its exit status.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Exit 0: the result can be trusted.
    Trusted,
    /// Exit 3: written, but a sanity gate failed (see the warnings).
    Untrusted,
    /// Exit 4: written; some unknowns were not identifiable and were held.
    RankDeficient,
}

impl Outcome {
    /// The exit status.
    pub fn status(self) -> i32 {
        match self {
            Outcome::Trusted => 0,
            Outcome::Untrusted => 3,
            Outcome::RankDeficient => 4,
        }
    }
}

impl From<hexcal::calib::Verdict> for Outcome {
    fn from(v: hexcal::calib::Verdict) -> Outcome {
        use hexcal::calib::Verdict;
        match v {
            Verdict::Trusted => Outcome::Trusted,
            Verdict::Untrusted => Outcome::Untrusted,
            Verdict::RankDeficient => Outcome::RankDeficient,
        }
    }
}

/// Print gate warnings on stderr: the finding, its likely causes, advice.
pub fn warn_gates(warnings: &[hexcal::calib::verdict::GateWarning]) {
    for w in warnings {
        warn(&w.message);
        let causes: Vec<&str> = w.likely_causes.iter().map(|c| c.text()).collect();
        if !causes.is_empty() {
            eprintln!("  likely causes: {}", causes.join("; "));
        }
        for a in &w.advice {
            eprintln!("  {a}");
        }
    }
}

/// Print a note on stderr: a remark that is no reason for distrust.
pub fn note(msg: &str) {
    eprintln!("hexcal: note: {msg}");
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
    opts: &hexcal::io::table::ReadOptions,
) -> Result<hexcal::io::table::Dataset, CliError> {
    let mut data = hexcal::io::table::read_dataset_with(path, opts)?;
    data.warnings.iter().for_each(|w| warn(w));
    data.apply_sensor_maps(&robot.setup.sensors);
    Ok(data)
}

/// Read a pose file and print its warnings.
pub fn load_poses(
    path: &Path,
    opts: &hexcal::io::table::ReadOptions,
) -> Result<hexcal::io::table::PoseFile, CliError> {
    let pf = hexcal::io::table::read_poses_with(path, opts)?;
    pf.warnings.iter().for_each(|w| warn(w));
    Ok(pf)
}

/// Read a robot file, warning of leg frames that do not point along the
/// legs at home.
pub fn load_robot(path: &Path) -> Result<Robot, CliError> {
    let robot = robot_file::read_robot(path)?;
    for w in hexcal::generate::leg_frame_warnings(&robot) {
        warn(&format!("{}: {w}", path.display()));
    }
    Ok(robot)
}

/// A `--method` value: a built-in name, or a method file.
pub fn load_method(value: &str) -> Result<hexcal::method::MethodSpec, CliError> {
    use hexcal::io::method_file::{method_by_name_or_file, MethodChoiceError};
    method_by_name_or_file(value).map_err(|e| match e {
        MethodChoiceError::File(f) => CliError(f.to_string()),
        e => CliError(format!("--method: {e}")),
    })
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

/// [`emit`] for a text made of parts (formatted in parallel), written in
/// order without joining them.
pub fn emit_parts(
    out: &Option<PathBuf>,
    inputs: &[(&str, &Path)],
    parts: &[String],
) -> Result<(), CliError> {
    match out {
        Some(path) => {
            atomic::check_not_input(path, inputs)?;
            let bytes: Vec<&[u8]> = parts.iter().map(|p| p.as_bytes()).collect();
            atomic::write_atomic_parts(path, &bytes)?;
            Ok(())
        }
        None => parts.iter().try_for_each(|p| print(p)),
    }
}

/// Check up front that no output path names an input file, before any work.
pub fn check_outputs(outs: &[&Option<PathBuf>], inputs: &[(&str, &Path)]) -> Result<(), CliError> {
    for out in outs.iter().copied().flatten() {
        atomic::check_not_input(out, inputs)?;
        atomic::check_writable(out)?;
    }
    Ok(())
}
