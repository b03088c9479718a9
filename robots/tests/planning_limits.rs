//! The planning-limits files: the shipped ones load, and a bad file is an error naming the file,
//! the joint and the field.

use virl_robots::planning_limits::{PlanningLimits, builtin_limits_text};
use virl_robots::{Builtin, Robot};

#[test]
fn the_shipped_limits_load_and_stay_within_the_urdf() {
    for b in [Builtin::Sawyer, Builtin::LbrIisy] {
        let robot = Robot::builtin(b);
        let name = robot.name().to_string();
        let l = PlanningLimits::builtin(&robot).unwrap();
        assert_eq!((l.velocity.len(), l.acceleration.len()), (robot.dof(), robot.dof()), "{name}");
        for (v, hw) in l.velocity.iter().zip(robot.limits()) {
            assert!(*v > 0.0 && *v <= hw.velocity * (1.0 + 1e-9), "{name}: {v} against {}", hw.velocity);
        }
    }
    // The Sawyer's MoveIt configuration is slower than its hardware: 0.75 rad/s for the base yaw
    // (URDF 1.74), 2 rad/s² for every joint.
    let l = PlanningLimits::builtin(&Robot::builtin(Builtin::Sawyer)).unwrap();
    assert_eq!((l.velocity[0], l.velocity[6]), (0.75, 1.0));
    assert!(l.acceleration.iter().all(|a| *a == 2.0));
}

fn sawyer_text() -> String {
    builtin_limits_text("sawyer").unwrap().0.to_string()
}

fn error_of(text: &str) -> String {
    let robot = Robot::builtin(Builtin::Sawyer);
    PlanningLimits::from_toml_str(text, "x.toml", &robot).unwrap_err().to_string()
}

#[test]
fn a_bad_file_names_the_file_the_joint_and_the_field() {
    let base = sawyer_text();
    let cases = [
        (
            base.replacen("velocity = 0.75", "velocity = 2.5", 1),
            "x.toml: joint 'right_j0': velocity: 2.5 rad/s: above the URDF's limit of 1.74 rad/s",
        ),
        (base.replacen("acceleration = 2.0", "acceleration = -1.0", 1), "x.toml: joint 'right_j0': acceleration: -1"),
        (base.replacen("[joint.right_j3]", "[joint.right_j9]", 1), "x.toml: joint 'right_j9': not an actuated joint"),
        (base.replacen("acceleration = 2.0", "accel = 2.0", 1), "x.toml: joint 'right_j0': accel: unknown field"),
        (
            base.replacen("robot = \"sawyer\"", "robot = \"lbr_iisy\"", 1),
            "x.toml: robot: 'lbr_iisy', but the robot is 'sawyer'",
        ),
        ("robot = 3".to_string(), "x.toml: file: not a planning-limits file"),
    ];
    for (text, want) in cases {
        let e = error_of(&text);
        assert!(e.starts_with(want), "{e}\nwanted: {want}");
    }
    // A joint left out.
    let i = base.find("[joint.right_j6]").unwrap();
    let e = error_of(&base[..i]);
    assert!(e.starts_with("x.toml: joint 'right_j6': missing"), "{e}");
    // A file on disk is named by its path.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("limits.toml");
    std::fs::write(&path, base.replacen("velocity = 1.0", "velocity = \"fast\"", 1)).unwrap();
    let e = PlanningLimits::from_file(&path, &Robot::builtin(Builtin::Sawyer)).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{}: joint 'right_j4': velocity: \"fast\": must be a number", path.display())),
        "{e}"
    );
}
