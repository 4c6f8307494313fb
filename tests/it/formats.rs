//! Pose formats: Euler angles, unit quaternions (either sign), rotation
//! vectors; positions in mm or m.

use hexcal::io::table::{parse_dataset, parse_poses, LengthUnit, ReadOptions};
use hexcal::robot::Pose;
use hexcal::rotation::log_so3;
use nalgebra::{UnitQuaternion, Vector3};
use std::io::Cursor;

fn poses(text: &str, opts: &ReadOptions) -> Result<Vec<Pose>, String> {
    parse_poses(Cursor::new(text.as_bytes().to_vec()), "t.csv", opts)
        .map(|p| p.poses)
        .map_err(|e| e.to_string())
}

fn reference() -> Pose {
    Pose::from_euler(
        Vector3::new(12.5, -3.0, 610.0),
        Vector3::new(0.2, -0.1, 0.05),
    )
}

#[test]
fn quaternion_and_rotation_vector_give_the_euler_pose() {
    let r = reference();
    let e = r.to_file_row();
    let q = UnitQuaternion::from_matrix(&r.r);
    let w = log_so3(&r.r);
    let d = ReadOptions::default();
    let from_euler = poses(
        &format!(
            "x,y,z,rz,ry,rx\n{},{},{},{},{},{}\n",
            e[0], e[1], e[2], e[3], e[4], e[5]
        ),
        &d,
    )
    .unwrap();
    let from_q = poses(
        &format!(
            "x,y,z,qw,qx,qy,qz\n12.5,-3,610,{},{},{},{}\n",
            q.w, q.i, q.j, q.k
        ),
        &d,
    )
    .unwrap();
    let from_neg_q = poses(
        &format!(
            "qx,qy,qz,qw,x,y,z\n{},{},{},{},12.5,-3,610\n",
            -q.i, -q.j, -q.k, -q.w
        ),
        &d,
    )
    .unwrap();
    let from_w = poses(
        &format!("x,y,z,wx,wy,wz\n12.5,-3,610,{},{},{}\n", w[0], w[1], w[2]),
        &d,
    )
    .unwrap();
    for p in [&from_euler[0], &from_q[0], &from_neg_q[0], &from_w[0]] {
        let (dp, dr) = p.distance(&r);
        assert!(dp < 1e-12 && dr < 1e-12, "{dp} {dr}");
    }
}

#[test]
fn non_unit_quaternion_is_rejected_with_its_line() {
    let d = ReadOptions::default();
    let ok = poses("x,y,z,qw,qx,qy,qz\n0,0,600,1.0000005,0,0,0\n", &d);
    assert!(ok.is_ok(), "within 1e-6 is accepted: {ok:?}");
    let err = poses(
        "x,y,z,qw,qx,qy,qz\n0,0,600,1,0,0,0\n0,0,600,1.00001,0,0,0\n",
        &d,
    )
    .unwrap_err();
    assert!(
        err.contains("t.csv:3:") && err.contains("norm 1.00001"),
        "{err}"
    );
}

#[test]
fn metres_by_option_or_header_comment() {
    let mm = poses("x,y,z,rz,ry,rx\n10,20,600,0,0,0\n", &ReadOptions::default()).unwrap();
    let by_option = poses(
        "x,y,z,rz,ry,rx\n0.01,0.02,0.6,0,0,0\n",
        &ReadOptions::units(LengthUnit::M),
    )
    .unwrap();
    let by_comment = poses(
        "# units: m\nx,y,z,rz,ry,rx\n0.01,0.02,0.6,0,0,0\n",
        &ReadOptions::default(),
    )
    .unwrap();
    for p in [&by_option[0], &by_comment[0]] {
        assert!((p.p - mm[0].p).norm() < 1e-12);
    }
    let clash = poses(
        "# units: m\nx,y,z,rz,ry,rx\n0.01,0.02,0.6,0,0,0\n",
        &ReadOptions::units(LengthUnit::Mm),
    )
    .unwrap_err();
    assert!(
        clash.contains("t.csv:1:") && clash.contains("--units"),
        "{clash}"
    );
    let unknown = poses(
        "# units: inch\nx,y,z,rz,ry,rx\n1,2,3,0,0,0\n",
        &ReadOptions::default(),
    )
    .unwrap_err();
    assert!(unknown.contains("unknown units 'inch'"), "{unknown}");
    let huge = poses(
        "x,y,z,rz,ry,rx\n1e308,0,0,0,0,0\n",
        &ReadOptions::units(LengthUnit::M),
    )
    .unwrap_err();
    assert!(
        huge.contains("t.csv:2:") && huge.contains("out of range"),
        "{huge}"
    );
}

#[test]
fn rotation_columns_must_be_one_complete_representation() {
    let d = ReadOptions::default();
    let two = poses("x,y,z,rz,ry,rx,qw,qx,qy,qz\n0,0,600,0,0,0,1,0,0,0\n", &d).unwrap_err();
    assert!(two.contains("more than one rotation"), "{two}");
    let part = poses("x,y,z,qw,qx,qy\n0,0,600,1,0,0\n", &d).unwrap_err();
    assert!(part.contains("qz missing"), "{part}");
    let none = poses("x,y,z\n0,0,600\n", &d).unwrap_err();
    assert!(none.contains("lacks a rotation"), "{none}");
}

#[test]
fn device_quaternion_columns_satisfy_the_device_group() {
    let r = reference();
    let q = UnitQuaternion::from_matrix(&r.r);
    let text = format!(
        "L1,L2,L3,L4,L5,L6,x,y,z,qw,qx,qy,qz\n1,2,3,4,5,6,12.5,-3,610,{},{},{},{}\n",
        q.w, q.i, q.j, q.k
    );
    let d = parse_dataset(
        Cursor::new(text.into_bytes()),
        "d.csv",
        &ReadOptions::default(),
    )
    .unwrap();
    d.require(
        &[
            hexcal::io::table::Group::Legs,
            hexcal::io::table::Group::Device,
        ],
        "m1",
    )
    .unwrap();
    let (dp, dr) = d.device.as_ref().unwrap()[0].distance(&r);
    assert!(dp < 1e-12 && dr < 1e-12);
}
