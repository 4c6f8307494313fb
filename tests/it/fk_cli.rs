//! `hexcal fk` as a controller uses it: from home, from a start pose per
//! row, or tracking the previous row's solution; rows ending in another
//! assembly mode than their start are flagged in a column and a warning.

use crate::common;
use common::run::{hexcal, tmpdir};

use hexcal::io::table::{parse_poses, poses_to_csv, ReadOptions};
use hexcal::kinematics::{fk, Kinematics};
use hexcal::robot::{example_robot, Pose};
use nalgebra::Vector3;
use std::process::Output;

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn poses_of(text: &str) -> Vec<Pose> {
    parse_poses(text.as_bytes(), "out", &ReadOptions::default())
        .unwrap()
        .poses
}

/// A smooth trajectory: 200 poses along a circle with a slow tilt.
fn trajectory() -> Vec<Pose> {
    (0..200)
        .map(|k| {
            let t = k as f64 / 200.0 * std::f64::consts::TAU;
            Pose::from_euler(
                Vector3::new(
                    40.0 * t.cos(),
                    40.0 * t.sin(),
                    600.0 + 20.0 * (2.0 * t).sin(),
                ),
                Vector3::new(0.05 * t.sin(), 0.04 * t.cos(), 0.03),
            )
        })
        .collect()
}

#[test]
fn home_start_per_row_and_tracking_give_the_poses() {
    let d = tmpdir("modes");
    ok(&hexcal(&["example-robot", "--out", "nom.toml"], &d));
    let truth = trajectory();
    std::fs::write(d.join("traj.csv"), poses_to_csv(&truth)).unwrap();
    ok(&hexcal(
        &[
            "simulate", "--robot", "nom.toml", "--poses", "traj.csv", "--noise", "none",
            "--method", "m2", "--out", "legs.csv",
        ],
        &d,
    ));
    // Starts 2 mm and 0.5 deg off every true pose.
    let near: Vec<Pose> = truth
        .iter()
        .map(|p| Pose {
            r: hexcal::rotation::exp_so3(&Vector3::new(0.0, 0.0087, 0.0)) * p.r,
            p: p.p + Vector3::new(2.0, 0.0, 0.0),
        })
        .collect();
    std::fs::write(d.join("near.csv"), poses_to_csv(&near)).unwrap();
    std::fs::write(d.join("one.csv"), poses_to_csv(&near[..1])).unwrap();
    for args in [
        vec!["fk", "--robot", "nom.toml", "--data", "legs.csv"],
        vec![
            "fk", "--robot", "nom.toml", "--data", "legs.csv", "--start", "near.csv",
        ],
        vec!["fk", "--robot", "nom.toml", "--data", "legs.csv", "--track"],
        vec![
            "fk", "--robot", "nom.toml", "--data", "legs.csv", "--track", "--start", "one.csv",
        ],
    ] {
        let out = ok(&hexcal(&args, &d));
        let header = out.lines().find(|l| !l.starts_with('#')).unwrap();
        assert_eq!(header, "x,y,z,rz,ry,rx,assembly_mode_changed", "{args:?}");
        let got = poses_of(&out);
        assert_eq!(got.len(), 200);
        for (a, b) in got.iter().zip(&truth) {
            let (dp, dr) = a.distance(b);
            assert!(dp < 2e-9 && dr < 1e-10, "{args:?}: {dp} {dr}");
        }
        assert!(out.lines().skip(4).all(|l| l.ends_with(",0")), "{args:?}");
    }
    let o = hexcal(
        &[
            "fk", "--robot", "nom.toml", "--data", "legs.csv", "--start", "one.csv",
        ],
        &d,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr)
        .contains("1 start poses; 200 expected (one per row of --data)"));
}

#[test]
fn a_row_ending_in_another_assembly_mode_is_flagged() {
    // Find, with the library, a far start from which Newton converges in
    // another assembly mode; the command flags that row.
    let robot = example_robot();
    let kin = Kinematics::new(&robot);
    let pose = robot.workspace.home();
    let legs = kin.readings(&kin.inverse(&pose).unwrap()).legs;
    let mut rng = hexcal::sim::rng(5);
    let start = (0..2000)
        .map(|_| Pose {
            r: hexcal::rotation::exp_so3(&Vector3::from_fn(|_, _| {
                rand::Rng::random_range(&mut rng, -1.5..1.5)
            })) * pose.r,
            p: pose.p + Vector3::new(0.0, 0.0, rand::Rng::random_range(&mut rng, -300.0..300.0)),
        })
        .find(|s| fk::newton(&kin, &legs, s, &Default::default()).is_ok_and(|x| x.mode_changed))
        .expect("a start that changes mode");
    let d = tmpdir("flag");
    ok(&hexcal(&["example-robot", "--out", "nom.toml"], &d));
    std::fs::write(d.join("p.csv"), poses_to_csv(&[pose, pose])).unwrap();
    ok(&hexcal(
        &[
            "simulate", "--robot", "nom.toml", "--poses", "p.csv", "--noise", "none", "--method",
            "m2", "--out", "legs.csv",
        ],
        &d,
    ));
    std::fs::write(d.join("s.csv"), poses_to_csv(&[pose, start])).unwrap();
    let o = hexcal(
        &[
            "fk", "--robot", "nom.toml", "--data", "legs.csv", "--start", "s.csv",
        ],
        &d,
    );
    let out = ok(&o);
    let rows: Vec<&str> = out
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .collect();
    assert!(rows[0].ends_with(",0") && rows[1].ends_with(",1"), "{out}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("1 row ended in another assembly mode than its start")
            && err.contains("line 7"),
        "{err}"
    );
}
