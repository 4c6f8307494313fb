//! `hexcal workspace`: the example robot's box holds no singularity; a box
//! stretched in rz until the leg Jacobian's determinant changes sign has
//! its crossing found where a fine direct scan finds it.

use crate::common::run::{ok, tmpdir};
use hexcal::kinematics::jacobian;
use hexcal::kinematics::workspace::scan;
use hexcal::kinematics::Kinematics;
use hexcal::robot::example_robot;

#[test]
fn the_example_box_has_no_singularity_and_keeps_its_mode() {
    let robot = example_robot();
    let kin = Kinematics::new(&robot);
    let s = scan(&kin, &robot.workspace, 2, |_, _| {}).unwrap();
    assert_eq!(s.poses.len(), 64);
    assert!(s.crossings.is_empty());
    assert!(s.poses.iter().all(|g| g.det_sign == 1 && g.certified));
    let worst = s.worst_condition().unwrap();
    assert!(
        worst.condition > 1.0 && worst.condition < 10.0,
        "{}",
        worst.condition
    );
    // Another assembly mode is far away at every corner: more than 100 mm
    // or 30 deg.
    for g in &s.poses {
        let (mm, deg) = g.other_mode.unwrap();
        assert!(mm > 100.0 || deg > 30.0, "{mm} mm {deg} deg");
    }
}

#[test]
fn a_box_stretched_across_a_singularity_has_its_crossing_found() {
    let mut robot = example_robot();
    let kin = Kinematics::new(&robot);
    let ws = robot.workspace.clone();
    // A fine direct scan of the determinant along rz at home's position.
    let det = |rz_deg: f64| {
        let pose = ws.pose_at(&[0.0, 0.0, 0.0, rz_deg.to_radians(), 0.0, 0.0]);
        jacobian::at_pose(&kin, &pose).determinant()
    };
    let home = det(0.0).signum();
    let step = 0.001;
    let cross = (1..180_000)
        .map(|k| k as f64 * step)
        .find(|&a| det(a).signum() != home)
        .expect("the determinant changes sign below 180 deg of rz");
    robot.workspace.xyz = [[0.0; 2]; 3];
    robot.workspace.angles = [[0.0, (cross + 7.0).to_radians()], [0.0; 2], [0.0; 2]];
    let s = scan(&kin, &robot.workspace, 3, |_, _| {}).unwrap();
    assert!(!s.crossings.is_empty());
    for c in &s.crossings {
        let found = c.at[3].to_degrees();
        assert!(
            (found - cross).abs() < 2.0 * step,
            "{found} against {cross}"
        );
    }
}

#[test]
fn the_command_writes_its_report() {
    let d = tmpdir("workspace");
    ok(&["example-robot", "--out", "r.toml"], &d);
    let out = ok(
        &[
            "workspace",
            "--robot",
            "r.toml",
            "--grid",
            "2",
            "--report",
            "w.json",
            "--html",
            "w.html",
            "--quiet",
        ],
        &d,
    );
    assert!(out.contains("no singularity inside the box"), "{out}");
    let w: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("w.json")).unwrap()).unwrap();
    assert_eq!(w["poses"], 64);
    assert_eq!(w["singularity_inside"], false);
    assert!(w["nearest_other_mode"]["mm"].as_f64().unwrap() > 0.0);
    assert!(w["worst_condition"]["condition"].as_f64().unwrap() > 1.0);
    // Three planes, coloured by the condition number and by the distance
    // to the nearest other mode.
    let html = std::fs::read_to_string(d.join("w.html")).unwrap();
    assert_eq!(html.matches("<svg").count(), 6);
}
