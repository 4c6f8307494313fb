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
