//! `hexcal new-robot`: a complete robot file for the common 6-6 design
//! from a few numbers.

use super::{check_outputs, emit, CliError};
use clap::Args;
use hexcal::generate::{self, Design, JointAngles, LegZero};
use hexcal::io::robot_file::robot_to_toml;
use hexcal::params::Target;
use nalgebra::Vector3;
use std::path::PathBuf;

/// What a zero leg reading means, on the command line.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum ZeroArg {
    /// The sensor reads the leg length (l = 0).
    Length,
    /// The sensor reads 0 at home (l = the home leg length).
    Home,
}

/// `hexcal new-robot`
#[derive(Args)]
pub struct NewRobotArgs {
    /// Name written in the file.
    #[arg(long, default_value = "6-6 platform")]
    name: String,
    /// Radius of the circle of base joints (mm).
    #[arg(long)]
    base_radius: f64,
    /// Radius of the circle of platform joints (mm).
    #[arg(long)]
    platform_radius: f64,
    /// Half-angle of a pair of base joints (deg): pairs at FIRST + 120 k.
    #[arg(long, requires = "platform_half_angle", conflicts_with = "base_angles")]
    base_half_angle: Option<f64>,
    /// Half-angle of a pair of platform joints (deg).
    #[arg(long, requires = "base_half_angle")]
    platform_half_angle: Option<f64>,
    /// Centre of the first pair of joints, base and platform (deg).
    #[arg(long, default_value_t = 0.0, value_name = "DEG")]
    first_pair: f64,
    /// Six explicit base-joint angles, legs 1..6 (deg), instead of pairs.
    #[arg(
        long,
        num_args = 6,
        requires = "platform_angles",
        allow_hyphen_values = true
    )]
    base_angles: Vec<f64>,
    /// Six explicit platform-joint angles, legs 1..6 (deg).
    #[arg(
        long,
        num_args = 6,
        requires = "base_angles",
        allow_hyphen_values = true
    )]
    platform_angles: Vec<f64>,
    /// Height of the platform frame above the base frame at home (mm).
    #[arg(long)]
    home_height: f64,
    /// Stroke of the actuated joint: MIN MAX (mm).
    #[arg(long, num_args = 2, value_names = ["MIN", "MAX"])]
    stroke: Vec<f64>,
    /// Largest U-joint angle (deg).
    #[arg(long, default_value_t = 35.0)]
    ujoint: f64,
    /// Largest spherical-joint angle (deg).
    #[arg(long, default_value_t = 35.0)]
    sjoint: f64,
    /// Workspace offsets from home in x: MIN MAX (mm; default +-10 % of the platform radius).
    #[arg(long, num_args = 2, allow_hyphen_values = true, value_names = ["MIN", "MAX"])]
    x: Vec<f64>,
    /// Workspace offsets in y (mm; default +-10 % of the platform radius).
    #[arg(long, num_args = 2, allow_hyphen_values = true, value_names = ["MIN", "MAX"])]
    y: Vec<f64>,
    /// Workspace offsets in z (mm; default +-10 % of the stroke range).
    #[arg(long, num_args = 2, allow_hyphen_values = true, value_names = ["MIN", "MAX"])]
    z: Vec<f64>,
    /// Workspace rotations rz: MIN MAX (deg; default +-5).
    #[arg(long, num_args = 2, allow_hyphen_values = true, value_names = ["MIN", "MAX"])]
    rz: Vec<f64>,
    /// Workspace rotations ry (deg; default +-5).
    #[arg(long, num_args = 2, allow_hyphen_values = true, value_names = ["MIN", "MAX"])]
    ry: Vec<f64>,
    /// Workspace rotations rx (deg; default +-5).
    #[arg(long, num_args = 2, allow_hyphen_values = true, value_names = ["MIN", "MAX"])]
    rx: Vec<f64>,
    /// Leg-sensor gain in mm per sensor unit: one value for all legs, or six.
    #[arg(long, num_args = 1..=6, default_values_t = [1.0])]
    gain: Vec<f64>,
    /// What a zero leg reading means.
    #[arg(long, value_enum, default_value = "length")]
    zero: ZeroArg,
    /// Device target frame a0 on the base: X Y Z (mm).
    #[arg(long, num_args = 3, allow_hyphen_values = true, default_values_t = [0.0, 0.0, 0.0])]
    a0: Vec<f64>,
    /// Orientation of a0: AZ AY AX (deg).
    #[arg(long, num_args = 3, allow_hyphen_values = true, default_values_t = [0.0, 0.0, 0.0])]
    ra0: Vec<f64>,
    /// Device target frame b0 on the platform: X Y Z (mm).
    #[arg(long, num_args = 3, allow_hyphen_values = true, default_values_t = [0.0, 0.0, 0.0])]
    b0: Vec<f64>,
    /// Orientation of b0: AZ AY AX (deg).
    #[arg(long, num_args = 3, allow_hyphen_values = true, default_values_t = [0.0, 0.0, 0.0])]
    rb0: Vec<f64>,
    /// Target points on the platform (reflectors), platform frame, mm:
    /// "x,y,z; x,y,z; ..." (written as `[target] points`).
    #[arg(long, value_name = "\"x,y,z; ...\"", allow_hyphen_values = true)]
    points: Option<String>,
    /// Output robot file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
}

fn range(v: &[f64], default: f64) -> [f64; 2] {
    match v {
        [a, b] => [*a, *b],
        _ => [-default, default],
    }
}

fn vec3(v: &[f64]) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

fn design(a: &NewRobotArgs) -> Result<Design, CliError> {
    let angles = match (a.base_half_angle, a.platform_half_angle, a.base_angles.as_slice()) {
        (Some(base_half), Some(platform_half), _) => JointAngles::Pairs {
            first: a.first_pair,
            base_half,
            platform_half,
        },
        (None, None, [_, _, _, _, _, _]) => JointAngles::Explicit {
            base: a.base_angles.clone().try_into().expect("six"),
            platform: a.platform_angles.clone().try_into().expect("six"),
        },
        _ => {
            return Err(CliError(
                "give the joint angles: --base-half-angle and --platform-half-angle, or --base-angles and --platform-angles (six each)".into(),
            ))
        }
    };
    let gains: [f64; 6] = match a.gain.as_slice() {
        [g] => [*g; 6],
        [_, _, _, _, _, _] => a.gain.clone().try_into().expect("six"),
        g => {
            return Err(CliError(format!(
                "--gain: expected one value or six, found {}",
                g.len()
            )))
        }
    };
    let stroke = match a.stroke.as_slice() {
        [lo, hi] => [*lo, *hi],
        _ => return Err(CliError("--stroke: expected MIN MAX (mm)".into())),
    };
    let deg = f64::to_radians;
    Ok(Design {
        name: a.name.clone(),
        base_radius: a.base_radius,
        platform_radius: a.platform_radius,
        angles,
        home_height: a.home_height,
        stroke,
        ujoint: a.ujoint,
        sjoint: a.sjoint,
        xyz: [
            range(&a.x, 0.1 * a.platform_radius),
            range(&a.y, 0.1 * a.platform_radius),
            range(&a.z, 0.1 * (stroke[1] - stroke[0])),
        ],
        rotations: [range(&a.rz, 5.0), range(&a.ry, 5.0), range(&a.rx, 5.0)],
        gains,
        zero: match a.zero {
            ZeroArg::Length => LegZero::Length,
            ZeroArg::Home => LegZero::Home,
        },
        target: Target {
            a0: vec3(&a.a0),
            ra0: vec3(&a.ra0).map(deg),
            b0: vec3(&a.b0),
            rb0: vec3(&a.rb0).map(deg),
            points: match &a.points {
                Some(text) => parse_points(text)?,
                None => Vec::new(),
            },
        },
    })
}

/// `--points "x,y,z; x,y,z; ..."`: each point three finite numbers (mm).
fn parse_points(text: &str) -> Result<Vec<Vector3<f64>>, CliError> {
    let mut out = Vec::new();
    for (k, part) in text.split(';').enumerate() {
        let part = part.trim();
        if part.is_empty() && k > 0 {
            continue; // a trailing ';'
        }
        let v: Vec<f64> = part
            .split(',')
            .map(|x| x.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<Vec<f64>>>()
            .filter(|v| v.len() == 3)
            .ok_or_else(|| {
                CliError(format!(
                    "--points: point {} is '{part}': expected three numbers x,y,z (mm, platform frame), points separated by ';'",
                    k + 1
                ))
            })?;
        out.push(Vector3::new(v[0], v[1], v[2]));
    }
    if out.is_empty() {
        return Err(CliError(
            "--points: no point given: expected \"x,y,z; x,y,z; ...\"".into(),
        ));
    }
    Ok(out)
}

pub fn new_robot(a: NewRobotArgs) -> Result<(), CliError> {
    check_outputs(&[&a.out], &[])?;
    let d = design(&a)?;
    let robot = generate::robot(&d)?;
    let angles = match &d.angles {
        JointAngles::Pairs {
            first,
            base_half,
            platform_half,
        } => format!("pairs at {first} + 120 k deg, half-angles {base_half} (base) and {platform_half} (platform) deg"),
        JointAngles::Explicit { base, platform } => {
            format!("base joints at {base:?} deg, platform joints at {platform:?} deg")
        }
    };
    let text = format!(
        "# hexcal new-robot: base radius {} mm, platform radius {} mm, {angles}, home height {} mm; leg frames along the legs at home\n{}",
        d.base_radius,
        d.platform_radius,
        d.home_height,
        robot_to_toml(&robot)
    );
    emit(&a.out, &[], &text)
}
