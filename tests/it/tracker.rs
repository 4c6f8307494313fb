//! The laser-tracker owner's path of issue 34, scripted as the user works,
//! with no line of user code between the steps: `new-robot --points`, a
//! method file and `observe`, `plan`, the tracker's export (metres,
//! semicolons, decimal commas, one row per sighting) and the controller's
//! leg log, `join`, `calibrate` from the design file with no device frame
//! given, `validate` on held-out sightings, `export --format linuxcnc`.
//!
//! The tracker export is simulated from a perturbed robot with the tracker
//! about 1.9 m away and turned 150 deg; the test turns hexcal's wide
//! simulated file into the tracker software's long table (the only code
//! here that is not a hexcal command, standing in for the tracker). With
//! `HEXCAL_TRACKER_EXAMPLE=DIR` it also writes the exports it made to DIR
//! (how `examples/tracker/` got its data).

use crate::common::run::{hexcal, ok, stderr, tmpdir};
use hexcal::io::robot_file::read_robot;
use hexcal::kinematics::fk::{newton, NewtonOptions};
use hexcal::kinematics::Kinematics;
use std::path::Path;

/// The design as the builder has it: base joints on a 155 mm radius,
/// platform on 95 mm, home 520 mm, struts 430 to 690 mm, three reflectors.
const DESIGN: &[&str] = &[
    "new-robot",
    "--name",
    "tracker cell",
    "--base-radius",
    "155",
    "--platform-radius",
    "95",
    "--base-half-angle",
    "10",
    "--platform-half-angle",
    "50",
    "--home-height",
    "520",
    "--stroke",
    "430",
    "690",
    "--points",
    "80,0,30; -40,69.3,25; -40,-69.3,40",
];

const METHOD: &str = "format = \"hexcal-method/1\"\nname = \"three reflectors\"\n[device]\nkind = \"points\"\n[joints]\nq1 = \"free\"\nq2 = \"free\"\nq3 = \"measured\"\n";

/// The tracker software's long table and the controller's leg log from a
/// simulated wide measurement file: positions in metres with decimal
/// commas, `;` between fields, configurations numbered from `first`, each
/// visit of a commanded pose `pose_id` (visits in `visits` rows).
fn tracker_export(wide: &str, first: usize, visits: usize) -> (String, String) {
    let rows: Vec<&str> = wide.lines().filter(|l| !l.starts_with('#')).collect();
    let header: Vec<&str> = rows[0].split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let comma = |v: f64| format!("{v:.7}").replace('.', ",");
    let mut legs = String::from("config;L1;L2;L3;L4;L5;L6;pose_id\n");
    let mut points = String::from("# units: m\nconfig;point;x;y;z;rms_mm\n");
    for (k, row) in rows[1..].iter().enumerate() {
        let cells: Vec<f64> = row.split(',').map(|c| c.parse().unwrap()).collect();
        let config = first + k;
        let l: Vec<String> = (1..=6)
            .map(|i| cells[col(&format!("L{i}"))].to_string().replace('.', ","))
            .collect();
        legs += &format!("{config};{};{}\n", l.join(";"), k / visits + 1);
        for j in 1..=3 {
            let xyz: Vec<String> = ["x", "y", "z"]
                .iter()
                .map(|a| comma(cells[col(&format!("p{j}.{a}"))] / 1000.0))
                .collect();
            points += &format!("{config};p{j};{};0,01\n", xyz.join(";"));
        }
    }
    (legs, points)
}

/// Write a tracker export as LEGS and POINTS files in `d`.
fn write_export(d: &Path, wide: &str, name: &str, first: usize, visits: usize) {
    let (legs, points) = tracker_export(wide, first, visits);
    std::fs::write(d.join(format!("{name}-legs.csv")), &legs).unwrap();
    std::fs::write(d.join(format!("{name}-points.csv")), &points).unwrap();
    if let Ok(dir) = std::env::var("HEXCAL_TRACKER_EXAMPLE") {
        let dir = Path::new(&dir);
        std::fs::write(dir.join(format!("{name}-legs.csv")), &legs).unwrap();
        std::fs::write(dir.join(format!("{name}-points.csv")), &points).unwrap();
    }
}

/// The truth: the design perturbed (seed 11), with the tracker 1.9 m away
/// and turned 150 deg about the vertical.
fn truth(d: &Path) {
    let mut far = DESIGN.to_vec();
    far.extend([
        "--a0", "1500", "-1200", "300", "--ra0", "150", "0", "0", "--out", "far.toml",
    ]);
    ok(&far, d);
    ok(
        &[
            "perturb",
            "--robot",
            "far.toml",
            "--seed",
            "11",
            "--out",
            "truth.toml",
        ],
        d,
    );
}

#[test]
fn a_tracker_owners_campaign_needs_no_user_code() {
    let d = tmpdir("campaign");
    design_method_plan(&d);
    exports(&d);
    // 5: join.
    for name in ["session", "held"] {
        ok(
            &[
                "join",
                "--legs",
                &format!("{name}-legs.csv"),
                "--points",
                &format!("{name}-points.csv"),
                "--robot",
                "design.toml",
                "--out",
                &format!("{name}.csv"),
            ],
            &d,
        );
    }
    // 6: calibrate from the design file, no device frame given.
    let text = ok(
        &[
            "calibrate",
            "--robot",
            "design.toml",
            "--data",
            "session.csv",
            "--method",
            "tracker.toml",
            "--out",
            "cal.toml",
            "--report",
            "cal.json",
        ],
        &d,
    );
    assert!(text.contains("laser-tracker preset"), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("cal.json")).unwrap()).unwrap();
    let s2 = report["s2"].as_f64().unwrap();
    assert!((0.5..2.0).contains(&s2), "s^2 {s2}");
    reflectors_match_the_truth(&d);
    // 7: validate on the held-out sightings.
    let v = ok(
        &[
            "validate",
            "--robot",
            "design.toml",
            "--calibrated",
            "cal.toml",
            "--data",
            "held.csv",
            "--method",
            "tracker.toml",
            "--report",
            "val.json",
        ],
        &d,
    );
    assert!(v.contains("p1 x (mm)"), "{v}");
    held_out_near_the_noise(&d);
    // 8: export for LinuxCNC.
    ok(
        &[
            "export",
            "--robot",
            "cal.toml",
            "--format",
            "linuxcnc",
            "--machine-units",
            "mm",
            "--out",
            "cell.hal",
        ],
        &d,
    );
    assert!(d.join("cell.ini").exists());
}

/// Steps 1-3: the design file, the method file and `observe`, `plan`.
fn design_method_plan(d: &Path) {
    let mut design = DESIGN.to_vec();
    design.extend(["--out", "design.toml"]);
    ok(&design, d);
    std::fs::write(d.join("tracker.toml"), METHOD).unwrap();
    let seen = ok(&["method", "show", "tracker.toml"], d);
    assert!(seen.contains("kind = \"points\""), "{seen}");
    let obs = ok(
        &[
            "observe",
            "--robot",
            "design.toml",
            "--method",
            "tracker.toml",
        ],
        d,
    );
    assert!(obs.contains("rank: 45 of 45"), "{obs}");
    ok(
        &[
            "plan",
            "--robot",
            "design.toml",
            "--method",
            "tracker.toml",
            "--count",
            "30",
            "--seed",
            "1",
            "--out",
            "plan.csv",
            "--quiet",
        ],
        d,
    );
}

/// Step 4: the tracker exports and leg logs of the session (at the
/// planned poses) and of 12 held-out poses each visited twice, simulated
/// from the truth.
fn exports(d: &Path) {
    truth(d);
    let sim = |poses: &str, seed: &str, out: &str| {
        ok(
            &[
                "simulate",
                "--robot",
                "truth.toml",
                "--poses",
                poses,
                "--method",
                "tracker.toml",
                "--seed",
                seed,
                "--out",
                out,
            ],
            d,
        );
        std::fs::read_to_string(d.join(out)).unwrap()
    };
    write_export(d, &sim("plan.csv", "3", "sim.csv"), "session", 101, 1);
    ok(
        &[
            "poses",
            "--robot",
            "design.toml",
            "--count",
            "12",
            "--seed",
            "9",
            "--out",
            "held1.csv",
        ],
        d,
    );
    let text = std::fs::read_to_string(d.join("held1.csv")).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let mut twice = lines.next().unwrap().to_string() + "\n";
    for r in lines {
        twice += &format!("{r}\n{r}\n");
    }
    std::fs::write(d.join("held.csv"), twice).unwrap();
    write_export(d, &sim("held.csv", "13", "sim-held.csv"), "held", 501, 2);
}

/// The calibrated robot puts the reflectors within 0.1 mm of the truth's,
/// in the tracker's frame, on 200 workspace poses (exact leg readings):
/// gauge-free, unlike the parameters themselves.
fn reflectors_match_the_truth(d: &Path) {
    let truth = read_robot(&d.join("truth.toml")).unwrap();
    let cal = read_robot(&d.join("cal.toml")).unwrap();
    let (kt, kc) = (Kinematics::new(&truth), Kinematics::new(&cal));
    let poses =
        hexcal::sim::random_poses(&kt, &truth.workspace, 200, &mut hexcal::sim::rng(21)).unwrap();
    let mut worst = 0.0f64;
    for pose in &poses {
        let legs = kt.readings(&kt.inverse(pose).unwrap()).legs;
        let x = newton(&kc, &legs, &kc.home, &NewtonOptions::default())
            .unwrap()
            .pose;
        for (a, b) in kt.device_points(pose).iter().zip(kc.device_points(&x)) {
            worst = worst.max((a - b).norm());
        }
    }
    assert!(worst < 0.1, "reflectors {worst} mm from the truth");
}

/// Held-out reflectors: RMS per coordinate near the tracker's 0.015 mm
/// (the simulated noise), ISO 9283 figures for the 12 repeated poses.
fn held_out_near_the_noise(d: &Path) {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("val.json")).unwrap()).unwrap();
    let after = &v["carried_over"]["stats_after"];
    let before = &v["carried_over"]["stats_before"];
    for axis in ["x", "y", "z"] {
        let rms = after["all_points_mm"][axis]["rms"].as_f64().unwrap();
        assert!((0.008..0.04).contains(&rms), "{axis}: RMS {rms} mm");
    }
    let b = before["all_points_mm"]["norm"]["rms"].as_f64().unwrap();
    let a = after["all_points_mm"]["norm"]["rms"].as_f64().unwrap();
    assert!(b > 10.0 * a, "before {b} mm, after {a} mm");
    assert_eq!(after["iso9283"].as_array().unwrap().len(), 12);
}

/// The shipped exports of examples/tracker with `edit` applied to the
/// sightings (one line per sighting, header first), written to `d`.
fn edited_export(d: &Path, edit: impl Fn(Vec<String>) -> Vec<String>) {
    let ex = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/tracker");
    std::fs::copy(ex.join("session-legs.csv"), d.join("legs.csv")).unwrap();
    let text = std::fs::read_to_string(ex.join("session-points.csv")).unwrap();
    let lines: Vec<String> = text.lines().map(String::from).collect();
    std::fs::write(d.join("points.csv"), edit(lines).join("\n") + "\n").unwrap();
}

fn join_error(d: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "join",
        "--legs",
        "legs.csv",
        "--points",
        "points.csv",
        "--out",
        "j.csv",
    ];
    args.extend_from_slice(extra);
    let o = hexcal(&args, d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!d.join("j.csv").exists());
    stderr(&o)
}

#[test]
fn join_errors_name_the_file_line_configuration_and_point() {
    let d = tmpdir("join-errors");
    let without = |drop: &'static str| {
        move |l: Vec<String>| -> Vec<String> {
            l.into_iter().filter(|x| !x.starts_with(drop)).collect()
        }
    };
    edited_export(&d, without("105;p2"));
    let e = join_error(&d, &[]);
    assert!(
        e.contains("legs.csv:6: config 105 (pose_id 5) has no sighting of p2 in points.csv")
            && e.contains("--allow-missing"),
        "{e}"
    );
    edited_export(&d, |mut l| {
        let again = l[5].clone();
        l.push(again);
        l
    });
    let e = join_error(&d, &[]);
    assert!(
        e.contains("points.csv:93: config 102, point p1 repeats line 6"),
        "{e}"
    );
    edited_export(&d, |mut l| {
        l.push("999;p1;1,0;2,0;0,3;0".into());
        l
    });
    let e = join_error(&d, &[]);
    assert!(
        e.contains("points.csv:93: config 999 (point p1) has no row in the leg log"),
        "{e}"
    );
    edited_export(&d, |mut l| {
        l[2] = l[2].replacen(";p1;", ";p7;", 1);
        l
    });
    let mut design = DESIGN.to_vec();
    design.extend(["--out", "design.toml"]);
    ok(&design, &d);
    let e = join_error(&d, &["--robot", "design.toml"]);
    assert!(
        e.contains("points.csv:3: point 'p7': expected p1..p3 (the robot's 3 target points)"),
        "{e}"
    );
    // Without the robot file, p7 makes seven points, and config 101 lacks
    // four of them.
    let e = join_error(&d, &[]);
    assert!(
        e.contains("config 101 (pose_id 1) has no sighting of p1, p4, p5, p6"),
        "{e}"
    );
}

#[test]
fn a_reflector_not_seen_is_an_empty_cell_and_three_fewer_residuals() {
    // One sighting of 90 left out: 447 residuals instead of 450 (15 per
    // configuration), the configuration fitted from its other two
    // reflectors and its legs; without --allow-missing, an error.
    let d = tmpdir("missing");
    design_method_plan(&d);
    edited_export(&d, |l| {
        l.into_iter().filter(|x| !x.starts_with("106;p2")).collect()
    });
    ok(
        &[
            "join",
            "--legs",
            "legs.csv",
            "--points",
            "points.csv",
            "--robot",
            "design.toml",
            "--allow-missing",
            "--out",
            "gap.csv",
        ],
        &d,
    );
    let row = std::fs::read_to_string(d.join("gap.csv")).unwrap();
    assert!(
        row.lines()
            .any(|l| l.starts_with("106,") && l.contains(",,,,")),
        "{row}"
    );
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/tracker/session-points.csv");
    ok(
        &[
            "join",
            "--legs",
            "legs.csv",
            "--points",
            shipped.to_str().unwrap(),
            "--robot",
            "design.toml",
            "--out",
            "full.csv",
        ],
        &d,
    );
    let cal = |data: &str| {
        ok(
            &[
                "calibrate",
                "--robot",
                "design.toml",
                "--data",
                data,
                "--method",
                "tracker.toml",
                "--out",
                "c.toml",
                "--report",
                "c.json",
            ],
            &d,
        );
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("c.json")).unwrap()).unwrap();
        r["residual_count"].as_u64().unwrap()
    };
    assert_eq!(cal("gap.csv"), 447);
    assert_eq!(cal("full.csv"), 450);
    // Only target-point cells may be empty: a leg cell is an error at its
    // line and column.
    let text = std::fs::read_to_string(d.join("gap.csv")).unwrap();
    let broken: Vec<String> = text
        .lines()
        .map(|l| match l.strip_prefix("101,") {
            Some(rest) => format!("101,,{}", rest.split_once(',').unwrap().1),
            None => l.to_string(),
        })
        .collect();
    std::fs::write(d.join("broken.csv"), broken.join("\n") + "\n").unwrap();
    let o = hexcal(
        &[
            "calibrate",
            "--robot",
            "design.toml",
            "--data",
            "broken.csv",
            "--method",
            "tracker.toml",
            "--out",
            "b.toml",
        ],
        &d,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("broken.csv:5:2: column 'L1': empty cell"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn plan_quiet_is_quiet_and_its_summary_has_units() {
    let d = tmpdir("messages");
    design_method_plan(&d);
    let plan = |out: &str, quiet: &[&str]| {
        let mut args = vec![
            "plan",
            "--robot",
            "design.toml",
            "--method",
            "tracker.toml",
            "--count",
            "30",
            "--seed",
            "1",
            "--out",
            out,
        ];
        args.extend(quiet);
        hexcal(&args, &d)
    };
    // plan --quiet prints nothing on stderr.
    let o = plan("p2.csv", &["--quiet"]);
    assert!(o.status.success() && o.stderr.is_empty(), "{}", stderr(&o));
    let o = plan("p3.csv", &[]);
    let e = stderr(&o);
    assert!(
        e.contains("median std of the lengths (mm)") && e.contains("(deg)"),
        "{e}"
    );
}

#[test]
fn too_few_configurations_and_zeroed_legs_are_named() {
    let d = tmpdir("few-zeroed");
    design_method_plan(&d);
    let ex = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/tracker");
    let (legs, points) = (ex.join("session-legs.csv"), ex.join("session-points.csv"));
    let data = std::fs::read_to_string({
        ok(
            &[
                "join",
                "--legs",
                legs.to_str().unwrap(),
                "--points",
                points.to_str().unwrap(),
                "--out",
                "s.csv",
            ],
            &d,
        );
        d.join("s.csv")
    })
    .unwrap();
    // Five configurations for 45 unknowns: rank deficient (exit 4), and
    // the fewest configurations of this set-up named.
    let five: Vec<&str> = data.lines().take(9).collect();
    std::fs::write(d.join("five.csv"), five.join("\n") + "\n").unwrap();
    let o = hexcal(
        &[
            "calibrate",
            "--robot",
            "design.toml",
            "--data",
            "five.csv",
            "--method",
            "tracker.toml",
            "--out",
            "c5.toml",
        ],
        &d,
    );
    assert_eq!(o.status.code(), Some(4));
    let e = stderr(&o);
    assert!(
        e.contains("identifies 45 unknowns from 9 configurations at the fewest")
            && e.contains("the data has 5"),
        "{e}"
    );
    // Legs zeroed at home against a file of leg lengths: the checks made.
    std::fs::write(d.join("zeroed.csv"), zeroed(&data)).unwrap();
    let o = hexcal(
        &[
            "calibrate",
            "--robot",
            "design.toml",
            "--data",
            "zeroed.csv",
            "--method",
            "tracker.toml",
            "--out",
            "cz.toml",
        ],
        &d,
    );
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("checks made on zeroed.csv")
            && e.contains("[FAILED] leg readings: median near 0")
            && e.contains("--zero home")
            && e.contains("[ok] reflector distances"),
        "{e}"
    );
}

/// A joined file with each leg reading less 530 (the home leg length):
/// sensors zeroed at home.
fn zeroed(data: &str) -> String {
    let rows: Vec<String> = data
        .lines()
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            if c[0].parse::<i64>().is_err() {
                return l.to_string();
            }
            let mut c: Vec<String> = c.iter().map(|s| s.to_string()).collect();
            for cell in &mut c[1..7] {
                *cell = (cell.parse::<f64>().unwrap() - 530.0).to_string();
            }
            c.join(",")
        })
        .collect();
    rows.join("\n") + "\n"
}
