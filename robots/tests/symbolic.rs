//! The shipped symbolic maps load, move the robots the way the human moves, and a bad map file is
//! an error that names the file, the entry and the field.

use virl_robots::symbolic::{HumanAngle, SymbolicMap};
use virl_robots::{Builtin, Robot};

fn robot(b: Builtin) -> Robot {
    Robot::builtin(b).with_ee_link(b.tcp_link()).unwrap()
}

fn tcp(r: &Robot, map: &SymbolicMap, human: [f64; 4]) -> [f64; 3] {
    let q = map.configuration(&human);
    r.check_limits(&q).unwrap();
    let p = r.ee_in_base(&q).unwrap();
    [p.x, p.y, p.z]
}

#[test]
fn shipped_maps_load_and_follow_the_human() {
    let expected = [
        (Builtin::Sawyer, ["right_j0", "right_j1", "right_j3", "right_j5"]),
        (Builtin::LbrIisy, ["joint_1", "joint_2", "joint_3", "joint_5"]),
    ];
    for (b, names) in expected {
        let r = robot(b);
        let map = SymbolicMap::builtin(&r).unwrap();
        assert_eq!(map.mapped_names(), names);
        assert_eq!(map.fixed.len(), r.dof());
        // A forward reach: arm raised 60°, elbow bent 30°, wrist straight.
        let reach = [0.0, 1.05, 0.5, 0.0];
        let base = tcp(&r, &map, reach);
        // Turning to the left (positive yaw) takes the hand to +y.
        let left = tcp(&r, &map, [0.4, 1.05, 0.5, 0.0]);
        assert!(left[1] > base[1] + 0.1, "{}: yaw left {left:?} vs {base:?}", r.name());
        // Raising the upper arm raises the hand.
        let up = tcp(&r, &map, [0.0, 1.45, 0.5, 0.0]);
        assert!(up[2] > base[2] + 0.1, "{}: elevation {up:?} vs {base:?}", r.name());
        // Bending the elbow (forearm up) raises the hand too.
        let bent = tcp(&r, &map, [0.0, 1.05, 0.9, 0.0]);
        assert!(bent[2] > base[2] + 0.03, "{}: flexion {bent:?} vs {base:?}", r.name());
        // Flexing the wrist (palm down) lowers the tool.
        let flexed = tcp(&r, &map, [0.0, 1.05, 0.5, 0.6]);
        assert!(flexed[2] < base[2] - 0.02, "{}: wrist {flexed:?} vs {base:?}", r.name());
        // Beyond the limits the map clamps.
        let q = map.configuration(&[0.0, -3.0, 0.0, 0.0]);
        r.check_limits(&q).unwrap();
        assert_eq!(map.mapped(&reach).len(), 4);
        assert_eq!(map.with_mapped(&map.mapped(&reach)), map.configuration(&reach));
    }
}

fn sawyer_text() -> String {
    virl_robots::symbolic::builtin_map_text("sawyer").unwrap().0.to_string()
}

fn load(text: &str) -> String {
    SymbolicMap::from_toml_str(text, "maps/bad.toml", &robot(Builtin::Sawyer)).unwrap_err().to_string()
}

#[test]
fn bad_maps_name_the_file_entry_and_field() {
    let base = sawyer_text();
    let cases: Vec<(String, &str)> = vec![
        (base.replacen("human = \"elbow_flexion\"", "human = \"knee_bend\"", 1), "entry 3 (joint 'right_j3'): human"),
        (base.replacen("sign = -1.0", "sign = 0.5", 1), "entry 2 (joint 'right_j1'): sign"),
        (base.replacen("joint = \"right_j5\"", "joint = \"right_j1\"", 1), "entry 4 (joint 'right_j1'): joint"),
        (base.replacen("joint = \"right_j5\"", "joint = \"head_pan\"", 1), "entry 4 (joint 'head_pan'): joint"),
        (base.replacen("right_j2 = 0.0", "right_j2 = 9.0", 1), "fixed: right_j2"),
        (base.replacen("right_j2 = 0.0", "", 1), "joint 'right_j2' is neither mapped nor fixed"),
        (base.replacen("right_j2 = 0.0", "right_j2 = 0.0\nright_j0 = 0.0", 1), "fixed: right_j0"),
        (base.replacen("robot = \"sawyer\"", "robot = \"lbr_iisy\"", 1), "robot: 'lbr_iisy'"),
        (base.replacen("scale = 1.0", "scale = -2.0", 1), "entry 1 (joint 'right_j0'): scale"),
        (base.replacen("clamp = true", "clamp = \"yes\"", 1), "entry 1 (joint 'right_j0'): clamp"),
        (base.replacen("clamp = true", "clamp = true\ngain = 2.0", 1), "entry 1 (joint 'right_j0'): gain"),
        (base.replacen("human = \"wrist_flexion\"", "human = \"hip_yaw\"", 1), "entry 4 (joint 'right_j5'): human"),
        (base.replacen("offset = 0.0", "offset = \"zero\"", 1), "entry 1 (joint 'right_j0'): offset"),
        ("robot = ".to_string(), "maps/bad.toml: file: not a map file"),
        (base.replacen("right_j5 = -1.0", "right_j2 = -1.0", 1), "tool_pitch: coefficients: right_j2"),
        (base.replacen("right_j5 = -1.0", "right_j5 = \"down\"", 1), "tool_pitch: coefficients: right_j5"),
        (base.replacen("[tool_pitch]\noffset = 0.0", "[tool_pitch]\noffset = nan", 1), "tool_pitch: offset"),
        (
            base.replacen("right_j1 = -1.0", "right_j1 = 0.0", 1)
                .replacen("right_j3 = -1.0", "right_j3 = 0.0", 1)
                .replacen("right_j5 = -1.0", "right_j5 = 0.0", 1),
            "tool_pitch: coefficients: at least one",
        ),
    ];
    for (text, want) in cases {
        let e = load(&text);
        assert!(e.starts_with("maps/bad.toml: "), "{e}");
        assert!(e.contains(want), "expected '{want}' in: {e}");
    }
    // Dropping a whole entry names the human angle left unmapped.
    let cut = base.find("[[entry]]\nhuman = \"wrist_flexion\"").unwrap();
    let e = load(&base[..cut]);
    assert!(e.contains("no entry maps 'wrist_flexion'"), "{e}");
    assert_eq!(HumanAngle::from_name("shoulder_elevation"), Some(HumanAngle::ShoulderElevation));
}

#[test]
fn map_files_are_read_from_disk_with_their_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sawyer.toml");
    std::fs::write(&path, sawyer_text()).unwrap();
    let r = robot(Builtin::Sawyer);
    let map = SymbolicMap::from_file(&path, &r).unwrap();
    assert_eq!(map.source, path.display().to_string());
    let e = SymbolicMap::from_file(&dir.path().join("missing.toml"), &r).unwrap_err().to_string();
    assert!(e.contains("missing.toml"), "{e}");
}

#[test]
fn the_tool_pitch_relation_matches_the_forward_kinematics() {
    // A fixed LCG: the test needs spread, not statistics.
    let mut state = 7u64;
    let mut uniform = |lo: f64, hi: f64| {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64)
    };
    for b in [Builtin::Sawyer, Builtin::LbrIisy] {
        let r = robot(b);
        let map = SymbolicMap::builtin(&r).unwrap();
        let tp = map.tool_pitch.clone().expect("the shipped maps state the tool pitch");
        let limits = map.mapped_limits();
        for _ in 0..200 {
            let theta: [f64; 4] = std::array::from_fn(|k| uniform(limits[k].0, limits[k].1));
            let q = map.with_mapped(&theta);
            let poses = r.link_poses(&q).unwrap();
            let z = (poses[r.base_link()].inverse() * poses[r.ee_link()]).rotation * nalgebra::Vector3::z();
            let pitch = tp.pitch(&theta);
            // The z axis' elevation: its vertical part is sin(pitch), its horizontal part |cos(pitch)| (to
            // 1e-4: the URDFs' rounded angles leave the Sawyer's pitch axes parallel to about 1e-5).
            assert!((z.z - pitch.sin()).abs() < 1e-4, "{}: {theta:?}: z {z:?}, pitch {pitch}", r.name());
            assert!((z.xy().norm() - pitch.cos().abs()).abs() < 1e-4, "{}: {theta:?}", r.name());
        }
        // A wrong sign fails the check somewhere (the test can fail).
        let wrong = virl_robots::symbolic::ToolPitch { coefficients: tp.coefficients.map(|c| -c), ..tp };
        let theta = [0.3, 0.4, 0.5, 0.6];
        let poses = r.link_poses(&map.with_mapped(&theta)).unwrap();
        let z = (poses[r.base_link()].inverse() * poses[r.ee_link()]).rotation * nalgebra::Vector3::z();
        assert!((z.z - wrong.pitch(&theta).sin()).abs() > 0.1);
    }
}
