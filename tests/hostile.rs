//! Hostile input: the parsers and the calibration entry point never panic,
//! and the degenerate cases are reported as errors or as rank deficiency.

mod common;

use hexcal::calib::{calibrate, CalibError, CalibrationOptions, Method};
use hexcal::io::robot_file::{parse_robot, robot_to_toml};
use hexcal::io::table::{parse_dataset, parse_poses, ReadOptions};
use hexcal::kinematics::Kinematics;
use hexcal::robot::example_robot;
use hexcal::sim::NoiseModel;
use proptest::prelude::*;
use std::io::Cursor;

fn csv_text() -> impl Strategy<Value = String> {
    let cell = prop_oneof![
        Just("0".to_string()),
        Just("650.5".to_string()),
        Just("-1e308".to_string()),
        Just("1e308".to_string()),
        Just("NaN".to_string()),
        Just("inf".to_string()),
        Just("".to_string()),
        Just("\"".to_string()),
        Just("#".to_string()),
        "[-+0-9.eE]{0,8}",
        "\\PC{0,6}",
    ];
    let name = prop_oneof![
        Just("L1".to_string()),
        Just("L6".to_string()),
        Just("phi3.2".to_string()),
        Just("x".to_string()),
        Just("rz".to_string()),
        Just("qw".to_string()),
        Just("wx".to_string()),
        Just("# units: m".to_string()),
        "[a-zA-Z0-9.]{0,5}",
    ];
    (
        proptest::collection::vec(name, 0..8),
        proptest::collection::vec(proptest::collection::vec(cell, 0..9), 0..6),
    )
        .prop_map(|(h, rows)| {
            let mut s = h.join(",");
            for r in rows {
                s.push('\n');
                s.push_str(&r.join(","));
            }
            s
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(600))]

    #[test]
    fn csv_parsers_never_panic(text in csv_text()) {
        let o = ReadOptions::default();
        let _ = parse_poses(Cursor::new(text.clone().into_bytes()), "f.csv", &o);
        let _ = parse_dataset(Cursor::new(text.into_bytes()), "f.csv", &o);
    }

    #[test]
    fn csv_parsers_never_panic_on_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
        let o = ReadOptions::default();
        let _ = parse_poses(Cursor::new(bytes.clone()), "f.csv", &o);
        let _ = parse_dataset(Cursor::new(bytes), "f.csv", &o);
    }

    #[test]
    fn robot_parser_never_panics_on_mutations(pos in 0usize..2000, cut in 0usize..40, insert in "\\PC{0,12}") {
        let good = robot_to_toml(&example_robot());
        let mut cs: Vec<char> = good.chars().collect();
        let p = pos.min(cs.len());
        let end = (p + cut).min(cs.len());
        cs.splice(p..end, insert.chars());
        let text: String = cs.into_iter().collect();
        if let Ok(r) = parse_robot(&text, "r.toml") {
            // Whatever parses is usable without panics.
            let kin = Kinematics::new(&r);
            let _ = kin.inverse_checked(&r.workspace.home());
        }
    }

    #[test]
    fn robot_parser_never_panics_on_text(text in "\\PC{0,300}") {
        let _ = parse_robot(&text, "r.toml");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(60))]

    #[test]
    fn calibration_never_panics_on_extreme_readings(scale in prop_oneof![Just(1e308), Just(1e-300), Just(0.0), Just(-1.0), Just(1e6)], which in 0usize..3, method in 0usize..4) {
        let r = example_robot();
        let mut data = common::dataset(&r, &common::poses(&r, 8, 1), &NoiseModel::paper(), 2);
        match which {
            0 => data.legs.as_mut().unwrap()[3][2] *= scale,
            1 => data.encoders.as_mut().unwrap()[2][4][1] = scale,
            _ => data.device.as_mut().unwrap()[5].p[0] = scale,
        }
        let m = [Method::M1, Method::M2, Method::M2Distance, Method::M3][method];
        if let Ok(cal) = calibrate(&r, &data, &CalibrationOptions::new(m)) {
            // A result is never silently wrong: finite values, a reason.
            prop_assert!(cal.parameters.iter().all(|p| p.value.is_finite()));
        }
    }
}

#[test]
fn coincident_legs_are_refused() {
    let mut r = example_robot();
    r.geometry.legs[3].a = r.geometry.legs[1].a;
    let err = parse_robot(&robot_to_toml(&r), "c.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("c.toml:") && err.contains("legs 2 and 4 have the same a point"),
        "{err}"
    );
    let data = common::dataset(
        &example_robot(),
        &common::poses(&example_robot(), 10, 3),
        &NoiseModel::none(),
        4,
    );
    assert!(matches!(
        calibrate(&r, &data, &CalibrationOptions::new(Method::M1)),
        Err(CalibError::Degenerate(_))
    ));
}

#[test]
fn huge_values_give_errors_not_numbers() {
    let mut r = example_robot();
    r.geometry.legs[0].a[0] = 1e308;
    let kin = Kinematics::new(&r);
    assert!(kin.inverse_checked(&r.workspace.home()).is_err());
    let err = parse_robot(&robot_to_toml(&r), "h.toml");
    assert!(
        err.is_ok(),
        "1e308 is a finite number; the robot is then unreachable, not unreadable"
    );
}

#[test]
fn data_at_one_configuration_is_reported_as_rank_deficiency() {
    let r = example_robot();
    let home = r.workspace.home();
    let data = common::dataset(&r, &vec![home; 16], &NoiseModel::paper(), 5);
    let cal = calibrate(&r, &data, &CalibrationOptions::new(Method::M1)).unwrap();
    assert!(
        cal.observability.rank < 42,
        "rank {}",
        cal.observability.rank
    );
    assert!(!cal.start_dependent.is_empty());
    assert!(cal
        .parameters
        .iter()
        .all(|p| p.value.is_finite() && p.std.is_finite()));
    for d in &cal.start_dependent {
        let name = &cal.coordinates[d.coordinate];
        if let Some(p) = cal.parameters.iter().find(|p| &p.name == name) {
            assert_eq!(p.value, p.nominal, "{name} is held at its file value");
        }
    }
}
