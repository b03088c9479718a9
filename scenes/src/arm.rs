//! A cobot inserted into a Rapier world as a multibody, driven by joint position motors.
//!
//! The arm is built with `rapier3d-urdf` from the validated [`virl_robots::Robot`] (converted to
//! `urdf_rs::Robot`, so both sides see the same numbers). Its root is fixed in the world. Every
//! actuated joint gets an acceleration-based position motor whose force is capped at the joint's
//! URDF effort limit; commands are joint targets, clamped to the position limits, and the motor
//! target moves towards the command (uniformly over the time given with it, as a position-streaming
//! interface interpolates between set-points, or at once) no faster than the joint's velocity
//! limit, all joints slowed together when one would exceed it (`rapier3d-urdf`
//! ignores both limits, so they are enforced here). The arm's links have gravity scale 0: the
//! controller is taken to compensate gravity exactly, as cobot controllers do. Self-contacts between the arm's own links
//! are disabled in the physics (the planners check self-collision themselves).

use std::path::Path;

use nalgebra::{DVector, Isometry3};
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};
use virl_robots::{Builtin, Robot};

use crate::convert::{to_iso, to_pose};
use crate::{Error, Result};

/// Collision group of every arm collider.
pub(crate) const ARM_GROUP: Group = Group::GROUP_1;
/// Collision group of the objects (onions, bottles).
pub(crate) const OBJECT_GROUP: Group = Group::GROUP_2;
/// Collision group of the fixtures (belt, table, bins).
pub(crate) const FIXTURE_GROUP: Group = Group::GROUP_3;
/// Collision group of liquid particles.
pub(crate) const PARTICLE_GROUP: Group = Group::GROUP_4;

/// One rigid body of the arm and the robot link it stands for.
#[derive(Clone, Debug)]
pub struct ArmBody {
    /// Index of the link in [`Arm::robot`].
    pub link: usize,
    /// The Rapier body.
    pub body: RigidBodyHandle,
}

/// The arm: its model, its Rapier bodies and its motor state.
#[derive(Clone, Debug)]
pub struct Arm {
    /// Which robot.
    pub which: Builtin,
    /// The validated model.
    pub robot: Robot,
    /// Pose of the robot's root link in the world.
    pub world_from_root: Isometry3<f64>,
    /// Rapier bodies, one per link that has mass or shapes.
    pub bodies: Vec<ArmBody>,
    /// The multibody joint of each actuated joint, in configuration order.
    dof_joints: Vec<MultibodyJointHandle>,
    /// The multibody link id of each actuated joint.
    dof_links: Vec<usize>,
    /// Commanded joint positions (clamped), rad.
    command: Vec<f64>,
    /// Current motor targets (rate-limited towards `command`), rad.
    motor_target: Vec<f64>,
    /// Time left (s) over which the motor targets move uniformly to the command, as a
    /// position-streaming interface interpolates between set-points; 0: at the velocity limits.
    interpolation_left: f64,
    stiffness: f32,
    damping: f32,
}

impl Arm {
    /// Inserts `which` into the world with its root at `world_from_root`, at configuration `q0`.
    pub fn insert(
        which: Builtin,
        world_from_root: Isometry3<f64>,
        q0: &[f64],
        stiffness: f64,
        damping: f64,
        world: &mut PhysicsWorld,
    ) -> Result<Arm> {
        let robot = Robot::builtin(which);
        let q0 = robot.clamp_to_limits(q0)?;
        let options = UrdfLoaderOptions {
            make_roots_fixed: true,
            shift: to_pose(&world_from_root),
            collider_blueprint: ColliderBuilder::default()
                .density(0.0)
                .friction(0.9)
                .collision_groups(InteractionGroups::new(ARM_GROUP, Group::ALL, InteractionTestMode::And)),
            rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false).gravity_scale(0.0),
            ..UrdfLoaderOptions::default()
        };
        let urdf = UrdfRobot::from_robot(&robot.to_urdf_rs(), options, Path::new("."));
        // rapier3d-urdf keeps the URDF order; note which URDF joint each entry came from.
        let joint_sources: Vec<usize> = urdf.joints.iter().map(|j| j.source_urdf_joint_index()).collect();
        let link_sources: Vec<usize> = urdf.links.iter().map(|l| l.urdf_link_index).collect();
        let handles = urdf.insert_using_multibody_joints(
            &mut world.bodies,
            &mut world.colliders,
            &mut world.multibody_joints,
            UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
        );
        let bodies = handles.links.iter().zip(&link_sources).map(|(h, &link)| ArmBody { link, body: h.body }).collect();
        let mut dof_joints = Vec::with_capacity(robot.dof());
        for k in 0..robot.dof() {
            let j = robot.dof_joint(k);
            let pos = joint_sources.iter().position(|&s| s == j).ok_or_else(|| Error::ArmBuild {
                robot: robot.name().to_string(),
                problem: format!("joint '{}' has no multibody joint", robot.joints()[j].name),
            })?;
            let handle = handles.joints[pos].joint.ok_or_else(|| Error::ArmBuild {
                robot: robot.name().to_string(),
                problem: format!("joint '{}' could not be inserted as a multibody joint", robot.joints()[j].name),
            })?;
            dof_joints.push(handle);
        }
        let dof_links = dof_joints.iter().map(|h| world.multibody_joints.get(*h).map_or(0, |(_, id)| id)).collect();
        let mut arm = Arm {
            which,
            robot,
            world_from_root,
            bodies,
            dof_joints,
            dof_links,
            command: q0.clone(),
            motor_target: q0.clone(),
            interpolation_left: 0.0,
            stiffness: stiffness as f32,
            damping: damping as f32,
        };
        arm.teleport(&q0, world);
        Ok(arm)
    }

    /// The arm of scene `kind` (its robot, root pose, home configuration and the spec's motor
    /// gains), inserted into `world`: what [`crate::Scene::new`] builds in arm mode.
    pub fn for_scene(kind: crate::SceneKind, spec: &crate::SceneSpec, world: &mut PhysicsWorld) -> Result<Arm> {
        let which = crate::scene_robot(kind);
        let home = home_joints(&Robot::builtin(which), spec)?;
        let params = spec.arm();
        Arm::insert(which, crate::robot_root_pose(spec), &home, params.stiffness, params.damping, world)
    }

    /// Number of actuated joints.
    pub fn dof(&self) -> usize {
        self.dof_joints.len()
    }

    /// Sets the joints to `q` at once (no dynamics), with zero velocity, and the command to `q`.
    pub fn teleport(&mut self, q: &[f64], world: &mut PhysicsWorld) {
        let current = self.joint_positions(world);
        let (mb, _) = world.multibody_joints.get_mut(self.dof_joints[0]).expect("arm multibody");
        let mut disp = DVector::zeros(mb.ndofs());
        for (k, &link_id) in self.dof_links.iter().enumerate() {
            if let Some(link) = mb.link(link_id) {
                disp[link.assembly_id()] = (q[k] - current[k]) as f32;
            }
        }
        mb.apply_displacements(disp.as_slice());
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(&world.bodies, true);
        mb.update_rigid_bodies(&mut world.bodies, false);
        self.command = q.to_vec();
        self.motor_target = q.to_vec();
        self.interpolation_left = 0.0;
        self.apply_motors(world);
    }

    /// Sets the commanded joint positions (clamped into the position limits); the motor targets
    /// move towards them at the velocity limits.
    pub fn set_command(&mut self, q: &[f64]) -> Result<()> {
        self.set_command_over(q, 0.0)
    }

    /// Sets the commanded joint positions (clamped into the position limits), to be reached
    /// `duration` seconds from now: the motor targets move towards them uniformly over that time
    /// (a joint-space straight line at constant speed, as a robot's position-streaming interface
    /// interpolates between set-points sent once per control period), never faster than the
    /// velocity limits allow; 0: at those limits, as [`Arm::set_command`].
    pub fn set_command_over(&mut self, q: &[f64], duration: f64) -> Result<()> {
        self.command = self.robot.clamp_to_limits(q)?;
        self.interpolation_left = if duration.is_finite() { duration.max(0.0) } else { 0.0 };
        Ok(())
    }

    /// The commanded joint positions.
    pub fn command(&self) -> &[f64] {
        &self.command
    }

    /// Whether the motor targets have reached the command: the velocity-limited motion towards
    /// it is done (the joints then follow the targets within the motors' lag).
    pub fn command_reached(&self) -> bool {
        self.command.iter().zip(&self.motor_target).all(|(c, t)| (c - t).abs() <= 1e-9)
    }

    /// Moves the motor targets towards the command, and writes them to the motors. Called once
    /// per physics step, before the step. While a command set with [`Arm::set_command_over`] is
    /// being interpolated, each step covers its share of the time left.
    ///
    /// The motion is synchronised, as a cobot controller's is: when some joint would exceed its
    /// velocity limit × `dt`, every joint's step is scaled by the same factor, so the targets move
    /// along the straight line in joint space towards the command (a per-joint clamp would bend
    /// that line, and with it the tool's path).
    pub fn update_motors(&mut self, dt: f64, world: &mut PhysicsWorld) {
        // Interpolating: the share of the way left that this step covers (1 on its last step).
        let mut scale: f64 = if self.interpolation_left > dt { dt / self.interpolation_left } else { 1.0 };
        self.interpolation_left = (self.interpolation_left - dt).max(0.0);
        for (k, joint) in self.robot.actuated_joints().enumerate() {
            let step = joint.limits.expect("limits").velocity * dt;
            let delta = (self.command[k] - self.motor_target[k]).abs();
            if delta * scale > step {
                scale = step / delta;
            }
        }
        for k in 0..self.motor_target.len() {
            self.motor_target[k] += (self.command[k] - self.motor_target[k]) * scale;
        }
        self.apply_motors(world);
    }

    fn apply_motors(&self, world: &mut PhysicsWorld) {
        for (k, joint) in self.robot.actuated_joints().enumerate() {
            let effort = joint.limits.expect("limits").effort;
            let Some((mb, link_id)) = world.multibody_joints.get_mut(self.dof_joints[k]) else { continue };
            if let Some(link) = mb.link_mut(link_id) {
                link.joint.data.set_motor_position(
                    JointAxis::AngX,
                    self.motor_target[k] as f32,
                    self.stiffness,
                    self.damping,
                );
                link.joint.data.set_motor_max_force(JointAxis::AngX, effort as f32);
            }
        }
    }

    /// A value per actuated joint, read from its multibody link (0 if the link is gone).
    fn per_joint(&self, world: &PhysicsWorld, read: impl Fn(&Multibody, &MultibodyLink) -> f64) -> Vec<f64> {
        self.dof_joints
            .iter()
            .map(|h| {
                world.multibody_joints.get(*h).and_then(|(mb, id)| mb.link(id).map(|l| read(mb, l))).unwrap_or(0.0)
            })
            .collect()
    }

    /// The joint positions of the simulated arm, rad.
    pub fn joint_positions(&self, world: &PhysicsWorld) -> Vec<f64> {
        self.per_joint(world, |_, l| l.joint.coords()[3] as f64)
    }

    /// The joint velocities of the simulated arm, rad/s.
    pub fn joint_velocities(&self, world: &PhysicsWorld) -> Vec<f64> {
        self.per_joint(world, |mb, l| mb.joint_velocity(l).get(0).copied().unwrap_or(0.0) as f64)
    }

    /// World pose of every arm body's link frame, as `(robot link index, world_from_link)`.
    pub fn link_poses(&self, world: &PhysicsWorld) -> Vec<(usize, Isometry3<f64>)> {
        self.bodies.iter().map(|b| (b.link, to_iso(world.bodies[b.body].position()))).collect()
    }

    /// World pose of any robot link (also frames without a body), from the simulated joints.
    pub fn link_pose(&self, link: usize, world: &PhysicsWorld) -> Isometry3<f64> {
        // Use the nearest simulated ancestor body, then our FK for the fixed offsets below it.
        let q = self.joint_positions(world);
        let fk = self.robot.link_poses_unchecked(&q);
        let mut l = link;
        loop {
            if let Some(b) = self.bodies.iter().find(|b| b.link == l) {
                let world_from_body = to_iso(world.bodies[b.body].position());
                return world_from_body * fk[l].inverse() * fk[link];
            }
            match self.robot.links()[l].parent_joint {
                Some(j) => l = self.robot.joints()[j].parent,
                None => return self.world_from_root * fk[link],
            }
        }
    }
}

/// The spec's home configuration for `robot`: one `arm.home.<joint>` key per actuated joint, in
/// the robot's joint order, each within the joint's limits (an error names the key).
pub fn home_joints(robot: &Robot, spec: &crate::SceneSpec) -> Result<Vec<f64>> {
    let home = spec.arm().home;
    let names: Vec<&str> = robot.actuated_joints().map(|j| j.name.as_str()).collect();
    let given: Vec<&str> = home.iter().map(|(n, _)| n.as_str()).collect();
    if names != given {
        return Err(Error::Layout(format!(
            "arm.home: keys {given:?} do not name the joints of '{}' in order ({names:?})",
            robot.name()
        )));
    }
    for ((name, v), lim) in home.iter().zip(robot.limits()) {
        if *v < lim.lower || *v > lim.upper {
            return Err(Error::Layout(format!(
                "arm.home.{name} = {v} is outside the joint's limits [{}, {}]",
                lim.lower, lim.upper
            )));
        }
    }
    Ok(home.iter().map(|(_, v)| *v).collect())
}
