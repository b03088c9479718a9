//! The two task scenes as Rapier worlds: stepping, grasping, queries, snapshots (the layout is
//! built in [`build`]).

mod build;

use build::{check_onion_layout, look_at};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rapier3d::parry::query::{self, ShapeCastOptions};
use rapier3d::prelude::*;
use virl_robots::Builtin;

use crate::arm::{ARM_GROUP, Arm, FIXTURE_GROUP, OBJECT_GROUP, PARTICLE_GROUP};
use crate::convert::{to_iso, to_pose, to_vec3, to_vector};
use crate::spec::{SceneKind, SceneSpec};
use crate::world::{EffectorMode, Fixture, Object, ObjectKind, Particle, Region, RegionBox};
use crate::{Error, Result};

/// How much faster than the grip carries it a held object that lagged behind may move to catch
/// up, m/s.
const CATCH_UP_SPEED: f64 = 0.5;

/// An object released by the arm's gripper goes through the arm until no arm collider is within
/// this distance of it, m (the grasp assist holds an object where it was caught, and a held
/// object lagging the TCP sits partly inside the gripper's shapes; released there, the solver
/// left it pinned in the gripper, which then dragged it along).
pub const RELEASE_CLEARANCE: f64 = 0.005;

/// How fast the grasp assist's jaws, closing on a bottle, slide it across until its axis is
/// between them, m/s.
pub const JAW_CENTRING_SPEED: f64 = 0.2;

#[derive(Clone, Debug)]
struct Held {
    object: usize,
    holder_from_object: Isometry3<f64>,
    /// Where the closing jaws take the object in the holder's frame (a bottle's axis between
    /// them); `None` once it is there.
    centred: Option<Vector3<f64>>,
}

/// Moves contacts with the belt along the belt direction (a conveyor as a contact hook).
#[derive(Clone, Copy, Debug)]
struct ConveyorHooks {
    belt: Option<ColliderHandle>,
    velocity: Vector,
}

impl PhysicsHooks for ConveyorHooks {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        let Some(belt) = self.belt else { return };
        // Tangent velocity: the desired velocity of body 1's contact point relative to body 2's
        // (sign checked by the belt-speed test).
        let sign = if context.collider1 == belt {
            1.0
        } else if context.collider2 == belt {
            -1.0
        } else {
            return;
        };
        let v = self.velocity * sign;
        if let Some(m) = context.rigid_mut() {
            for c in m.solver_contacts.iter_mut() {
                c.tangent_velocity = v;
            }
        }
    }
}

/// A copy of the whole physical state, for [`Scene::restore`].
#[derive(Clone)]
pub struct Snapshot {
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    arm: Option<Arm>,
    hand_pose: Isometry3<f64>,
    hand_target: Isometry3<f64>,
    held: Option<Held>,
    clearing: Vec<usize>,
    time: f64,
    steps: u64,
}

/// One of the two task scenes, simulated.
pub struct Scene {
    /// Which scene.
    pub kind: SceneKind,
    /// The validated spec it was built from.
    pub spec: SceneSpec,
    /// The seed it was built with.
    pub seed: u64,
    /// Who moves the end effector.
    pub mode: EffectorMode,
    world: PhysicsWorld,
    hooks: ConveyorHooks,
    arm: Option<Arm>,
    objects: Vec<Object>,
    particles: Vec<Particle>,
    fixtures: Vec<Fixture>,
    regions: Vec<RegionBox>,
    held: Option<Held>,
    /// Objects released by the arm that do not collide with it yet ([`RELEASE_CLEARANCE`]).
    clearing: Vec<usize>,
    /// The free hand (hand mode): current and target pose of the TCP, world.
    hand_pose: Isometry3<f64>,
    hand_target: Isometry3<f64>,
    camera: Isometry3<f64>,
    /// Last TCP pose, for the release velocity.
    prev_tcp: Isometry3<f64>,
    time: f64,
    steps: u64,
}

/// Where the robot's root stands: `world_from_root` from the spec's `arm.base_*` (facing +x).
pub fn robot_root_pose(spec: &SceneSpec) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(spec.arm().base), UnitQuaternion::identity())
}

/// The robot of each scene.
pub fn scene_robot(kind: SceneKind) -> Builtin {
    match kind {
        SceneKind::Onion => Builtin::Sawyer,
        SceneKind::Pour => Builtin::LbrIisy,
    }
}

impl Scene {
    /// Builds a scene from a validated spec. Same spec and seed, same scene, bit for bit.
    pub fn new(spec: &SceneSpec, seed: u64, mode: EffectorMode) -> Result<Scene> {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        let physics = spec.physics();
        world.integration_parameters.dt = physics.dt as f32;
        world.integration_parameters.num_solver_iterations = physics.solver_iterations;
        let mut scene = Scene {
            kind: spec.kind,
            spec: spec.clone(),
            seed,
            mode,
            world,
            hooks: ConveyorHooks { belt: None, velocity: Vector::ZERO },
            arm: None,
            objects: Vec::new(),
            particles: Vec::new(),
            fixtures: Vec::new(),
            regions: Vec::new(),
            held: None,
            clearing: Vec::new(),
            hand_pose: Isometry3::identity(),
            hand_target: Isometry3::identity(),
            camera: Isometry3::identity(),
            prev_tcp: Isometry3::identity(),
            time: 0.0,
            steps: 0,
        };
        scene.add_floor();
        let mut rng = StdRng::seed_from_u64(seed);
        if let Some(onion) = spec.onion() {
            check_onion_layout(&onion, spec.object_count())?;
            scene.build_onion(&onion, &mut rng);
        }
        if let Some(pour) = spec.pour() {
            scene.build_pour(&pour, &mut rng);
        }
        let camera = spec.camera();
        scene.camera = look_at(camera.eye, camera.target);
        let kind = spec.kind;
        match mode {
            EffectorMode::Arm => {
                scene.arm = Some(Arm::for_scene(kind, spec, &mut scene.world)?);
            }
            EffectorMode::Hand => {
                // The hand starts where the arm's TCP would be at home, as it would be turned
                // (pointing down on the onion line, level on the pouring table).
                let robot = virl_robots::Robot::builtin(scene_robot(kind));
                let tcp = robot.link_index(scene_robot(kind).tcp_link())?;
                let fk = robot.link_poses(&crate::arm::home_joints(&robot, spec)?)?;
                scene.hand_pose = robot_root_pose(spec) * fk[tcp];
                scene.hand_target = scene.hand_pose;
            }
        }
        scene.prev_tcp = scene.tcp_pose();
        Ok(scene)
    }

    /// Advances the physics by one timestep.
    ///
    /// The arm's motor targets move towards the command first, a held object follows the gripper
    /// (one step behind), the hand moves to its target (hand mode). An error is returned if the
    /// physics produced a non-finite state (Rapier quarantined a body).
    pub fn step(&mut self) -> Result<()> {
        let dt = self.dt();
        if let Some(arm) = self.arm.as_mut() {
            arm.update_motors(dt, &mut self.world);
        } else {
            self.hand_pose = self.hand_target;
        }
        let tcp = self.tcp_pose();
        if let Some(held) = self.held.as_mut()
            && let Some(to) = held.centred
        {
            let at = &mut held.holder_from_object.translation.vector;
            let d = to - *at;
            let step = JAW_CENTRING_SPEED * dt;
            if d.norm() <= step {
                *at = to;
                held.centred = None;
            } else {
                *at += d * (step / d.norm());
            }
        }
        if let Some(held) = &self.held {
            let target = tcp * held.holder_from_object;
            let target = if self.spec.held_collides() {
                // A held object that lagged catches up at most this much faster than the grip
                // carries it, so it does not strike what it meets at the speed of a jump.
                let carried = (self.prev_tcp * held.holder_from_object).translation.vector;
                let travel = (target.translation.vector - carried).norm() + CATCH_UP_SPEED * dt;
                self.held_motion(held.object, &target, travel)
            } else {
                target
            };
            let body = self.objects[held.object].body;
            self.world.bodies[body].set_next_kinematic_position(to_pose(&target));
        }
        self.prev_tcp = tcp;
        self.world.step_with_events(&self.hooks, &());
        self.time += dt;
        self.steps += 1;
        self.update_clearing();
        let q = self.world.quarantine();
        if !q.is_empty() {
            let names: Vec<String> = q
                .bodies()
                .iter()
                .map(|h| {
                    self.objects.iter().find(|o| o.body == *h).map_or_else(|| format!("{h:?}"), |o| o.name.clone())
                })
                .collect();
            return Err(Error::Diverged { time: self.time, bodies: names });
        }
        Ok(())
    }

    /// Gives the arm's collisions back to the released objects now clear of it.
    fn update_clearing(&mut self) {
        if self.clearing.is_empty() {
            return;
        }
        let filter = QueryFilter {
            groups: Some(InteractionGroups::new(OBJECT_GROUP, ARM_GROUP, InteractionTestMode::And)),
            ..QueryFilter::default()
        };
        let queries = self.world.query_pipeline_with_filter(filter);
        let m = RELEASE_CLEARANCE as f32;
        let near = |i: usize| {
            let c = &self.world.colliders[self.objects[i].collider];
            let aabb = c.compute_aabb().loosened(m);
            queries.intersect_aabb_conservative(aabb).any(|(_, arm)| {
                query::distance(c.position(), c.shape(), arm.position(), arm.shape()).map_or(true, |d| d.distance < m)
            })
        };
        let clear: Vec<usize> = self.clearing.iter().copied().filter(|&i| !near(i)).collect();
        for &i in &clear {
            let collider = self.objects[i].collider;
            self.world.colliders[collider].set_collision_groups(object_groups());
        }
        self.clearing.retain(|k| !clear.contains(k));
    }

    /// Where a held object goes this step when the grip takes it towards `target`: it turns as
    /// the grip does, but its translation stops at the fixtures and the other objects it would
    /// run into, sliding along their surfaces (up to three contacts per step). A held object
    /// is a kinematic body (the grasp assist), which the solver would otherwise push through
    /// the tray's floor or into an onion lying there, and which, released while overlapping,
    /// the solver throws out; held this way it lags the grip while blocked (a compliant
    /// grip) and follows again once the grip moves away, moving at most `travel` this step.
    /// Particles and the arm do not block it.
    fn held_motion(&self, object: usize, target: &Isometry3<f64>, travel: f64) -> Isometry3<f64> {
        let o = &self.objects[object];
        let body = &self.world.bodies[o.body];
        let collider = &self.world.colliders[o.collider];
        let from = to_iso(body.position());
        let body_from_collider = from.inverse() * to_iso(collider.position());
        let filter = QueryFilter {
            groups: Some(InteractionGroups::new(
                OBJECT_GROUP,
                FIXTURE_GROUP.union(OBJECT_GROUP),
                InteractionTestMode::And,
            )),
            exclude_collider: Some(o.collider),
            exclude_rigid_body: Some(o.body),
            ..QueryFilter::default()
        };
        let queries = self.world.query_pipeline_with_filter(filter);
        let mut at = from.translation.vector;
        let mut remaining = target.translation.vector - at;
        let mut blocked = remaining.norm() > travel;
        if blocked {
            remaining *= travel / remaining.norm();
        }
        for _ in 0..3 {
            let length = remaining.norm();
            if length < 1e-7 {
                break;
            }
            let dir = remaining / length;
            let pose = Isometry3::from_parts(Translation3::from(at), target.rotation) * body_from_collider;
            let options = ShapeCastOptions {
                max_time_of_impact: length as f32,
                target_distance: 0.0,
                stop_at_penetration: false,
                compute_impact_geometry_on_penetration: true,
            };
            match queries.cast_shape(&to_pose(&pose), to_vector(&dir), collider.shape(), options) {
                None => {
                    at += remaining;
                    break;
                }
                Some((_, hit)) => {
                    blocked = true;
                    let toi = (hit.time_of_impact as f64).clamp(0.0, length);
                    at += dir * toi;
                    remaining -= dir * toi;
                    // Keep only the part of the rest that does not go into the surface hit.
                    let normal = to_vec3(hit.normal1);
                    let into = remaining.dot(&normal);
                    if into < 0.0 {
                        remaining -= normal * into;
                    }
                }
            }
        }
        if !blocked {
            // Unobstructed: exactly where the grip takes it.
            return *target;
        }
        Isometry3::from_parts(Translation3::from(at), target.rotation)
    }

    /// Steps until `seconds` more of simulated time have passed.
    pub fn run_for(&mut self, seconds: f64) -> Result<()> {
        let n = (seconds / self.dt()).round() as u64;
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    /// Physics timestep, s.
    pub fn dt(&self) -> f64 {
        self.world.integration_parameters.dt as f64
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Physics steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The arm (arm mode).
    pub fn arm(&self) -> Option<&Arm> {
        self.arm.as_ref()
    }

    /// The Rapier world (read-only), for queries.
    pub fn world(&self) -> &PhysicsWorld {
        &self.world
    }

    /// The objects, in spawn order.
    pub fn objects(&self) -> &[Object] {
        &self.objects
    }

    /// The liquid particles.
    pub fn particles(&self) -> &[Particle] {
        &self.particles
    }

    /// The static fixtures.
    pub fn fixtures(&self) -> &[Fixture] {
        &self.fixtures
    }

    /// The region boxes, in lookup order.
    pub fn regions(&self) -> &[RegionBox] {
        &self.regions
    }

    /// The region box of `region`, if the scene has one.
    pub fn region_box(&self, region: Region) -> Option<&RegionBox> {
        self.regions.iter().find(|r| r.region == region)
    }

    /// The camera rig pose (`world_from_camera`; camera x right, y down, z forward).
    pub fn camera_pose(&self) -> Isometry3<f64> {
        self.camera
    }

    /// Conveyor speed along −y, m/s (0 in the pour scene).
    pub fn conveyor_speed(&self) -> f64 {
        -self.hooks.velocity.y as f64
    }

    /// Sets the arm's joint command (arm mode; clamped to the position limits, rate-limited to
    /// the velocity limits as the physics steps).
    pub fn set_arm_command(&mut self, q: &[f64]) -> Result<()> {
        self.set_arm_command_over(q, 0.0)
    }

    /// Sets the arm's joint command to be reached `duration` seconds from now, the joints moving
    /// uniformly towards it meanwhile within their velocity limits (arm mode; see
    /// [`crate::arm::Arm::set_command_over`]): how a controller streaming one set-point per
    /// control period drives the arm.
    pub fn set_arm_command_over(&mut self, q: &[f64], duration: f64) -> Result<()> {
        match self.arm.as_mut() {
            Some(arm) => Ok(arm.set_command_over(q, duration)?),
            None => Err(Error::WrongMode { wanted: EffectorMode::Arm, mode: self.mode }),
        }
    }

    /// Whether the arm's motion towards its command is done (arm mode; see
    /// [`crate::arm::Arm::command_reached`]); `None` in hand mode.
    pub fn arm_command_reached(&self) -> Option<bool> {
        self.arm.as_ref().map(|a| a.command_reached())
    }

    /// The simulated arm joint positions (arm mode).
    pub fn arm_joints(&self) -> Option<Vec<f64>> {
        self.arm.as_ref().map(|a| a.joint_positions(&self.world))
    }

    /// Sets the free hand's TCP pose for the next step (hand mode).
    pub fn set_hand_target(&mut self, pose: Isometry3<f64>) -> Result<()> {
        if self.mode != EffectorMode::Hand {
            return Err(Error::WrongMode { wanted: EffectorMode::Hand, mode: self.mode });
        }
        let finite = pose.translation.vector.iter().chain(pose.rotation.coords.iter()).all(|x| x.is_finite());
        if !finite {
            return Err(Error::NonFinite { what: "hand target pose" });
        }
        self.hand_target = pose;
        Ok(())
    }

    /// World pose of the tool centre point (between the gripper fingers, or the free hand).
    pub fn tcp_pose(&self) -> Isometry3<f64> {
        match &self.arm {
            Some(arm) => {
                let tcp = arm.robot.link_index(arm.which.tcp_link()).expect("tcp link");
                arm.link_pose(tcp, &self.world)
            }
            None => self.hand_pose,
        }
    }

    /// World pose of an object.
    pub fn object_pose(&self, object: usize) -> Isometry3<f64> {
        to_iso(self.world.bodies[self.objects[object].body].position())
    }

    /// World velocity of an object, m/s.
    pub fn object_velocity(&self, object: usize) -> Vector3<f64> {
        to_vec3(self.world.bodies[self.objects[object].body].linvel())
    }

    /// Index of the held object.
    pub fn held(&self) -> Option<usize> {
        self.held.as_ref().map(|h| h.object)
    }

    /// Closes the gripper: attaches the nearest object whose grasp point is within
    /// `grasp.radius` of the TCP (an onion's centre; the nearest point of a bottle's axis).
    /// Returns the object, or `None` when nothing is close enough.
    ///
    /// **Grasp assist.** The attached object becomes a kinematic body that follows the TCP with
    /// the relative pose it had at the grasp (one physics step behind), and stops colliding with
    /// the arm; it is a dynamic body again on [`Scene::release`]. With `grasp.held_collides`
    /// (the onion line's default) it does not pass through the fixtures or the other objects:
    /// pressed against them it stops (sliding along their surfaces) and lags the TCP until the
    /// TCP moves away, as in a compliant grip; without it (the pouring table's default) it
    /// passes through them. A bottle caught off its axis across the jaws (along the tool's y
    /// axis, horizontal in the side grasp) is slid by them, at [`JAW_CENTRING_SPEED`], until its
    /// axis is between them, as closing fingers or a parallel gripper push a cylinder; along
    /// the approach it stays where it was caught, and so do onions.
    pub fn grasp(&mut self) -> Option<usize> {
        if self.held.is_some() {
            return self.held();
        }
        let tcp = self.tcp_pose();
        let p = tcp.translation.vector;
        let radius = self.spec.grasp_radius();
        let mut best: Option<(usize, f64)> = None;
        for (i, o) in self.objects.iter().enumerate() {
            let pose = self.object_pose(i);
            let d = match o.kind {
                ObjectKind::Onion { .. } => (pose.translation.vector - p).norm(),
                ObjectKind::Bottle { .. } => {
                    let axis = pose.rotation * Vector3::z();
                    let rel = p - pose.translation.vector;
                    let t = rel.dot(&axis).clamp(-o.half_extents[2], o.half_extents[2]);
                    (rel - axis * t).norm()
                }
            };
            if d <= radius && best.is_none_or(|(_, bd)| d < bd) {
                best = Some((i, d));
            }
        }
        let (object, _) = best?;
        let body = self.objects[object].body;
        let pose = self.object_pose(object);
        self.world.bodies[body].set_body_type(RigidBodyType::KinematicPositionBased, true);
        let collider = self.objects[object].collider;
        self.world.colliders[collider].set_collision_groups(InteractionGroups::new(
            OBJECT_GROUP,
            Group::ALL.difference(ARM_GROUP),
            InteractionTestMode::And,
        ));
        let holder_from_object = tcp.inverse() * pose;
        // Jaws closing across a bottle (along the tool's y axis) push it until its axis is
        // between them; along the tool's z axis (the approach) it stays where it was caught.
        // Onions stay where they were caught.
        let centred = match self.objects[object].kind {
            ObjectKind::Bottle { .. } => {
                let mut to = holder_from_object.translation.vector;
                to.y = 0.0;
                Some(to)
            }
            ObjectKind::Onion { .. } => None,
        };
        self.held = Some(Held { object, holder_from_object, centred });
        self.clearing.retain(|&k| k != object);
        Some(object)
    }

    /// Opens the gripper: the held object becomes dynamic again, with the gripper's velocity.
    pub fn release(&mut self) -> Option<usize> {
        let held = self.held.take()?;
        let o = &self.objects[held.object];
        let (body, collider) = (o.body, o.collider);
        let vel = self.world.bodies[body].linvel();
        let angvel = self.world.bodies[body].angvel();
        self.world.bodies[body].set_body_type(RigidBodyType::Dynamic, true);
        self.world.bodies[body].set_linvel(vel, true);
        self.world.bodies[body].set_angvel(angvel, true);
        if self.arm.is_some() {
            // Out of the arm's collisions (as while held) until it is clear of the gripper.
            self.clearing.push(held.object);
        } else {
            self.world.colliders[collider].set_collision_groups(object_groups());
        }
        Some(held.object)
    }

    /// The objects the arm released that still go through it: until no arm collider is within
    /// [`RELEASE_CLEARANCE`] of them.
    pub fn clearing(&self) -> &[usize] {
        &self.clearing
    }

    /// Which region an object's centre is in ([`Region::Held`] while held).
    pub fn region_of(&self, object: usize) -> Region {
        if self.held() == Some(object) {
            return Region::Held;
        }
        self.region_at(&self.object_pose(object).translation.vector)
    }

    /// The region containing a world point (the first box in [`Scene::regions`] that does).
    pub fn region_at(&self, p: &Vector3<f64>) -> Region {
        self.regions.iter().find(|r| r.contains(p)).map_or(Region::Elsewhere, |r| r.region)
    }

    /// Number of liquid particles whose centre is in `region`.
    pub fn particles_in(&self, region: Region) -> usize {
        let Some(b) = self.region_box(region) else { return 0 };
        self.particles.iter().filter(|p| b.contains(&to_vec3(self.world.bodies[p.body].translation()))).count()
    }

    /// Number of liquid particles still inside bottle `object` (within its inner cylinder).
    pub fn particles_in_bottle(&self, object: usize) -> usize {
        let pose = self.object_pose(object);
        let [r, _, hz] = self.objects[object].half_extents;
        self.particles
            .iter()
            .filter(|p| {
                let local =
                    pose.inverse_transform_point(&Point3::from(to_vec3(self.world.bodies[p.body].translation())));
                local.z.abs() <= hz + 0.005 && (local.x * local.x + local.y * local.y).sqrt() <= r
            })
            .count()
    }

    /// World position of every particle.
    pub fn particle_positions(&self) -> Vec<Vector3<f64>> {
        self.particles.iter().map(|p| to_vec3(self.world.bodies[p.body].translation())).collect()
    }

    /// Casts a ray (world frame, `dir` need not be unit) and returns the distance along the unit
    /// direction to the first surface hit within `max` m, and the object hit (`None` for a
    /// fixture, the arm or liquid). Solid: a ray starting inside a shape hits at 0.
    pub fn cast_ray(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, max: f64) -> Option<(f64, Option<usize>)> {
        let n = dir.norm();
        if !(n > 0.0 && n.is_finite() && max > 0.0 && origin.iter().all(|v| v.is_finite())) {
            return None;
        }
        let ray = Ray::new(to_vector(origin), to_vector(&(dir / n)));
        let (handle, toi) = self.world.query_pipeline().cast_ray(&ray, max as f32, true)?;
        let object = self.objects.iter().position(|o| o.collider == handle);
        Some((toi as f64, object))
    }

    /// A copy of the physical state.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            bodies: self.world.bodies.clone(),
            colliders: self.world.colliders.clone(),
            impulse_joints: self.world.impulse_joints.clone(),
            multibody_joints: self.world.multibody_joints.clone(),
            islands: self.world.islands.clone(),
            broad_phase: self.world.broad_phase.clone(),
            narrow_phase: self.world.narrow_phase.clone(),
            arm: self.arm.clone(),
            hand_pose: self.hand_pose,
            hand_target: self.hand_target,
            held: self.held.clone(),
            clearing: self.clearing.clone(),
            time: self.time,
            steps: self.steps,
        }
    }

    /// Restores a snapshot taken from this scene. Stepping on from it repeats the original run
    /// bit for bit.
    pub fn restore(&mut self, s: &Snapshot) {
        self.world.bodies = s.bodies.clone();
        self.world.colliders = s.colliders.clone();
        self.world.impulse_joints = s.impulse_joints.clone();
        self.world.multibody_joints = s.multibody_joints.clone();
        self.world.islands = s.islands.clone();
        self.world.broad_phase = s.broad_phase.clone();
        self.world.narrow_phase = s.narrow_phase.clone();
        self.world.physics_pipeline = PhysicsPipeline::new();
        self.world.ccd_solver = CCDSolver::new();
        self.arm = s.arm.clone();
        self.hand_pose = s.hand_pose;
        self.hand_target = s.hand_target;
        self.held = s.held.clone();
        self.clearing = s.clearing.clone();
        self.time = s.time;
        self.steps = s.steps;
        self.prev_tcp = self.tcp_pose();
    }

    /// A 64-bit FNV-1a hash of every body's pose and velocity bits (and the held object). Equal
    /// hashes mean bit-identical physical states.
    pub fn state_hash(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |x: u32| {
            for b in x.to_le_bytes() {
                h ^= b as u64;
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        };
        for (_, b) in self.world.bodies.iter() {
            let p = b.position();
            for v in [
                p.translation.x,
                p.translation.y,
                p.translation.z,
                p.rotation.x,
                p.rotation.y,
                p.rotation.z,
                p.rotation.w,
            ] {
                eat(v.to_bits());
            }
            let (lv, av) = (b.linvel(), b.angvel());
            for v in [lv.x, lv.y, lv.z, av.x, av.y, av.z] {
                eat(v.to_bits());
            }
        }
        eat(self.held.as_ref().map_or(u32::MAX, |h| h.object as u32));
        let hp = self.hand_pose.translation.vector;
        for v in [hp.x, hp.y, hp.z] {
            eat((v as f32).to_bits());
        }
        h
    }
}

fn fixture_groups() -> InteractionGroups {
    InteractionGroups::new(FIXTURE_GROUP, Group::ALL, InteractionTestMode::And)
}

fn object_groups() -> InteractionGroups {
    InteractionGroups::new(OBJECT_GROUP, Group::ALL, InteractionTestMode::And)
}

fn particle_groups() -> InteractionGroups {
    // Particles touch fixtures, bottles and each other, not the arm.
    InteractionGroups::new(PARTICLE_GROUP, Group::ALL.difference(ARM_GROUP), InteractionTestMode::And)
}
