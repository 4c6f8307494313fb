//! Inverse and forward kinematics invert each other on the example robot
//! and on a perturbed robot with U-joint defects.

use hexcal::kinematics::{fk, Kinematics};
use hexcal::params::{Geometry, N_PARAMS};
use hexcal::robot::{example_robot, Pose, Robot};
use hexcal::sim::{self, NoiseModel};
use nalgebra::Vector3;

fn perturbed_with_defects() -> Robot {
    let mut robot = example_robot();
    let mut amp = sim::paper_amplitudes();
    // Defects well above the paper's amplitudes, so the test exercises them.
    for i in 0..6 {
        amp[i * 15 + 13] = 0.5f64.to_radians(); // beta
        amp[i * 15 + 14] = 2.0; // d
    }
    let g = sim::perturb(&robot.geometry, &amp, &[false; N_PARAMS], &mut sim::rng(7));
    assert!(g.legs.iter().all(|l| l.beta != 0.0 && l.d != 0.0));
    robot.geometry = g;
    robot
}

fn ik_fk_round_trip(robot: &Robot, seed: u64) {
    let kin = Kinematics::new(robot);
    let poses = sim::random_poses(&kin, &robot.workspace, 10_000, &mut sim::rng(seed)).unwrap();
    let opts = fk::NewtonOptions::default();
    let (mut worst_p, mut worst_r, mut worst_cf) = (0.0f64, 0.0f64, 0.0f64);
    for pose in &poses {
        let j = kin.inverse_checked(pose).unwrap();
        let r = kin.readings(&j);
        let sol = fk::newton(&kin, &r.legs, &kin.home, &opts).expect("Newton from home converges");
        let (dp, dr) = sol.pose.distance(pose);
        worst_p = worst_p.max(dp);
        worst_r = worst_r.max(dr);
        let cf = fk::closed_form(&kin, &r.legs, &r.phi).unwrap();
        let (cp, cr) = cf.distance(pose);
        worst_cf = worst_cf.max(cp).max(cr * 1000.0);
    }
    assert!(worst_p < 1e-9, "position error {worst_p:e} mm");
    assert!(worst_r < 1e-9, "orientation error {worst_r:e} rad");
    // "Exactly" up to rounding: 1e-10 mm and 1e-13 rad.
    assert!(worst_cf < 1e-10, "closed-form error {worst_cf:e}");
}

#[test]
fn ik_then_fk_returns_the_pose_example_robot() {
    ik_fk_round_trip(&example_robot(), 1);
}

#[test]
fn ik_then_fk_returns_the_pose_perturbed_robot_with_defects() {
    ik_fk_round_trip(&perturbed_with_defects(), 2);
}

/// The leg length alone (the stroke gate's) is the full inverse's `q_i3`
/// to rounding, on 10,000 poses of a robot with U-joint defects, and fails
/// where the full inverse fails.
#[test]
fn leg_length_alone_equals_the_full_inverse() {
    let robot = perturbed_with_defects();
    let kin = Kinematics::new(&robot);
    let poses = sim::random_poses(&kin, &robot.workspace, 10_000, &mut sim::rng(5)).unwrap();
    let mut worst = 0.0f64;
    for pose in &poses {
        for i in 0..6 {
            let q = kin.leg_inverse(i, pose).unwrap();
            let l = kin.leg_length(i, pose).unwrap();
            worst = worst.max((l - q[2]).abs() / q[2]);
        }
    }
    assert!(worst <= 4.0 * f64::EPSILON, "relative difference {worst:e}");
    // A pose that is not a number has no inverse either way.
    let mut bad = poses[0];
    bad.p = Vector3::new(f64::NAN, 0.0, 0.0);
    assert!(kin.leg_inverse(0, &bad).is_err());
    assert!(kin.leg_length(0, &bad).is_err());
}

#[test]
fn newton_warm_start_converges_in_few_iterations() {
    let robot = example_robot();
    let kin = Kinematics::new(&robot);
    let poses = sim::random_poses(&kin, &robot.workspace, 200, &mut sim::rng(3)).unwrap();
    for w in poses.windows(2) {
        let r = kin.readings(&kin.inverse(&w[1]).unwrap());
        let near = hexcal::robot::Pose {
            r: w[1].r * hexcal::rotation::exp_so3(&nalgebra::Vector3::new(1e-4, -1e-4, 2e-4)),
            p: w[1].p + nalgebra::Vector3::new(0.01, 0.02, -0.01),
        };
        let sol = fk::newton(&kin, &r.legs, &near, &Default::default()).unwrap();
        assert!(
            sol.iterations <= 3,
            "{} iterations from a nearby start",
            sol.iterations
        );
    }
}

#[test]
fn newton_reports_divergence_instead_of_a_wrong_pose() {
    let robot = example_robot();
    let kin = Kinematics::new(&robot);
    // Leg lengths no pose can have: legs far beyond any assembly.
    let legs = [100.0, 2000.0, 100.0, 2000.0, 100.0, 2000.0];
    let opts = fk::NewtonOptions::default();
    assert!(fk::newton(&kin, &legs, &kin.home, &opts).is_err());
    assert!(matches!(
        fk::newton(&kin, &[f64::NAN; 6], &kin.home, &opts),
        Err(fk::FkError::NonFinite)
    ));
}

#[test]
fn device_reading_inverts() {
    let robot = perturbed_with_defects();
    let kin = Kinematics::new(&robot);
    let pose = robot.workspace.pose_at(&[5.0, 6.0, -7.0, 0.1, 0.05, -0.03]);
    let m = kin.device_reading(&pose);
    let back = kin.pose_from_device(&m);
    let (dp, dr) = back.distance(&pose);
    assert!(dp < 1e-12 && dr < 1e-14);
    // Equation (13): Ra0 T0 + Ra0 R0 Rb0^T (b_i - b0) - (a_i - a0) = B_i - a_i.
    let t = &robot.geometry.target;
    let ra0 = hexcal::rotation::euler(&t.ra0);
    let rb0 = hexcal::rotation::euler(&t.rb0);
    for (i, leg) in robot.geometry.legs.iter().enumerate() {
        let lhs = ra0 * m.p + ra0 * m.r * rb0.transpose() * (leg.b - t.b0) - (leg.a - t.a0);
        let rhs = kin.platform_point(i, &pose) - leg.a;
        assert!((lhs - rhs).norm() < 1e-10);
    }
}

#[test]
fn unreachable_pose_names_the_limit() {
    let robot = example_robot();
    let kin = Kinematics::new(&robot);
    let high = robot.workspace.pose_at(&[0.0, 0.0, 300.0, 0.0, 0.0, 0.0]);
    let err = kin.inverse_checked(&high).unwrap_err().to_string();
    assert!(
        err.contains("stroke q3") && err.contains("[505, 805] mm"),
        "{err}"
    );
    let tilted = robot.workspace.pose_at(&[0.0, 0.0, 0.0, 0.0, 0.9, 0.0]);
    let err = kin.inverse_checked(&tilted).unwrap_err().to_string();
    assert!(err.contains("limit"), "{err}");
}

#[test]
fn simulated_noise_has_the_documented_spread() {
    let robot = example_robot();
    let kin = Kinematics::new(&robot);
    let pose = robot.workspace.home();
    let noise = NoiseModel::paper();
    let exact = kin.readings(&kin.inverse(&pose).unwrap());
    let exact_dev = kin.device_reading(&pose);
    let mut rng = sim::rng(11);
    let n = 20_000;
    let (mut sl, mut se, mut sp, mut sr) = (0.0, 0.0, 0.0, 0.0);
    for _ in 0..n {
        let s = sim::simulate_pose(&kin, &pose, &noise, &mut rng).unwrap();
        sl += (s.readings.legs[0] - exact.legs[0]).powi(2);
        se += (s.readings.phi[3][1] - exact.phi[3][1]).powi(2);
        sp += (s.device.p[2] - exact_dev.p[2]).powi(2);
        sr += hexcal::rotation::angle_between(&s.device.r, &exact_dev.r).powi(2);
    }
    let nf = n as f64;
    let rel = |got: f64, want: f64| (got / want - 1.0).abs();
    assert!(rel((sl / nf).sqrt(), 0.004) < 0.03, "leg sigma");
    assert!(
        rel((se / nf).sqrt(), 0.001f64.to_radians()) < 0.03,
        "encoder sigma"
    );
    // Three points: the centroid's coordinate sigma is 5 um / sqrt(3).
    assert!(
        rel((sp / nf).sqrt(), 0.005 / 3f64.sqrt()) < 0.03,
        "device position sigma"
    );
    // Rotation angle: sigma per axis about x, y is s/(r sqrt(3/2)), about z
    // s/(r sqrt 3); the RMS angle is the root of their sum of squares.
    let s_xy = 0.005 / (100.0 * 1.5f64.sqrt());
    let s_z = 0.005 / (100.0 * 3f64.sqrt());
    let want = (2.0 * s_xy * s_xy + s_z * s_z).sqrt();
    assert!(
        rel((sr / nf).sqrt(), want) < 0.03,
        "device rotation sigma {} vs {want}",
        (sr / nf).sqrt()
    );
}

#[test]
fn geometry_vector_round_trip() {
    let g = perturbed_with_defects().geometry;
    assert_eq!(Geometry::from_vector(&g.to_vector()), g);
}

/// Sign of the determinant of d(leg lengths)/d(dp, dw), by central
/// differences of inverse kinematics (independent of the FK code).
fn mode_sign(kin: &Kinematics, pose: &Pose) -> Option<bool> {
    let h = 1e-6;
    let len = |p: &Pose| -> Option<[f64; 6]> {
        let j = kin.inverse(p).ok()?;
        Some(std::array::from_fn(|i| j.q[i][2]))
    };
    let mut m = nalgebra::Matrix6::zeros();
    for k in 0..6 {
        let mut d = nalgebra::Vector6::zeros();
        d[k] = h;
        let shift = |s: f64| Pose {
            r: hexcal::rotation::exp_so3(&(Vector3::new(d[3], d[4], d[5]) * s)) * pose.r,
            p: pose.p + Vector3::new(d[0], d[1], d[2]) * s,
        };
        let (a, b) = (len(&shift(1.0))?, len(&shift(-1.0))?);
        for i in 0..6 {
            m[(i, k)] = (a[i] - b[i]) / (2.0 * h);
        }
    }
    // Columns scaled to unit norm (mm and mm/rad differ by the platform's
    // size; positive scaling keeps the sign), then compared with
    // Hadamard's bound, the product of the row norms.
    for k in 0..6 {
        let n = m.column(k).norm();
        m.column_mut(k).unscale_mut(n);
    }
    let det = m.determinant();
    let bound: f64 = (0..6).map(|i| m.row(i).norm()).product();
    (det.abs() > 1e-6 * bound).then_some(det > 0.0)
}

#[test]
fn assembly_mode_changes_are_flagged() {
    // From far starts (rotations up to 90 deg), Newton sometimes converges
    // in another assembly mode than its start; the flag agrees with the
    // determinant's sign computed independently at both ends.
    let robot = example_robot();
    let kin = Kinematics::new(&robot);
    let poses = sim::random_poses(&kin, &robot.workspace, 50, &mut sim::rng(3)).unwrap();
    let mut rng = sim::rng(4);
    let (mut converged, mut flagged) = (0, 0);
    for (k, pose) in poses.iter().enumerate() {
        let legs = kin.readings(&kin.inverse(pose).unwrap()).legs;
        for _ in 0..20 {
            let w = Vector3::from_fn(|_, _| rand::Rng::random_range(&mut rng, -1.5..1.5));
            let start = Pose {
                r: hexcal::rotation::exp_so3(&w) * pose.r,
                p: pose.p
                    + Vector3::new(0.0, 0.0, rand::Rng::random_range(&mut rng, -300.0..300.0)),
            };
            let Ok(sol) = fk::newton(&kin, &legs, &start, &Default::default()) else {
                continue;
            };
            let (Some(s0), Some(s1)) = (mode_sign(&kin, &start), mode_sign(&kin, &sol.pose)) else {
                continue;
            };
            converged += 1;
            assert_eq!(sol.mode_changed, s0 != s1, "pose {k}");
            flagged += sol.mode_changed as usize;
        }
    }
    assert!(converged > 300, "{converged}");
    assert!(flagged > 0, "no mode change among {converged} solves");
    println!("{flagged} of {converged} converged solves changed assembly mode");
}
