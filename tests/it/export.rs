//! `hexcal export`: the LinuxCNC genhexkins parameters of a robot without
//! U-joint defects reproduce the full model's leg lengths to 1e-9 mm; with
//! defects the difference is measured, written in the header, and above
//! the tolerance the export is refused unless forced.

use crate::common;
use common::run::{hexcal, tmpdir};

use hexcal::io::robot_file::read_robot;
use hexcal::kinematics::Kinematics;
use nalgebra::Vector3;
use std::process::Output;

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The strut ends of `setp genhexkins.{base,platform}.N.{x,y,z}` lines.
fn hal_points(text: &str) -> ([Vector3<f64>; 6], [Vector3<f64>; 6]) {
    let mut base = [Vector3::zeros(); 6];
    let mut platform = [Vector3::zeros(); 6];
    let mut count = 0;
    for line in text.lines().filter(|l| l.starts_with("setp ")) {
        let mut parts = line.split_whitespace().skip(1);
        let name = parts.next().unwrap();
        let value: f64 = parts.next().unwrap().parse().unwrap();
        let f: Vec<&str> = name.split('.').collect();
        assert_eq!(f[0], "genhexkins");
        let n: usize = f[2].parse().unwrap();
        let k = ["x", "y", "z"].iter().position(|a| *a == f[3]).unwrap();
        match f[1] {
            "base" => base[n][k] = value,
            "platform" => platform[n][k] = value,
            t => panic!("{t}"),
        }
        count += 1;
    }
    assert_eq!(count, 36);
    (base, platform)
}

#[test]
fn genhexkins_reproduces_a_robot_without_ujoint_defects() {
    let d = tmpdir("exact");
    ok(&hexcal(&["example-robot", "--out", "nom.toml"], &d));
    ok(&hexcal(
        &[
            "perturb", "--robot", "nom.toml", "--seed", "3", "--keep", "d*", "beta*", "--out",
            "r.toml",
        ],
        &d,
    ));
    ok(&hexcal(
        &[
            "export", "--robot", "r.toml", "--format", "linuxcnc", "--out", "r.hal",
        ],
        &d,
    ));
    ok(&hexcal(
        &[
            "export", "--robot", "r.toml", "--format", "json", "--out", "r.json",
        ],
        &d,
    ));
    let hal = std::fs::read_to_string(d.join("r.hal")).unwrap();
    assert!(hal.starts_with("# hexcal export of"), "{hal}");
    let (base, platform) = hal_points(&hal);
    // Independently of the export's own figure: 1,000 poses of the box.
    let robot = read_robot(&d.join("r.toml")).unwrap();
    let kin = Kinematics::new(&robot);
    let poses =
        hexcal::sim::random_poses(&kin, &robot.workspace, 1000, &mut hexcal::sim::rng(9)).unwrap();
    let mut worst = 0.0f64;
    for pose in &poses {
        let j = kin.inverse(pose).unwrap();
        for i in 0..6 {
            let simple = (pose.p + pose.r * platform[i] - base[i]).norm();
            worst = worst.max((simple - j.q[i][2]).abs());
        }
    }
    assert!(worst < 1e-9, "{worst}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r.json")).unwrap()).unwrap();
    assert_eq!(j["format"], "hexcal-export/1");
    assert!(j["difference"]["max_mm"].as_f64().unwrap() < 1e-9);
    assert_eq!(j["gain"].as_array().unwrap().len(), 6);
    assert_eq!(
        j["offset_mm"][0].as_f64().unwrap(),
        robot.geometry.legs[0].l
    );
}

#[test]
fn ujoint_defects_are_measured_and_refused_above_the_tolerance() {
    let d = tmpdir("defects");
    ok(&hexcal(&["example-robot", "--out", "nom.toml"], &d));
    // Three times the paper's amplitudes: d_i up to 0.03 mm, beta_i 0.03 deg.
    ok(&hexcal(
        &[
            "perturb", "--robot", "nom.toml", "--seed", "3", "--scale", "3", "--out", "r.toml",
        ],
        &d,
    ));
    let o = hexcal(
        &[
            "export", "--robot", "r.toml", "--format", "linuxcnc", "--out", "r.hal",
        ],
        &d,
    );
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no U-joint defects") && err.contains("--force"),
        "{err}"
    );
    assert!(!d.join("r.hal").exists());
    let figure: f64 = err
        .split("differs from hexcal's by ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .unwrap()
        .parse()
        .unwrap();
    assert!(figure > 0.01 && figure < 0.2, "{figure}");
    // Forced, the figure is in the header; a larger tolerance accepts it.
    let warned = ok(&hexcal(
        &[
            "export", "--robot", "r.toml", "--format", "linuxcnc", "--out", "r.hal", "--force",
        ],
        &d,
    ));
    assert!(warned.contains("written because of --force"), "{warned}");
    let hal = std::fs::read_to_string(d.join("r.hal")).unwrap();
    assert!(
        hal.lines()
            .nth(1)
            .unwrap()
            .contains(&format!("{figure:.6} mm")),
        "{hal}"
    );
    ok(&hexcal(
        &[
            "export",
            "--robot",
            "r.toml",
            "--format",
            "json",
            "--out",
            "r.json",
            "--tolerance",
            "0.2",
        ],
        &d,
    ));
}
