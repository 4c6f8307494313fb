//! A solve in the device's gauge, for a device calibration whose first
//! solve has not converged within its first trials.
//!
//! The documented gauge holds `A1`, the line `A1 A2` and the plane `A1 A2
//! A3` (and the same on the platform). Where a base joint is weakly
//! determined (a small workspace: its distance along its leg), moving it
//! turns the gauge frame, and every other base joint and the device frame
//! turn with it: in the gauge's coordinates the weak direction is an arc,
//! along which a Levenberg-Marquardt step, straight in those coordinates,
//! can only crawl. Holding the device frame instead (`a0`, `ra0`; on the
//! platform side `b0`, `rb0` for a pose device, or the target points
//! `t1..t3` as gauge points for a points device with three or more) and
//! freeing the gauge joints makes each joint's weak direction straight. The solution is then moved rigidly
//! back into the documented gauge (every reading unchanged) and polished
//! there, so that the result, its normal equations and its standard
//! deviations are those of the documented gauge.

use super::analysis;
use super::blocks::Eval;
use super::gauge::{moved_rigidly, to_gauge, GaugePoints, ParamRole, Parametrisation};
use super::identifiability::Identifiability;
use super::lm::{self, LmOptions};
use super::normal::{PoseStatus, Problem};
use super::setup::Setup;
use crate::method::DeviceKind;
use crate::params::{target_offset, Geometry, ParamVector, POINTS_OFFSET, TARGET_OFFSET};
use crate::robot::Pose;

/// The parameter indices of a frame's origin and angles.
fn frame_indices(origin: usize, angles: usize) -> [usize; 6] {
    let (o, r) = (TARGET_OFFSET + origin, TARGET_OFFSET + angles);
    [o, o + 1, o + 2, r, r + 1, r + 2]
}

/// How the device's gauge holds the platform side.
#[derive(Clone, Copy, Debug, PartialEq)]
enum PlatformSide {
    /// By the pose device's target frame `b0`, `rb0`.
    TargetFrame,
    /// By the target points `t1..t3` (a points device).
    TargetPoints,
    /// By the platform joints, as documented.
    Joints,
}

/// The unknowns with the device frame held (`a0`, `ra0`, and the platform
/// side as [`PlatformSide`] says), or `None` when no unknown of the base
/// frame is free (`--fix` holds it: the device frame is the gauge
/// already).
fn device_gauge(
    setup: &Setup,
    ident: &Identifiability,
    device: DeviceKind,
) -> Option<(Parametrisation, PlatformSide)> {
    let param = &setup.param;
    let mut free: Vec<bool> = param.roles.iter().map(|r| *r != ParamRole::Fixed).collect();
    // What the rank analysis held stays held.
    for (c, coord) in param.coords.iter().enumerate() {
        if let ([(i, _)], false) = (coord.components.as_slice(), ident.active.contains(&c)) {
            free[*i] = false;
        }
    }
    let all_free = |idx: &[usize]| idx.iter().all(|&i| free.get(i) == Some(&true));
    let base = frame_indices(target_offset::A0, target_offset::RA0);
    if !base.iter().any(|&i| free[i]) {
        return None;
    }
    let platform = frame_indices(target_offset::B0, target_offset::RB0);
    let points: Vec<usize> = (POINTS_OFFSET..POINTS_OFFSET + 9).collect();
    let side = match device {
        DeviceKind::Pose if all_free(&platform) => PlatformSide::TargetFrame,
        DeviceKind::Points if all_free(&points) => PlatformSide::TargetPoints,
        _ => PlatformSide::Joints,
    };
    base.iter().for_each(|&i| free[i] = false);
    let gauges = match side {
        PlatformSide::TargetFrame => {
            platform.iter().for_each(|&i| free[i] = false);
            vec![]
        }
        PlatformSide::TargetPoints => vec![GaugePoints::TARGET_POINTS],
        PlatformSide::Joints => vec![GaugePoints::PLATFORM_JOINTS],
    };
    let start = Geometry::from_vector(&param.base);
    Some((Parametrisation::with_gauge(&start, &free, &gauges), side))
}

/// `g` moved rigidly into the device's gauge of `start`: the base side by
/// the move taking `(a0, Ra0)` to the start's; the platform side by the
/// one taking `(b0, Rb0)`, or the frame of `t1..t3`, to the start's
/// (every reading unchanged).
fn to_device_gauge(g: &Geometry, start: &Geometry, side: PlatformSide) -> Geometry {
    let mover = |to: Pose, from: Pose| to.compose(&from.inverse());
    let (s, t) = (&start.target, &g.target);
    let tb = mover(Pose::from_euler(s.a0, s.ra0), Pose::from_euler(t.a0, t.ra0));
    let tp = match side {
        PlatformSide::TargetFrame => {
            mover(Pose::from_euler(s.b0, s.rb0), Pose::from_euler(t.b0, t.rb0))
        }
        PlatformSide::TargetPoints => {
            let points = GaugePoints::TARGET_POINTS;
            mover(
                points.frame(&start.to_vector()),
                points.frame(&g.to_vector()),
            )
        }
        PlatformSide::Joints => Pose::identity(),
    };
    moved_rigidly(g, &tb, &tp)
}

/// From the documented gauge's active unknowns `x` (configuration
/// statuses `status`), a solve with the device frame held; its solution
/// moved back into the documented gauge as active unknowns, to polish
/// there, with the solve's accepted steps. The held-frame problem drops
/// what its own rank analysis at its start cannot identify (where the
/// documented analysis held part of the frame, the two problems differ
/// by that, and the result only starts the polish). `None` where no
/// unknown of the device frame is free, the problem has priors or bounds,
/// or the start cannot be evaluated.
pub fn solve_in_device_gauge(
    setup: &Setup,
    ident: &Identifiability,
    x: &[f64],
    status: &[PoseStatus],
    device: DeviceKind,
    lm_opts: &LmOptions,
) -> Option<(Vec<f64>, usize)> {
    if !setup.priors.is_empty() || setup.has_bounds() {
        return None;
    }
    let (param2, side) = device_gauge(setup, ident, device)?;
    let start = Geometry::from_vector(&setup.param.base);
    let documented = setup.problem(ident.active.clone()).ok()?;
    let solved = Geometry::from_vector(&setup.param.params(&documented.full(x)));
    let moved = to_device_gauge(&solved, &start, side);
    let x2 = param2.coordinates_of(&moved.to_vector());
    let all = Problem::new(setup.form.as_ref(), &param2, (0..x2.len()).collect())
        .with_status(status.to_vec());
    let normal = all.normal(&x2, Eval::WithJacobian).ok()?;
    let (mut active, _) = analysis::rank_revealing(&normal.jtj, &vec![0; x2.len()]);
    active.sort_unstable();
    let problem2 = Problem::new(setup.form.as_ref(), &param2, active.clone())
        .with_status(status.to_vec())
        .with_held(x2.clone());
    let x0 = nalgebra::DVector::from_iterator(active.len(), active.iter().map(|&c| x2[c]));
    let report = lm::minimize(&problem2, x0, lm_opts);
    if !report.termination.usable() {
        return None;
    }
    let back = to_gauge(
        &Geometry::from_vector(&param2.params(&problem2.full(report.x.as_slice()))),
        &start,
    );
    let z: ParamVector = back.to_vector();
    let zc = setup.param.coordinates_of(&z);
    let x = ident.active.iter().map(|&c| zc[c]).collect();
    Some((x, report.iterations))
}
