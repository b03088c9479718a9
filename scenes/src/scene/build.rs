//! Building a scene's layout from its spec: floor, belt, table, bin, tray, containers, objects
//! and liquid.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::RngExt;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rapier3d::prelude::*;

use super::{ConveyorHooks, Scene, fixture_groups, object_groups, particle_groups};
use crate::convert::{to_pose, to_vector};
use crate::spec::{OnionParams, PourParams};
use crate::world::{BottleColor, Fixture, FixtureShape, Object, ObjectKind, Particle, Region, RegionBox};
use crate::{Error, Result};

const BELT_THICKNESS: f64 = 0.05;

impl Scene {
    pub(super) fn add_floor(&mut self) {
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

    pub(super) fn build_onion(&mut self, s: &OnionParams, rng: &mut StdRng) {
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

    pub(super) fn build_pour(&mut self, s: &PourParams, rng: &mut StdRng) {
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
pub(super) fn check_onion_layout(s: &OnionParams, count: usize) -> Result<()> {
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
pub(super) fn look_at(eye: Vector3<f64>, target: Vector3<f64>) -> Isometry3<f64> {
    let z = (target - eye).normalize();
    let x = z.cross(&Vector3::z()).normalize();
    let y = z.cross(&x);
    let rot = nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]);
    Isometry3::from_parts(Translation3::from(eye), UnitQuaternion::from_rotation_matrix(&rot))
}
