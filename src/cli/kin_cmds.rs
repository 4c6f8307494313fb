//! Commands of the robot model and simulation: `example-robot`, `ik`, `fk`,
//! `perturb`, `poses`, `simulate`.

use super::{check_outputs, emit, load_robot, CliError};
use clap::{Args, ValueEnum};
use hexcal::io::robot_file::robot_to_toml;
use hexcal::io::table::{self, encoder_columns, joint_columns, leg_columns, Group};
use hexcal::kinematics::{fk, Kinematics};
use hexcal::robot::Pose;
use hexcal::sensors::NoiseModel;
use hexcal::sim;
use std::path::PathBuf;

/// `hexcal example-robot`
#[derive(Args)]
pub struct ExampleRobotArgs {
    /// Write to this file instead of stdout.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn example_robot(a: ExampleRobotArgs) -> Result<(), CliError> {
    let text = format!(
        "# The built-in example robot of hexcal (see README.md).\n{}",
        robot_to_toml(&hexcal::robot::example_robot())
    );
    emit(&a.out, &[], &text)
}

/// `hexcal ik`
#[derive(Args)]
pub struct IkArgs {
    /// Robot file.
    #[arg(long)]
    robot: PathBuf,
    /// Pose file (x,y,z,rz,ry,rx).
    #[arg(long)]
    poses: PathBuf,
    #[command(flatten)]
    files: super::FileArgs,
    /// Also write the device's reading at each pose (target frame b0 in
    /// a0: x, y, z and these rotation columns), as a noise-free
    /// measurement file has it.
    #[command(flatten)]
    rotation: super::RotationArg,
    /// Output file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn ik(a: IkArgs) -> Result<(), CliError> {
    let inputs = [
        ("--robot", a.robot.as_path()),
        ("--poses", a.poses.as_path()),
    ];
    check_outputs(&[&a.out], &inputs)?;
    let robot = load_robot(&a.robot)?;
    let pf = super::load_poses(&a.poses, &a.files.read_inputs_of_writer())?;
    let format = a.files.format(a.rotation.rotation);
    let kin = Kinematics::new(&robot);
    let mut header = leg_columns();
    header.extend(encoder_columns());
    header.extend(joint_columns());
    if a.rotation.rotation.is_some() {
        header.extend(format.columns());
    }
    let mut rows = Vec::with_capacity(pf.poses.len());
    for (pose, line) in pf.poses.iter().zip(&pf.lines) {
        let j = kin.inverse_checked(pose).map_err(|e| {
            CliError(format!(
                "{}:{line}: pose not reachable: {e}",
                a.poses.display()
            ))
        })?;
        let raw = hexcal::sensors::raw(&robot.setup.sensors, &kin.readings(&j))
            .map_err(|e| CliError(format!("{}:{line}: {e}", a.poses.display())))?;
        let mut row = table::readings_row(&raw, &format);
        let k = 1.0 / format.conventions.euler_to_rad();
        for q in &j.q {
            row.extend([q[0] * k, q[1] * k, q[2]]);
        }
        row.extend(j.sphere.iter().map(|s| s * k));
        if a.rotation.rotation.is_some() {
            format.cells(&kin.device_reading(pose), &mut row);
        }
        rows.push(row);
    }
    let mut text = table::CsvText::new(None);
    text.raw(&format.conventions.directives());
    text.header(&header);
    rows.iter().for_each(|r| text.row(r));
    emit(&a.out, &inputs, &text.finish())
}

/// `hexcal fk`
#[derive(Args)]
pub struct FkArgs {
    /// Robot file.
    #[arg(long)]
    robot: PathBuf,
    /// Measurement file with L1..L6 (and phi1.1..phi6.2 with --encoders).
    #[arg(long)]
    data: PathBuf,
    /// Closed form from leg readings plus U-joint encoders instead of Newton.
    #[arg(long, conflicts_with_all = ["start", "track"])]
    encoders: bool,
    /// Every real solution of each row (every assembly mode), one line per
    /// solution: row, solution, pose, det_sign, newton, within_limits.
    #[arg(long, conflicts_with_all = ["track", "encoders"])]
    all: bool,
    /// With --all: a JSON report of each row's root counts (real, complex,
    /// at_infinity, singular) and certificate.
    #[arg(long, requires = "all", value_name = "FILE")]
    report: Option<PathBuf>,
    /// Pose file of Newton start poses: one per row of --data (or, with
    /// --track, one for the first row). Default: the robot's home pose.
    #[arg(long, value_name = "POSEFILE")]
    start: Option<PathBuf>,
    /// Start each row from the previous row's solution, as a controller
    /// following a trajectory does.
    #[arg(long)]
    track: bool,
    #[command(flatten)]
    files: super::FileArgs,
    #[command(flatten)]
    rotation: super::RotationArg,
    /// Output pose file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The Newton starts of `hexcal fk`.
fn fk_starts(a: &FkArgs, rows: usize) -> Result<Option<Vec<Pose>>, CliError> {
    let Some(path) = &a.start else {
        return Ok(None);
    };
    let pf = super::load_poses(path, &a.files.read_inputs_of_writer())?;
    let want = if a.track { 1 } else { rows };
    if pf.poses.len() != want {
        return Err(CliError(format!(
            "{}: {} start poses; {} expected ({})",
            path.display(),
            pf.poses.len(),
            want,
            if a.track {
                "one, the start of the first row, with --track"
            } else {
                "one per row of --data"
            }
        )));
    }
    Ok(Some(pf.poses))
}

pub fn fk(a: FkArgs) -> Result<(), CliError> {
    let mut inputs = vec![("--robot", a.robot.as_path()), ("--data", a.data.as_path())];
    if let Some(s) = &a.start {
        inputs.push(("--start", s.as_path()));
    }
    check_outputs(&[&a.out, &a.report], &inputs)?;
    let robot = load_robot(&a.robot)?;
    let data = super::load_data(&robot, &a.data, &a.files.read_inputs_of_writer())?;
    let kin = Kinematics::new(&robot);
    let format = a.files.format(a.rotation.rotation);
    if a.all {
        data.require(&[Group::Legs], "fk --all")?;
        let starts = fk_starts(&a, data.len())?;
        return super::fk_all_cmd::run(&super::fk_all_cmd::FkAll {
            kin: &kin,
            legs: data.legs.as_ref().expect("checked"),
            lines: &data.lines,
            data: &a.data,
            starts: starts.as_deref(),
            format: &format,
            out: &a.out,
            report: &a.report,
            inputs: &inputs,
        });
    }
    if a.encoders {
        data.require(&[Group::Legs, Group::Encoders], "fk --encoders")?;
        let legs = data.legs.as_ref().expect("checked");
        let enc = data.encoders.as_ref().expect("checked");
        let poses = (0..data.len())
            .map(|k| {
                fk::closed_form(&kin, &legs[k], &enc[k]).map_err(|e| {
                    CliError(format!(
                        "{}:{}: forward kinematics failed: {e}",
                        a.data.display(),
                        data.lines[k]
                    ))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        return emit(&a.out, &inputs, &table::poses_text(&poses, &format));
    }
    data.require(&[Group::Legs], "fk")?;
    let legs = data.legs.as_ref().expect("checked");
    let given = fk_starts(&a, data.len())?;
    let starts = match (&given, a.track) {
        (Some(p), true) => fk::Starts::Track(p[0]),
        (None, true) => fk::Starts::Track(kin.home),
        (Some(p), false) => fk::Starts::PerRow(p),
        (None, false) => fk::Starts::Home,
    };
    let sols = fk::batch(&kin, legs, starts, &fk::NewtonOptions::default()).map_err(|e| {
        CliError(format!(
            "{}:{}: forward kinematics failed: {}",
            a.data.display(),
            data.lines[e.row],
            e.source
        ))
    })?;
    let changed: Vec<String> = sols
        .iter()
        .zip(&data.lines)
        .filter(|(s, _)| s.mode_changed)
        .map(|(_, l)| l.to_string())
        .collect();
    super::emit_parts(&a.out, &inputs, &fk_text(&sols, &format))?;
    if !changed.is_empty() {
        super::warn(&format!(
            "{}: {} row{} ended in another assembly mode than {} start (column assembly_mode_changed = 1): line{} {}",
            a.data.display(),
            changed.len(),
            if changed.len() == 1 { "" } else { "s" },
            if changed.len() == 1 { "its" } else { "their" },
            if changed.len() == 1 { "" } else { "s" },
            changed.iter().take(20).cloned().collect::<Vec<_>>().join(", ")
                + if changed.len() > 20 { ", ..." } else { "" }
        ));
    }
    Ok(())
}

/// The pose file of Newton solutions, with the assembly-mode flag: the
/// header, then rows formatted in parallel chunks.
fn fk_text(sols: &[fk::FkSolution], format: &table::PoseFormat) -> Vec<String> {
    let mut t = table::CsvText::new(Some(table::POSE_ROUNDING));
    t.raw(&format.conventions.directives());
    let mut header = format.columns();
    header.push(table::ASSEMBLY_MODE_COLUMN.to_string());
    t.header(&header);
    let chunks = hexcal::parallel::chunks(sols.len(), 16_384);
    let rows = hexcal::parallel::map_chunks(&chunks, |range| {
        let mut t = table::CsvText::new(Some(table::POSE_ROUNDING));
        // 96 bytes a row (about 80 are written), so the text rarely grows
        // by copying.
        t.reserve(range.len() * 8 * 12);
        let mut cells = Vec::with_capacity(8);
        for s in &sols[range] {
            cells.clear();
            format.cells(&s.pose, &mut cells);
            cells.push(if s.mode_changed { 1.0 } else { 0.0 });
            t.row(&cells);
        }
        t.finish()
    });
    std::iter::once(t.finish()).chain(rows).collect()
}

/// `hexcal perturb`
#[derive(Args)]
pub struct PerturbArgs {
    /// Nominal robot file.
    #[arg(long)]
    robot: PathBuf,
    /// Seed of the random errors.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Multiply the paper's error amplitudes by this factor.
    #[arg(long, default_value_t = 1.0)]
    scale: f64,
    /// Keep these parameters exact (names or globs, e.g. "d*" "beta*").
    #[arg(long, num_args = 1.., value_name = "NAME")]
    keep: Vec<String>,
    /// Output robot file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn perturb(a: PerturbArgs) -> Result<(), CliError> {
    let inputs = [("--robot", a.robot.as_path())];
    check_outputs(&[&a.out], &inputs)?;
    if !(a.scale.is_finite() && a.scale >= 0.0) {
        return Err(CliError(format!(
            "--scale: expected a finite number >= 0, found {}",
            a.scale
        )));
    }
    let mut robot = load_robot(&a.robot)?;
    let space = robot.geometry.space();
    let keep = super::param_set("--keep", &a.keep)?
        .mask(&space)
        .map_err(|e| CliError(format!("--keep: {e}")))?;
    let amp: Vec<f64> = sim::amplitudes(&robot.geometry)
        .iter()
        .map(|x| x * a.scale)
        .collect();
    robot.geometry = sim::perturb(&robot.geometry, &amp, &keep, &mut sim::rng(a.seed));
    robot.name = format!(
        "{} (perturbed: seed {}, scale {})",
        robot.name, a.seed, a.scale
    );
    let text = format!(
        "# hexcal perturb --seed {} --scale {}: paper amplitudes, uniform\n{}",
        a.seed,
        a.scale,
        robot_to_toml(&robot)
    );
    emit(&a.out, &inputs, &text)
}

/// `hexcal poses`
#[derive(Args)]
pub struct PosesArgs {
    /// Robot file (limits and workspace box).
    #[arg(long)]
    robot: PathBuf,
    /// Number of poses.
    #[arg(long)]
    count: usize,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[command(flatten)]
    write: super::WriteArgs,
    /// Output pose file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn poses(a: PosesArgs) -> Result<(), CliError> {
    let inputs = [("--robot", a.robot.as_path())];
    check_outputs(&[&a.out], &inputs)?;
    let robot = load_robot(&a.robot)?;
    let kin = Kinematics::new(&robot);
    let poses = sim::random_poses(&kin, &robot.workspace, a.count, &mut sim::rng(a.seed))?;
    let text = format!(
        "# hexcal poses --count {} --seed {}: uniform in the workspace box, unreachable ones rejected\n{}",
        a.count,
        a.seed,
        table::poses_text(&poses, &a.write.format())
    );
    emit(&a.out, &inputs, &text)
}

/// Sensor-noise choice of `hexcal simulate`.
#[derive(Clone, Copy, ValueEnum)]
pub enum NoiseChoice {
    /// Leg sensors 4 um, encoders 0.001 deg, device 5 um per target point.
    Paper,
    /// Exact readings.
    None,
}

/// `hexcal simulate`
#[derive(Args)]
pub struct SimulateArgs {
    /// Robot file of the actual (true) robot.
    #[arg(long)]
    robot: PathBuf,
    /// Pose file of the configurations to measure.
    #[arg(long)]
    poses: PathBuf,
    #[command(flatten)]
    files: super::FileArgs,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Noise model.
    #[arg(long, value_enum, default_value = "paper")]
    noise: NoiseChoice,
    #[command(flatten)]
    sigma: super::SigmaArgs,
    /// Write only the columns of this method (m1, m2, m3 or a method file)
    /// instead of every column.
    #[arg(long, value_name = "m1|m2|m2-distance|m3|FILE")]
    method: Option<String>,
    /// For a method with constrained joints: poses grouped in experiments of
    /// K, each moved onto its locks (the locked joints at the values of the
    /// experiment's first pose).
    #[arg(long, value_name = "K", default_value_t = 8)]
    per_experiment: usize,
    #[command(flatten)]
    rotation: super::RotationArg,
    /// Output measurement file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn simulate(a: SimulateArgs) -> Result<(), CliError> {
    let inputs = [
        ("--robot", a.robot.as_path()),
        ("--poses", a.poses.as_path()),
    ];
    check_outputs(&[&a.out], &inputs)?;
    let robot = load_robot(&a.robot)?;
    let pf = super::load_poses(&a.poses, &a.files.read_inputs_of_writer())?;
    let format = a.files.format(a.rotation.rotation);
    let spec = a.method.as_deref().map(super::load_method).transpose()?;
    let device = spec
        .as_ref()
        .map_or(hexcal::method::DeviceKind::Pose, |s| s.device);
    let mut noise = match a.noise {
        NoiseChoice::Paper => NoiseModel::for_device(device),
        NoiseChoice::None => NoiseModel::none(),
    };
    a.sigma.apply(&mut noise, true)?;
    let measuring = sim::Measuring {
        method: spec.as_ref(),
        noise,
        seed: a.seed,
        per_experiment: a.per_experiment,
        format,
    };
    let table = sim::measurement_table(&robot, &pf.poses, &measuring).map_err(|e| match e {
        sim::MeasureError::Unreachable { index, source } => CliError(format!(
            "{}:{}: pose not reachable: {source}",
            a.poses.display(),
            pf.lines[index]
        )),
        sim::MeasureError::Sensor { index, source } => CliError(format!(
            "{}:{}: {source}",
            a.poses.display(),
            pf.lines[index]
        )),
        e => CliError(e.to_string()),
    })?;
    if !table.replaced.is_empty() {
        let lines: Vec<String> = table
            .replaced
            .iter()
            .map(|&k| pf.lines[k].to_string())
            .collect();
        super::warn(&format!(
            "{}: the poses of lines {} could not be moved onto their experiments' locks within the limits; random poses that could replace them",
            a.poses.display(),
            lines.join(", ")
        ));
    }
    let mut text = table::CsvText::new(None);
    text.comment(&format!(
        "hexcal simulate --seed {} noise: leg {} mm, encoder {} deg, device {} mm per point, points {} mm (Gaussian standard deviations)",
        a.seed,
        noise.leg,
        noise.encoder.to_degrees(),
        noise.device_point,
        noise.point,
    ));
    text.raw(&format.conventions.directives());
    text.header(&table.header);
    table.rows.iter().for_each(|r| text.row(r));
    emit(&a.out, &inputs, &text.finish())
}

/// `hexcal demo`
#[derive(Args)]
pub struct DemoArgs {
    /// Seed of every random step.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder for the demo's files.
    #[arg(long, default_value = "hexcal-demo")]
    out: PathBuf,
    /// Candidate poses for planning each method's 16 poses.
    #[arg(long, default_value_t = 10_000)]
    candidates: usize,
    /// Planning margin from each stroke end, % of the stroke (as `plan --margin`).
    #[arg(long, default_value_t = 2.0)]
    margin: f64,
    /// Planning margin from each joint limit, deg (as `plan --angle-margin`).
    #[arg(long, default_value_t = 0.5)]
    angle_margin: f64,
}

pub fn demo(a: DemoArgs) -> Result<(), CliError> {
    for (flag, v) in [("--margin", a.margin), ("--angle-margin", a.angle_margin)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(CliError(format!(
                "{flag}: expected a finite number >= 0, found {v}"
            )));
        }
    }
    let opts = hexcal::study::StudyOptions {
        seed: a.seed,
        candidates: a.candidates,
        stroke_margin: a.margin / 100.0,
        angle_margin: a.angle_margin.to_radians(),
    };
    crate::cli::demo_cmd::run(&opts, &a.out)
}
