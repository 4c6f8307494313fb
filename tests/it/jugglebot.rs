//! The real-data example: `examples/jugglebot/run.sh` calibrates the
//! Jugglebot platform and validates on its held-out session. Held-out leg
//! RMS with re-identified target frames below 0.35 mm; carried over, the
//! value is reported in mm (about 0.98 mm, not 0.014 motor revolutions).

use std::process::Command;

#[test]
fn jugglebot_example_meets_its_figures() {
    let root = env!("CARGO_MANIFEST_DIR");
    let out = std::env::temp_dir().join(format!("hexcal-jugglebot-{}", std::process::id()));
    let o = Command::new("bash")
        .arg(format!("{root}/examples/jugglebot/run.sh"))
        .arg(&out)
        .env("HEXCAL", env!("CARGO_BIN_EXE_hexcal"))
        .output()
        .expect("run bash");
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("validation.json")).unwrap())
            .unwrap();
    let re = v["targets_reidentified"]["leg_rms_after_mm"]
        .as_f64()
        .unwrap();
    let carried = v["carried_over"]["leg_rms_after_mm"].as_f64().unwrap();
    assert!(re < 0.35, "{re}");
    assert!((carried - 0.98).abs() < 0.01, "carried over {carried} mm");
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("calibration.json")).unwrap())
            .unwrap();
    assert_eq!(c["rank"], 48);
    assert!((c["rms_residual_mm"].as_f64().unwrap() - 0.41).abs() < 0.005);
    assert!(
        c["warnings"].as_array().unwrap().is_empty(),
        "{}",
        c["warnings"]
    );
    // The committed robot file is the one the script builds.
    assert_eq!(
        std::fs::read_to_string(out.join("jugglebot.toml")).unwrap(),
        std::fs::read_to_string(format!("{root}/examples/jugglebot/jugglebot.toml")).unwrap()
    );
}
