//! The command line on good and bad input: one-line errors naming the file,
//! line and column or key, a non-zero exit status, and nothing written.

use crate::common;
use common::run::{hexcal, stderr, tmpdir};

use std::path::{Path, PathBuf};
use std::process::Output;

fn fails_with(o: &Output, parts: &[&str]) {
    assert!(
        !o.status.success(),
        "expected failure, got success: {}",
        stderr(o)
    );
    let e = stderr(o);
    for p in parts {
        assert!(e.contains(p), "stderr lacks '{p}':\n{e}");
    }
    assert!(!e.contains("panicked"), "panic: {e}");
}

/// The numeric rows of a CSV written by hexcal (comments and header skipped).
fn read_csv(dir: &Path, file: &str) -> Vec<Vec<f64>> {
    std::fs::read_to_string(dir.join(file))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect()
}

fn example(dir: &Path) {
    let o = hexcal(&["example-robot", "--out", "nom.toml"], dir);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn simulation_pipeline_round_trips_through_files() {
    let d = tmpdir("pipeline");
    example(&d);
    for args in [
        vec![
            "perturb", "--robot", "nom.toml", "--seed", "3", "--out", "act.toml",
        ],
        vec![
            "poses", "--robot", "act.toml", "--count", "12", "--seed", "2", "--out", "p.csv",
        ],
        vec![
            "simulate", "--robot", "act.toml", "--poses", "p.csv", "--noise", "none", "--out",
            "d.csv",
        ],
        vec![
            "fk", "--robot", "act.toml", "--data", "d.csv", "--out", "fk.csv",
        ],
        vec![
            "fk",
            "--robot",
            "act.toml",
            "--data",
            "d.csv",
            "--encoders",
            "--out",
            "fk-enc.csv",
        ],
        vec![
            "ik", "--robot", "act.toml", "--poses", "p.csv", "--out", "ik.csv",
        ],
    ] {
        let o = hexcal(&args, &d);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    }
    let read = |f: &str| read_csv(&d, f);
    let (p, fk, fke) = (read("p.csv"), read("fk.csv"), read("fk-enc.csv"));
    assert_eq!(p.len(), 12);
    for ((a, b), c) in p.iter().zip(&fk).zip(&fke) {
        for k in 0..6 {
            assert!(
                (a[k] - b[k]).abs() < 1e-8 && (a[k] - c[k]).abs() < 1e-8,
                "{a:?} {b:?} {c:?}"
            );
        }
    }
    // ik's leg columns equal the simulated readings.
    let (ik, data) = (read("ik.csv"), read("d.csv"));
    for (a, b) in ik.iter().zip(&data) {
        for k in 0..18 {
            assert!((a[k] - b[k]).abs() < 1e-9);
        }
    }
}

#[test]
fn malformed_robot_files_name_file_line_and_key() {
    let d = tmpdir("robot");
    example(&d);
    let good = std::fs::read_to_string(d.join("nom.toml")).unwrap();
    std::fs::write(d.join("p.csv"), "x,y,z,rz,ry,rx\n0,0,600,0,0,0\n").unwrap();
    let case = |name: &str, text: &str, parts: &[&str]| {
        std::fs::write(d.join(name), text).unwrap();
        let o = hexcal(
            &[
                "ik", "--robot", name, "--poses", "p.csv", "--out", "out.csv",
            ],
            &d,
        );
        fails_with(&o, parts);
        assert!(!d.join("out.csv").exists(), "{name}: output written");
    };
    case(
        "syntax.toml",
        &good.replacen("l = 0.0", "l = = 0.0", 1),
        &["syntax.toml:", "hexcal: error:"],
    );
    case(
        "missing.toml",
        &good.replacen("d = 0.0\n", "\n", 1),
        &["missing.toml:", "missing field `d`"],
    );
    let nan = good.replacen("l = 0.0", "l = nan", 1);
    let line = nan.lines().position(|l| l == "l = nan").unwrap() + 1;
    case(
        "nan.toml",
        &nan,
        &[&format!("nan.toml:{line}:"), "leg 1: l", "finite"],
    );
    let five = good.replacen("[[leg]]", "[[legx]]", 1);
    case("five.toml", &five, &["five.toml:", "unknown field `legx`"]);
    let idx = good.find("[[leg]]").unwrap();
    let idx2 = good[idx + 1..].find("[[leg]]").unwrap() + idx + 1;
    let five = format!("{}{}", &good[..idx], &good[idx2..]);
    case(
        "five2.toml",
        &five,
        &["five2.toml:", "exactly six [[leg]] tables", "found 5"],
    );
    case(
        "fmt.toml",
        &good.replacen("hexcal-robot/1", "hexcal-robot/9", 1),
        &["fmt.toml:2:10:", "expected \"hexcal-robot/1\""],
    );
    let short = good.replacen("stroke = [505.0, 805.0]", "stroke = [505.0]", 1);
    let line = short.lines().position(|l| l == "stroke = [505.0]").unwrap() + 1;
    case(
        "short.toml",
        &short,
        &[
            &format!("short.toml:{line}:"),
            "key 'limits.stroke'",
            "expected an array of length 2",
        ],
    );
}

#[test]
fn bad_csv_cells_and_columns_are_named() {
    let d = tmpdir("csv");
    example(&d);
    std::fs::write(
        d.join("nan.csv"),
        "x,y,z,rz,ry,rx\n0,0,600,0,0,0\n1,2,NaN,0,0,0\n",
    )
    .unwrap();
    fails_with(
        &hexcal(&["ik", "--robot", "nom.toml", "--poses", "nan.csv"], &d),
        &["nan.csv:3:3:", "column 'z'", "finite"],
    );
    std::fs::write(d.join("txt.csv"), "x,y,z,rz,ry,rx\n0,0,abc,0,0,0\n").unwrap();
    fails_with(
        &hexcal(&["ik", "--robot", "nom.toml", "--poses", "txt.csv"], &d),
        &["txt.csv:2:3:", "expected a number, found 'abc'"],
    );
    std::fs::write(d.join("dup.csv"), "x,y,z,rz,ry,rx,x\n0,0,600,0,0,0,1\n").unwrap();
    fails_with(
        &hexcal(&["ik", "--robot", "nom.toml", "--poses", "dup.csv"], &d),
        &["dup.csv:1:7:", "appears twice"],
    );
    std::fs::write(d.join("empty.csv"), "").unwrap();
    fails_with(
        &hexcal(&["ik", "--robot", "nom.toml", "--poses", "empty.csv"], &d),
        &["empty.csv", "empty file"],
    );
    std::fs::write(d.join("header.csv"), "x,y,z,rz,ry,rx\n").unwrap();
    fails_with(
        &hexcal(&["ik", "--robot", "nom.toml", "--poses", "header.csv"], &d),
        &["header.csv", "no data rows"],
    );
    std::fs::write(
        d.join("far.csv"),
        "x,y,z,rz,ry,rx\n0,0,600,0,0,0\n0,0,1200,0,0,0\n",
    )
    .unwrap();
    fails_with(
        &hexcal(&["ik", "--robot", "nom.toml", "--poses", "far.csv"], &d),
        &["far.csv:3:", "not reachable", "stroke"],
    );
    // A typo'd column is named in a warning; missing columns are listed.
    std::fs::write(
        d.join("legs.csv"),
        "L1,L2,L3,L4,L5,L7\n650,650,650,650,650,650\n",
    )
    .unwrap();
    let o = hexcal(&["fk", "--robot", "nom.toml", "--data", "legs.csv"], &d);
    fails_with(&o, &["unknown column 'L7'", "lacks L6"]);
}

#[test]
fn outputs_never_overwrite_inputs_and_names_are_checked() {
    let d = tmpdir("overwrite");
    example(&d);
    let before = std::fs::read(d.join("nom.toml")).unwrap();
    fails_with(
        &hexcal(
            &["perturb", "--robot", "nom.toml", "--out", "./nom.toml"],
            &d,
        ),
        &["refusing to write ./nom.toml", "--robot"],
    );
    assert_eq!(std::fs::read(d.join("nom.toml")).unwrap(), before);
    fails_with(
        &hexcal(
            &[
                "perturb", "--robot", "nom.toml", "--keep", "a9.x", "--out", "x.toml",
            ],
            &d,
        ),
        &["--keep", "'a9.x' matches no parameter name"],
    );
    assert!(!d.join("x.toml").exists());
}

/// A folder with the example robot, an actual robot, 16 and 6 poses and
/// their measurement files.
fn calibration_campaign(name: &str) -> PathBuf {
    let d = tmpdir(name);
    example(&d);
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
        vec![
            "poses", "--robot", "act.toml", "--count", "6", "--seed", "8", "--out", "p6.csv",
        ],
        vec![
            "simulate", "--robot", "act.toml", "--poses", "p6.csv", "--out", "d6.csv",
        ],
    ] {
        let o = hexcal(&args, &d);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    }
    d
}

#[test]
fn calibrate_writes_robot_and_report() {
    let d = calibration_campaign("calibrate");
    let o = hexcal(
        &[
            "calibrate",
            "--robot",
            "nom.toml",
            "--data",
            "d.csv",
            "--method",
            "m1",
            "--out",
            "cal.toml",
            "--report",
            "r.json",
        ],
        &d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("rank: 42 of 42"), "{out}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r.json")).unwrap()).unwrap();
    assert_eq!(r["rank"], 42);
    assert_eq!(r["method"], "m1");
    assert!(r["converged"].as_bool().unwrap());
    let params = r["parameters"].as_array().unwrap();
    let a2 = params.iter().find(|p| p["name"] == "l2").unwrap();
    for k in ["nominal", "value", "std", "unit", "status"] {
        assert!(!a2[k].is_null(), "{k}");
    }
    assert_eq!(a2["status"], "identified");
    assert!(d.join("cal.toml").exists());
    // The calibrated robot reads back.
    let o = hexcal(&["fk", "--robot", "cal.toml", "--data", "d.csv"], &d);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn calibrate_refuses_bad_data_and_reports_rank() {
    let d = calibration_campaign("refuses");
    // Too few poses for M-I (7), with the numbers.
    let o = hexcal(
        &[
            "calibrate",
            "--robot",
            "nom.toml",
            "--data",
            "d6.csv",
            "--method",
            "m1",
            "--out",
            "c6.toml",
        ],
        &d,
    );
    fails_with(&o, &["d6.csv", "needs at least 7 poses", "has 6"]);
    assert!(!d.join("c6.toml").exists());
    // Missing columns.
    std::fs::write(
        d.join("legs.csv"),
        "L1,L2,L3,L4,L5,L6\n650,650,650,650,650,650\n",
    )
    .unwrap();
    let o = hexcal(
        &[
            "calibrate",
            "--robot",
            "nom.toml",
            "--data",
            "legs.csv",
            "--method",
            "m2",
            "--out",
            "c.toml",
        ],
        &d,
    );
    fails_with(&o, &["method m2 needs", "lacks phi1.1"]);
    // M-II with theta*.1 freed: rank 66 of 72, still runs.
    let o = hexcal(
        &[
            "calibrate",
            "--robot",
            "nom.toml",
            "--data",
            "d.csv",
            "--method",
            "m2",
            "--free",
            "theta*.1",
            "--out",
            "c2.toml",
            "--report",
            "r2.json",
        ],
        &d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r2.json")).unwrap()).unwrap();
    assert_eq!(r["rank"], 66);
    assert_eq!(r["unknowns"], 72);
    assert_eq!(
        r["observability"]["not_identifiable"]
            .as_array()
            .unwrap()
            .len(),
        6
    );
}

#[test]
fn demo_runs_and_is_reproducible() {
    let d = tmpdir("demo");
    let a = hexcal(&["demo", "--out", "demo1", "--candidates", "2000"], &d);
    assert!(a.status.success(), "{}", stderr(&a));
    let b = hexcal(&["demo", "--out", "demo1", "--candidates", "2000"], &d);
    assert_eq!(a.stdout, b.stdout, "same seed, same stdout");
    for f in [
        "nominal.toml",
        "actual.toml",
        "data-m1.csv",
        "data-m3.csv",
        "validation.csv",
        "report.html",
        "report-m-ii.json",
    ] {
        assert!(d.join("demo1").join(f).exists(), "{f}");
    }
}

/// A folder with a robot whose encoders go through polynomials and that
/// has [prior] and [bounds] tables, an actual robot, 40 poses, their data.
fn maps_campaign(name: &str) -> PathBuf {
    let d = tmpdir(name);
    example(&d);
    // A robot whose encoders go through polynomials and with a [prior] table.
    let nom = std::fs::read_to_string(d.join("nom.toml")).unwrap();
    let with_maps = nom.replace(
        "d = 0.0\n",
        "d = 0.0\npoly_phi1 = [0.01, 1.001, 2e-5]\npoly_l = [0.5, 1.0]\n",
    );
    let with_maps = with_maps
        + "\n[prior]\n\"a*.z\" = 2.0\n\"gain*\" = \"10%\"\n\n[bounds]\n\"d*\" = [-0.5, 0.5]\n";
    std::fs::write(d.join("maps.toml"), &with_maps).unwrap();
    for args in [
        vec![
            "perturb",
            "--robot",
            "maps.toml",
            "--seed",
            "4",
            "--keep",
            "d*",
            "beta*",
            "--out",
            "act.toml",
        ],
        vec![
            "poses", "--robot", "act.toml", "--count", "40", "--seed", "5", "--out", "p.csv",
        ],
        vec![
            "simulate", "--robot", "act.toml", "--poses", "p.csv", "--seed", "6", "--out", "d.csv",
        ],
    ] {
        let o = hexcal(&args, &d);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    }
    d
}

#[test]
fn sensor_maps_and_priors_from_files() {
    let d = maps_campaign("maps");
    // The perturbed robot file keeps the maps, priors and bounds.
    let act = std::fs::read_to_string(d.join("act.toml")).unwrap();
    assert!(
        act.contains("poly_phi1 = [0.01, 1.001, 2e-5]")
            && act.contains("[prior]")
            && act.contains("\"gain*\" = \"10%\""),
        "{act}"
    );
    // Raw readings differ from the model's by the maps; fk inverts them.
    let o = hexcal(
        &[
            "fk",
            "--robot",
            "act.toml",
            "--data",
            "d.csv",
            "--encoders",
            "--out",
            "fk.csv",
        ],
        &d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |f: &str| read_csv(&d, f);
    for (a, b) in read("p.csv").iter().zip(read("fk.csv").iter()) {
        assert!(
            (a[0] - b[0]).abs() < 0.05 && (a[2] - b[2]).abs() < 0.05,
            "{a:?} vs {b:?}"
        );
    }
}

#[test]
fn rejection_and_prior_files() {
    let d = maps_campaign("reject");
    // Corrupt two configurations and reject them.
    let text = std::fs::read_to_string(d.join("d.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for k in [10, 20] {
        let mut cells: Vec<String> = lines[k].split(',').map(String::from).collect();
        let v: f64 = cells[2].parse().unwrap();
        cells[2] = format!("{}", v + 2.0);
        lines[k] = cells.join(",");
    }
    std::fs::write(d.join("bad.csv"), lines.join("\n") + "\n").unwrap();
    let o = hexcal(
        &[
            "calibrate",
            "--robot",
            "maps.toml",
            "--data",
            "bad.csv",
            "--method",
            "m1",
            "--reject",
            "3",
            "--out",
            "c.toml",
            "--report",
            "r.json",
        ],
        &d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("rejected configurations"), "{out}");
    assert!(out.contains("priors on"), "{out}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r.json")).unwrap()).unwrap();
    let rejected: Vec<u64> = r["configurations"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["status"] == "rejected")
        .map(|c| c["line"].as_u64().unwrap())
        .collect();
    assert_eq!(rejected, vec![11, 21], "file lines of the corrupted rows");
    assert!(!r["priors"].as_array().unwrap().is_empty());
    // A bad prior file is named with its line.
    std::fs::write(d.join("bad-prior.toml"), "[prior]\n\"a9.z\" = 1.0\n").unwrap();
    let o = hexcal(
        &[
            "calibrate",
            "--robot",
            "nom.toml",
            "--data",
            "d.csv",
            "--method",
            "m1",
            "--prior",
            "bad-prior.toml",
            "--out",
            "c2.toml",
        ],
        &d,
    );
    fails_with(
        &o,
        &["bad-prior.toml:2:", "'a9.z' matches no parameter name"],
    );
}

/// Progress goes to stderr as timestamped steps when stderr is not a
/// terminal (a spinner on one), and `--quiet` silences it and the
/// informational lines, but never a warning.
#[test]
fn progress_lines_and_quiet() {
    let d = calibration_campaign("progress");
    let plan = |extra: &[&str]| {
        let mut args = vec![
            "plan",
            "--robot",
            "nom.toml",
            "--method",
            "m1",
            "--count",
            "8",
            "--candidates",
            "300",
            "--out",
            "planned.csv",
        ];
        args.extend_from_slice(extra);
        let o = hexcal(&args, &d);
        assert!(o.status.success(), "{}", stderr(&o));
        stderr(&o)
    };
    let steps = |s: &str| {
        s.lines()
            .filter(|l| l.starts_with('[') && l.contains(" s] "))
            .count()
    };
    assert!(steps(&plan(&[])) >= 2, "{}", plan(&[]));
    assert_eq!(steps(&plan(&["--quiet"])), 0, "{}", plan(&["--quiet"]));
    let calibrate = |extra: &[&str]| {
        let mut args = vec![
            "calibrate",
            "--robot",
            "nom.toml",
            "--data",
            "d.csv",
            "--method",
            "m1",
            "--out",
            "cal.toml",
        ];
        args.extend_from_slice(extra);
        stderr(&hexcal(&args, &d))
    };
    assert!(calibrate(&[]).contains("hexcal: calibrating with M-I on 16 poses"));
    assert!(!calibrate(&["--quiet"]).contains("calibrating"));
    // Warnings stay: an unreachable --max-s2 fails the residual gate.
    let quiet_bad = calibrate(&["--quiet", "--max-s2", "1e-12"]);
    assert!(quiet_bad.contains("warning:"), "{quiet_bad}");
}

fn header(dir: &Path, file: &str) -> Vec<String> {
    std::fs::read_to_string(dir.join(file))
        .unwrap()
        .lines()
        .find(|l| !l.starts_with('#'))
        .unwrap()
        .split(',')
        .map(String::from)
        .collect()
}

/// `ik --rotation` adds the device's reading in the writer's conventions:
/// the same legs and device columns as `simulate --noise none` writes with
/// the same options (to 1e-9), so the file is a noise-free measurement file.
#[test]
fn ik_with_rotation_writes_the_device_reading() {
    let d = calibration_campaign("ik-rotation");
    for (cmd, out) in [("ik", "ik.csv"), ("simulate", "sim.csv")] {
        let mut args = vec![
            cmd,
            "--robot",
            "act.toml",
            "--poses",
            "p.csv",
            "--rotation",
            "quaternion",
            "--units",
            "m",
            "--out",
            out,
        ];
        if cmd == "simulate" {
            args.extend(["--noise", "none"]);
        }
        let o = hexcal(&args, &d);
        assert!(o.status.success(), "{cmd}: {}", stderr(&o));
    }
    let (hi, hs) = (header(&d, "ik.csv"), header(&d, "sim.csv"));
    let (ri, rs) = (read_csv(&d, "ik.csv"), read_csv(&d, "sim.csv"));
    assert_eq!(ri.len(), 16);
    let mut compared = 0;
    for name in ["L1", "L6", "x", "y", "z", "qw", "qx", "qy", "qz"] {
        let (ci, cs) = (
            hi.iter()
                .position(|h| h == name)
                .unwrap_or_else(|| panic!("ik lacks {name}")),
            hs.iter().position(|h| h == name).unwrap(),
        );
        for (a, b) in ri.iter().zip(&rs) {
            assert!(
                (a[ci] - b[cs]).abs() < 1e-9,
                "{name}: {} vs {}",
                a[ci],
                b[cs]
            );
            compared += 1;
        }
    }
    assert_eq!(compared, 9 * 16);
    // Without --rotation the columns are as before: no device columns.
    let o = hexcal(
        &[
            "ik",
            "--robot",
            "act.toml",
            "--poses",
            "p.csv",
            "--out",
            "plain.csv",
        ],
        &d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!header(&d, "plain.csv").iter().any(|h| h == "x"));
}
