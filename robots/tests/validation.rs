//! Malformed URDF files fail with an error that names the file, the element and the problem.

use virl_robots::{Builtin, Error, Robot};

const GOOD: &str = r#"<?xml version="1.0"?>
<robot name="two_link">
  <link name="base"/>
  <link name="l1">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><geometry><capsule radius="0.05" length="0.3"/></geometry></collision>
  </link>
  <link name="l2"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="2" effort="10"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" velocity="2" effort="10"/>
  </joint>
</robot>
"#;

fn load(text: &str) -> Result<Robot, Error> {
    Robot::from_urdf_str(text, "test.urdf", None)
}

fn expect_err(text: &str, needles: &[&str]) -> Error {
    let err = load(text).expect_err("should be rejected");
    let msg = err.to_string();
    assert!(msg.contains("test.urdf"), "message does not name the file: {msg}");
    for n in needles {
        assert!(msg.contains(n), "message {msg:?} does not mention {n:?}");
    }
    err
}

#[test]
fn good_file_loads() {
    let r = load(GOOD).unwrap();
    assert_eq!(r.dof(), 2);
    assert_eq!(r.links()[r.ee_link()].name, "l2");
    let p = r.ee_in_base(&[0.0, 0.0]).unwrap();
    assert!((p.x - 0.3).abs() < 1e-12 && (p.z - 0.1).abs() < 1e-12);
}

#[test]
fn not_xml_or_truncated() {
    expect_err("this is not xml", &["malformed XML"]);
    expect_err(&GOOD[..GOOD.len() / 2], &["malformed XML"]);
    expect_err("<robt name=\"x\"><link name=\"a\"/></robt>", &["<robot>"]);
}

#[test]
fn bad_numbers() {
    expect_err(&GOOD.replace("xyz=\"0.3 0 0\"", "xyz=\"0.3 x 0\""), &["joint 'j2'", "not a number"]);
    expect_err(&GOOD.replace("xyz=\"0.3 0 0\"", "xyz=\"0.3 0\""), &["joint 'j2'", "3 numbers"]);
    expect_err(&GOOD.replace("xyz=\"0.3 0 0\"", "xyz=\"nan 0 0\""), &["joint 'j2'", "not finite"]);
    expect_err(&GOOD.replace("radius=\"0.05\"", "radius=\"inf\""), &["link 'l1'", "not finite"]);
    expect_err(&GOOD.replace("radius=\"0.05\"", "radius=\"-0.05\""), &["link 'l1'", "> 0"]);
}

#[test]
fn missing_link_does_not_panic() {
    let err = expect_err(&GOOD.replace("<child link=\"l2\"/>", "<child link=\"l9\"/>"), &["joint 'j2'", "'l9'"]);
    assert!(matches!(err, Error::MissingLink { role: "child", .. }));
}

#[test]
fn duplicates_loops_and_roots() {
    expect_err(&GOOD.replace("<link name=\"l2\"/>", "<link name=\"l1\"/>"), &["duplicate link name"]);
    expect_err(&GOOD.replace("name=\"j2\"", "name=\"j1\""), &["duplicate joint name"]);
    // l2 -> base closes a loop (base gets a parent, no root left).
    let looped = GOOD.replace(
        "</robot>",
        "<joint name=\"j3\" type=\"fixed\"><parent link=\"l2\"/><child link=\"base\"/></joint></robot>",
    );
    assert!(matches!(expect_err(&looped, &["loop"]), Error::Loop { .. }));
    let two_roots = GOOD.replace("<link name=\"l2\"/>", "<link name=\"l2\"/><link name=\"stray\"/>");
    assert!(matches!(expect_err(&two_roots, &["stray"]), Error::Roots { .. }));
    expect_err(
        &GOOD.replace("<parent link=\"l1\"/><child link=\"l2\"/>", "<parent link=\"base\"/><child link=\"l1\"/>"),
        &["only one parent"],
    );
}

#[test]
fn limits_and_axes() {
    let err = expect_err(
        &GOOD.replace("lower=\"-1\" upper=\"1\"", "lower=\"1\" upper=\"-1\""),
        &["j1", "lower limit 1 > upper limit -1"],
    );
    assert!(matches!(err, Error::LimitOrder { .. }));
    expect_err(&GOOD.replace("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 0\"/>"), &["joint 'j1'", "zero length"]);
    expect_err(
        &GOOD.replace(
            "velocity=\"2\" effort=\"10\"/>\n  </joint>\n  <joint name=\"j2\"",
            "effort=\"10\"/>\n  </joint>\n  <joint name=\"j2\"",
        ),
        &["joint 'j1'", "velocity"],
    );
    expect_err(
        &GOOD.replace("<limit lower=\"-2\" upper=\"2\" velocity=\"2\" effort=\"10\"/>", ""),
        &["joint 'j2'", "needs a <limit>"],
    );
    expect_err(
        &GOOD.replace(
            "type=\"revolute\">\n    <parent link=\"base\"/>",
            "type=\"floating\">\n    <parent link=\"base\"/>",
        ),
        &["not supported"],
    );
}

#[test]
fn bad_inertials() {
    expect_err(&GOOD.replace("<mass value=\"1\"/>", "<mass value=\"-1\"/>"), &["link 'l1'", "negative"]);
    expect_err(&GOOD.replace("ixx=\"0.01\"", "ixx=\"-0.01\""), &["link 'l1'", "positive semi-definite"]);
    expect_err(&GOOD.replace("ixx=\"0.01\"", "ixx=\"0.5\""), &["link 'l1'", "triangle"]);
}

#[test]
fn missing_mesh_file() {
    let dir = tempfile::tempdir().unwrap();
    let text = GOOD.replace("<capsule radius=\"0.05\" length=\"0.3\"/>", "<mesh filename=\"meshes/l1.stl\"/>");
    let path = dir.path().join("robot.urdf");
    std::fs::write(&path, &text).unwrap();
    let msg = Robot::from_file(&path).unwrap_err().to_string();
    assert!(msg.contains("robot.urdf") && msg.contains("l1.stl") && msg.contains("does not exist"), "{msg}");
    std::fs::create_dir(dir.path().join("meshes")).unwrap();
    std::fs::write(dir.path().join("meshes/l1.stl"), b"solid x\nendsolid x\n").unwrap();
    Robot::from_file(&path).unwrap();
}

#[test]
fn missing_file_is_named() {
    let msg = Robot::from_file("/nonexistent/robot.urdf").unwrap_err().to_string();
    assert!(msg.contains("/nonexistent/robot.urdf"), "{msg}");
}

#[test]
fn builtins_load_and_convert() {
    for b in Builtin::ALL {
        let r = Robot::builtin(b);
        let u = r.to_urdf_rs();
        assert_eq!(u.links.len(), r.links().len());
        assert_eq!(u.joints.len(), r.joints().len());
        // The urdf-rs copy re-parses through our own reader into the same kinematics.
        let text = urdf_rs::write_to_string(&u).unwrap();
        let again = Robot::from_urdf_str(&text, "roundtrip.urdf", None).unwrap();
        let q: Vec<f64> = r.limits().iter().map(|l| 0.3 * l.upper + 0.1 * l.lower).collect();
        let a = r.link_poses(&q).unwrap();
        let b2 = again.link_poses(&q).unwrap();
        for (x, y) in a.iter().zip(&b2) {
            assert!((x.translation.vector - y.translation.vector).norm() < 1e-9);
        }
    }
}

/// Random byte edits of a valid file: every result is Ok or Err, never a panic.
#[test]
fn mutated_files_never_panic() {
    use proptest::prelude::*;
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig::with_cases(300));
    let base = Builtin::Sawyer.urdf_text().as_bytes().to_vec();
    runner
        .run(&(prop::collection::vec((0..base.len(), any::<u8>()), 1..6)), |edits| {
            let mut bytes = base.clone();
            for (i, b) in edits {
                bytes[i] = b;
            }
            let text = String::from_utf8_lossy(&bytes);
            let _ = Robot::from_urdf_str(&text, "mutated.urdf", None);
            Ok(())
        })
        .unwrap();
}
