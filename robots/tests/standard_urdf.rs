//! The standard-geometry URDFs shipped in `robots/urdf/standard/` (for urdfdom, yourdfpy and
//! other parsers without `<capsule>`): regenerated from the physics URDFs they must equal, and
//! the same robot: joints, limits and forward kinematics; every capsule now three solids.

use virl_robots::{Builtin, Geometry, Robot};

fn shipped(b: Builtin) -> &'static str {
    match b {
        Builtin::Sawyer => include_str!("../urdf/standard/sawyer.urdf"),
        Builtin::LbrIisy => include_str!("../urdf/standard/lbr_iisy.urdf"),
        Builtin::HumanArm => include_str!("../urdf/standard/human_arm.urdf"),
    }
}

#[test]
fn the_shipped_standard_urdfs_are_the_export_of_the_physics_urdfs() {
    for b in Builtin::ALL {
        let text = Robot::builtin(b).to_standard_urdf().unwrap();
        assert!(
            text == shipped(b),
            "robots/urdf/standard/{}.urdf is stale: regenerate it with `virl robots --export-standard robots/urdf/standard --force`",
            b.name()
        );
    }
}

#[test]
fn a_standard_urdf_is_the_same_robot_without_capsules() {
    for b in Builtin::ALL {
        let physics = Robot::builtin(b);
        let standard = Robot::from_urdf_str(shipped(b), &format!("{} (standard)", b.name()), None)
            .unwrap()
            .with_base_link(b.base_link())
            .unwrap()
            .with_ee_link(b.ee_link())
            .unwrap();
        assert_eq!(physics.dof(), standard.dof());
        for (a, s) in physics.actuated_joints().zip(standard.actuated_joints()) {
            assert_eq!(a.name, s.name);
            assert_eq!(a.limits, s.limits, "{}", a.name);
        }
        let shapes = |r: &Robot, capsule: bool| {
            r.links()
                .iter()
                .flat_map(|l| l.collisions.iter().chain(&l.visuals))
                .filter(|s| matches!(s.geometry, Geometry::Capsule { .. }) == capsule)
                .count()
        };
        let capsules = shapes(&physics, true);
        assert!(capsules > 0, "{} has capsules to convert", b.name());
        assert_eq!(shapes(&standard, true), 0);
        assert_eq!(shapes(&standard, false), shapes(&physics, false) + 3 * capsules);
        // Forward kinematics at joint values spread over the limits.
        for k in 0..20 {
            let q: Vec<f64> = physics
                .actuated_joints()
                .enumerate()
                .map(|(j, joint)| {
                    let l = joint.limits.unwrap();
                    let (lo, hi) = (l.lower.max(-3.0), l.upper.min(3.0));
                    let u = ((k * 7 + j * 3) % 11) as f64 / 10.0;
                    lo + u * (hi - lo)
                })
                .collect();
            let (p, s) = (physics.ee_in_base(&q).unwrap(), standard.ee_in_base(&q).unwrap());
            assert!((p - s).norm() < 1e-9, "{} at {q:?}: {p} against {s}", b.name());
        }
    }
}
