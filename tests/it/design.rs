//! Pose planning: chosen poses are reachable, DETMAX beats random designs.

use hexcal::calib::{CalibrationOptions, Method};
use hexcal::design::{plan, PlanOptions};
use hexcal::kinematics::Kinematics;
use hexcal::robot::example_robot;

fn planned(method: Method, candidates: usize) -> hexcal::design::Plan {
    let mut o = PlanOptions::new(CalibrationOptions::new(method), 16);
    o.candidates = candidates;
    o.seed = 7;
    plan(&example_robot(), &o, &mut |_| {}).unwrap()
}

#[test]
fn planned_poses_are_reachable_and_beat_random_designs() {
    let robot = example_robot();
    let kin = Kinematics::new(&robot);
    for method in [Method::M1, Method::M3] {
        let p = planned(method, 3000);
        assert_eq!(p.poses.len(), 16);
        for pose in &p.poses {
            kin.inverse_checked(pose)
                .expect("planned pose is reachable");
        }
        assert!(p.converged);
        assert!(
            p.log_det_history.windows(2).all(|w| w[1] >= w[0] - 1e-9),
            "log det never decreases"
        );
        let mut random: Vec<f64> = p.random.iter().map(|q| q.median_std).collect();
        assert_eq!(random.len(), 20);
        random.sort_by(|a, b| a.total_cmp(b));
        let ratio = random[10] / p.quality.median_std;
        assert!(
            ratio >= 2.0,
            "{}: median std only {ratio:.2}x lower than random",
            method.name()
        );
        let mut rl: Vec<f64> = p.random.iter().map(|q| q.log_det).collect();
        rl.sort_by(|a, b| a.total_cmp(b));
        assert!(
            p.quality.log_det > *rl.last().unwrap(),
            "better than every random design"
        );
        assert!(
            p.on_boundary >= 12,
            "{} of 16 on the boundary",
            p.on_boundary
        );
    }
}

/// The chosen poses keep the margins (2 % of the stroke, 0.5 deg from the
/// angle limits) on the nominal robot, are all distinct, and stay reachable
/// by actual robots that differ from it by the paper's error amplitudes.
#[test]
fn planned_poses_keep_their_margins_and_are_distinct() {
    let robot = example_robot();
    let kin = Kinematics::new(&robot);
    let p = planned(Method::M1, 3000);
    let lim = &robot.limits;
    let s = 0.02 * (lim.stroke[1] - lim.stroke[0]);
    let a = 0.5f64.to_radians();
    let mut closest_stroke = f64::INFINITY;
    for pose in &p.poses {
        let j = kin.inverse_checked(pose).unwrap();
        for i in 0..6 {
            let q = j.q[i];
            closest_stroke = closest_stroke.min((q[2] - lim.stroke[0]).min(lim.stroke[1] - q[2]));
            assert!(q[0].abs() <= lim.ujoint - a && q[1].abs() <= lim.ujoint - a);
            assert!(j.sphere[i] <= lim.sjoint - a);
        }
    }
    assert!(closest_stroke >= s - 1e-9, "{closest_stroke} < {s}");
    for (k, x) in p.poses.iter().enumerate() {
        for y in &p.poses[k + 1..] {
            let (dp, dr) = x.distance(y);
            assert!(dp > 1e-6 || dr > 1e-9, "pose {k} repeated");
        }
    }
    // Actual robots: the paper's amplitudes, five draws.
    let amp = hexcal::sim::amplitudes(&robot.geometry);
    let keep = vec![false; amp.len()];
    for seed in 1..=5 {
        let mut actual = robot.clone();
        actual.geometry =
            hexcal::sim::perturb(&robot.geometry, &amp, &keep, &mut hexcal::sim::rng(seed));
        let ka = Kinematics::new(&actual);
        for pose in &p.poses {
            ka.inverse_checked(pose)
                .expect("the actual robot reaches the planned pose");
        }
    }
    // Written rounded to 1e-9: no cell has more than nine decimals.
    let text = hexcal::io::table::poses_to_csv(&p.poses);
    for cell in text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .flat_map(|l| l.split(','))
    {
        let decimals = cell.split_once('.').map_or(0, |(_, d)| d.len());
        assert!(decimals <= 9, "{cell}");
    }
}
