//! Checks of a data set against its robot file made when the model cannot
//! be evaluated at the file's parameters (a platform pose that cannot be
//! fitted to the readings): each names what it compared and what its
//! finding suggests. Three mistakes look alike there: a device frame far
//! from the device, lengths in another unit, and leg sensors zeroed at
//! home against a file that expects leg lengths.

use crate::io::table::Dataset;
use crate::kinematics::Kinematics;
use crate::method::{DeviceKind, MethodSpec};
use crate::robot::Robot;
use nalgebra::Vector3;

/// One check and its finding.
#[derive(Clone, Debug, PartialEq)]
pub struct Check {
    /// What was checked.
    pub name: &'static str,
    /// Whether the data look right in this respect.
    pub passed: bool,
    /// What was found, and what it suggests.
    pub finding: String,
}

/// The checks of `data` against `robot` for a method `spec`.
pub fn start_checks(robot: &Robot, data: &Dataset, spec: &MethodSpec) -> Vec<Check> {
    let kin = Kinematics::new(robot);
    let mut out = Vec::new();
    if let Some(c) = leg_zero(&kin, robot, data) {
        out.push(c);
    }
    if spec.device == DeviceKind::Points {
        if let Some(c) = point_scale(robot, data) {
            out.push(c);
        }
    }
    if spec.device != DeviceKind::None {
        if let Some(c) = device_frame(&kin, robot, data) {
            out.push(c);
        }
    }
    out
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

/// Leg readings against those the robot file gives at home.
fn leg_zero(kin: &Kinematics, robot: &Robot, data: &Dataset) -> Option<Check> {
    let legs = data.legs.as_ref()?;
    let home = kin.inverse(&robot.workspace.home()).ok()?;
    let expected = kin.readings(&home).legs;
    let seen: [f64; 6] =
        std::array::from_fn(|i| median(legs.iter().map(|l| l[i]).collect()).unwrap_or(f64::NAN));
    let stroke = robot.limits.stroke[1] - robot.limits.stroke[0];
    let off: Vec<f64> = (0..6)
        .map(|i| (seen[i] - expected[i]) * robot.geometry.legs[i].gain)
        .collect();
    let worst = off.iter().map(|d| d.abs()).fold(0.0, f64::max);
    let passed = worst <= stroke;
    let finding = if passed {
        format!(
            "leg readings: median within {worst:.1} mm of the robot file's home readings (stroke {stroke:.1} mm): consistent"
        )
    } else if seen.iter().all(|s| {
        s.abs() * 4.0
            < expected
                .iter()
                .map(|e| e.abs())
                .fold(f64::INFINITY, f64::min)
    }) {
        format!(
            "leg readings: median near 0 ({:.1} .. {:.1}) where the robot file expects {:.1} .. {:.1} at home: sensors zeroed at home? Write l = the home leg lengths (hexcal new-robot --zero home)",
            seen.iter().copied().fold(f64::INFINITY, f64::min),
            seen.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            expected.iter().copied().fold(f64::INFINITY, f64::min),
            expected.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        )
    } else {
        format!(
            "leg readings: median {worst:.1} mm from the robot file's home readings, more than the stroke ({stroke:.1} mm): check the leg offsets l and gains, and the columns L1..L6"
        )
    };
    Some(Check {
        name: "leg readings",
        passed,
        finding,
    })
}

/// Distances between the reflectors seen against the robot file's.
fn point_scale(robot: &Robot, data: &Dataset) -> Option<Check> {
    let t = &robot.geometry.target.points;
    let n = data.point_count.min(t.len());
    let mut ratios = Vec::new();
    for k in 0..data.len() {
        let p = data.points_at(k);
        for a in 0..n {
            for b in a + 1..n {
                let model = (t[a] - t[b]).norm();
                if model > 0.0 {
                    ratios.push((p[a] - p[b]).norm() / model);
                }
            }
        }
    }
    let r = median(ratios)?;
    let passed = (0.8..=1.25).contains(&r);
    let unit = [
        (1e-3, "--units m"),
        (1e-1, "--units cm"),
        (1.0 / 25.4, "inches"),
    ]
    .into_iter()
    .find(|(f, _)| (r / f - 1.0).abs() < 0.2)
    .map(|(_, u)| u);
    let finding = match (passed, unit) {
        (true, _) => format!("reflector distances: {r:.3} times the robot file's: consistent"),
        (false, Some(u)) => format!(
            "reflector distances: {r:.4} times the robot file's: the readings are not in mm ({u}, or a '# units:' line)"
        ),
        (false, None) => format!(
            "reflector distances: {r:.4} times the robot file's: check the [target] points and the unit of the readings"
        ),
    };
    Some(Check {
        name: "units",
        passed,
        finding,
    })
}

/// Where the readings put the device against the robot file's frame.
fn device_frame(kin: &Kinematics, robot: &Robot, data: &Dataset) -> Option<Check> {
    let home = robot.workspace.home();
    let (seen, model): (Vec<Vector3<f64>>, Vector3<f64>) = if let Some(d) = &data.device {
        (d.iter().map(|r| r.p).collect(), kin.device_reading(&home).p)
    } else {
        let pts = kin.device_points(&home);
        let c = pts.iter().sum::<Vector3<f64>>() / pts.len().max(1) as f64;
        let seen = (0..data.len())
            .map(|k| {
                let p: Vec<&Vector3<f64>> = data
                    .points_at(k)
                    .iter()
                    .filter(|p| p.x.is_finite())
                    .collect();
                p.iter().copied().sum::<Vector3<f64>>() / p.len().max(1) as f64
            })
            .collect();
        (seen, c)
    };
    let centre = seen.iter().sum::<Vector3<f64>>() / seen.len().max(1) as f64;
    let far = (centre - model).norm();
    let reach = robot
        .workspace
        .xyz
        .iter()
        .map(|r| r[1] - r[0])
        .fold(0.0, f64::max);
    let passed = far <= 2.0 * reach.max(1.0);
    let finding = if passed {
        format!("device frame: the readings lie {far:.1} mm from where the robot file's a0 puts the platform: consistent")
    } else {
        format!(
            "device frame: the readings lie {far:.1} mm from where the robot file's a0 puts the platform (workspace {reach:.1} mm): calibrate registers the frame from the data; where that fails, set [target] a0, ra0 near the device's pose"
        )
    };
    Some(Check {
        name: "device frame",
        passed,
        finding,
    })
}
