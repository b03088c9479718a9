//! The two task scenes as Rapier worlds: layout, stepping, grasping, queries, snapshots.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rapier3d::prelude::*;
use serde::Serialize;
use virl_robots::Builtin;

use crate::arm::{ARM_GROUP, Arm, FIXTURE_GROUP, OBJECT_GROUP, PARTICLE_GROUP};
use crate::convert::{to_iso, to_pose, to_vec3, to_vector};
use crate::spec::{OnionParams, PourParams, SceneKind, SceneSpec};
use crate::{Error, Result};

/// Who moves the end effector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum EffectorMode {
    /// The scene's cobot, as a multibody with joint motors.
    Arm,
    /// A free kinematic hand (no arm in the world): fast, for demonstrations and IRL training.
    Hand,
}

/// A named place in the scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Region {
    /// On the conveyor belt.
    Belt,
    /// In the bin.
    Bin,
    /// In the good zone at the belt's far corner.
    GoodZone,
    /// In the blue container.
    BlueContainer,
    /// In the black container.
    BlackContainer,
    /// On the table.
    Table,
    /// Held by the gripper.
    Held,
    /// Anywhere else (the floor, mid-air).
    Elsewhere,
}

impl Region {
    /// The region's name.
    pub fn name(self) -> &'static str {
        match self {
            Region::Belt => "belt",
            Region::Bin => "bin",
            Region::GoodZone => "good_zone",
            Region::BlueContainer => "blue_container",
            Region::BlackContainer => "black_container",
            Region::Table => "table",
            Region::Held => "held",
            Region::Elsewhere => "elsewhere",
        }
    }
}

/// Colour of a bottle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BottleColor {
    /// Pours into the black container.
    Red,
    /// Pours into the blue container.
    Blue,
}

impl BottleColor {
    /// The container its liquid belongs in: blue → the blue container, red → the black one.
    pub fn container(self) -> Region {
        match self {
            BottleColor::Blue => Region::BlueContainer,
            BottleColor::Red => Region::BlackContainer,
        }
    }

    /// The other container (pouring there is wrong).
    pub fn wrong_container(self) -> Region {
        match self {
            BottleColor::Blue => Region::BlackContainer,
            BottleColor::Red => Region::BlueContainer,
        }
    }
}

/// What an object is.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum ObjectKind {
    /// An onion; a blemished one has a blemish patch facing `blemish_dir` (body frame).
    Onion {
        /// Whether it has a blemish.
        blemished: bool,
        /// Unit outward normal of the blemish patch, body frame (horizontal: the onion's side).
        blemish_dir: [f64; 3],
    },
    /// A bottle holding liquid particles.
    Bottle {
        /// Its colour.
        color: BottleColor,
    },
}

/// A manipulable object.
#[derive(Clone, Debug, Serialize)]
pub struct Object {
    /// Name, e.g. `onion_0`.
    pub name: String,
    /// What it is.
    pub kind: ObjectKind,
    /// Half extents for drawing (x, y, z in the body frame), m.
    pub half_extents: [f64; 3],
    /// The Rapier body.
    #[serde(skip)]
    pub body: RigidBodyHandle,
    /// Its collider.
    #[serde(skip)]
    pub collider: ColliderHandle,
}

/// A shape of a static fixture, for drawing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FixtureShape {
    /// Box with half extents, m.
    Box([f64; 3]),
    /// Cylinder along z: radius and half height, m.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Half height, m.
        half_height: f64,
    },
}

/// A static part of the scene (belt, table, bin wall, ...).
#[derive(Clone, Debug)]
pub struct Fixture {
    /// Name, e.g. `bin/wall_0`.
    pub name: String,
    /// Shape.
    pub shape: FixtureShape,
    /// World pose.
    pub pose: Isometry3<f64>,
    /// RGBA colour, 0..1.
    pub rgba: [f32; 4],
}

/// An axis-aligned box that defines a [`Region`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegionBox {
    /// The region.
    pub region: Region,
    /// Lower corner, world, m.
    pub min: Vector3<f64>,
    /// Upper corner, world, m.
    pub max: Vector3<f64>,
}

impl RegionBox {
    /// Whether a point lies inside (inclusive).
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }

    /// Centre of the box.
    pub fn center(&self) -> Vector3<f64> {
        (self.min + self.max) / 2.0
    }
}

/// A liquid particle and the bottle it started in.
#[derive(Clone, Copy, Debug)]
pub struct Particle {
    /// The Rapier body.
    pub body: RigidBodyHandle,
    /// Index of the bottle in [`Scene::objects`].
    pub bottle: usize,
}

#[derive(Clone, Debug)]
struct Held {
    object: usize,
    holder_from_object: Isometry3<f64>,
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

const BELT_THICKNESS: f64 = 0.05;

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
                // The hand starts where the arm's TCP would be at home, pointing down.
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

    fn add_floor(&mut self) {
        self.add_box("floor", [0.0, 0.0, -0.05], [3.0, 3.0, 0.05], [0.55, 0.55, 0.55, 1.0]);
    }

    /// Adds a fixed box fixture; returns its collider.
    fn add_box(&mut self, name: &str, center: [f64; 3], half: [f64; 3], rgba: [f32; 4]) -> ColliderHandle {
        let pose = Isometry3::translation(center[0], center[1], center[2]);
        let c = ColliderBuilder::cuboid(half[0] as f32, half[1] as f32, half[2] as f32)
            .position(to_pose(&pose))
            .friction(0.8)
            .collision_groups(fixture_groups());
        self.fixtures.push(Fixture { name: name.to_string(), shape: FixtureShape::Box(half), pose, rgba });
        self.world.colliders.insert(c)
    }

    /// An open-top box: floor and four walls. `center` is the floor's centre on its top surface.
    fn add_open_box(
        &mut self,
        name: &str,
        center: [f64; 3],
        inner_half: [f64; 2],
        wall_height: f64,
        wall: f64,
        rgba: [f32; 4],
    ) -> RegionBox {
        let [cx, cy, z0] = center;
        let [hx, hy] = inner_half;
        let t = wall / 2.0;
        self.add_box(&format!("{name}/floor"), [cx, cy, z0 - t], [hx + wall, hy + wall, t], rgba);
        let hz = wall_height / 2.0;
        self.add_box(&format!("{name}/wall_x_neg"), [cx - hx - t, cy, z0 + hz], [t, hy + wall, hz], rgba);
        self.add_box(&format!("{name}/wall_x_pos"), [cx + hx + t, cy, z0 + hz], [t, hy + wall, hz], rgba);
        self.add_box(&format!("{name}/wall_y_neg"), [cx, cy - hy - t, z0 + hz], [hx, t, hz], rgba);
        self.add_box(&format!("{name}/wall_y_pos"), [cx, cy + hy + t, z0 + hz], [hx, t, hz], rgba);
        RegionBox {
            region: Region::Elsewhere,
            min: Vector3::new(cx - hx, cy - hy, z0 - 0.01),
            max: Vector3::new(cx + hx, cy + hy, z0 + wall_height + 0.03),
        }
    }

    fn add_bin(&mut self) {
        let b = self.spec.bin();
        let c = b.floor_center;
        let mut bin =
            self.add_open_box("bin", [c.x, c.y, c.z], b.inner_half, b.wall_height, 0.02, [0.35, 0.25, 0.15, 1.0]);
        bin.region = Region::Bin;
        self.regions.push(bin);
    }

    fn build_onion(&mut self, s: &OnionParams, rng: &mut StdRng) {
        let c = s.conveyor;
        let (speed, top, cx, cy) = (c.speed, c.height, c.center_x, c.center_y);
        let (width, length) = (c.width, c.length);
        let belt = self.add_box(
            "conveyor/belt",
            [cx, cy, top - BELT_THICKNESS / 2.0],
            [width / 2.0, length / 2.0, BELT_THICKNESS / 2.0],
            [0.15, 0.15, 0.15, 1.0],
        );
        self.world.colliders[belt].set_active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS);
        self.world.colliders[belt].set_friction(1.0);
        self.hooks = ConveyorHooks { belt: Some(belt), velocity: Vector::new(0.0, -speed as f32, 0.0) };
        let frame_h = (top - BELT_THICKNESS) / 2.0;
        self.add_box(
            "conveyor/frame",
            [cx, cy, frame_h],
            [width / 2.0 - 0.02, length / 2.0 - 0.05, frame_h],
            [0.45, 0.47, 0.5, 1.0],
        );
        self.regions.push(RegionBox {
            region: Region::Belt,
            min: Vector3::new(cx - width / 2.0, cy - length / 2.0, top - 0.01),
            max: Vector3::new(cx + width / 2.0, cy + length / 2.0, top + 0.15),
        });
        // Downstream (−y), within reach of the robot and of the worker's right hand: a bin on the
        // floor, and the good tray on a stand beside the belt's downstream corner.
        self.add_bin();
        let [good_x, good_y] = s.tray_center;
        let tray_floor = top - s.tray_below_belt;
        let stand_half = s.tray_half_width - 0.01;
        self.add_box(
            "good_zone/stand",
            [good_x, good_y, (tray_floor - 0.02) / 2.0],
            [stand_half, stand_half, (tray_floor - 0.02) / 2.0],
            [0.45, 0.47, 0.5, 1.0],
        );
        let mut good = self.add_open_box(
            "good_zone",
            [good_x, good_y, tray_floor],
            [s.tray_half_width, s.tray_half_width],
            0.05,
            0.02,
            [0.2, 0.6, 0.25, 1.0],
        );
        good.region = Region::GoodZone;
        self.regions.push(good);

        // Onions, from the most downstream one upstream (the belt runs towards -y).
        let count = self.spec.object_count();
        let n_blemished = (s.blemished_fraction * count as f64).round() as usize;
        let mut flags: Vec<bool> = (0..count).map(|i| i < n_blemished).collect();
        flags.shuffle(rng);
        let (r, h, mass, friction) = (s.radius, s.height, s.mass, s.friction);
        let border = (0.4 * r).min(0.45 * h);
        for (i, blemished) in flags.into_iter().enumerate() {
            let jitter = s.jitter;
            let x = cx + if jitter > 0.0 { rng.random_range(-jitter..=jitter) } else { 0.0 };
            let y = s.first_y + i as f64 * s.spacing;
            let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let dir_angle: f64 = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let pose = Isometry3::from_parts(
                Translation3::new(x, y, top + h / 2.0 + 0.001),
                UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
            );
            let body = self.world.bodies.insert(RigidBodyBuilder::dynamic().pose(to_pose(&pose)).can_sleep(false));
            // A round cylinder (Rapier's is along y; turn it to z): flat top and bottom, so it rides the belt.
            let c = ColliderBuilder::round_cylinder((h / 2.0 - border) as f32, (r - border) as f32, border as f32)
                .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0))
                .mass(mass as f32)
                .friction(friction as f32)
                .collision_groups(object_groups());
            let collider = self.world.colliders.insert_with_parent(c, body, &mut self.world.bodies);
            self.objects.push(Object {
                name: format!("onion_{i}"),
                kind: ObjectKind::Onion { blemished, blemish_dir: [dir_angle.cos(), dir_angle.sin(), 0.0] },
                half_extents: [r, r, h / 2.0],
                body,
                collider,
            });
        }
    }

    fn build_pour(&mut self, s: &PourParams, rng: &mut StdRng) {
        let top = s.table_height;
        let table_c = s.table_center;
        let table_half = s.table_half;
        let wood = [0.55, 0.42, 0.3, 1.0];
        self.add_box("table/top", [table_c[0], table_c[1], top - 0.02], [table_half[0], table_half[1], 0.02], wood);
        for (k, (dx, dy)) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)].iter().enumerate() {
            let leg_h = (top - 0.04) / 2.0;
            self.add_box(
                &format!("table/leg_{k}"),
                [table_c[0] + dx * (table_half[0] - 0.03), table_c[1] + dy * (table_half[1] - 0.03), leg_h],
                [0.02, 0.02, leg_h],
                wood,
            );
        }
        self.regions.push(RegionBox {
            region: Region::Table,
            min: Vector3::new(table_c[0] - table_half[0], table_c[1] - table_half[1], top - 0.01),
            max: Vector3::new(table_c[0] + table_half[0], table_c[1] + table_half[1], top + 0.4),
        });
        let (half, wall_h) = (s.container_half_width, s.container_wall_height);
        let [bx, by] = s.blue_container;
        let mut blue = self.add_open_box(
            "blue_container",
            [bx, by, top + 0.01],
            [half, half],
            wall_h,
            0.01,
            [0.15, 0.3, 0.85, 1.0],
        );
        blue.region = Region::BlueContainer;
        let [kx, ky] = s.black_container;
        let mut black = self.add_open_box(
            "black_container",
            [kx, ky, top + 0.01],
            [half, half],
            wall_h,
            0.01,
            [0.08, 0.08, 0.08, 1.0],
        );
        black.region = Region::BlackContainer;
        // Containers before the table, so a particle inside a container counts as in the container.
        self.regions.insert(0, black);
        self.regions.insert(0, blue);
        self.add_bin();

        let count = self.spec.object_count();
        let n_red = (s.red_fraction * count as f64).round() as usize;
        let mut colors: Vec<BottleColor> =
            (0..count).map(|i| if i < n_red { BottleColor::Red } else { BottleColor::Blue }).collect();
        colors.shuffle(rng);
        let (r, h, mass, friction) = (s.bottle_radius, s.bottle_height, s.bottle_mass, s.bottle_friction);
        let wall = 0.006;
        let n_particles = s.particles;
        let (pr, pm) = (s.particle_radius, s.particle_mass);
        for (i, color) in colors.into_iter().enumerate() {
            let y = (i as f64 - (count as f64 - 1.0) / 2.0) * s.bottle_spacing;
            let center = Vector3::new(s.bottles_x, y, top + h / 2.0 + 0.001);
            let body = self.world.bodies.insert(
                RigidBodyBuilder::dynamic().translation(to_vector(&center)).ccd_enabled(true).angular_damping(0.5),
            );
            let collider = self.world.colliders.insert_with_parent(
                bottle_collider(r, h, wall, mass).friction(friction as f32).collision_groups(object_groups()),
                body,
                &mut self.world.bodies,
            );
            self.objects.push(Object {
                name: format!("bottle_{i}"),
                kind: ObjectKind::Bottle { color },
                half_extents: [r, r, h / 2.0],
                body,
                collider,
            });
            // Liquid: layers of particles on a small grid inside the bottle.
            let inner = r - wall - pr - 0.001;
            let per_layer: Vec<(f64, f64)> = if inner > 1.2 * pr {
                let d = (inner * 0.7).min(1.1 * pr);
                vec![(-d, -d), (d, -d), (-d, d), (d, d)]
            } else {
                vec![(0.0, 0.0)]
            };
            for k in 0..n_particles {
                let layer = k / per_layer.len();
                let (dx, dy) = per_layer[k % per_layer.len()];
                let jitter = rng.random_range(-0.1..0.1) * pr;
                let z = -h / 2.0 + wall + pr + 0.001 + layer as f64 * 2.05 * pr;
                let p = center + Vector3::new(dx + jitter, dy - jitter, z);
                let pb =
                    self.world.bodies.insert(RigidBodyBuilder::dynamic().translation(to_vector(&p)).ccd_enabled(true));
                let pc = ColliderBuilder::ball(pr as f32)
                    .mass(pm as f32)
                    .friction(0.05)
                    .restitution(0.0)
                    .collision_groups(particle_groups());
                self.world.colliders.insert_with_parent(pc, pb, &mut self.world.bodies);
                self.particles.push(Particle { body: pb, bottle: i });
            }
        }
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
        if let Some(held) = &self.held {
            let target = tcp * held.holder_from_object;
            let body = self.objects[held.object].body;
            self.world.bodies[body].set_next_kinematic_position(to_pose(&target));
        }
        self.prev_tcp = tcp;
        self.world.step_with_events(&self.hooks, &());
        self.time += dt;
        self.steps += 1;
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
        match self.arm.as_mut() {
            Some(arm) => Ok(arm.set_command(q)?),
            None => Err(Error::WrongMode { wanted: EffectorMode::Arm, mode: self.mode }),
        }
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
    /// the arm; it is a dynamic body again on [`Scene::release`].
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
        self.held = Some(Held { object, holder_from_object: tcp.inverse() * pose });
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
        self.world.colliders[collider].set_collision_groups(object_groups());
        Some(held.object)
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

/// A hollow bottle along z: a floor disc and a ring of wall slabs, open at the top.
fn bottle_collider(r: f64, h: f64, wall: f64, mass: f64) -> ColliderBuilder {
    let mut parts: Vec<(Pose, SharedShape)> = Vec::new();
    let hz = h / 2.0;
    // Floor (Rapier cylinders are along y; turn to z).
    parts.push((
        Pose::from_parts(
            Vector::new(0.0, 0.0, (-hz + wall / 2.0) as f32),
            Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2),
        ),
        SharedShape::cylinder((wall / 2.0) as f32, r as f32),
    ));
    let n = 12;
    let chord = 2.0 * r * (std::f64::consts::PI / n as f64).tan();
    for k in 0..n {
        let a = k as f64 * 2.0 * std::f64::consts::PI / n as f64;
        let rc = r - wall / 2.0;
        parts.push((
            Pose::from_parts(
                Vector::new((rc * a.cos()) as f32, (rc * a.sin()) as f32, 0.0),
                Rotation::from_rotation_z(a as f32),
            ),
            SharedShape::cuboid((wall / 2.0) as f32, (chord / 2.0) as f32, hz as f32),
        ));
    }
    ColliderBuilder::compound(parts).mass(mass as f32)
}

/// Checks relations between the onion line's keys that ranges alone cannot.
fn check_onion_layout(s: &OnionParams, count: usize) -> Result<()> {
    let last = s.first_y + (count as f64 - 1.0) * s.spacing;
    let upstream = s.conveyor.center_y + s.conveyor.length / 2.0;
    let downstream = s.conveyor.center_y - s.conveyor.length / 2.0;
    let first = s.first_y;
    if last > upstream - s.radius || first < downstream + s.radius {
        return Err(Error::Layout(format!(
            "onions span y = {first:.3} .. {last:.3} (onions.first_y + (objects.count - 1) * onions.spacing), \
             which does not fit on the belt, y = {downstream:.3} .. {upstream:.3} (conveyor.center_y ± conveyor.length / 2)"
        )));
    }
    Ok(())
}

/// `world_from_camera` for a camera at `eye` looking at `target` (x right, y down, z forward).
fn look_at(eye: Vector3<f64>, target: Vector3<f64>) -> Isometry3<f64> {
    let z = (target - eye).normalize();
    let x = z.cross(&Vector3::z()).normalize();
    let y = z.cross(&x);
    let rot = nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]);
    Isometry3::from_parts(Translation3::from(eye), UnitQuaternion::from_rotation_matrix(&rot))
}
