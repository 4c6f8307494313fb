//! `hexcal new-robot`: the example robot's design numbers reproduce
//! `hexcal example-robot` to 1e-9; explicit angles equal pairs; leg frames
//! that do not point along the legs at home are named in a warning.

use crate::common;
use common::run::{hexcal, tmpdir};

use hexcal::io::robot_file::read_robot;
use std::process::Output;

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

const EXAMPLE: [&str; 33] = [
    "new-robot",
    "--name",
    "hexcal example 6-6 platform",
    "--base-radius",
    "400",
    "--platform-radius",
    "250",
    "--base-half-angle",
    "10",
    "--platform-half-angle",
    "50",
    "--home-height",
    "600",
    "--stroke",
    "505",
    "805",
    "--x",
    "-60",
    "60",
    "--y",
    "-60",
    "60",
    "--z",
    "-50",
    "50",
    "--a0",
    "50",
    "-30",
    "20",
    "--b0",
    "10",
    "20",
    "30",
];

fn max_difference(a: &hexcal::robot::Robot, b: &hexcal::robot::Robot) -> f64 {
    let (va, vb) = (a.geometry.to_vector(), b.geometry.to_vector());
    assert_eq!(va.len(), vb.len());
    va.iter()
        .zip(&vb)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn example_numbers_reproduce_the_example_robot() {
    let d = tmpdir("example");
    ok(&hexcal(&["example-robot", "--out", "ex.toml"], &d));
    let mut args = EXAMPLE.to_vec();
    args.extend([
        "--rz", "-10", "10", "--ry", "-10", "10", "--rx", "-10", "10", "--out", "new.toml",
    ]);
    ok(&hexcal(&args, &d));
    let (ex, new) = (
        read_robot(&d.join("ex.toml")).unwrap(),
        read_robot(&d.join("new.toml")).unwrap(),
    );
    assert!(
        max_difference(&ex, &new) < 1e-9,
        "{}",
        max_difference(&ex, &new)
    );
    assert_eq!(ex.limits, new.limits);
    assert_eq!(ex.workspace, new.workspace);
    // Six explicit angles per circle give the same robot as the pairs.
    let mut explicit: Vec<&str> = EXAMPLE.to_vec();
    let k = explicit
        .iter()
        .position(|a| *a == "--base-half-angle")
        .unwrap();
    explicit.drain(k..k + 4);
    explicit.extend(["--base-angles", "-10", "10", "110", "130", "230", "250"]);
    explicit.extend(["--platform-angles", "-50", "50", "70", "170", "190", "290"]);
    explicit.extend([
        "--rz",
        "-10",
        "10",
        "--ry",
        "-10",
        "10",
        "--rx",
        "-10",
        "10",
        "--out",
        "explicit.toml",
    ]);
    ok(&hexcal(&explicit, &d));
    let e = read_robot(&d.join("explicit.toml")).unwrap();
    assert!(
        max_difference(&ex, &e) < 1e-9,
        "{}",
        max_difference(&ex, &e)
    );
}

#[test]
fn leg_frames_off_the_legs_are_named_and_bad_designs_refused() {
    let d = tmpdir("frames");
    ok(&hexcal(&["example-robot", "--out", "ex.toml"], &d));
    let text = std::fs::read_to_string(d.join("ex.toml")).unwrap();
    // Leg 3's frame turned by 30 deg about its x axis: q at home ~ 30 deg.
    let mut n = 0;
    let bent: Vec<String> = text
        .lines()
        .map(|l| {
            if l.starts_with("ra = ") {
                n += 1;
                if n == 3 {
                    let v: Vec<f64> = l[6..l.len() - 1]
                        .split(", ")
                        .map(|x| x.parse().unwrap())
                        .collect();
                    return format!("ra = [{}, {}, {}]", v[0], v[1], v[2] + 30.0);
                }
            }
            l.to_string()
        })
        .collect();
    std::fs::write(d.join("bent.toml"), bent.join("\n") + "\n").unwrap();
    let o = hexcal(
        &[
            "poses",
            "--robot",
            "bent.toml",
            "--count",
            "2",
            "--out",
            "p.csv",
        ],
        &d,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("warning: bent.toml: leg 3: at home its U-joint angles"),
        "{err}"
    );
    assert_eq!(err.matches("U-joint angles").count(), 1, "{err}");
    let o = hexcal(
        &[
            "poses", "--robot", "ex.toml", "--count", "2", "--out", "p.csv",
        ],
        &d,
    );
    assert!(!String::from_utf8_lossy(&o.stderr).contains("warning"));
    // A stroke that does not contain the home length.
    let mut args = EXAMPLE.to_vec();
    let k = args.iter().position(|a| *a == "--stroke").unwrap();
    args[k + 1] = "700";
    args[k + 2] = "900";
    args.extend(["--out", "short.toml"]);
    let o = hexcal(&args, &d);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("the home pose is not reachable") && err.contains("stroke"),
        "{err}"
    );
    assert!(!d.join("short.toml").exists());
}
