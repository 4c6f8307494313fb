//! Sanity gates: input that parses but cannot be right never exits 0.
//! Metres read as millimetres, radians read as degrees, swapped leg
//! columns and a quaternion in x, y, z, w order each exit 3 with a warning
//! naming the likely cause (and a `warnings` array in the report); zero
//! degrees of freedom exits 2 with nothing written; a closed stdout and
//! CRLF files are handled.

use crate::common;
use common::run::{hexcal, stderr};

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// A folder with a nominal robot, an actual one, 30 poses and M-I data.
fn campaign(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hexcal-gates-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    for args in [
        vec!["example-robot", "--out", "nom.toml"],
        vec![
            "perturb", "--robot", "nom.toml", "--seed", "1", "--keep", "d*", "beta*", "--out",
            "act.toml",
        ],
        vec![
            "poses",
            "--robot",
            "act.toml",
            "--count",
            "30",
            "--seed",
            "2",
            "--out",
            "poses.csv",
        ],
        vec![
            "simulate",
            "--robot",
            "act.toml",
            "--poses",
            "poses.csv",
            "--seed",
            "3",
            "--method",
            "m1",
            "--out",
            "mm.csv",
        ],
    ] {
        let o = hexcal(&args, &d);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    }
    d
}

fn calibrate(d: &Path, data: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "calibrate",
        "--robot",
        "nom.toml",
        "--data",
        data,
        "--method",
        "m1",
        "--out",
        "cal.toml",
        "--report",
        "r.json",
    ];
    args.extend_from_slice(extra);
    let _ = std::fs::remove_file(d.join("cal.toml"));
    hexcal(&args, d)
}

fn report(d: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(d.join("r.json")).unwrap()).unwrap()
}

fn gates(d: &Path) -> Vec<String> {
    report(d)["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w["gate"].as_str().unwrap().to_string())
        .collect()
}

/// Rewrite a data file: `edit(header, rows)`, without comment lines.
fn rewrite(d: &Path, from: &str, to: &str, edit: impl Fn(&mut Vec<String>, &mut Vec<Vec<String>>)) {
    let text = std::fs::read_to_string(d.join(from)).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let mut header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let mut rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    edit(&mut header, &mut rows);
    let mut out = header.join(",") + "\n";
    for r in rows {
        out += &(r.join(",") + "\n");
    }
    std::fs::write(d.join(to), out).unwrap();
}

#[test]
fn correct_data_exits_zero_with_no_warnings() {
    let d = campaign("ok");
    let o = calibrate(&d, "mm.csv", &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(gates(&d).is_empty());
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    // s^2 is about 1 here: a threshold below it flags the same result.
    let o = calibrate(&d, "mm.csv", &["--max-s2", "0.5"]);
    assert_eq!(o.status.code(), Some(3));
    assert_eq!(gates(&d), ["residuals_above_noise"]);
}

#[test]
fn metres_read_as_millimetres_exit_3_and_name_units() {
    let d = campaign("metres");
    let o = hexcal(
        &[
            "simulate",
            "--robot",
            "act.toml",
            "--poses",
            "poses.csv",
            "--seed",
            "3",
            "--method",
            "m1",
            "--units",
            "m",
            "--out",
            "m.csv",
        ],
        &d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // The file states its unit and reads right...
    let o = calibrate(&d, "m.csv", &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // ...without the statement it is misread, and said so.
    rewrite(&d, "m.csv", "m_as_mm.csv", |_, _| {});
    let o = calibrate(&d, "m_as_mm.csv", &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("hexcal: warning:") && e.contains("metres read as millimetres"),
        "{e}"
    );
    let g = gates(&d);
    for gate in ["legs_outside_stroke", "residuals_above_noise"] {
        assert!(g.iter().any(|x| x == gate), "{g:?}");
    }
    assert_eq!(report(&d)["warnings"][0]["likely_causes"][0], "units");
    assert!(d.join("cal.toml").exists(), "the result is still written");
}

#[test]
fn radians_read_as_degrees_exit_3() {
    let d = campaign("radians");
    rewrite(&d, "mm.csv", "rad.csv", |h, rows| {
        for (k, name) in h.iter().enumerate() {
            if ["rz", "ry", "rx"].contains(&name.as_str()) {
                for r in rows.iter_mut() {
                    r[k] = r[k].parse::<f64>().unwrap().to_radians().to_string();
                }
            }
        }
    });
    let o = calibrate(&d, "rad.csv", &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("radians read as degrees"),
        "{}",
        stderr(&o)
    );
    assert!(gates(&d).iter().any(|g| g == "residuals_above_noise"));
}

#[test]
fn swapped_leg_columns_exit_3() {
    // Legs 2 and 3 exchanged: M-I fits a relabelled robot with s^2 near 1;
    // its joints match the file's legs only in the order 1,3,2,4,5,6.
    let d = campaign("swapped");
    rewrite(&d, "mm.csv", "swap.csv", |h, _| h.swap(1, 2));
    let o = calibrate(&d, "swap.csv", &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("L1..L6 look like legs 1,3,2,4,5,6"),
        "{}",
        stderr(&o)
    );
    assert_eq!(gates(&d), ["leg_permutation"]);
}

#[test]
fn quaternion_in_xyzw_order_exits_3() {
    let d = campaign("quaternion");
    let o = hexcal(
        &[
            "simulate",
            "--robot",
            "act.toml",
            "--poses",
            "poses.csv",
            "--seed",
            "3",
            "--method",
            "m1",
            "--rotation",
            "quaternion",
            "--out",
            "q.csv",
        ],
        &d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(calibrate(&d, "q.csv", &[]).status.code(), Some(0));
    rewrite(&d, "q.csv", "xyzw.csv", |h, rows| {
        let k = h.iter().position(|c| c == "qw").unwrap();
        for r in rows.iter_mut() {
            r[k..k + 4].rotate_left(1); // x, y, z, w under qw, qx, qy, qz
        }
    });
    let o = calibrate(&d, "xyzw.csv", &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("quaternion written x, y, z, w"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn zero_degrees_of_freedom_exit_2_with_nothing_written() {
    let d = campaign("dof");
    rewrite(&d, "mm.csv", "seven.csv", |_, rows| rows.truncate(7));
    let o = calibrate(&d, "seven.csv", &[]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("42 residuals for 42 unknowns") && e.contains("add at least 1 more pose"),
        "{e}"
    );
    assert!(!d.join("cal.toml").exists() && !d.join("r.json").exists());
}

#[test]
fn closed_stdout_keeps_the_result() {
    // `hexcal calibrate ... | head -1`: the outputs are written before the
    // table is printed, and a closed pipe is not an error.
    let d = campaign("pipe");
    let mut child = Command::new(env!("CARGO_BIN_EXE_hexcal"))
        .args([
            "calibrate",
            "--robot",
            "nom.toml",
            "--data",
            "mm.csv",
            "--method",
            "m1",
            "--out",
            "cal.toml",
        ])
        .current_dir(&d)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes away at once
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0));
    assert!(std::fs::read_to_string(d.join("cal.toml"))
        .unwrap()
        .contains("[[leg]]"));
}

#[test]
fn missing_output_folder_is_refused_before_the_work() {
    let d = campaign("folder");
    let o = calibrate(&d, "mm.csv", &["--html", "no/such/dir/r.html"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("the folder 'no/such/dir' does not exist"), "{e}");
    assert!(
        !e.contains("calibrating"),
        "refused before calibrating: {e}"
    );
    assert!(!d.join("cal.toml").exists());
}

#[test]
fn crlf_files_report_the_lines_of_rejected_configurations() {
    let d = campaign("crlf");
    // A gross error on the configuration at file line 20 of a CRLF file
    // with one comment line before the header.
    let text = std::fs::read_to_string(d.join("mm.csv")).unwrap();
    let mut lines: Vec<String> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(String::from)
        .collect();
    let mut row: Vec<String> = lines[18].split(',').map(String::from).collect();
    row[2] = (row[2].parse::<f64>().unwrap() + 3.0).to_string();
    lines[18] = row.join(",");
    let crlf = format!("# crlf\r\n{}\r\n", lines.join("\r\n"));
    std::fs::write(d.join("crlf.csv"), crlf).unwrap();
    let o = calibrate(&d, "crlf.csv", &["--reject", "5"]);
    assert!(o.status.code() == Some(0), "{}", stderr(&o));
    let r = report(&d);
    let rejected: Vec<u64> = r["configurations"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["status"] == "rejected")
        .map(|c| c["line"].as_u64().unwrap())
        .collect();
    assert_eq!(rejected, [20]);
}
