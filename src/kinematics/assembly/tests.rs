//! The solver against the reference cases: Dietmaier's 40 real postures,
//! random 6-6 geometries checked by many-start Newton.

use super::reference::many_start;
use super::*;
use nalgebra::Matrix3;

/// The largest relative leg-length error of a pose.
fn length_error(m: &PointModel, l: &[f64; 6], pose: &Pose) -> f64 {
    (0..6)
        .map(|i| ((pose.r * m.platform[i] + pose.p - m.base[i]).norm() - l[i]).abs() / l[i])
        .fold(0.0, f64::max)
}

fn apart(a: &Pose, b: &Pose) -> f64 {
    (a.p - b.p).norm() + (a.r - b.r).norm()
}

/// Dietmaier's platform: 40 real solutions, certified, each meeting the
/// lengths to 1e-9 relative, the published posture among them.
#[test]
fn dietmaier_has_forty_real_certified_solutions() {
    let (model, lengths) = dietmaier();
    let all = solve(&model, &lengths).unwrap();
    assert_eq!(all.real.len(), 40);
    assert!(all.certified);
    for s in &all.real {
        assert!(s.certified);
        assert!(length_error(&model, &lengths, &s.pose) < 1e-9);
    }
    let known = Pose {
        r: Matrix3::new(
            -0.040450357031281,
            -0.932229494397471,
            0.359599691867884,
            0.983337493748685,
            0.026695523074364,
            0.179818582009314,
            -0.177231887661606,
            0.360881585597300,
            0.915616371179918,
        ),
        p: Vector3::new(0.955868038233880, -0.046995628998516, -0.290013283037649),
    };
    let nearest = all
        .real
        .iter()
        .map(|s| apart(&s.pose, &known))
        .fold(f64::INFINITY, f64::min);
    assert!(nearest < 1e-9, "{nearest}");
    // The method has no randomness (its start systems are fixed): every
    // run is this one.
}

/// A random real 6-6 geometry with leg lengths of a random pose.
fn random_geometry(seed: u64) -> (PointModel, [f64; 6], Pose) {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut v = |k: f64| Vector3::from_fn(|_, _| rng.random_range(-k..k));
    let model = PointModel {
        base: std::array::from_fn(|_| v(1.0)),
        platform: std::array::from_fn(|_| v(0.7)),
    };
    let pose = Pose {
        r: crate::rotation::exp_so3(&v(0.5)),
        p: v(0.3) + Vector3::new(0.0, 0.0, 1.0),
    };
    let lengths =
        std::array::from_fn(|i| (pose.r * model.platform[i] + pose.p - model.base[i]).norm());
    (model, lengths, pose)
}

/// Random 6-6 geometries: 40 finite roots in all, certified, and the real
/// ones exactly those an independent many-start Newton search finds.
#[test]
fn random_geometries_have_forty_finite_roots_and_the_real_ones_of_newton() {
    for seed in 0..12 {
        let (model, lengths, pose) = random_geometry(seed);
        let all = solve(&model, &lengths).unwrap();
        assert_eq!(all.real.len() + all.complex, 40, "seed {seed}");
        assert_eq!((all.at_infinity, all.singular, all.unclassified), (0, 0, 0));
        assert!(all.certified, "seed {seed}");
        for s in &all.real {
            assert!(length_error(&model, &lengths, &s.pose) < 1e-9);
        }
        let nearest = |p: &Pose| {
            all.real
                .iter()
                .map(|s| apart(&s.pose, p))
                .fold(f64::INFINITY, f64::min)
        };
        assert!(nearest(&pose) < 1e-8, "seed {seed}: the drawn pose");
        let found = many_start(&model, &lengths, 4000, 3.0, seed);
        assert_eq!(found.len(), all.real.len(), "seed {seed}");
        for f in &found {
            assert!(nearest(f) < 1e-7, "seed {seed}");
        }
    }
}

/// The example robot (planar base and platform): at home the solutions
/// come in mirror pairs through the base plane with opposite `det_sign`,
/// home is solution 1 and Newton's; 16 real and 12 complex roots, and 12
/// paths end at infinity (the symmetric design has 28 finite roots).
#[test]
fn the_example_robot_has_mirror_pairs_and_home_first() {
    let robot = crate::robot::example_robot();
    let kin = crate::kinematics::Kinematics::new(&robot);
    let home = kin.home;
    let readings: [f64; 6] =
        std::array::from_fn(|i| kin.legs[i].reading_from_q3(kin.leg_length(i, &home).unwrap()));
    let m = modes(&kin, &readings, &home).unwrap();
    assert_eq!(
        (
            m.solutions.len(),
            m.complex,
            m.at_infinity,
            m.singular,
            m.unclassified
        ),
        (16, 12, 12, 0, 0)
    );
    assert!(m.certified);
    let first = &m.solutions[0];
    assert!(first.distance < 1e-6 && first.newton && first.det_sign == 1);
    assert_eq!(m.solutions.iter().filter(|s| s.newton).count(), 1);
    let mirror = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
    for s in &m.solutions {
        let image = Pose {
            r: mirror * s.pose.r * mirror,
            p: mirror * s.pose.p,
        };
        let pair = m
            .solutions
            .iter()
            .find(|o| apart(&o.pose, &image) < 1e-6)
            .expect("the mirror image is a solution");
        assert_eq!(pair.det_sign, -s.det_sign);
        let lengths: Vec<f64> = (0..6)
            .map(|i| kin.leg_length(i, &s.pose).unwrap())
            .collect();
        for i in 0..6 {
            assert!((kin.legs[i].reading_from_q3(lengths[i]) - readings[i]).abs() < 1e-7);
        }
    }
}

/// With U-joint offsets the point model's roots are polished by the full
/// model: each solution meets the readings, and none is certified.
#[test]
fn u_joint_offsets_give_polished_uncertified_solutions() {
    let mut robot = crate::robot::example_robot();
    for (i, leg) in robot.geometry.legs.iter_mut().enumerate() {
        leg.d = 2.0 + i as f64;
    }
    let kin = crate::kinematics::Kinematics::new(&robot);
    let home = kin.home;
    let readings: [f64; 6] =
        std::array::from_fn(|i| kin.legs[i].reading_from_q3(kin.leg_length(i, &home).unwrap()));
    let m = modes(&kin, &readings, &home).unwrap();
    assert!(!m.certified);
    assert!(m.solutions.len() >= 2);
    assert!(m.solutions[0].distance < 1e-6 && m.solutions[0].newton);
    for s in &m.solutions {
        for i in 0..6 {
            let q3 = kin.leg_length(i, &s.pose).unwrap();
            assert!((kin.legs[i].reading_from_q3(q3) - readings[i]).abs() < 1e-7);
        }
    }
}

/// The AVX2 build of the tracker and the plain one end every path at the
/// same bits.
#[test]
fn the_register_build_and_the_plain_build_agree_to_the_bit() {
    let (model, lengths, _) = random_geometry(3);
    let norm = params::Normalised::new(&model.base, &model.platform, &lengths).unwrap();
    let system = &start::systems()[0];
    let h = Homotopy::new(
        &system.params.quadrics(),
        &system.params.midpoint(&norm.params).quadrics(),
        &norm.params.quadrics(),
    );
    for z in &system.roots {
        let (fast, plain) = (track::track(&h, z), track::track_body(&h, z));
        assert_eq!(fast.steps, plain.steps);
        assert_eq!(fast.s.to_bits(), plain.s.to_bits());
        for k in 0..8 {
            assert_eq!(fast.z[k].re.to_bits(), plain.z[k].re.to_bits());
            assert_eq!(fast.z[k].im.to_bits(), plain.z[k].im.to_bits());
        }
    }
}
