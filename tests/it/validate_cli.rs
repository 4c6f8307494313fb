//! `hexcal validate`: leg residuals in mm whatever the sensor gains,
//! per-axis statistics, ISO 9283 figures for repeated poses, and the
//! target frames re-identified by default after a method that did not
//! identify them.

use crate::common;
use common::run::{hexcal, tmpdir};

use std::path::{Path, PathBuf};
use std::process::Output;

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn json(d: &Path, f: &str) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(d.join(f)).unwrap()).unwrap()
}

#[test]
fn leg_residuals_are_in_mm_with_gains_applied() {
    // Sensors report half-millimetres (gain 0.5 mm per unit). A calibrated
    // file 0.1 mm off on l1 leaves 0.1 mm on leg 1, which is 0.2 sensor units.
    let d = tmpdir("gains");
    ok(&hexcal(&["example-robot", "--out", "nom.toml"], &d));
    let nom = std::fs::read_to_string(d.join("nom.toml")).unwrap();
    let act = nom.replace("gain = 1.0\n", "gain = 0.5\n");
    assert_eq!(act.matches("gain = 0.5").count(), 6);
    std::fs::write(d.join("act.toml"), &act).unwrap();
    std::fs::write(
        d.join("off.toml"),
        act.replacen("\nl = 0.0\n", "\nl = 0.1\n", 1),
    )
    .unwrap();
    ok(&hexcal(
        &[
            "poses", "--robot", "act.toml", "--count", "5", "--seed", "3", "--out", "p.csv",
        ],
        &d,
    ));
    ok(&hexcal(
        &[
            "simulate", "--robot", "act.toml", "--poses", "p.csv", "--noise", "none", "--out",
            "v.csv",
        ],
        &d,
    ));
    let out = ok(&hexcal(
        &[
            "validate",
            "--robot",
            "act.toml",
            "--calibrated",
            "off.toml",
            "--data",
            "v.csv",
            "--report",
            "v.json",
        ],
        &d,
    ));
    let r = json(&d, "v.json");
    for p in r["carried_over"]["poses"].as_array().unwrap() {
        let legs = p["after"]["leg_residuals_mm"].as_array().unwrap();
        assert!((legs[0].as_f64().unwrap() - 0.1).abs() < 1e-9, "{legs:?}");
        for l in &legs[1..] {
            assert!(l.as_f64().unwrap().abs() < 1e-9);
        }
    }
    // RMS over 6 legs of (0.1, 0, ..., 0): 0.1 / sqrt(6) mm.
    let rms = r["carried_over"]["leg_rms_after_mm"].as_f64().unwrap();
    assert!((rms - 0.1 / 6f64.sqrt()).abs() < 1e-9, "{rms}");
    assert!(out.contains("(gains applied)"), "{out}");
}

/// M-II calibrated on 24 poses, and a validation file visiting each of 3
/// poses four times, numbered by `pose_id`.
fn repeated_visits() -> PathBuf {
    let d = tmpdir("stats");
    ok(&hexcal(&["example-robot", "--out", "nom.toml"], &d));
    for args in [
        vec![
            "perturb", "--robot", "nom.toml", "--seed", "4", "--keep", "d*", "beta*", "--out",
            "act.toml",
        ],
        vec![
            "poses", "--robot", "act.toml", "--count", "24", "--seed", "5", "--out", "p.csv",
        ],
        vec![
            "simulate", "--robot", "act.toml", "--poses", "p.csv", "--seed", "6", "--out", "d.csv",
        ],
        vec![
            "calibrate",
            "--robot",
            "nom.toml",
            "--data",
            "d.csv",
            "--method",
            "m2",
            "--out",
            "m2.toml",
        ],
        vec![
            "poses", "--robot", "act.toml", "--count", "3", "--seed", "7", "--out", "v3.csv",
        ],
    ] {
        ok(&hexcal(&args, &d));
    }
    // Each validation pose visited four times, numbered by pose_id.
    let text = std::fs::read_to_string(d.join("v3.csv")).unwrap();
    let mut lines: Vec<String> = text
        .lines()
        .filter(|l| l.starts_with('#'))
        .map(String::from)
        .collect();
    let body: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
    lines.push(body[0].to_string());
    for row in &body[1..] {
        for _ in 0..4 {
            lines.push(row.to_string());
        }
    }
    std::fs::write(d.join("v12.csv"), lines.join("\n") + "\n").unwrap();
    ok(&hexcal(
        &[
            "simulate", "--robot", "act.toml", "--poses", "v12.csv", "--seed", "8", "--out",
            "v.csv",
        ],
        &d,
    ));
    let v = std::fs::read_to_string(d.join("v.csv")).unwrap();
    let mut k = 0;
    let with_ids: Vec<String> = v
        .lines()
        .map(|l| {
            if l.starts_with('#') {
                l.to_string()
            } else if l.starts_with("L1") {
                format!("{l},pose_id")
            } else {
                k += 1;
                format!("{l},{}", (k - 1) / 4 + 1)
            }
        })
        .collect();
    std::fs::write(d.join("vid.csv"), with_ids.join("\n") + "\n").unwrap();
    d
}

#[test]
fn statistics_iso_9283_and_default_reidentification() {
    let d = repeated_visits();
    let o = hexcal(
        &[
            "validate",
            "--robot",
            "nom.toml",
            "--calibrated",
            "m2.toml",
            "--data",
            "vid.csv",
            "--report",
            "v.json",
        ],
        &d,
    );
    let out = ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("did not identify the target frames") && err.contains("re-identified"),
        "{err}"
    );
    assert!(
        out.contains("CARRIED OVER") && out.contains("RE-IDENTIFIED"),
        "{out}"
    );
    let r = json(&d, "v.json");
    let re = &r["targets_reidentified"];
    assert_eq!(re["targets"], "re-identified");
    let after = &re["stats_after"];
    for axis in ["x", "y", "z", "norm"] {
        for s in ["mean", "rms", "max", "p95"] {
            assert!(after["position_mm"][axis][s].is_number(), "{axis} {s}");
        }
    }
    // RMS of the norm equals the root of the summed per-axis mean squares.
    let p = &after["position_mm"];
    let sq = |a: &str| p[a]["rms"].as_f64().unwrap().powi(2);
    assert!((sq("norm") - (sq("x") + sq("y") + sq("z"))).abs() < 1e-12 * sq("norm").max(1e-30));
    let iso = after["iso9283"].as_array().unwrap();
    assert_eq!(iso.len(), 3);
    for (k, e) in iso.iter().enumerate() {
        assert_eq!(e["pose_id"], (k + 1) as i64);
        assert_eq!(e["visits"], 4);
        // Re-identified M-II from 24 poses: accuracy within 0.1 mm, and
        // repeatability of the simulated device (5 um points) far smaller.
        assert!(e["ap_position_mm"].as_f64().unwrap() < 0.1, "{e}");
        assert!(e["rp_position_mm"].as_f64().unwrap() < 0.05, "{e}");
    }
    // Carrying over on request: no re-identified section.
    ok(&hexcal(
        &[
            "validate",
            "--robot",
            "nom.toml",
            "--calibrated",
            "m2.toml",
            "--data",
            "vid.csv",
            "--carry-targets",
            "--report",
            "c.json",
        ],
        &d,
    ));
    assert!(json(&d, "c.json")["targets_reidentified"].is_null());
}
