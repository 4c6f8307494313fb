//! `hexcal fk --all`: every real solution of each row, one line per
//! solution, sorted from home, with the assembly-mode columns and the JSON
//! report of counts and certificates.

use crate::common::run::{hexcal, ok, stderr, tmpdir};
use hexcal::io::table::{parse_poses, poses_to_csv, ReadOptions};
use hexcal::kinematics::Kinematics;
use hexcal::robot::{example_robot, Pose};
use nalgebra::Vector3;

/// Three poses of the example robot's workspace, home first.
fn poses() -> Vec<Pose> {
    let home = Kinematics::new(&example_robot()).home;
    vec![
        home,
        Pose::from_euler(
            Vector3::new(30.0, -20.0, 610.0),
            Vector3::new(0.05, -0.03, 0.02),
        ),
        Pose::from_euler(
            Vector3::new(-40.0, 10.0, 580.0),
            Vector3::new(-0.02, 0.06, -0.04),
        ),
    ]
}

#[test]
fn every_row_has_its_pose_among_its_solutions_and_home_first() {
    let d = tmpdir("fk-all");
    ok(&["example-robot", "--out", "r.toml"], &d);
    let truth = poses();
    std::fs::write(d.join("p.csv"), poses_to_csv(&truth)).unwrap();
    ok(
        &[
            "ik", "--robot", "r.toml", "--poses", "p.csv", "--out", "legs.csv",
        ],
        &d,
    );
    ok(
        &[
            "fk", "--robot", "r.toml", "--data", "legs.csv", "--all", "--report", "rep.json",
            "--out", "all.csv",
        ],
        &d,
    );
    let text = std::fs::read_to_string(d.join("all.csv")).unwrap();
    let header = text.lines().find(|l| !l.starts_with('#')).unwrap();
    assert_eq!(
        header,
        "row,solution,x,y,z,rz,ry,rx,det_sign,newton,within_limits"
    );
    let rows: Vec<Vec<&str>> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("rep.json")).unwrap()).unwrap();
    for (k, pose) in truth.iter().enumerate() {
        let mine: Vec<&Vec<&str>> = rows
            .iter()
            .filter(|r| r[0] == (k + 1).to_string())
            .collect();
        let r = &report["rows"][k];
        assert_eq!(r["real"].as_u64().unwrap() as usize, mine.len());
        assert_eq!(r["certified"], true);
        // The symmetric example robot: 28 finite roots, 12 at infinity.
        let finite = r["real"].as_u64().unwrap() + r["complex"].as_u64().unwrap();
        assert_eq!(finite + r["at_infinity"].as_u64().unwrap(), 40);
        // The drawn pose is the solution Newton reaches from home, first.
        let newton: Vec<_> = mine.iter().filter(|r| r[9] == "true").collect();
        assert_eq!(newton.len(), 1);
        assert_eq!(newton[0][1], "1");
        let cells: Vec<f64> = newton[0][2..8].iter().map(|c| c.parse().unwrap()).collect();
        let got = Pose::from_euler(
            Vector3::new(cells[0], cells[1], cells[2]),
            Vector3::new(cells[3], cells[4], cells[5]).map(f64::to_radians),
        );
        let (dp, dr) = got.distance(pose);
        assert!(dp < 1e-6 && dr < 1e-9, "row {k}: {dp} mm {dr} rad");
        assert_eq!(newton[0][8], "1");
        assert_eq!(newton[0][10], "true");
        // Mirror images through the base plane: as many -1 as +1.
        let minus = mine.iter().filter(|r| r[8] == "-1").count();
        assert_eq!(2 * minus, mine.len());
    }
    // The pose file reads back as poses (row and mode columns ignored).
    let back = parse_poses(text.as_bytes(), "all.csv", &ReadOptions::default());
    assert!(back.is_ok());
}

#[test]
fn all_is_refused_with_track_and_encoders() {
    let d = tmpdir("fk-all-refused");
    ok(&["example-robot", "--out", "r.toml"], &d);
    std::fs::write(d.join("p.csv"), poses_to_csv(&poses())).unwrap();
    ok(
        &[
            "ik", "--robot", "r.toml", "--poses", "p.csv", "--out", "legs.csv",
        ],
        &d,
    );
    for flag in ["--track", "--encoders"] {
        let o = hexcal(
            &[
                "fk", "--robot", "r.toml", "--data", "legs.csv", "--all", flag,
            ],
            &d,
        );
        assert!(!o.status.success());
        assert!(stderr(&o).contains("cannot be used with"), "{}", stderr(&o));
    }
    let o = hexcal(
        &[
            "fk", "--robot", "r.toml", "--data", "legs.csv", "--report", "x.json",
        ],
        &d,
    );
    assert!(!o.status.success() && stderr(&o).contains("--all"));
}
