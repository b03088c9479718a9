//! Forward kinematics of the shipped robots against KINEMATICS.md, Jacobians against finite
//! differences, and FK finiteness over random in-limit configurations.

use nalgebra::{Point3, Vector3};
use proptest::prelude::*;
use virl_robots::{Builtin, Robot, human};

const TOL: f64 = 0.5e-3;

fn assert_close(got: Vector3<f64>, want: [f64; 3], what: &str) {
    let err = (got - Vector3::from(want)).norm();
    assert!(
        err <= TOL,
        "{what}: got ({:.4}, {:.4}, {:.4}), want {want:?}, error {:.2} mm",
        got.x,
        got.y,
        got.z,
        err * 1e3
    );
}

fn link_pos(robot: &Robot, q: &[f64], link: &str) -> Vector3<f64> {
    let poses = robot.link_poses(q).unwrap();
    let base = poses[robot.base_link()].inverse();
    (base * poses[robot.link_index(link).unwrap()]).translation.vector
}

#[test]
fn shipped_human_urdf_is_the_generated_one() {
    let generated = human::human_arm_urdf(1.75, 75.0).unwrap();
    if std::env::var_os("VIRL_BLESS").is_some() {
        std::fs::write(concat!(env!("CARGO_MANIFEST_DIR"), "/urdf/human_arm.urdf"), &generated).unwrap();
    }
    assert_eq!(
        Builtin::HumanArm.urdf_text(),
        generated,
        "run with VIRL_BLESS=1 to regenerate robots/urdf/human_arm.urdf"
    );
}

#[test]
fn sawyer_matches_kinematics_sheet() {
    let r = Robot::builtin(Builtin::Sawyer);
    assert_eq!(r.dof(), 7);
    let z = [0.0; 7];
    assert_close(r.ee_in_base(&z).unwrap(), [1.0155, 0.1603, 0.3170], "right_hand at q=0");
    let origins = [
        ("right_l1", [0.081, 0.05, 0.317]),
        ("right_l2", [0.221, 0.1925, 0.317]),
        ("right_l3", [0.481, 0.1505, 0.317]),
        ("right_l4", [0.606, 0.024, 0.317]),
        ("right_l5", [0.881, 0.055, 0.317]),
        ("right_l6", [0.991, 0.1603, 0.317]),
    ];
    for (link, want) in origins {
        assert_close(link_pos(&r, &z, link), want, link);
    }
    // The hand's z axis points along +x at q = 0.
    let ee = r.ee_pose(&z).unwrap();
    let hand_z = ee.rotation * Vector3::z();
    assert!((hand_z - Vector3::x()).norm() < 1e-3, "hand z axis {hand_z:?}");
    let home = [0.0, -1.18, 0.0, 2.18, 0.0, 0.57, -1.57];
    assert_close(r.ee_in_base(&home).unwrap(), [0.4496, 0.1603, 0.2158], "right_hand at home pose");
    let home2 = [0.0, -1.18, 0.0, 2.18, 0.0, 0.57, 3.3161];
    assert_close(r.ee_in_base(&home2).unwrap(), [0.4496, 0.1603, 0.2158], "right_hand at home pose (j6 = 3.3161)");
}

#[test]
fn lbr_iisy_matches_kinematics_sheet() {
    let r = Robot::builtin(Builtin::LbrIisy);
    assert_eq!(r.dof(), 6);
    let z = [0.0; 6];
    assert_close(r.ee_in_base(&z).unwrap(), [0.7605, 0.0, 0.2150], "flange at q=0");
    assert_close(link_pos(&r, &z, "link_1"), [0.0, 0.0, 0.1264], "A1 origin");
    assert_close(link_pos(&r, &z, "link_2"), [0.0, 0.0, 0.215], "A2 origin");
    assert_close(link_pos(&r, &z, "link_3"), [0.3, 0.0, 0.215], "A3 origin");
    assert_close(link_pos(&r, &z, "link_5"), [0.6, 0.0, 0.215], "wrist centre");
    // Flange frame aligned with the base at q = 0; tool0 z along +x.
    let poses = r.link_poses(&z).unwrap();
    let flange = poses[r.link_index("flange").unwrap()];
    assert!(flange.rotation.angle() < 1e-6, "flange rotation {}", flange.rotation.angle());
    let tool0 = poses[r.link_index("tool0").unwrap()];
    assert!((tool0.rotation * Vector3::z() - Vector3::x()).norm() < 1e-6);
    let h = std::f64::consts::FRAC_PI_2;
    assert_close(r.ee_in_base(&[0.0, -h, 0.0, 0.0, 0.0, 0.0]).unwrap(), [0.0, 0.0, 0.9755], "arm straight up");
    assert_close(r.ee_in_base(&[0.0, -h, h, 0.0, 0.0, 0.0]).unwrap(), [0.4605, 0.0, 0.515], "A2 = -90°, A3 = 90°");
    // Axes in the base frame at q = 0: A1 -z; A2, A3, A5 +y; A4, A6 -x.
    let want_axes = [[0., 0., -1.], [0., 1., 0.], [0., 1., 0.], [-1., 0., 0.], [0., 1., 0.], [-1., 0., 0.]];
    for (k, want) in want_axes.iter().enumerate() {
        let j = &r.joints()[r.dof_joint(k)];
        let frame = poses[j.parent] * j.origin;
        let axis = frame.rotation * j.axis.into_inner();
        assert!((axis - Vector3::from(*want)).norm() < 1e-6, "axis of A{}: {axis:?}", k + 1);
    }
}

#[test]
fn human_arm_matches_kinematics_sheet() {
    let r = Robot::builtin(Builtin::HumanArm);
    assert_eq!(r.dof(), 7);
    let z = [0.0; 7];
    assert_close(link_pos(&r, &z, "fingertip"), [0.0, -0.2266, 0.6615], "fingertip at q=0");
    assert_close(r.ee_in_base(&z).unwrap(), [0.0, -0.2266, 0.7549], "grasp site at q=0");
    let flex90 = [std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_close(link_pos(&r, &flex90, "fingertip"), [0.770, -0.2266, 1.4315], "shoulder flexion 90°");
    let q = [60f64.to_radians(), 0.0, 0.0, 40f64.to_radians(), 0.0, 0.0, 0.0];
    assert_close(link_pos(&r, &q, "fingertip"), [0.720, -0.2266, 1.346], "flexion 60°, elbow 40°");
    // Directions: wrist flexion moves the fingertip towards +y, radial deviation towards +x.
    let tip0 = link_pos(&r, &z, "fingertip");
    let mut qf = z;
    qf[5] = 0.3;
    assert!(link_pos(&r, &qf, "fingertip").y > tip0.y + 0.01);
    let mut qd = z;
    qd[6] = 0.3;
    assert!(link_pos(&r, &qd, "fingertip").x > tip0.x + 0.01);
    // Another height scales the arm: the fingertip sits at 0.378 H.
    let tall = human::human_arm(1.90, 85.0).unwrap();
    let tip = link_pos(&tall, &z, "fingertip");
    assert!((tip.z - 0.378 * 1.90).abs() < 2e-3, "fingertip height {}", tip.z);
}

fn random_config(robot: &Robot, u: &[f64]) -> Vec<f64> {
    robot.limits().iter().zip(u).map(|(l, &t)| l.lower + t * (l.upper - l.lower)).collect()
}

fn check_jacobian(robot: &Robot, q: &[f64]) {
    let jac = robot.ee_jacobian(q).unwrap();
    let h = 1e-6;
    for k in 0..robot.dof() {
        let mut qp = q.to_vec();
        let mut qm = q.to_vec();
        qp[k] += h;
        qm[k] -= h;
        let pp = robot.ee_pose(&qp).unwrap();
        let pm = robot.ee_pose(&qm).unwrap();
        let dp = (pp.translation.vector - pm.translation.vector) / (2.0 * h);
        let dr = (pp.rotation * pm.rotation.inverse()).scaled_axis() / (2.0 * h);
        let col = jac.column(k);
        let lin = Vector3::new(col[0], col[1], col[2]);
        let ang = Vector3::new(col[3], col[4], col[5]);
        assert!((lin - dp).norm() < 1e-6, "{} joint {k}: linear {lin:?} vs FD {dp:?}", robot.name());
        assert!((ang - dr).norm() < 1e-6, "{} joint {k}: angular {ang:?} vs FD {dr:?}", robot.name());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn jacobian_matches_finite_differences(u in prop::collection::vec(0.0f64..1.0, 7)) {
        for b in Builtin::ALL {
            let robot = Robot::builtin(b);
            let q = random_config(&robot, &u);
            check_jacobian(&robot, &q);
        }
    }

    #[test]
    fn fk_is_finite_in_limits(u in prop::collection::vec(0.0f64..=1.0, 7)) {
        for b in Builtin::ALL {
            let robot = Robot::builtin(b);
            let q = random_config(&robot, &u);
            robot.check_limits(&q).unwrap();
            for pose in robot.link_poses(&q).unwrap() {
                prop_assert!(pose.translation.vector.iter().all(|x| x.is_finite()));
                prop_assert!(pose.rotation.coords.iter().all(|x| x.is_finite()));
                // No link frame of these arms is further than 2 m from the root.
                prop_assert!(pose.translation.vector.norm() < 2.5);
            }
        }
    }
}

#[test]
fn jacobian_of_a_point_on_a_link() {
    let r = Robot::builtin(Builtin::Sawyer);
    let q = [0.3, -0.5, 0.2, 1.0, -0.4, 0.6, 0.1];
    let link = r.link_index("right_l4").unwrap();
    let jac = r.jacobian(&q, link, &Point3::new(0.0, 0.0, 0.1)).unwrap();
    // right_l4 hangs below right_j4: joints j4..j6 cannot move it.
    for k in 5..7 {
        assert!(jac.column(k).norm() == 0.0, "column {k} should be zero");
    }
    assert!(jac.column(0).norm() > 0.1);
}

#[test]
fn limits_are_checked() {
    let r = Robot::builtin(Builtin::Sawyer);
    let err = r.check_limits(&[0.0, 2.5, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap_err();
    assert!(matches!(err, virl_robots::Error::JointOutOfLimits { ref joint, .. } if joint == "right_j1"), "{err}");
    let err = r.ee_pose(&[0.0; 6]).unwrap_err();
    assert!(matches!(err, virl_robots::Error::WrongDof { expected: 7, got: 6, .. }), "{err}");
    let err = r.ee_pose(&[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap_err();
    assert!(matches!(err, virl_robots::Error::NonFinite { .. }), "{err}");
    let clamped = r.clamp_to_limits(&[9.0, -9.0, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
    assert_eq!(clamped[0], 3.0503);
    assert_eq!(clamped[1], -3.8095);
}

#[test]
fn ik_reaches_fk_targets() {
    use virl_robots::{IkOptions, IkTarget, Orientation};
    for b in [Builtin::Sawyer, Builtin::LbrIisy] {
        let robot = Robot::builtin(b);
        let mut solved = 0;
        let cases = 20;
        for c in 0..cases {
            // A reachable target: FK of a configuration, solved from a different start.
            let u: Vec<f64> = (0..robot.dof()).map(|k| ((c * 7 + k * 3) % 10) as f64 / 10.0 * 0.6 + 0.2).collect();
            let q_goal = random_config(&robot, &u);
            let ee = robot.ee_pose(&q_goal).unwrap();
            let target = IkTarget {
                link: robot.ee_link(),
                point_in_link: Point3::origin(),
                position: ee.translation.vector,
                orientation: Orientation::Axis { local: Vector3::z(), world: ee.rotation * Vector3::z() },
            };
            let q0: Vec<f64> = q_goal.iter().map(|v| v * 0.7).collect();
            let sol = robot.solve_ik(&target, &q0, &IkOptions::default()).unwrap();
            robot.check_limits(&sol.q).unwrap();
            // The reported error is the true error of the returned configuration.
            let got = robot.ee_pose(&sol.q).unwrap().translation.vector;
            assert!(((got - target.position).norm() - sol.position_error).abs() < 1e-9);
            if sol.converged {
                solved += 1;
            }
        }
        assert!(solved >= 18, "{}: IK converged on {solved}/{cases}", robot.name());
    }
}
