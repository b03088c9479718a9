//! Collision checking of arm configurations against a scene, through Rapier's query pipeline.
//!
//! The checker holds the scene's fixtures (floor, belt, table, bins, containers; not the
//! movable objects) as static colliders in a query-only world. A configuration is free when
//! every collision shape of every arm link is at least `margin` away from every fixture and from
//! every other link, except:
//! - links joined by fixed joints form one rigid group and are not tested against each other;
//! - groups joined by one joint (adjacent links) are not tested against each other;
//! - pairs that already touch at the zero configuration are disabled, as MoveIt's setup
//!   assistant does for "default" collisions (the primitive shapes overlap at the joints);
//! - the root group (pedestal / mount) is not tested against the fixtures (it stands on the floor).
//!
//! The movable objects are not fixtures; a planner that treats some of them as obstacles where
//! they are now sets them with [`ArmCollisionChecker::set_obstacles`] (each object's bounding
//! cylinder, [`Scene::obstacle`]), and they are tested like fixtures until set again.
//!
//! Candidate fixtures come from the broad phase (`intersect_aabb_conservative` on the shape's
//! AABB grown by the margin); the exact test is Parry's distance query.

use nalgebra::Isometry3;
use rapier3d::parry::query;
use rapier3d::prelude::*;
use virl_robots::{Geometry, JointKind, Robot};

use crate::convert::to_pose;
use crate::scene::{Scene, robot_root_pose, scene_robot};
use crate::world::FixtureShape;

struct LinkShape {
    link: usize,
    group: usize,
    link_from_shape: Isometry3<f64>,
    shape: SharedShape,
}

/// A configuration validity checker for the scene's arm.
pub struct ArmCollisionChecker {
    robot: Robot,
    world_from_root: Isometry3<f64>,
    world: PhysicsWorld,
    /// Fixture names, in the order of the query world's colliders.
    fixture_names: Vec<(ColliderHandle, String)>,
    shapes: Vec<LinkShape>,
    self_pairs: Vec<(usize, usize)>,
    root_group: usize,
    margin: f64,
    obstacles: Vec<Obstacle>,
    attached: Option<Attached>,
}

/// An object carried by a link (a held object): tested against the obstacles, not the
/// fixtures or the arm, and, with `max_lean`, kept upright.
#[derive(Clone, Debug)]
pub struct Attached {
    /// The link carrying it (the robot model's index).
    pub link: usize,
    /// The object's bounding shape, placed in the link's frame.
    pub obstacle: Obstacle,
    /// The most its own z axis may lean from the world's vertical, rad (an orientation path
    /// constraint, as for carrying an open container); `None`: any.
    pub max_lean: Option<f64>,
}

/// A movable object as an obstacle: its bounding shape where it is.
#[derive(Clone)]
pub struct Obstacle {
    /// The object's name.
    pub name: String,
    /// Its bounding shape, in its own frame.
    pub shape: SharedShape,
    /// Where it is (world).
    pub pose: Isometry3<f64>,
}

impl std::fmt::Debug for Obstacle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Obstacle").field("name", &self.name).field("pose", &self.pose).finish_non_exhaustive()
    }
}

impl Scene {
    /// Object `i` as an obstacle: its bounding cylinder (the object's half extents, along its
    /// own z) where it is now.
    pub fn obstacle(&self, i: usize) -> Obstacle {
        let o = &self.objects()[i];
        let [r, _, hz] = o.half_extents;
        let (shape, fix) =
            shared_shape(&Geometry::Cylinder { radius: r, length: 2.0 * hz }).expect("a cylinder has a shape");
        Obstacle { name: o.name.clone(), shape, pose: self.object_pose(i) * fix }
    }
}

pub(crate) fn shared_shape(g: &Geometry) -> Option<(SharedShape, Isometry3<f64>)> {
    // Rapier cylinders are along y; URDF's along z.
    let y_to_z = Isometry3::rotation(nalgebra::Vector3::x() * std::f64::consts::FRAC_PI_2);
    match *g {
        Geometry::Box { size } => Some((
            SharedShape::cuboid(size[0] as f32 / 2.0, size[1] as f32 / 2.0, size[2] as f32 / 2.0),
            Isometry3::identity(),
        )),
        Geometry::Cylinder { radius, length } => {
            Some((SharedShape::cylinder(length as f32 / 2.0, radius as f32), y_to_z))
        }
        Geometry::Capsule { radius, length } => {
            Some((SharedShape::capsule_z(length as f32 / 2.0, radius as f32), Isometry3::identity()))
        }
        Geometry::Sphere { radius } => Some((SharedShape::ball(radius as f32), Isometry3::identity())),
        Geometry::Mesh { .. } => None,
    }
}

impl ArmCollisionChecker {
    /// A checker for the arm of `scene`'s robot against the scene's fixtures, with a
    /// clearance `margin` (m).
    pub fn for_scene(scene: &Scene, margin: f64) -> ArmCollisionChecker {
        let robot = Robot::builtin(scene_robot(scene.kind));
        let world_from_root = robot_root_pose(&scene.spec);
        let mut world = PhysicsWorld::new();
        let mut fixture_names = Vec::new();
        for f in scene.fixtures() {
            let shape = match f.shape {
                FixtureShape::Box(h) => ColliderBuilder::cuboid(h[0] as f32, h[1] as f32, h[2] as f32),
                FixtureShape::Cylinder { radius, half_height } => ColliderBuilder::cylinder(
                    half_height as f32,
                    radius as f32,
                )
                .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0)),
            };
            let mut c = shape.build();
            c.set_position(to_pose(&f.pose) * *c.position());
            fixture_names.push((world.colliders.insert(c), f.name.clone()));
        }
        world.detect_collisions(&(), &());
        // Rigid groups: a link belongs to the group of its parent when joined by a fixed joint.
        let mut group = vec![0usize; robot.links().len()];
        let mut parent_group = vec![usize::MAX; robot.links().len()];
        group[robot.root_link()] = robot.root_link();
        for &j in robot.joint_order() {
            let joint = &robot.joints()[j];
            if joint.kind == JointKind::Fixed {
                group[joint.child] = group[joint.parent];
            } else {
                group[joint.child] = joint.child;
                parent_group[joint.child] = group[joint.parent];
            }
        }
        let mut shapes = Vec::new();
        for (l, link) in robot.links().iter().enumerate() {
            for s in &link.collisions {
                if let Some((shape, fix)) = shared_shape(&s.geometry) {
                    shapes.push(LinkShape { link: l, group: group[l], link_from_shape: s.origin * fix, shape });
                }
            }
        }
        let adjacent = |a: usize, b: usize| a == b || parent_group[a] == b || parent_group[b] == a;
        let mut me = ArmCollisionChecker {
            robot,
            world_from_root,
            world,
            fixture_names,
            shapes,
            self_pairs: Vec::new(),
            root_group: 0,
            margin,
            obstacles: Vec::new(),
            attached: None,
        };
        me.root_group = group[me.robot.root_link()];
        let zero = vec![0.0; me.robot.dof()];
        let poses = me.shape_poses(&zero);
        for i in 0..me.shapes.len() {
            for j in i + 1..me.shapes.len() {
                let (a, b) = (&me.shapes[i], &me.shapes[j]);
                if adjacent(a.group, b.group) {
                    continue;
                }
                let d = query::distance(&poses[i], a.shape.as_ref(), &poses[j], b.shape.as_ref())
                    .map_or(0.0, |d| d.distance as f64);
                if d >= margin {
                    me.self_pairs.push((i, j));
                }
            }
        }
        me
    }

    /// The robot model.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The clearance margin, m.
    pub fn margin(&self) -> f64 {
        self.margin
    }

    /// Tests the arm against these objects too, from now on (an empty list: none).
    pub fn set_obstacles(&mut self, obstacles: Vec<Obstacle>) {
        self.obstacles = obstacles;
    }

    /// The objects tested as obstacles.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// The object carried, if any.
    pub fn attached(&self) -> Option<&Attached> {
        self.attached.as_ref()
    }

    /// Carries `attached` with its link from now on (`None`: nothing), tested against the
    /// obstacles.
    pub fn set_attached(&mut self, attached: Option<Attached>) {
        self.attached = attached;
    }

    /// Number of link-shape pairs tested for self-collision.
    pub fn self_pair_count(&self) -> usize {
        self.self_pairs.len()
    }

    fn shape_poses(&self, q: &[f64]) -> Vec<Pose> {
        self.shape_poses_of(&self.robot.link_poses_unchecked(q))
    }

    /// The link shapes' world poses, from the links' poses in the root frame.
    fn shape_poses_of(&self, fk: &[Isometry3<f64>]) -> Vec<Pose> {
        self.shapes.iter().map(|s| to_pose(&(self.world_from_root * fk[s.link] * s.link_from_shape))).collect()
    }

    /// Whether `q` is within the joint limits and collision-free with the margin.
    pub fn is_free(&self, q: &[f64]) -> bool {
        if self.robot.check_limits(q).is_err() {
            return false;
        }
        let fk = self.robot.link_poses_unchecked(q);
        let poses = self.shape_poses_of(&fk);
        let qp = self.world.query_pipeline();
        let m = self.margin as f32;
        for (s, pose) in self.shapes.iter().zip(&poses) {
            if s.group == self.root_group {
                continue;
            }
            let aabb = s.shape.compute_aabb(pose).loosened(m);
            for (_, collider) in qp.intersect_aabb_conservative(aabb) {
                let d = query::distance(pose, s.shape.as_ref(), collider.position(), collider.shape());
                if d.map_or(true, |d| d.distance < m) {
                    return false;
                }
            }
            for o in &self.obstacles {
                let d = query::distance(pose, s.shape.as_ref(), &to_pose(&o.pose), o.shape.as_ref());
                if d.map_or(true, |d| d.distance < m) {
                    return false;
                }
            }
        }
        for &(i, j) in &self.self_pairs {
            let d = query::distance(&poses[i], self.shapes[i].shape.as_ref(), &poses[j], self.shapes[j].shape.as_ref());
            if d.map_or(true, |d| d.distance < m) {
                return false;
            }
        }
        if let Some(a) = &self.attached {
            let world = self.world_from_root * fk[a.link] * a.obstacle.pose;
            // The object's z axis is its bounding cylinder's, Rapier's y.
            let axis = world.rotation * nalgebra::Vector3::y();
            if a.max_lean.is_some_and(|max| axis.z.clamp(-1.0, 1.0).acos() > max) {
                return false;
            }
            let pose = to_pose(&world);
            for o in &self.obstacles {
                let d = query::distance(&pose, a.obstacle.shape.as_ref(), &to_pose(&o.pose), o.shape.as_ref());
                if d.map_or(true, |d| d.distance < m) {
                    return false;
                }
            }
        }
        true
    }

    /// The smallest distance from any tested link shape to any fixture, obstacle or other tested link, by
    /// testing every pair (no broad phase), m. The reference the checker is tested against.
    pub fn min_distance_brute_force(&self, q: &[f64]) -> f64 {
        let poses = self.shape_poses(q);
        let mut best = f64::INFINITY;
        for (s, pose) in self.shapes.iter().zip(&poses) {
            if s.group == self.root_group {
                continue;
            }
            for (_, c) in self.world.colliders.iter() {
                let d =
                    query::distance(pose, s.shape.as_ref(), c.position(), c.shape()).map_or(0.0, |d| d.distance as f64);
                best = best.min(d);
            }
            for o in &self.obstacles {
                let d = query::distance(pose, s.shape.as_ref(), &to_pose(&o.pose), o.shape.as_ref())
                    .map_or(0.0, |d| d.distance as f64);
                best = best.min(d);
            }
        }
        for &(i, j) in &self.self_pairs {
            let d = query::distance(&poses[i], self.shapes[i].shape.as_ref(), &poses[j], self.shapes[j].shape.as_ref())
                .map_or(0.0, |d| d.distance as f64);
            best = best.min(d);
        }
        best
    }
}

/// The closest pair found by [`ArmCollisionChecker::closest`].
#[derive(Clone, Debug, PartialEq)]
pub struct ClosestPair {
    /// Distance, m (0 when the shapes touch or overlap).
    pub distance: f64,
    /// The arm link's name.
    pub link: String,
    /// What it is closest to: a fixture's name, an obstacle's (an object's), or another link's.
    pub other: String,
}

impl ArmCollisionChecker {
    /// The closest pair of a tested link shape and a fixture or another tested link at `q`,
    /// by testing every pair (what the arm touches, for diagnostics); `None` when nothing is
    /// tested.
    pub fn closest(&self, q: &[f64]) -> Option<ClosestPair> {
        let poses = self.shape_poses(q);
        let links = self.robot.links();
        let mut best: Option<ClosestPair> = None;
        let mut consider = |d: f64, link: usize, other: &str| {
            if best.as_ref().is_none_or(|b| d < b.distance) {
                best = Some(ClosestPair { distance: d, link: links[link].name.clone(), other: other.to_string() });
            }
        };
        for (s, pose) in self.shapes.iter().zip(&poses) {
            if s.group == self.root_group {
                continue;
            }
            for (h, name) in &self.fixture_names {
                let c = &self.world.colliders[*h];
                let d =
                    query::distance(pose, s.shape.as_ref(), c.position(), c.shape()).map_or(0.0, |d| d.distance as f64);
                consider(d, s.link, name);
            }
            for o in &self.obstacles {
                let d = query::distance(pose, s.shape.as_ref(), &to_pose(&o.pose), o.shape.as_ref())
                    .map_or(0.0, |d| d.distance as f64);
                consider(d, s.link, &o.name);
            }
        }
        for &(i, j) in &self.self_pairs {
            let d = query::distance(&poses[i], self.shapes[i].shape.as_ref(), &poses[j], self.shapes[j].shape.as_ref())
                .map_or(0.0, |d| d.distance as f64);
            consider(d, self.shapes[i].link, &links[self.shapes[j].link].name);
        }
        best
    }
}

/// Distance along the ray from `origin` towards `dir` (any length; normalised here) to a URDF
/// geometry placed at `pose`, within `max` m; `None` if it misses or the direction is zero.
pub fn cast_ray_geometry(
    geometry: &Geometry,
    pose: &Isometry3<f64>,
    origin: &nalgebra::Vector3<f64>,
    dir: &nalgebra::Vector3<f64>,
    max: f64,
) -> Option<f64> {
    let n = dir.norm();
    if !(n > 0.0 && n.is_finite()) {
        return None;
    }
    let ray = Ray::new(crate::convert::to_vector(origin), crate::convert::to_vector(&(dir / n)));
    let (shape, fix) = shared_shape(geometry)?;
    shape.cast_ray(&to_pose(&(pose * fix)), &ray, max as f32, true).map(|t| t as f64)
}
