//! Gates that look for a mistake's signature rather than the size of a
//! correction: a reflection (a left-handed device, legs wired in mirror
//! order), a leg permutation (the calibrated legs match the file's in
//! another order, or the device frame turned by a symmetry angle of the
//! design), a unit factor in a gain or size, a degenerate fit, and
//! repeated rows. Each names the mistake it sees.

use super::lm::Termination;
use super::result::{Calibration, ParamStatus};
use super::verdict::{Cause, Gate, GateWarning};
use crate::io::table::Dataset;
use crate::kinematics::fk::{self, NewtonOptions};
use crate::kinematics::Kinematics;
use crate::params::ParamKind;
use crate::robot::{Pose, Robot};
use crate::rotation::{angle_between, euler, kabsch};
use nalgebra::{Matrix3, Vector3};

/// Unit factors a gain or a size can be off by: mm per m, per cm, per dm,
/// per inch, and degrees per radian.
pub const UNIT_FACTORS: [(f64, &str); 5] = [
    (1000.0, "m read as mm"),
    (100.0, "cm read as mm, or percent"),
    (10.0, "cm read as mm"),
    (25.4, "inches read as mm"),
    (57.295_779_513_082_32, "radians read as degrees"),
];

/// Relative closeness to a unit factor that counts as its signature.
const FACTOR_CLOSENESS: f64 = 0.03;

/// A joint set fits another "well" within this fraction of the design's
/// size (RMS joint distance from the centroid).
const MATCH_FRACTION: f64 = 0.05;

/// File order, no relabelling.
const IDENTITY: [usize; 6] = [0, 1, 2, 3, 4, 5];

/// A rotation is one of the design's symmetry angles within this (rad).
const SYMMETRY_ANGLE: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// A robot's base joints, then its platform joints at `pose`, as one 3-D
/// set in its base frame.
fn set_at(kin: &Kinematics, pose: &Pose) -> Vec<Vector3<f64>> {
    let mut v: Vec<Vector3<f64>> = kin.legs.iter().map(|l| l.a).collect();
    v.extend((0..6).map(|i| kin.platform_point(i, pose)));
    v
}

/// The joints of a robot as 3-D sets at the leg readings `legs`: at the
/// platform pose `fitted` (the device's, when there is one), and at the
/// poses forward kinematics reaches from home and from home turned upside
/// down about x or y (a calibrated platform frame may be the nominal one
/// turned over, which Newton from home never reaches).
fn joint_sets(robot: &Robot, legs: &[f64; 6], fitted: Option<&Pose>) -> Vec<Vec<Vector3<f64>>> {
    let kin = Kinematics::new(robot);
    let home = robot.workspace.home();
    let flips = [
        Matrix3::identity(),
        Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0)),
        Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, -1.0)),
    ];
    let mut sets: Vec<Vec<Vector3<f64>>> = fitted.map(|p| set_at(&kin, p)).into_iter().collect();
    for f in flips {
        let start = Pose {
            r: home.r * f,
            p: home.p,
        };
        if let Ok(s) = fk::newton(&kin, legs, &start, &NewtonOptions::default()) {
            sets.push(set_at(&kin, &s.pose));
        }
    }
    sets
}

/// The start robot's joints at the readings of the data's first
/// configuration (by forward kinematics from home), or at home with its
/// home readings; with the readings used.
fn start_set(start: &Robot, data: &Dataset) -> Option<(Vec<Vector3<f64>>, [f64; 6])> {
    let kin = Kinematics::new(start);
    let home = start.workspace.home();
    let first = data
        .legs
        .as_ref()
        .and_then(|l| l.first())
        .filter(|l| l.iter().all(|x| x.is_finite()));
    if let Some(legs) = first {
        if let Ok(s) = fk::newton(&kin, legs, &home, &NewtonOptions::default()) {
            return Some((set_at(&kin, &s.pose), *legs));
        }
    }
    Some((set_at(&kin, &home), home_readings(start)?))
}

/// RMS distance of a set from its centroid.
fn size(x: &[Vector3<f64>]) -> f64 {
    let c = x.iter().sum::<Vector3<f64>>() / x.len() as f64;
    (x.iter().map(|p| (p - c).norm_squared()).sum::<f64>() / x.len() as f64).sqrt()
}

/// A relabelling of the legs: leg `i` of one set taken as leg `perm[i]`
/// of the other, with or without a mirror.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Match {
    /// `perm[i]`: the leg (0-based) that label `i` matches.
    pub perm: [usize; 6],
    /// Whether the match needs a mirror (an improper transform).
    pub mirrored: bool,
    /// RMS residual of the best rigid (or mirrored rigid) fit (mm).
    pub rms: f64,
    /// The fit's rotation (times the mirror `diag(1, -1, 1)` when mirrored).
    pub rotation: Matrix3<f64>,
}

impl Match {
    /// Whether this is the identity relabelling without a mirror.
    pub fn is_identity(&self) -> bool {
        !self.mirrored && self.perm == IDENTITY
    }

    /// The inverse relabelling.
    pub fn inverse(&self) -> Match {
        let mut perm = [0; 6];
        for (i, p) in self.perm.iter().enumerate() {
            perm[*p] = i;
        }
        Match {
            perm,
            rotation: self.rotation.transpose(),
            ..*self
        }
    }

    /// The order in words: "3,4,5,6,1,2".
    pub fn order(&self) -> String {
        let v: Vec<String> = self.perm.iter().map(|p| (p + 1).to_string()).collect();
        v.join(",")
    }
}

/// Every permutation of six legs (720).
fn permutations() -> Vec<[usize; 6]> {
    fn go(prefix: &mut Vec<usize>, out: &mut Vec<[usize; 6]>) {
        if prefix.len() == 6 {
            out.push(std::array::from_fn(|i| prefix[i]));
            return;
        }
        for k in 0..6 {
            if !prefix.contains(&k) {
                prefix.push(k);
                go(prefix, out);
                prefix.pop();
            }
        }
    }
    let mut out = Vec::with_capacity(720);
    go(&mut Vec::new(), &mut out);
    out
}

/// The best fit of `x` (labels in order) onto `y` relabelled by `perm`.
fn fit(x: &[Vector3<f64>], y: &[Vector3<f64>], perm: [usize; 6], mirrored: bool) -> Option<Match> {
    let m = Matrix3::from_diagonal(&Vector3::new(1.0, if mirrored { -1.0 } else { 1.0 }, 1.0));
    let from: Vec<Vector3<f64>> = x.iter().map(|p| m * p).collect();
    let to: Vec<Vector3<f64>> = (0..12).map(|k| y[(k / 6) * 6 + perm[k % 6]]).collect();
    let (r, t) = kabsch(&from, &to)?;
    let ss: f64 = from
        .iter()
        .zip(&to)
        .map(|(f, g)| (r * f + t - g).norm_squared())
        .sum();
    Some(Match {
        perm,
        mirrored,
        rms: (ss / 12.0).sqrt(),
        rotation: r * m,
    })
}

/// Every relabelling of `x` onto `y`, best first.
pub fn matches(x: &[Vector3<f64>], y: &[Vector3<f64>]) -> Vec<Match> {
    let mut v: Vec<Match> = permutations()
        .into_iter()
        .flat_map(|p| [fit(x, y, p, false), fit(x, y, p, true)])
        .flatten()
        .collect();
    v.sort_by(|a, b| a.rms.total_cmp(&b.rms));
    v
}

/// The design's proper symmetries: relabellings of the start's joints onto
/// themselves by a rotation (other than the identity).
fn symmetries(start: &[Vector3<f64>]) -> Vec<Match> {
    let tol = MATCH_FRACTION * 0.2 * size(start);
    matches(start, start)
        .into_iter()
        .filter(|m| m.rms <= tol && !m.mirrored && !m.is_identity())
        .collect()
}

/// Rotation angle of a rotation matrix (rad).
fn angle(r: &Matrix3<f64>) -> f64 {
    angle_between(&Matrix3::identity(), r)
}

/// The leg readings of the start robot at its home pose.
fn home_readings(start: &Robot) -> Option<[f64; 6]> {
    let kin = Kinematics::new(start);
    let j = kin.inverse(&start.workspace.home()).ok()?;
    Some(kin.readings(&j).legs)
}

/// The joints the geometric gates compare, computed once: the start
/// robot's at the data's first leg readings, and the calibrated robot's
/// assemblies at the same readings.
pub struct Joints {
    /// The start robot's joints.
    start: Vec<Vector3<f64>>,
    /// The calibrated robot's, one set per assembly found.
    calibrated: Vec<Vec<Vector3<f64>>>,
}

impl Joints {
    /// The joints of `start` and of the calibration's robot (`None` when
    /// the start robot reaches neither the readings nor home).
    pub fn of(start: &Robot, data: &Dataset, cal: &Calibration) -> Option<Joints> {
        let (start, legs) = start_set(start, data)?;
        let fitted = fitted_poses(data, cal, 1).into_iter().next();
        let calibrated = joint_sets(&cal.robot, &legs, fitted.as_ref());
        Some(Joints { start, calibrated })
    }
}

/// Every signature gate, in order: reflection and permutation, the
/// platform through its base, unit factors, a degenerate fit, repeated
/// rows.
pub fn signature_gates(start: &Robot, data: &Dataset, cal: &Calibration) -> Vec<GateWarning> {
    let joints = Joints::of(start, data, cal);
    let mut w = joints
        .as_ref()
        .map(|j| geometry_gates(start, j, cal))
        .unwrap_or_default();
    w.extend(upside_down_gate(start, data, cal));
    w.extend(scale_gate(joints.as_ref(), cal));
    w.extend(degenerate_gate(cal));
    w.extend(repeated_gate(data, cal));
    w
}

/// Reflection and permutation: the calibrated joints matched to the start
/// robot's in every order, mirrored or not; and the device frame compared
/// with the start's for a turn by one of the design's symmetry angles.
fn geometry_gates(start: &Robot, joints: &Joints, cal: &Calibration) -> Vec<GateWarning> {
    let y = &joints.start;
    let scale = size(y);
    // Where some assembly matches in file order, no relabelling is needed
    // (the 720 orders are searched only when none does).
    let fits = joints
        .calibrated
        .iter()
        .any(|x| fit(x, y, IDENTITY, false).is_some_and(|m| m.rms <= MATCH_FRACTION * scale));
    if !fits {
        if let Some(w) = relabelling(joints, scale) {
            return vec![w];
        }
    }
    let home = set_at(&Kinematics::new(start), &start.workspace.home());
    device_turn(start, cal, &home).into_iter().collect()
}

/// The warning for the calibrated assembly that some relabelling explains
/// far better than file order, if any.
fn relabelling(joints: &Joints, scale: f64) -> Option<GateWarning> {
    let all = joints
        .calibrated
        .iter()
        .map(|x| matches(x, &joints.start))
        .filter(|m| !m.is_empty())
        .min_by(|a, b| a[0].rms.total_cmp(&b[0].rms))?;
    let id = all.iter().find(|m| m.is_identity()).copied()?;
    if all[0].rms * 3.0 >= id.rms {
        return None;
    }
    let ties: Vec<Match> = all
        .iter()
        .filter(|m| m.rms <= 1.5 * all[0].rms + 0.01 * scale)
        .copied()
        .collect();
    Some(relabelled(&ties, &id))
}

/// The warning for joints that match the start's only relabelled or
/// mirrored (`ties`: the equally good matches).
fn relabelled(ties: &[Match], identity: &Match) -> GateWarning {
    // A mirror is named when the joints match mirrored in file order; a
    // mirrored match in another order would need two mistakes at once.
    let mirror = ties.iter().any(|m| m.mirrored && m.perm == IDENTITY);
    // Of the equally good orders (a design with several mirror planes has
    // one per plane), the one that needs the least turn of the frames.
    let orders: Vec<String> = ties
        .iter()
        .filter(|m| !m.mirrored && !m.is_identity())
        .min_by(|a, b| angle(&a.rotation).total_cmp(&angle(&b.rotation)))
        .map(|m| format!("L1..L6 look like legs {}", m.order()))
        .into_iter()
        .collect();
    let best = ties[0].rms;
    let mut causes = Vec::new();
    if mirror {
        causes.push(Cause::MirroredDevice);
    }
    if !orders.is_empty() {
        causes.push(Cause::LegOrder);
    }
    let what = match (mirror, orders.is_empty()) {
        (true, true) => "a left-handed (mirrored) device frame".to_string(),
        (true, false) => format!(
            "a left-handed (mirrored) device frame, or legs wired in another order ({})",
            orders.join("; ")
        ),
        _ => format!("leg channels wired in another order: {}", orders.join("; ")),
    };
    GateWarning {
        gate: if mirror { Gate::Reflection } else { Gate::LegPermutation },
        message: format!(
            "the calibrated joints match the robot file's {} (RMS {best:.2} mm) far better than as they are (RMS {:.2} mm): {what}",
            if mirror { "mirrored" } else { "relabelled" },
            identity.rms
        ),
        likely_causes: causes,
        advice: vec!["check the device's handedness (a negated axis with its rotations) and which leg each channel L1..L6 reads".into()],
    }
}

/// The device frame (`ra0`) turned from the start's by a symmetry angle of
/// the design: on a symmetric design, legs in another order give the same
/// joints and only the device frame shows it. M-II has no device frame and
/// cannot show it.
fn device_turn(start: &Robot, cal: &Calibration, y: &[Vector3<f64>]) -> Option<GateWarning> {
    let identified = cal
        .parameters
        .iter()
        .any(|p| p.kind == ParamKind::Ra0 && p.status == ParamStatus::Identified);
    if !identified {
        return None;
    }
    let turn =
        euler(&start.geometry.target.ra0).transpose() * euler(&cal.robot.geometry.target.ra0);
    let turned = angle(&turn);
    if turned < 4.0 * SYMMETRY_ANGLE {
        return None;
    }
    let sym = symmetries(y)
        .into_iter()
        .find(|m| angle(&(m.rotation.transpose() * turn)) < SYMMETRY_ANGLE)?
        .inverse();
    Some(GateWarning {
        gate: Gate::LegPermutation,
        message: format!(
            "the device frame turned by {:.1} deg from the robot file's, a symmetry angle of the design: L1..L6 look like legs {}",
            turned.to_degrees(),
            sym.order()
        ),
        likely_causes: vec![Cause::LegOrder],
        advice: vec!["check which leg each channel L1..L6 (and its encoders) reads; if the device really stands turned so, give its frame (a0, ra0) in the robot file".into()],
    })
}

/// The unit factor `r` is close to (or its inverse), if any.
pub fn unit_factor(r: f64) -> Option<(f64, &'static str)> {
    UNIT_FACTORS.iter().copied().find(|(f, _)| {
        (r / f - 1.0).abs() < FACTOR_CLOSENESS || (r * f - 1.0).abs() < FACTOR_CLOSENESS
    })
}

/// Gains, or the joints' overall size, changed by a unit factor.
fn scale_gate(joints: Option<&Joints>, cal: &Calibration) -> Option<GateWarning> {
    let mut seen = Vec::new();
    for p in cal
        .parameters
        .iter()
        .filter(|p| p.kind == ParamKind::Gain && p.identified())
    {
        if p.nominal != 0.0 {
            let r = p.value / p.nominal;
            if let Some((f, what)) = unit_factor(r) {
                seen.push(format!(
                    "{} is {r:.4} times its file value ({f}: {what}?)",
                    p.name
                ));
            }
        }
    }
    if let Some((y, x)) = joints.and_then(|j| Some((&j.start, j.calibrated.first()?))) {
        let r = size(x) / size(y);
        if let Some((f, what)) = unit_factor(r) {
            seen.push(format!(
                "the joints span {r:.4} times the robot file's ({f}: {what}?)"
            ));
        }
    }
    if seen.is_empty() {
        return None;
    }
    Some(GateWarning {
        gate: Gate::UnitScale,
        message: format!("a unit factor: {}", seen.join("; ")),
        likely_causes: vec![Cause::Units, Cause::Radians],
        advice: vec!["give the file's units (--units, or a '# units:' line) and the sensors' gains in the robot file".into()],
    })
}

/// A collapse: identified gains shrunk below a tenth of their file value
/// or turned negative, or identified standard deviations that cannot be
/// computed.
fn degenerate_gate(cal: &Calibration) -> Option<GateWarning> {
    let collapsed: Vec<String> = cal
        .parameters
        .iter()
        .filter(|p| p.kind == ParamKind::Gain && p.identified() && p.nominal != 0.0)
        .filter(|p| !(p.value / p.nominal > 0.1))
        .map(|p| format!("{} {} -> {:.3e}", p.name, p.nominal, p.value))
        .collect();
    let no_std: Vec<&str> = cal
        .parameters
        .iter()
        .filter(|p| p.identified() && !p.std.is_finite())
        .map(|p| p.name.as_str())
        .collect();
    if collapsed.is_empty() && no_std.is_empty() {
        return None;
    }
    let mut seen = Vec::new();
    if !collapsed.is_empty() {
        seen.push(format!(
            "gains collapsed towards 0 ({})",
            collapsed.join(", ")
        ));
    }
    if !no_std.is_empty() {
        seen.push(format!(
            "the standard deviations of {} cannot be computed",
            no_std.join(", ")
        ));
    }
    Some(GateWarning {
        gate: Gate::DegenerateFit,
        message: format!("a degenerate fit: {}", seen.join("; ")),
        likely_causes: vec![Cause::Unidentifiable, Cause::Data],
        advice: vec!["hexcal observe with the same options shows what the method identifies; --fix what it cannot".into()],
    })
}

/// Identical rows (every reading equal, bit for bit), which a noisy
/// measurement never repeats: each copy counts as a new measurement and
/// shrinks the standard deviations.
fn repeated_gate(data: &Dataset, cal: &Calibration) -> Option<GateWarning> {
    if matches!(cal.lm.termination, Termination::ZeroResidual) {
        return None;
    }
    // Rows sorted by a hash of their bits, compared in full where hashes
    // meet (in-process only: the standard hasher need not be stable).
    let hash = |v: &[u64]| {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        v.hash(&mut h);
        h.finish()
    };
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let mut order: Vec<(u64, usize)> = (0..data.len())
        .map(|k| {
            data.row_bits(k, &mut a);
            (hash(&a), k)
        })
        .collect();
    order.sort_unstable();
    let mut repeats = Vec::new();
    for w in order.windows(2) {
        if w[0].0 == w[1].0 {
            data.row_bits(w[0].1, &mut a);
            data.row_bits(w[1].1, &mut b);
            if a == b {
                let (first, k) = (w[0].1.min(w[1].1), w[0].1.max(w[1].1));
                repeats.push((data.lines[first], data.lines[k]));
            }
        }
    }
    repeats.sort_unstable();
    if repeats.is_empty() {
        return None;
    }
    let list: Vec<String> = repeats
        .iter()
        .take(5)
        .map(|(a, b)| format!("line {b} repeats line {a}"))
        .collect();
    Some(GateWarning {
        gate: Gate::RepeatedRows,
        message: format!(
            "{} row{} repeat{} another bit for bit ({}{}): each copy counts as a new measurement, so the standard deviations are too small",
            repeats.len(),
            if repeats.len() == 1 { "" } else { "s" },
            if repeats.len() == 1 { "s" } else { "" },
            list.join(", "),
            if repeats.len() > 5 { ", ..." } else { "" }
        ),
        likely_causes: vec![Cause::RepeatedRows],
        advice: vec!["remove the copies; repeated visits of a pose are separate measurements with their own noise".into()],
    })
}

/// Configurations the pose checks look at, at most (evenly spaced).
const POSE_SAMPLE: usize = 500;

/// The platform poses the calibrated device frames give, for up to
/// `limit` evenly spaced configurations: from the device's pose readings,
/// or from a rigid fit of the target points seen.
fn fitted_poses(data: &Dataset, cal: &Calibration, limit: usize) -> Vec<Pose> {
    let kin = Kinematics::new(&cal.robot);
    let stride = data.len().div_ceil(limit.max(1)).max(1);
    if let Some(d) = &data.device {
        return d
            .iter()
            .step_by(stride)
            .map(|r| kin.pose_from_device(r))
            .collect();
    }
    let (Some(p), n) = (&data.points, data.point_count) else {
        return Vec::new();
    };
    let t = &cal.robot.geometry.target.points;
    if n < 3 || t.len() != n {
        return Vec::new();
    }
    p.chunks(n)
        .step_by(stride)
        .filter(|seen| seen.iter().all(|q| q.iter().all(|x| x.is_finite())))
        .filter_map(|seen| {
            let (r, o) = kabsch(t, seen)?;
            Some(kin.a0.compose(&Pose { r, p: o }))
        })
        .collect()
}

/// The platform on the other side of the base plane: a device with its z
/// axis negated (a left-handed frame) fits the same robot turned through
/// its base, where every leg keeps its length when the joints are planar.
fn upside_down_gate(start: &Robot, data: &Dataset, cal: &Calibration) -> Option<GateWarning> {
    let poses = fitted_poses(data, cal, POSE_SAMPLE);
    let base: Vec<Vector3<f64>> = start.geometry.legs.iter().map(|l| l.a).collect();
    let centre = base.iter().sum::<Vector3<f64>>() / 6.0;
    let home = start.workspace.home().p - centre;
    if poses.is_empty() || home.norm() == 0.0 {
        return None;
    }
    let side = |p: &Pose| (p.p - centre).dot(&home);
    let below = poses.iter().filter(|p| side(p) < 0.0).count();
    if 2 * below <= poses.len() {
        return None;
    }
    let height = poses.iter().map(|p| side(p) / home.norm()).sum::<f64>() / poses.len() as f64;
    Some(GateWarning {
        gate: Gate::Reflection,
        message: format!(
            "the fitted platform lies on the other side of the base in {below} of {} configurations (mean height {height:.1} mm against {:.1} mm at home): a device with an axis negated (a left-handed frame) fits the robot turned through its base",
            poses.len(),
            home.norm()
        ),
        likely_causes: vec![Cause::MirroredDevice],
        advice: vec!["check the device's handedness: negate the axis (with its rotations) that points the wrong way".into()],
    })
}
