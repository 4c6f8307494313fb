//! Export to a controller (`hexcal export`). A controller's hexapod model is
//! simpler than hexcal's: a strut is the straight segment between a base
//! point and a platform point, with no U-joint defects. The export writes
//! that model (LinuxCNC `genhexkins` HAL parameters, or a plain JSON table)
//! and measures, over the workspace box, how far its leg lengths are from
//! hexcal's full model.

use crate::kinematics::Kinematics;
use crate::robot::{Pose, Robot};
use nalgebra::Vector3;
use rand::Rng;
use serde::Serialize;
use std::fmt::Write as _;

/// The controller's model: strut ends, and the sensor map per leg.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ControllerModel {
    /// Base strut ends `a_i`, base frame (mm).
    pub base: [[f64; 3]; 6],
    /// Platform strut ends `b_i`, platform frame (mm).
    pub platform: [[f64; 3]; 6],
    /// Leg-sensor offsets `l_i` (mm): strut length = gain * reading + offset.
    pub offset_mm: [f64; 6],
    /// Leg-sensor gains (mm per sensor unit).
    pub gain: [f64; 6],
}

/// The controller model of a robot: its `a_i`, `b_i`, `l_i`, gains.
pub fn controller_model(robot: &Robot) -> ControllerModel {
    let legs = &robot.geometry.legs;
    let v = |p: &Vector3<f64>| [p[0], p[1], p[2]];
    ControllerModel {
        base: std::array::from_fn(|i| v(&legs[i].a)),
        platform: std::array::from_fn(|i| v(&legs[i].b)),
        offset_mm: std::array::from_fn(|i| legs[i].l),
        gain: std::array::from_fn(|i| legs[i].gain),
    }
}

impl ControllerModel {
    /// Strut lengths at a pose: `|p + R b_i - a_i|`.
    pub fn lengths(&self, pose: &Pose) -> [f64; 6] {
        std::array::from_fn(|i| {
            let b = Vector3::from(self.platform[i]);
            let a = Vector3::from(self.base[i]);
            (pose.p + pose.r * b - a).norm()
        })
    }
}

/// Largest leg-length difference between the full model and the
/// controller model over the workspace box.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Difference {
    /// Largest absolute difference (mm).
    pub max_mm: f64,
    /// The leg (1..6) where it occurs.
    pub leg: usize,
    /// The pose `[x, y, z, rz, ry, rx]` (mm, deg) where it occurs.
    pub pose: [f64; 6],
    /// Reachable poses compared.
    pub samples: usize,
}

/// Random poses drawn in the box besides its 64 corners and home.
pub const RANDOM_SAMPLES: usize = 4000;

/// The largest difference over the home pose, the 64 corners of the
/// workspace box and [`RANDOM_SAMPLES`] poses drawn uniformly in it (seed
/// 1); unreachable poses are skipped.
pub fn difference(robot: &Robot, model: &ControllerModel) -> Difference {
    let kin = Kinematics::new(robot);
    let ws = &robot.workspace;
    let ranges = ws.ranges();
    let mut offsets: Vec<[f64; 6]> = vec![[0.0; 6]];
    for corner in 0..64usize {
        offsets.push(std::array::from_fn(|k| ranges[k][(corner >> k) & 1]));
    }
    let mut rng = crate::sim::rng(1);
    for _ in 0..RANDOM_SAMPLES {
        offsets.push(std::array::from_fn(|k| {
            let r = ranges[k];
            if r[1] > r[0] {
                rng.random_range(r[0]..=r[1])
            } else {
                r[0]
            }
        }));
    }
    let mut worst = Difference {
        max_mm: 0.0,
        leg: 1,
        pose: [0.0; 6],
        samples: 0,
    };
    for o in &offsets {
        let pose = ws.pose_at(o);
        let Ok(j) = kin.inverse_checked(&pose) else {
            continue;
        };
        worst.samples += 1;
        let simple = model.lengths(&pose);
        for i in 0..6 {
            let d = (j.q[i][2] - simple[i]).abs();
            if d > worst.max_mm {
                worst.max_mm = d;
                worst.leg = i + 1;
                worst.pose = pose.to_file_row();
            }
        }
    }
    worst
}

/// The header comment lines both formats start with (`prefix` is the
/// comment mark).
fn header_lines(robot: &Robot, diff: &Difference, prefix: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{prefix} hexcal export of '{}'", robot.name);
    let _ = writeln!(
        s,
        "{prefix} largest leg-length difference between hexcal's full model and this model over the workspace box: {:.6} mm (leg {}, at x y z rz ry rx = {:?}; {} reachable poses)",
        diff.max_mm, diff.leg, diff.pose, diff.samples
    );
    let _ = writeln!(
        s,
        "{prefix} strut length = gain * sensor reading + offset (mm); base points in the base frame, platform points in the platform frame"
    );
    s
}

/// LinuxCNC `genhexkins` HAL parameters: `setp genhexkins.base.N.x` ...
/// and `setp genhexkins.platform.N.x` ..., N = 0..5, with the sensor
/// gains and offsets as comments for the joints' configuration.
pub fn linuxcnc(robot: &Robot, model: &ControllerModel, diff: &Difference) -> String {
    let mut s = header_lines(robot, diff, "#");
    let mut buf = ryu::Buffer::new();
    let mut num = |x: f64| buf.format(if x == 0.0 { 0.0 } else { x }).to_string();
    for (table, points) in [("base", &model.base), ("platform", &model.platform)] {
        for (n, p) in points.iter().enumerate() {
            for (axis, v) in ["x", "y", "z"].iter().zip(p) {
                let _ = writeln!(s, "setp genhexkins.{table}.{n}.{axis} {}", num(*v));
            }
        }
    }
    for n in 0..6 {
        let _ = writeln!(
            s,
            "# joint {n}: strut length = {} * reading + {} mm",
            num(model.gain[n]),
            num(model.offset_mm[n])
        );
    }
    s
}

/// The JSON export (`format = "hexcal-export/1"`).
#[derive(Serialize)]
pub struct JsonExport<'a> {
    /// `hexcal-export/1`.
    pub format: &'static str,
    /// The robot's name.
    pub robot: &'a str,
    /// What the numbers are.
    pub description: &'static str,
    /// The model.
    #[serde(flatten)]
    pub model: &'a ControllerModel,
    /// Its difference from the full model.
    pub difference: &'a Difference,
}

/// The JSON text of the export.
pub fn json(robot: &Robot, model: &ControllerModel, diff: &Difference) -> String {
    crate::report::json_text(&JsonExport {
        format: "hexcal-export/1",
        robot: &robot.name,
        description: "strut i runs from base[i] (base frame, mm) to platform[i] (platform frame, mm); strut length = gain[i] * sensor reading + offset_mm[i]",
        model,
        difference: diff,
    })
}
