//! Hostile input: the parsers and the calibration entry point never panic,
//! and the degenerate cases are reported as errors or as rank deficiency.

use crate::common;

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
        let _ = parse_robot(&text, "r.toml");
    }

    #[test]
    fn robot_parser_never_panics_on_text(text in "\\PC{0,300}") {
        let _ = parse_robot(&text, "r.toml");
    }
}

/// Every combination of an extreme value (five), a corrupted reading (a
/// leg, an encoder, the device) and a method (four): 60 calibrations. None
/// panics; each either refuses with an error or returns finite values, and
/// a result from data the method reads is never trusted (a gate warns).
#[test]
fn extreme_readings_are_refused_or_flagged() {
    let r = example_robot();
    let clean = common::dataset(&r, &common::poses(&r, 8, 1), &NoiseModel::paper(), 2);
    let (mut refused, mut flagged, mut unused) = (0, 0, 0);
    for scale in [1e308, 1e-300, 0.0, -1.0, 1e6] {
        for which in 0..3 {
            for (mi, m) in [Method::M1, Method::M2, Method::M2Distance, Method::M3]
                .into_iter()
                .enumerate()
            {
                let mut data = clean.clone();
                match which {
                    0 => data.legs.as_mut().unwrap()[3][2] *= scale,
                    1 => data.encoders.as_mut().unwrap()[2][4][1] = scale,
                    _ => data.device.as_mut().unwrap()[5].p[0] = scale,
                }
                // M-I reads no encoder; M-II and m2-distance no device.
                let reads = match which {
                    0 => true,
                    1 => mi != 0,
                    _ => mi == 0 || mi == 3,
                };
                match calibrate(&r, &data, &CalibrationOptions::new(m)) {
                    Err(_) => refused += 1,
                    Ok(cal) => {
                        assert!(cal.parameters.iter().all(|p| p.value.is_finite()));
                        if !reads {
                            unused += 1;
                        } else {
                            assert!(
                                !cal.warnings.is_empty(),
                                "{m:?}, reading {which} = {scale}: a result without a warning"
                            );
                            flagged += 1;
                        }
                    }
                }
            }
        }
    }
    // 15 runs corrupt a reading the method ignores (an encoder for M-I, the
    // device for M-II and m2-distance: 5 x (1 + 2)).
    assert_eq!(unused, 15);
    // Of the other 45, ten give non-finite residuals at the start and are
    // refused (1e308 on a leg or the device); 35 run and are flagged.
    assert_eq!((refused, flagged), (10, 35));
}

/// A comment and a blank line inserted before every line of a robot file:
/// every one of the variants parses to the same robot, which is usable.
#[test]
fn comments_and_blank_lines_anywhere_parse_to_the_same_robot() {
    let good = robot_to_toml(&example_robot());
    let robot = parse_robot(&good, "r.toml").unwrap();
    let lines: Vec<&str> = good.lines().collect();
    let mut parsed = 0;
    for k in 0..=lines.len() {
        let mut v = lines.clone();
        v.insert(k, "# a comment");
        v.insert(k, "");
        let r = parse_robot(&v.join("\n"), "r.toml").unwrap();
        assert_eq!(r.geometry, robot.geometry, "variant {k}");
        assert!(Kinematics::new(&r)
            .inverse_checked(&r.workspace.home())
            .is_ok());
        parsed += 1;
    }
    assert_eq!(parsed, lines.len() + 1);
}

/// The first number of every line that has one, replaced by `nan`, by
/// `inf` and by a word: every variant is refused with its line.
#[test]
fn every_number_replaced_by_nan_inf_or_a_word_is_an_error_at_its_line() {
    let good = robot_to_toml(&example_robot());
    let lines: Vec<&str> = good.lines().collect();
    let number = |l: &str| {
        let b = l.as_bytes();
        (0..b.len()).find(|&i| {
            (b[i].is_ascii_digit() || b[i] == b'-')
                && (i == 0 || matches!(b[i - 1], b' ' | b'[' | b','))
                && l[..i].contains('=')
                && !l.contains('"')
        })
    };
    let mut refused = 0;
    let mut candidates = 0;
    for (k, line) in lines.iter().enumerate() {
        let Some(start) = number(line) else { continue };
        let end = line[start..]
            .find([',', ']', ' '])
            .map_or(line.len(), |e| start + e);
        for bad in ["nan", "inf", "\"x\""] {
            candidates += 1;
            let mut v = lines.clone();
            let replaced = format!("{}{bad}{}", &line[..start], &line[end..]);
            v[k] = &replaced;
            let err = parse_robot(&v.join("\n"), "r.toml")
                .unwrap_err()
                .to_string();
            assert!(
                err.starts_with(&format!("r.toml:{}:", k + 1)),
                "{replaced}: {err}"
            );
            refused += 1;
        }
    }
    assert!(candidates > 100, "{candidates}");
    assert_eq!(refused, candidates);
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
    // 1e308 is a finite number, but no leg length is: the design cannot
    // work, and the file says which leg.
    let err = parse_robot(&robot_to_toml(&r), "h.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("h.toml") && err.contains("leg 1 has no finite length at home"),
        "{err}"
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
    assert!(
        cal.warnings
            .iter()
            .any(|w| w.gate == hexcal::calib::verdict::Gate::RankDeficient),
        "{:?}",
        cal.warnings
    );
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
