//! Shared helpers of the integration tests: simulated campaigns.
#![allow(dead_code)]

pub mod run;

use hexcal::io::table::Dataset;
use hexcal::kinematics::Kinematics;
use hexcal::params::{match_params, N_PARAMS};
use hexcal::robot::{example_robot, Pose, Robot};
use hexcal::sim::{self, NoiseModel};
use nalgebra::Vector3;

/// A keep-mask from glob patterns.
pub fn keep(patterns: &[&str]) -> [bool; N_PARAMS] {
    let mut k = [false; N_PARAMS];
    for p in patterns {
        for i in match_params(p).unwrap() {
            k[i] = true;
        }
    }
    k
}

/// `nominal` perturbed with the paper's amplitudes (5 mm on target
/// points), keeping `keep_exact`.
pub fn actual(nominal: &Robot, seed: u64, keep_exact: &[&str]) -> Robot {
    let mut r = nominal.clone();
    let space = nominal.geometry.space();
    let keep = hexcal::params::ParamSet::parse(keep_exact)
        .unwrap()
        .mask(&space)
        .unwrap();
    r.geometry = sim::perturb(
        &nominal.geometry,
        &sim::amplitudes(&nominal.geometry),
        &keep,
        &mut sim::rng(seed),
    );
    r
}

/// A second geometry: a 3-3-like platform with a non-planar base, other
/// radii, a tilted target frame and a different home height.
pub fn other_robot() -> Robot {
    let mut r = example_robot();
    r.name = "test geometry 2".into();
    for (i, leg) in r.geometry.legs.iter_mut().enumerate() {
        let k = (i / 2) as f64;
        let (ta, tb) = if i % 2 == 0 {
            (120.0 * k - 25.0, 120.0 * k - 40.0)
        } else {
            (120.0 * k + 25.0, 120.0 * k + 40.0)
        };
        let (ta, tb) = (f64::to_radians(ta), f64::to_radians(tb));
        leg.a = Vector3::new(
            500.0 * ta.cos(),
            500.0 * ta.sin(),
            if i % 2 == 0 { 15.0 } else { -10.0 },
        );
        leg.b = Vector3::new(200.0 * tb.cos(), 200.0 * tb.sin(), 0.0);
    }
    r.workspace.home_p = Vector3::new(0.0, 0.0, 620.0);
    // Re-derive the leg frames along the legs at home.
    for leg in r.geometry.legs.iter_mut() {
        let z = (r.workspace.home_p + leg.b - leg.a).normalize();
        let t = Vector3::z().cross(&leg.a).normalize();
        let x = (t - z * z.dot(&t)).normalize();
        let y = z.cross(&x);
        leg.ra = hexcal::rotation::euler_angles(&nalgebra::Matrix3::from_columns(&[x, y, z]));
    }
    r.geometry.target.ra0 = Vector3::new(0.2, -0.1, 0.05);
    r.geometry.target.rb0 = Vector3::new(-0.3, 0.05, 0.1);
    r.limits.stroke = [450.0, 900.0];
    r
}

/// A measurement data set simulated from `robot` at `poses`.
pub fn dataset(robot: &Robot, poses: &[Pose], noise: &NoiseModel, seed: u64) -> Dataset {
    let kin = Kinematics::new(robot);
    let mut rng = sim::rng(seed);
    let samples: Vec<_> = poses
        .iter()
        .map(|p| sim::simulate_pose(&kin, p, noise, &mut rng).unwrap())
        .collect();
    sim::dataset(&samples, "<simulated>")
}

/// Random reachable poses of `robot`.
pub fn poses(robot: &Robot, n: usize, seed: u64) -> Vec<Pose> {
    sim::random_poses(
        &Kinematics::new(robot),
        &robot.workspace,
        n,
        &mut sim::rng(seed),
    )
    .unwrap()
}
