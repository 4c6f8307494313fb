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
    /// Strut length at sensor reading 0 (mm): strut length = gain *
    /// reading + offset. `l_i`, less the fold of a U-joint offset `d_i`.
    pub offset_mm: [f64; 6],
    /// Leg-sensor gains (mm per sensor unit).
    pub gain: [f64; 6],
    /// The constant part of each leg's U-joint offset effect folded into
    /// its offset (mm; 0 where `d_i = 0`): `l_i - offset_mm[i]`.
    pub folded_mm: [f64; 6],
}

/// The controller model of a robot: its `a_i`, `b_i` and gains, and
/// offsets `l_i` less the fold of each U-joint offset `d_i` (the midrange
/// over the workspace samples of the full model's leg length minus the
/// strut's: the best constant a strut model can add).
pub fn controller_model(robot: &Robot) -> ControllerModel {
    let legs = &robot.geometry.legs;
    let v = |p: &Vector3<f64>| [p[0], p[1], p[2]];
    let mut m = ControllerModel {
        base: std::array::from_fn(|i| v(&legs[i].a)),
        platform: std::array::from_fn(|i| v(&legs[i].b)),
        offset_mm: std::array::from_fn(|i| legs[i].l),
        gain: std::array::from_fn(|i| legs[i].gain),
        folded_mm: [0.0; 6],
    };
    if legs.iter().all(|l| l.d == 0.0) {
        return m;
    }
    let (lo, hi) = deviation_range(robot, &m, &samples(robot));
    for i in 0..6 {
        if legs[i].d != 0.0 && lo[i] <= hi[i] {
            m.folded_mm[i] = 0.5 * (lo[i] + hi[i]);
            m.offset_mm[i] = legs[i].l - m.folded_mm[i];
        }
    }
    m
}

/// Per leg, the smallest and largest full-model leg length minus strut
/// length over `poses` (mm).
fn deviation_range(robot: &Robot, m: &ControllerModel, poses: &[Pose]) -> ([f64; 6], [f64; 6]) {
    let kin = Kinematics::new(robot);
    let (mut lo, mut hi) = ([f64::INFINITY; 6], [f64::NEG_INFINITY; 6]);
    for pose in poses {
        let Ok(j) = kin.inverse_checked(pose) else {
            continue;
        };
        let simple = m.lengths(pose);
        for i in 0..6 {
            let d = j.q[i][2] - simple[i];
            lo[i] = lo[i].min(d);
            hi[i] = hi[i].max(d);
        }
    }
    (lo, hi)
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

/// The home pose, the 64 corners of the workspace box and
/// [`RANDOM_SAMPLES`] poses drawn uniformly in it (seed 1).
fn samples(robot: &Robot) -> Vec<Pose> {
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
    offsets.iter().map(|o| ws.pose_at(o)).collect()
}

/// The largest difference, in leg length for the same sensor reading,
/// over the reachable poses of [`samples`] (unreachable ones skipped).
pub fn difference(robot: &Robot, model: &ControllerModel) -> Difference {
    let kin = Kinematics::new(robot);
    let mut worst = Difference {
        max_mm: 0.0,
        leg: 1,
        pose: [0.0; 6],
        samples: 0,
    };
    for pose in &samples(robot) {
        let Ok(j) = kin.inverse_checked(pose) else {
            continue;
        };
        worst.samples += 1;
        let simple = model.lengths(pose);
        for i in 0..6 {
            let d = (j.q[i][2] - simple[i] - model.folded_mm[i]).abs();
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
fn header_lines(robot: &Robot, model: &ControllerModel, diff: &Difference, prefix: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{prefix} hexcal export of '{}'", robot.name);
    let _ = writeln!(
        s,
        "{prefix} largest leg-length difference between hexcal's full model and this model over the workspace box: {:.6} mm (leg {}, at x y z rz ry rx = {:?}; {} reachable poses)",
        diff.max_mm, diff.leg, diff.pose, diff.samples
    );
    let _ = writeln!(
        s,
        "{prefix} strut length = gain * sensor reading + offset; base points in the base frame, platform points in the platform frame"
    );
    if model.folded_mm.iter().any(|f| *f != 0.0) {
        let f: Vec<String> = model.folded_mm.iter().map(|f| format!("{f:.6}")).collect();
        let _ = writeln!(
            s,
            "{prefix} U-joint offsets d_i folded into the strut offsets (offset = l_i - fold), fold per leg (mm): {}",
            f.join(" ")
        );
    }
    s
}

/// The length unit of a LinuxCNC machine (`[TRAJ] LINEAR_UNITS`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum MachineUnits {
    /// Millimetres.
    Mm,
    /// Inches (LinuxCNC's sample hexapod configuration).
    Inch,
}

impl MachineUnits {
    /// Millimetres per machine unit.
    pub fn mm(self) -> f64 {
        match self {
            MachineUnits::Mm => 1.0,
            MachineUnits::Inch => 25.4,
        }
    }

    /// The name `LINEAR_UNITS` takes.
    pub fn name(self) -> &'static str {
        match self {
            MachineUnits::Mm => "mm",
            MachineUnits::Inch => "inch",
        }
    }
}

/// How a hexcal pose maps onto LinuxCNC's axes: genhexkins builds `R =
/// Rz(C) Ry(B) Rx(A)` in degrees (`pmRpyMatConvert`), hexcal `R = Rz(rz)
/// Ry(ry) Rx(rx)`.
pub const POSE_MAPPING: &str = "X=x Y=y Z=z A=rx B=ry C=rz";

/// The LinuxCNC poses of the home pose: `X Y Z A B C` in machine units and
/// degrees.
fn linuxcnc_pose(pose: &Pose, units: MachineUnits) -> [f64; 6] {
    let r = pose.to_file_row();
    let k = 1.0 / units.mm();
    [r[0] * k, r[1] * k, r[2] * k, r[5], r[4], r[3]]
}

/// A number as the export writes it (shortest exact form, no `-0`).
fn num(buf: &mut ryu::Buffer, x: f64) -> String {
    buf.format(if x == 0.0 { 0.0 } else { x }).to_string()
}

/// LinuxCNC `genhexkins` HAL parameters in machine units: `setp
/// genhexkins.base.N.x` ... and `setp genhexkins.platform.N.x` ..., N =
/// 0..5, and `tool-offset`, `spindle-offset`, `screw-lead` at 0. The
/// header states the pose mapping and the joints' sensor maps.
pub fn linuxcnc(
    robot: &Robot,
    model: &ControllerModel,
    diff: &Difference,
    units: MachineUnits,
) -> String {
    let mut s = header_lines(robot, model, diff, "#");
    let _ = writeln!(
        s,
        "# machine units: {} ([TRAJ] LINEAR_UNITS = {}); angles in degrees",
        units.name(),
        units.name()
    );
    let _ = writeln!(
        s,
        "# pose mapping: {POSE_MAPPING} (genhexkins: R = Rz(C) Ry(B) Rx(A); hexcal: R = Rz(rz) Ry(ry) Rx(rx))"
    );
    let _ = writeln!(
        s,
        "# valid with genhexkins.tool-offset, genhexkins.spindle-offset and genhexkins.screw-lead at 0, as set below"
    );
    let mut buf = ryu::Buffer::new();
    let k = 1.0 / units.mm();
    for (table, points) in [("base", &model.base), ("platform", &model.platform)] {
        for (n, p) in points.iter().enumerate() {
            for (axis, v) in ["x", "y", "z"].iter().zip(p) {
                let _ = writeln!(
                    s,
                    "setp genhexkins.{table}.{n}.{axis} {}",
                    num(&mut buf, v * k)
                );
            }
        }
    }
    for pin in ["tool-offset", "spindle-offset", "screw-lead"] {
        let _ = writeln!(s, "setp genhexkins.{pin} 0");
    }
    for n in 0..6 {
        let _ = writeln!(
            s,
            "# joint {n}: strut length = {} * reading + {} {} (reading in sensor units)",
            num(&mut buf, model.gain[n] * k),
            num(&mut buf, model.offset_mm[n] * k),
            units.name()
        );
    }
    s
}

/// The INI fragment beside the HAL file: per joint `HOME_OFFSET`, `HOME`,
/// `MIN_LIMIT`, `MAX_LIMIT` and `SCALE` in machine units, each explained.
pub fn linuxcnc_ini(robot: &Robot, model: &ControllerModel, units: MachineUnits) -> String {
    let mut buf = ryu::Buffer::new();
    let k = 1.0 / units.mm();
    let home = robot.workspace.home();
    let struts = model.lengths(&home);
    let h = linuxcnc_pose(&home, units);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# hexcal export of '{}': INI fragment for genhexkins",
        robot.name
    );
    let _ = writeln!(
        s,
        "# machine units: {}; a joint's position is its strut length; pose mapping {POSE_MAPPING}",
        units.name()
    );
    let _ = writeln!(s, "# HOME_OFFSET: the strut length at sensor reading 0, right for absolute encoders (HOME_ABSOLUTE_ENCODER);
#   with a home switch or index, HOME_OFFSET = gain * (reading at the switch) + this offset");
    let _ = writeln!(s, "# HOME: the strut length at the robot file's home pose ([TRAJ] HOME below), by the exported model's inverse kinematics");
    let _ = writeln!(
        s,
        "# MIN_LIMIT, MAX_LIMIT: the robot file's stroke, less the folded U-joint offset"
    );
    let _ = writeln!(s, "# SCALE: sensor units per machine unit, 1 / gain; times the encoder counts per sensor unit when the feedback counts finer");
    let _ = writeln!(
        s,
        "
[TRAJ]
LINEAR_UNITS = {}
ANGULAR_UNITS = degree",
        units.name()
    );
    let pose: Vec<String> = h.iter().map(|v| num(&mut buf, *v)).collect();
    let _ = writeln!(
        s,
        "# home pose X Y Z A B C
HOME = {}",
        pose.join(" ")
    );
    let stroke = robot.limits.stroke;
    for n in 0..6 {
        let fold = model.folded_mm[n];
        let _ = writeln!(
            s,
            "
[JOINT_{n}]
TYPE = LINEAR"
        );
        let _ = writeln!(s, "HOME_OFFSET = {}", num(&mut buf, model.offset_mm[n] * k));
        let _ = writeln!(s, "HOME = {}", num(&mut buf, struts[n] * k));
        let _ = writeln!(s, "MIN_LIMIT = {}", num(&mut buf, (stroke[0] - fold) * k));
        let _ = writeln!(s, "MAX_LIMIT = {}", num(&mut buf, (stroke[1] - fold) * k));
        let _ = writeln!(s, "SCALE = {}", num(&mut buf, 1.0 / (model.gain[n] * k)));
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
