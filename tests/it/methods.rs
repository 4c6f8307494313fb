//! Method files on the command line: `method show`, `--method FILE` in
//! simulate / observe / calibrate / plan, observability without data, and
//! one-line errors for malformed method files and mismatched data.

use crate::common;
use common::run::{hexcal, tmpdir};

use std::path::{Path, PathBuf};
use std::process::Output;

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn fails(o: &Output, parts: &[&str]) {
    assert!(!o.status.success(), "expected failure");
    let e = String::from_utf8_lossy(&o.stderr);
    for p in parts {
        assert!(e.contains(p), "stderr lacks '{p}':\n{e}");
    }
    assert_eq!(
        e.lines()
            .filter(|l| l.starts_with("hexcal: error:"))
            .count(),
        1,
        "{e}"
    );
    assert!(!e.contains("panicked"), "{e}");
}

const TRACKER: &str = "format = \"hexcal-method/1\"\nname = \"laser tracker\"\n[device]\nkind = \"points\"\n[joints]\nq1 = \"free\"\nq2 = \"free\"\nq3 = \"measured\"\n";

/// The example robot with `n` target points.
fn tracker_robot(dir: &Path, n: usize) {
    ok(&hexcal(&["example-robot", "--out", "nom0.toml"], dir));
    let pts = [
        "[150.0, 20.0, 40.0]",
        "[-90.0, 120.0, 35.0]",
        "[-60.0, -140.0, 50.0]",
    ];
    let text = std::fs::read_to_string(dir.join("nom0.toml"))
        .unwrap()
        .replace(
            "rb0 = [0.0, 0.0, 0.0]\n",
            &format!(
                "rb0 = [0.0, 0.0, 0.0]\npoints = [{}]\n",
                pts[..n].join(", ")
            ),
        );
    std::fs::write(dir.join("nom.toml"), text).unwrap();
}

#[test]
fn built_in_methods_as_files_give_the_built_in_results() {
    let d = tmpdir("show");
    ok(&hexcal(&["example-robot", "--out", "nom.toml"], &d));
    for args in [
        vec![
            "perturb", "--robot", "nom.toml", "--seed", "5", "--keep", "d*", "beta*", "--out",
            "act.toml",
        ],
        vec![
            "poses", "--robot", "act.toml", "--count", "16", "--seed", "6", "--out", "p.csv",
        ],
        vec![
            "simulate", "--robot", "act.toml", "--poses", "p.csv", "--seed", "7", "--out", "d.csv",
        ],
    ] {
        ok(&hexcal(&args, &d));
    }
    for m in ["m1", "m2", "m3"] {
        let shown = ok(&hexcal(&["method", "show", m], &d));
        assert!(shown.starts_with("format = \"hexcal-method/1\""), "{shown}");
        std::fs::write(d.join(format!("{m}.toml")), &shown).unwrap();
        let file = format!("{m}.toml");
        let by_name = ok(&hexcal(
            &[
                "calibrate",
                "--robot",
                "nom.toml",
                "--data",
                "d.csv",
                "--method",
                m,
                "--out",
                "a.toml",
            ],
            &d,
        ));
        let by_file = ok(&hexcal(
            &[
                "calibrate",
                "--robot",
                "nom.toml",
                "--data",
                "d.csv",
                "--method",
                &file,
                "--out",
                "b.toml",
            ],
            &d,
        ));
        // Same table, same closed form: the same robot, to the last digit.
        let body = |f: &str| {
            std::fs::read_to_string(d.join(f))
                .unwrap()
                .lines()
                .skip(2)
                .collect::<Vec<_>>()
                .join("\n")
        };
        assert_eq!(body("a.toml"), body("b.toml"), "{m}");
        let rank = |s: &str| {
            s.lines()
                .find(|l| l.starts_with("rank:"))
                .unwrap()
                .to_string()
        };
        assert_eq!(rank(&by_name), rank(&by_file));
    }
}

#[test]
fn laser_tracker_from_start_to_finish() {
    let d = tmpdir("tracker");
    tracker_robot(&d, 3);
    std::fs::write(d.join("tracker.toml"), TRACKER).unwrap();
    let obs = ok(&hexcal(
        &["observe", "--robot", "nom.toml", "--method", "tracker.toml"],
        &d,
    ));
    assert!(obs.contains("rank: 45 of 45"), "{obs}");
    let minimal: usize = obs
        .lines()
        .find_map(|l| l.strip_prefix("smallest number of configurations reaching rank 45: "))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .expect("a minimal count");
    // 15 readings per configuration, 6 pose coordinates: 9 per configuration
    // for 45 unknowns needs at least 5.
    assert!((5..=10).contains(&minimal), "{minimal}");
    for args in [
        vec![
            "perturb", "--robot", "nom.toml", "--seed", "3", "--keep", "d*", "beta*", "--out",
            "act.toml",
        ],
        vec![
            "poses", "--robot", "act.toml", "--count", "30", "--seed", "4", "--out", "p.csv",
        ],
        vec![
            "simulate",
            "--robot",
            "act.toml",
            "--poses",
            "p.csv",
            "--method",
            "tracker.toml",
            "--out",
            "d.csv",
        ],
    ] {
        ok(&hexcal(&args, &d));
    }
    let header = std::fs::read_to_string(d.join("d.csv")).unwrap();
    let header = header.lines().find(|l| !l.starts_with('#')).unwrap();
    assert_eq!(
        header,
        "L1,L2,L3,L4,L5,L6,p1.x,p1.y,p1.z,p2.x,p2.y,p2.z,p3.x,p3.y,p3.z"
    );
    let out = ok(&hexcal(
        &[
            "calibrate",
            "--robot",
            "nom.toml",
            "--data",
            "d.csv",
            "--method",
            "tracker.toml",
            "--out",
            "c.toml",
            "--report",
            "r.json",
        ],
        &d,
    ));
    assert!(out.contains("rank: 45 of 45"), "{out}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r.json")).unwrap()).unwrap();
    assert_eq!(r["route"], "general");
    assert!(r["converged"].as_bool().unwrap());
    let s2 = r["s2"].as_f64().unwrap();
    assert!((0.5..2.0).contains(&s2), "s2 = {s2}");
    assert!(std::fs::read_to_string(d.join("c.toml"))
        .unwrap()
        .contains("points = [["));
}

#[test]
fn locked_joints_are_simulated_on_their_locks_and_calibrated() {
    let d = tmpdir("locked");
    ok(&hexcal(&["example-robot", "--out", "nom.toml"], &d));
    let locked = "format = \"hexcal-method/1\"\n[device]\nkind = \"none\"\n[joints]\nq1 = \"free\"\nq2 = \"free\"\nq3 = \"measured\"\n\"leg1.q1\" = \"constrained\"\n";
    std::fs::write(d.join("locked.toml"), locked).unwrap();
    let o = hexcal(
        &[
            "observe",
            "--robot",
            "nom.toml",
            "--method",
            "locked.toml",
            "--count",
            "120",
        ],
        &d,
    );
    // Exit 4: some unknowns of the set are not identifiable.
    assert_eq!(
        o.status.code(),
        Some(4),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let obs = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        obs.contains("ra1.ax") && obs.contains("absorbed by the unknown lock values"),
        "{obs}"
    );
    for args in [
        vec![
            "perturb",
            "--robot",
            "nom.toml",
            "--seed",
            "3",
            "--keep",
            "d[2-6]",
            "beta[2-6]",
            "theta*",
            "--out",
            "act.toml",
        ],
        vec![
            "poses", "--robot", "act.toml", "--count", "120", "--seed", "4", "--out", "p.csv",
        ],
        vec![
            "simulate",
            "--robot",
            "act.toml",
            "--poses",
            "p.csv",
            "--method",
            "locked.toml",
            "--per-experiment",
            "10",
            "--noise",
            "none",
            "--out",
            "d.csv",
        ],
    ] {
        ok(&hexcal(&args, &d));
    }
    let text = std::fs::read_to_string(d.join("d.csv")).unwrap();
    let header = text.lines().find(|l| !l.starts_with('#')).unwrap();
    assert_eq!(header, "L1,L2,L3,L4,L5,L6,experiment");
    let last: Vec<&str> = text.lines().last().unwrap().split(',').collect();
    assert_eq!(last[6], "12", "120 poses in experiments of 10");
    let out = ok(&hexcal(
        &[
            "calibrate",
            "--robot",
            "nom.toml",
            "--data",
            "d.csv",
            "--method",
            "locked.toml",
            "--out",
            "c.toml",
        ],
        &d,
    ));
    assert!(
        out.contains("ra1.ax") && out.contains("absorbed by the unknown lock values"),
        "{out}"
    );
}

#[test]
fn a_method_that_identifies_nothing_is_refused_and_writes_nothing() {
    let d = tmpdir("nothing");
    ok(&hexcal(&["example-robot", "--out", "nom.toml"], &d));
    let legs = "format = \"hexcal-method/1\"\n[device]\nkind = \"none\"\n[joints]\nq1 = \"free\"\nq2 = \"free\"\nq3 = \"measured\"\n";
    std::fs::write(d.join("legs.toml"), legs).unwrap();
    fails(
        &hexcal(
            &["observe", "--robot", "nom.toml", "--method", "legs.toml"],
            &d,
        ),
        &["identifies nothing", "6 readings per configuration"],
    );
    ok(&hexcal(
        &[
            "poses", "--robot", "nom.toml", "--count", "20", "--out", "p.csv",
        ],
        &d,
    ));
    ok(&hexcal(
        &[
            "simulate", "--robot", "nom.toml", "--poses", "p.csv", "--out", "d.csv",
        ],
        &d,
    ));
    let o = hexcal(
        &[
            "calibrate",
            "--robot",
            "nom.toml",
            "--data",
            "d.csv",
            "--method",
            "legs.toml",
            "--out",
            "c.toml",
        ],
        &d,
    );
    fails(&o, &["identifies nothing"]);
    assert!(!d.join("c.toml").exists(), "nothing written");
}

/// A tracker robot with two points, 10 poses and their data.
fn tracker_campaign(name: &str) -> PathBuf {
    let d = tmpdir(name);
    tracker_robot(&d, 2);
    ok(&hexcal(
        &[
            "poses", "--robot", "nom.toml", "--count", "10", "--out", "p.csv",
        ],
        &d,
    ));
    ok(&hexcal(
        &[
            "simulate", "--robot", "nom.toml", "--poses", "p.csv", "--out", "d.csv",
        ],
        &d,
    ));
    d
}

#[test]
fn malformed_method_files_name_file_and_line() {
    let d = tracker_campaign("malformed");
    let case = |name: &str, text: &str, parts: &[&str]| {
        std::fs::write(d.join(name), text).unwrap();
        let o = hexcal(
            &[
                "calibrate",
                "--robot",
                "nom.toml",
                "--data",
                "d.csv",
                "--method",
                name,
                "--out",
                "c.toml",
            ],
            &d,
        );
        fails(&o, parts);
        assert!(!d.join("c.toml").exists());
    };
    case(
        "key.toml",
        &TRACKER.replace("q3 = ", "q7 = \"free\"\nq3 = "),
        &["key.toml:8:", "unknown key 'q7'"],
    );
    case(
        "status.toml",
        &TRACKER.replace("q2 = \"free\"", "q2 = \"locked\""),
        &["status.toml:7:", "unknown status \"locked\""],
    );
    case(
        "sphere.toml",
        &TRACKER.replace(
            "q3 = \"measured\"\n",
            "q3 = \"measured\"\nq5 = \"measured\"\n",
        ),
        &["sphere.toml:9:", "q4..q6 can only be \"free\""],
    );
    case(
        "kind.toml",
        &TRACKER.replace("\"points\"", "\"camera\""),
        &["kind.toml:4:", "unknown kind \"camera\""],
    );
    case(
        "fmt.toml",
        &TRACKER.replace("hexcal-method/1", "hexcal-method/2"),
        &["fmt.toml:1:", "expected \"hexcal-method/1\""],
    );
    case(
        "top.toml",
        &TRACKER.replace("[device]", "extra = 1\n[device]"),
        &["top.toml:3:", "unknown field `extra`"],
    );
}

#[test]
fn method_and_data_mismatches_are_named() {
    let d = tracker_campaign("mismatch");
    // A points method for a robot without target points.
    ok(&hexcal(&["example-robot", "--out", "bare.toml"], &d));
    std::fs::write(d.join("tracker.toml"), TRACKER).unwrap();
    let o = hexcal(
        &[
            "calibrate",
            "--robot",
            "bare.toml",
            "--data",
            "d.csv",
            "--method",
            "tracker.toml",
            "--out",
            "c.toml",
        ],
        &d,
    );
    fails(
        &o,
        &[
            "measures target points, but the robot file defines none",
            "[target] points",
        ],
    );
    // A p3.x column for a robot with two points.
    let data = std::fs::read_to_string(d.join("d.csv")).unwrap();
    let mut lines: Vec<String> = data
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(String::from)
        .collect();
    lines[0].push_str(",p1.x,p1.y,p1.z,p2.x,p2.y,p2.z,p3.x,p3.y,p3.z");
    for l in lines.iter_mut().skip(1) {
        l.push_str(",1,2,3,4,5,6,7,8,9");
    }
    std::fs::write(d.join("three.csv"), lines.join("\n") + "\n").unwrap();
    let o = hexcal(
        &[
            "calibrate",
            "--robot",
            "nom.toml",
            "--data",
            "three.csv",
            "--method",
            "tracker.toml",
            "--out",
            "c.toml",
        ],
        &d,
    );
    fails(
        &o,
        &[
            "three.csv:1:",
            "target-point columns for 3 points",
            "defines 2",
        ],
    );
    let field = lines[0].split(',').position(|c| c == "p3.x").unwrap() + 1;
    fails(&o, &[&format!("three.csv:1:{field}:")]);
}
