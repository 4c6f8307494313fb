//! Outputs that stay together and say whether to trust them: every output
//! path checked before any work; the verdict, exit status, failed gates and
//! run id in the calibrated robot file and the report; temporaries of a
//! killed run removed; `export` refusing an untrusted calibration; input
//! that cannot be right (a design singular at home, a leg of zero length,
//! a line of megabytes) refused before work.

use crate::common::run::{hexcal, stderr, tmpdir};
use std::path::Path;

/// A nominal robot, M-I data of a perturbed one, and the same data with
/// the device mirrored in y (with its rotations about z and x).
fn campaign(d: &Path) {
    for args in [
        vec!["example-robot", "--out", "nom.toml"],
        vec![
            "perturb", "--robot", "nom.toml", "--seed", "1", "--out", "act.toml",
        ],
        vec![
            "poses", "--robot", "act.toml", "--count", "30", "--seed", "2", "--out", "p.csv",
        ],
        vec![
            "simulate", "--robot", "act.toml", "--poses", "p.csv", "--seed", "3", "--method", "m1",
            "--out", "d.csv",
        ],
    ] {
        let o = hexcal(&args, d);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    }
    let text = std::fs::read_to_string(d.join("d.csv")).unwrap();
    let mut out = String::new();
    let mut header: Vec<String> = Vec::new();
    for line in text.lines() {
        if line.starts_with('#') {
            out += line;
        } else if header.is_empty() {
            header = line.split(',').map(str::to_string).collect();
            out += line;
        } else {
            let cells: Vec<String> = line
                .split(',')
                .zip(&header)
                .map(|(c, h)| match h.as_str() {
                    "y" | "rz" | "rx" => format!("{}", -c.parse::<f64>().unwrap()),
                    _ => c.to_string(),
                })
                .collect();
            out += &cells.join(",");
        }
        out.push('\n');
    }
    std::fs::write(d.join("mirror.csv"), out).unwrap();
    // The same data with its first five rows pasted again at the end.
    let rows: Vec<&str> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .take(5)
        .collect();
    std::fs::write(d.join("dup.csv"), format!("{text}{}\n", rows.join("\n"))).unwrap();
}

fn calibrate(d: &Path, data: &str, out: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "calibrate",
        "--robot",
        "nom.toml",
        "--data",
        data,
        "--method",
        "m1",
        "--out",
        out,
        "--quiet",
    ];
    args.extend_from_slice(extra);
    hexcal(&args, d)
}

#[test]
fn the_robot_file_and_the_report_record_the_verdict_and_one_run_id() {
    let d = tmpdir("verdict");
    campaign(&d);
    let o = calibrate(&d, "d.csv", "ok.toml", &["--report", "ok.json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let toml = std::fs::read_to_string(d.join("ok.toml")).unwrap();
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("ok.json")).unwrap()).unwrap();
    assert!(
        toml.contains("verdict = \"trusted\"\nexit_status = 0\ngates = []\n"),
        "{toml}"
    );
    let id = report["run_id"].as_str().unwrap();
    assert_eq!(id.len(), 16);
    assert!(toml.contains(&format!("run_id = \"{id}\"")));
    assert_eq!(report["verdict"], "trusted");
    // The same inputs give the same id and the same bytes.
    let again = calibrate(&d, "d.csv", "again.toml", &[]);
    assert_eq!(again.status.code(), Some(0));
    assert_eq!(toml, std::fs::read_to_string(d.join("again.toml")).unwrap());

    let o = calibrate(&d, "mirror.csv", "bad.toml", &["--report", "bad.json"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("left-handed"), "{}", stderr(&o));
    let toml = std::fs::read_to_string(d.join("bad.toml")).unwrap();
    assert!(
        toml.contains("verdict = \"untrusted\"\nexit_status = 3\ngates = [\"reflection\"]"),
        "{toml}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("bad.json")).unwrap()).unwrap();
    assert_eq!(report["warnings"][0]["gate"], "reflection");
    assert_eq!(report["exit_status"], 3);
    assert_ne!(report["run_id"], id);
}

#[test]
fn export_refuses_an_untrusted_calibration_unless_told() {
    let d = tmpdir("export");
    campaign(&d);
    assert_eq!(
        calibrate(&d, "d.csv", "ok.toml", &[]).status.code(),
        Some(0)
    );
    assert_eq!(
        calibrate(&d, "mirror.csv", "bad.toml", &[]).status.code(),
        Some(3)
    );
    let export = |robot: &str, extra: &[&str]| {
        let mut a = vec![
            "export",
            "--robot",
            robot,
            "--format",
            "linuxcnc",
            "--machine-units",
            "mm",
            "--out",
            "c.hal",
        ];
        a.extend_from_slice(extra);
        let _ = std::fs::remove_file(d.join("c.hal"));
        hexcal(&a, &d)
    };
    let o = export("bad.toml", &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("untrusted (exit status 3; failed gates: reflection)"),
        "{}",
        stderr(&o)
    );
    assert!(!d.join("c.hal").exists());
    // Repeated rows: untrusted, with a geometry a controller can use.
    let o = calibrate(&d, "dup.csv", "dup.toml", &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("line 36 repeats line 6"),
        "{}",
        stderr(&o)
    );
    assert_eq!(export("dup.toml", &[]).status.code(), Some(2));
    let o = export("dup.toml", &["--allow-untrusted"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("failed gates: repeated_rows); written because of --allow-untrusted"),
        "{}",
        stderr(&o)
    );
    assert!(d.join("c.hal").exists());
    let o = export("ok.toml", &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(d.join("c.hal").exists());
    let o = export("nom.toml", &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("note: nom.toml: no [calibration] table"),
        "{}",
        stderr(&o)
    );
    // validate names the untrusted file.
    let o = hexcal(
        &[
            "validate",
            "--robot",
            "nom.toml",
            "--calibrated",
            "bad.toml",
            "--data",
            "d.csv",
            "--report",
            "v.json",
        ],
        &d,
    );
    assert!(
        stderr(&o).contains("bad.toml: its calibration is untrusted"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn outputs_are_checked_before_work_and_written_together() {
    let d = tmpdir("outputs");
    campaign(&d);
    // A folder that refuses a new file: nothing is written, not even the
    // robot file.
    // Without --quiet, so that starting the work would say so.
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
            "/proc/hexcal-test.json",
        ],
        &d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!d.join("cal.toml").exists());
    assert!(
        stderr(&o).contains("/proc/hexcal-test.json") && !stderr(&o).contains("calibrating"),
        "refused before any work: {}",
        stderr(&o)
    );
    // A killed run's temporary (its process gone) is removed by the next
    // run writing there; a live one's is kept.
    let stale = d.join(".cal.toml.hexcal-tmp-4000000000");
    let live = d.join(format!(".cal.toml.hexcal-tmp-{}", std::process::id()));
    std::fs::write(&stale, "x").unwrap();
    std::fs::write(&live, "x").unwrap();
    let o = calibrate(
        &d,
        "d.csv",
        "cal.toml",
        &["--report", "r.json", "--html", "r.html"],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!stale.exists(), "the stale temporary is removed");
    assert!(live.exists(), "a live process's temporary is kept");
    for f in ["cal.toml", "r.json", "r.html"] {
        assert!(d.join(f).exists(), "{f}");
    }
    let leftovers: Vec<String> = std::fs::read_dir(&d)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("hexcal-tmp") && !n.ends_with(&std::process::id().to_string()))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn designs_that_cannot_work_are_refused_with_the_legs_and_the_rank() {
    let d = tmpdir("designs");
    // Platform joints at their base joints' angles: the legs are parallel
    // in pairs and the leg Jacobian has rank 3 at home.
    let o = hexcal(
        &[
            "new-robot",
            "--base-radius",
            "300",
            "--platform-radius",
            "200",
            "--base-half-angle",
            "10",
            "--platform-half-angle",
            "10",
            "--home-height",
            "500",
            "--stroke",
            "300",
            "800",
            "--out",
            "s.toml",
        ],
        &d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("rank 3 of 6"), "{}", stderr(&o));
    assert!(!d.join("s.toml").exists());
    // A leg of zero length at home: leg 1's platform joint put on its base
    // joint (home at z = 600 in the example robot).
    assert!(hexcal(&["example-robot", "--out", "n.toml"], &d)
        .status
        .success());
    let text = std::fs::read_to_string(d.join("n.toml")).unwrap();
    let robot = hexcal::io::robot_file::parse_robot(&text, "n.toml").unwrap();
    let a = robot.geometry.legs[0].a;
    let first_b = text.lines().find(|l| l.starts_with("b = [")).unwrap();
    let bad = text.replacen(
        first_b,
        &format!("b = [{:?}, {:?}, {:?}]", a.x, a.y, a.z - 600.0),
        1,
    );
    assert_ne!(bad, text, "leg 1's b replaced");
    let e = hexcal::io::robot_file::parse_robot(&bad, "z.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("leg 1 has zero length at home"), "{e}");
}

#[test]
fn a_line_of_megabytes_is_refused_with_bounded_memory() {
    let d = tmpdir("long-line");
    assert!(hexcal(&["example-robot", "--out", "n.toml"], &d)
        .status
        .success());
    let mut f = "L1,".repeat(1_500_000);
    f.push_str("\n1,2\n");
    std::fs::write(d.join("huge.csv"), f).unwrap();
    let o = hexcal(
        &[
            "calibrate",
            "--robot",
            "n.toml",
            "--data",
            "huge.csv",
            "--method",
            "m1",
            "--out",
            "c.toml",
        ],
        &d,
    );
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("huge.csv:1: the line is longer than 1 MiB"),
        "{e}"
    );
    assert!(
        e.len() < 400,
        "the message does not repeat the line: {} bytes",
        e.len()
    );
}

#[test]
fn the_same_bytes_for_any_thread_count() {
    // 6,000 configurations: three chunks of the accumulation, so that 1, 2
    // and 3 threads split the work differently.
    let d = tmpdir("threads");
    for args in [
        vec!["example-robot", "--out", "nom.toml"],
        vec![
            "perturb", "--robot", "nom.toml", "--seed", "1", "--out", "act.toml",
        ],
        vec![
            "poses", "--robot", "act.toml", "--count", "6000", "--seed", "2", "--out", "p.csv",
        ],
    ] {
        assert!(hexcal(&args, &d).status.success(), "{args:?}");
    }
    for method in ["m1", "m3"] {
        let data = format!("{method}.csv");
        let o = hexcal(
            &[
                "simulate", "--robot", "act.toml", "--poses", "p.csv", "--seed", "3", "--method",
                method, "--out", &data,
            ],
            &d,
        );
        assert!(o.status.success(), "{}", stderr(&o));
        let mut outputs = Vec::new();
        for threads in ["1", "2", "3"] {
            let out = format!("c-{method}-{threads}.toml");
            let report = format!("c-{method}-{threads}.json");
            let o = std::process::Command::new(env!("CARGO_BIN_EXE_hexcal"))
                .args([
                    "calibrate",
                    "--robot",
                    "nom.toml",
                    "--data",
                    &data,
                    "--method",
                    method,
                ])
                .args(["--out", &out, "--report", &report, "--quiet"])
                .env("HEXCAL_THREADS", threads)
                .current_dir(&d)
                .output()
                .unwrap();
            assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
            let read = |f: &str| std::fs::read(d.join(f)).unwrap();
            outputs.push((read(&out), read(&report), o.stdout));
        }
        assert!(outputs[0].0.len() > 1000 && outputs[0].1.len() > 100_000);
        for (k, o) in outputs.iter().enumerate().skip(1) {
            assert!(
                o == &outputs[0],
                "{method}: {} threads differ from 1",
                k + 1
            );
        }
    }
}
