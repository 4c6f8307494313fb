//! Before the set-up: the measuring device's frame registered from the
//! data with the nominal geometry, so that a tracker may stand anywhere
//! and point any way. Per configuration the nominal forward kinematics of
//! the legs gives the platform pose `X_k`; the device frame `A0` (and the
//! target frame `B0` of a pose device) then follow from `X_k B0 = A0 D_k`
//! for pose readings `D_k` (rotations by the null vector of the stacked
//! Kronecker equations, translations by linear least squares), or from one
//! rigid fit of the seen target points onto `X_k t_j` for a points
//! device. The robot file's frames are kept where they already explain
//! the data nearly as well.

use super::options::CalibrationOptions;
use super::verdict::{Note, NoteKind};
use crate::io::table::Dataset;
use crate::kinematics::fk::{self, NewtonOptions};
use crate::kinematics::Kinematics;
use crate::method::DeviceKind;
use crate::params::{param_kind, ParamKind};
use crate::robot::{Pose, Robot};
use crate::rotation::{angle_between, euler, euler_angles, kabsch, svd_rotation};
use nalgebra::{DMatrix, Matrix3, Vector3};

/// The file's frames are replaced when their RMS misfit of the device
/// readings exceeds this (mm) and this many times the registered one.
const KEEP_BELOW_MM: f64 = 100.0;
const KEEP_RATIO: f64 = 10.0;
/// A registration is accepted when its RMS misfit is at most this fraction
/// of the home pose's distance from the base origin (at least 200 mm):
/// what design errors leave; more means readings in no frame fit the
/// nominal geometry (units, swapped columns).
const ACCEPT_FRACTION: f64 = 0.05;

/// What registration did.
#[derive(Clone, Debug)]
pub enum Registration {
    /// Not attempted: no device, or its frame held by `--fix`.
    NotApplicable,
    /// The robot file's frames explain the data: kept.
    Kept,
    /// The frames were replaced; the note says by how much.
    Registered(Note),
    /// Registration was not possible; the note says why.
    Failed(Note),
}

/// The start robot with its device frames registered from `data`.
pub fn register(robot: &Robot, data: &Dataset, opts: &CalibrationOptions) -> (Robot, Registration) {
    let space = robot.geometry.space();
    let fixed = opts.fix.resolve(&space).unwrap_or_default();
    let frame_fixed = fixed
        .iter()
        .any(|&i| matches!(param_kind(i), ParamKind::A0 | ParamKind::Ra0));
    let device = opts.method.device;
    if device == DeviceKind::None || frame_fixed || data.legs.is_none() {
        return (robot.clone(), Registration::NotApplicable);
    }
    let poses = nominal_poses(robot, data);
    let found = poses.iter().filter(|p| p.is_some()).count();
    if found < 3 {
        return (robot.clone(), failed(format!(
            "the device frame was not registered: the nominal forward kinematics solved only {found} of the {} configurations tried (give the device frame a0, ra0 in the robot file, near where the device stands)",
            data.len().min(SAMPLE)
        )));
    }
    let Some(registered) = fit_frames(robot, data, &poses, device) else {
        return (robot.clone(), failed("the device frame was not registered: its equations are degenerate on these configurations (give a0, ra0 in the robot file)".into()));
    };
    let before = misfit(robot, data, &poses);
    let after = misfit(&registered, data, &poses);
    if !(before > KEEP_BELOW_MM && before > KEEP_RATIO * after) {
        return (robot.clone(), Registration::Kept);
    }
    let accept = ACCEPT_FRACTION * robot.workspace.home().p.norm().max(200.0);
    if !(after <= accept) {
        return (robot.clone(), failed(format!(
            "the device frame was not registered: the best frame still misfits the device readings by {after:.1} mm RMS (more than {accept:.1} mm), so they fit the nominal geometry in no frame; the robot file's frames (misfit {before:.1} mm) were kept"
        )));
    }
    let t0 = &robot.geometry.target;
    let t1 = &registered.geometry.target;
    let angle = angle_between(&euler(&t0.ra0), &euler(&t1.ra0)).to_degrees();
    let note = Note {
        kind: NoteKind::DeviceRegistered,
        parameter: None,
        message: format!(
            "the device frame was registered from the data with the nominal geometry: a0 moved {:.1} mm and turned {angle:.1} deg from the robot file's (its RMS misfit of the device readings {before:.2} mm, registered {after:.2} mm)",
            (t1.a0 - t0.a0).norm()
        ),
    };
    (registered, Registration::Registered(note))
}

/// `robot` with the frames of its `device` fitted at the platform poses
/// `poses` (`None` for no device, or degenerate equations).
fn fit_frames(
    robot: &Robot,
    data: &Dataset,
    poses: &[Option<Pose>],
    device: DeviceKind,
) -> Option<Robot> {
    match device {
        DeviceKind::Pose => pose_frames(robot, data, poses),
        DeviceKind::Points => point_frame(robot, data, poses),
        DeviceKind::None => None,
    }
}

fn failed(message: String) -> Registration {
    Registration::Failed(Note {
        kind: NoteKind::DeviceRegistered,
        parameter: None,
        message,
    })
}

/// Configurations used for registration at most (evenly spaced): the
/// frames' 12 unknowns need few, and a large file costs no more.
const SAMPLE: usize = 500;

/// The nominal forward kinematics of the legs of up to [`SAMPLE`] evenly
/// spaced configurations, from home (`None` where it fails, a reading is
/// missing, or the configuration is not sampled).
fn nominal_poses(robot: &Robot, data: &Dataset) -> Vec<Option<Pose>> {
    let kin = Kinematics::new(robot);
    let home = robot.workspace.home();
    let opts = NewtonOptions::default();
    let stride = data.len().div_ceil(SAMPLE).max(1);
    data.legs
        .as_ref()
        .map(|legs| {
            legs.iter()
                .enumerate()
                .map(|(k, l)| if k % stride == 0 { Some(l) } else { None })
                .map(|l| {
                    let l = l?;
                    l.iter()
                        .all(|x| x.is_finite())
                        .then(|| fk::newton(&kin, l, &home, &opts).ok().map(|s| s.pose))
                        .flatten()
                })
                .collect()
        })
        .unwrap_or_default()
}

/// `A0` and `B0` of a pose device from `X_k B0 = A0 D_k`.
fn pose_frames(robot: &Robot, data: &Dataset, poses: &[Option<Pose>]) -> Option<Robot> {
    let d = data.device.as_ref()?;
    let pairs: Vec<(&Pose, &Pose)> = poses
        .iter()
        .zip(d)
        .filter_map(|(x, d)| Some((x.as_ref()?, d)))
        .collect();
    // Rotations: R_A R_D - R_X R_B = 0, column-major vec:
    // (R_D^T kron I) vec(R_A) - (I kron R_X) vec(R_B) = 0.
    let mut m = DMatrix::<f64>::zeros(9 * pairs.len(), 18);
    for (k, (x, dk)) in pairs.iter().enumerate() {
        for col in 0..3 {
            for row in 0..3 {
                let r = 9 * k + 3 * col + row;
                for j in 0..3 {
                    // (R_A R_D)[row, col] = sum_j R_A[row, j] R_D[j, col]
                    m[(r, 3 * j + row)] += dk.r[(j, col)];
                    // (R_X R_B)[row, col] = sum_j R_X[row, j] R_B[j, col]
                    m[(r, 9 + 3 * col + j)] -= x.r[(row, j)];
                }
            }
        }
    }
    let svd = m.svd(false, true);
    let vt = svd.v_t?;
    let (imin, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    let v = vt.row(imin);
    let ra = Matrix3::from_fn(|r, c| v[3 * c + r]);
    let rb = Matrix3::from_fn(|r, c| v[9 + 3 * c + r]);
    let sign = if ra.determinant() < 0.0 { -1.0 } else { 1.0 };
    let (ra, rb) = (svd_rotation(&(ra * sign))?, svd_rotation(&(rb * sign))?);
    // Translations: p_A - R_X p_B = p_X - R_A p_D.
    let mut a = DMatrix::<f64>::zeros(3 * pairs.len(), 6);
    let mut b = nalgebra::DVector::<f64>::zeros(3 * pairs.len());
    for (k, (x, dk)) in pairs.iter().enumerate() {
        let rhs = x.p - ra * dk.p;
        for i in 0..3 {
            a[(3 * k + i, i)] = 1.0;
            for j in 0..3 {
                a[(3 * k + i, 3 + j)] = -x.r[(i, j)];
            }
            b[3 * k + i] = rhs[i];
        }
    }
    let sol = a.svd(true, true).solve(&b, 1e-12).ok()?;
    let mut out = robot.clone();
    let t = &mut out.geometry.target;
    t.a0 = Vector3::new(sol[0], sol[1], sol[2]);
    t.ra0 = euler_angles(&ra);
    t.b0 = Vector3::new(sol[3], sol[4], sol[5]);
    t.rb0 = euler_angles(&rb);
    Some(out)
}

/// `A0` of a points device: the seen points onto the nominal ones.
fn point_frame(robot: &Robot, data: &Dataset, poses: &[Option<Pose>]) -> Option<Robot> {
    let (p, n) = (data.points.as_ref()?, data.point_count);
    let t = &robot.geometry.target.points;
    if n == 0 || t.len() != n {
        return None;
    }
    let (mut seen, mut model) = (Vec::new(), Vec::new());
    for (k, x) in poses.iter().enumerate() {
        let Some(x) = x else { continue };
        for j in 0..n {
            let q = p[k * n + j];
            if q.iter().all(|v| v.is_finite()) {
                seen.push(q);
                model.push(x.p + x.r * t[j]);
            }
        }
    }
    let (r, o) = kabsch(&seen, &model)?;
    let mut out = robot.clone();
    out.geometry.target.a0 = o;
    out.geometry.target.ra0 = euler_angles(&r);
    Some(out)
}

/// RMS distance (mm) between the device readings and what `robot` predicts
/// at the nominal poses: target-frame origins for a pose device, target
/// points for a points device.
fn misfit(robot: &Robot, data: &Dataset, poses: &[Option<Pose>]) -> f64 {
    let kin = Kinematics::new(robot);
    let (mut ss, mut count) = (0.0, 0usize);
    for (k, x) in poses.iter().enumerate() {
        let Some(x) = x else { continue };
        if let Some(d) = &data.device {
            ss += (kin.device_reading(x).p - d[k].p).norm_squared();
            count += 1;
        } else if let Some(p) = &data.points {
            let n = data.point_count;
            for (j, q) in kin.device_points(x).iter().enumerate() {
                let seen = p[k * n + j];
                if seen.iter().all(|v| v.is_finite()) {
                    ss += (q - seen).norm_squared();
                    count += 1;
                }
            }
        }
    }
    if count == 0 {
        return f64::INFINITY;
    }
    (ss / count as f64).sqrt()
}
