//! Simulation of a calibration campaign: perturbing a nominal robot by the
//! paper's error amplitudes, drawing reachable poses, and producing the
//! sensor readings the real cell would give (docs/model.md section 7).

use crate::kinematics::{Kinematics, KinematicsError, Readings};
use crate::params::Geometry;
use crate::robot::{Pose, Workspace};
use crate::rotation::kabsch;
pub use crate::sensors::NoiseModel;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

/// The seeded, portable random generator used for every random step.
pub type SimRng = rand_chacha::ChaCha8Rng;

/// A generator from a seed (the same seed gives the same stream on every
/// platform).
pub fn rng(seed: u64) -> SimRng {
    SimRng::seed_from_u64(seed)
}

pub use crate::params::amplitudes::{amplitudes, paper_amplitudes, POINT_AMPLITUDE};

/// Add independent uniform errors in `[-amp_k, amp_k]` to every parameter
/// `k` whose `keep[k]` is false (`amplitudes` and `keep` cover the
/// geometry's parameter space, see [`amplitudes`]).
pub fn perturb(g: &Geometry, amplitudes: &[f64], keep: &[bool], rng: &mut SimRng) -> Geometry {
    let mut v = g.to_vector();
    assert!(
        amplitudes.len() == v.len() && keep.len() == v.len(),
        "amplitudes and keep-mask must cover the {} parameters",
        v.len()
    );
    for k in 0..v.len() {
        // Draw for every parameter so that keeping one leaves the others'
        // errors unchanged for the same seed.
        let u: f64 = rng.random_range(-1.0..=1.0);
        if !keep[k] {
            v[k] += u * amplitudes[k];
        }
    }
    Geometry::from_vector(&v)
}

/// No reachable pose could be drawn often enough.
#[derive(Debug, thiserror::Error)]
#[error("found only {found} reachable poses of {wanted} after {attempts} random draws in the workspace box; last rejection: {last}")]
pub struct NotEnoughPoses {
    /// Poses found.
    pub found: usize,
    /// Poses wanted.
    pub wanted: usize,
    /// Draws made.
    pub attempts: usize,
    /// The last reason a pose was rejected.
    pub last: String,
}

/// A uniformly random pose of the workspace box (not checked).
pub fn random_box_pose(ws: &Workspace, rng: &mut SimRng) -> Pose {
    let r = ws.ranges();
    let off: [f64; 6] = std::array::from_fn(|k| {
        if r[k][0] < r[k][1] {
            rng.random_range(r[k][0]..=r[k][1])
        } else {
            r[k][0]
        }
    });
    ws.pose_at(&off)
}

/// A random pose of the workspace box pushed to its faces: each offset is
/// at one of its bounds with probability `p_bound`, uniform otherwise
/// (optimal calibration poses lie on the boundary of the workspace).
pub fn random_boundary_pose(ws: &Workspace, p_bound: f64, rng: &mut SimRng) -> Pose {
    let r = ws.ranges();
    let off: [f64; 6] = std::array::from_fn(|k| {
        if rng.random_bool(p_bound) {
            if rng.random_bool(0.5) {
                r[k][0]
            } else {
                r[k][1]
            }
        } else if r[k][0] < r[k][1] {
            rng.random_range(r[k][0]..=r[k][1])
        } else {
            r[k][0]
        }
    });
    ws.pose_at(&off)
}

/// `count` random poses of the workspace box that every joint limit allows.
pub fn random_poses(
    kin: &Kinematics,
    ws: &Workspace,
    count: usize,
    rng: &mut SimRng,
) -> Result<Vec<Pose>, NotEnoughPoses> {
    reachable_poses(kin, count, rng, |rng| random_box_pose(ws, rng))
}

/// `count` reachable poses drawn by `draw`, rejecting the unreachable ones.
pub fn reachable_poses(
    kin: &Kinematics,
    count: usize,
    rng: &mut SimRng,
    mut draw: impl FnMut(&mut SimRng) -> Pose,
) -> Result<Vec<Pose>, NotEnoughPoses> {
    let max_attempts = 1000 * count.max(1) + 10_000;
    let mut out = Vec::with_capacity(count);
    let mut attempts = 0;
    let mut last = String::from("none");
    while out.len() < count {
        if attempts >= max_attempts {
            return Err(NotEnoughPoses {
                found: out.len(),
                wanted: count,
                attempts,
                last,
            });
        }
        attempts += 1;
        let pose = draw(rng);
        match kin.inverse_checked(&pose) {
            Ok(_) => out.push(pose),
            Err(e) => last = e.to_string(),
        }
    }
    Ok(out)
}

/// One simulated configuration: what the sensors and the device report.
#[derive(Clone, Debug)]
pub struct Sample {
    /// Leg and encoder readings.
    pub readings: Readings,
    /// Device reading: `b0` relative to `a0`.
    pub device: Pose,
    /// Position-only device readings: each target point in frame `a0`
    /// (empty when the robot has no target points).
    pub points: Vec<Vector3<f64>>,
}

fn normal(sigma: f64) -> Normal<f64> {
    Normal::new(0.0, sigma.max(0.0)).expect("finite non-negative sigma")
}

/// The device reading measured through three target points with noise.
pub fn noisy_device(reading: &Pose, noise: &NoiseModel, rng: &mut SimRng) -> Pose {
    let n = normal(noise.device_point);
    let local = noise.device_target();
    let measured: [Vector3<f64>; 3] = std::array::from_fn(|j| {
        let e = Vector3::new(n.sample(rng), n.sample(rng), n.sample(rng));
        reading.p + reading.r * local[j] + e
    });
    if noise.device_point == 0.0 {
        return *reading;
    }
    let (rr, p) = kabsch(&local, &measured).expect("three target points are not collinear");
    Pose { r: rr, p }
}

/// Simulate the cell at one pose: exact readings from the inverse
/// kinematics, plus noise.
pub fn simulate_pose(
    kin: &Kinematics,
    pose: &Pose,
    noise: &NoiseModel,
    rng: &mut SimRng,
) -> Result<Sample, KinematicsError> {
    let joints = kin.inverse_checked(pose)?;
    let mut readings = kin.readings(&joints);
    let nl = normal(noise.leg);
    let ne = normal(noise.encoder);
    for i in 0..6 {
        readings.legs[i] += nl.sample(rng);
        readings.phi[i][0] += ne.sample(rng);
        readings.phi[i][1] += ne.sample(rng);
    }
    let device = noisy_device(&kin.device_reading(pose), noise, rng);
    let np = normal(noise.point);
    let points = kin
        .device_points(pose)
        .into_iter()
        .map(|p| p + Vector3::new(np.sample(rng), np.sample(rng), np.sample(rng)))
        .collect();
    Ok(Sample {
        readings,
        device,
        points,
    })
}

/// A measurement data set holding simulated samples (every column present),
/// as if read from a file labelled `label`.
pub fn dataset(samples: &[Sample], label: &str) -> crate::io::table::Dataset {
    use crate::io::table::{point_columns, Group};
    let mut columns = Vec::new();
    for g in [Group::Legs, Group::Encoders, Group::Device] {
        columns.extend(g.columns());
    }
    let point_count = samples.first().map_or(0, |s| s.points.len());
    columns.extend(point_columns(point_count));
    crate::io::table::Dataset {
        path: label.to_string(),
        lines: (2..2 + samples.len()).collect(),
        legs: Some(samples.iter().map(|s| s.readings.legs).collect()),
        encoders: Some(samples.iter().map(|s| s.readings.phi).collect()),
        device: Some(samples.iter().map(|s| s.device).collect()),
        points: (point_count > 0).then(|| {
            samples
                .iter()
                .flat_map(|s| s.points.iter().copied())
                .collect()
        }),
        point_count,
        experiment: None,
        pose_id: None,
        config: None,
        fields: columns.clone(),
        columns,
        warnings: vec![],
        header_line: 1,
        conventions: Default::default(),
    }
}

/// A whole simulated campaign: `nominal` perturbed by the paper's
/// amplitudes (seed `seed`), `n` random reachable poses (seed `seed + 1`),
/// and their readings with `noise` (seed `seed + 2`). Returns the actual
/// robot and the samples.
pub fn campaign(
    nominal: &crate::robot::Robot,
    n: usize,
    seed: u64,
    noise: &NoiseModel,
) -> Result<(crate::robot::Robot, Vec<Sample>), NotEnoughPoses> {
    let mut actual = nominal.clone();
    actual.geometry = perturb(
        &nominal.geometry,
        &amplitudes(&nominal.geometry),
        &vec![false; nominal.geometry.space().len()],
        &mut rng(seed),
    );
    let kin = Kinematics::new(&actual);
    let poses = random_poses(&kin, &actual.workspace, n, &mut rng(seed.wrapping_add(1)))?;
    let mut r = rng(seed.wrapping_add(2));
    let samples = poses
        .iter()
        .map(|p| {
            simulate_pose(&kin, p, noise, &mut r).expect("random_poses returns reachable poses")
        })
        .collect();
    Ok((actual, samples))
}

/// A locked joint: leg (0-based), joint (0: q1, 1: q2, 2: q3).
pub type Lock = (usize, usize);

/// The values of the locked joints at a pose.
pub fn lock_values(
    kin: &Kinematics,
    pose: &Pose,
    locks: &[Lock],
) -> Result<Vec<f64>, KinematicsError> {
    locks
        .iter()
        .map(|&(i, j)| Ok(kin.leg_inverse(i, pose)?[j]))
        .collect()
}

/// `pose` moved (by the smallest steps) onto the poses where the locked
/// joints have `values`; `None` when it does not get there.
pub fn project_onto_locks(
    kin: &Kinematics,
    pose: &Pose,
    locks: &[Lock],
    values: &[f64],
) -> Option<Pose> {
    use nalgebra::{DMatrix, DVector};
    let mut x = *pose;
    for _ in 0..30 {
        let mut g = DVector::zeros(locks.len());
        let mut jac = DMatrix::zeros(locks.len(), 6);
        for (row, &(i, j)) in locks.iter().enumerate() {
            let leg = &kin.legs[i];
            let rb = x.r * leg.b;
            let v = leg.ra.transpose() * (x.p + rb - leg.a);
            let (q, d) = leg.inverse_derivatives(&v).ok()?;
            g[row] = q[j] - values[row];
            let n = leg.ra * d.dv.row(j).transpose();
            let w = rb.cross(&n);
            for k in 0..3 {
                jac[(row, k)] = n[k];
                jac[(row, 3 + k)] = w[k];
            }
        }
        if g.amax() < 1e-15 {
            return Some(x);
        }
        let jjt = &jac * jac.transpose();
        let step = jac.transpose() * jjt.cholesky()?.solve(&g);
        x = Pose {
            r: crate::rotation::exp_so3(&-Vector3::new(step[3], step[4], step[5])) * x.r,
            p: x.p - Vector3::new(step[0], step[1], step[2]),
        };
    }
    None
}

/// Whether a pose lies in the workspace box (offsets from home).
pub fn in_workspace(ws: &Workspace, pose: &Pose) -> bool {
    let ang = crate::rotation::euler_angles(&pose.r) - ws.home_angles;
    let d = pose.p - ws.home_p;
    let off = [d[0], d[1], d[2], ang[0], ang[1], ang[2]];
    off.iter()
        .zip(ws.ranges())
        .all(|(v, r)| *v >= r[0] - 1e-9 && *v <= r[1] + 1e-9)
}

/// `count` poses in experiments of `per` configurations: each
/// experiment's first pose is drawn by `draw`, the others are drawn and
/// moved onto its lock values (redrawn when that leaves the joint limits
/// or the workspace box). Returns the poses and their experiment numbers.
pub fn constrained_poses(
    kin: &Kinematics,
    ws: &Workspace,
    locks: &[Lock],
    count: usize,
    per: usize,
    rng: &mut SimRng,
    mut draw: impl FnMut(&mut SimRng) -> Pose,
) -> Result<(Vec<Pose>, Vec<i64>), NotEnoughPoses> {
    let per = per.max(2);
    let mut poses = Vec::with_capacity(count);
    let mut ids = Vec::with_capacity(count);
    let mut values = Vec::new();
    let max_attempts = 1000 * count.max(1) + 10_000;
    let mut attempts = 0;
    let mut last = String::from("none");
    while poses.len() < count {
        if attempts >= max_attempts {
            return Err(NotEnoughPoses {
                found: poses.len(),
                wanted: count,
                attempts,
                last,
            });
        }
        attempts += 1;
        let first = poses.len() % per == 0;
        let pose = draw(rng);
        let moved = if first {
            match lock_values(kin, &pose, locks) {
                Ok(v) => {
                    values = v;
                    Some(pose)
                }
                Err(e) => {
                    last = e.to_string();
                    None
                }
            }
        } else {
            project_onto_locks(kin, &pose, locks, &values)
        };
        match moved {
            Some(p) if !in_workspace(ws, &p) => last = "moved out of the workspace box".into(),
            Some(p) => match kin.inverse_checked(&p) {
                Ok(_) => {
                    ids.push((poses.len() / per) as i64 + 1);
                    poses.push(p);
                }
                Err(e) => last = e.to_string(),
            },
            None if !first => last = "could not be moved onto the experiment's locks".into(),
            None => {}
        }
    }
    Ok((poses, ids))
}

/// Poses on their experiments' locks: the poses, their experiment numbers
/// and the indices of the given poses that were replaced.
#[derive(Clone, Debug)]
pub struct OnLocks {
    /// The poses.
    pub poses: Vec<Pose>,
    /// Experiment number of each.
    pub experiments: Vec<i64>,
    /// Indices of the given poses replaced by random ones.
    pub replaced: Vec<usize>,
}

/// Given poses grouped in experiments of `per` (in order), each moved onto
/// its experiment's lock values (those of its first pose). A pose that
/// cannot be moved within the joint limits and the workspace box is
/// replaced by a random one that can (drawn from `rng`); the indices of the
/// replaced poses come back with the poses and their experiment numbers.
pub fn onto_experiments(
    kin: &Kinematics,
    ws: &Workspace,
    locks: &[Lock],
    poses: &[Pose],
    per: usize,
    rng: &mut SimRng,
) -> Result<OnLocks, NotEnoughPoses> {
    let per = per.max(2);
    let mut out = Vec::with_capacity(poses.len());
    let mut ids = Vec::with_capacity(poses.len());
    let mut replaced = Vec::new();
    let mut values = Vec::new();
    for (k, pose) in poses.iter().enumerate() {
        let first = k % per == 0;
        let usable = |p: &Pose, values: &[f64]| -> Option<Pose> {
            let moved = if first {
                Some(*p)
            } else {
                project_onto_locks(kin, p, locks, values)
            };
            moved.filter(|m| in_workspace(ws, m) && kin.inverse_checked(m).is_ok())
        };
        let mut chosen = usable(pose, &values);
        let mut attempts = 0;
        while chosen.is_none() {
            if attempts >= 10_000 {
                return Err(NotEnoughPoses {
                    found: k,
                    wanted: poses.len(),
                    attempts,
                    last: "no random pose could be moved onto the experiment's locks".into(),
                });
            }
            attempts += 1;
            chosen = usable(&random_box_pose(ws, rng), &values);
        }
        if attempts > 0 {
            replaced.push(k);
        }
        let p = chosen.expect("found above");
        if first {
            values = lock_values(kin, &p, locks).expect("a reachable pose has joint values");
        }
        ids.push((k / per) as i64 + 1);
        out.push(p);
    }
    Ok(OnLocks {
        poses: out,
        experiments: ids,
        replaced,
    })
}

/// Draw `count` reachable poses, moved onto experiments' locks (of
/// `per_experiment` configurations) when joints are constrained, and
/// simulate exact readings: configurations for observability studies.
pub fn drawn_dataset(
    robot: &crate::robot::Robot,
    locks: &[Lock],
    count: usize,
    per_experiment: usize,
    seed: u64,
) -> Result<crate::io::table::Dataset, NotEnoughPoses> {
    let kin = Kinematics::new(robot);
    let ws = &robot.workspace;
    let mut rng = rng(seed);
    let (poses, ids): (Vec<Pose>, Option<Vec<i64>>) = if locks.is_empty() {
        (random_poses(&kin, ws, count, &mut rng)?, None)
    } else {
        let (p, ids) = constrained_poses(&kin, ws, locks, count, per_experiment, &mut rng, |r| {
            random_box_pose(ws, r)
        })?;
        (p, Some(ids))
    };
    let mut srng = self::rng(0);
    let samples: Vec<_> = poses
        .iter()
        .map(|p| {
            simulate_pose(&kin, p, &NoiseModel::none(), &mut srng)
                .expect("drawn poses are reachable")
        })
        .collect();
    let mut data = dataset(&samples, "drawn configurations");
    if let Some(ids) = ids {
        data.experiment = Some(ids);
        data.columns
            .push(crate::io::table::EXPERIMENT_COLUMN.to_string());
    }
    Ok(data)
}

mod measure;
pub use measure::{measurement_table, MeasureError, MeasurementTable, Measuring};
