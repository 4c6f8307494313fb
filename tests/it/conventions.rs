//! The user's conventions in and out: every combination of units, angle
//! unit, Euler convention and rotation representation round-trips;
//! delimiters, CRLF line numbers, case-insensitive directives, and
//! OptiTrack / Vicon exports read to the right poses.

use hexcal::io::table::{
    parse_dataset, parse_poses, poses_text, AngleUnit, Conventions, EulerConvention, LengthUnit,
    PoseFormat, ReadOptions, RotationFormat,
};
use hexcal::robot::Pose;
use hexcal::rotation::{rx, ry, rz};
use nalgebra::{UnitQuaternion, Vector3};
use std::io::Cursor;

fn read(text: &str, opts: &ReadOptions) -> Result<Vec<Pose>, String> {
    parse_poses(Cursor::new(text.as_bytes().to_vec()), "t.csv", opts)
        .map(|p| p.poses)
        .map_err(|e| e.to_string())
}

fn sample_poses() -> Vec<Pose> {
    vec![
        Pose::from_euler(
            Vector3::new(12.5, -3.0, 610.0),
            Vector3::new(0.2, -0.1, 0.05),
        ),
        Pose::from_euler(
            Vector3::new(-40.0, 25.0, 580.0),
            Vector3::new(-0.3, 0.25, -0.15),
        ),
        Pose::from_euler(Vector3::new(0.0, 0.0, 600.0), Vector3::zeros()),
    ]
}

#[test]
fn every_combination_round_trips_within_the_rounding() {
    let poses = sample_poses();
    let mut n = 0;
    for units in [LengthUnit::Mm, LengthUnit::Cm, LengthUnit::M] {
        for angles in [None, Some(AngleUnit::Deg), Some(AngleUnit::Rad)] {
            for euler in [EulerConvention::Zyx, EulerConvention::XyzFixed] {
                for rotation in [
                    RotationFormat::Euler,
                    RotationFormat::Quaternion,
                    RotationFormat::Rotvec,
                ] {
                    let f = PoseFormat {
                        conventions: Conventions {
                            units,
                            angles,
                            euler,
                        },
                        rotation,
                    };
                    let text = poses_text(&poses, &f);
                    let back = read(&text, &ReadOptions::default()).unwrap();
                    // The same file with the same options given explicitly.
                    let explicit = ReadOptions {
                        units: Some(units),
                        angles,
                        euler: Some(euler),
                        ..ReadOptions::default()
                    };
                    let again = read(&text, &explicit).unwrap();
                    for ((p, q), r) in poses.iter().zip(&back).zip(&again) {
                        let (dp, dr) = p.distance(q);
                        // Cells are rounded to 1e-9 in the file's unit.
                        assert!(
                            dp < 2e-9 * units.to_mm() && dr < 3e-9,
                            "{f:?}: {dp} {dr}\n{text}"
                        );
                        assert_eq!(q.p, r.p);
                    }
                    n += 1;
                }
            }
        }
    }
    assert_eq!(n, 54);
}

#[test]
fn pi_convention_columns_u_v_w() {
    // R = Rx(U) Ry(V) Rz(W), angles in degrees.
    let (u, v, w) = (10.0f64, -5.0f64, 30.0f64);
    let want = rx(u.to_radians()) * ry(v.to_radians()) * rz(w.to_radians());
    let p = read("X,Y,Z,U,V,W\n1,2,600,10,-5,30\n", &ReadOptions::default()).unwrap();
    assert!((p[0].r - want).norm() < 1e-15);
    let by_comment = read(
        "# euler: xyz-fixed\nx,y,z,rz,ry,rx\n1,2,600,30,-5,10\n",
        &ReadOptions::default(),
    )
    .unwrap();
    assert!((by_comment[0].r - want).norm() < 1e-15);
    let clash = read(
        "x,y,z,u,v,w\n1,2,600,10,-5,30\n",
        &ReadOptions {
            euler: Some(EulerConvention::Zyx),
            ..ReadOptions::default()
        },
    )
    .unwrap_err();
    assert!(
        clash.contains("columns u, v, w") && clash.contains("--euler says zyx"),
        "{clash}"
    );
}

#[test]
fn directives_are_case_insensitive_and_say_their_units_in_words() {
    let mm = read("x,y,z,rz,ry,rx\n10,20,600,0,0,0\n", &ReadOptions::default()).unwrap();
    for head in ["# Units: m", "# UNITS = M", "#units:metres"] {
        let p = read(
            &format!("{head}\nx,y,z,rz,ry,rx\n0.01,0.02,0.6,0,0,0\n"),
            &ReadOptions::default(),
        )
        .unwrap();
        assert!((p[0].p - mm[0].p).norm() < 1e-12, "{head}");
    }
    let clash = read(
        "# units: m\nx,y,z,rz,ry,rx\n0.01,0.02,0.6,0,0,0\n",
        &ReadOptions::units(LengthUnit::Mm),
    )
    .unwrap_err();
    assert!(
        clash.contains("metres") && clash.contains("--units says millimetres"),
        "{clash}"
    );
    let rad = read(
        "# angles: rad\nx,y,z,rz,ry,rx\n0,0,600,0.1,0,0\n",
        &ReadOptions::default(),
    )
    .unwrap();
    assert!((rad[0].r - rz(0.1)).norm() < 1e-15);
    // A comment that is prose is not a directive.
    assert!(read(
        "# units of the legs are sensor units\nx,y,z,rz,ry,rx\n0,0,600,0,0,0\n",
        &ReadOptions::default()
    )
    .is_ok());
}

#[test]
fn tab_and_semicolon_delimiters_and_crlf_line_numbers() {
    let comma = read("x,y,z,rz,ry,rx\n1,2,600,3,4,5\n", &ReadOptions::default()).unwrap();
    for text in [
        "x\ty\tz\trz\try\trx\n1\t2\t600\t3\t4\t5\n",
        "x;y;z;rz;ry;rx\r\n1;2;600;3;4;5\r\n",
    ] {
        let p = read(text, &ReadOptions::default()).unwrap();
        assert_eq!(p[0].p, comma[0].p);
        assert!((p[0].r - comma[0].r).norm() < 1e-15);
    }
    // The bad cell is on line 4 of a CRLF file (comment, header, good row).
    let err = read(
        "# c\r\nx,y,z,rz,ry,rx\r\n1,2,600,3,4,5\r\n1,2,abc,3,4,5\r\n",
        &ReadOptions::default(),
    )
    .unwrap_err();
    assert!(err.starts_with("t.csv:4:3:"), "{err}");
    let lf = read(
        "# c\nx,y,z,rz,ry,rx\n1,2,600,3,4,5\n1,2,abc,3,4,5\n",
        &ReadOptions::default(),
    )
    .unwrap_err();
    assert_eq!(err, lf);
}

#[test]
fn wrong_separators_are_named() {
    let one = read("x y z rz ry rx\n1 2 600 3 4 5\n", &ReadOptions::default()).unwrap_err();
    assert!(
        one.contains("one column") && one.contains("commas, tabs or semicolons"),
        "{one}"
    );
    // A decimal comma in a tab-delimited file is a number error naming
    // the cell and the option, not a silent misreading.
    let dec = read(
        "x\ty\tz\trz\try\trx\n1,5\t2\t600\t3\t4\t5\n",
        &ReadOptions::default(),
    )
    .unwrap_err();
    assert!(
        dec.contains("t.csv:2:1:") && dec.contains("'1,5'") && dec.contains("--decimal comma"),
        "{dec}"
    );
}

#[test]
fn decimal_commas_are_read_in_semicolon_files_and_on_request() {
    // Detected with ';' between fields (a point is read there as well);
    // asked for with --decimal comma in a tab-delimited file.
    let semi = parse_poses(
        &b"x;y;z;rz;ry;rx\n1,5;2.25;600;3;4;5\n"[..],
        "t.csv",
        &ReadOptions::default(),
    )
    .unwrap();
    assert_eq!(semi.poses[0].p, nalgebra::Vector3::new(1.5, 2.25, 600.0));
    let tab = parse_poses(
        &b"x\ty\tz\trz\try\trx\n-0,125\t2\t600\t3\t4\t5\n"[..],
        "t.csv",
        &ReadOptions {
            decimal: Some(hexcal::io::table::DecimalMark::Comma),
            ..ReadOptions::default()
        },
    )
    .unwrap();
    assert_eq!(tab.poses[0].p.x, -0.125);
    let comma = parse_poses(
        &b"x,y,z,rz,ry,rx\n1,2,600,3,4,5\n"[..],
        "t.csv",
        &ReadOptions {
            decimal: Some(hexcal::io::table::DecimalMark::Comma),
            ..ReadOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(comma.contains("comma-delimited"), "{comma}");
}

#[test]
fn missing_rotation_names_every_representation() {
    let none = read("x,y,z\n0,0,600\n", &ReadOptions::default()).unwrap_err();
    for r in ["rz,ry,rx", "u,v,w", "qw,qx,qy,qz", "wx,wy,wz"] {
        assert!(none.contains(r), "{none}");
    }
    let part = read("x,y,z,qx,qy,qz\n0,0,600,0,0,0\n", &ReadOptions::default()).unwrap_err();
    assert!(part.contains("qw missing"), "{part}");
}

/// An OptiTrack Motive 1.23 export with two rigid bodies and markers.
fn optitrack(rotation: &str, units: &str, q: &UnitQuaternion<f64>, p: &Vector3<f64>) -> String {
    format!(
        "Format Version,1.23,Take Name,cal,Capture Frame Rate,120,Export Frame Rate,120,Rotation Type,{rotation},Length Units,{units},Coordinate Space,Global\n\
         \n\
         ,Type,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Marker,Marker,Marker,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body\n\
         ,Name,Platform,Platform,Platform,Platform,Platform,Platform,Platform,Platform,Platform,Platform:M1,Platform:M1,Platform:M1,Wand,Wand,Wand,Wand,Wand,Wand,Wand\n\
         ,ID,1,1,1,1,1,1,1,1,1,\"2,1\",\"2,1\",\"2,1\",3,3,3,3,3,3,3\n\
         ,,Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Mean Marker Error,Marker Quality,Position,Position,Position,Rotation,Rotation,Rotation,Rotation,Position,Position,Position\n\
         Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,,,X,Y,Z,X,Y,Z,W,X,Y,Z\n\
         0,0.000000,{},{},{},{},{},{},{},0.0001,1,0.1,0.2,0.3,0,0,0,1,9,9,9\n",
        q.i, q.j, q.k, q.w, p[0], p[1], p[2]
    )
}

#[test]
fn optitrack_export_quaternion_xyzw_in_metres() {
    let truth = sample_poses()[1];
    let q = UnitQuaternion::from_matrix(&truth.r);
    let text = optitrack("Quaternion", "Meters", &q, &(truth.p / 1000.0));
    let several = read(&text, &ReadOptions::default()).unwrap_err();
    assert!(
        several.contains("'Platform', 'Wand'") && several.contains("--body"),
        "{several}"
    );
    let opts = ReadOptions {
        body: Some("Platform".into()),
        ..ReadOptions::default()
    };
    let p = read(&text, &opts).unwrap();
    let (dp, dr) = p[0].distance(&truth);
    assert!(dp < 1e-9 && dr < 1e-12, "{dp} {dr}");
    // The marker is a target point in mm.
    let d = parse_dataset(Cursor::new(text.clone().into_bytes()), "t.csv", &opts).unwrap();
    assert_eq!(d.point_count, 1);
    assert!((d.points.as_ref().unwrap()[0] - Vector3::new(100.0, 200.0, 300.0)).norm() < 1e-9);
    let euler = read(&optitrack("XYZ", "Meters", &q, &truth.p), &opts).unwrap_err();
    assert!(euler.contains("Rotation Type 'Quaternion'"), "{euler}");
    let mm = read(&optitrack("Quaternion", "Millimeters", &q, &truth.p), &opts).unwrap();
    assert!((mm[0].p - truth.p).norm() < 1e-9);
}

#[test]
fn vicon_segments_helical_degrees_and_trajectories() {
    let truth = sample_poses()[0];
    let w = hexcal::rotation::log_so3(&truth.r).map(f64::to_degrees);
    let text = format!(
        "Segments\n100\n,,Hexapod:Platform,,,,,\nFrame,Sub Frame,RX,RY,RZ,TX,TY,TZ\n,,deg,deg,deg,mm,mm,mm\n1,0,{},{},{},{},{},{}\n\nTrajectories\n100\n",
        w[0], w[1], w[2], truth.p[0], truth.p[1], truth.p[2]
    );
    let pf = parse_poses(
        Cursor::new(text.into_bytes()),
        "v.csv",
        &ReadOptions::default(),
    )
    .unwrap();
    let (dp, dr) = pf.poses[0].distance(&truth);
    assert!(dp < 1e-9 && dr < 1e-12, "{dp} {dr}");
    assert!(
        pf.warnings.iter().any(|w| w.contains("other sections")),
        "{:?}",
        pf.warnings
    );
    let traj = "Trajectories\n100\n,,Hexapod:T1,,,Hexapod:T2,,,\nFrame,Sub Frame,X,Y,Z,X,Y,Z,L1\n,,m,m,m,m,m,m,\n1,0,0.1,0.2,0.3,0.4,0.5,0.6,612.5\n";
    let d = parse_dataset(
        Cursor::new(traj.as_bytes().to_vec()),
        "v.csv",
        &ReadOptions::default(),
    )
    .unwrap();
    assert_eq!(d.point_count, 2);
    assert!((d.points.as_ref().unwrap()[1] - Vector3::new(400.0, 500.0, 600.0)).norm() < 1e-9);
    assert_eq!(d.legs.as_ref().unwrap()[0][0], 612.5);
}

#[test]
fn empty_cells_of_occluded_frames_are_errors_with_their_place() {
    let err = read("x,y,z,rz,ry,rx\n1,2,,0,0,0\n", &ReadOptions::default()).unwrap_err();
    assert!(
        err.starts_with("t.csv:2:3:") && err.contains("empty cell"),
        "{err}"
    );
}

/// The parallel reader of large files gives the sequential reader's data
/// and errors, CRLF, comments and blank lines included.
#[test]
fn parallel_and_sequential_readers_agree() {
    use hexcal::io::table::parse_dataset_bytes;
    let mut text = String::from("# a comment\r\nL1,L2,L3,L4,L5,L6,x,y,z,qw,qx,qy,qz,pose_id\r\n");
    for k in 0..5000 {
        let f = k as f64;
        text += &format!(
            "{},{},{},{},{},{},{},{},{},1,0,0,0,{}\r\n",
            600.0 + f * 1e-3,
            601.5,
            602.25,
            603.0,
            604.0,
            605.0 + f,
            f * 0.1,
            -f,
            600.0,
            k / 10
        );
        if k % 997 == 0 {
            text += "# a comment between rows\r\n\r\n";
        }
    }
    let o = ReadOptions::default();
    let seq = parse_dataset(text.as_bytes(), "t.csv", &o).unwrap();
    let par = parse_dataset_bytes(text.as_bytes(), "t.csv", &o).unwrap();
    assert_eq!(seq.len(), 5000);
    assert_eq!(seq.lines, par.lines);
    assert_eq!(seq.legs, par.legs);
    assert_eq!(seq.pose_id, par.pose_id);
    assert_eq!(
        seq.device.as_ref().unwrap()[4321].p,
        par.device.as_ref().unwrap()[4321].p
    );
    // The same first error, with its line.
    let bad = text
        .replacen("604,4009,", "604,xyz,", 1)
        .replacen(",604,605,", ",604,abc,", 1);
    let e1 = parse_dataset(bad.as_bytes(), "t.csv", &o)
        .unwrap_err()
        .to_string();
    let e2 = parse_dataset_bytes(bad.as_bytes(), "t.csv", &o)
        .unwrap_err()
        .to_string();
    assert_eq!(e1, e2);
    assert!(e1.contains("'abc'"), "{e1}");
}
