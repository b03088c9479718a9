//! The scenes' physics: the arm against our FK, motors, belt, bin, pouring, determinism.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rapier3d::prelude::PhysicsWorld;
use virl_scenes::{Arm, EffectorMode, Region, Scene, SceneKind, SceneSpec, robot_root_pose};

fn scene(kind: SceneKind, seed: u64, mode: EffectorMode, sets: &[&str]) -> Scene {
    let mut spec = SceneSpec::defaults(kind);
    for s in sets {
        spec.apply_override(s).unwrap();
    }
    Scene::new(&spec, seed, mode).unwrap()
}

/// The scene's arm alone in an empty world (nothing to collide with), as the scene builds it.
fn bare_arm(kind: SceneKind) -> (PhysicsWorld, Arm) {
    let spec = SceneSpec::defaults(kind);
    let mut world = PhysicsWorld::new();
    world.gravity = rapier3d::math::Vector::new(0.0, 0.0, -9.81);
    world.integration_parameters.dt = spec.physics().dt as f32;
    let arm = Arm::for_scene(kind, &spec, &mut world).unwrap();
    (world, arm)
}

fn step_arm(world: &mut PhysicsWorld, arm: &mut Arm, seconds: f64) {
    let dt = world.integration_parameters.dt as f64;
    for _ in 0..(seconds / dt).round() as usize {
        arm.update_motors(dt, world);
        world.step();
    }
}

#[test]
fn rapier_links_match_fk_after_motors_settle() {
    for kind in SceneKind::ALL {
        let (mut world, mut arm) = bare_arm(kind);
        let robot = arm.robot.clone();
        let limits = robot.limits();
        let mut rng = StdRng::seed_from_u64(7);
        let root = robot_root_pose(&SceneSpec::defaults(kind));
        for case in 0..20 {
            let q: Vec<f64> =
                limits.iter().map(|l| l.lower + (l.upper - l.lower) * rng.random_range(0.05..0.95)).collect();
            // The motor targets move at the joints' velocity limits: wait for the slowest, plus 1.5 s.
            let start = arm.joint_positions(&world);
            let travel = robot
                .actuated_joints()
                .zip(q.iter().zip(&start))
                .map(|(j, (a, b))| (a - b).abs() / j.limits.unwrap().velocity)
                .fold(0.0, f64::max);
            arm.set_command(&q).unwrap();
            step_arm(&mut world, &mut arm, travel + 1.5);
            let measured = arm.joint_positions(&world);
            for (k, (m, c)) in measured.iter().zip(&q).enumerate() {
                assert!(
                    (m - c).abs() < 0.5f64.to_radians(),
                    "{kind} case {case}: joint {k} at {m:.4}, commanded {c:.4}"
                );
            }
            // Our FK against Rapier's link bodies: at the measured joint angles (the two FK paths
            // agree), and at the commanded ones (the motors got there).
            let fk_measured = robot.link_poses(&measured).unwrap();
            let fk_commanded = robot.link_poses(&q).unwrap();
            for (link, pose) in arm.link_poses(&world) {
                let name = &robot.links()[link].name;
                let want = root * fk_measured[link];
                let err = (pose.translation.vector - want.translation.vector).norm();
                assert!(err < 1e-3, "{kind} case {case}: link {name} off our FK by {:.2} mm", err * 1e3);
                let ang = (pose.rotation.inverse() * want.rotation).angle();
                assert!(ang < 1e-3, "{kind} case {case}: link {name} rotated by {ang:.4} rad from our FK");
                let err = (pose.translation.vector - (root * fk_commanded[link]).translation.vector).norm();
                assert!(err < 1e-3, "{kind} case {case}: link {name} is {:.2} mm from the commanded pose", err * 1e3);
            }
            assert!(world.quarantine().is_empty());
        }
    }
}

#[test]
fn joint_step_settles_within_one_second() {
    for kind in SceneKind::ALL {
        let (mut world, mut arm) = bare_arm(kind);
        let dt = world.integration_parameters.dt as f64;
        step_arm(&mut world, &mut arm, 0.5);
        for k in 0..arm.dof() {
            for step in [0.3, -0.3] {
                let mut q = arm.joint_positions(&world);
                q[k] += step;
                arm.set_command(&q).unwrap();
                let commanded = arm.command().to_vec();
                let mut settled_at = None;
                let mut t = 0.0;
                while t < 1.5 {
                    step_arm(&mut world, &mut arm, dt);
                    t += dt;
                    let m = arm.joint_positions(&world);
                    let ok = m.iter().zip(&commanded).all(|(a, b)| (a - b).abs() < 0.5f64.to_radians());
                    match (ok, settled_at) {
                        (true, None) => settled_at = Some(t),
                        (false, _) => settled_at = None,
                        _ => {}
                    }
                }
                let t = settled_at.unwrap_or(f64::INFINITY);
                assert!(t <= 1.0, "{kind}: joint {k} step {step:+} did not settle within 0.5° in 1 s (t = {t:.3})");
            }
        }
    }
}

/// The largest speed of joint `k` while the arm steps for `seconds`.
fn peak_speed(world: &mut PhysicsWorld, arm: &mut Arm, k: usize, seconds: f64) -> f64 {
    let dt = world.integration_parameters.dt as f64;
    let mut peak: f64 = 0.0;
    for _ in 0..(seconds / dt).round() as usize {
        step_arm(world, arm, dt);
        peak = peak.max(arm.joint_velocities(world)[k].abs());
    }
    peak
}

#[test]
fn a_command_given_a_duration_is_reached_uniformly_over_it() {
    for kind in SceneKind::ALL {
        let (mut world, mut arm) = bare_arm(kind);
        step_arm(&mut world, &mut arm, 0.5);
        let period = 0.1;
        let delta = 0.05;
        let wanted = delta / period;
        // The same step at once (the motor target at the velocity limit, then still) and over
        // one period: streamed set-points move the joint at their own pace, without the spike.
        let mut q = arm.joint_positions(&world);
        q[1] += delta;
        arm.set_command(&q).unwrap();
        let at_once = peak_speed(&mut world, &mut arm, 1, 0.6);
        q[1] += delta;
        arm.set_command_over(&q, period).unwrap();
        let half = peak_speed(&mut world, &mut arm, 1, period / 2.0);
        let midway = arm.joint_positions(&world)[1];
        let over = half.max(peak_speed(&mut world, &mut arm, 1, 0.6 - period / 2.0));
        assert!(arm.command_reached(), "{kind}: the motor target is not at the command after the period");
        let end = arm.joint_positions(&world)[1];
        assert!((end - q[1]).abs() < 0.5f64.to_radians(), "{kind}: joint 1 at {end:.4}, commanded {:.4}", q[1]);
        assert!(
            over < 1.5 * wanted && over > 0.5 * wanted,
            "{kind}: peak {over:.3} rad/s over one period, for a pace of {wanted:.3} rad/s"
        );
        assert!(at_once > 1.5 * over, "{kind}: peak {at_once:.3} rad/s at once against {over:.3} interpolated");
        // Half-way through the period the joint is short of the command, on its way.
        let from = q[1] - delta;
        assert!(midway > from + 0.1 * delta && midway < q[1] - 0.1 * delta, "{kind}: at mid-period {midway:.4}");
    }
}

#[test]
fn belt_carries_onions_at_the_set_speed() {
    for speed in [0.05, 0.12] {
        let mut s =
            scene(SceneKind::Onion, 3, EffectorMode::Hand, &[&format!("conveyor.speed={speed}"), "objects.count=3"]);
        s.run_for(1.0).unwrap();
        let y0: Vec<f64> = (0..3).map(|i| s.object_pose(i).translation.y).collect();
        s.run_for(2.0).unwrap();
        for i in 0..3 {
            let v = (y0[i] - s.object_pose(i).translation.y) / 2.0;
            assert!((v - speed).abs() <= 0.05 * speed, "onion {i}: belt speed {speed}, onion moved at {v:.4} m/s");
            assert_eq!(s.region_of(i), Region::Belt);
        }
    }
}

/// Moves the free hand to `to` over `seconds`, stepping the physics.
fn move_hand(s: &mut Scene, to: Isometry3<f64>, seconds: f64) {
    let from = s.tcp_pose();
    let n = (seconds / s.dt()).round() as usize;
    for i in 1..=n {
        let t = i as f64 / n as f64;
        let t = t * t * (3.0 - 2.0 * t);
        let pose = Isometry3::from_parts(
            Translation3::from(from.translation.vector.lerp(&to.translation.vector, t)),
            from.rotation.slerp(&to.rotation, t),
        );
        s.set_hand_target(pose).unwrap();
        s.step().unwrap();
    }
}

fn down() -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0)
}

#[test]
fn onion_released_above_the_bin_ends_in_the_bin() {
    let mut s = scene(SceneKind::Onion, 5, EffectorMode::Hand, &["conveyor.speed=0", "objects.count=2"]);
    let onion = s.object_pose(0).translation.vector;
    move_hand(&mut s, Isometry3::from_parts(Translation3::from(onion + Vector3::new(0.0, 0.0, 0.1)), down()), 1.0);
    move_hand(&mut s, Isometry3::from_parts(Translation3::from(onion), down()), 0.5);
    assert_eq!(s.grasp(), Some(0));
    assert_eq!(s.region_of(0), Region::Held);
    let bin = *s.region_box(Region::Bin).unwrap();
    let above = Vector3::new(bin.center().x, bin.center().y, bin.max.z + 0.15);
    move_hand(&mut s, Isometry3::from_parts(Translation3::from(onion + Vector3::new(0.0, 0.0, 0.25)), down()), 1.0);
    move_hand(&mut s, Isometry3::from_parts(Translation3::from(above), down()), 1.5);
    assert_eq!(s.release(), Some(0));
    s.run_for(2.0).unwrap();
    assert_eq!(s.region_of(0), Region::Bin, "onion at {:?}", s.object_pose(0).translation);
    assert_eq!(s.region_of(1), Region::Belt);
}

/// A held onion pressed into the tray stops at its floor and at an onion lying there (it does
/// not pass through them, nor shove the lying onion), and, released, stays in the tray.
#[test]
fn a_held_onion_stops_at_the_tray_floor_and_at_an_onion_lying_there() {
    let mut s = scene(SceneKind::Onion, 5, EffectorMode::Hand, &["conveyor.speed=0", "objects.count=2"]);
    let tray = *s.region_box(Region::GoodZone).unwrap();
    let c = tray.center();
    let half_height = s.objects()[0].half_extents[2];
    // The tray's region starts 1 cm below its floor's top.
    let floor = tray.min.z + 0.01;
    let carry = |s: &mut Scene, onion: usize, to: Vector3<f64>| {
        let p = s.object_pose(onion).translation.vector;
        move_hand(s, Isometry3::from_parts(Translation3::from(p + Vector3::new(0.0, 0.0, 0.1)), down()), 1.0);
        move_hand(s, Isometry3::from_parts(Translation3::from(p), down()), 0.5);
        assert_eq!(s.grasp(), Some(onion));
        move_hand(s, Isometry3::from_parts(Translation3::from(p + Vector3::new(0.0, 0.0, 0.25)), down()), 1.0);
        move_hand(s, Isometry3::from_parts(Translation3::from(to + Vector3::new(0.0, 0.0, 0.2)), down()), 1.5);
        // Down to 4 cm below where the onion would rest on the floor.
        move_hand(s, Isometry3::from_parts(Translation3::from(to), down()), 1.0);
    };
    let resting = floor + half_height;
    carry(&mut s, 0, Vector3::new(c.x, c.y, resting - 0.04));
    let z = s.object_pose(0).translation.z;
    assert!(
        (z - resting).abs() < 0.004,
        "the held onion's centre is at z {z:.4}: it rests on the floor at {resting:.4}, the hand is 4 cm lower"
    );
    assert_eq!(s.release(), Some(0));
    s.run_for(1.0).unwrap();
    let lying = s.object_pose(0).translation.vector;
    assert_eq!(s.region_of(0), Region::GoodZone, "onion 0 at {lying:?}");
    assert!(s.object_velocity(0).norm() < 0.05, "onion 0 moves at {:?} after its release", s.object_velocity(0));
    // The second onion is pressed onto the first: it stops on top of it and does not shove it.
    carry(&mut s, 1, Vector3::new(lying.x, lying.y, resting));
    let on_top = s.object_pose(1).translation.z;
    assert!(on_top > lying.z + 1.5 * half_height, "onion 1 at z {on_top:.3} went into onion 0 at {:.3}", lying.z);
    let moved = (s.object_pose(0).translation.vector - lying).norm();
    assert!(moved < 0.01, "the onion lying in the tray was pushed {moved:.3} m");
}

#[test]
fn a_tilted_bottle_pours_into_the_container() {
    let mut s = scene(SceneKind::Pour, 2, EffectorMode::Hand, &["objects.count=1", "bottles.red_fraction=0"]);
    s.run_for(0.5).unwrap();
    let n = s.particles().len();
    assert_eq!(s.particles_in_bottle(0), n, "all particles start in the bottle");
    let bottle = s.object_pose(0).translation.vector;
    // Side grasp: tool z along +x, fingers horizontal.
    let side = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_basis_unchecked(&[
        -Vector3::z(),
        Vector3::y(),
        Vector3::x(),
    ]));
    move_hand(&mut s, Isometry3::from_parts(Translation3::from(bottle - Vector3::new(0.15, 0.0, 0.0)), side), 1.0);
    move_hand(&mut s, Isometry3::from_parts(Translation3::from(bottle), side), 0.5);
    assert_eq!(s.grasp(), Some(0));
    let container = *s.region_box(Region::BlueContainer).unwrap();
    let c = container.center();
    // Hold the bottle so that its mouth comes over the container centre when tilted 120° about x.
    let tilt = 120f64.to_radians();
    let h = s.objects()[0].half_extents[2];
    let mouth_offset = UnitQuaternion::from_euler_angles(tilt, 0.0, 0.0) * Vector3::new(0.0, 0.0, h);
    let center = Vector3::new(c.x, c.y - mouth_offset.y, container.max.z + 0.06 - mouth_offset.z);
    move_hand(&mut s, Isometry3::from_parts(Translation3::from(bottle + Vector3::new(0.0, 0.0, 0.3)), side), 1.0);
    move_hand(&mut s, Isometry3::from_parts(Translation3::from(center), side), 1.5);
    let tilted = UnitQuaternion::from_euler_angles(tilt, 0.0, 0.0) * side;
    move_hand(&mut s, Isometry3::from_parts(Translation3::from(center), tilted), 1.0);
    s.run_for(3.0).unwrap();
    let poured = s.particles_in(Region::BlueContainer);
    assert!(poured as f64 >= 0.9 * n as f64, "poured {poured} of {n} particles into the container");
    assert_eq!(s.particles_in(Region::BlackContainer), 0);
}

/// A bottle caught off its axis across the jaws (the tool's y axis) is slid until its axis is
/// between them, its liquid with it; its offset along the approach (the tool's z axis) stays.
/// An onion stays where it was caught.
#[test]
fn the_jaws_centre_a_bottle_caught_off_its_axis_across_them_and_leave_an_onion() {
    let mut s = scene(SceneKind::Pour, 2, EffectorMode::Hand, &["objects.count=1", "bottles.red_fraction=0"]);
    s.run_for(0.5).unwrap();
    let n = s.particles().len();
    let bottle = s.object_pose(0).translation.vector;
    let side = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_basis_unchecked(&[
        -Vector3::z(),
        Vector3::y(),
        Vector3::x(),
    ]));
    // 2.5 cm short along the approach (+x) and 2.5 cm to the side (y) of the axis.
    let caught = bottle + Vector3::new(-0.025, -0.025, 0.0);
    move_hand(&mut s, Isometry3::from_parts(Translation3::from(caught - Vector3::new(0.15, 0.0, 0.0)), side), 1.0);
    move_hand(&mut s, Isometry3::from_parts(Translation3::from(caught), side), 0.5);
    assert_eq!(s.grasp(), Some(0));
    let offset = |s: &Scene| s.tcp_pose().inverse() * nalgebra::Point3::from(s.object_pose(0).translation.vector);
    let at_grasp = offset(&s);
    assert!((at_grasp.y - 0.025).abs() < 2e-3, "caught {:.4} m across the jaws", at_grasp.y);
    s.run_for(0.5).unwrap();
    let held = offset(&s);
    assert!(held.y.abs() < 1e-3, "still {:.4} m off the axis across the jaws", held.y);
    assert!((held.z - at_grasp.z).abs() < 1e-3, "along the approach it moved {:.4} → {:.4}", at_grasp.z, held.z);
    assert!((held.x - at_grasp.x).abs() < 1e-3, "along the axis it moved {:.4} → {:.4}", at_grasp.x, held.x);
    assert_eq!(s.particles_in_bottle(0), n, "the liquid stays in the bottle as the jaws slide it");

    let mut s = scene(SceneKind::Onion, 5, EffectorMode::Hand, &["conveyor.speed=0", "objects.count=1"]);
    let onion = s.object_pose(0).translation.vector;
    let caught = onion + Vector3::new(0.0, 0.02, 0.0);
    move_hand(&mut s, Isometry3::from_parts(Translation3::from(caught + Vector3::new(0.0, 0.0, 0.1)), down()), 1.0);
    move_hand(&mut s, Isometry3::from_parts(Translation3::from(caught), down()), 0.5);
    assert_eq!(s.grasp(), Some(0));
    let at_grasp = s.tcp_pose().inverse() * nalgebra::Point3::from(s.object_pose(0).translation.vector);
    s.run_for(0.5).unwrap();
    let held = s.tcp_pose().inverse() * nalgebra::Point3::from(s.object_pose(0).translation.vector);
    assert!((held - at_grasp).norm() < 1e-3, "the onion moved in the grip from {at_grasp:?} to {held:?}");
}

/// Drives the arm through a fixed joint-space motion (every joint away from home and back).
fn wave(s: &mut Scene, seconds: f64) {
    let home = s.spec.arm().home_q();
    let steps = (seconds / 0.1).round() as usize;
    for k in 0..steps {
        let phase = (k as f64 * 0.1 * std::f64::consts::PI / 2.0).sin();
        let q: Vec<f64> =
            home.iter().enumerate().map(|(j, h)| h + 0.2 * phase * if j % 2 == 0 { 1.0 } else { -1.0 }).collect();
        s.set_arm_command(&q).unwrap();
        s.run_for(0.1).unwrap();
    }
}

#[test]
fn same_seed_same_state_other_seed_other_state() {
    for kind in SceneKind::ALL {
        let run = |seed| {
            let mut s = scene(kind, seed, EffectorMode::Arm, &[]);
            wave(&mut s, 2.0);
            s.state_hash()
        };
        assert_eq!(run(11), run(11), "{kind}: same seed, different state");
        assert_ne!(run(11), run(12), "{kind}: different seeds, same state");
    }
}

#[test]
fn snapshot_restore_repeats_the_run() {
    let mut s = scene(SceneKind::Pour, 4, EffectorMode::Arm, &[]);
    wave(&mut s, 1.0);
    let snap = s.snapshot();
    let q = s.arm().unwrap().command().to_vec();
    s.run_for(1.0).unwrap();
    let a = s.state_hash();
    s.restore(&snap);
    s.set_arm_command(&q).unwrap();
    s.run_for(1.0).unwrap();
    assert_eq!(s.state_hash(), a);
}

#[test]
fn nan_commands_are_rejected() {
    let mut s = scene(SceneKind::Onion, 1, EffectorMode::Arm, &[]);
    let before = s.state_hash();
    assert!(s.set_arm_command(&[f64::NAN; 7]).is_err());
    assert!(s.set_arm_command(&[0.0; 3]).is_err());
    assert_eq!(s.state_hash(), before);
    let mut h = scene(SceneKind::Onion, 1, EffectorMode::Hand, &[]);
    let mut bad = h.tcp_pose();
    bad.translation.vector.x = f64::INFINITY;
    assert!(h.set_hand_target(bad).is_err());
    assert!(h.set_arm_command(&[0.0; 7]).is_err(), "no arm in hand mode");
}

/// The arm's gripper lets go of an onion it pressed onto the tray's floor, where the onion
/// stopped and the fingers went on around it (the grasp assist holds an onion where it was
/// caught, inside the fingers' shapes): the onion stays in the tray as the arm leaves at once,
/// and collides with the arm again once it is clear of it.
#[test]
fn an_onion_the_arm_lets_go_in_the_tray_stays_there_as_the_arm_leaves() {
    use virl_robots::{IkOptions, IkTarget, Orientation};
    let mut s = scene(SceneKind::Onion, 5, EffectorMode::Arm, &["conveyor.speed=0", "objects.count=1"]);
    let robot = s.arm().unwrap().robot.clone();
    let tcp = robot.link_index(virl_robots::Builtin::Sawyer.tcp_link()).unwrap();
    let root_from_world = robot_root_pose(&s.spec).inverse();
    let go = |s: &mut Scene, world: Vector3<f64>, seconds: f64| {
        let target = IkTarget {
            link: tcp,
            point_in_link: nalgebra::Point3::origin(),
            position: (root_from_world * nalgebra::Point3::from(world)).coords,
            orientation: Orientation::Axis { local: Vector3::z(), world: -Vector3::z() },
        };
        let q0 = s.arm_joints().unwrap();
        let sol = robot.solve_ik(&target, &q0, &IkOptions { max_iters: 300, ..IkOptions::default() }).unwrap();
        assert!(sol.converged, "IK to {world:?}: {sol:?}");
        s.set_arm_command(&sol.q).unwrap();
        s.run_for(seconds).unwrap();
    };
    let onion = s.object_pose(0).translation.vector;
    go(&mut s, onion + Vector3::new(0.0, 0.0, 0.12), 2.0);
    go(&mut s, onion, 1.0);
    assert_eq!(s.grasp(), Some(0), "tcp at {:?}, onion at {onion:?}", s.tcp_pose().translation);
    let tray = *s.region_box(Region::GoodZone).unwrap();
    let c = tray.center();
    let half_height = s.objects()[0].half_extents[2];
    let resting = tray.min.z + 0.01 + half_height;
    go(&mut s, onion + Vector3::new(0.0, 0.0, 0.2), 1.5);
    go(&mut s, Vector3::new(c.x, c.y, resting + 0.15), 2.0);
    // Pressed 3 cm below where it rests: the onion stops on the floor, the fingers go lower.
    go(&mut s, Vector3::new(c.x, c.y, resting - 0.03), 1.5);
    assert!(s.tcp_pose().translation.z < s.object_pose(0).translation.z - 0.01, "the fingers went round the onion");
    assert_eq!(s.release(), Some(0));
    assert_eq!(s.clearing(), &[0], "released inside the gripper, it goes through the arm");
    let let_go = s.object_pose(0).translation.vector;
    // As the cloned policy did: on along the floor towards the belt, then away over the wall.
    go(&mut s, Vector3::new(c.x + 0.04, c.y, resting - 0.03), 1.0);
    go(&mut s, Vector3::new(c.x + 0.25, c.y + 0.1, resting + 0.05), 1.5);
    let now = s.object_pose(0).translation.vector;
    assert_eq!(s.region_of(0), Region::GoodZone, "the onion let go in the tray is at {now:?}");
    let moved = (now - let_go).norm();
    assert!(moved < 0.003, "the onion let go at {let_go:?} was pushed {moved:.4} m, to {now:?}");
    assert!(s.object_velocity(0).norm() < 0.05, "it still moves: {:?}", s.object_velocity(0));
    assert!(s.clearing().is_empty(), "clear of the arm, it collides with it again");
}
