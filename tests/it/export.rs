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
        if f.len() == 2 {
            // tool-offset, spindle-offset, screw-lead: the export's
            // conditions, all 0.
            assert!(
                ["tool-offset", "spindle-offset", "screw-lead"].contains(&f[1]) && value == 0.0,
                "{line}"
            );
            continue;
        }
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
            "export",
            "--robot",
            "r.toml",
            "--format",
            "linuxcnc",
            "--machine-units",
            "mm",
            "--out",
            "r.hal",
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
    // Three times the paper's amplitudes: d_i up to 0.03 mm, beta_i 0.03
    // deg; with the d_i folded into the offsets the strut model misses by
    // 3.3e-4 mm, refused at a tolerance of 1e-4 mm.
    ok(&hexcal(
        &[
            "perturb", "--robot", "nom.toml", "--seed", "3", "--scale", "3", "--out", "r.toml",
        ],
        &d,
    ));
    let o = hexcal(
        &[
            "export",
            "--robot",
            "r.toml",
            "--format",
            "linuxcnc",
            "--machine-units",
            "mm",
            "--out",
            "r.hal",
            "--tolerance",
            "1e-4",
        ],
        &d,
    );
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no U-joint offsets") && err.contains("--force") && !err.contains("beta"),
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
    assert!(figure > 1e-4 && figure < 1e-3, "{figure}");
    // Forced, the figure is in the header; a larger tolerance accepts it.
    let warned = ok(&hexcal(
        &[
            "export",
            "--robot",
            "r.toml",
            "--format",
            "linuxcnc",
            "--machine-units",
            "mm",
            "--out",
            "r.hal",
            "--force",
            "--tolerance",
            "1e-4",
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
            "0.001",
        ],
        &d,
    ));
}

/// `Rz(c) Ry(b) Rx(a)` written out from its factors (angles in degrees):
/// the rotation genhexkins' `pmRpyMatConvert` builds from A, B, C.
fn rpy(a: f64, b: f64, c: f64) -> nalgebra::Matrix3<f64> {
    let (a, b, c) = (a.to_radians(), b.to_radians(), c.to_radians());
    let rx = nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, a.cos(), -a.sin(), 0.0, a.sin(), a.cos());
    let ry = nalgebra::Matrix3::new(b.cos(), 0.0, b.sin(), 0.0, 1.0, 0.0, -b.sin(), 0.0, b.cos());
    let rz = nalgebra::Matrix3::new(c.cos(), -c.sin(), 0.0, c.sin(), c.cos(), 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}

/// genhexkins' `kinematicsInverse` reimplemented from its documented
/// convention: the pose `X Y Z A B C` in machine units and degrees, strut
/// `i` from base point `b_i` to platform point `a_i`.
fn genhexkins_inverse(
    base: &[Vector3<f64>; 6],
    platform: &[Vector3<f64>; 6],
    xyzabc: [f64; 6],
) -> [f64; 6] {
    let r = rpy(xyzabc[3], xyzabc[4], xyzabc[5]);
    let p = Vector3::new(xyzabc[0], xyzabc[1], xyzabc[2]);
    std::array::from_fn(|i| (p + r * platform[i] - base[i]).norm())
}

/// The value of `KEY = value` in section `[section]` of an INI text.
fn ini_value(text: &str, section: &str, key: &str) -> f64 {
    let mut inside = false;
    for line in text.lines() {
        if line.starts_with('[') {
            inside = line == format!("[{section}]");
        } else if inside {
            if let Some((k, v)) = line.split_once('=') {
                if k.trim() == key {
                    return v.trim().parse().unwrap();
                }
            }
        }
    }
    panic!("no {key} in [{section}]");
}

#[test]
fn an_inch_export_round_trips_through_an_independent_genhexkins_inverse() {
    // The header's mapping X=x Y=y Z=z A=rx B=ry C=rz, with lengths in
    // inches: strut lengths agree to 1e-9 mm on 200 poses; the file's
    // column order taken as A, B, C (A=rz, C=rx) misses by over 1 mm.
    let d = tmpdir("inch");
    ok(&hexcal(&["example-robot", "--out", "nom.toml"], &d));
    ok(&hexcal(
        &[
            "perturb", "--robot", "nom.toml", "--seed", "5", "--keep", "d*", "beta*", "--out",
            "r.toml",
        ],
        &d,
    ));
    let o = hexcal(
        &[
            "export", "--robot", "r.toml", "--format", "linuxcnc", "--out", "r.hal",
        ],
        &d,
    );
    assert_eq!(o.status.code(), Some(2), "--machine-units is required");
    ok(&hexcal(
        &[
            "export",
            "--robot",
            "r.toml",
            "--format",
            "linuxcnc",
            "--machine-units",
            "inch",
            "--out",
            "r.hal",
        ],
        &d,
    ));
    let hal = std::fs::read_to_string(d.join("r.hal")).unwrap();
    assert!(
        hal.contains("# pose mapping: X=x Y=y Z=z A=rx B=ry C=rz"),
        "{hal}"
    );
    let (base, platform) = hal_points(&hal);
    let robot = read_robot(&d.join("r.toml")).unwrap();
    let kin = Kinematics::new(&robot);
    let poses =
        hexcal::sim::random_poses(&kin, &robot.workspace, 200, &mut hexcal::sim::rng(4)).unwrap();
    let (mut right, mut swapped) = (0.0f64, 0.0f64);
    for pose in &poses {
        let [x, y, z, rz, ry, rx] = pose.to_file_row();
        let j = kin.inverse(pose).unwrap();
        let inch = [x / 25.4, y / 25.4, z / 25.4];
        let good = genhexkins_inverse(&base, &platform, [inch[0], inch[1], inch[2], rx, ry, rz]);
        let bad = genhexkins_inverse(&base, &platform, [inch[0], inch[1], inch[2], rz, ry, rx]);
        for i in 0..6 {
            right = right.max((good[i] * 25.4 - j.q[i][2]).abs());
            swapped = swapped.max((bad[i] * 25.4 - j.q[i][2]).abs());
        }
    }
    assert!(right < 1e-9, "{right}");
    assert!(swapped > 1.0, "{swapped}");
    // The INI fragment beside it: HOME is the strut at the home pose,
    // SCALE 25.4 / gain, the limits the stroke, all in inches.
    let ini = std::fs::read_to_string(d.join("r.ini")).unwrap();
    let home = kin.inverse(&robot.workspace.home()).unwrap();
    for i in 0..6 {
        let s = format!("JOINT_{i}");
        let leg = &robot.geometry.legs[i];
        assert!((ini_value(&ini, &s, "HOME") * 25.4 - home.q[i][2]).abs() < 1e-9);
        assert!((ini_value(&ini, &s, "SCALE") - 25.4 / leg.gain).abs() < 1e-12);
        assert!((ini_value(&ini, &s, "HOME_OFFSET") * 25.4 - leg.l).abs() < 1e-9);
        assert!((ini_value(&ini, &s, "MAX_LIMIT") * 25.4 - robot.limits.stroke[1]).abs() < 1e-9);
    }
}

#[test]
fn ujoint_offsets_fold_into_the_strut_offsets() {
    // Perturbed example robot (seed 3): the strut model's leg-length error
    // over the workspace box is 9.7e-3 mm with the offsets l_i as they
    // are, 1.06e-4 mm with the constant part of each d_i's effect folded
    // in (5.8e-4 mm at five times the amplitudes, against 4.9e-2).
    // A beta-only robot exports with 0 mm error: beta does not change a
    // strut length.
    let d = tmpdir("fold");
    ok(&hexcal(&["example-robot", "--out", "nom.toml"], &d));
    ok(&hexcal(
        &[
            "perturb", "--robot", "nom.toml", "--seed", "3", "--out", "r.toml",
        ],
        &d,
    ));
    let robot = read_robot(&d.join("r.toml")).unwrap();
    let folded = hexcal::export::controller_model(&robot);
    let mut plain = folded.clone();
    plain.offset_mm = std::array::from_fn(|i| robot.geometry.legs[i].l);
    plain.folded_mm = [0.0; 6];
    let before = hexcal::export::difference(&robot, &plain).max_mm;
    let after = hexcal::export::difference(&robot, &folded).max_mm;
    assert!((before - 9.704e-3).abs() < 5e-6, "{before}");
    assert!(after < 1.2e-4, "{after}");
    ok(&hexcal(
        &[
            "perturb", "--robot", "nom.toml", "--seed", "3", "--keep", "d*", "--out", "b.toml",
        ],
        &d,
    ));
    let beta_only = read_robot(&d.join("b.toml")).unwrap();
    assert!(beta_only.geometry.legs.iter().any(|l| l.beta != 0.0));
    let m = hexcal::export::controller_model(&beta_only);
    assert!(hexcal::export::difference(&beta_only, &m).max_mm < 1e-9);
}
